//! The launcher's child processes: started from the binaries next to `vgt`, each in its own
//! process group (a Ctrl-C on the terminal reaches the launcher alone, which then stops them
//! in order), pinned to a core, at the nice value asked for (`vgt launch --nice`), watched,
//! and stopped (SIGTERM, then SIGKILL) when dropped, whatever happens.
//!
//! A child's standard output is read line by line into a channel (the launcher picks what it
//! needs: the emulator's device, the simulator's outcome, the proxy's stop summary); its
//! standard error is the launcher's. The rig emulator's standard input stays with the
//! launcher ([`Process::send_line`]): its fault commands go there, and its end
//! ([`Process::close_stdin`]) tells the emulator to stop once the axes stand still.

use std::io::{BufRead, BufReader, Write};
use std::path::PathBuf;
use std::process::{Child, ChildStdin, Command, ExitStatus, Stdio};
use std::sync::mpsc::{channel, Receiver, TryRecvError};
use std::thread;
use std::time::{Duration, Instant};

/// How a child is tied to the launcher's life.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Tie {
    /// The kernel sends it SIGTERM when the launcher dies (kill -9 included).
    ParentDeath,
    /// It watches its standard input instead (the rig emulator: it must outlive the proxy's
    /// last commands, so it stops on its own once its input closed and the axes stand still).
    Stdin,
}

/// A running child of the launcher.
pub struct Process {
    pub name: &'static str,
    child: Option<Child>,
    stdin: Option<ChildStdin>,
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
        tie: Tie,
        nice: Option<i32>,
    ) -> std::io::Result<Self> {
        use std::os::unix::process::CommandExt;
        let mut cmd = Command::new(sibling(name)?);
        cmd.args(args)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            // Its own process group: the terminal's SIGINT goes to the launcher only.
            .process_group(0);
        if std::env::var_os("RUST_LOG").is_none() {
            cmd.env("RUST_LOG", "warn");
        }
        if tie == Tie::ParentDeath {
            // SAFETY: prctl is async-signal-safe; nothing else runs between fork and exec.
            unsafe {
                cmd.pre_exec(|| {
                    if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM) != 0 {
                        return Err(std::io::Error::last_os_error());
                    }
                    Ok(())
                });
            }
        }
        let mut child = cmd.spawn()?;
        if let Some(core) = core {
            pin(child.id(), core);
        }
        if let Some(n) = nice {
            set_nice(name, child.id(), n);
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
        let stdin = child.stdin.take();
        Ok(Self {
            name,
            child: Some(child),
            stdin,
            lines,
            exited: None,
        })
    }

    /// The process id.
    pub fn pid(&self) -> u32 {
        self.child.as_ref().map_or(0, Child::id)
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

    /// The stdout lines that arrived so far, without waiting.
    pub fn take_lines(&mut self) -> Vec<String> {
        let mut out = Vec::new();
        loop {
            match self.lines.try_recv() {
                Ok(l) => out.push(l),
                Err(TryRecvError::Empty | TryRecvError::Disconnected) => return out,
            }
        }
    }

    /// Every stdout line until the output closes (the process exited) or `timeout` passes.
    pub fn remaining_lines(&mut self, timeout: Duration) -> Vec<String> {
        let end = Instant::now() + timeout;
        let mut out = Vec::new();
        while let Some(left) = end.checked_duration_since(Instant::now()) {
            match self.lines.recv_timeout(left) {
                Ok(l) => out.push(l),
                Err(_) => break,
            }
        }
        out
    }

    /// Writes one line to the child's standard input.
    pub fn send_line(&mut self, line: &str) -> std::io::Result<()> {
        let stdin = self
            .stdin
            .as_mut()
            .ok_or_else(|| std::io::Error::other("its input is closed"))?;
        writeln!(stdin, "{line}")?;
        stdin.flush()
    }

    /// Closes the child's standard input (end of file).
    pub fn close_stdin(&mut self) {
        self.stdin = None;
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

    /// Sends SIGTERM (the processes stop their axes and release their shared memory).
    pub fn terminate(&mut self) {
        if self.exited().is_some() {
            return;
        }
        if let Some(child) = &self.child {
            // SAFETY: kill(2) on our own child, not reaped yet (its pid cannot be reused).
            unsafe {
                libc::kill(child.id() as libc::pid_t, libc::SIGTERM);
            }
        }
    }

    /// Waits up to `grace` for the child to exit by itself; then SIGTERM, two more seconds,
    /// SIGKILL.
    pub fn stop(&mut self, grace: Duration) -> Option<ExitStatus> {
        if self.wait_exit(grace).is_some() {
            return self.exited;
        }
        self.terminate();
        if self.wait_exit(Duration::from_secs(2)).is_some() {
            return self.exited;
        }
        if let Some(child) = &mut self.child {
            let _ = child.kill();
            self.exited = child.wait().ok();
        }
        self.exited
    }

    /// Waits up to `timeout` for the child to exit.
    pub fn wait_exit(&mut self, timeout: Duration) -> Option<ExitStatus> {
        let end = Instant::now() + timeout;
        loop {
            if let Some(s) = self.exited() {
                return Some(s);
            }
            if Instant::now() >= end {
                return None;
            }
            thread::sleep(Duration::from_millis(10));
        }
    }
}

impl Drop for Process {
    fn drop(&mut self) {
        self.close_stdin();
        self.stop(Duration::ZERO);
    }
}

/// Pins process `pid` to one core (best effort: a machine with fewer cores keeps the
/// default placement).
fn pin(pid: u32, core: usize) {
    let cores = thread::available_parallelism().map_or(1, |n| n.get());
    if cores < 2 {
        return;
    }
    // SAFETY: a zeroed cpu_set_t is a valid empty set; sched_setaffinity only reads it.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_SET(core % cores, &mut set);
        if libc::sched_setaffinity(
            pid as libc::pid_t,
            std::mem::size_of::<libc::cpu_set_t>(),
            &set,
        ) != 0
        {
            tracing::debug!(pid, core, "could not pin to core");
        }
    }
}

/// Sets the nice value of `pid` (a negative one needs CAP_SYS_NICE or RLIMIT_NICE); a
/// refusal is a warning: the run goes on at the default priority.
fn set_nice(name: &str, pid: u32, nice: i32) {
    // SAFETY: setpriority(2) on our own child.
    let r = unsafe { libc::setpriority(libc::PRIO_PROCESS, pid as libc::id_t, nice) };
    if r != 0 {
        tracing::warn!(
            pid,
            "cannot give {name} the nice value {nice} (it needs CAP_SYS_NICE): {}",
            std::io::Error::last_os_error()
        );
    }
}
