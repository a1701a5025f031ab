//! Command authority: which publisher a subscriber takes its samples from.
//!
//! A subscriber made with [`IpcNode::subscriber_from`](super::IpcNode::subscriber_from) takes
//! samples from one publisher only: the first whose node is named `{prefix}/{role}` (the
//! supervisor for verdicts, the simulator for commands, the proxy for actuator states). Every
//! sample's origin, the publisher and node id iceoryx2 writes into its header, is checked:
//! a sample from any other publisher is refused ([`TransportError::ForeignPublisher`]). The
//! binding moves to a new publisher of the role only when the bound one is gone from the
//! service (its process stopped or died and its port was removed): a restarted peer is taken,
//! a second process beside a live one never is.
//!
//! A refused origin is remembered (the last [`REMEMBERED`]), so that a flood of its samples
//! costs a comparison each, not a look-up of the node list; only the first refusal of an
//! origin carries its node's name and process id (for the log line).

use std::string::{String, ToString};

use iceoryx2::identifiers::{UniqueNodeId, UniquePublisherId};
use iceoryx2::node::NodeView;
use iceoryx2::prelude::*;

use super::{Ipc, PubSubFactory};
use crate::Payload;

/// Refused origins remembered.
pub const REMEMBERED: usize = 4;

/// Where a sample came from: the publisher port and its node, as iceoryx2's sample header
/// says.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Origin {
    /// The publisher port.
    pub publisher: UniquePublisherId,
    /// Its node.
    pub node: UniqueNodeId,
}

/// A sample refused for its origin.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Refusal {
    /// Where it came from.
    pub origin: Origin,
    /// True for the first refused sample of this origin (log it); later ones are counted.
    pub first: bool,
    /// The node's name (first refusal only, when readable).
    pub node_name: Option<String>,
    /// The node's process id (first refusal only, when readable).
    pub pid: Option<i32>,
}

impl core::fmt::Display for Refusal {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(
            f,
            "node {} ({}, pid {})",
            self.origin.node,
            self.node_name.as_deref().unwrap_or("name unknown"),
            self.pid.map_or("?".to_string(), |p| p.to_string())
        )
    }
}

/// A subscriber's binding to the publisher of its role.
#[derive(Debug)]
pub(crate) struct Authority {
    role: &'static str,
    /// `{prefix}/{role}`.
    role_node: String,
    /// The iceoryx2 configuration of the run (to list its nodes).
    iox: Config,
    bound: Option<Origin>,
    refused: [Option<Origin>; REMEMBERED],
    next_refused: usize,
}

/// What [`Authority::check`] decided.
#[derive(Debug, PartialEq, Eq)]
pub(crate) enum Decision {
    /// From the bound publisher.
    Bound,
    /// A publisher of the role, bound now (the first, or the successor of one that is gone).
    NewlyBound,
    /// Refused.
    Refused(Refusal),
}

impl Authority {
    pub(crate) fn new(role: &'static str, role_node: String, iox: Config) -> Self {
        Self {
            role,
            role_node,
            iox,
            bound: None,
            refused: [None; REMEMBERED],
            next_refused: 0,
        }
    }

    /// The role whose publisher is taken (`supervisor`, ...).
    pub(crate) fn role(&self) -> &'static str {
        self.role
    }

    /// The bound origin, if any.
    pub(crate) fn bound(&self) -> Option<Origin> {
        self.bound
    }

    /// Checks a sample's origin: from the bound publisher (a comparison), or a new one.
    pub(crate) fn check<T: Payload>(
        &mut self,
        origin: Origin,
        service: &PubSubFactory<T>,
    ) -> Decision {
        if self.bound == Some(origin) {
            return Decision::Bound;
        }
        if self.refused.contains(&Some(origin)) {
            return Decision::Refused(Refusal {
                origin,
                first: false,
                node_name: None,
                pid: None,
            });
        }
        let (node_name, pid) = self.node_of(origin.node);
        let of_role = node_name.as_deref() == Some(self.role_node.as_str());
        let bound_gone = self
            .bound
            .is_none_or(|b| !publisher_connected(service, b.publisher));
        if of_role && bound_gone {
            self.bound = Some(origin);
            return Decision::NewlyBound;
        }
        self.refused[self.next_refused] = Some(origin);
        self.next_refused = (self.next_refused + 1) % REMEMBERED;
        Decision::Refused(Refusal {
            origin,
            first: true,
            node_name,
            pid,
        })
    }

    /// The name and process id of a live node of the run.
    fn node_of(&self, id: UniqueNodeId) -> (Option<String>, Option<i32>) {
        let mut found = (None, None);
        let _ = Node::<Ipc>::list(&self.iox, |state| {
            if let NodeState::Alive(view) = &state {
                if *view.id() == id {
                    if let Some(d) = view.details() {
                        found = (
                            Some(d.name().as_str().to_string()),
                            Some(d.process_id().value()),
                        );
                    }
                    return CallbackProgression::Stop;
                }
            }
            CallbackProgression::Continue
        });
        found
    }
}

/// True while `publisher` is connected to `service`.
fn publisher_connected<T: Payload>(
    service: &PubSubFactory<T>,
    publisher: UniquePublisherId,
) -> bool {
    let mut connected = false;
    service.dynamic_config().list_publishers(|p| {
        if p.publisher_id == publisher {
            connected = true;
            CallbackProgression::Stop
        } else {
            CallbackProgression::Continue
        }
    });
    connected
}
