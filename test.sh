#!/usr/bin/env bash
# Every test: formatting, lints, Rust unit and integration tests, the FMUs through fmpy
# and the study's checks. Needs what run.sh needs plus libclang (fmi-sys runs bindgen in
# the tests; on Debian: apt-get install libclang-dev).
set -euo pipefail
cd "$(dirname "$0")"

echo "==> rustfmt"
cargo fmt --all -- --check
echo "==> clippy"
cargo clippy --workspace --all-targets --locked -- -D warnings
echo "==> packaging (dist/*.fmu)"
cargo run --release --locked -p packaging
# Before the Rust tests: tests/valgrind.sh repackages dist/, and the Python comparison of
# the native master's 20 s run needs a CSV newer than the FMUs.
if command -v valgrind >/dev/null; then
    echo "==> leak check under valgrind (100 cycles per FMU; tests/valgrind.sh runs 1,000 by default)"
    tests/valgrind.sh 100 10
else
    echo "==> valgrind not installed: leak check skipped (.ci/run installs it)"
fi
echo "==> Rust tests"
cargo test --workspace --locked
echo "==> native runner (used by the Python tests and the sweep)"
cargo build --release --locked -p cosim-runner


if [ ! -x .venv/bin/python ]; then
    python3 -m venv .venv
fi
.venv/bin/python -m pip install --quiet --disable-pip-version-check -r requirements.txt
.venv/bin/python -m pip install --quiet --disable-pip-version-check --no-deps -e study
echo "==> Python tests"
.venv/bin/python -m pytest -q tests/python
