#!/usr/bin/env bash
# The project's test command (README): installs what the tests need, then checks format,
# lints and runs every test of the workspace. Safe to run again; works on a fresh machine.
set -euo pipefail
cd "$(dirname "$0")/.."

# Python peers used by the interoperability tests: pymodbus (an independent Modbus RTU
# implementation) and iceoryx2's own Python bindings.
python3 -m pip install --quiet --disable-pip-version-check -r scripts/requirements.txt

# The report and monitor tests (rt_tests/tests/view.rs) look as a person would: headless
# Chromium screenshots the report's page, tmux runs the monitor in a pseudo-terminal.
missing=()
command -v chromium >/dev/null 2>&1 || missing+=(chromium)
command -v tmux >/dev/null 2>&1 || missing+=(tmux)
if [ ${#missing[@]} -gt 0 ]; then
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${missing[@]}" >/dev/null
fi

cargo fmt --all -- --check
cargo clippy --workspace --all-targets --all-features -- -D warnings
# rt_tests launches the other crates' binaries: build them all first.
cargo build --workspace --bins
cargo test --workspace
