//! [`CheckpointBoard`]: the simulator's checkpoint on an iceoryx2 blackboard.
//!
//! A publish-subscribe sample lives in its publisher's shared memory and goes with it; a
//! blackboard's values belong to the service, which lives while any node of the run holds
//! it. The simulator writes its [`SimulatorCheckpoint`] there after every step; the
//! supervisor and the proxy hold the board open, so a simulator started after one died
//! finds the last checkpoint ([`CheckpointBoard::read`]) and goes on from it.
//!
//! iceoryx2 lets one writer hold an entry at a time and does not release a dead writer's
//! hold on it: [`CheckpointBoard::write`] therefore takes the entry for the write alone
//! (microseconds), so a simulator killed at any other moment leaves the entry free for the
//! next.

use std::format;
use std::string::String;

use iceoryx2::port::writer::Writer;
use iceoryx2::prelude::*;
use iceoryx2::service::builder::blackboard::{BlackboardCreateError, BlackboardOpenError};
use iceoryx2::service::port_factory::blackboard::PortFactory as BlackboardFactory;

use super::node::version_attribute;
use super::node::version_verifier;
use super::{Ipc, TransportError};
use crate::{Payload, SimulatorCheckpoint};

/// The one key of the board.
const KEY: u64 = 0;
/// Processes that may hold the board open at once.
const MAX_NODES: usize = 16;
/// Readers at once (the simulator at its start, tools).
const MAX_READERS: usize = 8;

/// The checkpoint blackboard of a run.
pub struct CheckpointBoard {
    name: String,
    service: BlackboardFactory<Ipc, u64>,
    writer: Option<Writer<Ipc, u64>>,
}

impl core::fmt::Debug for CheckpointBoard {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("CheckpointBoard")
            .field("name", &self.name)
            .finish_non_exhaustive()
    }
}

impl CheckpointBoard {
    pub(crate) fn open_or_create(node: &Node<Ipc>, name: String) -> Result<Self, TransportError> {
        let fail = |reason: String| TransportError::Checkpoint {
            name: name.clone(),
            reason,
        };
        let service_name = ServiceName::new(&name).map_err(|_| TransportError::Name {
            kind: "service",
            name: name.clone(),
        })?;
        let (key, value) = version_attribute()?;
        let specifier = AttributeSpecifier::new().define(&key, &value)?;
        let verifier = version_verifier()?;
        let board = |service| Self {
            name: name.clone(),
            service,
            writer: None,
        };
        // Two processes may race to create it: the loser opens what the winner made.
        for _ in 0..50 {
            let opened = node
                .service_builder(&service_name)
                .blackboard_opener::<u64>()
                .max_readers(MAX_READERS)
                .max_nodes(MAX_NODES)
                .open_with_attributes(&verifier);
            match opened {
                Ok(service) => return Ok(board(service)),
                Err(
                    BlackboardOpenError::DoesNotExist | BlackboardOpenError::IsMarkedForDestruction,
                ) => {}
                Err(e) => return Err(fail(format!("{e:?}"))),
            }
            let created = node
                .service_builder(&service_name)
                .blackboard_creator::<u64>()
                .max_readers(MAX_READERS)
                .max_nodes(MAX_NODES)
                .add::<SimulatorCheckpoint>(KEY, SimulatorCheckpoint::EMPTY)
                .create_with_attributes(&specifier);
            match created {
                Ok(service) => return Ok(board(service)),
                Err(
                    BlackboardCreateError::AlreadyExists
                    | BlackboardCreateError::IsBeingCreatedByAnotherInstance,
                ) => std::thread::sleep(core::time::Duration::from_millis(10)),
                Err(e) => return Err(fail(format!("{e:?}"))),
            }
        }
        Err(fail("neither opened nor created in 50 attempts".into()))
    }

    /// The checkpoint on the board, if a simulator of this run wrote a valid one.
    pub fn read(&self) -> Result<Option<SimulatorCheckpoint>, TransportError> {
        let fail = |reason: String| TransportError::Checkpoint {
            name: self.name.clone(),
            reason,
        };
        let reader = self
            .service
            .reader_builder()
            .create()
            .map_err(|e| fail(format!("{e:?}")))?;
        let entry = reader
            .entry::<SimulatorCheckpoint>(&KEY)
            .map_err(|e| fail(format!("{e:?}")))?;
        let value = *entry.get();
        Ok(value.validate().is_ok().then_some(value))
    }

    /// Writes `checkpoint` (validated first). The first write makes this process the board's
    /// one writer; another live writer makes it fail.
    pub fn write(&mut self, checkpoint: &SimulatorCheckpoint) -> Result<(), TransportError> {
        checkpoint
            .validate()
            .map_err(|error| TransportError::InvalidOutgoing {
                service: crate::ServiceId::SimulatorCheckpoint,
                error,
            })?;
        if self.writer.is_none() {
            let w =
                self.service
                    .writer_builder()
                    .create()
                    .map_err(|e| TransportError::Checkpoint {
                        name: self.name.clone(),
                        reason: format!("{e:?}"),
                    })?;
            self.writer = Some(w);
        }
        let Some(writer) = &self.writer else {
            return Ok(());
        };
        let entry =
            writer
                .entry::<SimulatorCheckpoint>(&KEY)
                .map_err(|e| TransportError::Checkpoint {
                    name: self.name.clone(),
                    reason: format!("{e:?}"),
                })?;
        entry.update_with_copy(*checkpoint);
        Ok(())
    }
}
