//! The RON assets and the bad-input fixtures.
//!
//! Every file under `assets/materials/` and `assets/settings/` is read (the directories are
//! listed, so a new asset is covered without touching this file) and must deserialize; the
//! defaults and the manual page's example are pinned to their Rust counterparts. Every file
//! under `tests/bad/` must fail with the error its header names:
//!
//! ```text
//! // variant: Ron | OutOfRange | MissingField
//! // error: <text the error's message contains>
//! ```
//!
//! `material_*.ron` files are read as a [`Material`] and validated with the settings of an
//! optional `// settings: <keyword value pairs>` header line (the fix command's syntax;
//! default settings without it), `settings_*.ron` files as [`Settings`].

use std::path::{Path, PathBuf};

use rapier_powder::{Hardening, Material, PowderError, Settings};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The `.ron` files in `dir`, sorted (there must be at least one).
fn ron_files(dir: &Path) -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|entry| entry.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "ron"))
        .collect();
    files.sort();
    assert!(!files.is_empty(), "no .ron files in {}", dir.display());
    files
}

const MANUAL_EXAMPLE: &str = "fix powder all powder/update alpha_relaxation_time 0.5 \
                              pressure_avg_time 0.01 use_hardening yes elastic_dilation yes \
                              non_linear yes";

#[test]
fn every_material_asset_loads_and_validates() {
    let base = Settings {
        use_hardening: Hardening::Base,
        ..Settings::default()
    };
    for path in ron_files(&root().join("assets/materials")) {
        let m = Material::from_ron_file(&path).unwrap_or_else(|e| panic!("{e}"));
        m.validate(&base)
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        m.validate(&Settings::default())
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    }
}

#[test]
fn every_settings_asset_loads_and_validates() {
    for path in ron_files(&root().join("assets/settings")) {
        let s = Settings::from_ron_file(&path).unwrap_or_else(|e| panic!("{e}"));
        s.validate()
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    }
}

#[test]
fn default_material_asset_is_the_default() {
    let m = Material::from_ron_file(root().join("assets/materials/default.ron")).unwrap();
    assert_eq!(m, Material::default());
}

#[test]
fn default_settings_asset_is_the_default() {
    let s = Settings::from_ron_file(root().join("assets/settings/default.ron")).unwrap();
    assert_eq!(s, Settings::default());
    assert_eq!(
        s,
        Settings::from_fix_command("fix powder all powder/update").unwrap()
    );
}

#[test]
fn manual_example_asset_is_the_manual_line() {
    let s = Settings::from_ron_file(root().join("assets/settings/manual_example.ron")).unwrap();
    assert_eq!(s, Settings::from_fix_command(MANUAL_EXAMPLE).unwrap());
}

#[test]
fn ron_round_trip() {
    // what the crate writes it reads back (the optional fields are skipped when None)
    let m = Material {
        compression_exponent: Some(2.0),
        dilatability: None,
        ..Material::default()
    };
    let text = ron::to_string(&m).unwrap();
    assert_eq!(Material::from_ron_str(&text).unwrap(), m);
    let s = Settings::from_fix_command(MANUAL_EXAMPLE).unwrap();
    let text = ron::to_string(&s).unwrap();
    assert_eq!(Settings::from_ron_str(&text).unwrap(), s);
}

#[test]
fn optional_fields_take_a_bare_value_or_some() {
    let bare = Material::from_ron_str(
        "(alpha_min: 0.5, compressibility: 50.0, hardening: 0.5, youngs_modulus: 8e9, \
         solid_density: 1560.0)",
    )
    .unwrap();
    let some = Material::from_ron_str(
        "(alpha_min: 0.5, compressibility: 50.0, hardening: Some(0.5), youngs_modulus: 8e9, \
         solid_density: 1560.0)",
    )
    .unwrap();
    assert_eq!(bare, some);
    assert_eq!(bare.hardening, Some(0.5));
    assert_eq!(bare.dilatability, None);
    assert_eq!(bare.compression_exponent, None);
    // settings fields all have defaults; `yes` is base in RON too
    let s = Settings::from_ron_str("(use_hardening: yes)").unwrap();
    assert_eq!(
        s,
        Settings {
            use_hardening: Hardening::Base,
            ..Settings::default()
        }
    );
    assert_eq!(Settings::from_ron_str("()").unwrap(), Settings::default());
}

// ---------------------------------------------------------------------------------------
// Malformed RON.
// ---------------------------------------------------------------------------------------

/// Asserts `result` is a `PowderError::Ron` whose message contains every one of `parts`.
fn assert_ron_error<T: std::fmt::Debug>(result: Result<T, PowderError>, parts: &[&str]) {
    let e = result.unwrap_err();
    assert!(matches!(e, PowderError::Ron { .. }), "{e:?}");
    let msg = e.to_string();
    for part in parts {
        assert!(msg.contains(part), "`{msg}` does not contain `{part}`");
    }
}

#[test]
fn malformed_ron_strings() {
    // syntax error: a colon missing after a field name (line:column of the error)
    assert_ron_error(
        Material::from_ron_str(
            "(alpha_min: 0.5, compressibility 50.0, youngs_modulus: 8e9, solid_density: 1.0)",
        ),
        &["RON input", "1:33", "Expected colon"],
    );
    // wrong type
    assert_ron_error(
        Material::from_ron_str(
            "(alpha_min: \"half\", compressibility: 50.0, youngs_modulus: 8e9, \
             solid_density: 1.0)",
        ),
        &["Expected float"],
    );
    // unknown field: named, with the fields that exist
    assert_ron_error(
        Material::from_ron_str(
            "(alpha_min: 0.5, compresibility: 50.0, youngs_modulus: 8e9, solid_density: 1.0)",
        ),
        &[
            "Unexpected field named `compresibility` in `Material`",
            "`compressibility`",
        ],
    );
    // missing required field: named
    assert_ron_error(
        Material::from_ron_str("(alpha_min: 0.5, compressibility: 50.0, youngs_modulus: 8e9)"),
        &["missing field named `solid_density` in `Material`"],
    );
    // settings: unknown field, an unknown hardening model, a flag that is not a boolean
    assert_ron_error(
        Settings::from_ron_str("(alpha_relax_time: 0.5)"),
        &[
            "Unexpected field named `alpha_relax_time` in `Settings`",
            "`alpha_relaxation_time`",
        ],
    );
    assert_ron_error(
        Settings::from_ron_str("(use_hardening: strong)"),
        &[
            "Unexpected variant named `strong` in enum `Hardening`",
            "`exponential`",
        ],
    );
    assert_ron_error(
        Settings::from_ron_str("(non_linear: 1)"),
        &["Expected boolean"],
    );
}

#[test]
fn a_settings_string_is_validated() {
    let e = Settings::from_ron_str("(alpha_relaxation_time: -1.0)").unwrap_err();
    assert!(matches!(
        e,
        PowderError::OutOfRange { ref field, .. } if field == "settings.alpha_relaxation_time"
    ));
}

#[test]
fn a_missing_file_is_an_io_error_naming_it() {
    let path = root().join("assets/materials/no_such_material.ron");
    let e = Material::from_ron_file(&path).unwrap_err();
    assert!(
        matches!(&e, PowderError::Io { path: p, .. } if *p == path),
        "{e:?}"
    );
    assert!(e.to_string().contains("no_such_material.ron"), "{e}");
}

/// The value of the `// key: value` header line of a fixture, if it has one.
fn header<'a>(text: &'a str, key: &str) -> Option<&'a str> {
    let prefix = format!("// {key}: ");
    text.lines()
        .find_map(|l| l.strip_prefix(&prefix))
        .map(str::trim)
}

#[test]
fn every_bad_fixture_fails_with_its_error() {
    let files = ron_files(&root().join("tests/bad"));
    for path in &files {
        let text = std::fs::read_to_string(path).unwrap();
        let name = path.file_name().unwrap().to_str().unwrap();
        let variant = header(&text, "variant").expect(name);
        let expected = header(&text, "error").expect(name);
        let settings =
            Settings::from_fix_command(header(&text, "settings").unwrap_or("")).expect(name);
        let result = if name.starts_with("material_") {
            Material::from_ron_file(path).and_then(|m| m.validate(&settings))
        } else if name.starts_with("settings_") {
            Settings::from_ron_file(path).map(|_| ())
        } else {
            panic!("{name}: a fixture is material_*.ron or settings_*.ron");
        };
        let e = result.expect_err(name);
        let found = match &e {
            PowderError::Ron { path: p, .. } => {
                assert_eq!(
                    p.as_deref(),
                    Some(path.as_path()),
                    "{name}: the error names the file"
                );
                "Ron"
            }
            PowderError::OutOfRange { .. } => "OutOfRange",
            PowderError::MissingField { .. } => "MissingField",
            other => panic!("{name}: unexpected {other:?}"),
        };
        assert_eq!(found, variant, "{name}: {e}");
        let msg = e.to_string();
        assert!(
            msg.contains(expected),
            "{name}: `{msg}` does not contain `{expected}`"
        );
        if found == "Ron" {
            assert!(
                msg.starts_with(&path.display().to_string()),
                "{name}: {msg}"
            );
        }
    }
}

#[test]
fn every_preset_loads_validates_and_orders_travel_per_step() {
    use rapier_powder::press::PressConfig;
    let load = |name: &str| {
        let path = root().join(format!("assets/presets/{name}.ron"));
        let c = PressConfig::from_ron_file(&path).unwrap_or_else(|e| panic!("{name}: {e}"));
        c.validate().unwrap_or_else(|e| panic!("{name}: {e}"));
        c
    };
    let names: Vec<String> = ron_files(&root().join("assets/presets"))
        .iter()
        .map(|p| p.file_stem().unwrap().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names, ["accurate", "balanced", "fast"]);
    let default = PressConfig::from_ron_file(root().join("assets/punch_press.ron")).unwrap();
    // "balanced" is the default scene as it is.
    assert_eq!(load("balanced"), default);
    // The presets differ from it only in the punch travel per step (speed, deceleration and
    // hold steps, the approach's last travel), and "accurate" also in the resize tolerance
    // (the trade-off study's `reference`).
    // The travel per step at a compact height of 1 mm (the speed, or the strain rate).
    let travel = |c: &PressConfig| match c.compression.loading.speed_mm_per_s(1.0) {
        Some(v) => v * c.numerics.dt_s,
        None => panic!("the presets are kinematic"),
    };
    let (fast, accurate) = (load("fast"), load("accurate"));
    assert!(travel(&fast) > travel(&default) && travel(&default) > travel(&accurate));
    for c in [&fast, &accurate] {
        let mut same = c.clone();
        same.compression.loading = default.compression.loading;
        same.compression.decel_steps = default.compression.decel_steps;
        same.compression.accel_steps = default.compression.accel_steps;
        same.compression.hold_steps = default.compression.hold_steps;
        same.compression.stop_tolerance = default.compression.stop_tolerance;
        same.coupling.resize_tolerance = default.coupling.resize_tolerance;
        assert_eq!(same, default);
    }
    assert_eq!(accurate.coupling.resize_tolerance, 0.0);
    assert_eq!(fast.coupling, default.coupling);
    // Each is what the study's variant builds: travel x 2 (speed x 2, deceleration and hold
    // steps / 2, stop tolerance x 2) and, for "accurate", travel / 4 (speed / 4, steps x 4,
    // stop tolerance / 4).
    for (c, k) in [(&fast, 2.0), (&accurate, 0.25)] {
        assert_eq!(travel(c), k * travel(&default));
        assert_eq!(
            c.compression.decel_steps as f64 * k,
            default.compression.decel_steps as f64
        );
        assert_eq!(
            c.compression.hold_steps as f64 * k,
            default.compression.hold_steps as f64
        );
        assert_eq!(
            c.compression.accel_steps.map(|a| a as f64 * k),
            default.compression.accel_steps.map(|a| a as f64)
        );
        let tol = c.compression.stop_tolerance / default.compression.stop_tolerance;
        assert!((tol - k).abs() < 1e-12, "stop tolerance x {tol}, not x {k}");
    }
}

#[test]
fn default_scene_is_mcc_by_exponential_hardening_and_the_base_scene_differs_in_the_law_and_stops() {
    use rapier_powder::Hardening;
    use rapier_powder::press::PressConfig;
    let default = PressConfig::from_ron_file(root().join("assets/punch_press.ron")).unwrap();
    let base = PressConfig::from_ron_file(root().join("assets/punch_press_base.ron")).unwrap();
    base.validate().unwrap();
    assert_eq!(default.settings.use_hardening, Hardening::Exponential);
    assert_eq!(default.material.compressibility, 689.0);
    assert_eq!(default.material.hardening, Some(6.49));
    assert_eq!(base.settings.use_hardening, Hardening::Base);
    assert_eq!(base.material.compressibility, 30.0);
    assert_eq!(base.material.hardening, Some(1.0));
    // Nothing else differs but the law and the numerics each scene is converged on (the base
    // scene: 1e-4 s, 20 mm/s, deceleration 60, the approach to 3e-5 of the height, unloading
    // 30 mm/s, the ejection at the compression's step; the default loads at a strain rate and
    // starts each increment over 30 steps).
    let mut same = base.clone();
    same.settings.use_hardening = default.settings.use_hardening;
    same.material.compressibility = default.material.compressibility;
    same.material.hardening = default.material.hardening;
    // The base scene's material does not bond (its curve is the one validation.md reads).
    same.material.bond_strength_pa = default.material.bond_strength_pa;
    same.compression.decel_steps = default.compression.decel_steps;
    same.compression.accel_steps = default.compression.accel_steps;
    same.compression.stop_tolerance = default.compression.stop_tolerance;
    same.compression.loading = default.compression.loading;
    // and the die: the default fills a 7 mm die from a 9 mm feed frame, the base scene a
    // 16 mm die (the same wall while filling).
    same.die = default.die.clone();
    same.numerics.dt_s = default.numerics.dt_s;
    same.numerics.ejection_dt_s = default.numerics.ejection_dt_s;
    same.phases.unloading_speed_mm_per_s = default.phases.unloading_speed_mm_per_s;
    assert_eq!(same, default);
    // The same punch travel per step at the default's half time step, and the same ejection.
    assert_eq!(base.numerics.dt_s, 2.0 * default.numerics.dt_s);
    assert_eq!(default.numerics.ejection_dt_s, Some(base.numerics.dt_s));
    assert_eq!(
        base.phases.ejection_speed_mm_per_s,
        default.phases.ejection_speed_mm_per_s
    );
}
