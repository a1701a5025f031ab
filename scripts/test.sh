#!/usr/bin/env bash
# The project's test command (README): installs what the tests need, then checks format,
# lints and runs every test of the workspace. Safe to run again; works on a fresh machine.
set -euo pipefail
cd "$(dirname "$0")/.."

# Python peers used by the interoperability tests: pymodbus (an independent Modbus RTU
# implementation) and iceoryx2's own Python bindings.
python3 -m pip install --quiet --disable-pip-version-check -r scripts/requirements.txt

cargo fmt --all -- --check
cargo clippy --workspace --all-targets --all-features -- -D warnings
# rt_tests launches the other crates' binaries: build them all first.
cargo build --workspace --bins
cargo test --workspace
# The controller's examples, the programs a newcomer runs first: each must still
# run to its end, not just compile.
cargo run --quiet -p controller --example generalized_jacobian
cargo run --quiet -p controller --example ik_step
cargo run --quiet -p controller --example offline_docking
