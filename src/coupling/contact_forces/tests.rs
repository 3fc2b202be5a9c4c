//! The gather's unit tests.

use super::*;
use crate::coupling::{CouplingConfig, PowderPipeline, RadiusMapping};
use crate::numerics::compaction_world;
use crate::scene::BoxBed;
use crate::{Material, Settings};

/// The gather's skip test (ball pairs provably apart are not read) never changes what
/// the gather sums: a bed falling under gravity, bouncing and settling, then pressed by
/// a fast punch, gives bit-identical forces and stiffnesses with and without skipping.
#[test]
fn skipping_pairs_apart_changes_no_sum() {
    let r: Real = 0.01;
    let mut world = compaction_world(5e-4, 400.0, 20.0, 2.0 * r);
    let config = CouplingConfig {
        stiffness_scale: 1e-3,
        radius_mapping: RadiusMapping::Jammed { phi_jam: 0.565 },
        ..CouplingConfig::default()
    };
    let settings = Settings {
        pressure_avg_time: 0.0,
        alpha_relaxation_time: 0.0,
        ..Settings::default()
    };
    let mut p = PowderPipeline::new(settings, config).unwrap();
    let id = p.add_material(Material::default()).unwrap();
    let bed = BoxBed {
        n_side: 6,
        layers: 8,
        radius_m: r,
        kinematic_punch: true,
        friction: 0.3,
        ..BoxBed::default()
    }
    .build(&mut world, &mut p, id)
    .unwrap();
    let mut y = world.bodies[bed.punch_body].translation().y;
    let (mut skipped_total, mut read_total) = (0usize, 0usize);
    let mut punch_force = 0.0f64;
    for step in 0..900 {
        if step >= 300 {
            y -= 0.02 * r;
            world.bodies[bed.punch_body].set_next_kinematic_translation(Vector::new(0.0, y, 0.0));
        }
        world.step();
        p.drop_removed(&world.colliders);
        assert!(p.refresh_reach(&world.colliders).unwrap());
        let mut sa = vec![ContactSum::default(); p.len()];
        let mut sb = sa.clone();
        let (mut scratch, mut ball_scratch) = (Vec::new(), Vec::new());
        let params = &world.integration_parameters;
        fn view(p: &PowderPipeline, skip: bool) -> GranuleView<'_> {
            GranuleView {
                index: &p.index,
                shape: &p.table.shape,
                mass: &p.table.mass,
                radius: &p.table.radius,
                sphere: &p.next.sphere,
                skip,
            }
        }
        let (np, co, bo) = (&world.narrow_phase, &world.colliders, &world.bodies);
        let cx = |skip: bool, law_force: LawForce| GatherContext {
            granules: view(&p, skip),
            narrow_phase: np,
            colliders: co,
            bodies: bo,
            params,
            law_force,
            relief_factor: 1.0,
            solver_list: true,
        };
        // Both readings the law can take: the impulses and the springs' elastic part.
        let mut a = None;
        for law_force in [LawForce::Impulse, LawForce::Spring] {
            let with = gather(
                &cx(true, law_force),
                GranuleSums {
                    sums: &mut sa,
                    candidates: &mut scratch,
                    ball_readings: &mut ball_scratch,
                },
            );
            let without = gather(
                &cx(false, law_force),
                GranuleSums {
                    sums: &mut sb,
                    candidates: &mut scratch,
                    ball_readings: &mut ball_scratch,
                },
            );
            assert_eq!(sa, sb, "{law_force:?} sums differ at step {step}");
            assert_eq!(
                with.boundary, without.boundary,
                "boundary forces differ at step {step}"
            );
            assert_eq!(with.overlap_count, without.overlap_count, "step {step}");
            assert_eq!(with.max_overlap, without.max_overlap, "step {step}");
            a = Some(with);
        }
        let a = a.expect("two readings");
        let on_punch = a.boundary.iter().find(|f| f.collider == bed.punch);
        punch_force = punch_force.max(on_punch.map_or(0.0, |f| f.force[1]));
        let margin = params.prediction_distance() + params.contact_recycle_distance();
        let v = view(&p, true);
        for pair in np.contact_pairs() {
            if let (Some(i), Some(j)) = (p.index.get(pair.collider1), p.index.get(pair.collider2)) {
                if v.apart(i, j, margin) {
                    skipped_total += 1;
                } else {
                    read_total += 1;
                }
            }
        }
        p.run_law(params.dt as f64, None, false).unwrap();
        p.commit(true);
        p.rescale(&mut world.colliders, &mut world.bodies);
    }
    assert!(
        skipped_total > read_total / 4,
        "the skip test should skip many pairs: {skipped_total} skipped, {read_total} read"
    );
    assert!(punch_force > 0.0, "the punch should have been loaded");
}
