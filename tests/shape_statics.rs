//! Statics of the pressure for the non-ball shapes: a resting column in a channel.
//!
//! As for the balls (tests/statics_column.rs), granule k (0 at the bottom) of N carries the
//! weight of the N - 1 - k granules above it and is held by N - k granule weights from below,
//! so its gathered normal-force sum is `F_k = (2 (N - k) - 1) m g`. Unlike a ball, a resting
//! cuboid, convex polyhedron or upright cylinder touches its neighbour at up to four solver
//! contacts of one manifold, a capsule on its side at two, and an upright capsule may touch
//! the floor at two coincident ones: the readings must add up over every point, each with
//! its own spring. Each shape is read both ways: the solver's impulses over the step
//! ([`LawForce::Impulse`]) to 1e-3 of the weight, and the contact springs' elastic force
//! ([`LawForce::Spring`]) to 1e-3 plus the resolution of the overlaps.
//!
//! The cuboid, the polyhedron and the upright capsule turn freely. Rapier itself does not
//! keep the others at rest: a capsule on its side rolls off the one below it unless it turns
//! only about its own axis, and an upright cylinder spins about its axis and its polygonal
//! caps make the column jump, so its rotations are locked. A cylinder on its side is left
//! out: with every rotation locked its column still wedges in the channel (the granules'
//! impulse sums missed their loads by 7-36% in a trial run), a matter of Rapier's contacts,
//! not of the gather.
#![cfg_attr(feature = "f64", allow(clippy::unnecessary_cast))]
mod common;

use approx::assert_relative_eq;
use rapier_powder::LawForce;
use rapier_powder::rapier::math::{Real, Vector};
use rapier_powder::rapier::prelude::*;

const N: usize = 4;
/// The length scale of the shapes, m (the balls' radius in the ball column).
const R: Real = 0.01;
const G: Real = 9.81;

/// A granule shape lying in a channel.
struct Shape {
    name: &'static str,
    /// The collider at the origin, frictionless.
    collider: fn() -> ColliderBuilder,
    /// Half of the shape's height along y, m (the column's pitch is twice this).
    half_height: Real,
    /// The channel's inner half widths along x and z, m.
    channel: [Real; 2],
    /// The most solver contacts one resting pair holds (the springs' resolution allowance).
    points: usize,
    /// The rotations about x, y, z the body may make (see the module docs).
    rotations: [bool; 3],
    /// Whether the floor is a polyhedron (the convex hull of its slab's corners) rather than
    /// a cuboid: in the f64 build Parry gives a polyhedron resting face down on a cuboid a
    /// contact normal 40 degrees off the vertical, which wedges the column in its channel.
    polyhedron_floor: bool,
}

fn shapes() -> Vec<Shape> {
    vec![
        Shape {
            // Flat (half height below the half widths): the points' lever arms matter.
            name: "cuboid",
            collider: || ColliderBuilder::cuboid(1.2 * R, 0.6 * R, 0.9 * R),
            half_height: 0.6 * R,
            channel: [1.25 * R, 0.95 * R],
            points: 4,
            rotations: [true; 3],
            polyhedron_floor: false,
        },
        Shape {
            name: "capsule upright",
            collider: || ColliderBuilder::capsule_y(0.8 * R, 0.7 * R),
            half_height: 1.5 * R,
            channel: [0.75 * R, 0.75 * R],
            points: 1,
            rotations: [true; 3],
            polyhedron_floor: false,
        },
        Shape {
            name: "capsule on its side",
            collider: || ColliderBuilder::capsule_x(0.8 * R, 0.7 * R),
            half_height: 0.7 * R,
            channel: [1.55 * R, 0.72 * R],
            points: 2,
            rotations: [true, false, false],
            polyhedron_floor: false,
        },
        Shape {
            name: "cylinder upright",
            collider: || ColliderBuilder::cylinder(0.7 * R, 0.9 * R),
            half_height: 0.7 * R,
            channel: [0.95 * R, 0.95 * R],
            points: 4,
            rotations: [false; 3],
            polyhedron_floor: false,
        },
        Shape {
            // The convex hull of a box's corners (a polyhedron, not a cuboid, to Parry).
            name: "convex hull",
            collider: || hull_of_box([1.1 * R, 0.7 * R, 0.8 * R]),
            half_height: 0.7 * R,
            channel: [1.15 * R, 0.85 * R],
            points: 4,
            rotations: [true; 3],
            polyhedron_floor: true,
        },
    ]
}

/// The convex hull of the corners of a box of these half extents (a polyhedron, not a
/// cuboid, to Parry).
fn hull_of_box([x, y, z]: [Real; 3]) -> ColliderBuilder {
    let corners: Vec<Vector> = (0..8)
        .map(|i| {
            let s = |b: usize| if i & b == 0 { -1.0 } else { 1.0 };
            Vector::new(s(1) * x, s(2) * y, s(4) * z)
        })
        .collect();
    ColliderBuilder::convex_hull(&corners).expect("a box's corners have a hull")
}

#[test]
fn resting_columns_of_every_shape_read_the_weight_they_carry() {
    for shape in shapes() {
        for law_force in [LawForce::Impulse, LawForce::Spring] {
            column(&shape, law_force);
        }
    }
}

/// A channel of frictionless walls of inner half widths `[hx, hz]` along y from 0 to
/// `height` with a floor at y = 0; returns the floor.
fn channel(
    w: &mut PhysicsWorld,
    [hx, hz]: [Real; 2],
    height: Real,
    polyhedron_floor: bool,
) -> ColliderHandle {
    let t = R;
    let h = 0.5 * height;
    let slab = [hx + 2.0 * t, t, hz + 2.0 * t];
    let floor = if polyhedron_floor {
        let (_, c) = w.insert(
            RigidBodyBuilder::fixed().translation(Vector::new(0.0, -t, 0.0)),
            hull_of_box(slab)
                .friction(0.0)
                .friction_combine_rule(CoefficientCombineRule::Min),
        );
        c
    } else {
        common::wall(w, slab, [0.0, -t, 0.0])
    };
    common::wall(w, [t, h, hz + 2.0 * t], [hx + t, h, 0.0]);
    common::wall(w, [t, h, hz + 2.0 * t], [-hx - t, h, 0.0]);
    common::wall(w, [hx, h, t], [0.0, h, hz + t]);
    common::wall(w, [hx, h, t], [0.0, h, -hz - t]);
    floor
}

fn column(shape: &Shape, law_force: LawForce) {
    let label = format!("{} ({law_force:?})", shape.name);
    // Half the ball column's step: a free cuboid or polyhedron column rocks at 1 ms.
    let hz: Real = 500.0;
    let mut w = common::world(5e-4, hz, G);
    let pitch = 2.0 * shape.half_height;
    let floor = channel(
        &mut w,
        shape.channel,
        pitch * N as Real + 0.1,
        shape.polyhedron_floor,
    );
    let (mut powder, mat) = common::statics_powder(law_force);
    for k in 0..N {
        let y = shape.half_height + pitch * k as Real;
        let (_, c) = w.insert(
            RigidBodyBuilder::dynamic()
                .translation(Vector::new(0.0, y, 0.0))
                .enabled_rotations(shape.rotations[0], shape.rotations[1], shape.rotations[2])
                .can_sleep(false),
            (shape.collider)()
                .friction(0.0)
                .friction_combine_rule(CoefficientCombineRule::Min)
                .restitution(0.0),
        );
        powder
            .add_granule(c, mat, &mut w.colliders, &mut w.bodies)
            .unwrap();
    }
    for _ in 0..3000 {
        common::step(&mut w, &mut powder);
    }

    let m = powder.granule(0).unwrap().mass;
    let weight = m * G as f64;
    // The springs of one contact add up to about k = m_eff (2 pi f)^2 with m_eff = m / 2
    // between two granules (the floor: m at twice the frequency); a pair of `points` solver
    // contacts has `points` overlaps. Each is the separation of two points that the solver
    // and the gather place by applying a body's f32 pose (a rotation and a translation) to
    // an f32 anchor: about four roundings of the column's height each, against one for the
    // balls' centre distance.
    let spring = 0.5 * m * (2.0 * std::f64::consts::PI * hz as f64).powi(2);
    let top = (pitch * N as Real) as f64;
    let resolution = 4.0 * Real::EPSILON as f64 * top;
    for k in 0..N {
        let info = powder.granule(k).unwrap();
        let expected = (2.0 * (N - k) as f64 - 1.0) * weight;
        let tolerance = match law_force {
            LawForce::Impulse => 1e-3,
            // Two contacts, each of `points` overlaps with an error of `resolution`.
            LawForce::Spring => 1e-3 + 2.0 * shape.points as f64 * spring * resolution / expected,
        };
        if (info.contact_force - expected).abs() > tolerance * expected {
            panic!(
                "{label}: granule {k} reads {} N, carries {expected} N (tolerance {tolerance})",
                info.contact_force
            );
        }
        let y = powder.material(mat).expect("registered").youngs_modulus
            * powder.config().stiffness_scale;
        let p = info.contact_force / (4.0 * std::f64::consts::PI * info.radius.powi(2) * y);
        assert_relative_eq!(info.p_this, p, max_relative = 1e-12);
        // The shape never changed: the radius is the registration radius.
        assert_eq!(info.radius, info.initial_radius, "{label}");
    }
    // The floor carries the whole column, straight down, read as the law reads. Its springs
    // are eight times a granule pair's (m at twice the frequency), so the f32 rounding of
    // their overlaps weighs more: measured within 0.4% (the upright capsule), asserted 1%.
    let f = powder.force_on(floor);
    let carried = N as f64 * weight;
    let tolerance = match law_force {
        LawForce::Impulse => 1e-3,
        LawForce::Spring => 1e-2,
    };
    assert!(
        (-f[1] - carried).abs() <= tolerance * carried,
        "{label}: the floor carries {} N of {carried} N (tolerance {tolerance})",
        -f[1],
    );
    let g = powder.impulse_force_on(floor);
    assert!(
        (-g[1] - carried).abs() <= 1e-3 * carried,
        "{label}: the floor's impulses carry {} N of {carried} N",
        -g[1],
    );
    assert!(
        f[0].abs() < 1e-3 * weight && f[2].abs() < 1e-3 * weight,
        "{label}: {f:?}"
    );
}
