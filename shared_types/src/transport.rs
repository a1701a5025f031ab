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
//! - [`IpcNode::estop_notifier`] / [`IpcNode::estop_listener`]: the `estop` event service.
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

extern crate std;

use core::cell::Cell;
use core::marker::PhantomData;
use core::time::Duration;
use std::string::{String, ToString};
use std::vec::Vec;

use iceoryx2::node::{NodeListFailure, NodeView};
use iceoryx2::port::listener::{Listener, ListenerCreateError, ListenerWaitError};
use iceoryx2::port::notifier::{Notifier, NotifierCreateError, NotifierNotifyError};
use iceoryx2::port::publisher::{Publisher, PublisherCreateError};
use iceoryx2::port::subscriber::{Subscriber, SubscriberCreateError};
use iceoryx2::port::{LoanError, ReceiveError, SendError};
use iceoryx2::prelude::*;
use iceoryx2::service::attribute::{AttributeDefinitionError, AttributeKey, AttributeValue};
use iceoryx2::service::builder::event::EventOpenOrCreateError;
use iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenOrCreateError;
use iceoryx2::service::port_factory::{event, publish_subscribe};
use iceoryx2::waitset::{WaitSetAttachmentError, WaitSetCreateError};
use iceoryx2_bb_posix::clock::{ClockType, Time};

use crate::{
    ContractError, Notification, Payload, Prefix, PrefixError, ServiceId, CONTRACT_VERSION,
    CONTRACT_VERSION_ATTRIBUTE, DEFAULT_PREFIX, PREFIX_ENV,
};

pub use iceoryx2;

/// The iceoryx2 service variant the contract uses: inter-process, shared memory.
pub type Ipc = ipc::Service;
/// A received, validated sample (zero copy: it borrows the publisher's shared memory).
pub type Sample<T> = iceoryx2::sample::Sample<Ipc, T, ()>;
/// A publish-subscribe service of the contract.
pub type PubSubFactory<T> = publish_subscribe::PortFactory<Ipc, T, ()>;
/// An event service of the contract.
pub type EventFactory = event::PortFactory<Ipc>;

/// The environment variable naming an iceoryx2 domain (its resource prefix, `global.prefix`).
/// Processes in different domains never see each other's nodes or services.
pub const DOMAIN_ENV: &str = "VGT_IPC_DOMAIN";

/// Everything that can go wrong on the transport side.
#[derive(Debug, thiserror::Error)]
pub enum TransportError {
    /// The run prefix is invalid.
    #[error("invalid IPC prefix: {0}")]
    Prefix(#[from] PrefixError),
    /// An environment variable is set but not valid UTF-8.
    #[error("the environment variable {0} is not valid UTF-8")]
    EnvNotUnicode(&'static str),
    /// The control period is zero.
    #[error("the control period must be positive")]
    ZeroPeriod,
    /// A name iceoryx2 refused (service, node, domain, attribute).
    #[error("iceoryx2 refused the {kind} name {name:?}")]
    Name {
        /// What kind of name.
        kind: &'static str,
        /// The name.
        name: String,
    },
    /// The node could not be created.
    #[error("cannot create the iceoryx2 node {name:?}: {source}")]
    Node {
        /// The node's name.
        name: String,
        /// iceoryx2's reason.
        source: iceoryx2::node::NodeCreationFailure,
    },
    /// A publish-subscribe service could not be opened or created (often: another process
    /// created it with another contract version or QoS).
    #[error("cannot open or create the publish-subscribe service {name:?}: {source}")]
    PubSubService {
        /// The service name.
        name: String,
        /// iceoryx2's reason.
        source: PublishSubscribeOpenOrCreateError,
    },
    /// An event service could not be opened or created (often: another deadline or QoS).
    #[error("cannot open or create the event service {name:?}: {source}")]
    EventService {
        /// The service name.
        name: String,
        /// iceoryx2's reason.
        source: EventOpenOrCreateError,
    },
    /// The contract-version attribute could not be built.
    #[error("cannot build the service attributes: {0}")]
    Attribute(#[from] AttributeDefinitionError),
    /// A publisher could not be created (e.g. the service's `max_publishers` is reached).
    #[error("cannot create a publisher on {name:?}: {source}")]
    Publisher {
        /// The service name.
        name: String,
        /// iceoryx2's reason.
        source: PublisherCreateError,
    },
    /// A subscriber could not be created.
    #[error("cannot create a subscriber on {name:?}: {source}")]
    Subscriber {
        /// The service name.
        name: String,
        /// iceoryx2's reason.
        source: SubscriberCreateError,
    },
    /// A notifier could not be created.
    #[error("cannot create a notifier on {name:?}: {source}")]
    Notifier {
        /// The service name.
        name: String,
        /// iceoryx2's reason.
        source: NotifierCreateError,
    },
    /// A listener could not be created.
    #[error("cannot create a listener on {name:?}: {source}")]
    Listener {
        /// The service name.
        name: String,
        /// iceoryx2's reason.
        source: ListenerCreateError,
    },
    /// No sample could be loaned from the publisher's shared memory.
    #[error("cannot loan a sample: {0}")]
    Loan(#[from] LoanError),
    /// A sample could not be sent.
    #[error("cannot send a sample: {0}")]
    Send(#[from] SendError),
    /// A notification could not be sent.
    #[error("cannot notify: {0}")]
    Notify(NotifierNotifyError),
    /// A sample could not be received.
    #[error("cannot receive a sample: {0}")]
    Receive(#[from] ReceiveError),
    /// Waiting on a listener failed.
    #[error("cannot take events: {0}")]
    ListenerWait(#[from] ListenerWaitError),
    /// The node list could not be read.
    #[error("cannot list the iceoryx2 nodes: {0}")]
    NodeList(#[from] NodeListFailure),
    /// The WaitSet could not be created.
    #[error("cannot create a WaitSet: {0}")]
    WaitSet(#[from] WaitSetCreateError),
    /// Something could not be attached to a WaitSet.
    #[error("cannot attach to the WaitSet: {0}")]
    Attach(#[from] WaitSetAttachmentError),
    /// The monotonic clock could not be read.
    #[error("cannot read the monotonic clock")]
    Clock,
    /// A payload about to be published breaks the contract (nothing was sent).
    #[error("refusing to publish an invalid {service} payload: {error}")]
    InvalidOutgoing {
        /// The service.
        service: ServiceId,
        /// The broken rule.
        error: ContractError,
    },
    /// A received payload breaks the contract (the sample was dropped).
    #[error("received an invalid {service} payload: {error}")]
    Contract {
        /// The service.
        service: ServiceId,
        /// The broken rule.
        error: ContractError,
    },
}

impl TransportError {
    /// The contract rule a received payload broke, if that is what this error is.
    pub fn contract_violation(&self) -> Option<ContractError> {
        match self {
            Self::Contract { error, .. } => Some(*error),
            _ => None,
        }
    }
}

/// `CLOCK_MONOTONIC` in nanoseconds, the clock of [`crate::Header::stamp_ns`].
pub fn monotonic_ns() -> Result<u64, TransportError> {
    let now = Time::now_with_clock(ClockType::Monotonic).map_err(|_| TransportError::Clock)?;
    Ok(now
        .seconds()
        .saturating_mul(1_000_000_000)
        .saturating_add(u64::from(now.nanoseconds())))
}

fn env_var(name: &'static str) -> Result<Option<String>, TransportError> {
    match std::env::var(name) {
        Ok(v) if v.is_empty() => Ok(None),
        Ok(v) => Ok(Some(v)),
        Err(std::env::VarError::NotPresent) => Ok(None),
        Err(std::env::VarError::NotUnicode(_)) => Err(TransportError::EnvNotUnicode(name)),
    }
}

/// The run prefix from [`PREFIX_ENV`], or [`DEFAULT_PREFIX`] when it is unset or empty. An
/// invalid value is an error, never silently replaced.
pub fn prefix_from_env() -> Result<Prefix, TransportError> {
    match env_var(PREFIX_ENV)? {
        Some(v) => Ok(Prefix::new(&v)?),
        None => Ok(Prefix::new(DEFAULT_PREFIX)?),
    }
}

/// What a process needs to join a run.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct IpcConfig {
    prefix: Prefix,
    domain: Option<String>,
    period: Duration,
}

impl IpcConfig {
    /// A configuration for run `prefix` with control period `period` (wall clock: it sets the
    /// event deadlines, which must be the same in every process of the run).
    pub fn new(prefix: Prefix, period: Duration) -> Result<Self, TransportError> {
        if period.is_zero() {
            return Err(TransportError::ZeroPeriod);
        }
        Ok(Self {
            prefix,
            domain: None,
            period,
        })
    }

    /// Prefix from [`PREFIX_ENV`] (default [`DEFAULT_PREFIX`]), domain from [`DOMAIN_ENV`]
    /// (default: iceoryx2's own).
    pub fn from_env(period: Duration) -> Result<Self, TransportError> {
        let config = Self::new(prefix_from_env()?, period)?;
        match env_var(DOMAIN_ENV)? {
            Some(domain) => config.with_domain(&domain),
            None => Ok(config),
        }
    }

    /// A process's configuration from its command line: `prefix` and `domain` when given,
    /// else as [`IpcConfig::from_env`].
    pub fn from_args(
        prefix: Option<&str>,
        domain: Option<&str>,
        period: Duration,
    ) -> Result<Self, TransportError> {
        let mut config = match prefix {
            Some(p) => Self::new(Prefix::new(p)?, period)?,
            None => Self::new(prefix_from_env()?, period)?,
        };
        let domain = match domain {
            Some(d) => Some(d.to_string()),
            None => env_var(DOMAIN_ENV)?,
        };
        if let Some(d) = domain {
            config = config.with_domain(&d)?;
        }
        Ok(config)
    }

    /// Puts the run into its own iceoryx2 domain (iceoryx2's `global.prefix`): its nodes and
    /// services are invisible to every other domain, stale-node cleanup included.
    pub fn with_domain(mut self, domain: &str) -> Result<Self, TransportError> {
        if FileName::new(domain.as_bytes()).is_err() {
            return Err(TransportError::Name {
                kind: "domain",
                name: domain.to_string(),
            });
        }
        self.domain = Some(domain.to_string());
        Ok(self)
    }

    /// The run prefix.
    pub fn prefix(&self) -> &Prefix {
        &self.prefix
    }

    /// The iceoryx2 domain, if not the default one.
    pub fn domain(&self) -> Option<&str> {
        self.domain.as_deref()
    }

    /// The control period.
    pub fn period(&self) -> Duration {
        self.period
    }

    /// `{prefix}/{service}`.
    pub fn service_name(&self, service: ServiceId) -> String {
        let mut name = String::new();
        // Writing into a String cannot fail.
        let _ = service.write_name(&self.prefix, &mut name);
        name
    }

    /// The event deadline of `service` for this period.
    pub fn deadline(&self, service: ServiceId) -> Option<Duration> {
        service.event_qos().deadline.duration(self.period)
    }

    /// The iceoryx2 configuration: the global one (iceoryx2's config file or defaults) with
    /// the domain applied.
    pub fn iceoryx_config(&self) -> Result<Config, TransportError> {
        let mut config = Config::global_config().clone();
        if let Some(domain) = &self.domain {
            config.global.prefix =
                FileName::new(domain.as_bytes()).map_err(|_| TransportError::Name {
                    kind: "domain",
                    name: domain.clone(),
                })?;
        }
        Ok(config)
    }
}

fn service_name(name: &str) -> Result<ServiceName, TransportError> {
    ServiceName::new(name).map_err(|_| TransportError::Name {
        kind: "service",
        name: name.to_string(),
    })
}

fn version_verifier() -> Result<AttributeVerifier, TransportError> {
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
    /// Creates the node `{prefix}/{role}`. With iceoryx2's default configuration this also
    /// removes the stale resources of dead nodes (`cleanup_dead_nodes_on_creation`).
    /// SIGINT/SIGTERM are caught: WaitSets and `Node::wait` return, so the process can stop
    /// cleanly.
    pub fn create(config: &IpcConfig, role: &str) -> Result<Self, TransportError> {
        let name = std::format!("{}/{}", config.prefix, role);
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
    /// and version attribute.
    pub fn pubsub<T: Payload>(&self) -> Result<PubSubFactory<T>, TransportError> {
        let name = self.config.service_name(T::SERVICE);
        let Some(qos) = T::SERVICE.pubsub_qos() else {
            // Every payload's service has a publish-subscribe part (checked by a test).
            return Err(TransportError::Name {
                kind: "publish-subscribe service",
                name,
            });
        };
        self.node
            .service_builder(&service_name(&name)?)
            .publish_subscribe::<T>()
            .max_publishers(qos.max_publishers)
            .max_subscribers(qos.max_subscribers)
            .max_nodes(qos.max_nodes)
            .history_size(qos.history_size)
            .subscriber_max_buffer_size(qos.subscriber_max_buffer_size)
            .subscriber_max_borrowed_samples(qos.subscriber_max_borrowed_samples)
            .enable_safe_overflow(qos.enable_safe_overflow)
            .open_or_create_with_attributes(&version_verifier()?)
            .map_err(|source| TransportError::PubSubService { name, source })
    }

    /// Opens (or creates) the event service of `service` with the contract's QoS, deadline and
    /// version attribute.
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
        let builder = match qos.deadline.duration(self.config.period) {
            Some(deadline) => builder.deadline(deadline),
            None => builder.disable_deadline(),
        };
        builder
            .open_or_create_with_attributes(&version_verifier()?)
            .map_err(|source| TransportError::EventService { name, source })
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
        Ok(ContractPublisher {
            publisher,
            notifier,
            sequence: 0,
            missed_deadlines: 0,
        })
    }

    /// A subscriber of `T` with its listener.
    pub fn subscriber<T: Payload>(&self) -> Result<ContractSubscriber<T>, TransportError> {
        let name = self.config.service_name(T::SERVICE);
        // The listener first: no notification of a sample the subscriber receives is lost.
        let listener = self.listener(T::SERVICE)?;
        let subscriber = self
            .pubsub::<T>()?
            .subscriber_builder()
            .create()
            .map_err(|source| TransportError::Subscriber { name, source })?;
        Ok(ContractSubscriber {
            subscriber,
            listener,
            stats: Cell::new(SubscriberStats::default()),
            _payload: PhantomData,
        })
    }

    /// A listener on the event service of `service`.
    pub fn listener(&self, service: ServiceId) -> Result<EventListener, TransportError> {
        let name = self.config.service_name(service);
        let listener = self
            .event(service)?
            .listener_builder()
            .create()
            .map_err(|source| TransportError::Listener { name, source })?;
        Ok(EventListener { listener, service })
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
        Ok(EmergencyStopNotifier { notifier })
    }

    /// A listener on the `estop` event service (attach it with `attach_notification`).
    pub fn estop_listener(&self) -> Result<EventListener, TransportError> {
        self.listener(ServiceId::EmergencyStop)
    }

    /// A WaitSet that returns on SIGINT/SIGTERM.
    pub fn waitset(&self) -> Result<WaitSet<Ipc>, TransportError> {
        Ok(WaitSetBuilder::new()
            .signal_handling_mode(SignalHandlingMode::HandleTerminationRequests)
            .create::<Ipc>()?)
    }

    /// [`remove_dead_nodes`] in this node's domain.
    pub fn remove_dead_nodes(
        &self,
        scope: CleanupScope<'_>,
    ) -> Result<CleanupReport, TransportError> {
        remove_dead_nodes(&self.config, scope)
    }

    /// [`list_nodes`] in this node's domain.
    pub fn list_nodes(&self, scope: CleanupScope<'_>) -> Result<Vec<NodeInfo>, TransportError> {
        list_nodes(&self.config, scope)
    }
}

/// What [`ContractPublisher::publish`] did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Published {
    /// The sequence number the sample got.
    pub sequence: u64,
    /// Subscribers the sample was delivered to.
    pub subscribers: usize,
    /// The notification came later than the service's deadline (it was delivered anyway).
    pub missed_deadline: bool,
}

/// A publisher of payload `T` and the notifier that announces each sample.
#[derive(Debug)]
pub struct ContractPublisher<T: Payload> {
    publisher: Publisher<Ipc, T, ()>,
    notifier: Notifier<Ipc>,
    sequence: u64,
    missed_deadlines: u64,
}

impl<T: Payload> ContractPublisher<T> {
    /// Validates `payload`, stamps `header.sequence` (this publisher's counter, from 1), writes
    /// it into shared memory, sends it and notifies [`Notification::Sample`]. An invalid
    /// payload is never sent. A missed deadline is counted and reported, not an error.
    pub fn publish(&mut self, payload: &T) -> Result<Published, TransportError> {
        payload
            .validate()
            .map_err(|error| TransportError::InvalidOutgoing {
                service: T::SERVICE,
                error,
            })?;
        let sequence = self.sequence.wrapping_add(1);
        let mut value = *payload;
        value.header_mut().sequence = sequence;
        let sample = self.publisher.loan_uninit()?.write_payload(value);
        let subscribers = sample.send()?;
        self.sequence = sequence;
        let missed_deadline = match self.notifier.notify() {
            Ok(_) => false,
            Err(NotifierNotifyError::MissedDeadline) => {
                self.missed_deadlines = self.missed_deadlines.saturating_add(1);
                true
            }
            Err(e) => return Err(TransportError::Notify(e)),
        };
        Ok(Published {
            sequence,
            subscribers,
            missed_deadline,
        })
    }

    /// Notifies [`Notification::Sample`] without a sample: a keep-alive within the deadline.
    pub fn heartbeat(&mut self) -> Result<bool, TransportError> {
        match self.notifier.notify() {
            Ok(_) => Ok(false),
            Err(NotifierNotifyError::MissedDeadline) => {
                self.missed_deadlines = self.missed_deadlines.saturating_add(1);
                Ok(true)
            }
            Err(e) => Err(TransportError::Notify(e)),
        }
    }

    /// The last sequence number sent (0 before the first sample).
    pub fn sequence(&self) -> u64 {
        self.sequence
    }

    /// Notifications sent after the service's deadline had passed.
    pub fn missed_deadlines(&self) -> u64 {
        self.missed_deadlines
    }

    /// The underlying iceoryx2 publisher.
    pub fn publisher(&self) -> &Publisher<Ipc, T, ()> {
        &self.publisher
    }
}

/// Events taken from a listener, counted by kind.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Events {
    /// [`Notification::Sample`]
    pub samples: u64,
    /// [`Notification::PortCreated`]
    pub ports_created: u64,
    /// [`Notification::PortDropped`]
    pub ports_dropped: u64,
    /// [`Notification::PeerDied`]
    pub peers_died: u64,
    /// [`Notification::EmergencyStop`]
    pub emergency_stops: u64,
    /// Event ids the contract does not define.
    pub unknown: u64,
}

impl Events {
    /// No event at all.
    pub fn is_empty(&self) -> bool {
        *self == Self::default()
    }
}

/// A listener on one of the contract's event services.
#[derive(Debug)]
pub struct EventListener {
    listener: Listener<Ipc>,
    service: ServiceId,
}

impl EventListener {
    /// Takes every pending event without blocking. Call it whenever a WaitSet reports this
    /// listener, or the WaitSet wakes again at once.
    pub fn take_events(&self) -> Result<Events, TransportError> {
        let mut events = Events::default();
        self.listener.try_wait(|activation| {
            let n = activation.count.max(1);
            match Notification::from_event_id(activation.id.as_value()) {
                Ok(Notification::Sample) => events.samples += n,
                Ok(Notification::PortCreated) => events.ports_created += n,
                Ok(Notification::PortDropped) => events.ports_dropped += n,
                Ok(Notification::PeerDied) => events.peers_died += n,
                Ok(Notification::EmergencyStop) => events.emergency_stops += n,
                Err(_) => events.unknown += n,
            }
        })?;
        Ok(events)
    }

    /// The service's deadline, if it has one.
    pub fn deadline(&self) -> Option<Duration> {
        self.listener.deadline()
    }

    /// The service it listens on.
    pub fn service(&self) -> ServiceId {
        self.service
    }

    /// The underlying iceoryx2 listener.
    pub fn listener(&self) -> &Listener<Ipc> {
        &self.listener
    }

    /// Attaches to `waitset`: with the service's deadline if it has one (the WaitSet then
    /// reports a missed deadline when no event came in time), as a plain notification
    /// otherwise.
    pub fn attach_to<'w, 'a>(
        &'a self,
        waitset: &'w WaitSet<Ipc>,
    ) -> Result<WaitSetGuard<'w, 'a, Ipc>, TransportError> {
        Ok(match self.deadline() {
            Some(deadline) => waitset.attach_deadline(self, deadline)?,
            None => waitset.attach_notification(self)?,
        })
    }
}

impl FileDescriptorBased for EventListener {
    fn file_descriptor(&self) -> &FileDescriptor {
        self.listener.file_descriptor()
    }
}

impl SynchronousMultiplexing for EventListener {}

/// What a subscriber saw so far.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SubscriberStats {
    /// Valid samples handed out.
    pub received: u64,
    /// Samples dropped because they broke the contract.
    pub rejected: u64,
    /// Times the sequence number did not follow the previous one (lost samples, a restarted or
    /// a second publisher).
    pub gaps: u64,
    /// The last valid sample's sequence number.
    pub last_sequence: Option<u64>,
}

/// A subscriber of payload `T` and the listener for its service's events.
#[derive(Debug)]
pub struct ContractSubscriber<T: Payload> {
    subscriber: Subscriber<Ipc, T, ()>,
    listener: EventListener,
    stats: Cell<SubscriberStats>,
    _payload: PhantomData<T>,
}

impl<T: Payload> ContractSubscriber<T> {
    /// The next sample, validated. `Ok(None)`: nothing pending. A sample that breaks the
    /// contract is dropped, counted and returned as [`TransportError::Contract`]; the next
    /// call goes on with the following sample.
    pub fn receive(&self) -> Result<Option<Sample<T>>, TransportError> {
        let Some(sample) = self.subscriber.receive()? else {
            return Ok(None);
        };
        let mut stats = self.stats.get();
        if let Err(error) = sample.payload().validate() {
            stats.rejected = stats.rejected.saturating_add(1);
            self.stats.set(stats);
            return Err(TransportError::Contract {
                service: T::SERVICE,
                error,
            });
        }
        let sequence = sample.payload().header().sequence;
        if stats
            .last_sequence
            .is_some_and(|last| sequence != last.wrapping_add(1))
        {
            stats.gaps = stats.gaps.saturating_add(1);
        }
        stats.last_sequence = Some(sequence);
        stats.received = stats.received.saturating_add(1);
        self.stats.set(stats);
        Ok(Some(sample))
    }

    /// Takes every pending sample and returns a copy of the newest valid one (for consumers
    /// that only need the latest value). Invalid samples are counted and skipped; the
    /// newest one's error is returned only when no valid sample was pending.
    pub fn receive_latest(&self) -> Result<Option<T>, TransportError> {
        let mut latest = None;
        let mut last_error = None;
        loop {
            match self.receive() {
                Ok(Some(sample)) => latest = Some(*sample.payload()),
                Ok(None) => break,
                Err(e @ TransportError::Contract { .. }) => last_error = Some(e),
                Err(e) => return Err(e),
            }
        }
        match (latest, last_error) {
            (Some(v), _) => Ok(Some(v)),
            (None, Some(e)) => Err(e),
            (None, None) => Ok(None),
        }
    }

    /// Takes the pending events of the service (see [`EventListener::take_events`]).
    pub fn take_events(&self) -> Result<Events, TransportError> {
        self.listener.take_events()
    }

    /// The listener.
    pub fn events(&self) -> &EventListener {
        &self.listener
    }

    /// The service's deadline, if it has one.
    pub fn deadline(&self) -> Option<Duration> {
        self.listener.deadline()
    }

    /// Attaches the subscriber's listener to `waitset` (see [`EventListener::attach_to`]).
    pub fn attach_to<'w, 'a>(
        &'a self,
        waitset: &'w WaitSet<Ipc>,
    ) -> Result<WaitSetGuard<'w, 'a, Ipc>, TransportError> {
        self.listener.attach_to(waitset)
    }

    /// Counters.
    pub fn stats(&self) -> SubscriberStats {
        self.stats.get()
    }

    /// The underlying iceoryx2 subscriber.
    pub fn subscriber(&self) -> &Subscriber<Ipc, T, ()> {
        &self.subscriber
    }
}

impl<T: Payload> FileDescriptorBased for ContractSubscriber<T> {
    fn file_descriptor(&self) -> &FileDescriptor {
        self.listener.file_descriptor()
    }
}

impl<T: Payload> SynchronousMultiplexing for ContractSubscriber<T> {}

/// A notifier on the `estop` event service.
#[derive(Debug)]
pub struct EmergencyStopNotifier {
    notifier: Notifier<Ipc>,
}

impl EmergencyStopNotifier {
    /// Notifies [`Notification::EmergencyStop`] to every listener; returns how many.
    pub fn trigger(&self) -> Result<usize, TransportError> {
        self.notifier.notify().map_err(TransportError::Notify)
    }
}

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
/// a crashed process never blocks the next start.
pub fn remove_dead_nodes(
    config: &IpcConfig,
    scope: CleanupScope<'_>,
) -> Result<CleanupReport, TransportError> {
    let iox = config.iceoryx_config()?;
    let mut dead = Vec::new();
    Node::<Ipc>::list(&iox, |state| {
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

/// The nodes of `config`'s domain in `scope` (`vgt status`, peer liveness).
pub fn list_nodes(
    config: &IpcConfig,
    scope: CleanupScope<'_>,
) -> Result<Vec<NodeInfo>, TransportError> {
    let iox = config.iceoryx_config()?;
    let mut nodes = Vec::new();
    Node::<Ipc>::list(&iox, |state| {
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
