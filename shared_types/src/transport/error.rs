//! [`TransportError`]: everything that can go wrong on the transport side.

use std::path::PathBuf;
use std::string::String;

use iceoryx2::config::ConfigCreationError;

use iceoryx2::node::NodeListFailure;
use iceoryx2::port::listener::{ListenerCreateError, ListenerWaitError};
use iceoryx2::port::notifier::{NotifierCreateError, NotifierNotifyError};
use iceoryx2::port::publisher::PublisherCreateError;
use iceoryx2::port::subscriber::SubscriberCreateError;
use iceoryx2::port::{LoanError, ReceiveError, SendError};
use iceoryx2::service::attribute::AttributeDefinitionError;
use iceoryx2::service::builder::event::EventOpenOrCreateError;
use iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenOrCreateError;
use iceoryx2::waitset::{WaitSetAttachmentError, WaitSetCreateError};

use crate::{ContractError, PrefixError, ServiceId};

/// Everything that can go wrong on the transport side.
#[derive(Debug, thiserror::Error)]
pub enum TransportError {
    /// The run prefix is invalid.
    #[error("invalid IPC prefix: {0}")]
    Prefix(#[from] PrefixError),
    /// An environment variable is set but not valid UTF-8.
    #[error("the environment variable {0} is not valid UTF-8")]
    EnvNotUnicode(&'static str),
    /// The iceoryx2 configuration file ([`IOX2_CONFIG_ENV`](super::IOX2_CONFIG_ENV)) could not
    /// be loaded: missing, unreadable or not a valid iceoryx2 configuration.
    #[error("cannot load the iceoryx2 configuration file {path:?}: {source}")]
    IceoryxConfig {
        /// The file.
        path: PathBuf,
        /// iceoryx2's reason.
        source: ConfigCreationError,
    },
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
    /// A received sample came from a publisher other than the one of the subscriber's role
    /// (the sample was dropped): a second process claiming the role, or a stray one.
    #[error("refused a {service} sample from {refusal}: only the {role}'s are taken")]
    ForeignPublisher {
        /// The service.
        service: ServiceId,
        /// The role whose samples the subscriber takes.
        role: &'static str,
        /// Where the sample came from.
        refusal: super::Refusal,
    },
    /// The simulator's checkpoint blackboard could not be opened, created or written.
    #[error("simulator checkpoint {name:?}: {reason}")]
    Checkpoint {
        /// The blackboard's service name.
        name: String,
        /// iceoryx2's reason.
        reason: String,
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

    /// True when a service to open does not exist (an [observer](super::IpcConfig::observer)
    /// found no run, or not this part of it).
    pub fn service_missing(&self) -> bool {
        use iceoryx2::service::builder::event::EventOpenError;
        use iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenError;
        matches!(
            self,
            Self::PubSubService {
                source: PublishSubscribeOpenOrCreateError::PublishSubscribeOpenError(
                    PublishSubscribeOpenError::DoesNotExist
                ),
                ..
            } | Self::EventService {
                source: EventOpenOrCreateError::EventOpenError(EventOpenError::DoesNotExist),
                ..
            }
        )
    }

    /// Where a refused sample came from, if that is what this error is.
    pub fn foreign(&self) -> Option<&super::Refusal> {
        match self {
            Self::ForeignPublisher { refusal, .. } => Some(refusal),
            _ => None,
        }
    }
}
