//! The compaction curve is converged: on a small tablet, the punch pressure at relative
//! densities 0.8 and 0.9 changes by less than 5% when the punch travel per step is halved,
//! likewise when the contact stiffness is doubled at the same stiffness scale (the time step
//! scaled with the contact period, as DEM codes set it: `dt / sqrt 2`, so that a substep
//! resolves the stiffer spring as it did the default one) and at the same time step, and
//! when the time step is halved at the same travel per step.
//!
//! What is compared: the held (converged) points of the stop-and-go loading, through one fit
//! of `ln P` against `D` over `0.70 <= D <= 0.95` ([`pressure_at_density`]), averaged over
//! 32 fills (granule seeds 1 to 32; `CONVERGENCE_FILLS=n` sets another count). On 300
//! granules single held points scatter by about 10% (force chains forming and giving way)
//! and the fitted pressure by 4-5% at D 0.8 and 6-9% at D 0.9 from one fill to the next, so
//! a mean of four fills cannot resolve 5%; sixteen carry standard errors of 1.4-1.8% and
//! 2-3%, and the travel check read +5.7% over seeds 1 to 16 where 32 read +4.1%. The measured
//! means, the settings around the default that fail, and the command that prints them are in
//! `docs/convergence.md`.
#![cfg(feature = "report")]

use std::sync::OnceLock;

use rapier_powder::curve::CompactionCurve;
use rapier_powder::press::{Press, PressConfig};
use rapier_powder::report::fits::pressure_at_density;

const DENSITIES: [f64; 2] = [0.8, 0.9];
const RANGE: (f64, f64) = (0.70, 0.95);
/// The fills averaged: granule seeds 1 to `CONVERGENCE_FILLS` (default 32).
fn seeds() -> Vec<u64> {
    let n = std::env::var("CONVERGENCE_FILLS")
        .ok()
        .and_then(|v| v.parse::<u64>().ok())
        .filter(|&n| n >= 1)
        .unwrap_or(32);
    (1..=n).collect()
}

/// The default scene on 300 granules in a 5 mm bore, loaded to D = 0.96 (or 500 MPa: the
/// stroke ends on its target, and one fill in sixteen passes 250 MPa below D = 0.9).
fn small(seed: u64) -> PressConfig {
    let mut c = PressConfig::from_ron_file("assets/punch_press.ron").expect("default scene");
    // Bonds off: the bounds below were measured on the unbonded curve (bonds, pending while
    // the bed is pressed, leave it within 0.5% in D: docs/tablet.md).
    c.material.bond_strength_pa = None;
    c.granules.count = 300;
    c.granules.seed = seed;
    c.die.bore_diameter_mm = 5.0;
    c.die.height_mm = 12.0;
    // The 12 mm die holds the loose column: no feed frame.
    c.die.feed_frame_mm = 0.0;
    c.compression.target_pressure_mpa = 500.0;
    c.compression.target_relative_density = 0.96;
    c.phases.dwell = false;
    c.phases.unloading = false;
    c.phases.ejection = false;
    c
}

/// The contact stiffness times 2 (natural frequency times sqrt 2) at the default scene's
/// stiffness scale, with the time step scaled with the contact period (`dt / sqrt 2`, so a
/// substep resolves the stiffer spring as it did the default one: `2 pi f dt / substeps`
/// unchanged, the DEM practice of a time step set as a fraction of `sqrt(m / k)`), at the
/// same punch speed.
fn stiffness_doubled(c: &mut PressConfig) {
    c.scale_contact_stiffness(2.0, true);
}

/// The contact stiffness doubled at the same time step: the substep resolves the spring
/// less well (`2 pi f dt / substeps` 2.5 to 3.6; at 1e-4 s, 5 to 7.1, this check read -2.5%
/// / -5.3% on the base-hardening scene's four fills).
fn stiffness_doubled_same_dt(c: &mut PressConfig) {
    c.scale_contact_stiffness(2.0, false);
}

/// The fitted pressures at [`DENSITIES`], MPa, for one fill.
fn pressures(config: PressConfig) -> [f64; 2] {
    let mut press = Press::new(config).expect("scene builds");
    press.run(|_, _| {}).expect("run");
    let held = CompactionCurve::from_rows(press.rows()).pairs();
    // The fit reads D = 0.9 inside the held points, not past them.
    assert!(
        held.iter().any(|&(_, d)| d >= 0.9),
        "the run must pass D = 0.9: {held:?}"
    );
    DENSITIES.map(|d| {
        let p = pressure_at_density(&held, d, RANGE);
        p.unwrap_or_else(|| panic!("no fit at D {d}: {held:?}"))
    })
}

/// The mean over [`seeds`] of [`pressures`] for the scene `change` makes, two fills at a
/// time.
fn mean_pressures(change: impl Fn(&mut PressConfig) + Sync) -> [f64; 2] {
    let mut per_seed: Vec<[f64; 2]> = Vec::new();
    for pair in seeds().chunks(2) {
        std::thread::scope(|s| {
            let handles: Vec<_> = pair
                .iter()
                .map(|&seed| {
                    let change = &change;
                    s.spawn(move || {
                        let mut c = small(seed);
                        change(&mut c);
                        pressures(c)
                    })
                })
                .collect();
            per_seed.extend(handles.into_iter().map(|h| h.join().unwrap()));
        });
    }
    [0, 1].map(|i| per_seed.iter().map(|p| p[i]).sum::<f64>() / per_seed.len() as f64)
}

/// The time step halved at the same punch travel per step: the speed doubled, the
/// deceleration, hold and dwell counted in the same number of steps.
fn time_step_halved(c: &mut PressConfig) {
    c.numerics.dt_s *= 0.5;
    c.compression.loading.scale_speed(2.0);
}

/// The default scene's pressures, computed once for all tests.
fn base() -> [f64; 2] {
    static BASE: OnceLock<[f64; 2]> = OnceLock::new();
    *BASE.get_or_init(|| mean_pressures(|_| {}))
}

fn assert_within_5_percent(what: &str, base: [f64; 2], other: [f64; 2]) {
    let changes: Vec<String> = base
        .iter()
        .zip(other)
        .map(|(b, o)| format!("{:+.1}%", 100.0 * (o - b) / b))
        .collect();
    eprintln!("{what}: P at D 0.8 / 0.9 {base:.1?} -> {other:.1?} MPa ({changes:?})");
    for ((d, b), o) in DENSITIES.iter().zip(base).zip(other) {
        let change = (o - b) / b;
        assert!(
            change.abs() < 0.05,
            "{what}: P at D = {d} moved by {:+.1}% ({b:.1} -> {o:.1} MPa)",
            100.0 * change
        );
        // The curve is the MCC-like preset's: tens to hundreds of MPa at these densities.
        assert!(b > 30.0 && b < 1000.0, "P at D = {d}: {b} MPa");
    }
}

#[test]
fn halving_the_travel_per_step_moves_the_curve_by_less_than_5_percent() {
    let half = mean_pressures(|c| c.scale_travel(0.5));
    assert_within_5_percent("travel per step halved", base(), half);
}

#[test]
fn doubling_the_contact_stiffness_moves_the_curve_by_less_than_5_percent() {
    let stiff = mean_pressures(stiffness_doubled);
    assert_within_5_percent("contact stiffness doubled, dt / sqrt 2", base(), stiff);
}

#[test]
fn doubling_the_contact_stiffness_at_the_same_time_step_moves_the_curve_by_less_than_5_percent() {
    let stiff = mean_pressures(stiffness_doubled_same_dt);
    assert_within_5_percent("contact stiffness doubled, same dt", base(), stiff);
}

#[test]
fn halving_the_time_step_moves_the_curve_by_less_than_5_percent() {
    let fine = mean_pressures(time_step_halved);
    assert_within_5_percent("time step halved", base(), fine);
}
