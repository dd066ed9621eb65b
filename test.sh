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
echo "==> Rust tests"
cargo test --workspace --locked

if [ ! -x .venv/bin/python ]; then
    python3 -m venv .venv
fi
.venv/bin/python -m pip install --quiet --disable-pip-version-check -r requirements.txt
.venv/bin/python -m pip install --quiet --disable-pip-version-check --no-deps -e study
echo "==> Python tests"
.venv/bin/python -m pytest -q tests/python
