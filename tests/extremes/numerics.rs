//! The time step and the punch speed at their extremes.

use super::*;

// ---------------------------------------------------------------------------------------
// The time step.
// ---------------------------------------------------------------------------------------

#[test]
fn small_time_step() {
    // dt ten times below the scene's, with the stop-and-go approach and holds (counted in
    // steps) ten times longer so they last as long; two increments.
    let mut c = small();
    c.numerics.dt_s = 1e-5;
    c.compression.decel_steps = 300;
    c.compression.hold_steps = 400;
    c.compression.target_relative_density = 0.30;
    let run = run_checked(c);
    let loading = converged(&run.rows);
    assert!(loading.len() >= 2, "{} converged points", loading.len());
    for w in loading.windows(2) {
        assert!(w[1].relative_density > w[0].relative_density);
    }
    assert!(run.outcome.max_relative_density >= 0.27 - F32_D);
}

#[test]
fn tiny_time_step_column_reads_its_weight() {
    // Four resting balls at dt = 1e-6 s (contacts at 8 kHz, a period of 125 steps): impulse
    // / dt still reads, for ball k, the (2 (N - k) - 1) ball weights that press on it.
    // (At 1e-7 s and below, v dt falls under the f32 spacing of positions near 0.07 m: the
    // top ball, placed 4 nm above its neighbour by f32 rounding, never lands, and the column
    // reads one weight short. That is Rapier's f32 world, not the gather.)
    const N: usize = 4;
    let r: Real = 0.01;
    let mut w = common::world(1e-6, 8000.0, 9.81);
    common::tube(&mut w, 1.02 * r, 2.0 * r * N as Real + 0.1);
    let material = Material {
        compressibility: 0.0,
        ..Material::default()
    };
    let config = rapier_powder::CouplingConfig {
        stiffness_scale: 1e-6,
        // The impulses: at this dt a ball moves less than the f32 spacing of its position in a
        // step, so a column placed exactly touching never presses into its contacts and the
        // springs' reading (`k delta`, the default) stays at 0-3% of the weight; the solver's
        // velocity constraint carries the load (see `LawForce::Spring`).
        law_force: rapier_powder::LawForce::Impulse,
        ..rapier_powder::CouplingConfig::default()
    };
    let (mut powder, mat) = common::powder(common::instant_settings(), config, material);
    for k in 0..N {
        let (_, c) = common::ball(&mut w, r, [0.0, r * (1.0 + 2.0 * k as Real), 0.0]);
        powder
            .add_granule(c, mat, &mut w.colliders, &mut w.bodies)
            .unwrap();
    }
    for _ in 0..5_000 {
        let report = common::step(&mut w, &mut powder);
        assert!(report.max_overlap.is_finite());
        for g in powder.granules() {
            assert!(g.p_this.is_finite() && g.contact_force.is_finite(), "{g:?}");
        }
    }
    let weight = powder.granule(0).unwrap().mass * 9.81;
    for k in 0..N {
        let f = powder.granule(k).unwrap().contact_force;
        let expected = (2.0 * (N - k) as f64 - 1.0) * weight;
        assert!(
            (f - expected).abs() < 1e-3 * expected,
            "ball {k}: {f} N, expected {expected} N"
        );
    }
}

#[test]
fn large_time_step() {
    // dt = 2.3e-4 s, about twice the scene's, for the fill too: near the largest the press
    // accepts for 32 kHz contacts and four substeps (a substep must resolve the contact
    // spring, 2 pi f dt / substeps <= 12; at 3e-4 s the held load collapsed). Beyond it,
    // refused.
    let mut c = small();
    c.numerics.dt_s = 2.3e-4;
    c.numerics.fill_dt_s = 2.3e-4;
    let run = run_checked(c);
    assert!(
        run.outcome.max_punch_pressure_mpa >= 30.0,
        "{:?}",
        run.outcome
    );
    assert!(run.outcome.max_relative_density > run.outcome.fill_relative_density + 0.1);

    let mut c = small();
    c.numerics.dt_s = 3e-4;
    assert_refused_because(
        c,
        "numerics.dt_s",
        3e-4,
        "s at this contact frequency and substep count",
    );
    let mut c = small();
    c.numerics.dt_s = 0.0;
    assert_refused(c, "numerics.dt_s", 0.0, "[1e-7, 1e-3] s");
    let mut c = small();
    c.numerics.fill_dt_s = f64::INFINITY;
    assert_refused(c, "numerics.fill_dt_s", f64::INFINITY, "[1e-7, 1e-3] s");
    // The ejection's own step: the same range, and the same spring-resolution bound.
    let mut c = small();
    c.numerics.ejection_dt_s = Some(f64::NAN);
    assert_refused(c, "numerics.ejection_dt_s", f64::NAN, "[1e-7, 1e-3] s");
    let mut c = small();
    c.numerics.ejection_dt_s = Some(3e-4);
    assert_refused_because(
        c,
        "numerics.ejection_dt_s",
        3e-4,
        "s at this contact frequency and substep count",
    );
}

#[test]
fn time_step_too_large_for_the_contacts_is_refused() {
    for (dt, fill_dt) in [(1e-2, 2e-4), (1e-4, 1e-2)] {
        let mut c = small();
        c.numerics.dt_s = dt;
        c.numerics.fill_dt_s = fill_dt;
        match Press::new(c.clone()) {
            Err(e) => assert!(e.to_string().contains("numerics."), "{e}"),
            Ok(_) => {
                run_checked(c);
            }
        }
    }
}

#[test]
fn fill_contact_frequency_out_of_range_is_refused() {
    for f in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let mut c = small();
        c.numerics.fill_contact_frequency_hz = Some(f);
        let e = Press::new(c)
            .err()
            .expect("a fill frequency out of (0, inf) is refused");
        assert!(
            e.to_string().contains("numerics.fill_contact_frequency_hz"),
            "{e}"
        );
    }
}

#[test]
fn time_step_below_f32_range_is_refused() {
    let mut c = small();
    c.numerics.dt_s = 1e-50;
    let e = Press::new(c).err().expect("dt_s = 1e-50 is refused");
    assert!(e.to_string().contains("numerics.dt_s"), "{e}");
}

// ---------------------------------------------------------------------------------------
// The punch speed.
// ---------------------------------------------------------------------------------------

#[test]
fn very_slow_punch() {
    // 2 mm/s, twenty times below the scene's 40: 2e-7 m per step; three increments.
    let mut c = small();
    set_speed(&mut c, 2.0);
    c.compression.target_relative_density = 0.3;
    let run = run_checked(c);
    let loading = converged(&run.rows);
    assert!(loading.len() >= 2);
    for w in loading.windows(2) {
        assert!(w[1].relative_density > w[0].relative_density);
    }
    // no dashpot spike at this speed: the moving rows stay within a few times the target
    // pressure
    let moving_max = run
        .rows
        .iter()
        .filter(|r| r.phase == Phase::Compression)
        .map(|r| r.punch_pressure_mpa)
        .fold(0.0, f64::max);
    assert!(moving_max < 100.0, "{moving_max} MPa while moving");
}

#[test]
fn very_fast_punch() {
    // 1e6 mm/s, 0.1 m per step: the travel per step is then the deceleration's
    // `remaining / decel_steps` (13 um here), so each increment is a geometric approach onto
    // its stop; unloading at 1e6 mm/s leaves the compact in one step.
    let mut c = small();
    set_speed(&mut c, 1e6);
    c.phases.unloading_speed_mm_per_s = 1e6;
    let run = run_checked(c);
    assert!(run.outcome.max_punch_pressure_mpa >= 30.0);
    assert!(run.outcome.max_relative_density > run.outcome.fill_relative_density + 0.1);

    // No deceleration at all: each 10% increment is one jump of the punch (0.4 mm, 1.3
    // granule radii). The punch face passes over the centres of the top layer, which the
    // contacts push back under it within a few steps: flagged by the overlap warning (above
    // 100% of a radius), and every granule is back in the die before the hold ends.
    let mut c = small();
    set_speed(&mut c, 1e6);
    c.compression.decel_steps = 0;
    let run = run_with(c, false);
    assert!(run.outcome.max_overlap > 0.5, "{:?}", run.outcome);
    assert!(run.overlap_warned);
    assert!(run.out_of_die_steps < 100, "{} steps", run.out_of_die_steps);
    let (step, phase) = run
        .last_out_of_die
        .expect("the jumps bury granules in the punch");
    assert_eq!(phase, Phase::Compression, "step {step}");
    let last_converged = converged(&run.rows).last().unwrap().step;
    assert!(step < last_converged, "step {step}");
    assert!(run.outcome.max_punch_pressure_mpa >= 30.0);

    for (speed, field) in [
        (0.0, "compression.loading.speed_mm_per_s"),
        (f64::INFINITY, "compression.loading.speed_mm_per_s"),
    ] {
        let mut c = small();
        set_speed(&mut c, speed);
        assert_refused(c, field, speed, "(0, inf)");
    }
    let mut c = small();
    c.phases.ejection_speed_mm_per_s = f64::INFINITY;
    assert_refused(
        c,
        "phases.ejection_speed_mm_per_s",
        f64::INFINITY,
        "(0, inf)",
    );
}

#[test]
fn the_ejection_speed_limit_is_read_at_the_ejections_own_step() {
    // A tenth of the smallest radius a step at the step the ejection runs at: twice the
    // step, half the speed.
    let largest = |c: &PressConfig| {
        let e = Press::new(c.clone()).err().expect("1e6 mm/s is refused");
        let PowderError::OutOfRange { field, allowed, .. } = &e else {
            panic!("{e:?}")
        };
        assert!(field.starts_with("phases.ejection_speed_mm_per_s"), "{e}");
        common::range_ends(allowed).1
    };
    let mut c = small();
    c.phases.ejection = true;
    c.phases.ejection_speed_mm_per_s = 1e6;
    let at_dt = largest(&c);
    c.numerics.ejection_dt_s = Some(2.0 * c.numerics.dt_s);
    let at_twice = largest(&c);
    assert!(
        (at_dt / at_twice - 2.0).abs() < 1e-2,
        "{at_dt} mm/s at dt, {at_twice} mm/s at 2 dt"
    );
}

#[test]
fn fast_ejection_is_refused_or_pushes_the_tablet_out() {
    // 1000 mm/s is 0.1 mm per step, past a tenth of the smallest granule radius: the lower
    // punch would pass through the tablet. Refused before the run, naming the field and
    // the largest speed this dt and granule size allow.
    let mut c = small();
    c.phases.ejection = true;
    c.phases.ejection_speed_mm_per_s = 1000.0;
    let e = Press::new(c.clone()).err().expect("1000 mm/s is refused");
    let PowderError::OutOfRange { field, allowed, .. } = &e else {
        panic!("{e:?}")
    };
    assert!(field.starts_with("phases.ejection_speed_mm_per_s"), "{e}");
    let (_, largest) = common::range_ends(allowed);
    // The largest accepted speed pushes the tablet out: through the die and a tablet
    // height, with ten times the steps that needs.
    c.phases.ejection_speed_mm_per_s = largest;
    let budget = 10 * ((c.die.height_mm + 2.0) / (largest * c.numerics.dt_s)) as usize;
    let mut press = Press::new(c).unwrap();
    let mut ejection_steps = 0usize;
    let outcome = press
        .run(|p, phase| {
            if phase == Phase::Ejection {
                ejection_steps += 1;
                assert!(
                    ejection_steps <= budget,
                    "ejection not finished after {budget} steps (step {})",
                    p.steps()
                );
            }
        })
        .unwrap();
    assert!(outcome.ejection_force_n.unwrap().is_finite());
    let last = press.rows().last().unwrap();
    assert_eq!(last.phase, Phase::Ejection);
    assert_eq!(last.granules_in_die, 0, "the tablet is out: {last:?}");
}
