//! rt_tests: the end-to-end, fault-injection and latency tests that launch the real
//! binaries. Their shared harness (child guards, isolated domains, the trio) is the
//! `test_support` crate; what is only theirs lives here:
//!
//! - [`fixtures`]: deterministic payloads by step, shared by the `ipc_probe` publisher and the
//!   tests that check what arrived;
//! - [`python`]: running the Python programs of `rt_tests/python/`;
//! - [`launched`]: a scenario run through `vgt launch` and judged from its log (the
//!   emulator's true nodes).

pub mod fixtures;
pub mod launched;
pub mod python;

pub use test_support::{ipc, process, trio, workspace};
