#!/usr/bin/env bash
# The whole test suite, Rust and Python: cargo test on the workspace (release
# profile), then the Python package built by maturin into a virtual environment
# (.venv, made here if absent) and its pytest suite. Needs the Rust toolchain,
# Python 3.9+ with venv and pip, and the package index for numpy, pytest, dask,
# distributed, maturin, scipy, matplotlib and fmpy.
set -euo pipefail
cd "$(dirname "$0")/.."
# Everything the tests start inherits this marker; scripts/leftovers.py finds what is
# still running at the end (a browser, a Dask worker) and fails the run.
MOTODYN_TEST_SESSION="motodyn-test-$$-$(date +%s%N)"
export MOTODYN_TEST_SESSION
# The optimal-control solver, IPOPT, is a system library: installed when missing
# (Debian/Ubuntu's package; elsewhere install IPOPT so that `pkg-config ipopt` finds it).
if ! pkg-config --exists ipopt 2>/dev/null; then
  sudo=""
  if [ "$(id -u)" != 0 ] && command -v sudo >/dev/null 2>&1; then sudo=sudo; fi
  if command -v apt-get >/dev/null 2>&1; then
    $sudo apt-get update -qq && DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq coinor-libipopt-dev pkg-config >/dev/null
  fi
  pkg-config --exists ipopt || { echo "IPOPT is missing: install it (Debian/Ubuntu: apt-get install coinor-libipopt-dev)" >&2; exit 1; }
fi
# (It also builds what the FMU tests, python/tests/test_fmu.py, run:
# target/release/motodyn and the FMU binary, target/release/deps/libmotodyn_fmu.so.)
# The solver's tests must run here: a build without IPOPT fails them.
export MOTODYN_REQUIRE_IPOPT=1
cargo test --workspace --release
if [ ! -x .venv/bin/python ]; then
  python3 -m venv .venv
fi
. .venv/bin/activate
python -m pip install -q --upgrade pip
python -m pip install -q -r python/requirements-test.txt
python -m pip install --no-build-isolation ./python
# pytest runs outside the checkout so that `import motodyn` is the installed package.
status=0
(cd python && python -m pytest -q -p no:cacheprovider tests) || status=$?
python scripts/leftovers.py "$MOTODYN_TEST_SESSION" || status=1
exit "$status"
