//! Numerics chosen for the user: the derived numbers give back the default press's, a scene of
//! one's own built from them and `CouplingConfig::default()` compacts within the overlap bound,
//! the check flags a world at Rapier's defaults, and bad requests name their field.
#![cfg_attr(feature = "f64", allow(clippy::unnecessary_cast))]
mod common;

use rapier_powder::numerics::{self, Finding, NumericsRequest, Severity};
use rapier_powder::press::{Loading, PressConfig};
use rapier_powder::rapier::prelude::*;
use rapier_powder::scene::BoxBed;
use rapier_powder::{CouplingConfig, Material, PowderPipeline, Settings, StiffnessScale};

/// The README's own scene from `request`: its numbers, a world of them (gravity `s g`), a
/// pipeline with `CouplingConfig::default()` and the request's material registered.
fn own_scene(
    request: &NumericsRequest,
) -> (
    numerics::Numerics,
    PhysicsWorld,
    PowderPipeline,
    rapier_powder::MaterialId,
) {
    let numbers = request.derive().unwrap();
    let world = numbers.world(9.81);
    let settings = Settings::from_fix_command(
        "use_hardening exponential elastic_dilation yes alpha_relaxation_time 0 \
         pressure_avg_time 0",
    )
    .unwrap();
    let mut powder = PowderPipeline::new(settings, CouplingConfig::default()).unwrap();
    let material = powder.add_material(request.material).unwrap();
    (numbers, world, powder, material)
}

/// The request that describes the default press: its mean radius, material, target pressure
/// and strain rate.
fn press_request(press: &PressConfig) -> NumericsRequest {
    let Loading::StrainRate { per_s } = press.compression.loading else {
        panic!("the default press loads at a strain rate");
    };
    NumericsRequest {
        radius_m: 1e-3 * press.granules.mean_radius_mm,
        material: press.material,
        max_pressure_pa: 1e6 * press.compression.target_pressure_mpa,
        strain_rate_per_s: per_s,
        ..NumericsRequest::default()
    }
}

#[test]
fn derived_numbers_are_the_default_press_s() {
    let press = PressConfig::from_ron_file("assets/punch_press.ron").unwrap();
    let n = press_request(&press).derive().unwrap();
    assert_eq!(n.contact_frequency_hz, press.numerics.contact_frequency_hz); // 32 kHz
    assert_eq!(n.dt_s, press.numerics.dt_s); // 4 / (2.5 x 32 kHz) = 5e-5 s
    assert_eq!(n.substeps, press.numerics.substeps); // 4
    assert_eq!(
        n.stiffness_scale.value().to_bits(),
        press.stiffness_scale().value().to_bits()
    );
    // The press's length unit, 2e-3 x the mean radius in mm.
    assert_eq!(n.length_unit_m, 2e-3 * press.granules.mean_radius_mm);
    assert_eq!(n.overlap_bound, numerics::DEFAULT_OVERLAP_BOUND);
    // 2 x 4 pi (200 MPa / 8 GPa) x 0.05 = 3.1%, the press's measured 3.2% at 200 MPa.
    assert!((n.largest_overlap - 0.0314).abs() < 1e-3, "{n:?}");
    // A world of these numbers has nothing to flag, and neither has the press's, whose cap
    // is 1000.
    let world = n.world(9.81);
    let request = press_request(&press);
    let findings = numerics::check(
        &request,
        &world.integration_parameters,
        Some(n.stiffness_scale),
    );
    assert_eq!(findings.unwrap(), vec![]);
    let mut params = world.integration_parameters;
    params.normalized_max_corrective_velocity = 1000.0;
    let findings = numerics::check(&request, &params, Some(press.stiffness_scale()));
    assert_eq!(findings.unwrap(), vec![]);
    // The world's gravity is s g.
    assert_eq!(
        world.gravity.y as f64,
        -n.stiffness_scale.simulated_gravity(9.81) as Real as f64
    );
}

/// A higher pressure lowers the overlap bound (and the stiffness scale with it) and stiffens the
/// contacts to keep the bed as quasi-static; a slower loading softens them.
#[test]
fn pressure_and_rate_move_the_numbers() {
    let base = NumericsRequest::default().derive().unwrap();
    let hard = NumericsRequest {
        max_pressure_pa: 800e6,
        ..NumericsRequest::default()
    }
    .derive()
    .unwrap();
    // 0.05 / (2 x 4 pi x 0.1) = 0.0199: the largest overlap at 800 MPa is held at 5%.
    assert!((hard.overlap_bound - 0.0199).abs() < 1e-4, "{hard:?}");
    assert!((hard.largest_overlap - numerics::MAX_OVERLAP).abs() < 1e-12);
    // sqrt(0.05 / 0.0199) = 1.585 times the frequency.
    let ratio = hard.contact_frequency_hz / base.contact_frequency_hz;
    assert!((ratio - 1.585).abs() < 1e-3, "{ratio}");
    let slow = NumericsRequest {
        strain_rate_per_s: 2.0,
        ..NumericsRequest::default()
    }
    .derive()
    .unwrap();
    assert_eq!(slow.contact_frequency_hz, 3200.0);
    assert_eq!(slow.dt_s, 5e-4);
}

#[test]
fn a_scene_of_your_own_compacts_within_the_overlap_bound() {
    let r = 0.3e-3;
    let mcc = Material::from_ron_file("assets/materials/exponential/mcc.ron").unwrap();
    let request = NumericsRequest {
        radius_m: r,
        material: mcc,
        max_pressure_pa: 100e6,
        ..NumericsRequest::default()
    };
    let (numbers, mut world, mut powder, material) = own_scene(&request);
    let bed = BoxBed {
        n_side: 3,
        layers: 3,
        radius_m: r as Real,
        kinematic_punch: true,
        ..BoxBed::default()
    }
    .build(&mut world, &mut powder, material)
    .unwrap();
    let s = powder
        .resolve_stiffness_scale(&world.integration_parameters)
        .unwrap()
        .unwrap();
    // The default coupling's scale is the request's, up to the radius's rounding to Real.
    assert!(
        (s.value() / numbers.stiffness_scale.value() - 1.0).abs() < 1e-6,
        "{s}"
    );
    assert!(
        numerics::check(&request, &world.integration_parameters, Some(s))
            .unwrap()
            .is_empty()
    );

    let start = world.bodies[bed.punch_body].translation();
    let height = start.y as f64; // about the bed's height
    let speed = request.strain_rate_per_s * height;
    let steps = 400;
    let mut largest: f64 = 0.0;
    let mut warnings = 0;
    for step in 1..=steps {
        let y = start.y as f64 - speed * numbers.dt_s * step as f64;
        let at = Vector::new(start.x, y as Real, start.z);
        world.bodies[bed.punch_body].set_next_kinematic_translation(at);
        world.step();
        let report = powder.update_world(&mut world).unwrap();
        largest = largest.max(report.max_overlap);
        warnings += report.overlap_warning.is_some() as usize;
        if step % 50 == 0 {
            let t = powder.totals();
            let f = powder.physical_force_on(bed.punch)[1];
            eprintln!(
                "step {step}: mean alpha {:.4}, max {:.4}, overlap {:.4}, punch {:.3} N, s {:e}",
                t.mean_alpha,
                t.max_alpha,
                report.max_overlap,
                f,
                powder.stiffness_scale().unwrap().value()
            );
        }
    }
    let totals = powder.totals();
    eprintln!(
        "largest overlap {largest}, mean alpha {}",
        totals.mean_alpha
    );
    // Measured: largest overlap 0.8% of the radius, mean alpha 0.5 -> 0.61.
    assert_eq!(warnings, 0);
    assert!(largest < numerics::MAX_OVERLAP, "{largest}");
    assert!(totals.mean_alpha > 0.55, "{totals:?}");
    // The punch's load in newtons: the simulated force over s, about 77 MPa on the die's
    // 1.84 mm square (the request's 100 MPa is the highest it reaches).
    let simulated = powder.force_on(bed.punch)[1];
    let physical = powder.physical_force_on(bed.punch)[1];
    assert_eq!(physical, s.physical_force(simulated));
    let pressure_mpa = 1e-6 * physical / (2.0 * bed.half_width as f64).powi(2);
    assert!((30.0..150.0).contains(&pressure_mpa), "{pressure_mpa} MPa");
}

/// `CouplingConfig::default()`'s stiffness scale follows the registered granules and the world's
/// contact frequency; a given scale is kept.
#[test]
fn the_automatic_stiffness_scale_follows_the_world() {
    let r: Real = 0.01;
    let mut w = common::world(5e-4, 400.0, 0.0);
    let mut powder = PowderPipeline::new(Settings::default(), CouplingConfig::default()).unwrap();
    let material = powder.add_material(Material::default()).unwrap();
    assert_eq!(
        powder
            .resolve_stiffness_scale(&w.integration_parameters)
            .unwrap(),
        None,
        "no granule yet"
    );
    let (_, ball) = common::ball(&mut w, r, [0.0, r, 0.0]);
    powder
        .add_granule(ball, material, &mut w.colliders, &mut w.bodies)
        .unwrap();
    let s = powder
        .resolve_stiffness_scale(&w.integration_parameters)
        .unwrap()
        .unwrap();
    // 0.05 x 0.5 m (2 pi 400 Hz)^2 / (Y r), m = 0.5 x 1560 x 4/3 pi r^3: 1.63e-6.
    let expected = StiffnessScale::for_granule(r as f64, &Material::default(), 400.0, 0.05);
    assert!(
        (s.value() / expected.value() - 1.0).abs() < 1e-6,
        "{s} against {expected}"
    );
    assert_eq!(powder.stiffness_scale(), Some(s));
    assert_eq!(s.simulated_force(2.0), 2.0 * s.value());
    assert_eq!(s.simulated_gravity(9.81), 9.81 * s.value());
    // Twice the frequency, four times the spring: four times the scale.
    rapier_powder::numerics::set_contact_frequency(&mut w.integration_parameters, 800.0, 1.0);
    common::step(&mut w, &mut powder);
    let quadrupled = powder.stiffness_scale().unwrap().value();
    assert!((quadrupled / s.value() - 4.0).abs() < 1e-9);
    rapier_powder::numerics::set_contact_frequency(&mut w.integration_parameters, 0.0, 1.0);
    let e = powder.update_world(&mut w).unwrap_err();
    assert!(e.to_string().contains("natural_frequency"), "{e}");
    // A given scale is kept whatever the world.
    let mut fixed = PowderPipeline::new(Settings::default(), common::jammed_coupling()).unwrap();
    assert_eq!(
        fixed
            .resolve_stiffness_scale(&w.integration_parameters)
            .unwrap(),
        Some(StiffnessScale::new(1e-4).unwrap())
    );
}

#[test]
fn the_check_flags_rapier_s_defaults() {
    let request = NumericsRequest::default();
    let rapier_defaults = IntegrationParameters::default(); // 30 Hz, 1/60 s, 1 m
    let findings = numerics::check(&request, &rapier_defaults, None).unwrap();
    for f in &findings {
        eprintln!("{f}");
    }
    assert!(findings.iter().any(|f| matches!(
        f,
        Finding::LengthUnit { length_unit_m, .. } if *length_unit_m == 1.0
    )));
    assert!(findings.iter().any(|f| matches!(
        f,
        Finding::SoftContacts { frequency_hz, .. } if *frequency_hz == 30.0
    )));
    // The stiffness scale of 32 kHz contacts on 30 Hz ones: overlaps of many radii.
    let s = request.derive().unwrap().stiffness_scale;
    let findings = numerics::check(&request, &rapier_defaults, Some(s)).unwrap();
    assert!(
        findings
            .iter()
            .any(|f| matches!(f, Finding::OverlapBound { overlap_bound } if *overlap_bound > 1e4))
    );
    assert!(
        findings
            .iter()
            .any(|f| matches!(f, Finding::OverlapAtPressure { .. }))
    );
    // 32 kHz at 1e-3 s steps of 4 substeps: 2 pi f dt / 4 = 50, refused by the press.
    let mut params = request.derive().unwrap().world(0.0).integration_parameters;
    params.dt = 1e-3;
    let findings = numerics::check(&request, &params, None).unwrap();
    let spring = findings
        .iter()
        .find(|f| matches!(f, Finding::UnresolvedSpring { .. }))
        .expect("an unresolved spring");
    assert_eq!(spring.severity(), Severity::Refused);
    // Rapier's corrective-velocity cap (3) on the derived world: loaded contacts creep.
    params.dt = 5e-5;
    params.normalized_max_corrective_velocity = 3.0;
    let findings = numerics::check(&request, &params, None).unwrap();
    assert!(matches!(findings[..], [Finding::CorrectiveVelocity { .. }]));
}

#[test]
fn bad_requests_name_their_field() {
    let cases: [(NumericsRequest, &str, f64, &str); 5] = [
        (
            NumericsRequest {
                radius_m: -1e-3,
                ..NumericsRequest::default()
            },
            "numerics.radius_m",
            -1e-3,
            "(0, inf) m",
        ),
        (
            NumericsRequest {
                material: Material {
                    youngs_modulus: 0.0,
                    ..Material::default()
                },
                ..NumericsRequest::default()
            },
            "numerics.material.youngs_modulus",
            0.0,
            "(0, inf) Pa",
        ),
        (
            NumericsRequest {
                overlap_bound: 0.0,
                ..NumericsRequest::default()
            },
            "numerics.overlap_bound",
            0.0,
            "(0, 0.5]",
        ),
        (
            NumericsRequest {
                overlap_bound: 0.6,
                ..NumericsRequest::default()
            },
            "numerics.overlap_bound",
            0.6,
            "(0, 0.5]",
        ),
        (
            NumericsRequest {
                max_pressure_pa: f64::NAN,
                ..NumericsRequest::default()
            },
            "numerics.max_pressure_pa",
            f64::NAN,
            "(0, inf) Pa",
        ),
    ];
    for (request, field, value, allowed) in cases {
        let e = request.derive().unwrap_err();
        common::assert_out_of_range_error(&e, field, value, allowed);
        let e = numerics::check(&request, &IntegrationParameters::default(), None).unwrap_err();
        common::assert_out_of_range_error(&e, field, value, allowed);
    }
}

/// The README's own scene with a +-10% spread of radii: the request's radius is the bed's
/// mean, the automatic stiffness scale is the request's, and `numerics::check` finds nothing.
/// The scale then stays while granules are added or removed, until asked for again.
#[test]
fn a_polydisperse_bed_gets_the_requests_scale_and_an_empty_check() {
    let r = 0.3e-3;
    let mcc = Material::from_ron_file("assets/materials/exponential/mcc.ron").unwrap();
    // Eight balls from 0.9 r to 1.1 r, mean r.
    let radii: Vec<f64> = (0..8).map(|k| r * (0.9 + 0.2 * k as f64 / 7.0)).collect();
    let mean = radii.iter().sum::<f64>() / radii.len() as f64;
    let request = NumericsRequest {
        radius_m: mean,
        material: mcc,
        max_pressure_pa: 200e6,
        strain_rate_per_s: 20.0,
        ..NumericsRequest::default()
    };
    let (numbers, mut world, mut powder, material) = own_scene(&request);
    let mut balls = Vec::new();
    for (k, &ri) in radii.iter().enumerate() {
        let (x, z) = ((k % 4) as f64 * 2.5 * r, (k / 4) as f64 * 2.5 * r);
        let body = RigidBodyBuilder::dynamic().translation(Vector::new(
            x as Real,
            (1.2 * r) as Real,
            z as Real,
        ));
        let (_, ball) = world.insert(body, ColliderBuilder::ball(ri as Real));
        powder
            .add_granule(ball, material, &mut world.colliders, &mut world.bodies)
            .unwrap();
        balls.push(ball);
    }
    let s = powder
        .resolve_stiffness_scale(&world.integration_parameters)
        .unwrap()
        .unwrap();
    assert!(
        (s.value() / numbers.stiffness_scale.value() - 1.0).abs() < 1e-6,
        "{s} against {}",
        numbers.stiffness_scale
    );
    let findings = numerics::check(&request, &world.integration_parameters, Some(s)).unwrap();
    assert!(findings.is_empty(), "{findings:?}");

    // A ninth, twice as large: the scale stays (it is the first resolve's)...
    let body = RigidBodyBuilder::dynamic().translation(Vector::new(0.0, (5.0 * r) as Real, 0.0));
    let (_, big) = world.insert(body, ColliderBuilder::ball((2.0 * r) as Real));
    powder
        .add_granule(big, material, &mut world.colliders, &mut world.bodies)
        .unwrap();
    world.step();
    powder.update_world(&mut world).unwrap();
    assert_eq!(powder.stiffness_scale(), Some(s));
    world.remove_collider(balls[0]);
    world.step();
    powder.update_world(&mut world).unwrap();
    assert_eq!(powder.stiffness_scale(), Some(s));
    // ...until asked for again: the mean radius is now larger, and so is the scale (s ~ r^2).
    powder.rederive_stiffness_scale();
    let again = powder
        .resolve_stiffness_scale(&world.integration_parameters)
        .unwrap()
        .unwrap();
    assert!(again.value() > 1.1 * s.value(), "{again} against {s}");
}
