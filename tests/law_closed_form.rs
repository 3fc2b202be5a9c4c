//! The granule compaction law (the `law` module docs, "One update") against values worked out
//! by hand.
//!
//! Every branch of step 3 and every hardening model of step 2 is driven from a state where
//! the arithmetic is easy, and the expected value is written out in a comment next to the
//! assertion. The explicit update with base and with exponential hardening is checked against
//! the exact solution of the continuous law (`closed_form::base_hardening_alpha`,
//! `exponential_hardening_alpha`) at first order, and the
//! no-hardening law is checked to be independent of the number of steps a path takes.
//!
//! Unless a test is about them, averaging and relaxation are switched off
//! (`pressure_avg_time = 0`, `alpha_relaxation_time = 0`), so `alpha = alpha_target` and the
//! averaged pressure is the instantaneous one.

use std::f64::consts::E;

use approx::assert_relative_eq;
use rapier_powder::law::closed_form::{
    base_hardening_alpha, exponential_hardening_alpha, no_hardening_alpha,
};
use rapier_powder::{GranuleState, Hardening, LawParams, Material, PressureVector, Settings};

/// Round-off tolerance for a handful of operations on numbers of order 1.
const TOL: f64 = 1e-12;

/// A material with the given law coefficients (Young's modulus and density do not enter the
/// law).
fn material(alpha_min: f64, c0: f64, d: Option<f64>, h: Option<f64>, n: Option<f64>) -> Material {
    Material {
        alpha_min,
        compressibility: c0,
        dilatability: d,
        hardening: h,
        compression_exponent: n,
        ..Material::default()
    }
}

/// alpha_min 0.5, c0 50, d 0.1 (so d c0 = 5), no hardening coefficient.
fn plain() -> Material {
    material(0.5, 50.0, Some(0.1), None, None)
}

/// No averaging, instant relaxation, no hardening, no elastic branch.
fn instant() -> Settings {
    Settings {
        alpha_relaxation_time: 0.0,
        pressure_avg_time: 0.0,
        ..Settings::default()
    }
}

/// Drives a fresh granule through `path` with step `dt`; returns the state after each step.
fn drive(material: &Material, settings: &Settings, path: &[f64], dt: f64) -> Vec<GranuleState> {
    let mut g = GranuleState::new(material);
    path.iter()
        .map(|&p| {
            g.update(p, dt, material, settings).expect("valid update");
            g
        })
        .collect()
}

fn pv(average: f64, max_lower: f64, max: f64) -> PressureVector {
    PressureVector {
        average,
        max_lower,
        max,
    }
}

fn assert_pressure(actual: PressureVector, expected: PressureVector) {
    assert_relative_eq!(actual.average, expected.average, epsilon = TOL);
    assert_relative_eq!(actual.max_lower, expected.max_lower, epsilon = TOL);
    assert_relative_eq!(actual.max, expected.max, epsilon = TOL);
}

#[test]
fn new_granule_is_uncompressed() {
    let g = GranuleState::new(&plain());
    assert_eq!(g.alpha(), 0.5);
    assert_eq!(g.alpha_target(), 0.5);
    assert_eq!(g.pressure(), pv(0.0, 0.0, 0.0));
}

// ---------------------------------------------------------------------------------------
// Step 3, loading, and the closed forms of monotonic loading.
// ---------------------------------------------------------------------------------------

#[test]
fn no_hardening_loading_is_linear_in_pressure() {
    let s = drive(&plain(), &instant(), &[0.004], 1e-4);
    // alpha = alpha_min + c0 (p - pm) = 0.5 + 50 * (0.004 - 0) = 0.7
    assert_relative_eq!(s[0].alpha_target(), 0.7, epsilon = TOL);
    assert_relative_eq!(s[0].alpha(), 0.7, epsilon = TOL);
    assert_relative_eq!(
        s[0].alpha(),
        no_hardening_alpha(0.004, 0.5, 50.0),
        epsilon = TOL
    );
    // loading sets pm = pl = p
    assert_pressure(s[0].pressure(), pv(0.004, 0.004, 0.004));
}

#[test]
fn plastic_loading_adds_c_times_the_excess_over_the_old_maximum() {
    let s = drive(&plain(), &instant(), &[0.002, 0.004], 1e-4);
    // step 1: 0.5 + 50 * 0.002 = 0.6, pm = 0.002
    assert_relative_eq!(s[0].alpha(), 0.6, epsilon = TOL);
    assert_pressure(s[0].pressure(), pv(0.002, 0.002, 0.002));
    // step 2: 0.6 + 50 * (0.004 - 0.002) = 0.7, pm = pl = 0.004
    assert_relative_eq!(s[1].alpha(), 0.7, epsilon = TOL);
    assert_pressure(s[1].pressure(), pv(0.004, 0.004, 0.004));
}

#[test]
fn closed_forms_by_hand() {
    // no hardening: min(1, 0.5 + 50 p)
    assert_relative_eq!(no_hardening_alpha(0.004, 0.5, 50.0), 0.7, epsilon = TOL);
    assert_eq!(no_hardening_alpha(0.02, 0.5, 50.0), 1.0); // 0.5 + 1.0 clamped
    assert_eq!(no_hardening_alpha(-0.01, 0.5, 50.0), 0.5); // p < 0 is p = 0
    // base, alpha_min 0.5, c0 50, h 0.5: x = h c0 p / (1 - alpha_min) = 50 p, and
    // alpha = 0.5 + 0.5 (1 - exp(-x)) / 0.5 = 1.5 - exp(-50 p). At p = 0.01: 1.5 - e^-0.5.
    assert_relative_eq!(
        base_hardening_alpha(0.01, 0.5, 50.0, 0.5),
        1.5 - (-0.5f64).exp(),
        epsilon = TOL
    );
    // h = 0 is no hardening
    assert_relative_eq!(
        base_hardening_alpha(0.004, 0.5, 50.0, 0.0),
        0.7,
        epsilon = TOL
    );
    // h = 1 saturates: omega -> 1 only as p -> inf; at x = ln 2 omega = 1/2, alpha = 0.75
    // (x = c0 p / 0.5 = 100 p, so p = ln 2 / 100)
    assert_relative_eq!(
        base_hardening_alpha(2f64.ln() / 100.0, 0.5, 50.0, 1.0),
        0.75,
        epsilon = TOL
    );
    // exponential, alpha_min 0.5, c0 50 e, h 2: x = c0 p / (e (1 - alpha_min)) = 100 p and
    // omega = ln(1 + 2 x) / 2. At p = (e - 1) / 200, 1 + 2x = e: omega = 1/2, alpha = 0.75.
    assert_relative_eq!(
        exponential_hardening_alpha((E - 1.0) / 200.0, 0.5, 50.0 * E, 2.0),
        0.75,
        epsilon = TOL
    );
    // fully dense at p = (e^h - 1) e (1 - alpha_min) / (h c0) = (e^2 - 1) / 200, and clamped
    // beyond
    let dense = (E * E - 1.0) / 200.0;
    assert_relative_eq!(
        exponential_hardening_alpha(dense, 0.5, 50.0 * E, 2.0),
        1.0,
        epsilon = TOL
    );
    assert_eq!(
        exponential_hardening_alpha(2.0 * dense, 0.5, 50.0 * E, 2.0),
        1.0
    );
    // h = 0: c = c0 / e throughout, alpha = 0.5 + (c0 / e) p = 0.5 + 50 p
    assert_relative_eq!(
        exponential_hardening_alpha(0.004, 0.5, 50.0 * E, 0.0),
        0.7,
        epsilon = TOL
    );
}

// ---------------------------------------------------------------------------------------
// Step 2, each hardening model, one step from an easy state and a second step.
// ---------------------------------------------------------------------------------------

/// Runs two loading steps `p1`, `p2` twice: with instant relaxation, and with
/// `slow_compression` (alpha_relaxation_time 1 s, dt 0.01 s, so alpha moves by 0.01 per step
/// and lags far behind its target). The hardened `c` must be evaluated at omega of
/// `alpha_target`, so both runs give the same targets; a law that used omega(alpha) would give
/// the slow run a larger second increment. Returns the two targets of the instant run.
fn two_loading_steps(
    material: &Material,
    hardening: Hardening,
    non_linear: bool,
    p: [f64; 2],
) -> [f64; 2] {
    let fast = Settings {
        use_hardening: hardening,
        non_linear,
        ..instant()
    };
    let slow = Settings {
        slow_compression: true,
        alpha_relaxation_time: 1.0,
        ..fast
    };
    let f = drive(material, &fast, &p, 0.01);
    let s = drive(material, &slow, &p, 0.01);
    for k in 0..2 {
        assert_relative_eq!(f[k].alpha(), f[k].alpha_target(), epsilon = 0.0);
        assert_relative_eq!(s[k].alpha_target(), f[k].alpha_target(), epsilon = TOL);
        // slow: alpha = alpha_min + 0.01 (k + 1), far below the target
        let lag = material.alpha_min + 0.01 * (k + 1) as f64;
        assert_relative_eq!(s[k].alpha(), lag, epsilon = TOL);
        assert!(s[k].alpha() < s[k].alpha_target() - 0.01);
    }
    [f[0].alpha_target(), f[1].alpha_target()]
}

#[test]
fn base_hardening_linear() {
    let m = material(0.5, 50.0, None, Some(0.5), None);
    let [a1, a2] = two_loading_steps(&m, Hardening::Base, false, [0.004, 0.006]);
    // step 1 from omega 0: c = 50 (1 - 0.5 * 0) = 50, alpha = 0.5 + 50 * 0.004 = 0.7
    assert_relative_eq!(a1, 0.7, epsilon = TOL);
    // step 2: omega = (0.7 - 0.5) / 0.5 = 0.4, c = 50 (1 - 0.5 * 0.4) = 40,
    // alpha = 0.7 + 40 * (0.006 - 0.004) = 0.78
    // (with omega(alpha) of the slow run, 0.02: c = 49.5 and 0.799)
    assert_relative_eq!(a2, 0.78, epsilon = TOL);
}

#[test]
fn base_hardening_non_linear() {
    let m = material(0.5, 50.0, None, Some(0.5), Some(2.0));
    let [a1, a2] = two_loading_steps(&m, Hardening::Base, true, [0.004, 0.006]);
    // step 1: c = 50 (1 - 0.5 * 0^2) = 50, alpha = 0.7
    assert_relative_eq!(a1, 0.7, epsilon = TOL);
    // step 2: omega = 0.4, c = 50 (1 - 0.5 * 0.4^2) = 50 * 0.92 = 46,
    // alpha = 0.7 + 46 * 0.002 = 0.792 ((h omega)^2 instead would give c = 48, 0.796)
    assert_relative_eq!(a2, 0.792, epsilon = TOL);
}

#[test]
fn yes_is_base_hardening() {
    let s = Settings::from_fix_command("use_hardening yes").unwrap();
    assert_eq!(s.use_hardening, Hardening::Base);
}

#[test]
fn exponent_hardening_linear() {
    let m = material(0.5, 16.0, None, Some(0.5), None);
    let [a1, a2] = two_loading_steps(&m, Hardening::Exponent, false, [0.015625, 0.0234375]);
    // step 1: c = 16^(1 - 0.5 * 0) = 16, alpha = 0.5 + 16 * 0.015625 = 0.75
    assert_relative_eq!(a1, 0.75, epsilon = TOL);
    // step 2: omega = 0.25 / 0.5 = 0.5, c = 16^(1 - 0.5 * 0.5) = 16^0.75 = 8,
    // alpha = 0.75 + 8 * (0.0234375 - 0.015625) = 0.75 + 8 * 0.0078125 = 0.8125
    assert_relative_eq!(a2, 0.8125, epsilon = TOL);
}

#[test]
fn exponent_hardening_non_linear() {
    let m = material(0.5, 16.0, None, Some(0.5), Some(0.5));
    let [a1, a2] = two_loading_steps(&m, Hardening::Exponent, true, [0.015625, 0.0234375]);
    // step 1: c = 16^(1 - 0^0.5) = 16, alpha = 0.75
    assert_relative_eq!(a1, 0.75, epsilon = TOL);
    // step 2: omega = 0.5, (h omega)^n = 0.25^0.5 = 0.5, c = 16^0.5 = 4,
    // alpha = 0.75 + 4 * 0.0078125 = 0.78125
    // (h omega^n = 0.5 * 0.5^0.5 = 0.354 instead would give c = 6.0, 0.797)
    assert_relative_eq!(a2, 0.78125, epsilon = TOL);
}

#[test]
fn exponential_hardening_linear() {
    // c0 = e so that c(omega = 0) = e * exp(-1) = 1
    let m = material(0.5, E, None, Some(2.0), None);
    let [a1, a2] = two_loading_steps(&m, Hardening::Exponential, false, [0.125, 0.225]);
    // step 1: c = e exp(-1 - 0) = 1, alpha = 0.5 + 1 * 0.125 = 0.625
    assert_relative_eq!(a1, 0.625, epsilon = TOL);
    // step 2: omega = 0.125 / 0.5 = 0.25, h omega = 0.5, c = e exp(-1.5) = exp(-0.5),
    // alpha = 0.625 + exp(-0.5) * 0.1 = 0.625 + 0.0606531 = 0.6856531
    assert_relative_eq!(a2, 0.625 + 0.1 * (-0.5f64).exp(), epsilon = TOL);
}

#[test]
fn exponential_hardening_non_linear() {
    let m = material(0.5, E, None, Some(2.0), Some(2.0));
    let [a1, a2] = two_loading_steps(&m, Hardening::Exponential, true, [0.125, 0.225]);
    // step 1: c = e exp(-1 - 0^2) = 1, alpha = 0.625
    assert_relative_eq!(a1, 0.625, epsilon = TOL);
    // step 2: omega = 0.25, (h omega)^2 = 0.25, c = e exp(-1.25) = exp(-0.25),
    // alpha = 0.625 + exp(-0.25) * 0.1 = 0.625 + 0.0778801 = 0.7028801
    // (h omega^2 = 0.125 instead would give exp(-0.125))
    assert_relative_eq!(a2, 0.625 + 0.1 * (-0.25f64).exp(), epsilon = TOL);
}

#[test]
fn exponential_hardening_gives_c0_over_e_when_uncompressed() {
    // As printed on the manual page: c(0) = c0 exp(-1). alpha = 0.5 + (50 / e) * 0.004
    let m = material(0.5, 50.0, None, Some(0.5), None);
    let settings = Settings {
        use_hardening: Hardening::Exponential,
        ..instant()
    };
    let s = drive(&m, &settings, &[0.004], 0.01);
    assert_relative_eq!(s[0].alpha(), 0.5 + 50.0 / E * 0.004, epsilon = TOL);
}

#[test]
fn compressibility_is_clamped_at_zero() {
    // base, h = 1: c = c0 (1 - omega) = 0 at omega = 1, and c0 (1 - 1.5) = -25 -> 0 beyond
    let m = material(0.5, 50.0, None, Some(1.0), None);
    let base = Settings {
        use_hardening: Hardening::Base,
        ..instant()
    };
    let params = LawParams::new(&m, &base).unwrap();
    assert_relative_eq!(params.compressibility(0.0), 50.0, epsilon = TOL);
    assert_relative_eq!(params.compressibility(0.5), 25.0, epsilon = TOL); // 50 (1 - 0.5)
    assert_eq!(params.compressibility(1.0), 0.0);
    assert_eq!(params.compressibility(1.5), 0.0); // 50 * (1 - 1.5) = -25, clamped
    assert_eq!(params.compressibility(f64::NAN), 0.0);
    // omega is clamped to [0, 1]: omega(0.4) = (0.4 - 0.5) / 0.5 -> 0, omega(1.2) -> 1
    assert_eq!(params.omega(0.4), 0.0);
    assert_eq!(params.omega(1.2), 1.0);
    assert_relative_eq!(params.omega(0.75), 0.5, epsilon = TOL);
    // a fully hardened granule (alpha = 1, c = 0) neither compresses nor decompresses
    // under rising load: 0.5 + 50 * 0.02 = 1.5 -> clamped to 1, then c(1) = 0
    let s = drive(&m, &base, &[0.02, 1.0, 1e6], 0.01);
    for g in &s {
        assert_eq!(g.alpha(), 1.0);
    }
}

#[test]
fn non_linear_without_hardening_is_no_hardening() {
    // non_linear has no effect with use_hardening no (and needs no exponent)
    let settings = Settings {
        non_linear: true,
        ..instant()
    };
    let s = drive(&plain(), &settings, &[0.002, 0.004], 0.01);
    // 0.5 + 50 * 0.004 = 0.7
    assert_relative_eq!(s[1].alpha(), 0.7, epsilon = TOL);
}

// ---------------------------------------------------------------------------------------
// Step 1, the sliding average.
// ---------------------------------------------------------------------------------------

#[test]
fn pressure_average_weights_the_new_pressure_by_dt_over_tau() {
    let settings = Settings {
        pressure_avg_time: 0.01,
        ..instant()
    };
    let s = drive(&plain(), &settings, &[0.01, 0.01], 0.002);
    // w = 0.002 / 0.01 = 0.2; step 1: p = 0.2 * 0.01 + 0.8 * 0 = 0.002,
    // alpha = 0.5 + 50 * 0.002 = 0.6
    assert_relative_eq!(s[0].pressure().average, 0.002, epsilon = TOL);
    assert_relative_eq!(s[0].alpha(), 0.6, epsilon = TOL);
    // step 2: p = 0.2 * 0.01 + 0.8 * 0.002 = 0.0036, alpha = 0.5 + 50 * 0.0036 = 0.68
    assert_relative_eq!(s[1].pressure().average, 0.0036, epsilon = TOL);
    assert_pressure(s[1].pressure(), pv(0.0036, 0.0036, 0.0036));
    assert_relative_eq!(s[1].alpha(), 0.68, epsilon = TOL);
}

#[test]
fn pressure_average_weight_is_at_most_one() {
    for dt in [0.01, 0.02, 1.0] {
        let settings = Settings {
            pressure_avg_time: 0.01,
            ..instant()
        };
        let s = drive(&plain(), &settings, &[0.004, 0.002], dt);
        // w = min(1, dt / 0.01) = 1: p = p_this. With w = dt / tau = 2 the second average
        // would be 2 * 0.002 - 0.004 = 0, with 100 it would be -0.198.
        assert_relative_eq!(s[0].pressure().average, 0.004, epsilon = TOL);
        assert_relative_eq!(s[1].pressure().average, 0.002, epsilon = TOL);
    }
}

#[test]
fn pressure_avg_time_zero_means_no_averaging() {
    let s = drive(&plain(), &instant(), &[0.004, 0.001, -0.003], 1e-6);
    // w = 1: the average is p_this however small dt is
    assert_eq!(s[0].pressure().average, 0.004);
    assert_eq!(s[1].pressure().average, 0.001);
    assert_eq!(s[2].pressure().average, -0.003);
}

// ---------------------------------------------------------------------------------------
// Step 3, unloading: the elastic branch, plasticity, and dilation by tension.
// ---------------------------------------------------------------------------------------

#[test]
fn elastic_branch_unload_and_reload() {
    let settings = Settings {
        elastic_dilation: true,
        ..instant()
    };
    // d c = 0.1 * 50 = 5
    let s = drive(
        &plain(),
        &settings,
        &[0.004, 0.002, 0.003, 0.006, -0.002],
        0.01,
    );
    // load: 0.5 + 50 * 0.004 = 0.7, pm = pl = 0.004
    assert_relative_eq!(s[0].alpha(), 0.7, epsilon = TOL);
    // unload to 0.002: 0.7 + 5 * (0.002 - 0.004) = 0.69; pl = 0.002, pm stays 0.004
    assert_relative_eq!(s[1].alpha(), 0.69, epsilon = TOL);
    assert_pressure(s[1].pressure(), pv(0.002, 0.002, 0.004));
    // reload below pm, to 0.003: 0.69 + 5 * (0.003 - 0.002) = 0.695
    assert_relative_eq!(s[2].alpha(), 0.695, epsilon = TOL);
    assert_pressure(s[2].pressure(), pv(0.003, 0.003, 0.004));
    // reload past pm, to 0.006: elastic up to pm then plastic,
    // 0.695 + 5 * (0.004 - 0.003) + 50 * (0.006 - 0.004) = 0.695 + 0.005 + 0.1 = 0.8
    assert_relative_eq!(s[3].alpha(), 0.8, epsilon = TOL);
    assert_pressure(s[3].pressure(), pv(0.006, 0.006, 0.006));
    // unload into tension, to -0.002: the same branch, 0.8 + 5 * (-0.002 - 0.006) = 0.76;
    // pm is not lowered on the elastic branch
    assert_relative_eq!(s[4].alpha(), 0.76, epsilon = TOL);
    assert_pressure(s[4].pressure(), pv(-0.002, -0.002, 0.006));
}

#[test]
fn elastic_reload_past_the_maximum_in_one_step() {
    let settings = Settings {
        elastic_dilation: true,
        ..instant()
    };
    let s = drive(&plain(), &settings, &[0.004, 0.002, 0.006], 0.01);
    // 0.7, 0.69, then 0.69 + 5 * (0.004 - 0.002) + 50 * (0.006 - 0.004) = 0.8:
    // the same as via 0.003 in the test above
    assert_relative_eq!(s[2].alpha(), 0.8, epsilon = TOL);
}

#[test]
fn elastic_branch_uses_the_hardened_compressibility() {
    // base, h 0.5: after loading to 0.004 alpha = 0.7, omega = 0.4, c = 40, d c = 4;
    // unload to 0.002: 0.7 + 4 * (0.002 - 0.004) = 0.692
    let m = material(0.5, 50.0, Some(0.1), Some(0.5), None);
    let settings = Settings {
        elastic_dilation: true,
        use_hardening: Hardening::Base,
        ..instant()
    };
    let s = drive(&m, &settings, &[0.004, 0.002], 0.01);
    assert_relative_eq!(s[1].alpha(), 0.692, epsilon = TOL);
}

#[test]
fn without_elastic_dilation_unloading_changes_nothing() {
    let s = drive(
        &plain(),
        &instant(),
        &[0.004, 0.002, 0.0, 0.003, 0.005],
        0.01,
    );
    // load: 0.7; unload to 0.002, 0, reload to 0.003: alpha stays 0.7, pl follows p
    for (g, p) in s[1..4].iter().zip([0.002, 0.0, 0.003]) {
        assert_relative_eq!(g.alpha(), 0.7, epsilon = TOL);
        assert_pressure(g.pressure(), pv(p, p, 0.004));
    }
    // reload past pm: plastic from pm, 0.7 + 50 * (0.005 - 0.004) = 0.75
    assert_relative_eq!(s[4].alpha(), 0.75, epsilon = TOL);
    assert_pressure(s[4].pressure(), pv(0.005, 0.005, 0.005));
}

#[test]
fn dilation_by_tension() {
    // d c = 5
    let s = drive(
        &plain(),
        &instant(),
        &[0.004, -0.001, -0.003, -0.002, 0.0, 0.001, 0.002],
        0.01,
    );
    // load: 0.7, pm = 0.004
    assert_relative_eq!(s[0].alpha(), 0.7, epsilon = TOL);
    // to -0.001: floor min(0, pl = 0.004) = 0, drop = 0.001; 0.7 - 5 * 0.001 = 0.695;
    // pm = max(0, 0.004 - 0.001) = 0.003
    assert_relative_eq!(s[1].alpha(), 0.695, epsilon = TOL);
    assert_pressure(s[1].pressure(), pv(-0.001, -0.001, 0.003));
    // to -0.003: floor -0.001, drop 0.002; 0.695 - 5 * 0.002 = 0.685; pm = 0.003 - 0.002
    assert_relative_eq!(s[2].alpha(), 0.685, epsilon = TOL);
    assert_pressure(s[2].pressure(), pv(-0.003, -0.003, 0.001));
    // back up to -0.002 and 0: p >= min(0, pl), nothing but pl = p
    assert_relative_eq!(s[3].alpha(), 0.685, epsilon = TOL);
    assert_pressure(s[3].pressure(), pv(-0.002, -0.002, 0.001));
    assert_relative_eq!(s[4].alpha(), 0.685, epsilon = TOL);
    assert_pressure(s[4].pressure(), pv(0.0, 0.0, 0.001));
    // 0.001 = the lowered pm: still nothing (loading needs p > pm)
    assert_relative_eq!(s[5].alpha(), 0.685, epsilon = TOL);
    // re-compression restarts plastically at the lower pm = 0.001, not at 0.004:
    // 0.685 + 50 * (0.002 - 0.001) = 0.735
    assert_relative_eq!(s[6].alpha(), 0.735, epsilon = TOL);
    assert_pressure(s[6].pressure(), pv(0.002, 0.002, 0.002));
}

#[test]
fn tension_lowers_the_maximum_to_zero_at_most() {
    let s = drive(&plain(), &instant(), &[0.004, -0.01, 0.001], 0.01);
    // to -0.01: drop 0.01, 0.7 - 5 * 0.01 = 0.65, pm = max(0, 0.004 - 0.01) = 0
    assert_relative_eq!(s[1].alpha(), 0.65, epsilon = TOL);
    assert_pressure(s[1].pressure(), pv(-0.01, -0.01, 0.0));
    // reload to 0.001: plastic from pm = 0, 0.65 + 50 * 0.001 = 0.7
    assert_relative_eq!(s[2].alpha(), 0.7, epsilon = TOL);
    assert_pressure(s[2].pressure(), pv(0.001, 0.001, 0.001));
}

#[test]
fn tension_without_dilatability_does_not_dilate() {
    let m = material(0.5, 50.0, None, None, None);
    let s = drive(&m, &instant(), &[0.004, -0.01], 0.01);
    // d = 0: alpha stays 0.7; pm = max(0, 0.004 - 0.01) = 0 all the same
    assert_relative_eq!(s[1].alpha(), 0.7, epsilon = TOL);
    assert_pressure(s[1].pressure(), pv(-0.01, -0.01, 0.0));
}

// ---------------------------------------------------------------------------------------
// Step 4, the clamp of the target.
// ---------------------------------------------------------------------------------------

#[test]
fn target_is_clamped_at_one() {
    let s = drive(&plain(), &instant(), &[1.0], 0.01);
    // 0.5 + 50 * 1 = 50.5 -> 1
    assert_eq!(s[0].alpha_target(), 1.0);
    assert_eq!(s[0].alpha(), 1.0);
    assert_pressure(s[0].pressure(), pv(1.0, 1.0, 1.0));
}

#[test]
fn target_is_clamped_at_alpha_min() {
    // fresh granule in tension: 0.5 - 5 * 1 = -4.5 -> 0.5
    let s = drive(&plain(), &instant(), &[-1.0], 0.01);
    assert_eq!(s[0].alpha_target(), 0.5);
    assert_eq!(s[0].alpha(), 0.5);
    // elastic branch far below: 0.7 + 5 * (-1 - 0.004) -> 0.5
    let elastic = Settings {
        elastic_dilation: true,
        ..instant()
    };
    let s = drive(&plain(), &elastic, &[0.004, -1.0], 0.01);
    assert_eq!(s[1].alpha_target(), 0.5);
    assert_eq!(s[1].alpha(), 0.5);
}

// ---------------------------------------------------------------------------------------
// Step 5, relaxation.
// ---------------------------------------------------------------------------------------

#[test]
fn dilation_is_rate_limited() {
    // rate = dt / tau = 0.01 / 0.1 = 0.1
    let settings = Settings {
        alpha_relaxation_time: 0.1,
        ..instant()
    };
    let s = drive(&plain(), &settings, &[0.004, -0.1, -0.1, -0.1], 0.01);
    // compression is instant: 0.7
    assert_relative_eq!(s[0].alpha(), 0.7, epsilon = TOL);
    // tension: target 0.7 - 5 * 0.1 = 0.2 -> 0.5; alpha = max(0.5, 0.7 - 0.1) = 0.6
    assert_eq!(s[1].alpha_target(), 0.5);
    assert_relative_eq!(s[1].alpha(), 0.6, epsilon = TOL);
    // then max(0.5, 0.6 - 0.1) = 0.5, and it stays there
    assert_relative_eq!(s[2].alpha(), 0.5, epsilon = TOL);
    assert_eq!(s[3].alpha(), 0.5);
}

#[test]
fn slow_compression_is_rate_limited() {
    // rate = 0.05 / 1 = 0.05
    let settings = Settings {
        alpha_relaxation_time: 1.0,
        slow_compression: true,
        ..instant()
    };
    let s = drive(&plain(), &settings, &[0.004; 6], 0.05);
    // target 0.7 at once; alpha 0.55, 0.6, 0.65, 0.7, then min(0.7, 0.75) = 0.7
    for (g, a) in s.iter().zip([0.55, 0.6, 0.65, 0.7, 0.7, 0.7]) {
        assert_relative_eq!(g.alpha_target(), 0.7, epsilon = TOL);
        assert_relative_eq!(g.alpha(), a, epsilon = TOL);
    }
    assert!(s[5].alpha() <= s[5].alpha_target());
}

#[test]
fn compression_is_instant_without_slow_compression() {
    // a relaxation time of 1e6 s does not slow compression down
    let settings = Settings {
        alpha_relaxation_time: 1e6,
        ..instant()
    };
    let s = drive(&plain(), &settings, &[0.004, -0.01], 0.01);
    assert_relative_eq!(s[0].alpha(), 0.7, epsilon = TOL);
    // but it does slow dilation: target 0.7 - 5 * 0.01 = 0.65, alpha = 0.7 - 1e-8
    assert_relative_eq!(s[1].alpha_target(), 0.65, epsilon = TOL);
    assert_relative_eq!(s[1].alpha(), 0.7 - 1e-8, epsilon = TOL);
}

#[test]
fn relaxation_time_zero_is_instant_both_ways() {
    let settings = Settings {
        slow_compression: true,
        ..instant()
    };
    let s = drive(&plain(), &settings, &[0.004, -0.1], 1e-9);
    // 0.7 at once even with slow_compression, then down to the clamped 0.5 at once
    assert_relative_eq!(s[0].alpha(), 0.7, epsilon = TOL);
    assert_eq!(s[1].alpha(), 0.5);
}

// ---------------------------------------------------------------------------------------
// Accuracy of the explicit update: base hardening, first order.
// ---------------------------------------------------------------------------------------

/// alpha after loading a fresh granule (hardening `model`, linear) to `p_end` in `n` equal
/// pressure increments.
fn explicit(model: Hardening, m: &Material, p_end: f64, n: usize) -> f64 {
    let settings = Settings {
        use_hardening: model,
        ..instant()
    };
    let params = LawParams::new(m, &settings).unwrap();
    let mut g = GranuleState::new(m);
    for k in 1..=n {
        g.step(p_end * k as f64 / n as f64, 1e-3, &params).unwrap();
    }
    g.alpha()
}

/// The errors of [`explicit`] against `exact` at each of `ns` increments, asserting that each
/// doubling of the count halves the error (observed order within [0.9, 1.1]).
fn assert_first_order(
    model: Hardening,
    m: &Material,
    p_end: f64,
    exact: f64,
    ns: &[usize],
) -> Vec<f64> {
    let errors: Vec<f64> = ns
        .iter()
        .map(|&n| (explicit(model, m, p_end, n) - exact).abs())
        .collect();
    for (w, pair) in errors.windows(2).enumerate() {
        let order = (pair[0] / pair[1]).log2();
        eprintln!(
            "{model:?}: N = {:>4} -> {:>4}: error {:.3e} -> {:.3e}, observed order {order:.3}",
            ns[w],
            ns[w + 1],
            pair[0],
            pair[1]
        );
        assert!(
            (0.9..=1.1).contains(&order),
            "{model:?}: observed order {order} between N = {} and {}: errors {errors:?}",
            ns[w],
            ns[w + 1]
        );
    }
    errors
}

#[test]
fn base_hardening_converges_at_first_order_to_the_closed_form() {
    // alpha_min 0.5, c0 50, h 0.5, loaded to P = 0.01:
    // exact alpha = 1.5 - exp(-50 P) = 1.5 - e^-0.5 = 0.89347 (alpha < 1, no clamp).
    let m = material(0.5, 50.0, None, Some(0.5), None);
    let p_end = 0.01;
    let exact = base_hardening_alpha(p_end, 0.5, 50.0, 0.5);
    assert_relative_eq!(exact, 1.5 - (-0.5f64).exp(), epsilon = TOL);

    let errors = assert_first_order(Hardening::Base, &m, p_end, exact, &[10, 20, 40, 80, 160]);
    // Euler on d omega/dp = a (1 - h omega), a = c0 / (1 - alpha_min) = 100, gives exactly
    // 1 - h omega_N = (1 - h a P / N)^N = (1 - 0.5 / N)^N, and (1 - x/N)^N = e^-x (1 - x^2 /
    // (2N) + ...), so the error in alpha is (1 - alpha_min) / h * e^-x x^2 / (2N)
    // = 1 * 0.6065 * 0.25 / (2N) = 0.0758 / N: 4.74e-4 at N = 160.
    let finest = errors[errors.len() - 1];
    assert!(finest < 5e-4, "error at N = 160: {finest}");
    assert!(
        finest > 4e-4,
        "error at N = 160 smaller than Euler's: {finest}"
    );
    // c decreases with omega and the explicit update takes it at the start of each
    // increment, where it is largest: (1 - x/N)^N < e^-x, so alpha is over-estimated.
    assert!(explicit(Hardening::Base, &m, p_end, 160) > exact);
}

#[test]
fn exponential_hardening_converges_at_first_order_to_the_closed_form() {
    // An MCC-like law, near the default scene's (assets/punch_press.ron: c0 689, h 6.49):
    // alpha_min 0.5, c0 700, h 6, loaded to p = 0.02
    // (a granule's pressure at about 150 MPa of punch pressure in that press, by
    // docs/coupling.md's rule p = (1 + 2K) P / (3 phi Y)):
    // x = c0 p / (e 0.5) = 10.30, omega = ln(1 + 6 x) / 6 = 0.6906, alpha = 0.8453 (< 1).
    let m = material(0.5, 700.0, None, Some(6.0), None);
    let p_end = 0.02;
    let exact = exponential_hardening_alpha(p_end, 0.5, 700.0, 6.0);
    let x = 700.0 * p_end / (E * 0.5);
    assert_relative_eq!(exact, 0.5 + 0.5 * (1.0 + 6.0 * x).ln() / 6.0, epsilon = TOL);
    assert!((0.84..0.85).contains(&exact), "{exact}");

    assert_first_order(
        Hardening::Exponential,
        &m,
        p_end,
        exact,
        &[100, 200, 400, 800, 1600],
    );
    // c falls with omega and the explicit update takes it at the start of each increment,
    // where it is largest: alpha is over-estimated.
    assert!(explicit(Hardening::Exponential, &m, p_end, 1600) > exact);
}

// ---------------------------------------------------------------------------------------
// Path independence without hardening.
// ---------------------------------------------------------------------------------------

/// The path's vertices: load, partial unload, reload above the old maximum, unload into
/// tension, reload above the (lowered) maximum.
const PATH: [f64; 6] = [0.0, 0.004, 0.002, 0.006, -0.002, 0.007];

/// Drives a fresh granule along `PATH`, `per_segment` steps per segment (linear
/// interpolation, every vertex hit exactly).
fn along_path(settings: &Settings, per_segment: usize) -> GranuleState {
    let m = plain();
    let params = LawParams::new(&m, settings).unwrap();
    let mut g = GranuleState::new(&m);
    for seg in PATH.windows(2) {
        for k in 1..=per_segment {
            let t = k as f64 / per_segment as f64;
            let p = if k == per_segment {
                seg[1]
            } else {
                seg[0] + (seg[1] - seg[0]) * t
            };
            g.step(p, 1e-4, &params).unwrap();
        }
    }
    g
}

/// Relative round-off allowed between 10 and 10,000 steps. Without hardening each step adds
/// an increment to alpha_target (about 0.8) with a rounding of at most half an ulp, 1.1e-16
/// relative; 10,000 steps accumulate at most 1.1e-12 (in practice a random walk, ~1e-14).
/// The products c (p_k - p_{k-1}) are exact to 1e-16 of increments of order 1e-5 and the
/// pressure differences of neighbouring points are exact, so they add nothing visible. A law
/// whose increments depended on the step count would differ by ~1e-3.
const PATH_TOL: f64 = 2e-12;

fn assert_same_state(coarse: GranuleState, fine: GranuleState, expected_alpha: f64) {
    let rel = (coarse.alpha() - fine.alpha()).abs() / coarse.alpha();
    assert!(
        rel < PATH_TOL,
        "10 steps: {}, 10,000 steps: {}, relative difference {rel}",
        coarse.alpha(),
        fine.alpha()
    );
    assert_relative_eq!(coarse.alpha(), expected_alpha, epsilon = TOL);
    assert_relative_eq!(fine.alpha(), expected_alpha, epsilon = 1e-11);
    let (pc, pf) = (coarse.pressure(), fine.pressure());
    assert_relative_eq!(pc.average, pf.average, epsilon = 1e-15);
    assert_relative_eq!(pc.max_lower, pf.max_lower, epsilon = 1e-15);
    assert_relative_eq!(pc.max, pf.max, epsilon = 1e-14);
}

#[test]
fn no_hardening_is_path_independent_with_tension() {
    let s = instant();
    let coarse = along_path(&s, 2); // 5 segments x 2 = 10 steps
    let fine = along_path(&s, 2000); // 10,000 steps
    // 0 -> 0.004: 0.7; -> 0.002: nothing; -> 0.006: 0.7 + 50 * 0.002 = 0.8;
    // -> -0.002: tension drop 0.002, 0.8 - 5 * 0.002 = 0.79, pm = 0.006 - 0.002 = 0.004;
    // -> 0.007: 0.79 + 50 * (0.007 - 0.004) = 0.94
    assert_same_state(coarse, fine, 0.94);
    assert_relative_eq!(coarse.pressure().max, 0.007, epsilon = TOL);
}

#[test]
fn no_hardening_elastic_is_path_independent() {
    let s = Settings {
        elastic_dilation: true,
        ..instant()
    };
    let coarse = along_path(&s, 2);
    let fine = along_path(&s, 2000);
    // 0.7; 0.7 + 5 * (0.002 - 0.004) = 0.69; 0.69 + 5 * 0.002 + 50 * 0.002 = 0.8;
    // 0.8 + 5 * (-0.002 - 0.006) = 0.76; 0.76 + 5 * (0.006 + 0.002) + 50 * 0.001 = 0.85
    assert_same_state(coarse, fine, 0.85);
}
