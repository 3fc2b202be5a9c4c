//! Force balance: a dynamic punch pressed by a constant force onto a confined bed.
//!
//! At rest the granules push the punch up with exactly the applied force, and with
//! frictionless walls the floor carries the punch force plus the granules' weight.
#![cfg_attr(feature = "f64", allow(clippy::unnecessary_cast))]
mod common;

use approx::assert_relative_eq;
use rapier_powder::rapier::prelude::*;
use rapier_powder::{CouplingConfig, Material, Settings};

#[test]
fn punch_force_equals_what_the_granules_carry() {
    let g: Real = 9.81;
    let mut w = common::world(5e-4, 400.0, g);
    let config = CouplingConfig {
        stiffness_scale: 1e-4,
        ..CouplingConfig::default()
    };
    let settings = Settings {
        pressure_avg_time: 0.0,
        alpha_relaxation_time: 0.0,
        ..Settings::default()
    };
    let (mut powder, mat) = common::powder(
        settings,
        config,
        Material {
            hardening: None,
            ..Material::default()
        },
    );
    let bed = common::bed::bed(&mut w, &mut powder, mat, 5, 4, 0.01, 0.05, false);
    let applied: Real = 20.0;
    w.bodies[bed.punch_body].add_force(Vector::new(0.0, -applied, 0.0), true);
    let mut max_alpha = 0.0f64;
    // A bed under a constant load creeps in bursts (a force chain gives way, the punch
    // follows: 1.5e-4 m/s at step 6,000 of one run, 2e-5 a thousand steps on), so the
    // balance is read once the punch has been at rest for 200 steps, from step 6,000 on.
    let mut at_rest = 0;
    let mut steps = 0;
    while steps < 6000 || at_rest < 200 {
        common::step(&mut w, &mut powder);
        max_alpha = max_alpha.max(powder.totals().max_alpha);
        steps += 1;
        let v = w.bodies[bed.punch_body].linvel();
        at_rest = if v.length() < 1e-4 { at_rest + 1 } else { 0 };
        assert!(
            steps < 20_000,
            "punch still moving at {v:?} after {steps} steps"
        );
    }
    assert!(
        max_alpha > 0.55,
        "the bed compacted (max alpha {max_alpha})"
    );

    let on_punch = powder.force_on(bed.punch);
    assert_relative_eq!(on_punch[1], applied as f64, max_relative = 1e-3);
    let weight: f64 = powder.totals().mass * g as f64;
    let on_floor = powder.force_on(bed.floor);
    assert_relative_eq!(-on_floor[1], applied as f64 + weight, max_relative = 1e-3);
}

/// Overlap reporting: at Rapier's default 30 Hz contacts the loaded bed overlaps far past the
/// 5% bound and the report warns; with the compaction world's stiff contacts it does not.
#[test]
fn soft_contacts_are_reported() {
    for (frequency, expect_warning) in [(30.0, true), (400.0, false)] {
        let mut w = common::world(5e-4, frequency, 9.81);
        let config = CouplingConfig {
            stiffness_scale: 1e-4,
            ..CouplingConfig::default()
        };
        let (mut powder, mat) = common::powder(Settings::default(), config, Material::default());
        let bed = common::bed::bed(&mut w, &mut powder, mat, 4, 3, 0.01, 0.05, false);
        w.bodies[bed.punch_body].add_force(Vector::new(0.0, -20.0, 0.0), true);
        let mut last = None;
        for _ in 0..1500 {
            last = Some(common::step(&mut w, &mut powder));
        }
        let report = last.unwrap();
        assert_eq!(
            report.overlap_warning.is_some(),
            expect_warning,
            "{frequency} Hz: {report:?}"
        );
        if let Some(warning) = report.overlap_warning {
            assert!(warning.max_overlap > 0.05 && warning.bound == 0.05);
        } else {
            assert!(report.max_overlap < 0.05 && report.mean_overlap < report.max_overlap);
        }
    }
}
