//! [`IpcNode`]: a process' node, the contract's services opened with their QoS and version
//! attribute, and the typed ports made from them.

use std::string::ToString;
use std::vec::Vec;

use iceoryx2::prelude::*;
use iceoryx2::service::attribute::{AttributeKey, AttributeValue};
use iceoryx2::waitset::WaitSetRunResult;

use super::authority::Authority;
use super::cleanup::{list_nodes_in, remove_dead_nodes_in};
use super::{
    CheckpointBoard, CleanupReport, CleanupScope, ContractPublisher, ContractSubscriber,
    EmergencyStopNotifier, EventFactory, EventListener, Ipc, IpcConfig, NodeInfo, PubSubFactory,
    TransportError,
};
use crate::{Notification, Payload, ServiceId, CONTRACT_VERSION, CONTRACT_VERSION_ATTRIBUTE};

fn service_name(name: &str) -> Result<ServiceName, TransportError> {
    ServiceName::new(name).map_err(|_| TransportError::Name {
        kind: "service",
        name: name.to_string(),
    })
}

/// The contract-version attribute's key and value.
pub(crate) fn version_attribute() -> Result<(AttributeKey, AttributeValue), TransportError> {
    let key = CONTRACT_VERSION_ATTRIBUTE;
    let value = CONTRACT_VERSION.to_string();
    let key = AttributeKey::new(key.as_bytes()).map_err(|_| TransportError::Name {
        kind: "attribute key",
        name: key.to_string(),
    })?;
    let value = AttributeValue::new(value.as_bytes()).map_err(|_| TransportError::Name {
        kind: "attribute value",
        name: value.clone(),
    })?;
    Ok((key, value))
}

pub(crate) fn version_verifier() -> Result<AttributeVerifier, TransportError> {
    let (key, value) = version_attribute()?;
    Ok(AttributeVerifier::new().require(&key, &value)?)
}

fn event_id(n: Notification) -> EventId {
    EventId::new(n.event_id())
}

/// One process' membership in a run: an iceoryx2 node named `{prefix}/{role}`.
#[derive(Debug)]
pub struct IpcNode {
    node: Node<Ipc>,
    config: IpcConfig,
}

impl IpcNode {
    /// Creates the node `{prefix}/{role}` with [`IpcConfig::iceoryx_config`] (iceoryx2's
    /// defaults, or the file named by [`IOX2_CONFIG_ENV`](super::IOX2_CONFIG_ENV)). With
    /// iceoryx2's default configuration this also removes the stale resources of dead nodes
    /// (`cleanup_dead_nodes_on_creation`).
    /// SIGINT/SIGTERM are caught: WaitSets and `Node::wait` return, so the process can stop
    /// cleanly.
    pub fn create(config: &IpcConfig, role: &str) -> Result<Self, TransportError> {
        let name = std::format!("{}/{}", config.prefix(), role);
        let node_name = NodeName::new(&name).map_err(|_| TransportError::Name {
            kind: "node",
            name: name.clone(),
        })?;
        let iox_config = config.iceoryx_config()?;
        let node = NodeBuilder::new()
            .name(&node_name)
            .config(&iox_config)
            .signal_handling_mode(SignalHandlingMode::HandleTerminationRequests)
            .create::<Ipc>()
            .map_err(|source| TransportError::Node { name, source })?;
        Ok(Self {
            node,
            config: config.clone(),
        })
    }

    /// The iceoryx2 node.
    pub fn node(&self) -> &Node<Ipc> {
        &self.node
    }

    /// The configuration the node was created with.
    pub fn config(&self) -> &IpcConfig {
        &self.config
    }

    /// Opens (or creates) the publish-subscribe service of payload `T` with the contract's QoS
    /// and version attribute (an [observer](IpcConfig::observer) only opens).
    pub fn pubsub<T: Payload>(&self) -> Result<PubSubFactory<T>, TransportError> {
        let name = self.config.service_name(T::SERVICE);
        let Some(qos) = T::SERVICE.pubsub_qos() else {
            // Every payload's service has a publish-subscribe part (checked by a test).
            return Err(TransportError::Name {
                kind: "publish-subscribe service",
                name,
            });
        };
        let builder = self
            .node
            .service_builder(&service_name(&name)?)
            .publish_subscribe::<T>()
            .max_publishers(qos.max_publishers)
            .max_subscribers(qos.max_subscribers)
            .max_nodes(qos.max_nodes)
            .history_size(qos.history_size)
            .subscriber_max_buffer_size(qos.subscriber_max_buffer_size)
            .subscriber_max_borrowed_samples(qos.subscriber_max_borrowed_samples)
            .enable_safe_overflow(qos.enable_safe_overflow);
        let verifier = version_verifier()?;
        let opened = if self.config.is_observer() {
            builder.open_with_attributes(&verifier).map_err(Into::into)
        } else {
            builder.open_or_create_with_attributes(&verifier)
        };
        opened.map_err(|source| TransportError::PubSubService { name, source })
    }

    /// Opens (or creates) the event service of `service` with the contract's QoS, deadline and
    /// version attribute (an [observer](IpcConfig::observer) only opens, stating no deadline).
    pub fn event(&self, service: ServiceId) -> Result<EventFactory, TransportError> {
        let name = self.config.service_name(service);
        let qos = service.event_qos();
        let builder = self
            .node
            .service_builder(&service_name(&name)?)
            .event()
            .max_notifiers(qos.max_notifiers)
            .max_listeners(qos.max_listeners)
            .max_nodes(qos.max_nodes)
            .event_id_max_value(qos.event_id_max_value)
            .notifier_created_event(event_id(qos.notifier_created_event))
            .notifier_dropped_event(event_id(qos.notifier_dropped_event))
            .notifier_dead_event(event_id(qos.notifier_dead_event));
        let verifier = version_verifier()?;
        let opened = if self.config.is_observer() {
            // Whatever deadline the run has: the observer reads it, it does not state one.
            builder.open_with_attributes(&verifier).map_err(Into::into)
        } else {
            match qos.deadline.duration(self.config.period()) {
                Some(deadline) => builder.deadline(deadline),
                None => builder.disable_deadline(),
            }
            .open_or_create_with_attributes(&verifier)
        };
        opened.map_err(|source| TransportError::EventService { name, source })
    }

    /// A publisher of `T` with its notifier.
    pub fn publisher<T: Payload>(&self) -> Result<ContractPublisher<T>, TransportError> {
        let name = self.config.service_name(T::SERVICE);
        let loans = T::SERVICE
            .pubsub_qos()
            .map_or(1, |q| q.publisher_max_loaned_samples);
        let publisher = self
            .pubsub::<T>()?
            .publisher_builder()
            .max_loaned_samples(loans)
            .create()
            .map_err(|source| TransportError::Publisher {
                name: name.clone(),
                source,
            })?;
        let notifier = self
            .event(T::SERVICE)?
            .notifier_builder()
            .default_event_id(event_id(Notification::Sample))
            .create()
            .map_err(|source| TransportError::Notifier { name, source })?;
        Ok(ContractPublisher::new(publisher, notifier))
    }

    /// A subscriber of `T` with its listener, taking every valid sample (tools).
    pub fn subscriber<T: Payload>(&self) -> Result<ContractSubscriber<T>, TransportError> {
        self.make_subscriber(None)
    }

    /// A subscriber of `T` taking samples only from the publisher of `role`, the node
    /// `{prefix}/{role}` (`supervisor`, `simulator`, `actuator_proxy`), every sample's origin
    /// checked ([`TransportError::ForeignPublisher`] for another's; the binding moves only
    /// when the bound publisher is gone). What a process acts on comes through one of these.
    pub fn subscriber_from<T: Payload>(
        &self,
        role: &'static str,
    ) -> Result<ContractSubscriber<T>, TransportError> {
        let role_node = std::format!("{}/{}", self.config.prefix(), role);
        self.make_subscriber(Some(Authority::new(
            role,
            role_node,
            self.node.config().clone(),
        )))
    }

    fn make_subscriber<T: Payload>(
        &self,
        authority: Option<Authority>,
    ) -> Result<ContractSubscriber<T>, TransportError> {
        let name = self.config.service_name(T::SERVICE);
        // The listener first: no notification of a sample the subscriber receives is lost.
        let listener = self.listener(T::SERVICE)?;
        let service = self.pubsub::<T>()?;
        let subscriber = service
            .subscriber_builder()
            .create()
            .map_err(|source| TransportError::Subscriber { name, source })?;
        Ok(ContractSubscriber::new(
            subscriber, listener, service, authority,
        ))
    }

    /// The simulator's checkpoint blackboard ([`ServiceId::SimulatorCheckpoint`]), opened, or
    /// created empty by the first process of the run that asks. It lives while any process
    /// of the run holds it: the supervisor and the proxy do, so a restarted simulator finds
    /// what the dead one wrote.
    pub fn checkpoint_board(&self) -> Result<CheckpointBoard, TransportError> {
        CheckpointBoard::open_or_create(
            &self.node,
            self.config.service_name(ServiceId::SimulatorCheckpoint),
        )
    }

    /// A listener on the event service of `service`.
    pub fn listener(&self, service: ServiceId) -> Result<EventListener, TransportError> {
        let name = self.config.service_name(service);
        let listener = self
            .event(service)?
            .listener_builder()
            .create()
            .map_err(|source| TransportError::Listener { name, source })?;
        Ok(EventListener::new(listener, service))
    }

    /// A notifier on the `estop` event service.
    pub fn estop_notifier(&self) -> Result<EmergencyStopNotifier, TransportError> {
        let name = self.config.service_name(ServiceId::EmergencyStop);
        let notifier = self
            .event(ServiceId::EmergencyStop)?
            .notifier_builder()
            .default_event_id(event_id(Notification::EmergencyStop))
            .create()
            .map_err(|source| TransportError::Notifier { name, source })?;
        Ok(EmergencyStopNotifier::new(notifier))
    }

    /// A listener on the `estop` event service (attach it with `attach_notification`).
    pub fn estop_listener(&self) -> Result<EventListener, TransportError> {
        self.listener(ServiceId::EmergencyStop)
    }

    /// A WaitSet that returns on SIGINT/SIGTERM (run it with [`run_until_stopped`], which
    /// tells a termination signal from an interrupted wait).
    pub fn waitset(&self) -> Result<WaitSet<Ipc>, TransportError> {
        Ok(WaitSetBuilder::new()
            .signal_handling_mode(SignalHandlingMode::HandleTerminationRequests)
            .create::<Ipc>()?)
    }

    /// [`remove_dead_nodes`](super::remove_dead_nodes) in this node's domain, with the iceoryx2
    /// configuration the node was created with.
    pub fn remove_dead_nodes(
        &self,
        scope: CleanupScope<'_>,
    ) -> Result<CleanupReport, TransportError> {
        remove_dead_nodes_in(self.node.config(), scope)
    }

    /// [`list_nodes`](super::list_nodes) in this node's domain, with the iceoryx2 configuration
    /// the node was created with.
    pub fn list_nodes(&self, scope: CleanupScope<'_>) -> Result<Vec<NodeInfo>, TransportError> {
        list_nodes_in(self.node.config(), scope)
    }
}

/// Runs `waitset` until `f` returns [`CallbackProgression::Stop`] or a termination signal
/// (SIGINT or SIGTERM) arrives, and says which: [`WaitSetRunResult::StopRequest`] or
/// [`WaitSetRunResult::TerminationRequest`].
///
/// A wait that a signal merely interrupted (iceoryx2's [`WaitSetRunResult::Interrupt`]: the
/// kernel's EINTR, e.g. after SIGSTOP and SIGCONT) is not a stop: it is retried. A SIGINT
/// interrupts the wait too, and the retry then reports it as the termination request it is.
pub fn run_until_stopped<F>(
    waitset: &WaitSet<Ipc>,
    mut f: F,
) -> Result<WaitSetRunResult, iceoryx2::waitset::WaitSetRunError>
where
    F: FnMut(WaitSetAttachmentId<Ipc>) -> CallbackProgression,
{
    loop {
        match waitset.wait_and_process(&mut f)? {
            WaitSetRunResult::Interrupt => continue,
            other => return Ok(other),
        }
    }
}
