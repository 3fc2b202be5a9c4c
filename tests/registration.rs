//! Registering granules: what is refused and why; removed colliders; non-ball shapes.
#![cfg_attr(feature = "f64", allow(clippy::unnecessary_cast))]
mod common;

use approx::assert_relative_eq;
use rapier_powder::rapier::prelude::*;
use rapier_powder::{CouplingConfig, Material, MaterialId, PowderError, Settings};

fn plugin() -> (rapier_powder::PowderPipeline, MaterialId) {
    common::powder(
        Settings::default(),
        CouplingConfig::default(),
        Material::default(),
    )
}

#[test]
fn refuses_what_it_cannot_handle() {
    let mut w = PhysicsWorld::default();
    let (mut powder, mat) = plugin();

    // A collider with no parent body.
    let lone = w.colliders.insert(ColliderBuilder::ball(0.1));
    let e = powder
        .add_granule(lone, mat, &mut w.colliders, &mut w.bodies)
        .unwrap_err();
    assert!(matches!(e, PowderError::NoParentBody { .. }), "{e}");
    assert!(e.to_string().contains("no parent rigid body"));

    // An unsupported shape.
    let (_, tri) = w.insert(
        RigidBodyBuilder::dynamic(),
        ColliderBuilder::triangle(Vector::ZERO, Vector::X, Vector::Y),
    );
    let e = powder
        .add_granule(tri, mat, &mut w.colliders, &mut w.bodies)
        .unwrap_err();
    assert!(matches!(e, PowderError::UnsupportedShape { .. }), "{e}");
    assert!(e.to_string().contains("Triangle"), "{e}");

    // An unknown handle, an unknown material, a second registration.
    let (_, ball) = common::ball(&mut w, 0.1, [0.0; 3]);
    let removed = w.colliders.insert(ColliderBuilder::ball(0.1));
    w.remove_collider(removed);
    let e = powder
        .add_granule(removed, mat, &mut w.colliders, &mut w.bodies)
        .unwrap_err();
    assert!(matches!(e, PowderError::UnknownCollider { .. }), "{e}");
    let e = powder
        .add_granule(ball, MaterialId(7), &mut w.colliders, &mut w.bodies)
        .unwrap_err();
    assert!(matches!(e, PowderError::UnknownMaterial { id: 7 }), "{e}");
    powder
        .add_granule(ball, mat, &mut w.colliders, &mut w.bodies)
        .unwrap();
    let e = powder
        .add_granule(ball, mat, &mut w.colliders, &mut w.bodies)
        .unwrap_err();
    assert!(matches!(e, PowderError::AlreadyGranule { .. }), "{e}");
    assert_eq!(powder.len(), 1);

    // Invalid material or coupling knobs.
    let e = powder
        .add_material(Material {
            alpha_min: 1.5,
            ..Material::default()
        })
        .unwrap_err();
    assert!(e.to_string().contains("material.alpha_min"), "{e}");
    let e = rapier_powder::PowderPipeline::new(
        Settings::default(),
        CouplingConfig {
            stiffness_scale: -1.0,
            ..CouplingConfig::default()
        },
    )
    .unwrap_err();
    assert!(e.to_string().contains("coupling.stiffness_scale"), "{e}");
}

#[test]
fn removed_colliders_are_dropped_in_order() {
    let mut w = common::world(1e-3, 200.0, 9.81);
    let (mut powder, mat) = plugin();
    let mut handles = Vec::new();
    for k in 0..5 {
        let (_, c) = common::ball(&mut w, 0.05, [0.2 * k as Real, 0.05, 0.0]);
        powder
            .add_granule(c, mat, &mut w.colliders, &mut w.bodies)
            .unwrap();
        handles.push(c);
    }
    common::step(&mut w, &mut powder);
    w.remove_collider(handles[1]);
    w.remove_collider(handles[3]);
    let report = common::step(&mut w, &mut powder);
    assert_eq!(report.dropped, 2);
    assert_eq!(report.granules, 3);
    assert_eq!(powder.dropped_total(), 2);
    assert_eq!(powder.colliders(), &[handles[0], handles[2], handles[4]]);
    assert_eq!(powder.index_of(handles[4]), Some(2));
    assert_eq!(powder.index_of(handles[1]), None);
    // A handle reused by the arena for a new collider is not mistaken for the old granule.
    let (_, reused) = common::ball(&mut w, 0.05, [1.0, 0.05, 0.0]);
    assert_eq!(powder.index_of(reused), None);
}

#[test]
fn non_ball_shapes_scale_uniformly_with_exact_mass() {
    let mut w = common::world(1e-3, 200.0, 0.0);
    let (mut powder, mat) = common::powder(
        Settings {
            pressure_avg_time: 0.0,
            ..Settings::default()
        },
        CouplingConfig {
            stiffness_scale: 1e-9,
            ..CouplingConfig::default()
        },
        Material {
            hardening: None,
            ..Material::default()
        },
    );
    let (_, cube) = w.insert(
        RigidBodyBuilder::dynamic(),
        ColliderBuilder::cuboid(0.1, 0.2, 0.3),
    );
    powder
        .add_granule(cube, mat, &mut w.colliders, &mut w.bodies)
        .unwrap();
    // Equal-volume sphere radius: V = 8 * 0.1 * 0.2 * 0.3 = 0.048 m^3, r = (3 V / 4 pi)^(1/3).
    let info = powder.granule(0).unwrap();
    let r0 = (3.0 * 0.048 / (4.0 * std::f64::consts::PI)).cbrt();
    assert_relative_eq!(info.initial_radius, r0, max_relative = 1e-6);
    // mass = alpha_min rho_s V = 0.5 * 1560 * 0.048 = 37.44 kg
    assert_relative_eq!(info.mass, 37.44, max_relative = 1e-6);
    let m0 = w.colliders[cube].mass();

    // Squeeze it between two fixed plates until it compacts.
    common::wall(&mut w, [1.0, 0.1, 1.0], [0.0, -0.299, 0.0]);
    common::wall(&mut w, [1.0, 0.1, 1.0], [0.0, 0.299, 0.0]);
    for _ in 0..50 {
        common::step(&mut w, &mut powder);
    }
    let info = powder.granule(0).unwrap();
    assert!(info.alpha > 0.5, "compacted: alpha {}", info.alpha);
    let co = &w.colliders[cube];
    let c = co.shape().as_cuboid().expect("still a cuboid");
    let factor = (info.radius / info.initial_radius) as Real;
    assert!(factor < 1.0);
    assert_relative_eq!(c.half_extents.x, 0.1 * factor, max_relative = 1e-5);
    assert_relative_eq!(c.half_extents.z, 0.3 * factor, max_relative = 1e-5);
    assert_relative_eq!(co.mass(), m0, max_relative = 1e-6);
    // The inertia follows the new size: a cuboid's I_xx = m (b^2 + c^2) / 3 with half extents.
    let i = co.mass_properties().principal_inertia();
    let (b, cz) = (c.half_extents.y, c.half_extents.z);
    let ixx = m0 * (b * b + cz * cz) / 3.0;
    let largest = i.x.max(i.y).max(i.z);
    assert!(
        (i.x - ixx).abs() < 1e-4 * largest
            || (i.y - ixx).abs() < 1e-4 * largest
            || (i.z - ixx).abs() < 1e-4 * largest
    );
}
