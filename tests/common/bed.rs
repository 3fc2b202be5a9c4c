//! The confined bed of the coupling tests: [`rapier_powder::scene::BoxBed`].
use rapier_powder::rapier::prelude::*;
use rapier_powder::scene::{BoxBed, BoxBedHandles};
use rapier_powder::{MaterialId, PowderPipeline};

/// `n_side x n_side x layers` balls of radius `r` with a punch of `punch_mass`.
#[allow(clippy::too_many_arguments)]
pub fn bed(
    w: &mut PhysicsWorld,
    powder: &mut PowderPipeline,
    material: MaterialId,
    n_side: usize,
    layers: usize,
    r: Real,
    punch_mass: Real,
    kinematic: bool,
) -> BoxBedHandles {
    BoxBed {
        n_side,
        layers,
        radius_m: r,
        punch_mass_kg: punch_mass,
        kinematic_punch: kinematic,
        ..BoxBed::default()
    }
    .build(w, powder, material)
    .expect("bed")
}
