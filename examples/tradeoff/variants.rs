//! The variants: the scene with one numerical knob changed, each a named edit of the
//! [`PressConfig`].

use rapier_powder::press::{Loading, PressConfig};

/// One knob setting: a name, what it changes, and the edit.
pub struct Variant {
    /// The name `--only` takes.
    pub key: &'static str,
    /// The name in the table (the key, or the granule count actually run).
    pub name: String,
    pub change: String,
    /// What the table's notes should say about it.
    pub note: Option<String>,
    pub apply: Box<dyn Fn(&mut PressConfig)>,
}

impl Variant {
    fn new(
        key: &'static str,
        change: String,
        apply: impl Fn(&mut PressConfig) + 'static,
    ) -> Variant {
        Variant {
            key,
            name: key.into(),
            change,
            note: None,
            apply: Box::new(apply),
        }
    }
}

/// Sets the granule count, raising the die when the loose column needs it.
pub fn set_count(c: &mut PressConfig, n: usize) {
    c.granules.count = n;
    let volume: f64 = c
        .radii_m()
        .iter()
        .map(|r| 4.0 / 3.0 * std::f64::consts::PI * r.powi(3))
        .sum();
    let bore_r = 0.5e-3 * c.die.bore_diameter_mm;
    // The press's own rule: the loose column (solid fraction 0.3 of balls) must fit.
    let column_mm = 1e3 * volume / 0.3 / (std::f64::consts::PI * bore_r * bore_r);
    if column_mm > c.die.height_mm {
        c.die.height_mm = (1.05 * column_mm * 2.0).ceil() / 2.0;
    }
}

/// The punch's speed, or its strain rate, times `k`, in words.
pub fn speed_of(c: &PressConfig, k: f64) -> String {
    match c.compression.loading {
        Loading::Displacement { speed_mm_per_s } => format!("speed {} mm/s", speed_mm_per_s * k),
        Loading::StrainRate { per_s } => format!("strain rate {} /s", per_s * k),
        Loading::Force { .. } => "force-driven".into(),
    }
}

/// The variants, in run order.
pub fn variants(base: &PressConfig) -> Vec<Variant> {
    let (decel, hold) = (base.compression.decel_steps, base.compression.hold_steps);
    let tol = base.compression.stop_tolerance;
    let travel = |k: f64| {
        format!(
            "{}, decel {} and hold {} steps, stop tolerance {:e} (travel per step x {k})",
            speed_of(base, k),
            ((decel as f64 / k).round() as usize).max(1),
            ((hold as f64 / k).round() as usize).max(1),
            tol * k
        )
    };
    // `PressConfig::scale_time_step(0.5)` after `scale_travel(k)`, in words (read off the
    // scaled scene itself).
    let time_step_halved = |k: f64| {
        let mut c = base.clone();
        c.scale_travel(k);
        c.scale_time_step(0.5);
        let p = &c.compression;
        format!(
            "dt {:e} s, start {}, decel {}, hold {}, dwell {} steps, stop tolerance {:e} (time \
             step / 2: every phase as long in time, the punch as fast)",
            c.numerics.dt_s,
            p.accel_steps.unwrap_or(p.decel_steps),
            p.decel_steps,
            p.hold_steps,
            c.phases.dwell_steps,
            p.stop_tolerance
        )
    };
    // The default run's stiffness scale (from the overlap bound when the scene says 0), which
    // the stiffness variants keep.
    let scale = base.stiffness_scale().value();
    let f = base.numerics.contact_frequency_hz;
    let sqrt2 = 2f64.sqrt();

    let mut list = vec![
        Variant::new(
            "reference",
            format!("{}, resize_tolerance 0", travel(0.25)),
            |c| {
                c.scale_travel(0.25);
                c.coupling.resize_tolerance = 0.0;
            },
        ),
        Variant::new(
            "reference_half",
            format!("{}, resize_tolerance 0", travel(0.125)),
            |c| {
                c.scale_travel(0.125);
                c.coupling.resize_tolerance = 0.0;
            },
        ),
        Variant::new(
            "reference_dt_half",
            format!(
                "{}, resize_tolerance 0, then {}",
                travel(0.25),
                time_step_halved(0.25)
            ),
            |c| {
                c.scale_travel(0.25);
                c.coupling.resize_tolerance = 0.0;
                c.scale_time_step(0.5);
            },
        ),
        Variant::new("default", "the scene as it is".into(), |_| {}),
        Variant::new("travel_x2", travel(2.0), |c| c.scale_travel(2.0)),
        Variant::new("travel_half", travel(0.5), |c| c.scale_travel(0.5)),
        Variant::new(
            "relief_1",
            "coupling.relief_factor 1 (the relief of a granule and its neighbours shrinking alike)"
                .into(),
            |c| c.coupling.relief_factor = 1.0,
        ),
        Variant::new(
            "heckel_step_off",
            format!(
                "compression.increment_heckel 0 (a stop every {} of the height)",
                base.compression.increment_strain
            ),
            |c| c.compression.increment_heckel = 0.0,
        ),
        Variant::new("dt_half", time_step_halved(1.0), |c| c.scale_time_step(0.5)),
        Variant::new("substeps_2", "numerics.substeps 2".into(), |c| {
            c.numerics.substeps = 2
        }),
        Variant::new("substeps_8", "numerics.substeps 8".into(), |c| {
            c.numerics.substeps = 8
        }),
        Variant::new(
            "pgs_iterations_4",
            "numerics.pgs_iterations 4 (Rapier's Gauss-Seidel iterations a substep)".into(),
            |c| c.numerics.pgs_iterations = 4,
        ),
        Variant::new(
            "stiffness_x2",
            format!(
                "contact frequency {:.0} Hz (k x 2), stiffness_scale {scale:.4e}",
                f * sqrt2
            ),
            |c| c.scale_contact_stiffness(2.0, false),
        ),
        Variant::new(
            "stiffness_half",
            format!(
                "contact frequency {:.0} Hz (k / 2), stiffness_scale {scale:.4e}",
                f / sqrt2
            ),
            move |c| {
                c.numerics.contact_frequency_hz /= sqrt2;
                c.coupling.stiffness_scale = scale;
            },
        ),
    ];
    for (key, n) in [("granules_150", 150usize), ("granules_600", 600)] {
        let mut c = base.clone();
        set_count(&mut c, n);
        let (name, count, note) = match c.validate() {
            Ok(()) => (key.to_string(), n, None),
            Err(e) => {
                // The nearest count the die accepts, searched toward the scene's own.
                let step: isize = if n < base.granules.count { 1 } else { -1 };
                let mut m = n as isize;
                let accepted = loop {
                    m += step;
                    let mut t = base.clone();
                    set_count(&mut t, m as usize);
                    if t.validate().is_ok() || m as usize == base.granules.count {
                        break m as usize;
                    }
                };
                let note = format!(
                    "{key}: refused by the scene's validation ({e}); run with {accepted} \
                     granules instead, the nearest count the die accepts, as granules_{accepted}"
                );
                (format!("granules_{accepted}"), accepted, Some(note))
            }
        };
        set_count(&mut c, count);
        let raised = if c.die.height_mm > base.die.height_mm {
            format!(", die raised to {} mm", c.die.height_mm)
        } else {
            String::new()
        };
        list.push(Variant {
            key,
            name,
            change: format!("{count} granules{raised}"),
            note,
            apply: Box::new(move |c| set_count(c, count)),
        });
    }
    list.extend([
        Variant::new(
            "pressure_avg_1ms",
            "settings.pressure_avg_time 1e-3 s".into(),
            |c| c.settings.pressure_avg_time = 1e-3,
        ),
        Variant::new(
            "relaxation_1ms",
            "settings.alpha_relaxation_time 1e-3 s".into(),
            |c| c.settings.alpha_relaxation_time = 1e-3,
        ),
        Variant::new(
            "slow_compression_1ms",
            "settings.slow_compression yes, alpha_relaxation_time 1e-3 s (alpha moves by at most \
             dt / 1 ms a step, compacting too)"
                .into(),
            |c| {
                c.settings.slow_compression = true;
                c.settings.alpha_relaxation_time = 1e-3;
            },
        ),
        Variant::new(
            "slow_compression_10ms",
            "settings.slow_compression yes, alpha_relaxation_time 1e-2 s".into(),
            |c| {
                c.settings.slow_compression = true;
                c.settings.alpha_relaxation_time = 1e-2;
            },
        ),
        Variant::new("resize_tol_0", "coupling.resize_tolerance 0".into(), |c| {
            c.coupling.resize_tolerance = 0.0
        }),
        Variant::new(
            "resize_tol_1e-3",
            "coupling.resize_tolerance 1e-3".into(),
            |c| c.coupling.resize_tolerance = 1e-3,
        ),
        Variant::new(
            "serial",
            "coupling.parallel_threshold usize::MAX (law on one thread)".into(),
            |c| c.coupling.parallel_threshold = usize::MAX,
        ),
        Variant::new(
            "rayon",
            format!(
                "coupling.parallel_threshold 0 (law on rayon's pool, {} threads)",
                rayon::current_num_threads()
            ),
            |c| c.coupling.parallel_threshold = 0,
        ),
    ]);
    list
}
