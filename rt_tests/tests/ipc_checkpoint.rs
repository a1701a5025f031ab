//! The simulator's checkpoint blackboard across processes: what a writer left outlives its
//! death while another process holds the board (the supervisor and the proxy do), a new
//! writer takes the entry after a killed one, and a run whose every process is gone starts
//! with an empty board.

use std::process::Command;
use std::time::Duration;

use shared_types::transport::{CleanupScope, IpcNode};
use test_support::ipc::IsolatedDomain;
use test_support::ChildGuard;

/// The `rogue` binary writing a checkpoint of `step` into `domain`'s run, then waiting.
fn writer(domain: &IsolatedDomain, step: u64) -> ChildGuard {
    let c = domain.config();
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_rogue"));
    cmd.args(["--prefix", c.prefix().as_str()])
        .args(["--domain", c.domain().unwrap()])
        .args(["--period-ns", &c.period().as_nanos().to_string()])
        .args(["--service", "checkpoint", "--step", &step.to_string()]);
    let w = ChildGuard::spawn("checkpoint writer", &mut cmd).unwrap();
    w.expect_line(Duration::from_secs(20), |l| l == "written")
        .unwrap_or_else(|e| panic!("{e}"));
    w
}

#[test]
fn a_checkpoint_outlives_its_writer_and_a_new_writer_takes_the_entry() {
    let domain = IsolatedDomain::new("checkpoint", Duration::from_millis(100));
    let holder = IpcNode::create(domain.config(), "supervisor").unwrap();
    let board = holder.checkpoint_board().unwrap();
    assert_eq!(board.read().unwrap(), None, "a fresh run's board is empty");

    let mut first = writer(&domain, 7);
    assert_eq!(board.read().unwrap().map(|c| c.header.step), Some(7));
    // Killed while holding the board: its node is dead, what it wrote is not.
    first.kill_9().unwrap();
    let cleaned = holder.remove_dead_nodes(CleanupScope::All).unwrap();
    assert_eq!(cleaned.removed, 1, "{cleaned:?}");
    assert_eq!(board.read().unwrap().map(|c| c.header.step), Some(7));
    // A new writer (a restarted simulator) writes over it.
    let mut second = writer(&domain, 9);
    assert_eq!(board.read().unwrap().map(|c| c.header.step), Some(9));
    second.kill_9().unwrap();

    // Nobody holds the board any more: the next run starts empty.
    drop(board);
    drop(holder);
    let fresh = IpcNode::create(domain.config(), "supervisor").unwrap();
    fresh.remove_dead_nodes(CleanupScope::All).unwrap();
    assert_eq!(fresh.checkpoint_board().unwrap().read().unwrap(), None);
}
