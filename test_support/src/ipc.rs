//! Unique IPC names per test.

use std::sync::atomic::{AtomicU32, Ordering};
use std::time::Duration;

use shared_types::transport::IpcConfig;
use shared_types::{Prefix, MAX_PREFIX_LEN};

static COUNTER: AtomicU32 = AtomicU32::new(0);

fn next() -> u32 {
    COUNTER.fetch_add(1, Ordering::Relaxed)
}

fn sanitize(text: &str, max: usize) -> String {
    text.chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .take(max)
        .collect()
}

/// A run prefix no other test (nor a parallel run of the same test) uses:
/// `it-{test}-{pid}-{n}`.
pub fn unique_prefix(test: &str) -> Prefix {
    let tail = format!("-{}-{}", std::process::id(), next());
    let room = MAX_PREFIX_LEN - 3 - tail.len();
    let text = format!("it-{}{tail}", sanitize(test, room));
    // Only A-Z a-z 0-9 _ - are used and the length is bounded: always valid.
    Prefix::new(&text).unwrap_or_default()
}

/// An iceoryx2 domain (resource prefix) of its own: `vgtt{pid}x{n}_`. Nodes in it see no
/// node of any other domain, so dead-node cleanup in a test is deterministic.
pub fn unique_domain() -> String {
    format!("vgtt{}x{}_", std::process::id(), next())
}

/// A configuration with a unique prefix (default iceoryx2 domain).
pub fn test_config(test: &str, period: Duration) -> IpcConfig {
    IpcConfig::new(unique_prefix(test), period).expect("a positive period")
}

/// A run in an iceoryx2 domain of its own. iceoryx2 keeps a 16-byte management segment per
/// domain in `/dev/shm` after its last node is gone; dropping this guard removes the files of
/// this (unique) domain, so repeated test runs leave nothing behind. Declare it before the
/// nodes so it is dropped after them.
pub struct IsolatedDomain {
    config: IpcConfig,
    domain: String,
}

impl IsolatedDomain {
    /// A unique prefix in a unique domain.
    pub fn new(test: &str, period: Duration) -> Self {
        let domain = unique_domain();
        let config = test_config(test, period)
            .with_domain(&domain)
            .expect("a valid domain name");
        Self { config, domain }
    }

    /// The run's configuration.
    pub fn config(&self) -> &IpcConfig {
        &self.config
    }
}

impl Drop for IsolatedDomain {
    fn drop(&mut self) {
        let Ok(entries) = std::fs::read_dir("/dev/shm") else {
            return;
        };
        for entry in entries.flatten() {
            if entry
                .file_name()
                .to_string_lossy()
                .starts_with(&self.domain)
            {
                let _ = std::fs::remove_file(entry.path());
            }
        }
    }
}

/// A command running the `ipc_probe` binary at `exe` (an integration test passes
/// `env!("CARGO_BIN_EXE_ipc_probe")`) in `config`'s run: prefix, domain and period.
pub fn probe_command(exe: &str, config: &IpcConfig) -> std::process::Command {
    let mut cmd = std::process::Command::new(exe);
    cmd.arg("--prefix")
        .arg(config.prefix().as_str())
        .arg("--period-ms")
        .arg(config.period().as_millis().to_string());
    if let Some(domain) = config.domain() {
        cmd.arg("--domain").arg(domain);
    }
    cmd
}
