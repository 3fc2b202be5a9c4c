//! Bonds that form under pressure (`rapier_powder::coupling::bonds`): one granule pressed onto
//! a granule held by a fixed body bonds to it; pulled away, sheared or torn off, the bond
//! breaks by its rule, and its tension reaches the law.
//!
//! The pair: balls of 1 cm, contact springs of 500 Hz, `dt` 1 ms, no gravity, no friction,
//! forces scaled by 1e-4, so `s Y` is 8e5 Pa and a simulated newton on a granule is a
//! dimensionless pressure of 1 / (4 pi r^2 s Y) = 9.95e-4. Pressed with 2 N, each granule
//! gains `c0 p` = 0.1 of alpha (`omega` 0.2): the bond's area is `0.2 pi r^2` = 6.28e-5 m^2,
//! and with `sigma_b` = 80 MPa it breaks at `s sigma_b A` = 0.50 N.
#![cfg_attr(feature = "f64", allow(clippy::unnecessary_cast))]
mod common;

use approx::assert_relative_eq;
use rapier_powder::rapier::prelude::*;
use rapier_powder::{
    BOND_JOINT_TAG, BondCounts, CouplingConfig, LawParams, Material, PowderError, PowderPipeline,
    RapierSets, Settings,
};

const R: Real = 0.01;
const SIGMA_B: f64 = 8e7;

fn bonded_material() -> Material {
    Material {
        compressibility: 50.0,
        dilatability: Some(0.05),
        hardening: None,
        bond_strength_pa: Some(SIGMA_B),
        ..Material::default()
    }
}

/// Two free granules touching on the y axis, no gravity: equal and opposite forces on them
/// press them together or pull them apart, and their contact or bond carries the force.
struct Pair {
    w: PhysicsWorld,
    powder: PowderPipeline,
    bodies: [RigidBodyHandle; 2],
    granules: [ColliderHandle; 2],
}

/// The pair with its bodies' rotations and the translations `locked` besides locked: a
/// compressed pair of balls is a column that buckles (a bed's neighbours hold its granules).
/// A locked translation leaves a joint row with no mass to move, whose impulse means nothing,
/// so the tests lock rotations only.
fn pair_locked(material: Material, locked: LockedAxes) -> Pair {
    let mut w = common::world(1e-3, 500.0, 0.0);
    let config = CouplingConfig {
        stiffness_scale: 1e-4,
        ..CouplingConfig::default()
    };
    let (mut powder, mat) = common::powder(common::instant_settings(), config, material);
    let (b0, c0) = common::ball(&mut w, R, [0.0, 0.0, 0.0]);
    let (b1, c1) = common::ball(&mut w, R, [0.0, 2.0 * R, 0.0]);
    for b in [b0, b1] {
        w.bodies[b].set_locked_axes(LockedAxes::ROTATION_LOCKED | locked, true);
    }
    for c in [c0, c1] {
        powder
            .add_granule(c, mat, &mut w.colliders, &mut w.bodies)
            .unwrap();
    }
    Pair {
        w,
        powder,
        bodies: [b0, b1],
        granules: [c0, c1],
    }
}

/// The pair with only its rotations locked.
fn pair(material: Material) -> Pair {
    pair_locked(material, LockedAxes::empty())
}

impl Pair {
    /// One step with the force `f` (simulated N, world frame) on the upper granule and `-f`
    /// on the lower, at their centres or, with `at_contact`, at their contact point.
    fn step_with(&mut self, f: [Real; 3], at_contact: bool) -> rapier_powder::StepReport {
        let c = [0, 1].map(|s| self.w.bodies[self.bodies[s]].translation());
        let contact = (c[0] + c[1]) * 0.5;
        for (s, sign) in [(0, -1.0), (1, 1.0)] {
            let rb = &mut self.w.bodies[self.bodies[s]];
            rb.reset_forces(true);
            rb.reset_torques(true);
            let force = Vector::from(f) * sign;
            if at_contact {
                rb.add_force_at_point(force, contact, true);
            } else {
                rb.add_force(force, true);
            }
        }
        common::step(&mut self.w, &mut self.powder)
    }

    /// Pressed with `f` N for `steps`, then released for as many: the pair bonds.
    fn press(&mut self, f: Real, steps: usize) {
        for _ in 0..steps {
            self.step_with([0.0, -f, 0.0], false);
        }
        for _ in 0..steps {
            self.step_with([0.0, 0.0, 0.0], false);
        }
    }

    /// One step whose update is handed no impulse joints.
    fn step_without_joints(&mut self) -> Result<rapier_powder::StepReport, PowderError> {
        let w = &mut self.w;
        w.step();
        self.powder.update(RapierSets {
            bodies: &mut w.bodies,
            colliders: &mut w.colliders,
            narrow_phase: &w.narrow_phase,
            integration_parameters: &w.integration_parameters,
            impulse_joints: None,
        })
    }

    fn bond(&self) -> rapier_powder::BondInfo {
        let bonds: Vec<_> = self.powder.bonds().collect();
        assert_eq!(bonds.len(), 1, "one bond");
        bonds[0]
    }

    /// Ramps the force `direction * k * rate` (k the step) until the bond breaks; returns
    /// the force of the breaking step and the step's bond counts.
    fn ramp_until_broken(
        &mut self,
        direction: [Real; 3],
        rate: Real,
        at_contact: bool,
    ) -> (f64, BondCounts) {
        for k in 1..=20_000 {
            let f = direction.map(|d| d * rate * k as Real);
            let report = self.step_with(f, at_contact);
            if report.bonds.broken() > 0 {
                return ((rate * k as Real) as f64, report.bonds);
            }
        }
        panic!("the bond never broke");
    }
}

#[test]
fn a_pressed_pair_bonds_with_the_area_of_its_compaction() {
    let mut p = pair(bonded_material());
    for _ in 0..300 {
        p.step_with([0.0, -2.0, 0.0], false);
    }
    // Pressed, the bond is pending: the contact carries the load, no joint yet.
    assert_eq!(p.bond().joint, None);
    assert!(p.w.impulse_joints.is_empty());
    for _ in 0..300 {
        p.step_with([0.0, 0.0, 0.0], false);
    }
    let bond = p.bond();
    let omega: f64 = p
        .granules
        .iter()
        .map(|&c| {
            let g = p.powder.granule(p.powder.index_of(c).unwrap()).unwrap();
            (g.alpha - 0.5) / 0.5
        })
        .sum::<f64>()
        / 2.0;
    assert!(omega > 0.05, "{omega}");
    // The largest omega the pair reached while touching: omega now, since nothing dilated.
    let area = omega * std::f64::consts::PI * (R as f64).powi(2);
    assert_relative_eq!(bond.area_m2, area, max_relative = 1e-6);
    assert_relative_eq!(
        bond.breaking_force_n,
        SIGMA_B * bond.area_m2,
        max_relative = 1e-12
    );
    // Set once the release opened the contact: its joint stands in the world.
    let joint =
        p.w.impulse_joints
            .get(bond.joint.expect("set"))
            .expect("the bond's joint");
    assert_eq!(joint.data.user_data, BOND_JOINT_TAG);
    // One bonded cluster of both granules.
    let (members, share) = p.powder.largest_bonded_cluster();
    assert_eq!(members.len(), 2);
    assert_relative_eq!(share, 1.0);
}

#[test]
fn a_pulled_bond_breaks_at_its_strength() {
    let mut p = pair(bonded_material());
    p.press(2.0, 300);
    let strength = 1e-4 * p.bond().breaking_force_n; // simulated N
    // To the strength in 4,000 steps (4 s, 2,000 contact periods).
    let (force, counts) = p.ramp_until_broken([0.0, 1.0, 0.0], (strength / 4000.0) as Real, false);
    assert_eq!(counts.broken_tension, 1, "{counts:?}");
    assert_relative_eq!(force, strength, max_relative = 0.02);
    assert_eq!(p.powder.bonds().count(), 0);
    assert!(
        p.w.impulse_joints.is_empty(),
        "the broken bond's joint is removed"
    );
    let (_, share) = p.powder.largest_bonded_cluster();
    assert_relative_eq!(share, 0.5);
    for c in p.granules {
        assert_eq!(p.powder.broken_bonds_of(c), 1);
    }
}

#[test]
fn a_sheared_bond_breaks_by_the_shear_rule() {
    let mut p = pair(bonded_material());
    p.press(2.0, 300);
    let strength = 1e-4 * p.bond().breaking_force_n;
    // Along x at the contact point, so the pull is shear with no moment on the pair.
    let (force, counts) = p.ramp_until_broken([1.0, 0.0, 0.0], (strength / 4000.0) as Real, true);
    assert_eq!(counts.broken_shear, 1, "{counts:?}");
    assert_relative_eq!(force, strength, max_relative = 0.02);
}

#[test]
fn no_bond_survives_a_separation_past_its_range() {
    let mut p = pair(bonded_material());
    p.press(2.0, 300);
    let strong = 1e-4 * p.bond().breaking_force_n;
    // Torn 0.1 r off in one step: past the range (0.05 r) before any force is read.
    let at = p.bodies.map(|b| p.w.bodies[b].translation());
    let rb = &mut p.w.bodies[p.bodies[1]];
    let c = rb.translation();
    rb.set_translation(Vector::new(c.x, c.y + 0.1 * R, c.z), true);
    let report = p.step_with([0.0, 0.0, 0.0], false);
    assert_eq!(report.bonds.broken_range, 1, "{:?}", report.bonds);
    assert!(p.w.impulse_joints.is_empty());
    assert!(strong > 0.0);
    // Put back where it was, at rest, and pressed by a smaller load than the one that made
    // the bond: no new bond.
    for (b, at) in p.bodies.into_iter().zip(at) {
        let rb = &mut p.w.bodies[b];
        rb.set_translation(at, true);
        rb.set_linvel(Vector::ZERO, true);
    }
    p.press(1.0, 300);
    assert_eq!(
        p.powder.bonds().count(),
        0,
        "a broken pair needs new pressure"
    );
    // Pressed past its earlier compaction, it bonds again.
    p.press(3.0, 300);
    assert_eq!(p.powder.bonds().count(), 1);
}

#[test]
fn a_granule_under_tension_dilates_by_the_manuals_tension_branch() {
    let mut p = pair(bonded_material());
    p.press(2.0, 300);
    let i = p.powder.index_of(p.granules[1]).unwrap();
    let before = p.powder.granule(i).unwrap();
    let mut law = p.powder.states()[i];
    let params = LawParams::new(&bonded_material(), &common::instant_settings()).unwrap();
    let dt = p.w.integration_parameters.dt as f64;
    let strength = (1e-4 * p.bond().breaking_force_n) as Real;
    // Pulled to half the bond's strength and held; the law stepped alone along the pressures
    // the granule was handed.
    let mut lowest = f64::INFINITY;
    for k in 1..=3000 {
        let f = 0.5 * strength * (k.min(2000) as Real / 2000.0);
        p.step_with([0.0, f, 0.0], false);
        let p_this = p.powder.granule(i).unwrap().p_this;
        law.step(p_this, dt, &params).unwrap();
        lowest = lowest.min(p_this);
    }
    let after = p.powder.granule(i).unwrap();
    assert_eq!(p.powder.bonds().count(), 1, "held at half its strength");
    // The bond's pull is the granule's only load: a negative pressure of T / (4 pi r^2 s Y).
    let tension = p.bond().tension_n * 1e-4;
    assert_relative_eq!(tension, 0.5 * strength as f64, max_relative = 0.01);
    assert_eq!(after.contact_force, 0.0, "apart");
    // The return mapping hands the law the pressure consistent with the granule's growth,
    // which its relief reads as pressing back into its neighbour: within 1% here.
    let expected = -tension / (4.0 * std::f64::consts::PI * after.radius.powi(2) * 8e5);
    assert_relative_eq!(after.p_this, expected, max_relative = 0.01);
    // The granule followed the law along that path exactly, and the path went through the
    // tension branch (elastic_dilation no, p < min(0, p_lower)): alpha_target fell by
    // d c0 per unit of pressure below the last, at least d c0 (min(0, p_lower) - lowest) in
    // all, `p_lower` the granule's at the start of the pull.
    assert_eq!(p.powder.states()[i], law);
    let fall = before.alpha_target - after.alpha_target;
    let from = before.pressure.max_lower.min(0.0);
    assert!(lowest < from, "{lowest} {from}");
    assert!(
        fall >= 0.05 * 50.0 * (from - lowest) * (1.0 - 1e-9),
        "{fall} {lowest} {from}"
    );
    assert!(fall > 1e-4, "{fall}");
    assert_eq!(after.alpha, after.alpha_target, "instant relaxation");
}

#[test]
fn materials_without_bonds_make_no_joints() {
    let mut p = pair(Material {
        bond_strength_pa: None,
        ..bonded_material()
    });
    p.press(2.0, 300);
    assert!(p.w.impulse_joints.is_empty());
    assert_eq!(p.powder.last_report().bonds, BondCounts::default());
    // Without bonds the world's joints are not needed.
    p.step_without_joints().unwrap();
}

#[test]
fn bonds_refuse_a_world_without_joints_and_shapes_other_than_balls() {
    let mut p = pair(bonded_material());
    p.press(2.0, 50);
    let states = p.powder.states().to_vec();
    let e = p.step_without_joints().unwrap_err();
    assert!(matches!(e, PowderError::BondsNeedJoints), "{e}");
    assert!(e.to_string().contains("material.bond_strength_pa"), "{e}");
    assert_eq!(
        p.powder.states(),
        &states[..],
        "a refused update changes nothing"
    );

    let mut powder = PowderPipeline::new(Settings::default(), CouplingConfig::default()).unwrap();
    let mat = powder.add_material(bonded_material()).unwrap();
    let w = &mut p.w;
    let (_, cube) = w.insert(
        RigidBodyBuilder::dynamic(),
        ColliderBuilder::cuboid(R, R, R),
    );
    let e = powder
        .add_granule(cube, mat, &mut w.colliders, &mut w.bodies)
        .unwrap_err();
    assert!(matches!(e, PowderError::BondedShape { .. }), "{e}");
    assert!(e.to_string().contains("only Ball granules bond"), "{e}");
}

#[test]
fn a_bond_strength_out_of_range_names_its_field() {
    for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let m = Material {
            bond_strength_pa: Some(bad),
            ..Material::default()
        };
        let e = m.validate(&Settings::default()).unwrap_err();
        common::assert_out_of_range_error(&e, "material.bond_strength_pa", bad, "(0, inf) Pa");
    }
    let m = Material::from_ron_str(
        "(alpha_min: 0.5, compressibility: 50.0, youngs_modulus: 8e9, solid_density: 1560.0, \
         bond_strength_pa: 2e6)",
    )
    .unwrap();
    assert_eq!(m.bond_strength_pa, Some(2e6));
}

/// Why a bond is a joint: an explicit pair spring of the contacts' stiffness, added as a
/// force before each step, is unstable at a step where Rapier's soft joint of that frequency
/// holds the same pair (`2 pi f dt` = 10, as in the press: an explicit spring is stable only
/// below 2).
#[test]
fn an_explicit_pair_spring_of_contact_stiffness_diverges_where_the_joint_holds() {
    let f_hz: Real = 500.0;
    let dt = (10.0 / (2.0 * std::f64::consts::PI * f_hz as f64)) as Real;
    // Two free balls 3 radii apart (no contact), one nudged by 1% of a radius.
    let run = |joint: bool| -> f64 {
        let mut w = common::world(dt, f_hz, 0.0);
        let (a, _) = common::ball(&mut w, R, [0.0, 0.0, 0.0]);
        let (b, _) = common::ball(&mut w, R, [0.0, 3.0 * R + 0.01 * R, 0.0]);
        let m = w.bodies[a].mass() as f64;
        let k = 0.5 * m * (2.0 * std::f64::consts::PI * f_hz as f64).powi(2);
        if joint {
            let mut j = GenericJoint::new(JointAxesMask::LIN_AXES);
            j.set_local_anchor1(Vector::new(0.0, 1.5 * R, 0.0));
            j.set_local_anchor2(Vector::new(0.0, -1.5 * R, 0.0));
            j.softness = w.integration_parameters.contact_softness;
            w.impulse_joints.insert(a, b, j, true);
        }
        let mut worst: f64 = 0.0;
        for _ in 0..100 {
            if !joint {
                let stretch = (w.bodies[b].translation().y - w.bodies[a].translation().y) as f64
                    - 3.0 * R as f64;
                let force = Vector::new(0.0, (k * stretch) as Real, 0.0);
                w.bodies[a].reset_forces(true);
                w.bodies[a].add_force(force, true);
                w.bodies[b].reset_forces(true);
                w.bodies[b].add_force(-force, true);
            }
            w.step();
            let stretch =
                (w.bodies[b].translation().y - w.bodies[a].translation().y) as f64 - 3.0 * R as f64;
            worst = worst.max(stretch.abs() / (0.01 * R as f64));
        }
        worst
    };
    let (explicit, joint) = (run(false), run(true));
    // The explicit spring throws the pair back and forth by more than a radius a step (448
    // times the nudge, measured); the joint damps the nudge.
    assert!(
        explicit > 100.0,
        "the explicit spring's largest stretch: {explicit}x the nudge"
    );
    assert!(
        joint <= 1.0 + 1e-3,
        "the joint's largest stretch: {joint}x the nudge"
    );
}
