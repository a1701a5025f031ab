//! Rig files the tests derive from the shipped one.

/// `rig_toml` (the shipped `config/rig.toml`) with the structure heavier at its hinges and
/// its driven motors (0.05 → 0.15 kg and 0.2 → 0.4 kg): a truth that differs from the
/// controller's model, so its free endplane turns otherwise than the model says.
pub fn heavier_structure(rig_toml: &str) -> String {
    let heavy = rig_toml
        .replacen(
            "active_actuator_unit_kg = 0.200",
            "active_actuator_unit_kg = 0.400",
            1,
        )
        .replacen("hinge_kg = 0.050", "hinge_kg = 0.150", 1);
    assert_ne!(
        heavy, rig_toml,
        "the rig file's masses are not the shipped ones"
    );
    heavy
}
