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
status=0
for run in $(seq 1 "$runs"); do
    prefix="stress-$$-$run"
    domain="vgts$$r${run}_"
    target/release/step_counters --prefix "$prefix" --domain "$domain" \
        --cycles "$out/bus_cycles_$run.txt" >"$out/counters_$run.txt" &
    watcher=$!
    stress=""
    if [[ ${VGT_STRESS:-1} != 0 ]]; then
        nice -n "$stress_nice" stress-ng "${stress_args[@]}" --timeout 900s >/dev/null 2>&1 &
        stress=$!
    fi
    set +e
    "${launcher[@]}" launch --prefix "$prefix" --domain "$domain" \
        >"$out/launch_$run.txt" 2>"$out/launch_$run.log"
    code=$?
    set -e
    if [[ -n $stress ]]; then
        kill "$stress" 2>/dev/null || true
        wait "$stress" 2>/dev/null || true
    fi
    # The watcher ends 3 s after the last state; not at all if none came.
    (sleep 10 && kill "$watcher" 2>/dev/null) &
    wait "$watcher" || true
    counters=$(grep '^counters' "$out/counters_$run.txt" || echo "counters none")
    load="stress-ng ${stress_args[*]} at nice $stress_nice"
    [[ -z $stress ]] && load="no stress-ng"
    echo "run $run ($load; trio scheduling: $sched): vgt launch exit $code"
    sed 's/^/  /' "$out/launch_$run.txt"
    echo "  proxy: $counters"
    echo "  proxy log: $(grep -c 'step overran' "$out/launch_$run.log" || true) overrun lines, $(grep -c 'holding: no approval' "$out/launch_$run.log" || true) hold episodes logged"
    missed=$(echo "$counters" | sed -n 's/.*missed deadlines \([0-9]*\), overruns \([0-9]*\), skipped \([0-9]*\).*/\1 \2 \3/p')
    if [[ $code -ne 0 || "$missed" != "0 0 0" ]]; then
        status=1
    fi
done
exit $status
