//! Service names: `{prefix}/{service}`.
//!
//! The run prefix keeps parallel runs and tests apart: two processes talk only when they use the
//! same prefix. It comes from configuration, the command line or the environment variable
//! [`PREFIX_ENV`]; the default is [`DEFAULT_PREFIX`].

use core::fmt;

use crate::{qos, EventQos, PubSubQos};

/// The default run prefix.
pub const DEFAULT_PREFIX: &str = "vgt";
/// The environment variable that overrides the run prefix.
pub const PREFIX_ENV: &str = "VGT_IPC_PREFIX";
/// The longest accepted prefix, bytes.
pub const MAX_PREFIX_LEN: usize = 64;

/// Why a prefix was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PrefixError {
    /// The prefix is empty.
    Empty,
    /// The prefix is longer than [`MAX_PREFIX_LEN`] bytes.
    TooLong {
        /// Its length.
        len: usize,
    },
    /// A byte outside `A-Z a-z 0-9 _ - .` and the separator `/`.
    BadCharacter {
        /// The byte's position.
        position: usize,
    },
    /// A `/` at the start or the end, or two in a row.
    BadSeparator,
}

impl fmt::Display for PrefixError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::Empty => f.write_str("the IPC prefix is empty"),
            Self::TooLong { len } => write!(
                f,
                "the IPC prefix is {len} bytes long, at most {MAX_PREFIX_LEN} are allowed"
            ),
            Self::BadCharacter { position } => write!(
                f,
                "the IPC prefix has a character other than A-Z a-z 0-9 _ - . / at byte {position}"
            ),
            Self::BadSeparator => {
                f.write_str("the IPC prefix starts or ends with '/' or has an empty segment")
            }
        }
    }
}

impl core::error::Error for PrefixError {}

/// A validated run prefix (a fixed-capacity string, no heap).
#[derive(Clone, Copy, PartialEq, Eq, Hash)]
pub struct Prefix {
    bytes: [u8; MAX_PREFIX_LEN],
    len: u8,
}

impl Prefix {
    /// Validates `text` as a prefix.
    pub const fn new(text: &str) -> Result<Self, PrefixError> {
        let src = text.as_bytes();
        if src.is_empty() {
            return Err(PrefixError::Empty);
        }
        if src.len() > MAX_PREFIX_LEN {
            return Err(PrefixError::TooLong { len: src.len() });
        }
        let mut bytes = [0u8; MAX_PREFIX_LEN];
        let mut i = 0;
        while i < src.len() {
            let b = src[i];
            let ok = b.is_ascii_alphanumeric() || b == b'_' || b == b'-' || b == b'.';
            if b == b'/' {
                if i == 0 || i + 1 == src.len() || src[i - 1] == b'/' {
                    return Err(PrefixError::BadSeparator);
                }
            } else if !ok {
                return Err(PrefixError::BadCharacter { position: i });
            }
            bytes[i] = b;
            i += 1;
        }
        Ok(Self {
            bytes,
            len: src.len() as u8,
        })
    }

    /// The default prefix, [`DEFAULT_PREFIX`] (checked at compile time).
    pub const DEFAULT: Self = match Self::new(DEFAULT_PREFIX) {
        Ok(p) => p,
        Err(_) => panic!("DEFAULT_PREFIX must be a valid prefix"),
    };

    /// The prefix as text.
    pub fn as_str(&self) -> &str {
        // Only ASCII bytes are ever stored, so this cannot fail.
        core::str::from_utf8(&self.bytes[..self.len as usize]).unwrap_or(DEFAULT_PREFIX)
    }
}

impl Default for Prefix {
    fn default() -> Self {
        Self::DEFAULT
    }
}

impl fmt::Debug for Prefix {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "Prefix({:?})", self.as_str())
    }
}

impl fmt::Display for Prefix {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl core::str::FromStr for Prefix {
    type Err = PrefixError;
    fn from_str(s: &str) -> Result<Self, PrefixError> {
        Self::new(s)
    }
}

/// The contract's services. Each has an event service of the same name; all but
/// [`ServiceId::EmergencyStop`] also have a publish-subscribe service of that name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ServiceId {
    /// `{prefix}/actuator_state`: [`crate::ActuatorState`], proxy → all.
    ActuatorState,
    /// `{prefix}/joint_rates`: [`crate::JointRates`], simulator → supervisor (and tools).
    JointRates,
    /// `{prefix}/verdict`: [`crate::Verdict`], supervisor → proxy (and tools).
    Verdict,
    /// `{prefix}/supervisor_status`: [`crate::SupervisorStatus`], supervisor → tools.
    SupervisorStatus,
    /// `{prefix}/ground_truth`: [`crate::GroundTruth`], emulator → recorder.
    GroundTruth,
    /// `{prefix}/control`: [`crate::Control`], tools → supervisor (and proxy).
    Control,
    /// `{prefix}/estop`: event only, [`crate::Notification::EmergencyStop`], anyone → all.
    EmergencyStop,
    /// `{prefix}/run_info`: [`crate::RunInfo`], launcher → tools (`vgt status`, `vgt inject`).
    RunInfo,
    /// `{prefix}/fault_request`: [`crate::FaultRequest`], tools (`vgt inject`) → launcher.
    FaultRequest,
    /// `{prefix}/simulator_checkpoint`: an iceoryx2 *blackboard* (not publish-subscribe, not
    /// in [`ServiceId::ALL`]) holding the simulator's [`crate::SimulatorCheckpoint`]; the
    /// supervisor and the proxy keep it open, so it outlives a simulator that dies.
    SimulatorCheckpoint,
}

impl ServiceId {
    /// Every publish-subscribe and event service (the blackboard
    /// [`ServiceId::SimulatorCheckpoint`] is not one).
    pub const ALL: [ServiceId; 9] = [
        Self::ActuatorState,
        Self::JointRates,
        Self::Verdict,
        Self::SupervisorStatus,
        Self::GroundTruth,
        Self::Control,
        Self::EmergencyStop,
        Self::RunInfo,
        Self::FaultRequest,
    ];

    /// The part after `{prefix}/`.
    pub const fn suffix(self) -> &'static str {
        match self {
            Self::ActuatorState => "actuator_state",
            Self::JointRates => "joint_rates",
            Self::Verdict => "verdict",
            Self::SupervisorStatus => "supervisor_status",
            Self::GroundTruth => "ground_truth",
            Self::Control => "control",
            Self::EmergencyStop => "estop",
            Self::RunInfo => "run_info",
            Self::FaultRequest => "fault_request",
            Self::SimulatorCheckpoint => "simulator_checkpoint",
        }
    }

    /// Writes `{prefix}/{suffix}`.
    pub fn write_name(self, prefix: &Prefix, out: &mut impl fmt::Write) -> fmt::Result {
        out.write_str(prefix.as_str())?;
        out.write_char('/')?;
        out.write_str(self.suffix())
    }

    /// The publish-subscribe service's static configuration, `None` for event-only services.
    pub const fn pubsub_qos(self) -> Option<PubSubQos> {
        qos::pubsub(self)
    }

    /// The event service's static configuration.
    pub const fn event_qos(self) -> EventQos {
        qos::event(self)
    }
}

impl fmt::Display for ServiceId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.suffix())
    }
}
