//! `--material FILE.ron` (`examples/shared/material.rs`, shared by `punch_press`,
//! `tabletability` and `granule_count`): the scene's material replaced by a file's, the scene
//! `calibrate`'s header names, and the warning when it is not the scene pressed.

use std::path::{Path, PathBuf};

use rapier_powder::press::PressConfig;

#[path = "../examples/shared/material.rs"]
mod material;
use material::apply_material;

fn write(name: &str, text: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("rapier_powder_material_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join(name);
    std::fs::write(&file, text).unwrap();
    file
}

/// The MCC material with `compressibility` replaced, behind `header`.
fn material_text(header: &str, compressibility: f64) -> String {
    let mcc = std::fs::read_to_string("assets/materials/exponential/mcc.ron").unwrap();
    let mut m = rapier_powder::Material::from_ron_file("assets/materials/exponential/mcc.ron")
        .unwrap_or_else(|e| panic!("{e}\n{mcc}"));
    m.compressibility = compressibility;
    let body = ron::ser::to_string_pretty(&m, ron::ser::PrettyConfig::default()).unwrap();
    format!("{header}{body}\n")
}

#[test]
fn a_calibrated_material_replaces_the_scenes_and_names_its_scene() {
    let header = "// Fitted by `cargo run --release --example calibrate` to \
                  assets/measured/default_scene_mcc.csv on assets/calibration_scene.ron \
                  (exponential, the mean of 4 fills):\n// compressibility 500.0000.\n";
    let file = write("fitted.ron", &material_text(header, 500.0));
    let mut config = PressConfig::default();
    let source = apply_material(&mut config, &file).unwrap();
    assert_eq!(config.material.compressibility, 500.0);
    assert_eq!(
        source.fitted_on.as_deref(),
        Some("assets/calibration_scene.ron")
    );
    assert_eq!(
        source.describe(),
        format!(
            "{} (fitted on assets/calibration_scene.ron)",
            file.display()
        )
    );
    source.announce(Path::new("assets/punch_press.ron"));
    assert!(
        source.header.contains("compressibility 500.0000"),
        "{}",
        source.header
    );
    let warning = source
        .scene_warning(Path::new("assets/punch_press.ron"))
        .expect("another scene warns");
    assert!(
        warning.contains("fitted on assets/calibration_scene.ron")
            && warning.contains("assets/punch_press.ron"),
        "{warning}"
    );
    assert_eq!(
        source.scene_warning(Path::new("assets/calibration_scene.ron")),
        None
    );
}

#[test]
fn a_material_without_a_header_or_out_of_range_is_read_or_refused() {
    let file = write("plain.ron", &material_text("", 700.0));
    let mut config = PressConfig::default();
    let source = apply_material(&mut config, &file).unwrap();
    assert_eq!(source.fitted_on, None);
    assert_eq!(source.describe(), file.display().to_string());
    assert_eq!(
        source.scene_warning(Path::new("assets/punch_press.ron")),
        None
    );

    let file = write("bad.ron", &material_text("", -1.0));
    let before = PressConfig::default();
    let mut config = before.clone();
    let e = apply_material(&mut config, &file).unwrap_err().to_string();
    assert!(e.contains("compressibility"), "{e}");
    assert_eq!(
        config.material, before.material,
        "a refused file changes nothing"
    );

    let e = apply_material(&mut config, Path::new("no/such/material.ron"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("no/such/material.ron"), "{e}");
}
