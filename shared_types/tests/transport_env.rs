//! `VGT_IOX2_CONFIG` read from the environment by every entry point that configures iceoryx2.
//!
//! This binary has a single test on purpose: it sets environment variables, which would race
//! with any other test of the same binary.
#![cfg(feature = "transport")]

use std::time::Duration;

use shared_types::transport::iceoryx2::config::{Config, ConfigCreationError};
use shared_types::transport::{
    list_nodes, remove_dead_nodes, CleanupScope, IpcConfig, IpcNode, TransportError,
    IOX2_CONFIG_ENV,
};
use shared_types::Prefix;

fn expect_config_error<T: std::fmt::Debug>(
    result: Result<T, TransportError>,
    path: &std::path::Path,
) {
    match result {
        Err(TransportError::IceoryxConfig {
            path: named,
            source,
        }) => {
            assert_eq!(named, path);
            assert_eq!(source, ConfigCreationError::ConfigFileDoesNotExist);
        }
        other => panic!("expected TransportError::IceoryxConfig, got {other:?}"),
    }
}

#[test]
fn iox2_config_env_selects_the_file_and_unset_or_empty_means_the_defaults() {
    assert_eq!(IOX2_CONFIG_ENV, "VGT_IOX2_CONFIG");
    let domain = format!("vgt_cfgenv_{}", std::process::id());
    let config = IpcConfig::new(Prefix::new("cfgenv").unwrap(), Duration::from_millis(100))
        .unwrap()
        .with_domain(&domain)
        .unwrap();
    let defaults = config.iceoryx_config_from(None).unwrap();

    // Unset and empty: iceoryx2's defaults (with the domain), a node can be created.
    std::env::remove_var(IOX2_CONFIG_ENV);
    assert_eq!(config.iceoryx_config().unwrap(), defaults);
    std::env::set_var(IOX2_CONFIG_ENV, "");
    assert_eq!(config.iceoryx_config().unwrap(), defaults);
    let node = IpcNode::create(&config, "probe").unwrap();
    assert_eq!(node.node().config(), &defaults);

    // A file that does not exist: every entry point fails with the typed error naming it.
    let missing = std::env::temp_dir().join(format!("vgt_{}_missing.toml", std::process::id()));
    std::env::set_var(IOX2_CONFIG_ENV, &missing);
    expect_config_error(config.iceoryx_config(), &missing);
    expect_config_error(IpcNode::create(&config, "other"), &missing);
    expect_config_error(list_nodes(&config, CleanupScope::All), &missing);
    expect_config_error(remove_dead_nodes(&config, CleanupScope::All), &missing);
    // The node's own methods use the configuration it was created with.
    assert_eq!(
        node.list_nodes(CleanupScope::Prefix(config.prefix()))
            .unwrap()
            .len(),
        1
    );

    // A valid file is used.
    let file = std::env::temp_dir().join(format!("vgt_{}_env.toml", std::process::id()));
    std::fs::write(&file, "[defaults.event]\nmax-listeners = 5\n").unwrap();
    std::env::set_var(IOX2_CONFIG_ENV, &file);
    let loaded = config.iceoryx_config();
    std::env::remove_var(IOX2_CONFIG_ENV);
    std::fs::remove_file(&file).unwrap();
    let loaded = loaded.unwrap();
    assert_eq!(loaded.defaults.event.max_listeners, 5);
    assert_eq!(loaded.global.prefix, defaults.global.prefix);
    assert_ne!(loaded, Config::default());
}
