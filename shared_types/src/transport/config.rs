//! [`IpcConfig`]: what a process needs to join a run, from its command line and the
//! environment ([`PREFIX_ENV`], [`DOMAIN_ENV`], [`IOX2_CONFIG_ENV`]), and the iceoryx2
//! configuration made from it.

use core::time::Duration;
use std::path::Path;
use std::string::{String, ToString};

use iceoryx2::prelude::*;

use super::TransportError;
use crate::{Prefix, ServiceId, DEFAULT_PREFIX, PREFIX_ENV};

/// The environment variable naming an iceoryx2 domain (its resource prefix, `global.prefix`).
/// Processes in different domains never see each other's nodes or services.
pub const DOMAIN_ENV: &str = "VGT_IPC_DOMAIN";

/// The environment variable naming an iceoryx2 configuration file (iceoryx2's TOML format,
/// loaded with `Config::from_file`; keys it leaves out keep iceoryx2's defaults).
///
/// Unset or empty, the default: iceoryx2 is configured in code, from iceoryx2's defaults
/// (`Config::default()`); no configuration file is searched for, iceoryx2's global
/// configuration is never read, and iceoryx2's warning "No config file was loaded" never comes.
/// A file that cannot be read or parsed is a [`TransportError::IceoryxConfig`], never silently
/// replaced by the defaults. In both cases a domain ([`DOMAIN_ENV`], `--domain`) replaces the
/// `global.prefix`. Every process of a run must use the same configuration.
pub const IOX2_CONFIG_ENV: &str = "VGT_IOX2_CONFIG";

fn env_var(name: &'static str) -> Result<Option<String>, TransportError> {
    match std::env::var(name) {
        Ok(v) if v.is_empty() => Ok(None),
        Ok(v) => Ok(Some(v)),
        Err(std::env::VarError::NotPresent) => Ok(None),
        Err(std::env::VarError::NotUnicode(_)) => Err(TransportError::EnvNotUnicode(name)),
    }
}

/// The run prefix from [`PREFIX_ENV`], or [`DEFAULT_PREFIX`] when it is unset or empty. An
/// invalid value is an error, never silently replaced.
pub fn prefix_from_env() -> Result<Prefix, TransportError> {
    match env_var(PREFIX_ENV)? {
        Some(v) => Ok(Prefix::new(&v)?),
        None => Ok(Prefix::new(DEFAULT_PREFIX)?),
    }
}

/// What a process needs to join a run.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct IpcConfig {
    prefix: Prefix,
    domain: Option<String>,
    period: Duration,
    observer: bool,
}

impl IpcConfig {
    /// A configuration for run `prefix` with control period `period` (wall clock: it sets the
    /// event deadlines, which must be the same in every process of the run).
    pub fn new(prefix: Prefix, period: Duration) -> Result<Self, TransportError> {
        if period.is_zero() {
            return Err(TransportError::ZeroPeriod);
        }
        Ok(Self {
            prefix,
            domain: None,
            period,
            observer: false,
        })
    }

    /// Prefix from [`PREFIX_ENV`] (default [`DEFAULT_PREFIX`]), domain from [`DOMAIN_ENV`]
    /// (default: iceoryx2's own).
    pub fn from_env(period: Duration) -> Result<Self, TransportError> {
        let config = Self::new(prefix_from_env()?, period)?;
        match env_var(DOMAIN_ENV)? {
            Some(domain) => config.with_domain(&domain),
            None => Ok(config),
        }
    }

    /// A process's configuration from its command line: `prefix` and `domain` when given,
    /// else as [`IpcConfig::from_env`].
    pub fn from_args(
        prefix: Option<&str>,
        domain: Option<&str>,
        period: Duration,
    ) -> Result<Self, TransportError> {
        let mut config = match prefix {
            Some(p) => Self::new(Prefix::new(p)?, period)?,
            None => Self::new(prefix_from_env()?, period)?,
        };
        let domain = match domain {
            Some(d) => Some(d.to_string()),
            None => env_var(DOMAIN_ENV)?,
        };
        if let Some(d) = domain {
            config = config.with_domain(&d)?;
        }
        Ok(config)
    }

    /// Puts the run into its own iceoryx2 domain (iceoryx2's `global.prefix`): its nodes and
    /// services are invisible to every other domain, stale-node cleanup included.
    pub fn with_domain(mut self, domain: &str) -> Result<Self, TransportError> {
        if FileName::new(domain.as_bytes()).is_err() {
            return Err(TransportError::Name {
                kind: "domain",
                name: domain.to_string(),
            });
        }
        self.domain = Some(domain.to_string());
        Ok(self)
    }

    /// An observer of the run (`vgt status`, `vgt reset`, ...): its node only *opens* the
    /// run's services, never creates one, and states no deadline, so it joins a run whatever
    /// the run's period (read it from a service, [`EventListener::deadline`]), and a tool
    /// started before the run can never create a service the run then fails to open. Opening
    /// a service no process of the run created yet fails (`DoesNotExist`).
    ///
    /// [`EventListener::deadline`]: super::EventListener::deadline
    #[must_use]
    pub fn observer(mut self) -> Self {
        self.observer = true;
        self
    }

    /// True for an [observer](Self::observer).
    pub fn is_observer(&self) -> bool {
        self.observer
    }

    /// The run prefix.
    pub fn prefix(&self) -> &Prefix {
        &self.prefix
    }

    /// The iceoryx2 domain, if not the default one.
    pub fn domain(&self) -> Option<&str> {
        self.domain.as_deref()
    }

    /// The control period (an [observer](Self::observer)'s is not used for any service).
    pub fn period(&self) -> Duration {
        self.period
    }

    /// `{prefix}/{service}`.
    pub fn service_name(&self, service: ServiceId) -> String {
        let mut name = String::new();
        // Writing into a String cannot fail.
        let _ = service.write_name(&self.prefix, &mut name);
        name
    }

    /// The event deadline of `service` for this period.
    pub fn deadline(&self, service: ServiceId) -> Option<Duration> {
        service.event_qos().deadline.duration(self.period)
    }

    /// The iceoryx2 configuration of this process: [`IpcConfig::iceoryx_config_from`] the file
    /// named by [`IOX2_CONFIG_ENV`], or from iceoryx2's defaults when it is unset or empty.
    /// [`IpcNode::create`](super::IpcNode::create), [`remove_dead_nodes`](super::remove_dead_nodes)
    /// and [`list_nodes`](super::list_nodes) all use it.
    pub fn iceoryx_config(&self) -> Result<Config, TransportError> {
        let file = env_var(IOX2_CONFIG_ENV)?;
        self.iceoryx_config_from(file.as_deref().map(Path::new))
    }

    /// The iceoryx2 configuration loaded from `file` (iceoryx2's TOML format,
    /// `Config::from_file`), or iceoryx2's defaults (`Config::default()`) when `None`, with the
    /// domain, if any, as `global.prefix`. Neither the environment nor iceoryx2's global
    /// configuration is read.
    pub fn iceoryx_config_from(&self, file: Option<&Path>) -> Result<Config, TransportError> {
        let mut config = match file {
            Some(path) => load_iceoryx_config(path)?,
            None => Config::default(),
        };
        if let Some(domain) = &self.domain {
            config.global.prefix =
                FileName::new(domain.as_bytes()).map_err(|_| TransportError::Name {
                    kind: "domain",
                    name: domain.clone(),
                })?;
        }
        Ok(config)
    }
}

/// iceoryx2's `Config::from_file`, its failures naming `path`.
fn load_iceoryx_config(path: &Path) -> Result<Config, TransportError> {
    let file = path
        .to_str()
        .and_then(|p| FilePath::new(p.as_bytes()).ok())
        .ok_or_else(|| TransportError::Name {
            kind: "iceoryx2 configuration file",
            name: path.display().to_string(),
        })?;
    Config::from_file(&file).map_err(|source| TransportError::IceoryxConfig {
        path: path.to_path_buf(),
        source,
    })
}
