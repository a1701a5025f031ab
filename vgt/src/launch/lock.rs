//! One run per prefix and domain: a second `vgt launch` of the same run is refused before it
//! touches anything, naming the live run and its processes.
//!
//! Two checks. An advisory lock (`flock`) on a file per run, `$TMPDIR/vgt-{uid}/{domain}@{prefix}.lock`
//! holding the launcher's pid, closes the race of two launches starting at once; the kernel
//! drops it when its launcher dies, however it dies, so a killed run blocks nothing. And the
//! run's iceoryx2 nodes: any live process of the run (a launcher, or a process started by
//! hand) refuses the launch too. Dead nodes do not count (the next start removes their
//! resources), nor do the tools' nodes (`vgt status` and the like, named `vgt-...`).
//!
//! Beside the lock, `{domain}@{prefix}.last` keeps one line on how the last run ended (when,
//! the outcome, the log), for the tools that look at a run after its processes are gone.

use shared_types::transport::{list_nodes, CleanupScope, IpcConfig, Liveness};
use std::fs::{File, OpenOptions};
use std::io::{Read, Seek, Write};
use std::os::fd::AsRawFd;
use std::os::unix::fs::{DirBuilderExt, MetadataExt};
use std::path::PathBuf;

/// The role prefix of the tools' nodes (`{prefix}/vgt-status-{pid}`, ...): they are not part
/// of the run.
pub const TOOL_ROLE: &str = "vgt-";

/// The held lock of a run; released (and its file removed) when dropped.
pub struct RunLock {
    file: File,
    path: PathBuf,
}

/// The live processes of a run: `role (pid N)` each.
pub fn live_processes(config: &IpcConfig) -> Result<Vec<String>, String> {
    let nodes = list_nodes(config, CleanupScope::Prefix(config.prefix()))
        .map_err(|e| format!("cannot list the run's processes: {e}"))?;
    Ok(nodes
        .into_iter()
        .filter(|n| n.liveness == Liveness::Alive)
        .filter_map(|n| {
            let name = n.name?;
            let role = name
                .strip_prefix(config.prefix().as_str())?
                .trim_start_matches('/')
                .to_string();
            (!role.starts_with(TOOL_ROLE)).then(|| {
                format!(
                    "{role} (pid {})",
                    n.pid.map_or("?".into(), |p| p.to_string())
                )
            })
        })
        .collect())
}

fn describe(config: &IpcConfig) -> String {
    format!(
        "run {} (domain {})",
        config.prefix(),
        config.domain().unwrap_or("iceoryx2 default")
    )
}

impl RunLock {
    /// Takes the run's lock, or says which run is live and how to stop it.
    pub fn acquire(config: &IpcConfig) -> Result<Self, String> {
        let path = create_run_file(config, "lock")?;
        let lock = loop {
            let mut file = OpenOptions::new()
                .read(true)
                .write(true)
                .create(true)
                .truncate(false)
                .open(&path)
                .map_err(|e| format!("cannot open the run lock {}: {e}", path.display()))?;
            // SAFETY: flock on a file descriptor we own.
            if unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) } != 0 {
                let mut holder = String::new();
                let _ = file.read_to_string(&mut holder);
                let live = live_processes(config).unwrap_or_default();
                return Err(format!(
                    "{} is already running (launcher pid {}{}); stop it first (Ctrl-C in its terminal, or kill -INT {}) or choose another --prefix",
                    describe(config),
                    holder.trim(),
                    if live.is_empty() {
                        String::new()
                    } else {
                        format!(": {}", live.join(", "))
                    },
                    holder.trim()
                ));
            }
            // The previous holder may have removed the file between our open and our lock:
            // then we locked a file nobody else will ever see. Try again.
            let same = match (file.metadata(), std::fs::metadata(&path)) {
                (Ok(a), Ok(b)) => a.ino() == b.ino() && a.dev() == b.dev(),
                _ => false,
            };
            if same {
                break Self { file, path };
            }
        };
        let live = live_processes(config)?;
        if !live.is_empty() {
            return Err(format!(
                "{} has live processes: {}; stop them first or choose another --prefix",
                describe(config),
                live.join(", ")
            ));
        }
        let mut f = &lock.file;
        let pid = std::process::id();
        let written = f
            .set_len(0)
            .and_then(|_| f.rewind())
            .and_then(|_| writeln!(f, "{pid}"));
        if let Err(e) = written {
            return Err(format!(
                "cannot write the run lock {}: {e}",
                lock.path.display()
            ));
        }
        Ok(lock)
    }
}

impl RunLock {
    /// Leaves the run's last words where `vgt status` and `vgt monitor` find them once its
    /// processes are gone ([`last_run`]), so that a run that ended is told from one that
    /// never started.
    pub fn record_end(&self, line: &str) {
        // Beside the lock, in the folder it created: [`last_run_file`].
        let path = self.path.with_extension("last");
        // Written whole then renamed: a reader never sees half a line.
        let tmp = path.with_extension("last.tmp");
        let written =
            std::fs::write(&tmp, format!("{line}\n")).and_then(|_| std::fs::rename(&tmp, &path));
        if let Err(e) = written {
            tracing::warn!("cannot record how the run ended in {}: {e}", path.display());
        }
    }
}

/// Where the launcher of this prefix and domain leaves the line on how its last run ended.
pub fn last_run_file(config: &IpcConfig) -> PathBuf {
    run_file(config, "last")
}

/// How the last run of this prefix and domain ended, as its launcher recorded it; `None`
/// when no launch of it ended on this host for this user.
pub fn last_run(config: &IpcConfig) -> Option<String> {
    let line = std::fs::read_to_string(last_run_file(config)).ok()?;
    Some(line.trim_end().to_string())
}

/// The run's file `$TMPDIR/vgt-{uid}/{domain}@{prefix}.{ext}`.
fn run_file(config: &IpcConfig, ext: &str) -> PathBuf {
    // SAFETY: getuid has no precondition.
    let uid = unsafe { libc::getuid() };
    std::env::temp_dir()
        .join(format!("vgt-{uid}"))
        .join(format!(
            "{}@{}.{ext}",
            config.domain().unwrap_or("default"),
            config.prefix().as_str().replace('/', "+")
        ))
}

/// [`run_file`], its folder created if need be (mode 0700: the user's own).
fn create_run_file(config: &IpcConfig, ext: &str) -> Result<PathBuf, String> {
    let path = run_file(config, ext);
    let dir = path.parent().unwrap_or(&path);
    std::fs::DirBuilder::new()
        .recursive(true)
        .mode(0o700)
        .create(dir)
        .map_err(|e| format!("cannot create the run folder {}: {e}", dir.display()))?;
    Ok(path)
}

impl Drop for RunLock {
    fn drop(&mut self) {
        // Removed while still locked: a launch waiting on it re-opens a fresh file.
        let _ = std::fs::remove_file(&self.path);
    }
}
