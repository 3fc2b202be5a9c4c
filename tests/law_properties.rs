//! Invariants of the granule compaction law for random input (the `law` module docs, "One
//! update": steps 4 and 5 and the finiteness rule).
//!
//! For any validated material and settings (every hardening model, linear and non-linear,
//! elastic dilation on and off, slow compression on and off, times from 0 to huge) and any
//! finite pressures (negatives and magnitudes up to 1e300 and `f64::MAX` included) and steps
//! `dt` in (0, 1]:
//!
//! - every update succeeds, `alpha` and `alpha_target` stay in `[alpha_min, 1]`, and the
//!   pressure vector stays finite;
//! - `alpha_target` never decreases on a step where the averaged pressure rises above its
//!   previous maximum (the loading branch, detected by `pressure().max` rising);
//!
//! and a non-finite `p_this` or `dt`, or `dt <= 0`, is an error that leaves the state exactly
//! as it was.

use proptest::prelude::*;
use rapier_powder::{GranuleState, Hardening, Material, PowderError, Settings};

/// A time in seconds: 0 (instant / no averaging), small, ordinary, large, huge.
fn time() -> impl Strategy<Value = f64> {
    prop_oneof![
        Just(0.0),
        1e-9..1e-3,
        1e-3..1.0,
        1.0..1e6,
        Just(1e300),
        Just(f64::MIN_POSITIVE),
    ]
}

/// A finite pressure: ordinary magnitudes of either sign, zero, and huge ones.
fn pressure() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => -0.02..0.02,
        2 => -1.0..1.0,
        1 => Just(0.0),
        1 => Just(1e300),
        1 => Just(-1e300),
        1 => -1e300..1e300,
        1 => Just(f64::MAX),
        1 => Just(f64::MIN),
        1 => Just(f64::MIN_POSITIVE),
        1 => Just(-5e-324),
    ]
}

/// A step in (0, 1].
fn step_dt() -> impl Strategy<Value = f64> {
    prop_oneof![Just(1.0), 1e-12..=1.0, 1e-6..1e-3, Just(5e-324)]
}

fn hardening() -> impl Strategy<Value = Hardening> {
    prop_oneof![
        Just(Hardening::No),
        Just(Hardening::Base),
        Just(Hardening::Exponent),
        Just(Hardening::Exponential),
    ]
}

/// Valid settings and a material that validates with them.
fn model() -> impl Strategy<Value = (Material, Settings)> {
    (
        (
            time(),
            time(),
            hardening(),
            any::<bool>(),
            any::<bool>(),
            any::<bool>(),
        ),
        (
            prop_oneof![Just(1e-6), 1e-3..0.999, Just(0.999_999)],
            prop_oneof![Just(0.0), 0.0..1.0, 1.0..1e3, Just(1e6)],
            prop::option::of(prop_oneof![Just(0.0), 0.0..2.0, Just(100.0)]),
            prop_oneof![Just(0.0), 0.0..=1.0, Just(1.0)],
            prop_oneof![Just(0.0), 1.0..20.0, Just(1e3)],
            prop_oneof![0.05..5.0, Just(1e-3), Just(50.0)],
        ),
    )
        .prop_map(
            |(
                (tau_alpha, tau_p, use_hardening, slow, elastic, non_linear),
                (alpha_min, c0, d, h_unit, h_exp, n),
            )| {
                let settings = Settings {
                    alpha_relaxation_time: tau_alpha,
                    pressure_avg_time: tau_p,
                    use_hardening,
                    slow_compression: slow,
                    elastic_dilation: elastic,
                    non_linear,
                };
                let hardening = match use_hardening {
                    Hardening::Exponential => h_exp,
                    _ => h_unit,
                };
                let material = Material {
                    alpha_min,
                    compressibility: c0,
                    // elastic_dilation needs a dilatability
                    dilatability: if elastic { Some(d.unwrap_or(0.05)) } else { d },
                    hardening: Some(hardening),
                    compression_exponent: Some(n),
                    ..Material::default()
                };
                material
                    .validate(&settings)
                    .expect("the strategy builds valid materials");
                (material, settings)
            },
        )
}

fn in_range(x: f64, alpha_min: f64) -> bool {
    (alpha_min..=1.0).contains(&x)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn state_stays_in_range_and_loading_never_decompresses(
        (material, settings) in model(),
        path in prop::collection::vec((pressure(), step_dt()), 1..60),
    ) {
        let am = material.alpha_min;
        let mut g = GranuleState::new(&material);
        for (k, &(p, dt)) in path.iter().enumerate() {
            let before = g;
            let result = g.update(p, dt, &material, &settings);
            prop_assert!(result.is_ok(), "step {k}: p {p}, dt {dt}: {result:?}");
            prop_assert!(in_range(g.alpha(), am), "step {k}: alpha {}", g.alpha());
            prop_assert!(
                in_range(g.alpha_target(), am),
                "step {k}: alpha_target {}",
                g.alpha_target()
            );
            let pv = g.pressure();
            prop_assert!(
                pv.average.is_finite() && pv.max_lower.is_finite() && pv.max.is_finite(),
                "step {k}: {pv:?}"
            );
            // the all-time maximum is never negative (it starts at 0, tension floors it at 0)
            prop_assert!(pv.max >= 0.0, "step {k}: {pv:?}");
            if pv.max > before.pressure().max {
                // loading: p rose above the old maximum, and became the new one
                prop_assert_eq!(pv.max, pv.average);
                prop_assert!(
                    g.alpha_target() >= before.alpha_target(),
                    "step {k}: loading from {:?} to {:?} lowered alpha_target {} -> {}",
                    before.pressure(),
                    pv,
                    before.alpha_target(),
                    g.alpha_target()
                );
            }
        }
    }

    #[test]
    fn bad_input_is_an_error_and_changes_nothing(
        (material, settings) in model(),
        path in prop::collection::vec((pressure(), step_dt()), 0..20),
        good_p in pressure(),
        good_dt in step_dt(),
        bad in prop_oneof![Just(f64::NAN), Just(f64::INFINITY), Just(f64::NEG_INFINITY)],
        bad_dt in prop_oneof![Just(0.0), Just(-0.0), -1e300..0.0, Just(f64::MIN), Just(-5e-324)],
    ) {
        let mut g = GranuleState::new(&material);
        for &(p, dt) in &path {
            g.update(p, dt, &material, &settings).unwrap();
        }
        let before = g;

        let r = g.update(bad, good_dt, &material, &settings);
        prop_assert!(
            matches!(r, Err(PowderError::NonFinite { quantity: "p_this", .. })),
            "p_this {bad}: {r:?}"
        );
        prop_assert_eq!(g, before);

        let r = g.update(good_p, bad, &material, &settings);
        prop_assert!(
            matches!(r, Err(PowderError::NonFinite { quantity: "dt", .. })),
            "dt {bad}: {r:?}"
        );
        prop_assert_eq!(g, before);

        let r = g.update(bad, bad, &material, &settings);
        prop_assert!(r.is_err());
        prop_assert_eq!(g, before);

        let r = g.update(good_p, bad_dt, &material, &settings);
        prop_assert!(
            matches!(&r, Err(PowderError::OutOfRange { field, .. }) if field == "dt"),
            "dt {bad_dt}: {r:?}"
        );
        prop_assert_eq!(g, before);

        // and the state still takes good input afterwards
        prop_assert!(g.update(good_p, good_dt, &material, &settings).is_ok());
    }
}

#[test]
fn error_messages_name_the_bad_quantity() {
    let m = Material::default();
    let s = Settings::default();
    let mut g = GranuleState::new(&m);
    let e = g.update(f64::NAN, 1e-3, &m, &s).unwrap_err();
    assert_eq!(
        e.to_string(),
        "p_this = NaN is not finite: an update needs finite input"
    );
    let e = g.update(0.001, f64::INFINITY, &m, &s).unwrap_err();
    assert_eq!(
        e.to_string(),
        "dt = inf is not finite: an update needs finite input"
    );
    let e = g.update(0.001, -1e-3, &m, &s).unwrap_err();
    assert_eq!(
        e.to_string(),
        "dt = -0.001 is out of range: allowed (0, inf) s"
    );
    assert_eq!(g, GranuleState::new(&m));
}

#[test]
fn invalid_material_is_an_error_and_changes_nothing() {
    let m = Material::default();
    let s = Settings::default();
    let mut g = GranuleState::new(&m);
    g.update(0.004, 1e-3, &m, &s).unwrap();
    let before = g;
    let bad = Material {
        compressibility: -1.0,
        ..m
    };
    let e = g.update(0.008, 1e-3, &bad, &s).unwrap_err();
    assert!(matches!(
        &e,
        PowderError::OutOfRange { field, .. } if field == "material.compressibility"
    ));
    assert_eq!(g, before);
}
