//! Conservation: while a closed die compacts its granules until their radii shrink by more
//! than 20%, the total mass stays exact (the plugin's and Rapier's) and no granule leaves.
#![cfg_attr(feature = "f64", allow(clippy::unnecessary_cast))]
mod common;

use rapier_powder::Material;
use rapier_powder::rapier::prelude::*;

#[test]
fn mass_and_count_are_conserved_while_radii_shrink() {
    let mut w = common::world(5e-4, 400.0, 9.81);
    let config = common::jammed_coupling();
    let settings = common::instant_settings();
    let material = Material {
        hardening: None,
        ..Material::default()
    };
    let (mut powder, mat) = common::powder(settings, config, material);
    let bed = common::bed::bed(&mut w, &mut powder, mat, 4, 4, 0.01, 0.05, false);
    let n = powder.len();
    let mass0 = powder.totals().mass;
    let rapier_mass0: Vec<Real> = powder
        .colliders()
        .iter()
        .map(|&c| w.colliders[c].mass())
        .collect();

    let mut min_ratio = 1.0f64;
    for step in 0..4000 {
        // A force ramp to 60 N over the first 2000 steps, then held.
        let f = 60.0 * (step as Real / 2000.0).min(1.0);
        w.bodies[bed.punch_body].reset_forces(true);
        w.bodies[bed.punch_body].add_force(Vector::new(0.0, -f, 0.0), true);
        let report = common::step(&mut w, &mut powder);
        assert_eq!(report.granules, n);
        assert_eq!(report.dropped, 0);

        let t = powder.totals();
        // The plugin's masses are never touched: equal to the bit.
        assert_eq!(t.mass, mass0);
        for (i, &c) in powder.colliders().iter().enumerate() {
            // Rapier's collider mass is a fixed mass, so resizing keeps it (f32 round-off).
            assert!((w.colliders[c].mass() - rapier_mass0[i]).abs() <= 1e-6 * rapier_mass0[i]);
        }
        // Every granule still inside the die: below the punch, inside the walls, above the floor.
        let punch_y = w.bodies[bed.punch_body].translation().y;
        for &c in powder.colliders() {
            let p = w.colliders[c].translation();
            assert!(
                p.x.abs() < bed.half_width && p.z.abs() < bed.half_width,
                "granule out of the die at {p:?}"
            );
            assert!(
                p.y > 0.0 && p.y < punch_y,
                "granule out of the die at {p:?}"
            );
        }
        for g in powder.granules() {
            min_ratio = min_ratio.min(g.radius / g.initial_radius);
            assert!(g.alpha.is_finite() && g.radius.is_finite());
        }
    }
    assert!(
        min_ratio < 0.8,
        "radii must shrink by more than 20% (smallest ratio {min_ratio})"
    );
}
