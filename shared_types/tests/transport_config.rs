//! The iceoryx2 configuration a process starts from (`IpcConfig::iceoryx_config_from`): in code
//! from iceoryx2's defaults, or a file, whose failures are typed and name it. No test here sets
//! an environment variable (that is `transport_env.rs`, a binary of its own).
#![cfg(feature = "transport")]

use std::path::{Path, PathBuf};
use std::time::Duration;

use shared_types::transport::iceoryx2::config::{Config, ConfigCreationError};
use shared_types::transport::iceoryx2::prelude::{FileName, SemanticString};
use shared_types::transport::{CleanupScope, IpcConfig, IpcNode, Liveness, TransportError};
use shared_types::Prefix;

/// A domain no other test, test run or process on the host uses.
fn domain(test: &str) -> String {
    format!("vgt_cfg_{test}_{}", std::process::id())
}

fn config() -> IpcConfig {
    IpcConfig::new(Prefix::new("cfgtest").unwrap(), Duration::from_millis(100)).unwrap()
}

/// A file in the temporary directory, unique to this process and `name`.
fn temp_file(name: &str, contents: &str) -> PathBuf {
    let path = std::env::temp_dir().join(format!("vgt_{}_{name}", std::process::id()));
    std::fs::write(&path, contents).unwrap();
    path
}

fn load_error(path: &Path) -> (PathBuf, ConfigCreationError) {
    match config().iceoryx_config_from(Some(path)) {
        Err(TransportError::IceoryxConfig { path, source }) => (path, source),
        other => panic!("expected TransportError::IceoryxConfig, got {other:?}"),
    }
}

#[test]
fn without_a_file_the_configuration_is_iceoryx2_defaults_with_the_domain() {
    assert_eq!(
        config().iceoryx_config_from(None).unwrap(),
        Config::default()
    );

    let d = domain("defaults");
    let iox = config()
        .with_domain(&d)
        .unwrap()
        .iceoryx_config_from(None)
        .unwrap();
    let mut expected = Config::default();
    expected.global.prefix = FileName::new(d.as_bytes()).unwrap();
    assert_eq!(iox, expected);
}

#[test]
fn a_missing_file_is_a_typed_error_naming_it() {
    let path = std::env::temp_dir().join(format!("vgt_{}_missing.toml", std::process::id()));
    let (named, source) = load_error(&path);
    assert_eq!(named, path);
    assert_eq!(source, ConfigCreationError::ConfigFileDoesNotExist);
    let message = config()
        .iceoryx_config_from(Some(&path))
        .unwrap_err()
        .to_string();
    assert!(message.contains(&path.display().to_string()), "{message}");
}

#[test]
fn an_invalid_file_is_a_typed_error_naming_it() {
    let path = temp_file("invalid.toml", "[global\nprefix = 3\n");
    let (named, source) = load_error(&path);
    std::fs::remove_file(&path).unwrap();
    assert_eq!(named, path);
    assert_eq!(source, ConfigCreationError::UnableToDeserializeContents);
}

#[test]
fn a_path_iceoryx2_cannot_name_is_a_typed_error_naming_it() {
    // iceoryx2 refuses a file path that ends with a separator (a directory).
    let path = Path::new("/tmp/vgt_not_a_file/");
    match config().iceoryx_config_from(Some(path)) {
        Err(TransportError::Name { name, .. }) => assert_eq!(name, path.display().to_string()),
        other => panic!("expected TransportError::Name, got {other:?}"),
    }
}

#[test]
fn a_file_is_loaded_and_the_domain_still_applies() {
    let path = temp_file(
        "valid.toml",
        "[global]\nprefix = \"vgtfile_\"\n\n[defaults.event]\nmax-listeners = 7\n",
    );
    let without_domain = config().iceoryx_config_from(Some(&path)).unwrap();
    let d = domain("file");
    let with_domain = config()
        .with_domain(&d)
        .unwrap()
        .iceoryx_config_from(Some(&path))
        .unwrap();
    std::fs::remove_file(&path).unwrap();

    assert_eq!(without_domain.global.prefix.as_bytes(), b"vgtfile_");
    assert_eq!(without_domain.defaults.event.max_listeners, 7);
    // Keys the file leaves out keep iceoryx2's defaults.
    assert_eq!(
        without_domain.defaults.publish_subscribe,
        Config::default().defaults.publish_subscribe
    );
    assert_eq!(with_domain.global.prefix.as_bytes(), d.as_bytes());
    assert_eq!(with_domain.defaults.event.max_listeners, 7);
}

/// (`IpcNode::create` reads `VGT_IOX2_CONFIG`: this test expects it unset, as in CI.)
#[test]
fn a_node_is_created_with_the_in_code_configuration_and_listed_with_it() {
    let d = domain("node");
    let config = config().with_domain(&d).unwrap();
    let node = IpcNode::create(&config, "probe").unwrap();
    assert_eq!(
        node.node().config(),
        &config.iceoryx_config_from(None).unwrap()
    );
    let listed = node
        .list_nodes(CleanupScope::Prefix(config.prefix()))
        .unwrap();
    assert_eq!(listed.len(), 1, "{listed:?}");
    assert_eq!(listed[0].name.as_deref(), Some("cfgtest/probe"));
    assert_eq!(listed[0].liveness, Liveness::Alive);
    assert_eq!(listed[0].pid, Some(std::process::id() as i32));
}
