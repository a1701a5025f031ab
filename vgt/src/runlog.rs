//! What a run log says about itself: the `# key: value` metadata lines that open it
//! (`controller::record` documents the keys), written the same by `vgt launch` and
//! `vgt simulate`, and the rig file's identity (its absolute path and SHA-256) that the
//! metadata and the launched run's `RunInfo` carry.

use controller::record::Recorder;
use sha2::{Digest, Sha256};
use shared_types::{Reasons, ScenarioStage, VerdictKind, CONTRACT_VERSION};
use std::fs::File;
use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

/// The rig a run uses: the file as given (made absolute), or the embedded paper rig.
#[derive(Clone, Debug)]
pub struct RigSource {
    /// The rig file; `None`: the embedded paper rig.
    pub path: Option<PathBuf>,
    /// SHA-256 of the file's bytes (of the embedded text for the embedded rig).
    pub sha256: [u8; 32],
}

impl RigSource {
    /// Identifies the rig file `path` (or the embedded rig).
    pub fn of(path: Option<&Path>) -> Result<Self, String> {
        let Some(p) = path else {
            return Ok(Self {
                path: None,
                sha256: Sha256::digest(controller::rig::PAPER_RIG_TOML.as_bytes()).into(),
            });
        };
        let bytes = std::fs::read(p).map_err(|e| format!("rig file {}: {e}", p.display()))?;
        let abs = std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf());
        Ok(Self {
            path: Some(abs),
            sha256: Sha256::digest(&bytes).into(),
        })
    }

    /// The path as text, or `embedded paper rig`.
    pub fn describe(&self) -> String {
        self.path
            .as_ref()
            .map_or_else(|| "embedded paper rig".into(), |p| p.display().to_string())
    }

    /// The hash in hexadecimal.
    pub fn sha256_hex(&self) -> String {
        hex(&self.sha256)
    }
}

/// This software's name and version, `vgt X.Y.Z`.
pub fn software() -> String {
    format!("vgt {}", env!("CARGO_PKG_VERSION"))
}

/// Bytes as lower-case hexadecimal.
pub fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// Now, ns since the Unix epoch (`CLOCK_REALTIME`).
pub fn unix_now_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}

/// `unix_ns` as an RFC 3339 UTC time, to the millisecond.
pub fn utc(unix_ns: u64) -> String {
    humantime::format_rfc3339_millis(UNIX_EPOCH + std::time::Duration::from_nanos(unix_ns))
        .to_string()
}

/// The `truth` metadata: `what` the truth is and the rig file of its structure where it is
/// not the run's own (a model-error run).
pub fn truth(what: &str, truth_rig: Option<&RigSource>) -> String {
    match truth_rig {
        Some(r) => format!(
            "{what}, its structure from {} (sha256 {})",
            r.describe(),
            r.sha256_hex()
        ),
        None => format!("{what}, on the run's rig"),
    }
}

/// A launched run's line and place: its line speed, its bus and its IPC names.
pub struct LaunchMeta<'a> {
    /// Line speed, bits/s.
    pub baud: u32,
    /// What the bus is, e.g. `rig emulator on /dev/pts/4` or `/dev/ttyUSB0`.
    pub bus: &'a str,
    /// The run's prefix.
    pub prefix: &'a str,
    /// The run's iceoryx2 domain, if not the default.
    pub domain: Option<&'a str>,
}

/// What the metadata is made from.
pub struct Meta<'a> {
    /// `vgt launch` or `vgt simulate`.
    pub writer: &'a str,
    /// The scenario's name.
    pub scenario: &'a str,
    /// The `--scenario` argument (a shipped name or a file).
    pub scenario_source: &'a str,
    /// The rig.
    pub rig: &'a RigSource,
    /// The rig's control period, s.
    pub period_s: f64,
    /// The time scale (a launched run; offline runs have none).
    pub time_scale: Option<f64>,
    /// The launched run's line and place.
    pub launch: Option<LaunchMeta<'a>>,
    /// When the run started, ns since the Unix epoch.
    pub started_unix_ns: u64,
    /// What the run's truth is (the node and `true_*` columns): the plant, the emulator's
    /// ground truth, or none.
    pub truth: String,
}

/// `name code, name code, ...` of contract codes.
fn codes<T: Copy>(all: &[T], code: impl Fn(T) -> u32, name: impl Fn(T) -> &'static str) -> String {
    all.iter()
        .map(|&v| format!("{} {}", code(v), name(v)))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The metadata lines, in order.
pub fn metadata(m: &Meta<'_>) -> Vec<(&'static str, String)> {
    let mut out = vec![
        ("format", "vgt-run-log 3".to_string()),
        ("writer", m.writer.to_string()),
        ("scenario", m.scenario.to_string()),
        ("scenario_source", m.scenario_source.to_string()),
        ("rig", m.rig.describe()),
        ("rig_sha256", m.rig.sha256_hex()),
        ("period_s", m.period_s.to_string()),
        ("truth", m.truth.clone()),
    ];
    if let Some(scale) = m.time_scale {
        out.push(("time_scale", scale.to_string()));
        out.push(("wall_period_s", (m.period_s / scale).to_string()));
    }
    if let Some(l) = &m.launch {
        out.push(("line_speed_baud", l.baud.to_string()));
        out.push(("bus", l.bus.to_string()));
        out.push(("prefix", l.prefix.to_string()));
        out.push((
            "domain",
            l.domain.unwrap_or("(iceoryx2 default)").to_string(),
        ));
    }
    out.extend([
        ("software_version", software()),
        ("contract_version", CONTRACT_VERSION.to_string()),
        ("started_utc", utc(m.started_unix_ns)),
        (
            "stage_codes",
            codes(
                ScenarioStage::ALL,
                ScenarioStage::raw,
                ScenarioStage::as_str,
            ),
        ),
        (
            "verdict_codes",
            format!(
                "0 none, {}",
                codes(VerdictKind::ALL, VerdictKind::raw, VerdictKind::as_str)
            ),
        ),
        (
            "reason_bits",
            Reasons::NAMED
                .iter()
                .map(|(bit, name)| format!("{} {name}", bit.bits().trailing_zeros()))
                .collect::<Vec<_>>()
                .join(", "),
        ),
    ]);
    out
}

/// Creates the log file at `path` with its metadata and header, refusing with a message that
/// names the path and why (a missing folder, no permission, a directory). Unbuffered: every
/// row is one `write` and on disk (in the page cache) when it returns, so a writer killed at
/// any moment leaves complete rows only.
pub fn create(path: &Path, bays: usize, meta: &Meta<'_>) -> Result<Recorder<File>, String> {
    let why = |e: std::io::Error| {
        let folder = path.parent().filter(|p| !p.as_os_str().is_empty());
        match (e.kind(), folder) {
            (std::io::ErrorKind::NotFound, Some(f)) if !f.exists() => {
                format!("the folder {} does not exist", f.display())
            }
            _ => e.to_string(),
        }
    };
    let file = File::create(path)
        .map_err(|e| format!("--record {}: cannot create it: {}", path.display(), why(e)))?;
    Recorder::with_metadata(file, bays, &metadata(meta))
        .map_err(|e| format!("--record {}: cannot write it: {e}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn utc_formats_known_instants() {
        assert_eq!(utc(0), "1970-01-01T00:00:00.000Z");
        // 2000-02-29 12:34:56.789 UTC, a leap day.
        assert_eq!(utc(951_827_696_789_000_000), "2000-02-29T12:34:56.789Z");
        assert_eq!(utc(1_735_689_600_000_000_000), "2025-01-01T00:00:00.000Z");
    }

    #[test]
    fn the_codes_are_the_contracts() {
        let m = metadata(&Meta {
            writer: "vgt simulate",
            scenario: "docking",
            scenario_source: "docking",
            rig: &RigSource::of(None).unwrap(),
            period_s: 0.25,
            time_scale: None,
            launch: None,
            started_unix_ns: 0,
            truth: "the plant".into(),
        });
        let get = |k: &str| m.iter().find(|(key, _)| *key == k).unwrap().1.clone();
        assert_eq!(
            get("stage_codes"),
            "1 idle, 2 approach, 3 docking, 4 docked, 5 aborted"
        );
        assert!(get("verdict_codes").starts_with("0 none, 1 approved, 2 scaled, 3 held"));
        assert!(get("reason_bits")
            .ends_with("17 latched, 18 foreign_publisher, 19 latch_timeout, 20 restarted"));
        assert_eq!(get("rig_sha256").len(), 64);
    }
}
