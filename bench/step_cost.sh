#!/usr/bin/env bash
# What one fmi2DoStep of each FMU costs over the whole default experiment (20 s at 1 ms) with the
# signals of a real run, beside the hand-written C floors of ../shared/limit: instructions
# (callgrind) and ns (best of R), their ratio, the built-in road's own cost and the cost of
# instantiation. Prints figures, asserts nothing.
#
#   bench/step_cost.sh [--plant P.fmu] [--controller C.fmu] [--repeat R] [--no-callgrind]
#
# 1. cosim-run runs the coupled pair in the paper scenario (every parameter at its start value:
#    CFABC, mode 2) and writes every output at every step to CSV, in round-trip digits.
# 2. bench/fmu_replay.c drives each FMU alone through the C ABI with the inputs it received in
#    that run (row n of the CSV is what the master set before step n); its check mode shows that
#    the replay reproduces the run's outputs bit for bit, so the steps counted are the run's.
# 3. callgrind --toggle-collect=fmi2DoStep counts the instructions inside fmi2DoStep over all
#    20 000 steps (total / N: no warm-up left out, no zero-input steps counted); the plant is
#    counted with road.source = 1 fed the run's road (road[i].z, road[i].vz of row n), which is
#    what plant_limit.c computes, and with the built-in road; the difference is the road's own cost.
# 4. bench/floor_replay.c runs the C floors, compiled from ../shared/limit unchanged, on the same
#    recorded inputs (plant_limit.c's RK4 step; controller_limit.c's ctl_step, counted inside
#    ctl_step). plant_limit.c as shipped (its own pseudo-road drawn inside the counted loop) is
#    counted too, N vs 2N steps, as the figure the issue quotes.
# 5. Instantiation: fmi2Instantiate + fmi2SetupExperiment + fmi2Enter/ExitInitializationMode.
#
# ns are wall-clock, best of R runs of the whole 20 000-step loop; on a shared machine they vary
# with the load (callgrind's counts do not). LIMIT_DIR overrides ../shared/limit; CC the compiler.
set -euo pipefail
cd "$(dirname "$0")/.."
plant=dist/HeavyVehicle7Dof.fmu
controller=dist/CfabcController.fmu
repeat=5
callgrind=1
while (($#)); do
    case $1 in
        --plant) plant=${2:?}; shift ;;
        --controller) controller=${2:?}; shift ;;
        --repeat) repeat=${2:?}; shift ;;
        --no-callgrind) callgrind=0 ;;
        *) echo "step_cost.sh: unknown option '$1' (--plant, --controller, --repeat R, --no-callgrind)" >&2; exit 2 ;;
    esac
    shift
done
limit=${LIMIT_DIR:-../shared/limit}
cc=${CC:-cc}
target="${CARGO_TARGET_DIR:-target}"
runner="$target/release/cosim-run"
[[ -x $runner ]] || cargo build --release --quiet -p cosim-runner
command -v unzip >/dev/null || { echo "step_cost.sh: needs unzip" >&2; exit 1; }
if ((callgrind)) && ! command -v valgrind >/dev/null; then
    echo "  (valgrind not found: instruction counts skipped; apt-get install valgrind)"
    callgrind=0
fi

tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
"$cc" -O2 -std=c11 -o "$tmp/fmu_replay" bench/fmu_replay.c -ldl
floors=0
if [[ -f $limit/plant_limit.c && -f $limit/controller_limit.c ]]; then
    floors=1
    "$cc" -O2 -std=c11 -DPLANT -I "$limit" -o "$tmp/floor_plant" bench/floor_replay.c -lm
    "$cc" -O2 -std=c11 -DCONTROLLER -I "$limit" -o "$tmp/floor_controller" bench/floor_replay.c -lm
    "$cc" -O2 -std=c11 -o "$tmp/plant_limit" "$limit/plant_limit.c" -lm
fi
mkdir "$tmp/plant" "$tmp/controller"
unzip -q "$plant" -d "$tmp/plant"
unzip -q "$controller" -d "$tmp/controller"

csv=$tmp/run.csv
"$runner" "$plant" "$controller" --csv "$csv" >/dev/null
steps=$(($(wc -l <"$csv") - 2))
ext=(--set road.source=1)
for i in 1 2 3 4; do ext+=(--feed "roadInput[$i].z=road[$i].z" --feed "roadInput[$i].vz=road[$i].vz"); done

echo "  FMU step cost over the whole default experiment: $steps steps, paper scenario (CFABC), each FMU fed"
echo "  the inputs it received in the coupled run ($plant, $controller)"
"$tmp/fmu_replay" "$tmp/controller" "$csv" check | sed 's/^/    replay: /'
"$tmp/fmu_replay" "$tmp/plant" "$csv" check | sed 's/^/    replay: /'

# Instructions inside the named functions (callgrind --toggle-collect), whole program.
collected() {
    local fns=$1 args=()
    shift
    IFS=, read -ra f <<<"$fns"
    for x in "${f[@]}"; do args+=(--toggle-collect="$x"); done
    valgrind --tool=callgrind "${args[@]}" --callgrind-out-file=/dev/null "$@" 2>&1 >/dev/null |
        sed -n 's/.*Collected : \([0-9]*\).*/\1/p'
}
per_step() { awk -v a="$1" -v n="$steps" 'BEGIN { printf "%.0f", a / n }'; }
ratio() { awk -v a="$1" -v b="$2" 'BEGIN { if (a == "" || b == "" || b == 0) print "-"; else printf "%.3f", a / b }'; }

declare -A ir t
init=fmi2Instantiate,fmi2SetupExperiment,fmi2EnterInitializationMode,fmi2ExitInitializationMode
if ((callgrind)); then
    ir[ctl]=$(per_step "$(collected fmi2DoStep "$tmp/fmu_replay" "$tmp/controller" "$csv" count)")
    ir[ext]=$(per_step "$(collected fmi2DoStep "$tmp/fmu_replay" "$tmp/plant" "$csv" count "${ext[@]}")")
    ir[road]=$(per_step "$(collected fmi2DoStep "$tmp/fmu_replay" "$tmp/plant" "$csv" count)")
    ir[init_ctl]=$(collected "$init" "$tmp/fmu_replay" "$tmp/controller" "$csv" count -n 0)
    ir[init_plant]=$(collected "$init" "$tmp/fmu_replay" "$tmp/plant" "$csv" count -n 0)
    ir[set_ctl]=$(per_step "$(collected fmi2SetReal "$tmp/fmu_replay" "$tmp/controller" "$csv" sets)")
    ir[set_plant]=$(per_step "$(collected fmi2SetReal "$tmp/fmu_replay" "$tmp/plant" "$csv" sets)")
    if ((floors)); then
        ir[c_ctl]=$(per_step "$(collected ctl_step "$tmp/floor_controller" "$csv" count)")
        ir[c_plant]=$(per_step "$(collected plant_step "$tmp/floor_plant" "$csv" count)")
        a=$(collected main "$tmp/plant_limit" "$steps")
        b=$(collected main "$tmp/plant_limit" "$((2 * steps))")
        ir[c_shipped]=$(awk -v a="$a" -v b="$b" -v n="$steps" 'BEGIN { printf "%.0f", (b - a) / n }')
    fi
fi
t[ctl]=$("$tmp/fmu_replay" "$tmp/controller" "$csv" time -r "$repeat")
t[ext]=$("$tmp/fmu_replay" "$tmp/plant" "$csv" time -r "$repeat" "${ext[@]}")
t[road]=$("$tmp/fmu_replay" "$tmp/plant" "$csv" time -r "$repeat")
if ((floors)); then
    t[c_ctl]=$("$tmp/floor_controller" "$csv" time -r "$repeat")
    t[c_plant]=$("$tmp/floor_plant" "$csv" time -r "$repeat")
fi

row() { printf "    %-38s %12s %12s %12s %10s %10s %9s\n" "$@"; }
row "" "instr/step" "C floor" "ratio" "ns/step" "C ns" "ratio"
row "controller fmi2DoStep" "${ir[ctl]:--}" "${ir[c_ctl]:--}" "$(ratio "${ir[ctl]:-}" "${ir[c_ctl]:-}")" \
    "${t[ctl]}" "${t[c_ctl]:--}" "$(ratio "${t[ctl]}" "${t[c_ctl]:-}")"
row "plant fmi2DoStep, external road" "${ir[ext]:--}" "${ir[c_plant]:--}" "$(ratio "${ir[ext]:-}" "${ir[c_plant]:-}")" \
    "${t[ext]}" "${t[c_plant]:--}" "$(ratio "${t[ext]}" "${t[c_plant]:-}")"
if [[ -n ${ir[c_shipped]:-} ]]; then
    row "  against plant_limit.c as shipped" "" "${ir[c_shipped]}" "$(ratio "${ir[ext]}" "${ir[c_shipped]}")" "" "" ""
fi
row "plant fmi2DoStep, built-in road" "${ir[road]:--}" "" "" "${t[road]}" "" ""
if [[ -n ${ir[road]:-} ]]; then
    row "  the built-in road's own cost" "$((ir[road] - ir[ext]))" "" "" \
        "$(awk -v a="${t[road]}" -v b="${t[ext]}" 'BEGIN { printf "%.1f", a - b }')" "" ""
fi
echo "    (C floors: plant_limit.c's RK4 step and controller_limit.c's ctl_step from $limit, fed the same"
echo "    inputs; ns: best of $repeat runs of the whole loop, wall clock, with fmi2SetReal subtracted)"
if ((callgrind)); then
    echo "    fmi2SetReal of the inputs per step (not in the figures above): controller ${ir[set_ctl]}, plant ${ir[set_plant]} instructions"
    echo "    instantiation (fmi2Instantiate + SetupExperiment + Enter/ExitInitializationMode): controller ${ir[init_ctl]}, plant ${ir[init_plant]} instructions"
fi
