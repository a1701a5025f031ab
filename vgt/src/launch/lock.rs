//! One run per prefix and domain: a second `vgt launch` of the same run is refused before it
//! touches anything, naming the live run and its processes.
//!
//! Two checks. An advisory lock (`flock`) on a file per run, `$TMPDIR/vgt-{uid}/{domain}@{prefix}.lock`
//! holding the launcher's pid, closes the race of two launches starting at once; the kernel
//! drops it when its launcher dies, however it dies, so a killed run blocks nothing. And the
//! run's iceoryx2 nodes: any live process of the run (a launcher, or a process started by
//! hand) refuses the launch too. Dead nodes do not count (the next start removes their
//! resources), nor do the tools' nodes (`vgt status` and the like, named `vgt-...`).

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
        // SAFETY: getuid has no precondition.
        let uid = unsafe { libc::getuid() };
        let dir = std::env::temp_dir().join(format!("vgt-{uid}"));
        std::fs::DirBuilder::new()
            .recursive(true)
            .mode(0o700)
            .create(&dir)
            .map_err(|e| format!("cannot create the run lock folder {}: {e}", dir.display()))?;
        let name = format!(
            "{}@{}.lock",
            config.domain().unwrap_or("default"),
            config.prefix().as_str().replace('/', "+")
        );
        let path = dir.join(name);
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

impl Drop for RunLock {
    fn drop(&mut self) {
        // Removed while still locked: a launch waiting on it re-opens a fresh file.
        let _ = std::fs::remove_file(&self.path);
    }
}
