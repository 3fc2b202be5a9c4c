//! Small ready-made scenes: a square die of frictionless walls filled with a jittered lattice
//! of balls, with a punch plate above them.
//!
//! Tests, benchmarks and studies share this builder, so a figure measured on it means the same
//! scene everywhere. (The cylindrical punch press with its phases is a separate module.)

use crate::rapier::prelude::*;

use crate::coupling::{MaterialId, PowderPipeline};
use crate::error::PowderError;
use crate::rng::Lcg;

/// A square die bed: `n_side x n_side x layers` balls of radius `radius_m`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoxBed {
    /// Balls along each horizontal side.
    pub n_side: usize,
    /// Layers of balls.
    pub layers: usize,
    /// Ball radius, m.
    pub radius_m: Real,
    /// Mass of the punch plate, kg.
    pub punch_mass_kg: Real,
    /// A kinematic, position-based punch (else dynamic, without gravity, rotations locked).
    pub kinematic_punch: bool,
    /// Seed of the deterministic jitter of the lattice (up to 5% of the radius).
    pub seed: u64,
    /// Granule-granule friction (walls and punch stay frictionless). Defaults to 0.
    pub friction: Real,
}

impl Default for BoxBed {
    fn default() -> Self {
        BoxBed {
            n_side: 4,
            layers: 4,
            radius_m: 0.01,
            punch_mass_kg: 0.05,
            kinematic_punch: false,
            seed: 12345,
            friction: 0.0,
        }
    }
}

/// The handles of a built [`BoxBed`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoxBedHandles {
    /// The floor's collider.
    pub floor: ColliderHandle,
    /// The punch's body.
    pub punch_body: RigidBodyHandle,
    /// The punch's collider.
    pub punch: ColliderHandle,
    /// Inner half width of the die, m.
    pub half_width: Real,
}

/// A fixed frictionless box wall (the `Min` combine rule makes it frictionless whatever the
/// granule's friction).
pub fn frictionless_wall(
    world: &mut PhysicsWorld,
    half: [Real; 3],
    centre: [Real; 3],
) -> ColliderHandle {
    let (_, c) = world.insert(
        RigidBodyBuilder::fixed().translation(Vector::from(centre)),
        ColliderBuilder::cuboid(half[0], half[1], half[2])
            .friction(0.0)
            .friction_combine_rule(CoefficientCombineRule::Min),
    );
    c
}

/// A square tube of inner half width `half_width` along y from 0 to `height` with a floor at
/// y = 0; returns the floor.
pub fn square_tube(world: &mut PhysicsWorld, half_width: Real, height: Real) -> ColliderHandle {
    let t = 0.5 * half_width;
    let h = 0.5 * height;
    let outer = half_width + 2.0 * t;
    let floor = frictionless_wall(world, [outer, t, outer], [0.0, -t, 0.0]);
    frictionless_wall(world, [t, h, outer], [half_width + t, h, 0.0]);
    frictionless_wall(world, [t, h, outer], [-half_width - t, h, 0.0]);
    frictionless_wall(world, [half_width, h, t], [0.0, h, half_width + t]);
    frictionless_wall(world, [half_width, h, t], [0.0, h, -half_width - t]);
    floor
}

/// A frictionless dynamic ball that never sleeps.
pub fn frictionless_ball(
    world: &mut PhysicsWorld,
    radius: Real,
    centre: [Real; 3],
) -> (RigidBodyHandle, ColliderHandle) {
    world.insert(
        RigidBodyBuilder::dynamic()
            .translation(Vector::from(centre))
            .can_sleep(false),
        ColliderBuilder::ball(radius)
            .friction(0.0)
            .friction_combine_rule(CoefficientCombineRule::Min)
            .restitution(0.0),
    )
}

impl BoxBed {
    /// Builds the die, the balls (registered as granules of `material`) and the punch.
    pub fn build(
        &self,
        world: &mut PhysicsWorld,
        powder: &mut PowderPipeline,
        material: MaterialId,
    ) -> Result<BoxBedHandles, PowderError> {
        let r = self.radius_m;
        let pitch = 1.02 * r;
        let half = self.n_side as Real * pitch;
        let floor = square_tube(world, half, 2.0 * r * (self.layers as Real + 4.0));
        let mut rng = Lcg::new(self.seed);
        let mut jitter = || (rng.next_f64() as Real - 0.5) * 0.1 * r;
        let lattice = |i: usize| -half + pitch * (1.0 + 2.0 * i as Real);
        for l in 0..self.layers {
            for i in 0..self.n_side {
                for k in 0..self.n_side {
                    let x = (lattice(i) + jitter()).clamp(-half + r, half - r);
                    let z = (lattice(k) + jitter()).clamp(-half + r, half - r);
                    let y = r * (1.0 + 2.05 * l as Real);
                    let (_, c) = frictionless_ball(world, r, [x, y, z]);
                    if self.friction > 0.0 {
                        // Average with itself between granules; the walls' Min rule keeps
                        // granule-wall contacts frictionless.
                        let co = &mut world.colliders[c];
                        co.set_friction(self.friction);
                        co.set_friction_combine_rule(CoefficientCombineRule::Average);
                    }
                    powder.add_granule(c, material, &mut world.colliders, &mut world.bodies)?;
                }
            }
        }
        let t = 0.5 * r;
        let top = r * (1.0 + 2.05 * self.layers as Real) + 0.5 * r;
        let builder = if self.kinematic_punch {
            RigidBodyBuilder::kinematic_position_based()
        } else {
            RigidBodyBuilder::dynamic()
                .gravity_scale(0.0)
                .can_sleep(false)
                .lock_rotations()
        };
        let (punch_body, punch) = world.insert(
            builder.translation(Vector::new(0.0, top + t, 0.0)),
            ColliderBuilder::cuboid(half * 0.99, t, half * 0.99)
                .friction(0.0)
                .friction_combine_rule(CoefficientCombineRule::Min)
                .mass(self.punch_mass_kg),
        );
        Ok(BoxBedHandles {
            floor,
            punch_body,
            punch,
            half_width: half,
        })
    }
}
