//! The workspace's binaries, as built next to the running test (`target/<profile>/`), and the
//! guarantee that a test never runs a stale one: a binary older than any source file it was
//! built from (cargo's dep-info file beside it lists them) is refused with the command that
//! rebuilds it.
//!
//! (A test cannot build them itself: `cargo test` holds the build directory's lock while its
//! tests run, so a nested `cargo build` would wait for ever.)

use std::path::{Path, PathBuf};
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
    if let Some((newest, source)) = newest_source(&path) {
        assert!(
            built >= newest,
            "{} is older than {}: run `cargo build --workspace --bins` before the tests",
            path.display(),
            source.display()
        );
    }
    path
}

/// The newest of the files the binary at `path` was built from, as listed by cargo's dep-info
/// file `path.d` (sources of the workspace's crates and of their dependencies); `None` when
/// there is no such file (then nothing is known to be newer).
fn newest_source(path: &Path) -> Option<(SystemTime, PathBuf)> {
    let info = std::fs::read_to_string(path.with_extension("d")).ok()?;
    // "target: dep dep ..."; a space inside a path is escaped as "\ ".
    let (_, deps) = info.split_once(": ")?;
    let deps = deps.replace("\\ ", "\u{0}");
    deps.split_whitespace()
        .map(|d| PathBuf::from(d.replace('\u{0}', " ")))
        .filter_map(|p| Some((std::fs::metadata(&p).ok()?.modified().ok()?, p)))
        .max_by_key(|(t, _)| *t)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_newest_dependency_is_found_in_cargos_dep_info() {
        let dir = std::env::temp_dir().join(format!("vgt-depinfo-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let (old, new) = (dir.join("old.rs"), dir.join("with space.rs"));
        std::fs::write(&old, "").unwrap();
        std::fs::write(&new, "").unwrap();
        let past = SystemTime::now() - std::time::Duration::from_secs(3600);
        std::fs::File::options()
            .write(true)
            .open(&old)
            .unwrap()
            .set_modified(past)
            .unwrap();
        let bin = dir.join("bin");
        let escaped = new.display().to_string().replace(' ', "\\ ");
        std::fs::write(
            bin.with_extension("d"),
            format!("{}: {} {escaped}\n", bin.display(), old.display()),
        )
        .unwrap();
        let (_, newest) = newest_source(&bin).expect("dependencies listed");
        assert_eq!(newest, new);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
