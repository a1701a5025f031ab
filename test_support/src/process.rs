//! Child processes for tests: killed on drop, output read line by line with timeouts.

use std::io::{BufRead, BufReader, Read};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::mpsc::{channel, Receiver, RecvTimeoutError};
use std::sync::{Arc, Mutex};
use std::thread;
use std::time::{Duration, Instant};

/// A running child process. Dropping the guard kills the process (SIGKILL) and reaps it, so a
/// failing test never leaves it behind. Only this guard's own child is ever signalled.
pub struct ChildGuard {
    name: String,
    child: Option<Child>,
    lines: Receiver<String>,
    stdout: Arc<Mutex<Vec<String>>>,
    stderr: Arc<Mutex<String>>,
}

impl ChildGuard {
    /// Spawns `command` with stdout and stderr piped (stdin closed).
    pub fn spawn(name: &str, command: &mut Command) -> std::io::Result<Self> {
        Self::spawn_with_stdin(name, command.stdin(Stdio::null()))
    }

    /// Spawns `command` with stdin, stdout and stderr piped: [`ChildGuard::send_line`]
    /// writes to it (the rig emulator takes fault commands there).
    pub fn spawn_interactive(name: &str, command: &mut Command) -> std::io::Result<Self> {
        Self::spawn_with_stdin(name, command.stdin(Stdio::piped()))
    }

    /// Writes one line to the child's stdin (spawned with [`ChildGuard::spawn_interactive`]).
    pub fn send_line(&mut self, line: &str) -> std::io::Result<()> {
        use std::io::Write;
        let stdin = self
            .child
            .as_mut()
            .and_then(|c| c.stdin.as_mut())
            .ok_or_else(|| std::io::Error::other("no stdin"))?;
        writeln!(stdin, "{line}")?;
        stdin.flush()
    }

    fn spawn_with_stdin(name: &str, command: &mut Command) -> std::io::Result<Self> {
        let mut child = command
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()?;
        let (tx, lines) = channel();
        let history = Arc::new(Mutex::new(Vec::new()));
        if let Some(stdout) = child.stdout.take() {
            let history = Arc::clone(&history);
            thread::spawn(move || {
                for line in BufReader::new(stdout).lines() {
                    let Ok(line) = line else { break };
                    if let Ok(mut h) = history.lock() {
                        h.push(line.clone());
                    }
                    // The receiver may be gone or never read: the history still grows.
                    let _ = tx.send(line);
                }
            });
        }
        let stderr = Arc::new(Mutex::new(String::new()));
        if let Some(mut pipe) = child.stderr.take() {
            let sink = Arc::clone(&stderr);
            thread::spawn(move || {
                let mut buf = [0u8; 4096];
                loop {
                    match pipe.read(&mut buf) {
                        Ok(0) | Err(_) => break,
                        Ok(n) => {
                            if let Ok(mut s) = sink.lock() {
                                s.push_str(&String::from_utf8_lossy(&buf[..n]));
                            }
                        }
                    }
                }
            });
        }
        Ok(Self {
            name: name.to_string(),
            child: Some(child),
            lines,
            stdout: history,
            stderr,
        })
    }

    /// The name given at spawn (for messages).
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The process id.
    pub fn pid(&self) -> Option<u32> {
        self.child.as_ref().map(Child::id)
    }

    /// The next stdout line, waiting at most `timeout`. `None` on timeout or end of output.
    pub fn next_line(&self, timeout: Duration) -> Option<String> {
        self.lines.recv_timeout(timeout).ok()
    }

    /// Reads stdout lines until one satisfies `pred` (returned) or `timeout` passes (an error
    /// with what was seen, and stderr).
    pub fn expect_line(
        &self,
        timeout: Duration,
        pred: impl Fn(&str) -> bool,
    ) -> Result<String, String> {
        let deadline = Instant::now() + timeout;
        let mut seen = Vec::new();
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                break;
            }
            match self.lines.recv_timeout(left) {
                Ok(line) if pred(&line) => return Ok(line),
                Ok(line) => seen.push(line),
                Err(RecvTimeoutError::Timeout) => break,
                Err(RecvTimeoutError::Disconnected) => {
                    // Output closed: give stderr's reader a moment to finish.
                    thread::sleep(Duration::from_millis(50));
                    break;
                }
            }
        }
        Err(format!(
            "{}: no matching line within {timeout:?}; stdout so far: {seen:?}; stderr: {}",
            self.name,
            self.stderr()
        ))
    }

    /// Every line the process wrote to stdout so far (whether or not read with
    /// [`ChildGuard::next_line`]).
    pub fn stdout_lines(&self) -> Vec<String> {
        self.stdout.lock().map(|s| s.clone()).unwrap_or_default()
    }

    /// Sends signal `sig` (e.g. `libc::SIGTERM`) to the process.
    pub fn signal(&self, sig: i32) -> std::io::Result<()> {
        let pid = self
            .pid()
            .ok_or_else(|| std::io::Error::other("already reaped"))?;
        let pid = libc::pid_t::try_from(pid).map_err(std::io::Error::other)?;
        // SAFETY: kill(2) on this guard's own child, which it has not reaped yet (so the pid
        // cannot have been reused).
        if unsafe { libc::kill(pid, sig) } == 0 {
            Ok(())
        } else {
            Err(std::io::Error::last_os_error())
        }
    }

    /// The exit status if the process has exited (without waiting).
    pub fn exited(&mut self) -> Option<ExitStatus> {
        let status = self.child.as_mut()?.try_wait().ok()??;
        self.child = None;
        Some(status)
    }

    /// Everything the process wrote to stderr so far.
    pub fn stderr(&self) -> String {
        self.stderr.lock().map(|s| s.clone()).unwrap_or_default()
    }

    /// SIGKILL (`kill -9`) and reap; returns the exit status.
    pub fn kill_9(&mut self) -> std::io::Result<ExitStatus> {
        match self.child.as_mut() {
            Some(child) => {
                // An already exited child makes kill fail; wait still reaps it.
                let _ = child.kill();
                let status = child.wait();
                self.child = None;
                status
            }
            None => Err(std::io::Error::other("already reaped")),
        }
    }

    /// Waits up to `timeout` for the process to exit by itself.
    pub fn wait_timeout(&mut self, timeout: Duration) -> Option<ExitStatus> {
        let deadline = Instant::now() + timeout;
        loop {
            let child = self.child.as_mut()?;
            match child.try_wait() {
                Ok(Some(status)) => {
                    self.child = None;
                    return Some(status);
                }
                Ok(None) => {}
                Err(_) => return None,
            }
            if Instant::now() >= deadline {
                return None;
            }
            thread::sleep(Duration::from_millis(10));
        }
    }

    /// Waits up to `timeout` for a successful exit; an error with stderr otherwise.
    pub fn expect_success(&mut self, timeout: Duration) -> Result<(), String> {
        match self.wait_timeout(timeout) {
            Some(status) if status.success() => Ok(()),
            Some(status) => Err(format!(
                "{} exited with {status}; stderr: {}",
                self.name,
                self.stderr()
            )),
            None => Err(format!(
                "{} did not exit within {timeout:?}; stderr: {}",
                self.name,
                self.stderr()
            )),
        }
    }
}

impl Drop for ChildGuard {
    fn drop(&mut self) {
        if let Some(mut child) = self.child.take() {
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}
