//! Dead nodes and the node list: [`remove_dead_nodes`], [`list_nodes`].

use std::string::{String, ToString};
use std::vec::Vec;

use iceoryx2::node::NodeView;
use iceoryx2::prelude::*;

use super::{Ipc, IpcConfig, TransportError};
use crate::Prefix;

/// Which nodes [`remove_dead_nodes`] and [`list_nodes`] consider.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CleanupScope<'a> {
    /// Every node of the domain (a launcher cleaning up after a crashed earlier run).
    All,
    /// Only nodes named `{prefix}/...` (tests and runs sharing a domain).
    Prefix(&'a Prefix),
}

impl CleanupScope<'_> {
    fn matches(&self, details: &Option<iceoryx2::node::NodeDetails>) -> bool {
        match self {
            Self::All => true,
            Self::Prefix(prefix) => details.as_ref().is_some_and(|d| {
                d.name()
                    .as_str()
                    .strip_prefix(prefix.as_str())
                    .is_some_and(|rest| rest.starts_with('/'))
            }),
        }
    }
}

/// What [`remove_dead_nodes`] did.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct CleanupReport {
    /// Dead nodes found in scope.
    pub dead: usize,
    /// Dead nodes whose resources this call removed.
    pub removed: usize,
    /// Dead nodes another process cleaned (or was cleaning) at the same time.
    pub cleaned_elsewhere: usize,
    /// Dead nodes that could not be cleaned (permissions, another iceoryx2 version).
    pub failed: usize,
    /// Names of the removed nodes.
    pub removed_names: Vec<String>,
}

fn node_name_of(details: &Option<iceoryx2::node::NodeDetails>) -> Option<String> {
    details.as_ref().map(|d| d.name().as_str().to_string())
}

/// Finds the dead nodes of `config`'s domain in `scope` (`Node::list`, `NodeState::Dead`) and
/// removes their stale resources (shared memory, ports still registered in services), so that
/// a crashed process never blocks the next start. It looks where
/// [`IpcNode::create`](super::IpcNode::create) puts the nodes: in
/// [`IpcConfig::iceoryx_config`].
pub fn remove_dead_nodes(
    config: &IpcConfig,
    scope: CleanupScope<'_>,
) -> Result<CleanupReport, TransportError> {
    remove_dead_nodes_in(&config.iceoryx_config()?, scope)
}

/// [`remove_dead_nodes`] with the iceoryx2 configuration `iox` (a node's own).
pub(crate) fn remove_dead_nodes_in(
    iox: &Config,
    scope: CleanupScope<'_>,
) -> Result<CleanupReport, TransportError> {
    let mut dead = Vec::new();
    Node::<Ipc>::list(iox, |state| {
        if let NodeState::Dead(view) = state {
            if scope.matches(view.details()) {
                dead.push(view);
            }
        }
        CallbackProgression::Continue
    })?;
    let mut report = CleanupReport {
        dead: dead.len(),
        ..CleanupReport::default()
    };
    for view in dead {
        let name = node_name_of(view.details());
        match view.try_remove_stale_resources() {
            Ok(()) => {
                report.removed += 1;
                report
                    .removed_names
                    .push(name.unwrap_or_else(|| "?".to_string()));
            }
            Err(
                iceoryx2::node::NodeCleanupFailure::ResourcesAlreadyCleanedUp
                | iceoryx2::node::NodeCleanupFailure::AnotherInstanceIsCleaningUpTheNode,
            ) => report.cleaned_elsewhere += 1,
            Err(_) => report.failed += 1,
        }
    }
    Ok(report)
}

/// A node's liveness as iceoryx2 sees it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Liveness {
    /// Its process runs.
    Alive,
    /// Its process died without cleaning up.
    Dead,
    /// This process may not inspect it.
    Inaccessible,
    /// Its resources are inconsistent.
    Undefined,
}

/// One node of the domain.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NodeInfo {
    /// Its name (`{prefix}/{role}` for the contract's nodes), if readable.
    pub name: Option<String>,
    /// Its process id, if readable.
    pub pid: Option<i32>,
    /// Alive or dead.
    pub liveness: Liveness,
}

/// The nodes of `config`'s domain in `scope` (`vgt status`, peer liveness), as configured by
/// [`IpcConfig::iceoryx_config`].
pub fn list_nodes(
    config: &IpcConfig,
    scope: CleanupScope<'_>,
) -> Result<Vec<NodeInfo>, TransportError> {
    list_nodes_in(&config.iceoryx_config()?, scope)
}

/// [`list_nodes`] with the iceoryx2 configuration `iox` (a node's own).
pub(crate) fn list_nodes_in(
    iox: &Config,
    scope: CleanupScope<'_>,
) -> Result<Vec<NodeInfo>, TransportError> {
    let mut nodes = Vec::new();
    Node::<Ipc>::list(iox, |state| {
        let (details, liveness) = match &state {
            NodeState::Alive(v) => (v.details().clone(), Liveness::Alive),
            NodeState::Dead(v) => (v.details().clone(), Liveness::Dead),
            NodeState::Inaccessible(_) => (None, Liveness::Inaccessible),
            NodeState::Undefined(_) => (None, Liveness::Undefined),
        };
        if scope.matches(&details) {
            nodes.push(NodeInfo {
                name: node_name_of(&details),
                pid: details.as_ref().map(|d| d.process_id().value()),
                liveness,
            });
        }
        CallbackProgression::Continue
    })?;
    Ok(nodes)
}
