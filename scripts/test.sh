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
# The control library stays pure (README): no IPC, command-line, OS or logging-backend crate
# among its normal dependencies.
forbidden=$(cargo tree -p controller -e normal --prefix none \
    | grep -E '^(iceoryx2|clap|libc|tracing-subscriber|serialport) v' | sort -u || true)
if [ -n "$forbidden" ]; then
    echo "controller must not depend on: $forbidden" >&2
    exit 1
fi
cargo clippy --workspace --all-targets --all-features -- -D warnings
# The API documentation builds without a warning (missing docs are denied in controller and
# shared_types; math must not read as broken links).
RUSTDOCFLAGS=-Dwarnings cargo doc --workspace --no-deps --all-features --quiet
# rt_tests launches the other crates' binaries: build them all first.
cargo build --workspace --bins
# cargo-nextest runs every test in a process of its own, the launched trios a few at a time
# beside the other tests (.config/nextest.toml); a second cargo test runs the doc tests,
# which nextest does not.
command -v cargo-nextest >/dev/null 2>&1 || cargo install --locked cargo-nextest
cargo nextest run --workspace
cargo test --workspace --doc
# The controller's examples, the programs a newcomer runs first: each must still
# run to its end, not just compile.
cargo run --quiet -p controller --example generalized_jacobian
cargo run --quiet -p controller --example ik_step
cargo run --quiet -p controller --example offline_docking
