//! [`EventListener`] (the events of a service, counted by kind) and [`EmergencyStopNotifier`].

use core::time::Duration;

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::prelude::*;

use super::{Ipc, TransportError};
use crate::{Notification, ServiceId};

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
    /// `listener` on the event service of `service`.
    pub(crate) fn new(listener: Listener<Ipc>, service: ServiceId) -> Self {
        Self { listener, service }
    }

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

/// A notifier on the `estop` event service.
#[derive(Debug)]
pub struct EmergencyStopNotifier {
    notifier: Notifier<Ipc>,
}

impl EmergencyStopNotifier {
    /// `notifier` on the `estop` event service.
    pub(crate) fn new(notifier: Notifier<Ipc>) -> Self {
        Self { notifier }
    }

    /// Notifies [`Notification::EmergencyStop`] to every listener; returns how many.
    pub fn trigger(&self) -> Result<usize, TransportError> {
        self.notifier.notify().map_err(TransportError::Notify)
    }
}
