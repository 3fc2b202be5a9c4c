//! The law alone, at the corners of its parameter space.

use super::*;

// ---------------------------------------------------------------------------------------
// The law alone, at the corners of its parameter space.
// ---------------------------------------------------------------------------------------

#[test]
fn law_corners_stay_finite_and_in_range() {
    // Every combination of the extreme values the press tests use, along a path that loads
    // to 1e300, holds, unloads into tension to -1e300 and reloads, with steps from the
    // smallest subnormal to 1e300 s.
    let models = [
        (Hardening::No, 0.0),
        (Hardening::Base, 0.0),
        (Hardening::Base, 1.0),
        (Hardening::Exponent, 0.0),
        (Hardening::Exponent, 1.0),
        (Hardening::Exponential, 0.0),
        (Hardening::Exponential, f64::MAX),
    ];
    let path = [
        1e-6, 1e-3, 1.0, 1e3, 1e300, 1e300, 1e-3, 0.0, -1e-3, -1e300, 0.0, 1e-3, 1e300,
    ];
    let steps = [5e-324, 1e-9, 1e-4, 1.0, 1e300];
    let mut cases = 0;
    for alpha_min in [0.01, 0.99] {
        for c0 in [0.0, 1e4] {
            for (model, h) in models {
                for n in [5e-324, 1e300] {
                    for flags in 0..8u8 {
                        for (tau_a, tau_p) in [(0.0, 0.0), (1e6, 0.0), (0.0, 1e6), (1e6, 1e6)] {
                            let settings = Settings {
                                alpha_relaxation_time: tau_a,
                                pressure_avg_time: tau_p,
                                use_hardening: model,
                                slow_compression: flags & 1 != 0,
                                elastic_dilation: flags & 2 != 0,
                                non_linear: flags & 4 != 0,
                            };
                            let material = Material {
                                alpha_min,
                                compressibility: c0,
                                hardening: Some(h),
                                compression_exponent: Some(n),
                                ..Material::default()
                            };
                            let params = LawParams::new(&material, &settings)
                                .unwrap_or_else(|e| panic!("{material:?} {settings:?}: {e}"));
                            let mut g = GranuleState::new(&material);
                            for (k, &p) in path.iter().enumerate() {
                                let dt = steps[k % steps.len()];
                                let at = || format!("{material:?} {settings:?} step {k}");
                                g.step(p, dt, &params)
                                    .unwrap_or_else(|e| panic!("{}: {e}", at()));
                                let pv = g.pressure();
                                assert!(
                                    (alpha_min..=1.0).contains(&g.alpha())
                                        && (alpha_min..=1.0).contains(&g.alpha_target())
                                        && pv.average.is_finite()
                                        && pv.max_lower.is_finite()
                                        && pv.max.is_finite()
                                        && pv.max >= 0.0,
                                    "{}: {g:?}",
                                    at()
                                );
                                if c0 == 0.0 {
                                    assert_eq!(g.alpha(), alpha_min, "{}", at());
                                }
                            }
                            cases += 1;
                        }
                    }
                }
            }
        }
    }
    assert_eq!(cases, 2 * 2 * 7 * 2 * 8 * 4);
}

#[test]
fn fully_compacted_granule_under_rising_load() {
    // No hardening, c0 = 50, alpha_min = 0.5: p = 0.01 takes alpha to exactly 1.
    let material = Material {
        hardening: None,
        ..Material::default()
    };
    let settings = Settings {
        elastic_dilation: true,
        ..common::instant_settings()
    };
    let params = LawParams::new(&material, &settings).unwrap();
    let mut g = GranuleState::new(&material);
    g.step(0.01, 1e-4, &params).unwrap();
    assert_eq!(g.alpha(), 1.0);
    // The load keeps rising: alpha stays 1, the yield state follows the load.
    for p in [0.02, 1.0, 1e3, 1e300, f64::MAX] {
        g.step(p, 1e-4, &params).unwrap();
        assert_eq!(g.alpha(), 1.0, "p = {p}");
        assert_eq!(g.alpha_target(), 1.0, "p = {p}");
        assert_eq!(g.pressure().max, p);
        assert_eq!(g.pressure().max_lower, p);
    }
    // Elastic unloading from there: d c (p - pl) = 0.05 * 50 * -(f64::MAX - 1) = -inf, clamped
    // to alpha_min.
    g.step(1.0, 1e-4, &params).unwrap();
    assert_eq!(g.alpha(), 0.5);
    assert_eq!(g.pressure().max, f64::MAX);

    // A fully compacted granule with base hardening h = 1 has c = 0: it no longer moves on
    // the elastic branch either.
    let material = Material {
        hardening: Some(1.0),
        ..Material::default()
    };
    let settings = Settings {
        use_hardening: Hardening::Base,
        ..settings
    };
    let params = LawParams::new(&material, &settings).unwrap();
    let mut g = GranuleState::new(&material);
    for p in [1e3, 1e300, 1.0, 0.0, 1e300] {
        g.step(p, 1e-4, &params).unwrap();
        assert_eq!(g.alpha(), 1.0, "p = {p}");
    }
}

#[test]
fn compression_exponent_limits_of_the_law() {
    let settings = Settings {
        use_hardening: Hardening::Base,
        non_linear: true,
        ..common::instant_settings()
    };
    let with_n = |n: f64| Material {
        hardening: Some(1.0),
        compression_exponent: Some(n),
        ..Material::default()
    };
    // n = 1e300: c = c0 exactly below omega = 1, the closed form without hardening.
    let m = with_n(1e300);
    let params = LawParams::new(&m, &settings).unwrap();
    let mut g = GranuleState::new(&m);
    for k in 1..=90 {
        let p = 1e-4 * k as f64;
        g.step(p, 1e-4, &params).unwrap();
        let exact = closed_form::no_hardening_alpha(p, 0.5, 50.0);
        assert!((g.alpha() - exact).abs() < 1e-12, "p {p}: {}", g.alpha());
    }
    // n = 5e-324: the first increment at omega = 0 is c0 p; after it omega^n = 1 and c = 0.
    let m = with_n(5e-324);
    let params = LawParams::new(&m, &settings).unwrap();
    let mut g = GranuleState::new(&m);
    g.step(1e-4, 1e-4, &params).unwrap();
    let first = g.alpha();
    assert!((first - (0.5 + 50.0 * 1e-4)).abs() < 1e-15, "{first}");
    for p in [1e-3, 1.0, 1e300] {
        g.step(p, 1e-4, &params).unwrap();
        assert_eq!(g.alpha(), first, "p = {p}");
    }
    // Exponential hardening with h = f64::MAX: c0 / e at omega = 0, then exp(-inf) = 0.
    let m = Material {
        hardening: Some(f64::MAX),
        ..Material::default()
    };
    for non_linear in [false, true] {
        let s = Settings {
            use_hardening: Hardening::Exponential,
            non_linear,
            ..settings
        };
        let m = Material {
            compression_exponent: Some(2.0),
            ..m
        };
        let params = LawParams::new(&m, &s).unwrap();
        let mut g = GranuleState::new(&m);
        g.step(1e-4, 1e-4, &params).unwrap();
        let first = g.alpha();
        assert!(
            (first - (0.5 + 50.0 / std::f64::consts::E * 1e-4)).abs() < 1e-15,
            "{first}"
        );
        for p in [1e-3, 1e300] {
            g.step(p, 1e-4, &params).unwrap();
            assert_eq!(g.alpha(), first, "non_linear {non_linear}, p = {p}");
        }
    }
}

#[test]
fn alpha_min_past_its_ends_is_refused() {
    for a in [0.0, 1.0] {
        let mut c = small();
        c.material.alpha_min = a;
        assert_refused(c, "material.alpha_min", a, "(0, 1)");
    }
    for c0 in [-5e-324, f64::INFINITY] {
        let mut c = small();
        c.material.compressibility = c0;
        assert_refused(c, "material.compressibility", c0, "[0, inf)");
    }
}
