//! The header every payload starts with.

use iceoryx2_bb_derive_macros::{PlainOldDataWithoutPadding, ZeroCopySend, Zeroable};
use iceoryx2_bb_elementary_traits::plain_old_data_without_padding::PlainOldDataWithoutPadding;
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;
use iceoryx2_bb_elementary_traits::zeroable::Zeroable;

use crate::{ContractError, PayloadId, CONTRACT_VERSION};

/// The first 32 bytes of every payload.
///
/// | offset | size | field      |
/// |-------:|-----:|------------|
/// | 0      | 4    | `version`  |
/// | 4      | 4    | `payload`  |
/// | 8      | 8    | `sequence` |
/// | 16     | 8    | `step`     |
/// | 24     | 8    | `stamp_ns` |
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend, Zeroable, PlainOldDataWithoutPadding)]
#[type_name("vgt::Header")]
#[repr(C)]
pub struct Header {
    /// [`CONTRACT_VERSION`] of the writer.
    pub version: u32,
    /// The [`PayloadId`] of the payload this header starts (raw).
    pub payload: u32,
    /// The publisher's own sample counter: 1 for its first sample, +1 per sample. Set by
    /// `transport::ContractPublisher::publish`; a gap or a step back means lost samples or a
    /// restarted publisher.
    pub sequence: u64,
    /// The control step the payload is about (each payload's docs say which step).
    pub step: u64,
    /// When the payload was written: `CLOCK_MONOTONIC` in nanoseconds (the same clock in every
    /// process of the host).
    pub stamp_ns: u64,
}

impl Header {
    /// A header of the current contract version for payload `id`, with sequence 0 (the
    /// publisher sets it).
    pub const fn new(id: PayloadId, step: u64, stamp_ns: u64) -> Self {
        Self {
            version: CONTRACT_VERSION,
            payload: id.raw(),
            sequence: 0,
            step,
            stamp_ns,
        }
    }

    /// The header's payload id, checked.
    pub const fn payload_id(&self) -> Result<PayloadId, ContractError> {
        PayloadId::from_raw(self.payload)
    }

    /// Checks the version and that the header belongs to payload `expected`.
    pub const fn validate(&self, expected: PayloadId) -> Result<(), ContractError> {
        if self.version != CONTRACT_VERSION {
            return Err(ContractError::WrongVersion {
                found: self.version,
                expected: CONTRACT_VERSION,
            });
        }
        if self.payload != expected.raw() {
            return Err(ContractError::WrongPayload {
                found: self.payload,
                expected: expected.raw(),
            });
        }
        Ok(())
    }
}
