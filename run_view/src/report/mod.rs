//! The report of a run: figures and an `index.html`, from the run log alone.
//!
//! This module owns what a report contains and how it reaches the disk:
//! - [`analysis`]: numbers derived from the log (the free endplane's attitude, the moments
//!   shown, the summary table);
//! - [`shape`]: the truss drawn at four moments (start, two moving states, the end) in front,
//!   side, top and isometric views at one scale;
//! - [`plots`]: the time plots (errors, lengths, rates, singular values, attitude, momentum,
//!   verdicts);
//! - [`html`]: the page tying them together.
//!
//! Everything is written into a staging directory next to the output and moved into place
//! only when every file is complete, `index.html` last; on any error the staging directory is
//! removed and the output is left as it was. Figures are SVG drawn through `plotters` (its SVG
//! backend needs no font files; its bitmap backend would need system fonts for any text, so
//! no PNG is made).

pub mod analysis;
pub mod html;
pub mod plots;
pub mod shape;

use crate::log::{LogError, RunLog};
use crate::RunContext;
use std::path::{Path, PathBuf};

/// Why a report could not be made.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// The log is broken (bad input).
    #[error(transparent)]
    Log(#[from] LogError),
    /// The output path exists and is not a directory (bad input).
    #[error("{0} exists and is not a directory")]
    NotADirectory(PathBuf),
    /// A figure could not be drawn.
    #[error("cannot draw {figure}: {message}")]
    Draw {
        /// The figure's file name.
        figure: String,
        /// plotters' reason.
        message: String,
    },
    /// A file could not be written or moved.
    #[error("cannot write {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The reason.
        source: std::io::Error,
    },
}

impl ReportError {
    /// Whether the error is the input's fault (exit status 2), not the machine's.
    pub fn is_bad_input(&self) -> bool {
        matches!(self, ReportError::Log(_) | ReportError::NotADirectory(_))
    }
}

/// One file of a report.
#[derive(Clone, Debug, PartialEq)]
pub struct Figure {
    /// File name inside the report directory.
    pub file: String,
    /// Heading on the page.
    pub title: String,
    /// What it shows, one or two sentences.
    pub caption: String,
}

/// A finished report.
#[derive(Clone, Debug)]
pub struct Report {
    /// The report directory.
    pub dir: PathBuf,
    /// Its figures, in page order.
    pub figures: Vec<Figure>,
    /// The run's summary.
    pub summary: analysis::Summary,
}

impl Report {
    /// `index.html`'s path.
    pub fn index(&self) -> PathBuf {
        self.dir.join("index.html")
    }
}

/// The default report directory of a log: `RUN.csv` -> `RUN-report/` beside it.
pub fn default_out(log: &Path) -> PathBuf {
    let stem = log
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "run".into());
    log.with_file_name(format!("{stem}-report"))
}

/// Reads the log at `log_path` and writes its report into `out`.
pub fn run(log_path: &Path, out: &Path, ctx: &RunContext) -> Result<Report, ReportError> {
    let log = RunLog::load(log_path)?;
    let name = log_path
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "run log".into());
    write(&log, &name, ctx, out)
}

/// Writes the report of `log` (named `source` on the page) into `out`.
pub fn write(
    log: &RunLog,
    source: &str,
    ctx: &RunContext,
    out: &Path,
) -> Result<Report, ReportError> {
    if out.exists() && !out.is_dir() {
        return Err(ReportError::NotADirectory(out.to_path_buf()));
    }
    let staging = staging_dir(out);
    if staging.exists() {
        // Left by an earlier run that was killed; never part of a finished report.
        std::fs::remove_dir_all(&staging).map_err(|source| ReportError::Io {
            path: staging.clone(),
            source,
        })?;
    }
    std::fs::create_dir_all(&staging).map_err(|source| ReportError::Io {
        path: staging.clone(),
        source,
    })?;
    let result = render_into(log, source, ctx, &staging).and_then(|(figures, summary)| {
        publish(&staging, out, &figures)?;
        Ok(Report {
            dir: out.to_path_buf(),
            figures,
            summary,
        })
    });
    if result.is_err() {
        let _ = std::fs::remove_dir_all(&staging);
    }
    result
}

fn staging_dir(out: &Path) -> PathBuf {
    let name = out
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "report".into());
    out.with_file_name(format!(".{name}.partial-{}", std::process::id()))
}

/// Renders every figure and the page into `dir`.
fn render_into(
    log: &RunLog,
    source: &str,
    ctx: &RunContext,
    dir: &Path,
) -> Result<(Vec<Figure>, analysis::Summary), ReportError> {
    let derived = analysis::Derived::of(log, ctx);
    let summary = analysis::Summary::of(log, ctx, &derived);
    let mut figures = Vec::new();
    let mut save = |figure: Figure, svg: Result<String, String>| -> Result<(), ReportError> {
        let svg = svg.map_err(|message| ReportError::Draw {
            figure: figure.file.clone(),
            message,
        })?;
        write_file(&dir.join(&figure.file), svg.as_bytes())?;
        figures.push(figure);
        Ok(())
    };
    for moment in &derived.moments {
        let figure = Figure {
            file: format!("shape_{}.svg", moment.key),
            title: format!("Shape: {}", moment.label),
            caption: format!(
                "The truss at t = {:.1} s ({}): front (x-z), side (y-z), top (x-y) and \
                 isometric views at one scale, axes in metres. Thick orange lines are the \
                 actuators (active planes), blue lines the passive battens, grey lines the \
                 diagonals; green triangle: the free endplane, blue triangle: the docking \
                 plane; black cross and arrow: the docking port and its approach axis.",
                log.t_s[moment.row], moment.stage
            ),
        };
        save(figure, shape::draw(log, ctx, &derived, moment))?;
    }
    for (figure, svg) in plots::all(log, ctx, &derived) {
        save(figure, svg)?;
    }
    let page = html::page(log, source, &summary, &figures);
    write_file(&dir.join("index.html"), page.as_bytes())?;
    Ok((figures, summary))
}

fn write_file(path: &Path, bytes: &[u8]) -> Result<(), ReportError> {
    std::fs::write(path, bytes).map_err(|source| ReportError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Moves the staged files into `out`, `index.html` last, then removes the staging directory.
fn publish(staging: &Path, out: &Path, figures: &[Figure]) -> Result<(), ReportError> {
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| ReportError::Io { path, source }
    };
    if !out.exists() {
        return std::fs::rename(staging, out).map_err(io(out));
    }
    // An earlier report's page goes first: until the new one is in place there is no page
    // claiming a complete report.
    let index = out.join("index.html");
    if index.exists() {
        std::fs::remove_file(&index).map_err(io(&index))?;
    }
    for f in figures {
        let to = out.join(&f.file);
        std::fs::rename(staging.join(&f.file), &to).map_err(io(&to))?;
    }
    std::fs::rename(staging.join("index.html"), &index).map_err(io(&index))?;
    std::fs::remove_dir_all(staging).map_err(io(staging))
}
