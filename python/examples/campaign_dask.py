"""Run a motodyn campaign file on dask.distributed and write the same
results.csv as `motodyn campaign`.

    python python/examples/campaign_dask.py campaigns/lowside-envelope.toml --out DIR
    python python/examples/campaign_dask.py FILE --out DIR --scheduler tcp://host:8786

By default a LocalCluster of processes (one thread each) on this machine; with
--scheduler, a running cluster (its workers need `pip install ./python`). Each
task is one case (`motodyn.run_case`), so the cluster balances cases; the rows are
put in case order before writing, so the file does not depend on the cluster.
"""

import argparse
import pathlib
import time

from dask.distributed import Client, LocalCluster, as_completed

import motodyn


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("campaign", help="campaign file (TOML)")
    ap.add_argument("--out", required=True, help="output directory")
    ap.add_argument("--scheduler", help="address of a running Dask scheduler")
    ap.add_argument("--workers", type=int, default=None, help="local worker processes (default: all cores)")
    args = ap.parse_args()

    path = str(pathlib.Path(args.campaign).resolve())
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    # Checks the file (every rule, before any run); ValueError names the field.
    cases = motodyn.campaign_cases(path)

    if args.scheduler:
        client = Client(args.scheduler)
    else:
        cluster = LocalCluster(n_workers=args.workers, threads_per_worker=1, processes=True)
        client = Client(cluster)
    t0 = time.perf_counter()
    futures = client.map(motodyn.run_case, [path] * len(cases), [c["case"] for c in cases], pure=False)
    rows = []
    for k, fut in enumerate(as_completed(futures), 1):
        rows.extend(fut.result())
        print(f"\r{k}/{len(cases)} cases", end="", flush=True)
    print()
    motodyn.write_results_csv(path, rows, str(out / "results.csv"))
    print(f"{len(rows)} rows from {len(cases)} cases in {time.perf_counter() - t0:.1f} s; wrote {out / 'results.csv'}")
    client.close()


if __name__ == "__main__":
    main()
