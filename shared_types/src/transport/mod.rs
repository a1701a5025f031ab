//! The iceoryx2 glue (feature `transport`: std + iceoryx2).
//!
//! A process creates one [`IpcNode`] from an [`IpcConfig`] (run prefix, optional iceoryx2
//! domain, control period) and gets its typed ports from it:
//!
//! - [`IpcNode::publisher`]: a [`ContractPublisher`] = iceoryx2 publisher + notifier on the
//!   event service of the same name; `publish` validates, stamps the sequence number, sends and
//!   notifies [`Notification::Sample`];
//! - [`IpcNode::subscriber`]: a [`ContractSubscriber`] = subscriber + [`EventListener`];
//!   it can be attached to a [`WaitSet`] (it is `SynchronousMultiplexing`), with the service's
//!   deadline ([`ContractSubscriber::attach_to`]), and validates every sample it hands out;
//!   [`IpcNode::subscriber_from`] takes samples from the publisher of one role only
//!   (`authority`: the origin of every sample is checked);
//! - [`IpcNode::checkpoint_board`]: the blackboard with the simulator's checkpoint;
//! - [`IpcNode::estop_notifier`] / [`IpcNode::estop_listener`]: the `estop` event service;
//! - [`run_until_stopped`]: a WaitSet loop that retries an interrupted wait and stops only on
//!   a termination signal or the callback's request.
//!
//! Every service is opened (or created) with the contract's QoS ([`ServiceId::pubsub_qos`],
//! [`ServiceId::event_qos`]) and the attribute [`CONTRACT_VERSION_ATTRIBUTE`]; a process with
//! other values fails to open it rather than talk past its peers.
//!
//! In a WaitSet callback, always drain the listener ([`EventListener::take_events`]) that
//! woke the WaitSet: the WaitSet waits on the listener's file descriptor, which stays readable
//! (and wakes the WaitSet again at once) until the events are taken.
//!
//! [`remove_dead_nodes`] removes the stale resources a crashed process left behind.
//!
//! The module is split by concern: `error` ([`TransportError`]), `config` ([`IpcConfig`], the
//! environment), `clock` ([`monotonic_ns`]), `node` ([`IpcNode`] and the service builders),
//! `publisher`, `subscriber`, `listener` (the typed ports), `authority` (whose samples a
//! subscriber takes), `checkpoint` (the blackboard) and `cleanup` (dead nodes, node list). Everything is re-exported here: use it as `shared_types::transport::X`.
//!
//! [`Notification::Sample`]: crate::Notification::Sample
//! [`WaitSet`]: iceoryx2::waitset::WaitSet
//! [`ServiceId::pubsub_qos`]: crate::ServiceId::pubsub_qos
//! [`ServiceId::event_qos`]: crate::ServiceId::event_qos
//! [`CONTRACT_VERSION_ATTRIBUTE`]: crate::CONTRACT_VERSION_ATTRIBUTE

mod authority;
mod checkpoint;
mod cleanup;
mod clock;
mod config;
mod error;
mod listener;
mod node;
mod publisher;
mod subscriber;

use iceoryx2::prelude::ipc;
use iceoryx2::service::port_factory::{event, publish_subscribe};

pub use authority::{Origin, Refusal};
pub use checkpoint::CheckpointBoard;
pub use cleanup::{list_nodes, remove_dead_nodes, CleanupReport, CleanupScope, Liveness, NodeInfo};
pub use clock::monotonic_ns;
pub use config::{prefix_from_env, IpcConfig, DOMAIN_ENV, IOX2_CONFIG_ENV};
pub use error::TransportError;
pub use listener::{EmergencyStopNotifier, EventListener, Events};
pub use node::{run_until_stopped, IpcNode};
pub use publisher::{ContractPublisher, Published};
pub use subscriber::{ContractSubscriber, SubscriberStats};

pub use iceoryx2;

/// The iceoryx2 service variant the contract uses: inter-process, shared memory.
pub type Ipc = ipc::Service;
/// A received, validated sample (zero copy: it borrows the publisher's shared memory).
pub type Sample<T> = iceoryx2::sample::Sample<Ipc, T, ()>;
/// A publish-subscribe service of the contract.
pub type PubSubFactory<T> = publish_subscribe::PortFactory<Ipc, T, ()>;
/// An event service of the contract.
pub type EventFactory = event::PortFactory<Ipc>;
