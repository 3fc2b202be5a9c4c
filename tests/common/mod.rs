//! Scene builders shared by the coupling tests.
#![allow(dead_code)]

pub mod bed;

use rapier_powder::rapier::prelude::*;
use rapier_powder::{CouplingConfig, Material, PowderPipeline, Settings};

#[allow(unused_imports)]
pub use rapier_powder::scene::{
    frictionless_ball as ball, frictionless_wall as wall, square_tube as tube,
};

/// The compaction world at the tests' scale: balls of 1 cm radius, so a 2 cm length unit.
pub fn world(dt: Real, frequency_hz: Real, gravity: Real) -> PhysicsWorld {
    rapier_powder::numerics::compaction_world(dt, frequency_hz, gravity, 0.02)
}

/// The coupling the compaction tests share: forces scaled by 1e-4, the jammed radius mapping.
pub fn jammed_coupling() -> CouplingConfig {
    CouplingConfig {
        stiffness_scale: 1e-4,
        radius_mapping: rapier_powder::RadiusMapping::Jammed { phi_jam: 0.565 },
        ..CouplingConfig::default()
    }
}

/// Settings with no pressure averaging and instant relaxation: the law follows the contacts.
pub fn instant_settings() -> Settings {
    Settings {
        pressure_avg_time: 0.0,
        alpha_relaxation_time: 0.0,
        ..Settings::default()
    }
}

/// A plugin with one material; returns it with the material's id.
pub fn powder(
    settings: Settings,
    config: CouplingConfig,
    material: Material,
) -> (PowderPipeline, rapier_powder::MaterialId) {
    let mut p = PowderPipeline::new(settings, config).expect("valid settings");
    let m = p.add_material(material).expect("valid material");
    (p, m)
}

/// The plugin of the resting-column statics tests: incompressible granules (c0 = 0, so the
/// column is a pure statics problem), forces scaled by 1e-6, no pressure averaging, reading
/// `law_force`.
pub fn statics_powder(
    law_force: rapier_powder::LawForce,
) -> (PowderPipeline, rapier_powder::MaterialId) {
    let material = Material {
        compressibility: 0.0,
        ..Material::default()
    };
    let config = CouplingConfig {
        stiffness_scale: 1e-6,
        law_force,
        ..CouplingConfig::default()
    };
    let settings = Settings {
        pressure_avg_time: 0.0,
        ..Settings::default()
    };
    powder(settings, config, material)
}

/// One Rapier step followed by the plugin's update.
pub fn step(w: &mut PhysicsWorld, p: &mut PowderPipeline) -> rapier_powder::StepReport {
    w.step();
    p.update_world(w).expect("update")
}

/// Asserts that `e` is `OutOfRange { field, value, allowed }` with these values (a NaN value
/// matches a NaN).
pub fn assert_out_of_range_error(
    e: &rapier_powder::PowderError,
    field: &str,
    value: f64,
    allowed: &str,
) {
    match e {
        rapier_powder::PowderError::OutOfRange {
            field: f,
            value: v,
            allowed: a,
        } => {
            assert_eq!(*f, field);
            assert!(
                *v == value || (v.is_nan() && value.is_nan()),
                "{field}: {v} != {value}"
            );
            assert_eq!(*a, allowed, "{field}");
        }
        other => panic!("{field} = {value}: expected OutOfRange, got {other:?}"),
    }
}

/// The two ends of an `allowed` range as the errors write it (`[a, b]`, `(a, b)`, `[a, inf)`,
/// ... followed by words), `inf` as infinity. Panics on anything else: a test reading a
/// limit it cannot parse should say so.
pub fn range_ends(allowed: &str) -> (f64, f64) {
    let parse = |v: &str| -> f64 {
        let v = v.trim();
        if v == "inf" {
            f64::INFINITY
        } else {
            v.parse()
                .unwrap_or_else(|_| panic!("no number `{v}` in `{allowed}`"))
        }
    };
    let inner = allowed
        .trim_start_matches(['[', '('])
        .split([']', ')'])
        .next()
        .unwrap_or_else(|| panic!("no range in `{allowed}`"));
    let (lo, hi) = inner
        .split_once(',')
        .unwrap_or_else(|| panic!("no range in `{allowed}`"));
    (parse(lo), parse(hi))
}
