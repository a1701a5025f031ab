//! [`monotonic_ns`]: the contract's clock.

use iceoryx2_bb_posix::clock::{ClockType, Time};

use super::TransportError;

/// `CLOCK_MONOTONIC` in nanoseconds, the clock of [`crate::Header::stamp_ns`].
pub fn monotonic_ns() -> Result<u64, TransportError> {
    let now = Time::now_with_clock(ClockType::Monotonic).map_err(|_| TransportError::Clock)?;
    Ok(now
        .seconds()
        .saturating_mul(1_000_000_000)
        .saturating_add(u64::from(now.nanoseconds())))
}
