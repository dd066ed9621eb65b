#!/usr/bin/env bash
# Where the FMUs spend their time: the coupled paper run under valgrind's callgrind.
#
#   bench/profile_fmus.sh [SECONDS]      (simulated time, default 2)
#
# The shipped FMUs (profile `fmu`) carry no debug info, so this packages copies of
# dist/*.fmu whose binaries are the `release` builds (same optimisation, with line
# tables) into target/bench-fmus/profile/, runs them through the native runner
# under callgrind (no Python in the profile: the master's own cost is a separate
# figure, see fmpy_overhead.py) and prints the functions with the largest inclusive
# instruction counts. The raw profile stays in target/bench-fmus/profile/callgrind.out
# for callgrind_annotate or kcachegrind.
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-2}
command -v valgrind >/dev/null || { echo "profile_fmus.sh: valgrind not found (apt-get install valgrind)" >&2; exit 1; }
command -v unzip >/dev/null && command -v zip >/dev/null || { echo "profile_fmus.sh: needs zip and unzip" >&2; exit 1; }

[[ -f dist/HeavyVehicle7Dof.fmu && -f dist/CfabcController.fmu ]] || cargo run --release --quiet -p packaging
cargo build --release --quiet -p fmu-plant -p fmu-controller -p cosim-runner

out=target/bench-fmus/profile
mkdir -p "$out"
for pair in "HeavyVehicle7Dof fmu_plant" "CfabcController fmu_controller"; do
    set -- $pair
    stage=$(mktemp -d)
    unzip -q "dist/$1.fmu" -d "$stage"
    cp "target/release/lib$2.so" "$stage/binaries/linux64/$1.so"
    rm -f "$out/$1.fmu"
    (cd "$stage" && zip -qr "$OLDPWD/$out/$1.fmu" .)
    rm -rf "$stage"
done

valgrind --tool=callgrind --callgrind-out-file="$out/callgrind.out" \
    target/release/cosim-run --plant "$out/HeavyVehicle7Dof.fmu" --controller "$out/CfabcController.fmu" \
    --stop-time "$seconds" --start-values mode=2 >/dev/null 2>"$out/valgrind.log"
steps=$(awk -v s="$seconds" 'BEGIN { printf "%d", s / 0.001 }')
echo "callgrind, $seconds s of the paper run (CFABC), $steps steps; inclusive instructions (Ir):"
# The FMU code only (the runner's own start-up, unzip and CSV formatting are left out).
# One line per function (callgrind lists some twice, with and without a file name);
# instantiation is a one-off cost, not per step, and is left out.
callgrind_annotate --inclusive=yes "$out/callgrind.out" 2>/dev/null \
    | grep -E 'fmi_runtime::|cfabc_control::|vehicle_model::|fmu_(plant|controller)::|cbrt|[^a-z_]exp[^a-z_]|fma' \
    | sed -E 's/ \[[^]]*\]$//; s/\) +(\?\?\?|[^ :]*\.rs):/)  /' | grep -vE 'instantiate|::new$' \
    | awk '!seen[$NF]++' \
    | head -n 20 \
    | awk -v n="$steps" '{ ir = $1; gsub(",", "", ir); printf "  %8.0f Ir/step  %s\n", ir / n, $0 }'
