//! Hold: a kinematic punch compacts a confined bed, decelerates onto its stop and holds.
//! The held punch, reading the contact springs, keeps its force to 10% at the default relief
//! (0.5) and at the full relief (1.0), both relaxing by a few percent over 1,000 held steps,
//! and the step-to-step force noise during steady compaction is small; the explicit scheme
//! overshoots.
#![cfg_attr(feature = "f64", allow(clippy::unnecessary_cast))]
mod common;

use rapier_powder::rapier::prelude::*;
use rapier_powder::{CouplingConfig, Material, PowderPipeline, RadiusMapping, Settings};

struct Press {
    forces: Vec<f64>,
    hold_start: usize,
    compaction: std::ops::Range<usize>,
    max_alpha: f64,
}

fn press(return_mapping: bool, relief_factor: f64) -> Press {
    let mut w = common::world(5e-4, 400.0, 0.0);
    let config = CouplingConfig {
        stiffness_scale: 1e-4,
        radius_mapping: RadiusMapping::Jammed { phi_jam: 0.565 },
        return_mapping,
        relief_factor,
        ..CouplingConfig::default()
    };
    let settings = Settings {
        pressure_avg_time: 0.0,
        alpha_relaxation_time: 0.0,
        ..Settings::default()
    };
    let (mut powder, mat): (PowderPipeline, _) =
        common::powder(settings, config, Material::default());
    // Frictional granules (0.5), as in a real powder: a frictionless bed never stops
    // rearranging under compression, and its force is noisy whatever the coupling.
    let bed = rapier_powder::scene::BoxBed {
        n_side: 6,
        layers: 5,
        radius_m: 0.01,
        punch_mass_kg: 1.0,
        kinematic_punch: true,
        friction: 0.5,
        ..Default::default()
    }
    .build(&mut w, &mut powder, mat)
    .unwrap();
    let r: Real = 0.01;
    // Lower the punch onto the bed until it touches.
    let speed = 0.002 * r; // travel per step
    let mut y = w.bodies[bed.punch_body].translation().y;
    let mut forces = Vec::new();
    let mut touched = None;
    let mut stop = Real::NAN;
    let mut hold_start = 0;
    for step in 0..12_000 {
        let f = powder.force_on(bed.punch)[1];
        if touched.is_none() && f > 0.5 {
            touched = Some(step);
            stop = y - 3.0 * r; // compaction stroke
        }
        let travel = if touched.is_some() {
            (speed).min((y - stop).max(0.0) / 50.0)
        } else {
            5.0 * speed
        };
        if hold_start == 0 && touched.is_some() && y - stop < 1e-4 * r {
            hold_start = step;
        }
        if hold_start > 0 && step >= hold_start + 1000 {
            break;
        }
        y -= travel;
        w.bodies[bed.punch_body].set_next_kinematic_translation(Vector::new(0.0, y, 0.0));
        common::step(&mut w, &mut powder);
        forces.push(powder.force_on(bed.punch)[1]);
    }
    touched.expect("punch touched the bed");
    assert!(hold_start > 0, "punch reached its stop");
    Press {
        forces,
        hold_start,
        compaction: (hold_start - 800)..(hold_start - 300),
        max_alpha: powder.totals().max_alpha,
    }
}

#[test]
fn held_punch_keeps_its_load() {
    let run = press(true, CouplingConfig::default().relief_factor);
    assert!(
        run.max_alpha > 0.6,
        "the bed compacted (max alpha {})",
        run.max_alpha
    );
    let f_hold = run.forces[run.hold_start];
    let f_end = *run.forces.last().unwrap();
    eprintln!("force at stop {f_hold:.3} N, after 1000 held steps {f_end:.3} N");
    assert!(f_hold > 1.0);
    assert!(
        (f_end - f_hold).abs() < 0.1 * f_hold,
        "held force went from {f_hold} to {f_end}"
    );
    // The full relief (1.0) holds its load as well. Over the 1,000 held steps the load
    // relaxes by a few percent with either relief, the punch reading the contact springs:
    // -1.6% (default) and -1.0% (full relief) in the f32 build, -2.2% and -5.3% in the f64
    // build, which follows another trajectory of the same bed (stops at 14.5 and 15.0 N).
    // Which relief drifts less depends on the trajectory, so only the bound is asserted.
    let full = press(true, 1.0);
    let (f0, f1) = (full.forces[full.hold_start], *full.forces.last().unwrap());
    eprintln!("relief 1: force at stop {f0:.3} N, after 1000 held steps {f1:.3} N");
    assert!(f0 > 1.0);
    assert!(
        (f1 - f0).abs() < 0.1 * f0,
        "held force went from {f0} to {f1} at relief 1"
    );

    // Step-to-step noise while compacting: rms of the relative change (measured 0.0030 over
    // the 500 steps before the deceleration on this 180-granule frictional bed, the law and
    // the punch reading the contact springs).
    let noise = force_noise(&run);
    eprintln!("rms step-to-step force change during compaction: {noise:.4}");
    assert!(noise < 0.10, "force noise {noise}");
}

/// rms of the relative step-to-step change of the punch force while compacting.
fn force_noise(run: &Press) -> f64 {
    let w = &run.forces[run.compaction.clone()];
    let sum: f64 = w
        .windows(2)
        .map(|p| ((p[1] - p[0]) / p[0].abs().max(p[1].abs()).max(1e-9)).powi(2))
        .sum();
    (sum / (w.len() - 1) as f64).sqrt()
}

/// Why the coupled update exists: fed the pressure measured before the shrink, each granule
/// shrinks by far more than its contacts' elastic give, loses its load, is reloaded by the
/// punch and shrinks again: the same press's force jumps from step to step (measured rms
/// 0.051 against 0.0030 coupled, the law and the punch reading the contact springs); it ends
/// near the coupled force at the same stroke (10.2 N against 12.3 N), noisily.
#[test]
fn explicit_scheme_overshoots() {
    let relief = CouplingConfig::default().relief_factor;
    let coupled = press(true, relief);
    let explicit = press(false, relief);
    let (nc, ne) = (force_noise(&coupled), force_noise(&explicit));
    eprintln!("force noise: coupled {nc:.4}, explicit {ne:.4}");
    assert!(ne > 5.0 * nc, "explicit noise {ne} vs coupled {nc}");
    let fc = coupled.forces[coupled.hold_start];
    let fe = explicit.forces[explicit.hold_start];
    eprintln!("force at the stop: coupled {fc:.3} N, explicit {fe:.3} N");
    assert!(fc > 1.0 && fe.is_finite());
}
