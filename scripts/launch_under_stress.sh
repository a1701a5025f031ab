#!/usr/bin/env bash
# The launched docking run (`vgt launch`, default time scale 3.5, emulator at 1 Mbaud) while
# `stress-ng --cpu 2` keeps both cores busy, watched by `step_counters`: prints the actuator
# proxy's own step counters (executed, held, missed deadlines, overruns, skipped, longest
# bus cycle: docs/ipc.md, StepCounters), the launcher's summary, and the proxy's overrun and
# hold log lines. Installs stress-ng with apt when it is missing.
#
#   scripts/launch_under_stress.sh [RUNS] [-- extra stress-ng arguments]
#
# VGT_STRESS=0 runs without stress-ng (the idle baseline). VGT_STRESS_SCHED chooses how the launcher and its children (the trio and the emulator)
# are scheduled: `nice` (default: nice -10, as a rig host favours its control processes),
# `other` (normal priority: the trio shares the cores fairly with the hogs) or `fifo`
# (SCHED_FIFO 50). VGT_STRESS_NICE sets stress-ng's niceness (default 0). The output says
# which was used.
#
# The bytes of a pseudo-terminal (and of a USB serial adapter's receive path) are moved by
# the kernel's unbound workqueue workers (kworker/u*), at nice 0 like stress-ng's hogs: every
# frame waits for one, 26 times a bus cycle, up to milliseconds each under the load. So for
# the run the script gives them the trio's niceness (renice, re-applied every half second for
# workers the kernel starts meanwhile) and restores nice 0 afterwards.
# VGT_STRESS_KWORKER_NICE=N sets another value, `off` leaves them alone (the comparison).
#
# Output (and the full logs) in target/launch-stress/. Exit 1 when a run did not dock or
# missed a deadline (missed_deadlines, overruns or skipped > 0).
set -euo pipefail
cd "$(dirname "$0")/.."

runs=${1:-1}
shift || true
[[ "${1:-}" == "--" ]] && shift
stress_args=("--cpu" "2" "$@")

if ! command -v stress-ng >/dev/null; then
    echo "installing stress-ng (apt)"
    apt-get update -qq && apt-get install -y -qq stress-ng >/dev/null
fi
cargo build --release --workspace --bins
out=target/launch-stress
mkdir -p "$out"
sched=${VGT_STRESS_SCHED:-nice}
stress_nice=${VGT_STRESS_NICE:-0}
launcher=(target/release/vgt)
case $sched in
    fifo) prio=(chrt -f 50) ;;
    nice) prio=(nice -n -10) ;;
    other) prio=() ;;
    *) echo "VGT_STRESS_SCHED must be nice, other or fifo" >&2; exit 2 ;;
esac
if ((${#prio[@]})); then
    if "${prio[@]}" true 2>/dev/null; then
        launcher=("${prio[@]}" target/release/vgt)
    else
        echo "${prio[*]} not allowed here: normal priority"
        sched=other
    fi
fi
kworker_nice=${VGT_STRESS_KWORKER_NICE:-}
if [[ -z $kworker_nice ]]; then
    case $sched in
        nice | fifo) kworker_nice=-10 ;;
        *) kworker_nice=off ;;
    esac
fi
kworkers() { # NICE: the unbound workqueue workers at that niceness (the high-priority
    # pools' workers, at -20, are never touched)
    ps -eo pid=,ni=,comm= | awk -v n="$1" '$3 ~ /^kworker\/u/ && $2 == n {print $1}'
}
renice_kworkers() { # FROM TO: every unbound worker now running at FROM gets TO
    local pids
    pids=$(kworkers "$1")
    [[ -n $pids ]] && renice -n "$2" -p $pids >/dev/null 2>&1 || true
}
keeper=""
if [[ $kworker_nice != off ]]; then
    if renice -n "$kworker_nice" -p "$(kworkers 0 | head -1)" >/dev/null 2>&1; then
        (while true; do renice_kworkers 0 "$kworker_nice"; sleep 0.5; done) &
        keeper=$!
        trap 'kill $keeper 2>/dev/null; renice_kworkers "$kworker_nice" 0' EXIT
    else
        echo "cannot renice the kernel's workqueue workers here: left at nice 0"
        kworker_nice=off
    fi
fi
status=0
for run in $(seq 1 "$runs"); do
    prefix="stress-$$-$run"
    domain="vgts$$r${run}_"
    stress=""
    if [[ ${VGT_STRESS:-1} != 0 ]]; then
        nice -n "$stress_nice" stress-ng "${stress_args[@]}" --timeout 900s >/dev/null 2>&1 &
        stress=$!
    fi
    "${launcher[@]}" launch --prefix "$prefix" --domain "$domain" \
        >"$out/launch_$run.txt" 2>"$out/launch_$run.log" &
    launched=$!
    # The watcher joins the run once the launcher has started it: a process of the run
    # already live would make the launcher refuse it.
    for _ in $(seq 1 600); do
        grep -q '^launched' "$out/launch_$run.txt" 2>/dev/null && break
        kill -0 "$launched" 2>/dev/null || break
        sleep 0.1
    done
    target/release/step_counters --prefix "$prefix" --domain "$domain" \
        --cycles "$out/bus_cycles_$run.txt" >"$out/counters_$run.txt" &
    watcher=$!
    set +e
    wait "$launched"
    code=$?
    set -e
    if [[ -n $stress ]]; then
        kill "$stress" 2>/dev/null || true
        wait "$stress" 2>/dev/null || true
    fi
    # The watcher ends 3 s after the last state; not at all if none came (it then ignores
    # SIGTERM while it waits).
    (sleep 10 && kill "$watcher" && sleep 2 && kill -9 "$watcher") 2>/dev/null &
    wait "$watcher" || true
    counters=$(grep '^counters' "$out/counters_$run.txt" || echo "counters none")
    load="stress-ng ${stress_args[*]} at nice $stress_nice"
    [[ -z $stress ]] && load="no stress-ng"
    echo "run $run ($load; trio scheduling: $sched; unbound kworkers: nice ${kworker_nice/off/0 (left alone)}): vgt launch exit $code"
    sed 's/^/  /' "$out/launch_$run.txt"
    echo "  proxy: $counters"
    echo "  proxy log: $(grep -c 'step overran' "$out/launch_$run.log" || true) overrun lines, $(grep -c 'holding: no approval' "$out/launch_$run.log" || true) hold episodes logged"
    missed=$(echo "$counters" | sed -n 's/.*missed deadlines \([0-9]*\), overruns \([0-9]*\), skipped \([0-9]*\).*/\1 \2 \3/p')
    if [[ $code -ne 0 || "$missed" != "0 0 0" ]]; then
        status=1
    fi
done
exit $status
