//! The run log read back: `#` metadata lines, a header, one row per control step.
//!
//! This module owns the reading side of the CSV that `controller::record` writes (and that a
//! later writer may extend): columns are found by header name, never by position. Required
//! columns are those every writer has written from the start: `t_s`, `stage`,
//! `len_K_J_m` and `rate_K_J_m_per_s` for every actuator, `node_P_J_{x,y,z}_m` for every node,
//! `port_{x,y,z}_m`, `port_axis_{x,y,z}`, `pos_err_m`, `angle_err_rad`, `sigma_min`. Any
//! other column is optional: the known ones (`sigma_min_fixed`, `manipulability`,
//! `speed_scale`, `clearance_m`, `verdict`, `reasons`, `true_pos_err_m`,
//! `true_angle_err_rad`, `model_gap_m`) are read when present, the rest kept as
//! text. Lines starting with `#` before the header are metadata (`# key: value`); blank lines
//! are skipped.
//!
//! A required cell that is missing, not a number, or out of its range is a [`LogError`]
//! naming the data row (1 = the first row under the header), the file line and the column.

use std::path::{Path, PathBuf};

/// Why a log cannot be read. Every variant about a cell names its row and column.
#[derive(Debug, thiserror::Error)]
pub enum LogError {
    /// The file could not be read.
    #[error("cannot read {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The reason.
        source: std::io::Error,
    },
    /// No header line (the file is empty or only comments).
    #[error("the log has no header line")]
    NoHeader,
    /// A header but no data row.
    #[error("the log has a header but no data row")]
    NoRows,
    /// A required column is not in the header.
    #[error("the log has no column `{column}` (header at line {line})")]
    MissingColumn {
        /// The missing column.
        column: String,
        /// The header's line number.
        line: usize,
    },
    /// A column name appears twice in the header.
    #[error("the log's header names column `{column}` twice (line {line})")]
    DuplicateColumn {
        /// The column.
        column: String,
        /// The header's line number.
        line: usize,
    },
    /// A row has fewer cells than the header has columns.
    #[error(
        "row {row} (line {line}) is short: {found} cells for {expected} columns, column `{column}` is missing"
    )]
    ShortRow {
        /// The data row, from 1.
        row: usize,
        /// The file line.
        line: usize,
        /// The first column without a cell.
        column: String,
        /// Cells in the row.
        found: usize,
        /// Columns in the header.
        expected: usize,
    },
    /// A row has more cells than the header has columns.
    #[error("row {row} (line {line}) is long: {found} cells for {expected} columns")]
    LongRow {
        /// The data row, from 1.
        row: usize,
        /// The file line.
        line: usize,
        /// Cells in the row.
        found: usize,
        /// Columns in the header.
        expected: usize,
    },
    /// A required cell is not a number.
    #[error("row {row} (line {line}), column `{column}`: `{text}` is not a number")]
    NotANumber {
        /// The data row, from 1.
        row: usize,
        /// The file line.
        line: usize,
        /// The column.
        column: String,
        /// The cell's text.
        text: String,
    },
    /// A required cell is a number outside its range.
    #[error("row {row} (line {line}), column `{column}`: {value} {rule}")]
    OutOfRange {
        /// The data row, from 1.
        row: usize,
        /// The file line.
        line: usize,
        /// The column.
        column: String,
        /// The value.
        value: f64,
        /// What it should be.
        rule: &'static str,
    },
}

/// The supervisor's verdict on one step, as a log records it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    /// Executed as computed.
    Approved,
    /// Executed scaled down.
    Scaled,
    /// Not executed, axes held.
    Held,
    /// Emergency stop.
    EmergencyStop,
}

impl Verdict {
    /// Reads a `verdict` cell: a name (`approved`, `scaled`, `held`, `emergency_stop` or
    /// `estop`) or the contract's number (1..=4).
    pub fn parse(text: &str) -> Option<Verdict> {
        match text.trim().to_ascii_lowercase().as_str() {
            "approved" | "1" => Some(Verdict::Approved),
            "scaled" | "2" => Some(Verdict::Scaled),
            "held" | "hold" | "3" => Some(Verdict::Held),
            "emergency_stop" | "estop" | "e-stop" | "emergency-stop" | "4" => {
                Some(Verdict::EmergencyStop)
            }
            _ => None,
        }
    }

    /// Its name.
    pub fn as_str(self) -> &'static str {
        match self {
            Verdict::Approved => "approved",
            Verdict::Scaled => "scaled",
            Verdict::Held => "held",
            Verdict::EmergencyStop => "emergency_stop",
        }
    }
}

/// A run log, column by column.
#[derive(Clone, Debug)]
pub struct RunLog {
    /// `# key: value` lines in order (a comment without a colon has an empty key).
    pub metadata: Vec<(String, String)>,
    /// Every column name of the header, in order.
    pub columns: Vec<String>,
    /// Bays of the truss (from the actuator columns).
    pub bays: usize,
    /// Simulated time of every row, s.
    pub t_s: Vec<f64>,
    /// The scenario's stage of every row, as the contract's `ScenarioStage` codes (1 idle,
    /// 2 approach, 3 docking by inverse kinematics, 4 docked, 5 aborted).
    pub stage: Vec<u8>,
    /// Actuator lengths, `[row][axis]`, m; axis `3 (k-1) + j`.
    pub lengths_m: Vec<Vec<f64>>,
    /// Actuator rates, `[row][axis]`, m/s.
    pub rates_m_per_s: Vec<Vec<f64>>,
    /// Node positions, `[row][node]`, m; node `3 p + j`.
    pub nodes_m: Vec<Vec<[f64; 3]>>,
    /// The docking port (centre, approach axis) of the first row that has one.
    pub port: Option<([f64; 3], [f64; 3])>,
    /// Docking-plane position error, m (NaN: none).
    pub pos_err_m: Vec<f64>,
    /// Docking-plane angle error, rad (NaN: none).
    pub angle_err_rad: Vec<f64>,
    /// σ_min of the task Jacobian (non-finite: not computed this step).
    pub sigma_min: Vec<f64>,
    /// σ_min of J_d, free endplane held, if recorded.
    pub sigma_min_fixed: Option<Vec<f64>>,
    /// Manipulability of the task Jacobian, if recorded.
    pub manipulability: Option<Vec<f64>>,
    /// The controller's own speed scale, if recorded.
    pub speed_scale: Option<Vec<f64>>,
    /// The supervisor's verdict of every row, if recorded (None: unreadable cell).
    pub verdicts: Option<Vec<Option<Verdict>>>,
    /// The verdict's reasons of every row, as recorded, if recorded.
    pub reasons: Option<Vec<String>>,
    /// The truth's docking errors of every row (`true_pos_err_m`, `true_angle_err_rad`: m,
    /// rad; NaN where the row has no truth), if recorded.
    pub truth_errors: Option<Vec<(f64, f64)>>,
    /// The model-vs-truth gap of the docking plane of every row (`model_gap_m`, m; NaN:
    /// none), if recorded.
    pub model_gap_m: Option<Vec<f64>>,
}

/// What a cell must be.
#[derive(Clone, Copy)]
enum Rule {
    /// A finite number.
    Finite,
    /// A finite positive number.
    Positive,
    /// Any number (NaN and ±inf mean "none").
    Any,
}

impl Rule {
    fn check(self, v: f64) -> Result<(), &'static str> {
        match self {
            Rule::Any => Ok(()),
            Rule::Finite if v.is_finite() => Ok(()),
            Rule::Finite => Err("is not finite"),
            Rule::Positive if v.is_finite() && v > 0.0 => Ok(()),
            Rule::Positive => Err("is not a positive length"),
        }
    }
}

/// Reads a cell as a number; empty, `nan`, `inf` are numbers here (the rule decides).
fn number(text: &str) -> Option<f64> {
    let t = text.trim();
    t.parse::<f64>().ok()
}

impl RunLog {
    /// Reads and parses a log file.
    pub fn load(path: &Path) -> Result<RunLog, LogError> {
        let text = std::fs::read_to_string(path).map_err(|source| LogError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        RunLog::parse(&text)
    }

    /// Parses a log's text.
    pub fn parse(text: &str) -> Result<RunLog, LogError> {
        let mut metadata = Vec::new();
        let mut lines = text.lines().enumerate().map(|(i, l)| (i + 1, l));
        let (header_line, header) = loop {
            let Some((n, line)) = lines.next() else {
                return Err(LogError::NoHeader);
            };
            let trimmed = line.trim();
            if trimmed.is_empty() {
                continue;
            }
            if let Some(comment) = trimmed.strip_prefix('#') {
                let comment = comment.trim();
                match comment.split_once(':') {
                    Some((k, v)) => metadata.push((k.trim().to_string(), v.trim().to_string())),
                    None => metadata.push((String::new(), comment.to_string())),
                }
                continue;
            }
            break (n, trimmed);
        };
        let columns: Vec<String> = header.split(',').map(|c| c.trim().to_string()).collect();
        for (i, c) in columns.iter().enumerate() {
            if columns[..i].contains(c) {
                return Err(LogError::DuplicateColumn {
                    column: c.clone(),
                    line: header_line,
                });
            }
        }
        let find = |name: &str| columns.iter().position(|c| c == name);
        let need = |name: String| -> Result<usize, LogError> {
            find(&name).ok_or(LogError::MissingColumn {
                column: name,
                line: header_line,
            })
        };
        let mut bays = 0;
        while find(&format!("len_{}_0_m", bays + 1)).is_some() {
            bays += 1;
        }
        if bays == 0 {
            return Err(LogError::MissingColumn {
                column: "len_1_0_m".into(),
                line: header_line,
            });
        }
        let t_col = need("t_s".into())?;
        let stage_col = need("stage".into())?;
        let mut len_cols = Vec::new();
        let mut rate_cols = Vec::new();
        for k in 1..=bays {
            for j in 0..3 {
                len_cols.push(need(format!("len_{k}_{j}_m"))?);
            }
        }
        for k in 1..=bays {
            for j in 0..3 {
                rate_cols.push(need(format!("rate_{k}_{j}_m_per_s"))?);
            }
        }
        let mut node_cols = Vec::new();
        for p in 0..=2 * bays {
            for j in 0..3 {
                let mut xyz = [0; 3];
                for (slot, axis) in xyz.iter_mut().zip(["x", "y", "z"]) {
                    *slot = need(format!("node_{p}_{j}_{axis}_m"))?;
                }
                node_cols.push(xyz);
            }
        }
        let mut port_cols = [0; 6];
        for (slot, name) in port_cols.iter_mut().zip([
            "port_x_m",
            "port_y_m",
            "port_z_m",
            "port_axis_x",
            "port_axis_y",
            "port_axis_z",
        ]) {
            *slot = need(name.into())?;
        }
        let pos_col = need("pos_err_m".into())?;
        let ang_col = need("angle_err_rad".into())?;
        let sigma_col = need("sigma_min".into())?;
        let fixed_col = find("sigma_min_fixed");
        let manip_col = find("manipulability");
        let scale_col = find("speed_scale");
        let verdict_col = find("verdict");
        let reasons_col = find("reasons");
        let truth_cols = find("true_pos_err_m").zip(find("true_angle_err_rad"));
        let gap_col = find("model_gap_m");

        let mut log = RunLog {
            metadata,
            columns: columns.clone(),
            bays,
            t_s: Vec::new(),
            stage: Vec::new(),
            lengths_m: Vec::new(),
            rates_m_per_s: Vec::new(),
            nodes_m: Vec::new(),
            port: None,
            pos_err_m: Vec::new(),
            angle_err_rad: Vec::new(),
            sigma_min: Vec::new(),
            sigma_min_fixed: fixed_col.map(|_| Vec::new()),
            manipulability: manip_col.map(|_| Vec::new()),
            speed_scale: scale_col.map(|_| Vec::new()),
            verdicts: verdict_col.map(|_| Vec::new()),
            reasons: reasons_col.map(|_| Vec::new()),
            truth_errors: truth_cols.map(|_| Vec::new()),
            model_gap_m: gap_col.map(|_| Vec::new()),
        };
        let mut cells: Vec<&str> = Vec::with_capacity(columns.len());
        let mut row = 0;
        for (line, text) in lines {
            let trimmed = text.trim();
            if trimmed.is_empty() || trimmed.starts_with('#') {
                continue;
            }
            row += 1;
            cells.clear();
            cells.extend(trimmed.split(','));
            if cells.len() < columns.len() {
                return Err(LogError::ShortRow {
                    row,
                    line,
                    column: columns[cells.len()].clone(),
                    found: cells.len(),
                    expected: columns.len(),
                });
            }
            if cells.len() > columns.len() {
                return Err(LogError::LongRow {
                    row,
                    line,
                    found: cells.len(),
                    expected: columns.len(),
                });
            }
            let get = |col: usize, rule: Rule| -> Result<f64, LogError> {
                let text = cells[col];
                let v = number(text).ok_or_else(|| LogError::NotANumber {
                    row,
                    line,
                    column: columns[col].clone(),
                    text: text.trim().to_string(),
                })?;
                rule.check(v).map_err(|rule| LogError::OutOfRange {
                    row,
                    line,
                    column: columns[col].clone(),
                    value: v,
                    rule,
                })?;
                Ok(v)
            };
            let t = get(t_col, Rule::Finite)?;
            if let Some(&prev) = log.t_s.last() {
                if t < prev {
                    return Err(LogError::OutOfRange {
                        row,
                        line,
                        column: columns[t_col].clone(),
                        value: t,
                        rule: "is before the previous row's time",
                    });
                }
            }
            log.t_s.push(t);
            let stage = get(stage_col, Rule::Finite)?;
            if !(0.0..=255.0).contains(&stage) || stage.fract() != 0.0 {
                return Err(LogError::OutOfRange {
                    row,
                    line,
                    column: columns[stage_col].clone(),
                    value: stage,
                    rule: "is not a stage number",
                });
            }
            log.stage.push(stage as u8);
            let lengths = len_cols
                .iter()
                .map(|&c| get(c, Rule::Positive))
                .collect::<Result<Vec<_>, _>>()?;
            log.lengths_m.push(lengths);
            let rates = rate_cols
                .iter()
                .map(|&c| get(c, Rule::Finite))
                .collect::<Result<Vec<_>, _>>()?;
            log.rates_m_per_s.push(rates);
            let mut nodes = Vec::with_capacity(node_cols.len());
            for xyz in &node_cols {
                nodes.push([
                    get(xyz[0], Rule::Finite)?,
                    get(xyz[1], Rule::Finite)?,
                    get(xyz[2], Rule::Finite)?,
                ]);
            }
            log.nodes_m.push(nodes);
            let mut port = [0.0; 6];
            for (v, &c) in port.iter_mut().zip(&port_cols) {
                *v = get(c, Rule::Any)?;
            }
            if log.port.is_none() && port.iter().all(|v| v.is_finite()) {
                log.port = Some(([port[0], port[1], port[2]], [port[3], port[4], port[5]]));
            }
            log.pos_err_m.push(get(pos_col, Rule::Any)?);
            log.angle_err_rad.push(get(ang_col, Rule::Any)?);
            log.sigma_min.push(get(sigma_col, Rule::Any)?);
            // Optional columns: an unreadable cell is a gap, not an error.
            let optional = |col: usize| number(cells[col]).unwrap_or(f64::NAN);
            if let (Some(c), Some(v)) = (fixed_col, log.sigma_min_fixed.as_mut()) {
                v.push(optional(c));
            }
            if let (Some(c), Some(v)) = (manip_col, log.manipulability.as_mut()) {
                v.push(optional(c));
            }
            if let (Some(c), Some(v)) = (scale_col, log.speed_scale.as_mut()) {
                v.push(optional(c));
            }
            if let (Some(c), Some(v)) = (verdict_col, log.verdicts.as_mut()) {
                v.push(Verdict::parse(cells[c]));
            }
            if let (Some(c), Some(v)) = (reasons_col, log.reasons.as_mut()) {
                v.push(cells[c].trim().to_string());
            }
            if let (Some((p, a)), Some(v)) = (truth_cols, log.truth_errors.as_mut()) {
                v.push((optional(p), optional(a)));
            }
            if let (Some(c), Some(v)) = (gap_col, log.model_gap_m.as_mut()) {
                v.push(optional(c));
            }
        }
        if row == 0 {
            return Err(LogError::NoRows);
        }
        Ok(log)
    }

    /// Rows in the log.
    pub fn rows(&self) -> usize {
        self.t_s.len()
    }

    /// Actuators (3 per bay).
    pub fn axes(&self) -> usize {
        3 * self.bays
    }

    /// A metadata value by key (the first one).
    pub fn meta(&self, key: &str) -> Option<&str> {
        self.metadata
            .iter()
            .find(|(k, _)| k.eq_ignore_ascii_case(key))
            .map(|(_, v)| v.as_str())
    }

    /// The nodes of plane `p` in row `row`.
    pub fn plane(&self, row: usize, p: usize) -> [[f64; 3]; 3] {
        let n = &self.nodes_m[row];
        [n[3 * p], n[3 * p + 1], n[3 * p + 2]]
    }
}

/// Reads only the metadata lines at the top of a log (to choose a scenario before parsing).
pub fn read_metadata(path: &Path) -> Result<Vec<(String, String)>, LogError> {
    use std::io::BufRead;
    let file = std::fs::File::open(path).map_err(|source| LogError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let mut out = Vec::new();
    for line in std::io::BufReader::new(file).lines() {
        let line = line.map_err(|source| LogError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let t = line.trim();
        if t.is_empty() {
            continue;
        }
        let Some(comment) = t.strip_prefix('#') else {
            break;
        };
        let comment = comment.trim();
        match comment.split_once(':') {
            Some((k, v)) => out.push((k.trim().to_string(), v.trim().to_string())),
            None => out.push((String::new(), comment.to_string())),
        }
    }
    Ok(out)
}
