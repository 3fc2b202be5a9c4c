//! [`PressConfig::validate`]: one check per section, then that the granules fit the die.
//!
//! Every range check goes through `crate::config`'s helpers, so each error names the field,
//! its value and the allowed range the same way.

use std::f64::consts::PI;
use std::ops::Bound::{Excluded, Included};

use super::config::{Loading, PressConfig, SizeDistribution};
use crate::config::{count_in_range, in_range, non_negative, out_of_range, positive};
use crate::error::PowderError;

/// The lowest ball fraction a settled bed is assumed to reach when the die is checked for
/// holding it ([`DieConfig::feed_frame_mm`](super::DieConfig::feed_frame_mm)).
const SETTLED_BALL_FRACTION: f64 = 0.45;

/// The ball fraction of the loose column the die and feed frame must hold before settling.
const LOOSE_BALL_FRACTION: f64 = 0.3;

/// The ball fraction of a settled bed for the shallow-bed check (a bed shallower than four
/// granule diameters at it is a few layers carried by single force chains, not a compact).
const SHALLOW_BALL_FRACTION: f64 = 0.6;

/// The longest start ramp of the ejection, steps
/// ([`PhasesConfig::ejection_accel_steps`](super::PhasesConfig::ejection_accel_steps)): half
/// the ejection's budget of 200,000 steps, so the lower punch reaches its speed with steps to
/// spare.
const MAX_EJECTION_ACCEL_STEPS: usize = 100_000;

// The largest `2 pi f dt / substeps` the press accepts for compression.
use crate::numerics::MAX_SPRING_PHASE;

impl PressConfig {
    /// Checks every field, and that the granules fit in the die; the first field out of
    /// range is the error.
    pub fn validate(&self) -> Result<(), PowderError> {
        self.settings.validate()?;
        self.material.validate(&self.settings)?;
        let mut coupling = self.coupling;
        if coupling.stiffness_scale == 0.0 {
            coupling.stiffness_scale = 1.0;
        }
        coupling.validate()?;
        self.validate_die()?;
        self.validate_granules()?;
        non_negative("friction.granule_granule", self.friction.granule_granule)?;
        non_negative("friction.granule_wall", self.friction.granule_wall)?;
        self.validate_numerics()?;
        self.validate_compression()?;
        self.validate_phases()?;
        count_in_range("record_every", self.record_every, 1..)?;
        self.validate_fit()
    }

    fn validate_die(&self) -> Result<(), PowderError> {
        positive("die.bore_diameter_mm", self.die.bore_diameter_mm)?;
        positive("die.height_mm", self.die.height_mm)?;
        non_negative("die.feed_frame_mm", self.die.feed_frame_mm)?;
        count_in_range("die.wall_segments", self.die.wall_segments, 12..=1024)?;
        in_range(
            "die.excluded_layer_radii",
            self.die.excluded_layer_radii,
            0.0..=0.5,
            "",
        )
    }

    fn validate_granules(&self) -> Result<(), PowderError> {
        count_in_range("granules.count", self.granules.count, 1..=1_000_000)?;
        positive("granules.mean_radius_mm", self.granules.mean_radius_mm)?;
        match &self.granules.size {
            SizeDistribution::Uniform { spread } => {
                in_range("granules.size.spread", *spread, 0.0..1.0, "")
            }
            SizeDistribution::Fractions(list) => {
                count_in_range("granules.size.fractions (count)", list.len(), 1..)?;
                for &(r, f) in list {
                    positive("granules.size.fractions radius_mm", r)?;
                    non_negative("granules.size.fractions fraction", f)?;
                }
                positive(
                    "granules.size.fractions (sum)",
                    list.iter().map(|x| x.1).sum::<f64>(),
                )
            }
        }
    }

    fn validate_numerics(&self) -> Result<(), PowderError> {
        let n = &self.numerics;
        // Below 1e-7 s Rapier's f32 positions stop moving (a step of a settled bed moves
        // granules by less than an f32 ulp); above 1e-3 s granules escape the die.
        let dts = [
            ("numerics.dt_s", Some(n.dt_s)),
            ("numerics.fill_dt_s", Some(n.fill_dt_s)),
            ("numerics.ejection_dt_s", n.ejection_dt_s),
        ];
        for (field, dt) in dts {
            if let Some(dt) = dt {
                in_range(field, dt, 1e-7..=1e-3, " s")?;
            }
        }
        positive("numerics.contact_frequency_hz", n.contact_frequency_hz)?;
        if let Some(f) = n.fill_contact_frequency_hz {
            positive("numerics.fill_contact_frequency_hz", f)?;
        }
        positive("numerics.contact_damping_ratio", n.contact_damping_ratio)?;
        let dampings = [
            ("numerics.granule_damping_per_s", n.granule_damping_per_s),
            (
                "numerics.unloading_damping_per_s",
                n.unloading_damping_per_s,
            ),
            ("numerics.ejection_damping_per_s", n.ejection_damping_per_s),
        ];
        for (field, g) in dampings {
            in_range(field, g, 0.0..=1e7, " 1/s")?;
        }
        count_in_range("numerics.substeps", n.substeps, 1..=64)?;
        count_in_range("numerics.pgs_iterations", n.pgs_iterations, 1..=64)?;
        self.validate_spring_phase()
    }

    /// A substep must resolve the contact spring: `2 pi f dt / substeps` at most
    /// [`MAX_SPRING_PHASE`] at the compression's and the ejection's time step. Not at the
    /// fill's: settling needs no accuracy.
    fn validate_spring_phase(&self) -> Result<(), PowderError> {
        let n = &self.numerics;
        let omega = 2.0 * PI * n.contact_frequency_hz;
        let substeps = n.substeps as f64;
        let limit = MAX_SPRING_PHASE * substeps / omega;
        for (field, dt) in [
            ("numerics.dt_s", Some(n.dt_s)),
            ("numerics.ejection_dt_s", n.ejection_dt_s),
        ] {
            if let Some(dt) = dt.filter(|&dt| omega * dt / substeps > MAX_SPRING_PHASE) {
                return Err(out_of_range(
                    format!(
                        "{field} (a substep must resolve the contact spring: 2 pi f dt / \
                         substeps <= 12)"
                    ),
                    dt,
                    format!("[1e-7, {limit:.3e}] s at this contact frequency and substep count"),
                ));
            }
        }
        Ok(())
    }

    fn validate_compression(&self) -> Result<(), PowderError> {
        let c = &self.compression;
        match c.loading {
            Loading::Displacement { speed_mm_per_s } => {
                positive("compression.loading.speed_mm_per_s", speed_mm_per_s)?
            }
            Loading::StrainRate { per_s } => positive("compression.loading.per_s", per_s)?,
            Loading::Force { ramp_s } => positive("compression.loading.ramp_s", ramp_s)?,
        }
        positive("compression.target_pressure_mpa", c.target_pressure_mpa)?;
        if !c.loading.is_kinematic() {
            // A force-driven punch applies its target whatever the bed does: beyond the
            // pressure at which a granule's contacts overlap it by half its radius
            // (`delta / r = 4 pi p Pi`), the springs push granules through the punches.
            let p_max = self.max_force_target_mpa();
            if c.target_pressure_mpa > p_max {
                return Err(out_of_range(
                    "compression.target_pressure_mpa (force loading: the contacts would \
                     overlap a granule by more than half its radius)",
                    c.target_pressure_mpa,
                    format!("(0, {p_max:.0}] MPa at this stiffness scale and contact frequency"),
                ));
            }
        }
        in_range(
            "compression.target_relative_density",
            c.target_relative_density,
            (Excluded(0.0), Included(1.0)),
            "",
        )?;
        count_in_range("compression.max_steps", c.max_steps, 1..)?;
        in_range(
            "compression.stop_tolerance",
            c.stop_tolerance,
            (Excluded(0.0), Included(0.01)),
            "",
        )?;
        in_range(
            "compression.increment_strain",
            c.increment_strain,
            (Excluded(0.0), Excluded(0.5)),
            "",
        )?;
        in_range(
            "compression.increment_heckel",
            c.increment_heckel,
            0.0..=1.0,
            "",
        )
    }

    fn validate_phases(&self) -> Result<(), PowderError> {
        let p = &self.phases;
        positive(
            "phases.unloading_speed_mm_per_s",
            p.unloading_speed_mm_per_s,
        )?;
        positive("phases.ejection_speed_mm_per_s", p.ejection_speed_mm_per_s)?;
        // A start ramp near the ejection's step budget would still be crawling when the
        // budget runs out, the tablet left in the die.
        count_in_range(
            "phases.ejection_accel_steps",
            p.ejection_accel_steps,
            0..=MAX_EJECTION_ACCEL_STEPS,
        )?;
        count_in_range("phases.rest_steps", p.rest_steps, 0..=1_000_000)?;
        // A platen step of more than a tenth of the smallest radius drives into the tablet.
        let r_min = self.radii_m().into_iter().fold(f64::INFINITY, f64::min);
        let limit = 0.1 * r_min / self.numerics.dt_s * 1e3;
        in_range(
            "phases.diametral_break_drop",
            p.diametral_break_drop,
            (Excluded(0.0), Excluded(1.0)),
            "",
        )?;
        in_range(
            "phases.diametral_speed_mm_per_s",
            p.diametral_speed_mm_per_s,
            (Excluded(0.0), Included(limit)),
            &format!(
                " mm/s (a tenth of the smallest radius, {:.4} mm, a step)",
                1e3 * r_min
            ),
        )
    }

    /// The granules must fit: the largest must pass the bore, the lower punch must not pass
    /// through the smallest in an ejection step, the settled bed must be a few granules deep,
    /// and the die (with its feed frame) must hold the loose column and the die alone the
    /// settled bed.
    fn validate_fit(&self) -> Result<(), PowderError> {
        let radii = self.radii_m();
        let r_max = radii.iter().cloned().fold(0.0, f64::max);
        let bore_r = 0.5e-3 * self.die.bore_diameter_mm;
        if 2.0 * r_max >= 0.8 * bore_r {
            // The mean radius whose largest granule (mean x (1 + spread)) just fits.
            let limit_mm = 1e3 * 0.4 * bore_r * self.granules.mean_radius_mm / (1e3 * r_max);
            return Err(out_of_range(
                "granules.mean_radius_mm (the largest granule's diameter must stay below 0.8 x \
                 the bore radius)",
                self.granules.mean_radius_mm,
                format!(
                    "(0, {limit_mm:.4}) mm for this bore and size distribution (largest \
                     diameter < {:.3} mm)",
                    0.8e3 * bore_r
                ),
            ));
        }
        let r_min = radii.iter().cloned().fold(f64::INFINITY, f64::min);
        let ejection_dt = self.numerics.ejection_dt_s.unwrap_or(self.numerics.dt_s);
        let max_ejection = 1e3 * 0.1 * r_min / ejection_dt;
        if self.phases.ejection && self.phases.ejection_speed_mm_per_s > max_ejection {
            return Err(out_of_range(
                "phases.ejection_speed_mm_per_s (the lower punch may travel a tenth of the \
                 smallest granule radius per step)",
                self.phases.ejection_speed_mm_per_s,
                format!("(0, {max_ejection:.1}] mm/s at the ejection's dt and this granule size"),
            ));
        }
        let ball_volume: f64 = radii.iter().map(|r| 4.0 / 3.0 * PI * r.powi(3)).sum();
        let bore_area = PI * bore_r * bore_r;
        // The bed's height, mm, at a ball fraction.
        let bed_at = |fraction: f64| 1e3 * ball_volume / fraction / bore_area;
        self.validate_bed_depth(bed_at(SHALLOW_BALL_FRACTION), ball_volume, bore_area)?;
        self.validate_wall(bed_at(LOOSE_BALL_FRACTION), bed_at(SETTLED_BALL_FRACTION))
    }

    /// A bed shallower than four granule diameters is refused, with the count that makes one.
    fn validate_bed_depth(
        &self,
        bed_mm: f64,
        ball_volume: f64,
        bore_area: f64,
    ) -> Result<(), PowderError> {
        let min_mm = 8.0 * self.granules.mean_radius_mm;
        if bed_mm >= min_mm {
            return Ok(());
        }
        let per_granule = ball_volume / self.granules.count.max(1) as f64;
        let min_count = (min_mm * 1e-3 * SHALLOW_BALL_FRACTION * bore_area / per_granule).ceil();
        Err(out_of_range(
            format!(
                "granules.count (the settled bed would be {bed_mm:.2} mm deep, under 4 granule \
                 diameters: add granules or narrow the bore)"
            ),
            self.granules.count as f64,
            format!(
                "about [{min_count}, inf) for this bore and granule size (each count draws \
                 its own radii)"
            ),
        ))
    }

    /// The wall (die and feed frame) must hold the loose column, and with a feed frame the
    /// die alone the settled bed.
    fn validate_wall(&self, column_mm: f64, settled_mm: f64) -> Result<(), PowderError> {
        let die = &self.die;
        if column_mm > die.height_mm + die.feed_frame_mm {
            // The wall that is short: the feed frame when there is one, else the die.
            let (field, value, needed) = if die.feed_frame_mm > 0.0 {
                (
                    "die.feed_frame_mm",
                    die.feed_frame_mm,
                    column_mm - die.height_mm,
                )
            } else {
                ("die.height_mm", die.height_mm, column_mm)
            };
            return Err(out_of_range(
                format!(
                    "{field} (the granules' loose column needs {column_mm:.1} mm of wall, die and \
                     feed frame: raise it or use fewer granules)"
                ),
                value,
                format!("[{needed:.1}, inf) mm for these granules"),
            ));
        }
        if die.feed_frame_mm > 0.0 && settled_mm > die.height_mm {
            return Err(out_of_range(
                format!(
                    "die.height_mm (the settled bed may reach {settled_mm:.1} mm, at a ball \
                     fraction of {SETTLED_BALL_FRACTION}: the die must hold it)"
                ),
                die.height_mm,
                format!("[{settled_mm:.1}, inf) mm for these granules"),
            ));
        }
        Ok(())
    }
}
