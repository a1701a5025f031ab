//! The Python peers some tests run against (pymodbus for the bus, iceoryx2's bindings for the
//! shared memory): the interpreter, a check that it has what a test needs (with the command
//! that installs it), and commands running a test's script unbuffered.

use std::path::Path;
use std::process::Command;

/// The environment variable naming the Python interpreter (default `python3`).
pub const PYTHON_ENV: &str = "VGT_PYTHON";

/// The interpreter to use.
pub fn interpreter() -> String {
    std::env::var(PYTHON_ENV).unwrap_or_else(|_| "python3".to_string())
}

/// Checks that the interpreter imports every module of `modules`, and returns the version of
/// the first one's distribution (`distribution`); an error naming the requirements file that
/// installs them otherwise.
pub fn check(modules: &[&str], distribution: &str, requirements: &Path) -> Result<String, String> {
    let program = format!(
        "import importlib.metadata as m, {}; print(m.version('{distribution}'))",
        modules.join(", ")
    );
    let out = Command::new(interpreter())
        .args(["-c", &program])
        .output()
        .map_err(|e| format!("cannot run {}: {e}", interpreter()))?;
    if out.status.success() {
        Ok(String::from_utf8_lossy(&out.stdout).trim().to_string())
    } else {
        Err(format!(
            "{} lacks {} (pip install -r {}): {}",
            interpreter(),
            modules.join(", "),
            requirements.display(),
            String::from_utf8_lossy(&out.stderr)
        ))
    }
}

/// A command running the script at `path` unbuffered, without writing bytecode beside it.
pub fn command(path: &Path) -> Command {
    let mut cmd = Command::new(interpreter());
    cmd.arg("-u").arg(path).env("PYTHONDONTWRITEBYTECODE", "1");
    cmd
}
