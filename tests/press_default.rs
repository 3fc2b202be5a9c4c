//! `PressConfig::default()` is the default scene: `assets/punch_press.ron` read back gives
//! exactly the same configuration, field for field.

use rapier_powder::press::PressConfig;

#[test]
fn the_default_configuration_is_the_default_scene_file() -> Result<(), rapier_powder::PowderError> {
    let file = PressConfig::from_ron_file(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/assets/punch_press.ron"
    ))?;
    assert_eq!(file, PressConfig::default());
    Ok(())
}
