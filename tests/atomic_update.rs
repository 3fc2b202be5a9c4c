//! An update is atomic: when the law fails for one granule, no granule changes.
//!
//! A column of three compacting balls stands in a tube; a fourth ball, registered between
//! the column's first and second, floats free beside it (no gravity) and is of a material
//! with Young's modulus 1e-300 Pa, valid but so small that any load gives it an infinite
//! pressure. Pushed into the tube's wall, it makes the law fail in the middle of the update
//! (after the column's bottom ball, before the others). The failed update must leave every
//! granule's figures, the laws' states, the boundary forces, the last report and the
//! colliders' radii as they were, bit for bit, and a granule whose collider was removed
//! before the call still there; once the ball floats free again, the next update succeeds
//! and drops it. Run on the serial and on the parallel (rayon) path.
#![cfg_attr(feature = "f64", allow(clippy::unnecessary_cast))]
mod common;

use rapier_powder::rapier::math::{Real, Vector};
use rapier_powder::rapier::prelude::*;
use rapier_powder::{
    CouplingConfig, GranuleInfo, Material, PowderError, PowderPipeline, Settings, StepReport,
};

const R: Real = 0.01;

#[test]
fn a_law_error_leaves_every_granule_as_it_was() {
    for parallel_threshold in [usize::MAX, 1] {
        failed_update_changes_nothing(parallel_threshold);
    }
}

/// Everything the pipeline shows of its granules, as bits.
#[derive(Debug, PartialEq)]
struct Snapshot {
    granules: Vec<[u64; 11]>,
    colliders: Vec<ColliderHandle>,
    boundary: Vec<(ColliderHandle, [u64; 4], usize)>,
    report: StepReport,
    radii: Vec<Option<u64>>,
    dropped_total: usize,
}

fn bits(g: &GranuleInfo) -> [u64; 11] {
    [
        g.material.0 as u64,
        g.alpha.to_bits(),
        g.alpha_target.to_bits(),
        g.pressure.average.to_bits(),
        g.pressure.max_lower.to_bits(),
        g.pressure.max.to_bits(),
        g.p_this.to_bits(),
        g.initial_radius.to_bits(),
        g.radius.to_bits(),
        g.contact_force.to_bits(),
        g.mass.to_bits(),
    ]
}

fn snapshot(p: &PowderPipeline, w: &PhysicsWorld) -> Snapshot {
    let states: Vec<_> = p.states().to_vec();
    let granules: Vec<_> = p.granules().map(|g| bits(&g)).collect();
    // The laws' states are what the infos show.
    for (s, g) in states.iter().zip(&granules) {
        assert_eq!(s.alpha().to_bits(), g[1]);
        assert_eq!(s.pressure().max.to_bits(), g[5]);
    }
    Snapshot {
        granules,
        colliders: p.colliders().to_vec(),
        boundary: p
            .boundary_forces()
            .iter()
            .map(|b| {
                let [x, y, z] = b.force.map(f64::to_bits);
                (
                    b.collider,
                    [x, y, z, b.normal_force_sum.to_bits()],
                    b.contacts,
                )
            })
            .collect(),
        report: p.last_report().clone(),
        radii: p
            .colliders()
            .iter()
            .map(|&h| {
                let ball = w.colliders.get(h)?.shape().as_ball()?;
                Some((ball.radius as f64).to_bits())
            })
            .collect(),
        dropped_total: p.dropped_total(),
    }
}

fn failed_update_changes_nothing(parallel_threshold: usize) {
    let mut w = common::world(1e-3, 200.0, 9.81);
    let floor = common::tube(&mut w, 1.02 * R, 8.0 * R);
    let config = CouplingConfig {
        stiffness_scale: 1e-5,
        parallel_threshold,
        ..common::jammed_coupling()
    };
    let mut powder = PowderPipeline::new(Settings::default(), config).unwrap();
    let soft = powder.add_material(Material::default()).unwrap();
    let fragile = powder
        .add_material(Material {
            youngs_modulus: 1e-300,
            ..Material::default()
        })
        .unwrap();
    let mut add = |w: &mut PhysicsWorld, c, m| {
        powder
            .add_granule(c, m, &mut w.colliders, &mut w.bodies)
            .unwrap()
    };
    let (_, c0) = common::ball(&mut w, R, [0.0, R, 0.0]);
    add(&mut w, c0, soft);
    // Beside the tube, clear of its wall (whose outer face is at x = 2.04 R).
    let free = [4.0 * R, 3.0 * R, 0.0];
    let (b1, c1) = w.insert(
        RigidBodyBuilder::dynamic()
            .translation(Vector::from(free))
            .gravity_scale(0.0)
            .can_sleep(false),
        ColliderBuilder::ball(R).friction(0.0),
    );
    add(&mut w, c1, fragile);
    for k in 1..3 {
        let (_, c) = common::ball(&mut w, R, [0.0, R * (1.0 + 2.0 * k as Real), 0.0]);
        add(&mut w, c, soft);
    }
    // A fifth ball, floating on the other side, whose collider is removed before the failed
    // update: it is still a granule after the failure, and dropped by the next update.
    let (_, c4) = w.insert(
        RigidBodyBuilder::dynamic()
            .translation(Vector::new(-free[0], free[1], free[2]))
            .gravity_scale(0.0),
        ColliderBuilder::ball(R).friction(0.0),
    );
    add(&mut w, c4, soft);
    let label = format!("parallel_threshold {parallel_threshold}");
    // The column settles and compacts for a few steps (its figures still move every step).
    for _ in 0..15 {
        common::step(&mut w, &mut powder);
    }
    assert!(
        powder.granule(0).unwrap().alpha > 0.5,
        "{label}: the column's bottom ball compacts"
    );
    assert_eq!(powder.granule(1).unwrap().contact_force, 0.0, "{label}");

    // The fragile ball is pushed a fifth of its radius into the tube's wall.
    let into_wall = Vector::new(2.04 * R + 0.8 * R, free[1], free[2]);
    w.bodies[b1].set_translation(into_wall, true);
    w.remove_collider(c4);
    w.step();
    let before = snapshot(&powder, &w);
    let err = powder.update_world(&mut w).unwrap_err();
    match err {
        PowderError::NonFinite { quantity, value } => {
            assert_eq!(quantity, "p_this", "{label}");
            assert!(value.is_infinite(), "{label}: {value}");
        }
        other => panic!("{label}: expected a non-finite pressure, got {other:?}"),
    }
    let after = snapshot(&powder, &w);
    for (k, (a, b)) in after.granules.iter().zip(&before.granules).enumerate() {
        assert_eq!(
            a, b,
            "{label}: the failed update changed granule {k}'s figures"
        );
    }
    assert_eq!(after.radii, before.radii, "{label}: collider radii");
    assert_eq!(after.boundary, before.boundary, "{label}: boundary forces");
    assert_eq!(after.report, before.report, "{label}: last report");
    assert_eq!(
        after, before,
        "{label}: the failed update changed the pipeline"
    );
    assert_eq!(
        powder.len(),
        5,
        "{label}: the removed granule is not dropped yet"
    );
    // The floor's force is still the last successful update's: the column alone.
    assert!(powder.force_on(floor)[1] < 0.0, "{label}");

    // Floating free again, the fragile ball lets the next update through, and it steps
    // every other granule.
    w.bodies[b1].set_translation(Vector::from(free), true);
    w.bodies[b1].set_linvel(Vector::ZERO, true);
    w.step();
    let report = powder
        .update_world(&mut w)
        .expect("the next update succeeds");
    assert_eq!((report.granules, report.dropped), (4, 1), "{label}");
    assert_eq!(powder.dropped_total(), 1, "{label}");
    let next = snapshot(&powder, &w);
    for k in [0, 2, 3] {
        assert_ne!(
            next.granules[k], before.granules[k],
            "{label}: granule {k} should have stepped"
        );
    }
    let g1 = powder.granule(1).unwrap();
    assert_eq!(g1.alpha, 0.5, "{label}: the fragile ball never compacted");
    assert_eq!(g1.contact_force, 0.0, "{label}");
}

/// Three compacting balls stacked in a tube, registered bottom first: the world, the pipeline
/// and their colliders.
fn column_in_a_tube() -> (PhysicsWorld, PowderPipeline, Vec<ColliderHandle>) {
    let mut w = common::world(1e-3, 200.0, 9.81);
    common::tube(&mut w, 1.02 * R, 8.0 * R);
    let config = CouplingConfig {
        stiffness_scale: 1e-5,
        ..common::jammed_coupling()
    };
    let mut powder = PowderPipeline::new(Settings::default(), config).unwrap();
    let soft = powder.add_material(Material::default()).unwrap();
    let mut column = Vec::new();
    for k in 0..3 {
        let (_, c) = common::ball(&mut w, R, [0.0, R * (1.0 + 2.0 * k as Real), 0.0]);
        powder
            .add_granule(c, soft, &mut w.colliders, &mut w.bodies)
            .unwrap();
        column.push(c);
    }
    (w, powder, column)
}

/// Bad input to an update is an error that changes nothing: a time step that is zero or NaN
/// (it would skip the law without a word), a granule centre that is NaN (read through
/// `max(0, overlap)` it would be a silent zero), a contact stiffness that is NaN (a NaN
/// contact frequency), a granule whose body was removed without its collider. Each error
/// names what is wrong; the next good update goes through.
#[test]
fn bad_input_to_an_update_is_an_error_that_changes_nothing() {
    let (mut w, mut powder, column) = column_in_a_tube();
    for _ in 0..15 {
        common::step(&mut w, &mut powder);
    }
    assert!(
        powder.granule(0).unwrap().alpha > 0.5,
        "the column compacts"
    );
    w.step();
    let before = snapshot(&powder, &w);

    let dt = w.integration_parameters.dt;
    w.integration_parameters.dt = 0.0;
    let e = powder.update_world(&mut w).unwrap_err();
    assert!(
        matches!(&e, PowderError::OutOfRange { field, .. } if field == "integration_parameters.dt"),
        "{e:?}"
    );
    assert!(e.to_string().contains("(0, inf) s"), "{e}");
    assert_eq!(snapshot(&powder, &w), before, "dt 0");
    w.integration_parameters.dt = Real::NAN;
    let e = powder.update_world(&mut w).unwrap_err();
    assert!(
        matches!(
            e,
            PowderError::NonFinite {
                quantity: "integration_parameters.dt",
                ..
            }
        ),
        "{e:?}"
    );
    assert_eq!(snapshot(&powder, &w), before, "dt NaN");
    w.integration_parameters.dt = dt;

    // The top ball's collider at a NaN position.
    let top = column[2];
    let kept = *w.colliders[top].position();
    w.colliders[top].set_translation(Vector::new(Real::NAN, 5.0 * R, 0.0));
    let e = powder.update_world(&mut w).unwrap_err();
    match &e {
        PowderError::NonFiniteGranule {
            collider, quantity, ..
        } => {
            assert_eq!(*collider, top.into_raw_parts());
            assert_eq!(*quantity, "centre");
        }
        other => panic!("expected a non-finite centre, got {other:?}"),
    }
    assert!(e.to_string().contains("is not finite"), "{e}");
    assert_eq!(snapshot(&powder, &w), before, "a NaN centre");
    w.colliders[top].set_position(kept);

    // A NaN contact frequency: every spring reads NaN.
    let softness = w.integration_parameters.contact_softness;
    w.integration_parameters.contact_softness.natural_frequency = Real::NAN;
    let e = powder.update_world(&mut w).unwrap_err();
    assert!(
        matches!(e, PowderError::NonFiniteGranule { quantity, .. } if quantity.starts_with("contact")),
        "{e:?}"
    );
    assert_eq!(snapshot(&powder, &w), before, "a NaN contact stiffness");
    w.integration_parameters.contact_softness = softness;

    powder
        .update_world(&mut w)
        .expect("the good update goes through");
    assert_ne!(snapshot(&powder, &w), before, "and steps the granules");

    // The top ball's body removed without its collider: the collider stays, standalone.
    let body = w.colliders[top].parent().unwrap();
    w.remove_body_with_colliders(body, false);
    w.step();
    let kept = snapshot(&powder, &w);
    let e = powder.update_world(&mut w).unwrap_err();
    assert!(
        matches!(e, PowderError::NoParentBody { collider } if collider == top.into_raw_parts()),
        "{e:?}"
    );
    assert!(e.to_string().contains("remove the collider too"), "{e}");
    assert_eq!(snapshot(&powder, &w), kept, "a granule without its body");
    // Removing the collider too: the next update drops the granule.
    w.remove_collider(top);
    w.step();
    let report = powder.update_world(&mut w).unwrap();
    assert_eq!((report.granules, report.dropped), (2, 1));
}

/// A second update with no Rapier step since the last is refused (the wall contacts would be
/// read from the points of the radii before the last resize, and the granules compact
/// twice), and changes nothing; `step_world` steps and updates in one call.
#[test]
fn an_update_without_a_step_is_refused() {
    let (mut w, mut powder, _) = column_in_a_tube();
    let mut refused = 0;
    for step in 0..15 {
        let report = powder.step_world(&mut w).unwrap();
        let before = snapshot(&powder, &w);
        match powder.update_world(&mut w) {
            Err(PowderError::NotStepped { .. }) => refused += 1,
            Err(e) => panic!("step {step}: {e}"),
            Ok(_) => assert_eq!(report.resized, 0, "step {step}: a resize went unnoticed"),
        }
        assert_eq!(
            snapshot(&powder, &w),
            before,
            "step {step}: the repeat changed something"
        );
    }
    // The column compacts (and its balls shrink) on most of its first steps.
    assert!(powder.granule(0).unwrap().alpha > 0.5);
    assert!(refused >= 5, "{refused} repeats refused");
}

/// A repeat is refused where the last update resized nothing too: a step moves every awake
/// body that has a velocity, so a falling granule that has not moved since the last update
/// tells that the world was not stepped.
#[test]
fn a_repeat_is_refused_where_nothing_was_resized() {
    let mut w = common::world(1e-3, 200.0, 9.81);
    let mut powder = PowderPipeline::new(Settings::default(), common::jammed_coupling()).unwrap();
    let m = powder.add_material(Material::default()).unwrap();
    let (_, c) = common::ball(&mut w, R, [0.0, 10.0 * R, 0.0]);
    powder
        .add_granule(c, m, &mut w.colliders, &mut w.bodies)
        .unwrap();
    // The first update has no step before it to tell a moving body by.
    powder.step_world(&mut w).unwrap();
    for step in 0..5 {
        let report = powder.step_world(&mut w).unwrap();
        assert_eq!(report.resized, 0, "a free ball is not resized");
        let before = snapshot(&powder, &w);
        let e = powder.update_world(&mut w).unwrap_err();
        assert!(
            matches!(e, PowderError::NotStepped { collider } if collider == c.into_raw_parts()),
            "step {step}: {e:?}"
        );
        assert!(e.to_string().contains("step_world"), "{e}");
        assert_eq!(
            snapshot(&powder, &w),
            before,
            "step {step}: the repeat changed something"
        );
    }
    // A step between them: accepted.
    w.step();
    powder.update_world(&mut w).expect("an update after a step");
}
