//! The launcher's child processes: started from the binaries next to `vgt`, pinned to a
//! core, watched, and stopped (SIGTERM, then SIGKILL) when dropped, whatever happens.

use std::io::{BufRead, BufReader};
use std::path::PathBuf;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::mpsc::{channel, Receiver};
use std::thread;
use std::time::{Duration, Instant};

/// A running child of the launcher.
pub struct Process {
    pub name: &'static str,
    child: Option<Child>,
    lines: Receiver<String>,
    exited: Option<ExitStatus>,
}

/// The binary `name` next to the running `vgt` (the same build or install).
pub fn sibling(name: &str) -> std::io::Result<PathBuf> {
    let exe = std::env::current_exe()?;
    let path = exe.with_file_name(name);
    if path.exists() {
        Ok(path)
    } else {
        Err(std::io::Error::new(
            std::io::ErrorKind::NotFound,
            format!(
                "{} not found next to {} (build the whole workspace)",
                name,
                exe.display()
            ),
        ))
    }
}

impl Process {
    /// Starts `name` with `args`, stdout read line by line, stderr passed through, on `core`.
    pub fn start(
        name: &'static str,
        args: &[String],
        core: Option<usize>,
    ) -> std::io::Result<Self> {
        let mut cmd = Command::new(sibling(name)?);
        cmd.args(args)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit());
        if std::env::var_os("RUST_LOG").is_none() {
            cmd.env("RUST_LOG", "warn");
        }
        // A child must not outlive the launcher, however the launcher ends (kill -9
        // included): the kernel sends it SIGTERM when its parent dies.
        unsafe {
            use std::os::unix::process::CommandExt;
            cmd.pre_exec(|| {
                if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM) != 0 {
                    return Err(std::io::Error::last_os_error());
                }
                Ok(())
            });
        }
        let mut child = cmd.spawn()?;
        if let Some(core) = core {
            pin(child.id(), core);
        }
        let (tx, lines) = channel();
        if let Some(out) = child.stdout.take() {
            thread::spawn(move || {
                for line in BufReader::new(out).lines().map_while(Result::ok) {
                    if tx.send(line).is_err() {
                        break;
                    }
                }
            });
        }
        Ok(Self {
            name,
            child: Some(child),
            lines,
            exited: None,
        })
    }

    /// Waits for a stdout line for which `pick` returns something.
    pub fn wait_line<T>(
        &mut self,
        timeout: Duration,
        mut pick: impl FnMut(&str) -> Option<T>,
    ) -> Option<T> {
        let end = Instant::now() + timeout;
        while let Some(left) = end.checked_duration_since(Instant::now()) {
            match self.lines.recv_timeout(left) {
                Ok(line) => {
                    if let Some(v) = pick(&line) {
                        return Some(v);
                    }
                }
                Err(_) => return None,
            }
        }
        None
    }

    /// The exit status, once the child has exited.
    pub fn exited(&mut self) -> Option<ExitStatus> {
        if self.exited.is_none() {
            if let Some(c) = &mut self.child {
                self.exited = c.try_wait().ok().flatten();
            }
        }
        self.exited
    }

    /// Waits up to `grace` for the child to exit by itself, then ends it.
    pub fn stop(&mut self, grace: Duration) -> Option<ExitStatus> {
        let end = Instant::now() + grace;
        while Instant::now() < end {
            if let Some(s) = self.exited() {
                return Some(s);
            }
            thread::sleep(Duration::from_millis(20));
        }
        self.terminate();
        self.exited
    }

    fn terminate(&mut self) {
        let Some(child) = &mut self.child else { return };
        if self.exited.is_none() {
            // SIGTERM first: the processes stop their axes and release shared memory.
            unsafe {
                libc::kill(child.id() as libc::pid_t, libc::SIGTERM);
            }
            let end = Instant::now() + Duration::from_secs(2);
            while Instant::now() < end {
                if let Ok(Some(s)) = child.try_wait() {
                    self.exited = Some(s);
                    return;
                }
                thread::sleep(Duration::from_millis(20));
            }
            let _ = child.kill();
            self.exited = child.wait().ok();
        }
    }
}

impl Drop for Process {
    fn drop(&mut self) {
        self.terminate();
    }
}

/// Pins process `pid` to one core (best effort: a machine with fewer cores keeps the
/// default placement).
fn pin(pid: u32, core: usize) {
    let cores = thread::available_parallelism().map_or(1, |n| n.get());
    if cores < 2 {
        return;
    }
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_SET(core % cores, &mut set);
        if libc::sched_setaffinity(
            pid as libc::pid_t,
            std::mem::size_of::<libc::cpu_set_t>(),
            &set,
        ) != 0
        {
            tracing::warn!(pid, core, "could not pin to core");
        }
    }
}
