//! [`ContractSubscriber`]: hands out validated samples (from the publisher of its role, when
//! it has one: `authority`) and counts what it saw.

use core::cell::{Cell, RefCell};
use core::marker::PhantomData;
use core::time::Duration;

use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;

use super::authority::{Authority, Decision, Origin};
use super::{EventListener, Events, Ipc, PubSubFactory, Sample, TransportError};
use crate::Payload;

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
    /// Samples refused because they did not come from the publisher of the subscriber's role
    /// ([`TransportError::ForeignPublisher`]).
    pub foreign: u64,
    /// Times the subscriber bound to a publisher of its role (1 after the first sample; +1
    /// for each restarted peer).
    pub bindings: u64,
}

/// A subscriber of payload `T` and the listener for its service's events.
#[derive(Debug)]
pub struct ContractSubscriber<T: Payload> {
    subscriber: Subscriber<Ipc, T, ()>,
    listener: EventListener,
    service: PubSubFactory<T>,
    authority: Option<RefCell<Authority>>,
    stats: Cell<SubscriberStats>,
    _payload: PhantomData<T>,
}

impl<T: Payload> ContractSubscriber<T> {
    /// The ports [`super::IpcNode::subscriber`] made; nothing received yet.
    pub(crate) fn new(
        subscriber: Subscriber<Ipc, T, ()>,
        listener: EventListener,
        service: PubSubFactory<T>,
        authority: Option<Authority>,
    ) -> Self {
        Self {
            subscriber,
            listener,
            service,
            authority: authority.map(RefCell::new),
            stats: Cell::new(SubscriberStats::default()),
            _payload: PhantomData,
        }
    }

    /// The next sample, validated (and, for a subscriber of a role, from the publisher of
    /// that role). `Ok(None)`: nothing pending. A sample that breaks the contract is dropped,
    /// counted and returned as [`TransportError::Contract`]; one from another publisher as
    /// [`TransportError::ForeignPublisher`]; the next call goes on with the following sample.
    pub fn receive(&self) -> Result<Option<Sample<T>>, TransportError> {
        let Some(sample) = self.subscriber.receive()? else {
            return Ok(None);
        };
        let mut stats = self.stats.get();
        if let Some(authority) = &self.authority {
            let origin = Origin {
                publisher: sample.header().publisher_id(),
                node: sample.header().node_id(),
            };
            let decision = authority.borrow_mut().check(origin, &self.service);
            match decision {
                Decision::Bound => {}
                Decision::NewlyBound => {
                    stats.bindings = stats.bindings.saturating_add(1);
                    // A new publisher counts from 1: no gap.
                    stats.last_sequence = None;
                }
                Decision::Refused(refusal) => {
                    stats.foreign = stats.foreign.saturating_add(1);
                    self.stats.set(stats);
                    return Err(TransportError::ForeignPublisher {
                        service: T::SERVICE,
                        role: authority.borrow().role(),
                        refusal,
                    });
                }
            }
        }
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
                Err(
                    e @ (TransportError::Contract { .. } | TransportError::ForeignPublisher { .. }),
                ) => last_error = Some(e),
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

    /// The publisher this subscriber of a role is bound to (`None`: no role, or no sample of
    /// it yet).
    pub fn bound_to(&self) -> Option<Origin> {
        self.authority.as_ref().and_then(|a| a.borrow().bound())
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
