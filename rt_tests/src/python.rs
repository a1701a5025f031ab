//! Running the Python programs in `rt_tests/python/` (iceoryx2's Python bindings, PyPI
//! `iceoryx2`, installed from `rt_tests/python/requirements.txt`).

use std::path::PathBuf;
use std::process::Command;

/// The directory of the Python programs.
pub fn python_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("python")
}

/// A command running `script` (a file in [`python_dir`]) unbuffered.
pub fn command(script: &str) -> Command {
    test_support::python::command(&python_dir().join(script))
}

/// Checks that the interpreter has the `iceoryx2` package (its version), with a message
/// saying how to install it otherwise.
pub fn check_bindings() -> Result<String, String> {
    test_support::python::check(
        &["iceoryx2"],
        "iceoryx2",
        &python_dir().join("requirements.txt"),
    )
}
