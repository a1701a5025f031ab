//! Rig files the tests derive from the shipped one, written to temporary files that are
//! removed when dropped (a failing test leaves none behind).

/// `rig_toml` with the first `from` replaced by `to` (which must be there).
pub fn edited(rig_toml: &str, from: &str, to: &str) -> String {
    assert!(rig_toml.contains(from), "the rig file has no `{from}`");
    rig_toml.replacen(from, to, 1)
}

/// `text` in a temporary `.toml` file of its own, removed when the path is dropped.
pub fn written(text: &str) -> tempfile::TempPath {
    let mut file = tempfile::Builder::new()
        .prefix("vgt-rig-")
        .suffix(".toml")
        .tempfile()
        .expect("a temporary rig file");
    std::io::Write::write_all(&mut file, text.as_bytes()).expect("the rig file written");
    file.into_temp_path()
}

/// `rig_toml` (the shipped `config/rig.toml`) with the structure heavier at its hinges and
/// its driven motors (0.05 → 0.15 kg and 0.2 → 0.4 kg): a truth that differs from the
/// controller's model, so its free endplane turns otherwise than the model says.
pub fn heavier_structure(rig_toml: &str) -> String {
    let heavy = edited(
        rig_toml,
        "active_actuator_unit_kg = 0.200",
        "active_actuator_unit_kg = 0.400",
    );
    edited(&heavy, "hinge_kg = 0.050", "hinge_kg = 0.150")
}
