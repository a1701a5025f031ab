//! What the workspace's tests share, so that no test copies another's harness. A
//! dev-dependency only: nothing here is in a product binary.
//!
//! - [`counting_allocator`]: the allocator that proves a path never touches the heap;
//! - [`process`]: a child-process guard that kills its process on drop (also when a test
//!   fails) and reads its output line by line with timeouts;
//! - [`ipc`]: unique run prefixes and iceoryx2 domains per test, so parallel tests never
//!   meet, and the clean-up of their `/dev/shm` files;
//! - [`workspace`]: the workspace's binaries, never stale;
//! - [`python`]: the Python peers (interpreter, installed packages, scripts);
//! - [`trio`]: the arguments that start the process trio and the rig emulator;
//! - [`rigs`]: rig files derived from the shipped one (a model error).
#![deny(missing_docs)]

pub mod counting_allocator;
pub mod ipc;
pub mod process;
pub mod python;
pub mod rigs;
pub mod trio;
pub mod workspace;

pub use counting_allocator::CountingAllocator;
pub use process::ChildGuard;
pub use workspace::binary;
