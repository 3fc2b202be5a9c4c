//! A confined bed: a square die of frictionless walls with a floor, filled with a lattice of
//! slightly jittered balls, and a punch plate on top.
use rapier_powder::rapier::prelude::*;
use rapier_powder::{MaterialId, PowderPipeline};

pub struct Bed {
    pub floor: ColliderHandle,
    pub punch_body: RigidBodyHandle,
    pub punch: ColliderHandle,
    pub half_width: f32,
    pub radius: f32,
}

/// `n_side x n_side x layers` balls of radius `r` (jittered by up to 5% of r, deterministically)
/// in a die of inner half width `n_side r`; a punch plate of mass `punch_mass` above them,
/// dynamic (`kinematic = false`, no gravity) or kinematic position-based.
pub fn bed(
    w: &mut PhysicsWorld,
    powder: &mut PowderPipeline,
    material: MaterialId,
    n_side: usize,
    layers: usize,
    r: f32,
    punch_mass: f32,
    kinematic: bool,
) -> Bed {
    let half = n_side as f32 * r * 1.02;
    let height = 2.0 * r * (layers as f32 + 4.0);
    let floor = super::tube(w, half, height);
    let mut seed = 12345u64;
    let mut jitter = || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((seed >> 33) as f32 / (1u64 << 31) as f32 - 0.5) * 0.1 * r
    };
    for l in 0..layers {
        for i in 0..n_side {
            for k in 0..n_side {
                let x = -half + r * 1.02 * (1.0 + 2.0 * i as f32) + jitter();
                let z = -half + r * 1.02 * (1.0 + 2.0 * k as f32) + jitter();
                let y = r * (1.0 + 2.05 * l as f32);
                let (_, c) = super::ball(
                    w,
                    r,
                    [
                        x.clamp(-half + r, half - r),
                        y,
                        z.clamp(-half + r, half - r),
                    ],
                );
                powder
                    .add_granule(c, material, &mut w.colliders, &mut w.bodies)
                    .unwrap();
            }
        }
    }
    let top = r * (1.0 + 2.05 * layers as f32) + 0.5 * r;
    let t = 0.5 * r;
    let builder = if kinematic {
        RigidBodyBuilder::kinematic_position_based()
    } else {
        RigidBodyBuilder::dynamic()
            .gravity_scale(0.0)
            .can_sleep(false)
            .lock_rotations()
    };
    let (punch_body, punch) = w.insert(
        builder.translation(Vector::new(0.0, top + t, 0.0)),
        ColliderBuilder::cuboid(half * 0.99, t, half * 0.99)
            .friction(0.0)
            .friction_combine_rule(CoefficientCombineRule::Min)
            .mass(punch_mass),
    );
    Bed {
        floor,
        punch_body,
        punch,
        half_width: half,
        radius: r,
    }
}
