#!/usr/bin/env bash
# The test a cluster user would run (issue 18), called by ./test.sh after the Python tests:
#
#  1. the wheel, built by the README's one command, leaves nothing in the source tree;
#  2. a virtual environment outside the checkout with only that wheel (and its pinned
#     dependencies) installed;
#  3. a `dask scheduler` and two `dask worker` processes from it, each in a mount namespace
#     where the checkout is an empty tmpfs (unshare --mount; needs root, as CI has);
#  4. a sweep, the suite (two scenarios) and a small sensitivity study with --scheduler,
#     from the same environment, outside the checkout: every run succeeds and the tables
#     (and the suite's series files) equal bit for bit those of a LocalCluster run from the
#     checkout (its .venv and target/release/cosim-run);
#  5. faults: a worker SIGKILLed mid-sweep (its tasks run elsewhere, every row once); the
#     last worker SIGKILLed mid-sweep, then, in the same command run again, the scheduler
#     (one line and exit status 1 each time, the finished rows kept; the same command again
#     resumes, to the same table); no worker at all, and a worker whose runner is of another
#     version (one line each).
#
# Usage: tests/cluster/run.sh [--keep] (keep the work folder for a look)
set -euo pipefail
cd "$(dirname "$0")/../.."
REPO=$(pwd)
PY=$REPO/.venv/bin/python
keep=${1:-}

if [ "$(id -u)" != 0 ] || ! unshare --mount true 2>/dev/null; then
    echo "==> [$((SECONDS - t0)) s] cluster test skipped: hiding the checkout needs root (unshare --mount); CI runs as root"
    exit 0
fi
WORK=$(mktemp -d "${TMPDIR:-/tmp}/cfabc-cluster.XXXXXX")
case "$WORK/" in "$REPO"/*) echo "cluster test: the work folder $WORK is inside the checkout" >&2; exit 1 ;; esac
pids=()
cleanup() {
    for pid in "${pids[@]}"; do kill "$pid" 2>/dev/null || true; done
    # a worker whose scheduler is gone may not stop on SIGTERM: give them 5 s
    for _ in $(seq 50); do
        [ -z "$(jobs -rp)" ] && break
        sleep 0.1
    done
    for pid in $(jobs -rp); do kill -9 "$pid" 2>/dev/null || true; done
    wait 2>/dev/null || true
    if [ "$keep" = --keep ]; then echo "    kept $WORK"; else rm -rf "$WORK"; fi
}
trap cleanup EXIT
fail() { echo "cluster test: FAILED: $*" >&2; exit 1; }
slay() { kill -9 "$1"; wait "$1" 2>/dev/null || true; }  # SIGKILL, without bash's "Killed" notice
check() { "$PY" tests/cluster/check.py "$@"; }
t0=$SECONDS

echo "==> [$((SECONDS - t0)) s] cluster: the wheel (pip wheel --no-deps --wheel-dir DIR ./study)"
# what a build could leave: files git does not track (new or ignored), bytecode aside
untracked() { git status --porcelain --ignored --untracked-files=all -- study runner | grep '^[?!]' | grep -v __pycache__ || true; }
before=$(untracked)
"$PY" -m pip wheel --quiet --disable-pip-version-check --no-deps --wheel-dir "$WORK/wheel" ./study
[ "$before" = "$(untracked)" ] || fail "building the wheel left files in the source tree: $(untracked)"
wheel=$(ls "$WORK"/wheel/cfabc_study-*.whl)
"$PY" - "$wheel" <<'EOF'
import sys, zipfile
names = zipfile.ZipFile(sys.argv[1]).namelist()
runner = [n for n in names if n.endswith(".data/scripts/cosim-run")]
assert runner and "cfabc_study/cluster.py" in names, names
assert not [n for n in names if n.endswith(".pyc")], names
print(f"    {sys.argv[1].rsplit('/', 1)[-1]}: {len(names)} files, the runner as {runner[0]}; the source tree unchanged")
EOF

SWEEP=(sweep --load-ratios 0,0.4 --road-classes C,paper --speeds 20,40 --modes passive,cbc,cfabc --duration 5
       --dist "$REPO/dist" --no-progress)
N_SWEEP=24
SUITE=(suite --scenarios paper,bump-right-20 --max-duration 1 --scenario-dir "$REPO/scenarios"
       --dist "$REPO/dist" --no-progress)
SENSITIVITY=(sensitivity --factors eps,k1 --trajectories 1 --samples 2 --sobol-factors 2 --seeds 1
             --pareto-scales 1 --duration 1 --no-docs --dist "$REPO/dist" --no-progress)

# The reference: each command on a LocalCluster from the checkout (its .venv, its own
# target/release/cosim-run), as ./run.sh leaves it; in the background while the
# environment and the cluster come up.
command_args() {
    case $1 in
        sweep) args=("${SWEEP[@]}") ;;
        suite) args=("${SUITE[@]}") ;;
        sensitivity) args=("${SENSITIVITY[@]}") ;;
    esac
}
reference() {
    for cmd in sweep suite sensitivity; do
        command_args "$cmd"
        (cd "$WORK" && PYTHONPATH="$REPO/study" "$PY" -m cfabc_study "${args[@]}" --workers 1 \
            --out "$WORK/local/$cmd") >"$WORK/local-$cmd.log" 2>&1 || return 1
    done
}
reference &
ref=$!
pids+=("$ref")

echo "==> [$((SECONDS - t0)) s] cluster: a virtual environment outside the checkout with only the wheel"
python3 -m venv --without-pip "$WORK/venv"
VENV=$WORK/venv
sed 's/\[[^]]*\]//' requirements.txt >"$WORK/constraints.txt"  # pip's constraints take no extras
"$PY" -m pip --python "$VENV/bin/python" install --quiet --no-compile --disable-pip-version-check \
    -c "$WORK/constraints.txt" "$wheel"
[ -x "$VENV/bin/cosim-run" ] || fail "the wheel installed no cosim-run"
echo "    $VENV: $("$VENV/bin/cosim-run" --version), $(ls "$VENV"/lib/python3*/site-packages | wc -l) entries in site-packages"

# A command in a mount namespace of its own where the checkout is an empty tmpfs, with its
# temporary files in the work folder (a killed worker leaves its runs' folders behind).
mkdir -p "$WORK/tmp"
hidden() {
    exec unshare --mount -- bash -c 'mount -t tmpfs -o size=1m,mode=0555 cfabc-hidden "$1" && cd / &&
        exec env -u PYTHONPATH TMPDIR="$2" "${@:3}"' hidden "$REPO" "$WORK/tmp" "$@"
}
scheduler() {  # scheduler NAME: its address in $address, its pid in $spid
    rm -f "$WORK/$1.json"
    hidden "$VENV/bin/dask" scheduler --host 127.0.0.1 --port 0 --no-dashboard --scheduler-file "$WORK/$1.json" \
        >"$WORK/$1.log" 2>&1 &
    spid=$!
    pids+=("$spid")
    for _ in $(seq 300); do
        [ -s "$WORK/$1.json" ] && break
        sleep 0.1
    done
    address=$("$PY" -c 'import json, sys; print(json.load(open(sys.argv[1]))["address"])' "$WORK/$1.json") ||
        fail "scheduler $1 did not start: $(tail -3 "$WORK/$1.log")"
}
worker() {  # worker NAME ADDRESS [VAR=VALUE...]: its pid in $wpid
    local name=$1 addr=$2
    shift 2
    hidden "$@" "$VENV/bin/dask" worker "$addr" --no-nanny --nthreads 1 --no-dashboard --name "$name" \
        --local-directory "$WORK/$name" >"$WORK/$name.log" 2>&1 &
    wpid=$!
    pids+=("$wpid")
}
client() {  # the study from the outside environment, run outside the checkout
    (cd "$WORK" && env -u PYTHONPATH "$VENV/bin/python" -m cfabc_study "$@")
}
rows_in() { find "$1/cache" -name '*.json' 2>/dev/null | wc -l; }
wait_rows() {  # wait_rows OUT N: until N rows are kept in OUT/cache
    for _ in $(seq 1200); do
        [ "$(rows_in "$1")" -ge "$2" ] && return 0
        sleep 0.05
    done
    fail "no row reached $1/cache"
}

# The faults, on a cluster of their own (in the background, beside the commands above).
FAULT=("${SWEEP[@]}" --no-plots --scheduler)
faults() {
    local first=${#pids[@]}
    trap 'for pid in "${pids[@]:first}"; do kill -9 "$pid" 2>/dev/null || true; done' EXIT
    scheduler f1
    f1=$spid
    worker fw1 "$address"
    w1=$wpid
    worker fw2 "$address"
    w2=$wpid
    check workers "$address" "$REPO" 2 >/dev/null
    for _ in $(seq 3000); do  # the reference sweep, to compare with
        [ -s "$WORK/local/sweep/sweep.json" ] && break
        sleep 0.1
    done

    echo "==> [$((SECONDS - t0)) s] cluster faults: a worker killed (SIGKILL) in the middle of a sweep"
    client "${FAULT[@]}" "$address" --out "$WORK/kill-worker" >"$WORK/kill-worker.log" 2>&1 &
    sweep=$!
    wait_rows "$WORK/kill-worker" 1
    slay "$w1"
    echo "    killed worker fw1 (pid $w1) with $(rows_in "$WORK/kill-worker") of $N_SWEEP rows in"
    wait "$sweep" || fail "the sweep did not survive the killed worker: $(tail -3 "$WORK/kill-worker.log")"
    grep -h "Remove worker" "$WORK/f1.log" | sed 's/^.* - /    scheduler: /' | cut -c1-160 | head -1
    check rows "$WORK/kill-worker" "$N_SWEEP"
    check same sweep "$WORK/local/sweep" "$WORK/kill-worker"

    echo "==> [$((SECONDS - t0)) s] cluster faults: the last worker killed mid-sweep (--worker-timeout 3), then the scheduler"
    out=$WORK/cut-short
    client "${FAULT[@]}" "$address" --worker-timeout 3 --out "$out" >"$WORK/no-worker.log" 2>"$WORK/no-worker.err" &
    sweep=$!
    wait_rows "$out" 1
    slay "$w2"
    status=0
    wait "$sweep" || status=$?
    kept=$(rows_in "$out")
    [ "$status" = 1 ] && [ "$kept" -lt "$N_SWEEP" ] || fail "exit status $status with $kept rows kept"
    echo "    the last worker killed: exit status $status, $kept of $N_SWEEP rows kept"
    check one-line "$WORK/no-worker.err" "no worker left at the scheduler" "runs are kept in"
    worker fw3 "$address"
    client "${FAULT[@]}" "$address" --out "$out" >"$WORK/no-scheduler.log" 2>"$WORK/no-scheduler.err" &
    sweep=$!
    wait_rows "$out" $((kept + 1))
    slay "$f1"
    status=0
    wait "$sweep" || status=$?
    resumed=$(grep -o "[0-9]* of $N_SWEEP runs from" "$WORK/no-scheduler.log" || true)
    kept=$(rows_in "$out")
    [ "$status" = 1 ] && [ "$kept" -lt "$N_SWEEP" ] || fail "exit status $status with $kept rows kept"
    echo "    the same command with a new worker (${resumed:-nothing} the cache), its scheduler killed: exit status $status, $kept of $N_SWEEP rows kept"
    check one-line "$WORK/no-scheduler.err" "lost the connection to the scheduler" "runs are kept in"
    kill "$wpid" 2>/dev/null || true
    scheduler f2
    worker fw4 "$address"
    client "${FAULT[@]}" "$address" --out "$out" >"$WORK/resume.log" 2>&1 ||
        fail "the rerun did not resume: $(tail -3 "$WORK/resume.log")"
    echo "    the same command on a new scheduler: $(grep -o "[0-9]* of $N_SWEEP runs from [^ ]*" "$WORK/resume.log"), $(grep -o "sweep: [0-9]* runs in" "$WORK/resume.log" | cut -d' ' -f2) computed"
    check same sweep "$WORK/local/sweep" "$out"

    echo "==> [$((SECONDS - t0)) s] cluster faults: no worker, and a worker with a runner of another version"
    kill "$wpid"
    wait "$wpid" 2>/dev/null || true
    status=0
    client "${FAULT[@]}" "$address" --worker-timeout 2 --out "$WORK/none" >/dev/null 2>"$WORK/none.err" ||
        status=$?
    [ "$status" = 1 ] || fail "exit status $status without a worker"
    check one-line "$WORK/none.err" "no worker joined the scheduler" "within 2 s"
    printf '#!/bin/sh\necho "cosim-run 0.0.0-elsewhere"\n' >"$WORK/other-cosim-run"
    chmod +x "$WORK/other-cosim-run"
    worker fw5 "$address" env CFABC_COSIM_RUN="$WORK/other-cosim-run"
    status=0
    client "${FAULT[@]}" "$address" --out "$WORK/other" >/dev/null 2>"$WORK/other.err" || status=$?
    [ "$status" = 1 ] || fail "exit status $status with a runner of another version"
    check one-line "$WORK/other.err" "runs cosim-run 0.0.0-elsewhere, the client cosim-run"
    [ "$(rows_in "$WORK/other")" = 0 ] || fail "a run started on a worker with another runner"

}
faults >"$WORK/faults.out" 2>&1 &
fault_job=$!
pids+=("$fault_job")

echo "==> [$((SECONDS - t0)) s] cluster: a scheduler and two workers with the checkout hidden ($REPO an empty tmpfs)"
scheduler s1
worker w1 "$address"
worker w2 "$address"
check workers "$address" "$REPO" 2

echo "==> [$((SECONDS - t0)) s] cluster: each command with --scheduler, against the reference on a LocalCluster"
for cmd in sweep suite sensitivity; do
    command_args "$cmd"
    client "${args[@]}" --scheduler "$address" --out "$WORK/remote/$cmd" >"$WORK/remote-$cmd.log" 2>&1 ||
        fail "$cmd with --scheduler: $(tail -3 "$WORK/remote-$cmd.log")"
done
wait "$ref" || fail "the reference on a LocalCluster failed: $(tail -3 "$WORK"/local-*.log)"
for cmd in sweep suite sensitivity; do
    check same "$cmd" "$WORK/local/$cmd" "$WORK/remote/$cmd"
done

wait "$fault_job" || { cat "$WORK/faults.out"; fail "the fault tests"; }
cat "$WORK/faults.out"

echo "==> [$((SECONDS - t0)) s] cluster test passed in $((SECONDS - t0)) s"
