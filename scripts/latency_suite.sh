#!/usr/bin/env bash
# The latency and jitter suite (rt_tests/benches/latency_suite.rs), idle and then under
# stress-ng CPU and memory load: one hop (contract services vs bare iceoryx2 vs a Unix
# datagram socket), the decision path vs a bare three-process chain + in-process compute,
# loop wake-up jitter vs cyclictest, the proxy's bus cycle from its own counter. Each as
# text and SVG in target/latency/{idle,stress}/ (summary.txt, *.svg).
#
#   scripts/latency_suite.sh [extra suite arguments, e.g. --jitter-cycles 100000]
#
# Installs stress-ng and rt-tests (cyclictest) with apt when they are missing. Uses
# SCHED_FIFO and mlockall where the machine allows them (the output says so). The default
# 500000 wake-ups at 1 ms per run (10^6 across both) take about 17 minutes each with
# cyclictest's; the whole suite about 40 minutes.
# VGT_LATENCY_STRESS overrides the load (default: --cpu 2 --vm 1 --vm-bytes 512M).
set -euo pipefail
cd "$(dirname "$0")/.."

missing=()
command -v stress-ng >/dev/null || missing+=(stress-ng)
command -v cyclictest >/dev/null || missing+=(rt-tests)
if ((${#missing[@]})); then
    echo "installing ${missing[*]} (apt)"
    apt-get update -qq && apt-get install -y -qq "${missing[@]}" >/dev/null
fi
cargo build --release --workspace --bins
cargo bench -p rt_tests --bench latency_suite --no-run
# cargo does not relink a binary whose own sources did not change; the staleness check of
# test_support::binary compares against every source of the workspace.
touch target/release/{simulator,supervisor,actuator_proxy,rig_emulator,vgt}

read -r -a load <<<"${VGT_LATENCY_STRESS:---cpu 2 --vm 1 --vm-bytes 512M}"
cargo bench -p rt_tests --bench latency_suite -- --label idle "$@"
stress-ng "${load[@]}" --timeout 7200s >/dev/null 2>&1 &
stress=$!
trap 'kill $stress 2>/dev/null || true' EXIT
sleep 2
cargo bench -p rt_tests --bench latency_suite -- --label "stress" "$@"
kill $stress 2>/dev/null || true
echo "stress run under: stress-ng ${load[*]}"
echo "figures: target/latency/idle/ and target/latency/stress/"
