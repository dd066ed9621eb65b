#!/usr/bin/env bash
# Every test: formatting, lints, Rust unit and integration tests, the FMUs through fmpy
# and the study's checks, and the Windows and AArch64 binaries under Wine and QEMU. Needs
# what run.sh needs plus libclang (fmi-sys runs bindgen in the tests; on Debian:
# apt-get install libclang-dev) and the cross toolchains of the README's Platforms
# section (.ci/run installs all of it): packaging runs with --all-platforms, so a missing
# one stops here with the command that adds it.
set -euo pipefail
cd "$(dirname "$0")"

echo "==> rustfmt"
cargo fmt --all -- --check
echo "==> clippy"
cargo clippy --workspace --all-targets --locked -- -D warnings
# The Windows-only code of the C-ABI harness (LoadLibraryExW) compiles for Windows only.
echo "==> clippy (x86_64-pc-windows-gnu: abi-conformance)"
(source tests/platforms/cross-env.sh &&
    cargo clippy --target x86_64-pc-windows-gnu -p abi-conformance --all-targets --locked -- -D warnings)
echo "==> packaging (dist/*.fmu, dist/fmi3/*.fmu for every platform)"
cargo run --release --locked -p packaging -- --all-platforms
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
echo "==> the study's wheel on a Dask cluster that cannot see the checkout (tests/cluster/run.sh)"
tests/cluster/run.sh

# Last, so that a platform difference does not hide the results above.
echo "==> Windows x86_64 binaries under Wine (tests/platforms/windows.sh)"
tests/platforms/windows.sh --no-package
echo "==> Linux AArch64 binaries under QEMU (tests/platforms/aarch64.sh)"
tests/platforms/aarch64.sh --no-package
echo "==> macOS binaries, checked as files (tests/platforms/macos.sh)"
tests/platforms/macos.sh --no-package
