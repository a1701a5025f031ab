//! Running the Python programs in `rt_tests/python/` (iceoryx2's Python bindings, PyPI
//! `iceoryx2`, installed from `rt_tests/python/requirements.txt`).

use std::path::PathBuf;
use std::process::Command;

/// The environment variable naming the Python interpreter (default `python3`).
pub const PYTHON_ENV: &str = "VGT_PYTHON";

/// The interpreter to use.
pub fn interpreter() -> String {
    std::env::var(PYTHON_ENV).unwrap_or_else(|_| "python3".to_string())
}

/// The directory of the Python programs.
pub fn python_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("python")
}

/// A command running `script` (a file in [`python_dir`]) unbuffered.
pub fn command(script: &str) -> Command {
    let mut cmd = Command::new(interpreter());
    cmd.arg("-u")
        .arg(python_dir().join(script))
        .env("PYTHONDONTWRITEBYTECODE", "1");
    cmd
}

/// Checks that the interpreter runs and has the `iceoryx2` package, with a message saying
/// how to install it otherwise.
pub fn check_bindings() -> Result<String, String> {
    let out = Command::new(interpreter())
        .args([
            "-c",
            "import importlib.metadata as m, iceoryx2; print(m.version('iceoryx2'))",
        ])
        .output()
        .map_err(|e| format!("cannot run {}: {e}", interpreter()))?;
    if out.status.success() {
        Ok(String::from_utf8_lossy(&out.stdout).trim().to_string())
    } else {
        Err(format!(
            "{} has no usable iceoryx2 package (pip install -r {}): {}",
            interpreter(),
            python_dir().join("requirements.txt").display(),
            String::from_utf8_lossy(&out.stderr)
        ))
    }
}
