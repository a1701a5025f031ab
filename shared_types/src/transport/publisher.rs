//! [`ContractPublisher`]: publishes validated, sequence-stamped samples and notifies them.

use core::time::Duration;
use std::time::Instant;

use iceoryx2::port::notifier::{Notifier, NotifierNotifyError};
use iceoryx2::port::publisher::Publisher;

use super::{Ipc, TransportError};
use crate::Payload;

/// What [`ContractPublisher::publish`] did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Published {
    /// The sequence number the sample got.
    pub sequence: u64,
    /// Subscribers the sample was delivered to.
    pub subscribers: usize,
    /// The notification came later than the service's deadline (it was delivered anyway).
    pub missed_deadline: bool,
    /// How long notifying the listeners took. Waking a listener asleep on another core can
    /// cost the publisher far more than writing and sending the sample (README, "Latency
    /// benchmarks"), so the processes count it apart.
    pub notify: Duration,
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
    /// The ports [`super::IpcNode::publisher`] made; nothing sent yet.
    pub(crate) fn new(publisher: Publisher<Ipc, T, ()>, notifier: Notifier<Ipc>) -> Self {
        Self {
            publisher,
            notifier,
            sequence: 0,
            missed_deadlines: 0,
        }
    }

    /// Validates `payload`, stamps `header.sequence` (this publisher's counter, from 1), writes
    /// it into shared memory, sends it and notifies [`Notification::Sample`]. An invalid
    /// payload is never sent. A missed deadline is counted and reported, not an error.
    ///
    /// [`Notification::Sample`]: crate::Notification::Sample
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
        let notifying = Instant::now();
        let missed_deadline = self.heartbeat()?;
        Ok(Published {
            sequence,
            subscribers,
            missed_deadline,
            notify: notifying.elapsed(),
        })
    }

    /// Notifies [`Notification::Sample`](crate::Notification::Sample) without a sample: a
    /// keep-alive within the deadline.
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
