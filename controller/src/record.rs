//! The run log: one CSV row per control step, SI units, the same columns whether the
//! offline run or the process trio writes it.
//!
//! **Metadata.** The file opens with comment lines, `# key: value`, one per line, before the
//! column header: the log describes itself (a CSV reader skips them with its comment option,
//! e.g. pandas' `comment="#"`). The writers put there (see `vgt`'s `runlog` module):
//! `format` (`vgt-run-log 3`), `writer` (`vgt launch` or `vgt simulate`), `scenario` and
//! `scenario_source` (the name and the `--scenario` given), `rig` (the rig file, or `embedded
//! paper rig`) and `rig_sha256` (of its bytes), `period_s` (the rig's control period),
//! `truth` (what the node and truth columns are: the offline plant, the rig emulator's
//! ground truth, or none on real drives; with the truth's own rig file where it differs),
//! `time_scale`, `wall_period_s`, `line_speed_baud` and `bus` (launched runs),
//! `software_version`, `contract_version`, `started_utc` (RFC 3339), `prefix` and `domain`
//! (launched runs), and the codes of the columns below: `stage_codes`, `verdict_codes`,
//! `reason_bits`. [`Log::parse`] keeps them in [`Log::metadata`].
//!
//! **Columns**, in order: `t_s`, `stage`, `len_K_J_m` and `rate_K_J_m_per_s` for every
//! actuator (K = bay 1..N, J = 0..2), `node_P_J_{x,y,z}_m` for every node (P = plane 0..2N in
//! chain order), the docking plane's port (`port_{x,y,z}_m`, `port_axis_{x,y,z}`),
//! `pos_err_m`, `angle_err_rad`, `sigma_min`. Then: `sigma_min_fixed`, `manipulability`,
//! `speed_scale`, `locked_joints`, `clearance_m`, `verdict`, `reasons`, and the truth's
//! columns (NaN where a run has no truth, [`crate::judge`]): `truth_t_s`, `true_pos_err_m`,
//! `true_angle_err_rad`, `model_gap_m`. `pos_err_m` and `angle_err_rad` are the controller's
//! estimate; the node columns are the truth where there is one (the plant offline, the
//! emulator on the trio).
//!
//! `stage` is the IPC contract's `ScenarioStage` code ([`STAGE_IDLE`] 1 .. [`STAGE_ABORTED`]
//! 5, `docs/ipc.md`); `verdict` the contract's `VerdictKind` code of the supervisor's verdict
//! for the step, 0 when there was none ([`VERDICT_NONE`]: the offline run has no supervisor;
//! a launched run's first steps have no verdict yet); `reasons` its `Reasons` bits.
//! Numbers are written in Rust's shortest exact form, so a reader gets back the same f64.
//! A row is written with one `write` call, so a log cut short (the writer killed) ends with
//! complete rows only, given an unbuffered writer.

use crate::control::{Outcome, Stage};
use nalgebra::Vector3;
use shared_types::ScenarioStage;
use std::fmt::Write as _;
use std::io::{self, Write};

/// `stage`: no motion commanded yet (the contract's `ScenarioStage::Idle`).
pub const STAGE_IDLE: u8 = ScenarioStage::Idle.raw() as u8;
/// `stage`: stage 1, the approach without inverse kinematics.
pub const STAGE_APPROACH: u8 = ScenarioStage::Approach.raw() as u8;
/// `stage`: stage 2, docking under inverse kinematics.
pub const STAGE_DOCKING: u8 = ScenarioStage::Docking.raw() as u8;
/// `stage`: docked within tolerance (or the pattern completed).
pub const STAGE_DOCKED: u8 = ScenarioStage::Docked.raw() as u8;
/// `stage`: the scenario gave up.
pub const STAGE_ABORTED: u8 = ScenarioStage::Aborted.raw() as u8;
/// `verdict`: no supervisor verdict for the step.
pub const VERDICT_NONE: u8 = 0;

/// The `stage` code of a step of the controller in `stage`, finished with `finished`.
pub fn stage_code(stage: Stage, finished: Option<Outcome>) -> u8 {
    match (finished, stage) {
        (Some(o), _) if o.is_success() => STAGE_DOCKED,
        (Some(_), _) => STAGE_ABORTED,
        (None, Stage::Approach) => STAGE_APPROACH,
        (None, Stage::InverseKinematics) => STAGE_DOCKING,
    }
}

/// One row's values.
#[derive(Clone, Copy, Debug)]
pub struct Row<'a> {
    /// `t_s`: the start of the step, s since the run's start.
    pub t_s: f64,
    /// `stage`: the contract's scenario stage code ([`STAGE_IDLE`] ..= [`STAGE_ABORTED`],
    /// [`stage_code`]) the step's rates were planned in: the first docked row is the step
    /// the controller found itself docked at the start of (offline from its start, on the
    /// trio from its prediction of it).
    pub stage: u8,
    /// `len_K_J_m`: actuator lengths at the step's start, bay-major, m.
    pub lengths_m: &'a [f64],
    /// `rate_K_J_m_per_s`: the actuator rates commanded for the step, bay-major, m/s.
    pub rates_m_per_s: &'a [f64],
    /// `node_P_J_{x,y,z}_m`: every node, chain order (index 3p + j), inertial, m.
    pub nodes_m: &'a [Vector3<f64>],
    /// The docking plane's port (centre in m, unit approach axis), inertial; NaN columns
    /// when there is none.
    pub port: Option<(Vector3<f64>, Vector3<f64>)>,
    /// `pos_err_m`: largest centroid-to-port distance over the scenario's ports, m, by the
    /// controller's estimate.
    pub pos_err_m: f64,
    /// `angle_err_rad`: largest angle between an outward normal and its port's axis, rad, by
    /// the controller's estimate.
    pub angle_err_rad: f64,
    /// `sigma_min`: smallest singular value of the main task's generalized Jacobian, in
    /// actuator rates (infinite in stage 1).
    pub sigma_min: f64,
    /// `sigma_min_fixed`: the same for the fixed-base Jacobian (free endplane held).
    pub sigma_min_fixed: f64,
    /// `manipulability`: √det(J Jᵀ) of the main task's generalized Jacobian.
    pub manipulability: f64,
    /// `speed_scale`: the factor the rates were scaled by to the rated speed (1: none).
    pub speed_scale: f64,
    /// `locked_joints`: actuators held at a stroke limit this step.
    pub locked_joints: usize,
    /// `clearance_m`: smallest centroid-to-obstacle-surface distance, m (infinite without
    /// obstacles).
    pub clearance_m: f64,
    /// `verdict`: the supervisor's verdict for the step, the contract's `VerdictKind` code
    /// (1 approved, 2 scaled, 3 held, 4 emergency stop), [`VERDICT_NONE`] without one.
    pub verdict: u8,
    /// `reasons`: the verdict's `Reasons` bits (the contract's), 0 without a verdict.
    pub reasons: u32,
    /// `truth_t_s`: when the truth of the node columns was sampled, s on the truth's own
    /// clock (the step's start; NaN without a truth): true speeds are travel over its
    /// differences.
    pub truth_t_s: Option<f64>,
    /// `true_pos_err_m`, `true_angle_err_rad`: the same errors by the truth, m and rad (NaN
    /// without a truth).
    pub truth: Option<crate::judge::Errors>,
    /// `model_gap_m`: distance between the model's docking-plane centroid and the truth's,
    /// m (NaN without a truth or a docking port).
    pub model_gap_m: Option<f64>,
}

/// The header line (without newline) for N bays.
pub fn header(bays: usize) -> String {
    let mut h = String::from("t_s,stage");
    for k in 1..=bays {
        for j in 0..3 {
            let _ = write!(h, ",len_{k}_{j}_m");
        }
    }
    for k in 1..=bays {
        for j in 0..3 {
            let _ = write!(h, ",rate_{k}_{j}_m_per_s");
        }
    }
    for p in 0..=2 * bays {
        for j in 0..3 {
            for axis in ["x", "y", "z"] {
                let _ = write!(h, ",node_{p}_{j}_{axis}_m");
            }
        }
    }
    h.push_str(",port_x_m,port_y_m,port_z_m,port_axis_x,port_axis_y,port_axis_z");
    h.push_str(",pos_err_m,angle_err_rad,sigma_min");
    h.push_str(",sigma_min_fixed,manipulability,speed_scale,locked_joints,clearance_m");
    h.push_str(",verdict,reasons");
    h.push_str(",truth_t_s,true_pos_err_m,true_angle_err_rad,model_gap_m");
    h
}

/// Writes a CSV log: metadata and header first, then one line per row.
pub struct Recorder<W: Write> {
    out: W,
    line: String,
}

impl<W: Write> Recorder<W> {
    /// Starts a log for N bays without metadata.
    pub fn new(out: W, bays: usize) -> io::Result<Self> {
        Self::with_metadata(out, bays, &[])
    }

    /// Starts a log for N bays: a `# key: value` line per metadata entry (a newline in a
    /// value is written as a space), then the header.
    pub fn with_metadata(mut out: W, bays: usize, metadata: &[(&str, String)]) -> io::Result<Self> {
        let mut head = String::new();
        for (k, v) in metadata {
            let _ = writeln!(head, "# {k}: {}", v.replace(['\n', '\r'], " "));
        }
        let _ = writeln!(head, "{}", header(bays));
        out.write_all(head.as_bytes())?;
        out.flush()?;
        Ok(Self {
            out,
            line: String::with_capacity(16 * 1024),
        })
    }

    /// Appends one row.
    pub fn write(&mut self, row: &Row) -> io::Result<()> {
        let l = &mut self.line;
        l.clear();
        let _ = write!(l, "{},{}", row.t_s, row.stage);
        for v in row.lengths_m.iter().chain(row.rates_m_per_s) {
            let _ = write!(l, ",{v}");
        }
        for n in row.nodes_m {
            let _ = write!(l, ",{},{},{}", n.x, n.y, n.z);
        }
        let (c, a) = row
            .port
            .unwrap_or((Vector3::repeat(f64::NAN), Vector3::repeat(f64::NAN)));
        let _ = write!(l, ",{},{},{},{},{},{}", c.x, c.y, c.z, a.x, a.y, a.z);
        let _ = write!(
            l,
            ",{},{},{},{},{},{},{},{},{},{}",
            row.pos_err_m,
            row.angle_err_rad,
            row.sigma_min,
            row.sigma_min_fixed,
            row.manipulability,
            row.speed_scale,
            row.locked_joints,
            row.clearance_m,
            row.verdict,
            row.reasons
        );
        let t = row.truth.unwrap_or(crate::judge::Errors::UNKNOWN);
        let gap = row.model_gap_m.unwrap_or(f64::NAN);
        let truth_t = row.truth_t_s.unwrap_or(f64::NAN);
        let _ = write!(l, ",{truth_t},{},{},{gap}", t.position_m, t.angle_rad);
        l.push('\n');
        self.out.write_all(l.as_bytes())
    }

    /// Flushes and returns the writer.
    pub fn finish(mut self) -> io::Result<W> {
        self.out.flush()?;
        Ok(self.out)
    }
}

/// A log read back: its metadata, header and rows of numbers.
#[derive(Clone, Debug)]
pub struct Log {
    /// The `# key: value` lines before the header, in order.
    pub metadata: Vec<(String, String)>,
    /// The header's column names, in order ([`header`]).
    pub columns: Vec<String>,
    /// One entry per line after the header, one value per column (NaN and `inf` as
    /// written).
    pub rows: Vec<Vec<f64>>,
}

/// Why a log cannot be read.
#[derive(Debug, thiserror::Error)]
pub enum LogError {
    /// Not even a header line.
    #[error("log is empty")]
    Empty,
    /// A line that is not one number per column.
    #[error("log line {line}: {reason}")]
    Line {
        /// 1-based line number in the file (the header is line 1).
        line: usize,
        /// What is wrong with it.
        reason: String,
    },
    /// A column the reader asked for is not in the header (its name carried).
    #[error("log has no column `{0}`")]
    MissingColumn(String),
}

impl Log {
    /// Parses a CSV log as written by [`Recorder`].
    pub fn parse(text: &str) -> Result<Log, LogError> {
        let mut lines = text.lines().enumerate();
        let mut metadata = Vec::new();
        let header = loop {
            let (i, line) = lines.next().ok_or(LogError::Empty)?;
            let Some(comment) = line.strip_prefix('#') else {
                break line;
            };
            let (k, v) = comment.split_once(':').ok_or_else(|| LogError::Line {
                line: i + 1,
                reason: "a comment line that is not `# key: value`".into(),
            })?;
            metadata.push((k.trim().to_string(), v.trim().to_string()));
        };
        let columns: Vec<String> = header.split(',').map(str::to_string).collect();
        let mut rows = Vec::new();
        for (i, line) in lines {
            let row: Result<Vec<f64>, _> = line.split(',').map(str::parse::<f64>).collect();
            let row = row.map_err(|e| LogError::Line {
                line: i + 1,
                reason: e.to_string(),
            })?;
            if row.len() != columns.len() {
                return Err(LogError::Line {
                    line: i + 1,
                    reason: format!("{} values for {} columns", row.len(), columns.len()),
                });
            }
            rows.push(row);
        }
        Ok(Log {
            metadata,
            columns,
            rows,
        })
    }

    /// A metadata value.
    pub fn meta(&self, key: &str) -> Option<&str> {
        self.metadata
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_str())
    }

    /// Index of a column.
    pub fn column(&self, name: &str) -> Result<usize, LogError> {
        self.columns
            .iter()
            .position(|c| c == name)
            .ok_or_else(|| LogError::MissingColumn(name.to_string()))
    }

    /// Every value of a column.
    pub fn values(&self, name: &str) -> Result<Vec<f64>, LogError> {
        let i = self.column(name)?;
        Ok(self.rows.iter().map(|r| r[i]).collect())
    }

    /// Number of bays, from the actuator columns.
    pub fn bays(&self) -> usize {
        self.columns
            .iter()
            .filter(|c| c.starts_with("len_"))
            .count()
            / 3
    }

    /// The node positions of every row, chain order.
    pub fn nodes(&self) -> Result<Vec<Vec<Vector3<f64>>>, LogError> {
        let count = 3 * (2 * self.bays() + 1);
        let first = self.column("node_0_0_x_m")?;
        Ok(self
            .rows
            .iter()
            .map(|r| {
                (0..count)
                    .map(|n| {
                        Vector3::new(r[first + 3 * n], r[first + 3 * n + 1], r[first + 3 * n + 2])
                    })
                    .collect()
            })
            .collect())
    }
}
