#!/usr/bin/env python3
"""Every controller of one campaign as a fraction of another campaign's limit.

    python3 scripts/of_limit.py out/honest out/envelope-limit [--write docs/ESTIMATORS.md]

The limit by optimal control (docs/OPTIMAL.md) depends on the truth only: the
plant, its parameters, the scenario's rider, brake, steering lock, actuators and
run. Two campaigns over the same grid and the same truth, one with sensors and
beliefs (`campaigns/lowside-honest.toml`) and one with the limit
(`campaigns/lowside-envelope-limit.toml`), share it case by case, so the first
campaign's controllers can be measured against the second's limit without
solving it again. The script checks that they do share it: the same cases (axis
values) and, case by case, the same speed drop for the rider alone (who reads
no sensor) to 1e-9 m/s; it refuses otherwise.

The fraction is the campaign's own (`fill_fractions`): a run that held, its
speed drop over the limit's where the limit's run held; a fall, near fall or
slide counts 0; no turn or an error, none. Prints a Markdown table (median, p10
and least fraction per controller, and the cases where a controller's speed drop
passes the limit's by more than 1e-3 m/s); with --write, writes it between the
page's `<!-- of-limit:NAME:begin -->` and `<!-- of-limit:NAME:end -->` markers,
NAME the first campaign's name. Standard library only.
"""

import json
import math
import sys
from pathlib import Path


def rows(directory):
    """The rows of a campaign's results.jsonl, and its campaign.json."""
    d = Path(directory)
    path = d / "results.jsonl"
    if not path.is_file():
        sys.exit(f"{path}: no campaign results (run `motodyn campaign FILE --out {d}`)")
    out = []
    with path.open() as f:
        for n, line in enumerate(f, 1):
            if line.strip():
                try:
                    out.append(json.loads(line))
                except json.JSONDecodeError as e:
                    sys.exit(f"{path}:{n}: not a JSON row ({e})")
    meta = json.loads((d / "campaign.json").read_text()) if (d / "campaign.json").is_file() else {}
    return out, meta


def quantile(sorted_values, q):
    """The q-quantile as the campaign's summary takes it (`RatioStats`): the
    value at index (n - 1) q rounded half away from zero."""
    return sorted_values[math.floor((len(sorted_values) - 1) * q + 0.5)]


def campaign_name(meta, directory):
    """The campaign's name (its campaign.json), else the directory's."""
    name = meta.get("name")
    return name if isinstance(name, str) else Path(directory).name


def main(argv):
    args = [a for a in argv if not a.startswith("--")]
    write = None
    if "--write" in argv:
        i = argv.index("--write")
        if i + 1 >= len(argv):
            sys.exit("--write needs a page")
        write = Path(argv[i + 1])
        args = [a for a in args if a != argv[i + 1]]
    if len(args) != 2:
        sys.exit(__doc__)
    subject_dir, limit_dir = args
    subject, subject_meta = rows(subject_dir)
    limits, _ = rows(limit_dir)
    limit_rows = [r for r in limits if r["controller"] == "limit"]
    if not limit_rows:
        sys.exit(f"{limit_dir}: no `limit` rows")
    key = lambda r: (r["case"], r["plant"])
    values = {key(r): r["values"] for r in limits}
    limit_of = {key(r): r for r in limit_rows}
    rider_there = {key(r): r for r in limits if r["controller"] == "rider"}
    # The same truth, case by case.
    for r in subject:
        k = key(r)
        if k not in values:
            sys.exit(f"case {r['case']} on {r['plant']}: not in {limit_dir}")
        if values[k] != r["values"]:
            sys.exit(f"case {r['case']}: axis values {r['values']} here, {values[k]} in {limit_dir}")
        if r["controller"] == "rider" and k in rider_there:
            a, b = r.get("speed_drop_mps"), rider_there[k].get("speed_drop_mps")
            if (a is None) != (b is None) or (a is not None and abs(a - b) > 1e-9):
                sys.exit(f"case {r['case']}: the rider's speed drop {a} here, {b} in {limit_dir}: not the same truth")
    missing = sorted({key(r) for r in subject} - set(limit_of))
    controllers = list(
        dict.fromkeys((r["plant"], r["controller"]) for r in subject if r["controller"] != "limit")
    )
    lines = [
        f"From `python3 scripts/of_limit.py {subject_dir} {limit_dir}`: the controllers of "
        f"`{subject_dir}` over the limit of `{limit_dir}`, "
        f"{len(limit_rows)} limit rows, {sum(1 for r in limit_rows if r['outcome'] != 'no_turn')} "
        f"with a turn, {sum(1 for r in limit_rows if r['outcome'] == 'held')} held.",
        "",
        "| plant | controller | cases | of the limit med / p10 / min | at least 0.9 | above the limit (+1e-3 m/s) |",
        "| --- | --- | ---: | --- | ---: | --- |",
    ]
    for plant, ctrl in controllers:
        fractions, above = [], []
        for r in subject:
            if (r["plant"], r["controller"]) != (plant, ctrl):
                continue
            lim = limit_of.get(key(r))
            if lim is None or lim["outcome"] != "held" or not (lim.get("speed_drop_mps") or 0) > 0:
                continue
            if r["outcome"] == "held" and r.get("speed_drop_mps") is not None:
                fractions.append(r["speed_drop_mps"] / lim["speed_drop_mps"])
                if r["speed_drop_mps"] > lim["speed_drop_mps"] + 1e-3:
                    above.append(r["case"])
            elif r["outcome"] in ("fall", "near_fall", "slide"):
                fractions.append(0.0)
        fractions.sort()
        stats = (
            f"{quantile(fractions, 0.5):.3f} / {quantile(fractions, 0.1):.3f} / {fractions[0]:.3f}"
            if fractions
            else "-"
        )
        n9 = sum(1 for f in fractions if f >= 0.9)
        lines.append(
            f"| {plant} | {ctrl} | {len(fractions)} | {stats} | {n9} | {', '.join(map(str, above)) or '-'} |"
        )
    lines.append("")
    lines.append(
        "\"of the limit\": the speed drop over the limit's in the cases where the limit's run held "
        "(a fall, near fall or slide counting 0); the rider's speed drop equals the limit campaign's "
        "in every case (the same truth)."
        + (f" Cases with no limit row: {len(missing)}." if missing else "")
    )
    table = "\n".join(lines) + "\n"
    print(table, end="")
    if write:
        name = campaign_name(subject_meta, subject_dir)
        begin, end = f"<!-- of-limit:{name}:begin -->", f"<!-- of-limit:{name}:end -->"
        text = write.read_text()
        if begin not in text or end not in text:
            sys.exit(f"{write}: no markers {begin} ... {end}")
        head, rest = text.split(begin, 1)
        _, tail = rest.split(end, 1)
        write.write_text(f"{head}{begin}\n{table}{end}{tail}")
        print(f"wrote {write}", file=sys.stderr)


if __name__ == "__main__":
    main(sys.argv[1:])
