//! A program in a pseudo-terminal, as a person would see it: a tmux server of the test's own
//! (its own socket, so no other tmux is touched) running one command; the screen is read
//! with `capture-pane`, keys are typed with `send-keys`. Dropping the guard kills that
//! server and so the program in it.

use std::process::Command;
use std::time::{Duration, Instant};

/// A tmux server with one session running a command.
pub struct Tmux {
    socket: String,
    session: String,
}

impl Tmux {
    /// Starts `command` (a shell command line) in a detached `width` x `height` session. The
    /// pane stays after the command exits (`remain-on-exit`); a command that exits right
    /// after printing may still lose that output (tmux can mark the pane dead before reading
    /// it), so a command whose last words matter should not end at once.
    pub fn start(name: &str, command: &str, width: u16, height: u16) -> Result<Tmux, String> {
        let socket = format!("vgt-test-{name}-{}", std::process::id());
        let t = Tmux {
            socket,
            session: "test".into(),
        };
        let out = Command::new("tmux")
            .args(["-L", &t.socket, "-f", "/dev/null", "new-session", "-d"])
            .args([
                "-s",
                &t.session,
                "-x",
                &width.to_string(),
                "-y",
                &height.to_string(),
            ])
            .arg(command)
            .output()
            .map_err(|e| format!("cannot run tmux (scripts/test.sh installs it): {e}"))?;
        if !out.status.success() {
            return Err(format!(
                "tmux new-session failed: {}",
                String::from_utf8_lossy(&out.stderr)
            ));
        }
        t.tmux(&["set-option", "-t", "test", "remain-on-exit", "on"])?;
        Ok(t)
    }

    fn tmux(&self, args: &[&str]) -> Result<String, String> {
        let out = Command::new("tmux")
            .args(["-L", &self.socket])
            .args(args)
            .output()
            .map_err(|e| format!("tmux: {e}"))?;
        if out.status.success() {
            Ok(String::from_utf8_lossy(&out.stdout).into_owned())
        } else {
            Err(format!(
                "tmux {args:?}: {}",
                String::from_utf8_lossy(&out.stderr)
            ))
        }
    }

    /// The screen's text now.
    pub fn screen(&self) -> Result<String, String> {
        self.tmux(&["capture-pane", "-p", "-t", &self.session])
    }

    /// Types keys (tmux key names, e.g. `q`, `C-c`).
    pub fn keys(&self, keys: &str) -> Result<(), String> {
        self.tmux(&["send-keys", "-t", &self.session, keys])
            .map(|_| ())
    }

    /// Reads the screen until `pred` holds (returning what it made of it) or `timeout`
    /// passes (an error with the last screen).
    pub fn wait_for<T>(
        &self,
        timeout: Duration,
        mut pred: impl FnMut(&str) -> Option<T>,
    ) -> Result<T, String> {
        let end = Instant::now() + timeout;
        let mut last = String::new();
        while Instant::now() < end {
            last = self.screen()?;
            if let Some(v) = pred(&last) {
                return Ok(v);
            }
            std::thread::sleep(Duration::from_millis(100));
        }
        Err(format!(
            "not on screen within {timeout:?}; last screen:\n{last}"
        ))
    }
}

impl Drop for Tmux {
    fn drop(&mut self) {
        let _ = self.tmux(&["kill-server"]);
    }
}

/// A fresh temporary directory `$TMPDIR/vgt-{name}-…`, removed on drop.
pub fn temp_dir(name: &str) -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix(&format!("vgt-{name}-"))
        .tempdir()
        .expect("a temporary directory")
}
