//! Statics of the pressure: a column of resting balls in a square tube under gravity.
//!
//! Ball k (0 at the bottom) of N carries the weight of the N - 1 - k balls above it and is
//! held by N - k ball weights from below, so its gathered normal-force sum is
//! `F_k = (2 (N - k) - 1) m g`. The pressure the law is fed is `F_k / (4 pi r^2 s Y)`.
//!
//! Both readings of the contact force are checked: the solver's impulses over the step
//! ([`LawForce::Impulse`]) to 1e-3 of the weight, and the springs' elastic force `k delta`
//! ([`LawForce::Spring`], the default) to 1e-3 plus the resolution of the overlap: `delta`
//! is `r_i + r_j - |c_i - c_j|` from f32 centres, so it carries an error of about one f32
//! ulp of the column's height.
#![cfg_attr(feature = "f64", allow(clippy::unnecessary_cast))]
mod common;

use approx::assert_relative_eq;
use rapier_powder::LawForce;
use rapier_powder::rapier::math::Real;

#[test]
fn resting_column_reads_the_weight_it_carries() {
    column(LawForce::Impulse);
    column(LawForce::Spring);
}

fn column(law_force: LawForce) {
    const N: usize = 8;
    let r: Real = 0.01;
    let g: Real = 9.81;
    let mut w = common::world(1e-3, 500.0, g);
    let floor = common::tube(&mut w, 1.02 * r, 2.0 * r * N as Real + 0.1);
    let (mut powder, mat) = common::statics_powder(law_force);
    for k in 0..N {
        let (_, c) = common::ball(&mut w, r, [0.0, r * (1.0 + 2.0 * k as Real), 0.0]);
        powder
            .add_granule(c, mat, &mut w.colliders, &mut w.bodies)
            .unwrap();
    }
    for _ in 0..3000 {
        common::step(&mut w, &mut powder);
    }

    let m = powder.granule(0).unwrap().mass;
    // mass = alpha_min rho_s 4/3 pi r^3 = 0.5 * 1560 * 4.18879e-6 = 3.2673e-3 kg
    assert_relative_eq!(
        m,
        0.5 * 1560.0 * 4.0 / 3.0 * std::f64::consts::PI * 1e-6,
        max_relative = 1e-6
    );
    let weight = m * g as f64;
    // One contact's spring: k = m_eff (2 pi f)^2 with m_eff = m / 2 between two balls (m
    // against the fixed floor, whose softness has twice the frequency: the same k x 2).
    let spring = 0.5 * m * (2.0 * std::f64::consts::PI * 500.0f64).powi(2);
    let top = 2.0 * r as f64 * N as f64;
    let resolution = Real::EPSILON as f64 * top;
    for k in 0..N {
        let info = powder.granule(k).unwrap();
        let expected = (2.0 * (N - k) as f64 - 1.0) * weight;
        let tolerance = match law_force {
            LawForce::Impulse => 1e-3,
            // Two contacts' overlaps, each `F / k` with an error of `resolution`.
            LawForce::Spring => 1e-3 + 2.0 * spring * resolution / expected,
        };
        assert_relative_eq!(info.contact_force, expected, max_relative = tolerance);
        let y = powder.material(mat).expect("registered").youngs_modulus
            * powder.config().stiffness_scale;
        let p = info.contact_force / (4.0 * std::f64::consts::PI * info.radius.powi(2) * y);
        assert_relative_eq!(info.p_this, p, max_relative = 1e-12);
        assert_relative_eq!(info.pressure.average, p, max_relative = 1e-12);
    }
    // The floor carries the whole column, straight down.
    let f = powder.force_on(floor);
    assert_relative_eq!(-f[1], N as f64 * weight, max_relative = 1e-3);
    assert!(f[0].abs() < 1e-3 * weight && f[2].abs() < 1e-3 * weight);
}
