//! The services' static configuration (QoS).
//!
//! iceoryx2 stores a service's static configuration when the first process creates it and
//! checks it when another process opens it: a smaller capacity (publishers, subscribers,
//! nodes, buffer, history), another overflow behaviour, other notifier events or another
//! deadline make the open fail. These values are therefore part of the contract; change them
//! only together with [`crate::CONTRACT_VERSION`].

use core::time::Duration;

use crate::{Notification, ServiceId};

/// How many control periods a periodic peer may stay silent before its listeners see a missed
/// deadline (`docs/model.md`, "Control period and timing": a silent peer means hold within two
/// periods).
pub const DEADLINE_PERIODS: u32 = 2;

/// A publish-subscribe service's static configuration (plus the publisher port's loan limit).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PubSubQos {
    /// `max_publishers`
    pub max_publishers: usize,
    /// `max_subscribers`
    pub max_subscribers: usize,
    /// `max_nodes`
    pub max_nodes: usize,
    /// `history_size`: samples a late subscriber receives on connecting.
    pub history_size: usize,
    /// `subscriber_max_buffer_size`: samples queued per subscriber.
    pub subscriber_max_buffer_size: usize,
    /// `subscriber_max_borrowed_samples`: samples a subscriber may hold at once.
    pub subscriber_max_borrowed_samples: usize,
    /// `enable_safe_overflow`: a full subscriber buffer drops its oldest sample; a publisher
    /// never blocks on a slow subscriber.
    pub enable_safe_overflow: bool,
    /// The publisher port's `max_loaned_samples` (not part of the static configuration).
    pub publisher_max_loaned_samples: usize,
}

/// An event service's deadline.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Deadline {
    /// No deadline (sporadic events).
    None,
    /// A notification at least every this many control periods.
    Periods(u32),
}

impl Deadline {
    /// The deadline for a control period, `None` when there is none (or the period is zero).
    pub const fn duration(self, period: Duration) -> Option<Duration> {
        match self {
            Deadline::None => None,
            Deadline::Periods(n) => match period.checked_mul(n) {
                Some(d) if !d.is_zero() => Some(d),
                _ => None,
            },
        }
    }
}

/// An event service's static configuration.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EventQos {
    /// `max_notifiers`
    pub max_notifiers: usize,
    /// `max_listeners`
    pub max_listeners: usize,
    /// `max_nodes`
    pub max_nodes: usize,
    /// `event_id_max_value`
    pub event_id_max_value: usize,
    /// `deadline`, relative to the control period.
    pub deadline: Deadline,
    /// `notifier_created_event`
    pub notifier_created_event: Notification,
    /// `notifier_dropped_event`
    pub notifier_dropped_event: Notification,
    /// `notifier_dead_event`
    pub notifier_dead_event: Notification,
}

const MAX_NODES: usize = 16;

/// A service's configuration with these capacities (the rest is common to every service).
const fn sporadic(
    max_publishers: usize,
    max_subscribers: usize,
    history_size: usize,
    subscriber_max_buffer_size: usize,
) -> PubSubQos {
    PubSubQos {
        max_publishers,
        max_subscribers,
        max_nodes: MAX_NODES,
        history_size,
        subscriber_max_buffer_size,
        subscriber_max_borrowed_samples: 2,
        enable_safe_overflow: true,
        publisher_max_loaned_samples: 2,
    }
}

/// A periodic service's: exactly one publisher, the process of its role (a second process
/// cannot even create a publisher on it: iceoryx2 refuses it at open, and a subscriber checks
/// every sample's origin besides: `transport`, docs/ipc.md "Who may publish"), eight
/// subscribers.
const fn periodic(history_size: usize, subscriber_max_buffer_size: usize) -> PubSubQos {
    sporadic(1, 8, history_size, subscriber_max_buffer_size)
}

pub(crate) const fn pubsub(service: ServiceId) -> Option<PubSubQos> {
    match service {
        // Late joiners (a restarted simulator, `vgt status`) get the latest state at once.
        ServiceId::ActuatorState => Some(periodic(1, 64)),
        // Commands are never replayed to a restarted peer: no history.
        ServiceId::JointRates => Some(periodic(0, 64)),
        ServiceId::Verdict => Some(periodic(0, 64)),
        ServiceId::SupervisorStatus => Some(periodic(1, 4)),
        ServiceId::GroundTruth => Some(periodic(1, 16)),
        // Any tool may send a request: more publishers; a reset is never replayed.
        ServiceId::Control => Some(sporadic(8, 4, 0, 8)),
        // One launcher per run; a tool that joins late gets the run's settings at once.
        ServiceId::RunInfo => Some(sporadic(1, 8, 1, 2)),
        // Any tool may ask; only the launcher (which owns the emulator's input) listens. A
        // fault is never replayed to a late joiner.
        ServiceId::FaultRequest => Some(sporadic(8, 4, 0, 8)),
        ServiceId::EmergencyStop | ServiceId::SimulatorCheckpoint => None,
    }
}

pub(crate) const fn event(service: ServiceId) -> EventQos {
    let (max_notifiers, max_listeners, deadline) = match service {
        ServiceId::ActuatorState
        | ServiceId::JointRates
        | ServiceId::Verdict
        | ServiceId::SupervisorStatus => (1, 8, Deadline::Periods(DEADLINE_PERIODS)),
        ServiceId::GroundTruth | ServiceId::SimulatorCheckpoint => (1, 8, Deadline::None),
        ServiceId::Control => (8, 4, Deadline::None),
        ServiceId::EmergencyStop => (8, 8, Deadline::None),
        // Sporadic: no deadline, so a tool opens them whatever the run's period.
        ServiceId::RunInfo => (1, 8, Deadline::None),
        ServiceId::FaultRequest => (8, 4, Deadline::None),
    };
    EventQos {
        max_notifiers,
        max_listeners,
        max_nodes: MAX_NODES,
        event_id_max_value: Notification::MAX_ID,
        deadline,
        notifier_created_event: Notification::PortCreated,
        notifier_dropped_event: Notification::PortDropped,
        notifier_dead_event: Notification::PeerDied,
    }
}
