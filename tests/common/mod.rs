//! Scene builders shared by the coupling tests.
#![allow(dead_code)]

pub mod bed;

use rapier_powder::rapier::prelude::*;
use rapier_powder::{CouplingConfig, Material, PowderPipeline, Settings};

/// A world with stiff, near-critically damped contacts and gravity along -y.
pub fn world(dt: f32, frequency_hz: f32, gravity: f32) -> PhysicsWorld {
    let mut w = PhysicsWorld::default();
    w.gravity = Vector::new(0.0, -gravity, 0.0);
    w.integration_parameters.dt = dt;
    w.integration_parameters.contact_softness = SpringCoefficients::new(frequency_hz, 1.0);
    w.integration_parameters.static_contact_softness =
        SpringCoefficients::new(2.0 * frequency_hz, 1.0);
    w.integration_parameters.normalized_max_corrective_velocity = 1000.0;
    w
}

/// A fixed frictionless box wall: half extents and centre.
pub fn wall(w: &mut PhysicsWorld, half: [f32; 3], centre: [f32; 3]) -> ColliderHandle {
    let (_, c) = w.insert(
        RigidBodyBuilder::fixed().translation(Vector::from(centre)),
        ColliderBuilder::cuboid(half[0], half[1], half[2])
            .friction(0.0)
            .friction_combine_rule(CoefficientCombineRule::Min),
    );
    c
}

/// A square tube of inner half width `half_width` along y, from y = 0 up to `height`, with a
/// floor at y = 0. Returns the floor collider.
pub fn tube(w: &mut PhysicsWorld, half_width: f32, height: f32) -> ColliderHandle {
    let t = 0.5 * half_width;
    let h = 0.5 * height;
    let floor = wall(
        w,
        [half_width + 2.0 * t, t, half_width + 2.0 * t],
        [0.0, -t, 0.0],
    );
    wall(w, [t, h, half_width + 2.0 * t], [half_width + t, h, 0.0]);
    wall(w, [t, h, half_width + 2.0 * t], [-half_width - t, h, 0.0]);
    wall(w, [half_width, h, t], [0.0, h, half_width + t]);
    wall(w, [half_width, h, t], [0.0, h, -half_width - t]);
    floor
}

/// A frictionless dynamic ball that never sleeps.
pub fn ball(w: &mut PhysicsWorld, r: f32, centre: [f32; 3]) -> (RigidBodyHandle, ColliderHandle) {
    w.insert(
        RigidBodyBuilder::dynamic()
            .translation(Vector::from(centre))
            .can_sleep(false),
        ColliderBuilder::ball(r)
            .friction(0.0)
            .friction_combine_rule(CoefficientCombineRule::Min)
            .restitution(0.0),
    )
}

/// A plugin with one material; returns it with the material's id.
pub fn powder(
    settings: Settings,
    config: CouplingConfig,
    material: Material,
) -> (PowderPipeline, rapier_powder::MaterialId) {
    let mut p = PowderPipeline::new(settings, config).expect("valid settings");
    let m = p.add_material(material).expect("valid material");
    (p, m)
}

/// One Rapier step followed by the plugin's update.
pub fn step(w: &mut PhysicsWorld, p: &mut PowderPipeline) -> rapier_powder::StepReport {
    w.step();
    p.update_world(w).expect("update")
}
