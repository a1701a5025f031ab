//! rt_tests: the end-to-end, fault-injection and latency tests that launch the real
//! binaries. Their shared harness (child guards, isolated domains, the trio) is the
//! `test_support` crate; what is only theirs lives here:
//!
//! - [`fixtures`]: deterministic payloads by step, shared by the `ipc_probe` publisher and the
//!   tests that check what arrived;
//! - [`python`]: running the Python programs of `rt_tests/python/`;
//! - [`operate`]: what the tests of operating a launched run share (a short scenario, the
//!   run's status, its `/dev/shm` files);
//! - [`terminal`]: a program in a tmux pseudo-terminal, its screen read as text;
//! - [`watch`]: a running trio's record, judged from the emulator's ground truth;
//! - [`launched`]: a scenario run through `vgt launch` and judged from its log (the
//!   emulator's true nodes).

pub mod fixtures;
pub mod launched;
pub mod operate;
pub mod python;
pub mod terminal;
pub mod watch;

pub use test_support::{ipc, process, trio, workspace};
