//! rt_tests: helpers for tests that launch real processes.
//!
//! - [`process`]: a child-process guard that kills its process on drop (also when a test
//!   fails) and reads its output line by line with timeouts;
//! - [`ipc`]: unique run prefixes and iceoryx2 domains per test, so parallel tests never meet;
//! - [`fixtures`]: deterministic payloads by step, shared by the `ipc_probe` publisher and the
//!   tests that check what arrived;
//! - [`python`]: running the Python programs of `rt_tests/python/`;
//! - [`terminal`]: a program in a tmux pseudo-terminal, its screen read as text.

pub mod fixtures;
pub mod ipc;
pub mod process;
pub mod python;
pub mod terminal;
pub mod trio;
pub mod workspace;
