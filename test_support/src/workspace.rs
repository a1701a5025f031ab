//! The workspace's binaries, as built next to the running test (`target/<profile>/`), and the
//! guarantee that a test never runs a stale one: a binary older than any source file of the
//! workspace's crates is refused with the command that rebuilds it.
//!
//! (A test cannot build them itself: `cargo test` holds the build directory's lock while its
//! tests run, so a nested `cargo build` would wait for ever.)

use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use std::time::SystemTime;

/// The workspace's root directory (the folder of the top-level `Cargo.toml`).
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("test_support lives in the workspace root")
        .to_path_buf()
}

/// Path of the workspace binary `name`, refused when missing or older than the sources
/// (`scripts/test.sh` builds them all first).
///
/// # Panics
/// When the binary is missing or stale: the message says how to build it.
pub fn binary(name: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    // target/<profile>/deps/<test> -> target/<profile>/<name>
    let dir = exe
        .parent()
        .and_then(|d| d.parent())
        .expect("target directory");
    let path = dir.join(name);
    let built = std::fs::metadata(&path)
        .and_then(|m| m.modified())
        .unwrap_or_else(|_| {
            panic!(
                "{} is not built: run `cargo build --workspace --bins` first",
                path.display()
            )
        });
    if let Some((newest, source)) = newest_source() {
        assert!(
            built >= *newest,
            "{} is older than {}: run `cargo build --workspace --bins` before the tests",
            path.display(),
            source.display()
        );
    }
    path
}

/// The newest source file of the crates that are built into binaries (their `src/` folders,
/// their manifests and the lock file), computed once per test binary.
fn newest_source() -> Option<&'static (SystemTime, PathBuf)> {
    static NEWEST: OnceLock<Option<(SystemTime, PathBuf)>> = OnceLock::new();
    NEWEST
        .get_or_init(|| {
            let root = root();
            let mut newest: Option<(SystemTime, PathBuf)> = None;
            let mut consider = |p: PathBuf| {
                if let Ok(t) = std::fs::metadata(&p).and_then(|m| m.modified()) {
                    if newest.as_ref().is_none_or(|(n, _)| t > *n) {
                        newest = Some((t, p));
                    }
                }
            };
            consider(root.join("Cargo.lock"));
            consider(root.join("Cargo.toml"));
            let Ok(entries) = std::fs::read_dir(&root) else {
                return newest;
            };
            for entry in entries.flatten() {
                let krate = entry.path();
                // Test-only crates are not inside any binary the tests launch.
                let name = entry.file_name();
                if name == "test_support" || name == "rt_tests" || name == "target" {
                    continue;
                }
                if krate.join("Cargo.toml").is_file() {
                    consider(krate.join("Cargo.toml"));
                    visit(&krate.join("src"), &mut consider);
                }
            }
            newest
        })
        .as_ref()
}

fn visit(dir: &Path, consider: &mut impl FnMut(PathBuf)) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let p = entry.path();
        if p.is_dir() {
            visit(&p, consider);
        } else {
            consider(p);
        }
    }
}
