//! Parry's cylinder-cuboid contact manifolds, probed on their own (no world, no plugin).
//!
//! The roller example's deepest readings are cube granules against the roller's cylinder.
//! This probe places a cube of the example's granules (half side 0.242 mm) at random poses
//! overlapping a cylinder of the roller's size (radius 2.4 mm, half length 2.4 mm), its
//! centre a given depth inside the touching position, and asks parry3d for the pair's fresh
//! contact manifolds. It compares the deepest point they report with the deepest point of the
//! cube inside the cylinder, sampled on the cube's surface (a lower bound of the overlap), at
//! the example's own scale (lengths in metres) and at the same geometry scaled up 1,667 times
//! (the granule diameter as the unit). Run with
//! `cargo test --release --test parry_cylinder_cuboid -- --ignored --nocapture`.
//!
//! What it finds, with parry3d 0.31.1 (the test fails if it no longer does): in `f32` and in
//! metres, the cylinder-cuboid manifold is empty for most overlapping poses, at every depth
//! (GJK and EPA's tolerances are absolute, 10 f32 epsilons in the world's length unit),
//! while the same poses scaled up read; a capsule, a rounded cylinder and a triangle mesh
//! miss too, a ball never. In `f64` (`--no-default-features --features f64,report`) every
//! pose reads at both scales.
#![cfg_attr(feature = "f64", allow(clippy::unnecessary_cast))]

use std::f64::consts::PI as PI64;

use rapier_powder::rapier::math::{Pose, Real, Rotation, Vector};
use rapier_powder::rapier::parry::query::{
    ContactManifold, DefaultQueryDispatcher, PersistentQueryDispatcher,
};
use rapier_powder::rapier::parry::shape::{
    Ball, Capsule, Compound, Cuboid, Cylinder, RoundCylinder, Shape, SharedShape, TriMesh,
};

const PI: Real = PI64 as Real;

/// The roller's radius and half length, m.
const ROLLER_RADIUS: Real = 2.4e-3;
const ROLLER_HALF_LENGTH: Real = 2.4e-3;
/// The cube granules' half side, m: a 0.3 mm ball's volume.
const CUBE_HALF: Real = 0.2418e-3;
/// The scale-up that makes the granule diameter (0.6 mm) the unit.
const SCALE_UP: Real = 1.0 / 0.6e-3;

/// SplitMix64 in [0, 1).
struct Rand(u64);
impl Rand {
    fn next(&mut self) -> Real {
        self.0 = self.0.wrapping_add(0x9E3779B97F4A7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D049BB133111EB);
        z ^= z >> 31;
        ((z >> 11) as f64 / (1u64 << 53) as f64) as Real
    }
}

/// Depth of a point (in the cylinder's frame, axis y, metres) inside the cylinder, 0 outside.
fn depth_in_cylinder(p: Vector) -> Real {
    let radial = (p.x * p.x + p.z * p.z).sqrt();
    let d = (ROLLER_HALF_LENGTH - p.y.abs()).min(ROLLER_RADIUS - radial);
    d.max(0.0)
}

/// Deepest sampled point of the cube's surface (the cube at `cube` in the cylinder's frame)
/// inside the cylinder, m.
fn sampled_depth(cube: &Pose) -> Real {
    let n = 8;
    let mut deepest: Real = 0.0;
    for i in 0..=n {
        for j in 0..=n {
            for k in 0..=n {
                if ![i, j, k].iter().any(|&c| c == 0 || c == n) {
                    continue;
                }
                let s = |c: usize| CUBE_HALF * (2.0 * c as Real / n as Real - 1.0);
                let p = *cube * Vector::new(s(i), s(j), s(k));
                deepest = deepest.max(depth_in_cylinder(p));
            }
        }
    }
    deepest
}

/// A shape for the roller, its lengths multiplied by `scale`.
#[derive(Debug, Clone, Copy)]
enum Roller {
    Cylinder,
    /// The cylinder with its edges rounded by this border, m.
    Rounded(Real),
    /// A capsule of the cylinder's radius and half length.
    Capsule,
    /// The cylinder's surface as a triangle mesh of 96 segments around.
    Mesh,
    /// A 48-gon prism about the cylinder, the union of 24 cuboid planks.
    Planks,
}

impl Roller {
    fn shape(self, scale: Real) -> Box<dyn Shape> {
        let (h, r) = (ROLLER_HALF_LENGTH * scale, ROLLER_RADIUS * scale);
        match self {
            Roller::Cylinder => Box::new(Cylinder::new(h, r)),
            Roller::Rounded(b) => Box::new(RoundCylinder {
                inner_shape: Cylinder::new(h - b * scale, r - b * scale),
                border_radius: b * scale,
            }),
            Roller::Capsule => Box::new(Capsule::new_y(h, r)),
            Roller::Mesh => {
                let (v, i) = Cylinder::new(h, r).to_trimesh(96);
                Box::new(TriMesh::new(v, i).expect("a closed mesh"))
            }
            Roller::Planks => {
                let k = 24;
                let half_t = r * (PI / (2 * k) as Real).tan();
                let planks = (0..k)
                    .map(|i| {
                        let angle = PI * i as Real / k as Real;
                        let pose = Pose::from_parts(Vector::ZERO, Rotation::from_rotation_y(angle));
                        (pose, SharedShape::cuboid(r, h, half_t))
                    })
                    .collect();
                Box::new(Compound::new(planks))
            }
        }
    }
}

/// The deepest point of the fresh manifolds parry reports for the roller and `shape2` at
/// `pose` (in the roller's frame, metres), all lengths multiplied by `scale`; in metres.
fn reported_depth(
    shape2: &dyn Fn(Real) -> Box<dyn Shape>,
    roller: Roller,
    pose: &Pose,
    scale: Real,
) -> Real {
    let cylinder = roller.shape(scale);
    let pose = Pose::from_parts(pose.translation * scale, pose.rotation);
    let mut manifolds: Vec<ContactManifold<(), ()>> = Vec::new();
    DefaultQueryDispatcher
        .contact_manifolds(
            &pose,
            &*cylinder,
            &*shape2(scale),
            0.0,
            &mut manifolds,
            &mut None,
        )
        .expect("the pair is supported");
    let deepest = manifolds
        .iter()
        .flat_map(|m| m.points.iter())
        .map(|p| -p.dist)
        .fold(0.0, Real::max);
    deepest / scale
}

/// A random pose overlapping the cylinder's curved side: the centre `depth` (m) inside the
/// distance at which a body of half size `half` touches, anywhere along the length, at a
/// random orientation.
fn overlapping_pose(rand: &mut Rand, depth: Real, half: Real) -> Pose {
    let axis = Vector::new(rand.next() - 0.5, rand.next() - 0.5, rand.next() - 0.5);
    let rot = Rotation::from_scaled_axis(axis.normalize() * rand.next() * PI);
    let azimuth = rand.next() * 2.0 * PI;
    let y = ROLLER_HALF_LENGTH * 0.9 * (2.0 * rand.next() - 1.0);
    let radial = ROLLER_RADIUS + half - depth;
    Pose::from_parts(
        Vector::new(radial * azimuth.cos(), y, radial * azimuth.sin()),
        rot,
    )
}

/// Over `poses` random poses at each depth: how many overlapping poses get an empty manifold
/// at each scale (metres; scaled up).
fn empty_manifolds(
    shape2: &dyn Fn(Real) -> Box<dyn Shape>,
    roller: Roller,
    half: Real,
    depth: Real,
) -> [usize; 3] {
    let mut rand = Rand(5);
    let [mut overlapping, mut empty_m, mut empty_up] = [0; 3];
    for _ in 0..5_000 {
        let pose = overlapping_pose(&mut rand, depth, half);
        overlapping += 1;
        if reported_depth(shape2, roller, &pose, 1.0) == 0.0 {
            empty_m += 1;
        }
        if reported_depth(shape2, roller, &pose, SCALE_UP) == 0.0 {
            empty_up += 1;
        }
    }
    [overlapping, empty_m, empty_up]
}

#[test]
#[ignore = "a probe of parry3d 0.31.1's contacts with cuboids at millimetre scale; prints what it finds"]
fn parry_misses_millimetre_cuboid_overlaps_in_f32() {
    let cube = |s: Real| Box::new(Cuboid::new(Vector::splat(CUBE_HALF * s))) as Box<dyn Shape>;
    let ball = |s: Real| Box::new(Ball::new(0.3e-3 * s)) as Box<dyn Shape>;
    let f64_build = cfg!(feature = "f64");
    println!(
        "granule against the roller, 5,000 overlapping poses a row: empty manifolds in metres / scaled up"
    );
    for frac in [0.05, 0.2, 0.5, 1.0] {
        // The centre `frac` half sides (radii) inside the distance at which a face touches.
        let [_, ball_m, ball_up] = empty_manifolds(&ball, Roller::Cylinder, 0.3e-3, frac * 0.3e-3);
        println!("{frac} in: ball against the cylinder {ball_m} / {ball_up}");
        assert_eq!((ball_m, ball_up), (0, 0), "a ball always reads");
        for roller in [
            Roller::Cylinder,
            Roller::Rounded(0.05e-3),
            Roller::Capsule,
            Roller::Mesh,
            Roller::Planks,
        ] {
            let [n, m, up] = empty_manifolds(&cube, roller, CUBE_HALF, frac * CUBE_HALF);
            println!("{frac} in: cube against {roller:?} {m} / {up}");
            if f64_build {
                assert_eq!((m, up), (0, 0), "in f64 every pose reads");
            } else if matches!(roller, Roller::Cylinder) {
                assert!(
                    2 * m > n,
                    "f32, metres: most cylinder-cuboid poses miss ({m} of {n})"
                );
            }
            assert!(up <= 1, "scaled up, every pose reads but a rare one ({up})");
        }
    }
    // The poses overlap: an empty manifold is a miss.
    let mut rand = Rand(9);
    let pose = overlapping_pose(&mut rand, 0.05 * CUBE_HALF, CUBE_HALF);
    assert!(sampled_depth(&pose) > 0.0);
}
