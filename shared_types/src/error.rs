//! The contract's error type: small, `Copy`, no heap.

use core::fmt;

/// Why a payload (or a raw value read from shared memory) breaks the contract.
///
/// `field` names the payload field as spelled in Rust and in `docs/ipc.md`; `index` is the
/// array index for array fields (0 for scalars).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ContractError {
    /// The header carries another contract version.
    WrongVersion {
        /// The version found in the payload.
        found: u32,
        /// [`crate::CONTRACT_VERSION`].
        expected: u32,
    },
    /// The header's payload id is not the one of this payload type.
    WrongPayload {
        /// The raw id found.
        found: u32,
        /// The id this type carries.
        expected: u32,
    },
    /// A raw enum value that is not a variant.
    BadEnum {
        /// The enum's name.
        name: &'static str,
        /// The raw value found.
        value: u32,
    },
    /// A bit set with bits the contract does not define.
    UnknownBits {
        /// The field.
        field: &'static str,
        /// The undefined bits that were set.
        bits: u32,
    },
    /// A count outside its allowed range (or not a multiple it must be).
    CountOutOfRange {
        /// The field.
        field: &'static str,
        /// The value found.
        value: u32,
        /// The smallest allowed value.
        min: u32,
        /// The largest allowed value.
        max: u32,
    },
    /// A NaN or infinite floating-point value.
    NotFinite {
        /// The field.
        field: &'static str,
        /// The array index.
        index: u32,
    },
    /// A finite value outside its allowed range (a negative length, a scale above 1, ...).
    OutOfRange {
        /// The field.
        field: &'static str,
        /// The array index.
        index: u32,
    },
    /// An array entry beyond the payload's count that is not zero.
    UnusedNotZero {
        /// The field.
        field: &'static str,
        /// The array index.
        index: u32,
    },
    /// A reserved (explicit padding) field that is not zero.
    ReservedNotZero {
        /// The field.
        field: &'static str,
    },
    /// A text field that is not UTF-8 followed by zero bytes only.
    BadText {
        /// The field.
        field: &'static str,
    },
    /// Fields that contradict each other (e.g. an emergency-stop verdict with non-zero rates).
    Inconsistent {
        /// What contradicts what.
        what: &'static str,
    },
}

impl fmt::Display for ContractError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::WrongVersion { found, expected } => {
                write!(
                    f,
                    "contract version {found}, this process speaks {expected}"
                )
            }
            Self::WrongPayload { found, expected } => {
                write!(f, "payload id {found} where {expected} was expected")
            }
            Self::BadEnum { name, value } => write!(f, "{value} is not a valid {name}"),
            Self::UnknownBits { field, bits } => {
                write!(f, "{field} has undefined bits set: {bits:#010x}")
            }
            Self::CountOutOfRange {
                field,
                value,
                min,
                max,
            } => write!(
                f,
                "{field} = {value} is outside {min}..={max} (or not allowed)"
            ),
            Self::NotFinite { field, index } => write!(f, "{field}[{index}] is NaN or infinite"),
            Self::OutOfRange { field, index } => {
                write!(f, "{field}[{index}] is outside its allowed range")
            }
            Self::UnusedNotZero { field, index } => {
                write!(f, "{field}[{index}] is beyond the count but not zero")
            }
            Self::ReservedNotZero { field } => write!(f, "reserved field {field} is not zero"),
            Self::BadText { field } => {
                write!(f, "{field} is not UTF-8 text padded with zero bytes")
            }
            Self::Inconsistent { what } => write!(f, "inconsistent payload: {what}"),
        }
    }
}

impl core::error::Error for ContractError {}
