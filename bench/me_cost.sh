#!/usr/bin/env bash
# Model Exchange costs of the packaged plant (issue 17, item 6): one fmi2GetDerivatives
# against the right-hand side of ../shared/limit/plant_limit.c, and one full Jacobian from
# the directional derivatives against central differences. Prints figures, asserts nothing.
#   bench/me_cost.sh [--plant FMU] [N]
set -euo pipefail
cd "$(dirname "$0")/.."
plant=dist/HeavyVehicle7Dof.fmu
if [[ ${1:-} == --plant ]]; then plant=$2; shift 2; fi
n=${1:-20000}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
unzip -q "$plant" -d "$tmp/fmu"
guid=$(sed -n 's/.* guid="\([^"]*\)".*/\1/p' "$tmp/fmu/modelDescription.xml" | head -n 1)
cc -O2 -o "$tmp/me_cost" bench/me_cost.c -ldl -lm
"$tmp/me_cost" "$tmp/fmu/binaries/linux64/HeavyVehicle7Dof.so" "$guid" "$n"
