//! What a configuration implies (the granule radii, the stiffness scale) and the scalings the
//! convergence checks, the trade-off study and the presets apply to a scene.

use std::f64::consts::PI;

use super::config::{PressConfig, SizeDistribution};
use crate::error::PowderError;
use crate::numerics::DEFAULT_OVERLAP_BOUND as OVERLAP_BOUND;
use crate::rng::SplitMix;
use crate::stiffness::StiffnessScale;

impl PressConfig {
    /// The granule radii, m, in placement order (deterministic in the seed).
    pub fn radii_m(&self) -> Vec<f64> {
        let g = &self.granules;
        let mut rng = SplitMix::new(g.seed ^ 0x5EED);
        let mean = 1e-3 * g.mean_radius_mm;
        match &g.size {
            SizeDistribution::Uniform { spread } => (0..g.count)
                .map(|_| mean * (1.0 + spread * (2.0 * rng.next_f64() - 1.0)))
                .collect(),
            SizeDistribution::Fractions(list) => {
                let total: f64 = list.iter().map(|x| x.1).sum();
                let mut out = Vec::with_capacity(g.count);
                let mut assigned = 0usize;
                for (k, &(r, f)) in list.iter().enumerate() {
                    let n = if k + 1 == list.len() {
                        g.count - assigned
                    } else {
                        ((f / total) * g.count as f64).round() as usize
                    };
                    let n = n.min(g.count - assigned);
                    out.extend(std::iter::repeat_n(1e-3 * r, n));
                    assigned += n;
                }
                // Shuffle so sizes are mixed in the fill (Fisher-Yates).
                for i in (1..out.len()).rev() {
                    let j = (rng.next_f64() * (i + 1) as f64) as usize;
                    out.swap(i, j.min(i));
                }
                out
            }
        }
    }

    /// The largest force-loading target, MPa: the punch pressure at which a granule's
    /// contacts overlap it by half its radius, `p = 0.5 / (4 pi Pi)` in units of Y.
    pub fn max_force_target_mpa(&self) -> f64 {
        let pi_ratio =
            OVERLAP_BOUND * self.stiffness_scale().value() / self.auto_stiffness_scale().value();
        0.5 / (4.0 * PI * pi_ratio) * self.material.youngs_modulus * 1e-6
    }

    /// A stiffness scale that keeps overlaps small: with `Pi = s Y r / (m/2 (2 pi f)^2)` the
    /// contact spring's compliance against the granule's modulus, a granule at pressure `p`
    /// overlaps its contacts by about `delta / r = 4 pi p Pi` summed over them. This returns
    /// the `s` giving `Pi = 5e-2` for the mean granule ([`StiffnessScale::for_granule`], the rule
    /// of [`crate::numerics`]), which keeps the mean overlap near 0.1% of the radius at D 0.9
    /// (`docs/press.md`). A larger `Pi` makes the simulated forces larger against the
    /// granules' inertia (more quasi-static) and the overlaps larger; the overlaps' share of
    /// the compact's volume is then the error of D.
    pub fn auto_stiffness_scale(&self) -> StiffnessScale {
        let r = 1e-3 * self.granules.mean_radius_mm;
        StiffnessScale::for_granule(
            r,
            &self.material,
            self.numerics.contact_frequency_hz,
            OVERLAP_BOUND,
        )
    }

    /// The stiffness scale a press built from this configuration runs at:
    /// `coupling.stiffness_scale`, or [`auto_stiffness_scale`](Self::auto_stiffness_scale) when that is 0.
    pub fn stiffness_scale(&self) -> StiffnessScale {
        if self.coupling.stiffness_scale == 0.0 {
            self.auto_stiffness_scale()
        } else {
            StiffnessScale::unchecked(self.coupling.stiffness_scale)
        }
    }

    /// Contact stiffness times `k` at the current stiffness scale: the natural frequency
    /// times `sqrt k`, and `coupling.stiffness_scale` pinned to [`stiffness_scale`](Self::stiffness_scale)
    /// so that it does not follow the frequency. With `scale_dt` the time step is divided by
    /// `sqrt k` too, so a substep resolves the stiffer spring as it did the old one
    /// (`2 pi f dt / substeps` unchanged: the DEM practice of a time step set as a fraction
    /// of `sqrt(m / k)`). The convergence checks and the trade-off study use it.
    pub fn scale_contact_stiffness(&mut self, k: f64, scale_dt: bool) {
        self.coupling.stiffness_scale = self.stiffness_scale().value();
        self.numerics.contact_frequency_hz *= k.sqrt();
        if scale_dt {
            self.numerics.dt_s /= k.sqrt();
        }
    }

    /// The punch travel per step times `k` at the same time step: a kinematic punch's speed
    /// (or strain rate) times `k`, the acceleration, deceleration and hold `1 / k` times the
    /// steps (at least one; 0 stays 0), and the approach's last travel (`stop_tolerance`)
    /// times `k`. Every start, stop and hold covers the same strain in `1 / k` times the
    /// steps, and so lasts `1 / k` times as long. The convergence checks, the trade-off study
    /// and the presets use it.
    pub fn scale_travel(&mut self, k: f64) {
        let c = &mut self.compression;
        c.loading.scale_speed(k);
        c.decel_steps = steps_over(c.decel_steps, k);
        c.accel_steps = c.accel_steps.map(|a| steps_over(a, k));
        c.hold_steps = steps_over(c.hold_steps, k);
        c.stop_tolerance *= k;
    }

    /// The time step times `k` with every phase as long in time and the punch as fast: the
    /// compression's time step `numerics.dt_s` times `k`; the steps of its start, stops and
    /// holds and of the dwell `1 / k` times as many (at least one; a count of 0 stays 0); the
    /// approach's last travel per step (`stop_tolerance`) times `k`, so that it moves as fast.
    /// The fill (at `fill_dt_s`) is left as it is, and so is the ejection when it runs at its
    /// own `ejection_dt_s` (otherwise its start, `phases.ejection_accel_steps`, scales too).
    /// The tablet's rest (`phases.rest_steps`) scales; the diametral test's start and load
    /// window are times already.
    /// The trade-off study's time-step variants use it.
    pub fn scale_time_step(&mut self, k: f64) {
        let steps = |n: usize| steps_over(n, k);
        self.numerics.dt_s *= k;
        let c = &mut self.compression;
        c.decel_steps = steps(c.decel_steps);
        c.accel_steps = c.accel_steps.map(steps);
        c.hold_steps = steps(c.hold_steps);
        c.stop_tolerance *= k;
        self.phases.dwell_steps = steps(self.phases.dwell_steps);
        self.phases.rest_steps = steps(self.phases.rest_steps);
        if self.numerics.ejection_dt_s.is_none() {
            self.phases.ejection_accel_steps = steps(self.phases.ejection_accel_steps);
        }
    }
}

/// A count of steps for a phase `1 / k` times as long in steps: `n / k` rounded, at least one
/// (a count of 0 stays 0: the press reads 0 as its own setting).
fn steps_over(n: usize, k: f64) -> usize {
    match n {
        0 => 0,
        n => ((n as f64 / k).round() as usize).max(1),
    }
}

/// The most granules a scene may hold (`granules.count`'s bound).
const MAX_GRANULES: usize = 1_000_000;

impl PressConfig {
    /// [`PressConfig::with_granule_count`], validated: the scene scaled to `count` granules,
    /// or an error that gives the counts this scene scales to.
    ///
    /// A scene scaled far down narrows its bore with the granules' size unchanged, so below
    /// some count the largest granule no longer passes the bore or the bed is too shallow.
    /// That count is found by bisection on validation (each count draws its own radii), and
    /// the error is [`PowderError::OutOfRange`] on `granules.count` with the allowed range
    /// `[fewest, 1000000]` and the reason the scaled scene gave. A count the scaled scene
    /// refuses for another reason (a count above the bound, a scene already invalid) returns
    /// that scene's own error.
    pub fn scaled_to(&self, count: usize) -> Result<PressConfig, PowderError> {
        let scaled = self.clone().with_granule_count(count);
        let reason = match scaled.validate() {
            Ok(()) => return Ok(scaled),
            Err(e) => e,
        };
        let valid = |n: usize| self.clone().with_granule_count(n).validate().is_ok();
        let upper = self.granules.count.clamp(1, MAX_GRANULES);
        if count >= upper || !valid(upper) {
            return Err(reason);
        }
        // What the scaled scene failed on (its own allowed range is of the unscaled fields).
        let failed = match &reason {
            PowderError::OutOfRange { field, value, .. } => format!("{field} = {value}"),
            other => other.to_string(),
        };
        // The fewest valid count, by bisection between `count` (refused) and `upper` (valid).
        let (mut refused, mut fewest) = (count, upper);
        while fewest - refused > 1 {
            let mid = refused + (fewest - refused) / 2;
            if valid(mid) {
                fewest = mid;
            } else {
                refused = mid;
            }
        }
        Err(PowderError::OutOfRange {
            field: format!(
                "granules.count (the scene scaled to it: bore, die height and feed frame by \
                 (N / {})^(1/3), the granule sizes kept)",
                self.granules.count
            )
            .into(),
            value: count as f64,
            allowed: format!(
                "[{fewest}, {MAX_GRANULES}] for this scene (at {count} granules it fails on {failed})"
            )
            .into(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::PressConfig;

    /// The default scene's automatic stiffness scale, bit for bit: 3.7147999965133594e-5, the
    /// bits of `OVERLAP_BOUND * k / (Y r)` with `k = 0.5 m (2 pi f)^2` and
    /// `m = alpha_min rho_s 4 / 3 pi r^3` evaluated in that order.
    #[test]
    fn default_stiffness_scale_is_unchanged() {
        let config = PressConfig::from_ron_file("assets/punch_press.ron").unwrap();
        assert_eq!(
            config.stiffness_scale().value().to_bits(),
            0x3f0379eb8f484476
        );
        assert_eq!(
            PressConfig::default().stiffness_scale().value().to_bits(),
            0x3f0379eb8f484476
        );
    }
}
