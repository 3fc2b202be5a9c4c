//! The phase machine: [`Press::run`] and one function per phase (fill, compression by
//! stop-and-go increments or by a force ramp, dwell, unloading, ejection).

use crate::rapier::prelude::*;

use super::build::Press;
use super::config::{CompressionConfig, Loading};
use super::record::{Phase, PressOutcome, PressRow};
use crate::config::out_of_range;
use crate::curve::CompactionCurve;
use crate::error::PowderError;

/// A displacement-driven stroke aims its last increment this fraction past
/// `target_pressure_mpa` (by a secant on the held curve), so that it lands on or just past
/// the target rather than up to an increment beyond it; a landing short of the target takes
/// one more, shorter increment.
pub const TARGET_PRESSURE_AIM: f64 = 0.02;

/// The step budget of the ejection: an ejection that has not ended by then stops.
const MAX_PHASE_STEPS: usize = 200_000;

/// Steps the unloaded compact must leave the retracted upper punch unloaded before the
/// unloading ends (the compact regrows more slowly than the punch retracts).
const UNLOADED_STEPS: usize = 200;

/// The per-step callback of [`Press::run`].
type Progress<'a> = dyn FnMut(&Press, Phase) + 'a;

/// What the unloading measured.
struct Unloaded {
    /// Compact height, mm (the highest granule top).
    height_mm: f64,
    /// The robust height ([`Press::robust_height`]), m.
    robust_height_m: f64,
    /// Radial force on the die wall, N.
    residual_radial_n: f64,
}

impl Press {
    /// Runs every enabled phase; `progress(press, phase)` is called after every step (for a
    /// progress bar or snapshots; the library itself prints nothing). Returns what was
    /// measured.
    pub fn run(
        &mut self,
        mut progress: impl FnMut(&Press, Phase),
    ) -> Result<PressOutcome, PowderError> {
        let progress: &mut Progress = &mut progress;
        let fill_density = self.fill(progress)?;
        self.start_compression();
        match self.config.compression.loading {
            Loading::Force { ramp_s } => self.compress_by_force(ramp_s, progress)?,
            _ => self.compress_stop_and_go(progress)?,
        }
        if self.config.phases.dwell {
            self.dwell(progress)?;
        }
        let end_of_load = self.measure(Phase::Dwell, true);
        let loaded_robust = self.robust_height();
        let loaded_thickness = self.tablet_thickness().0;
        let bonds_under_load = self.bond_tally;
        self.rows.push(end_of_load);
        let unloaded = if self.config.phases.unloading {
            Some(self.unload(progress)?)
        } else {
            None
        };
        let ejection_force = if self.config.phases.ejection {
            Some(self.eject(progress)?)
        } else {
            None
        };
        let tablet = if self.config.phases.ejection && self.config.material.bonds() {
            Some(self.tablet(loaded_thickness, progress)?)
        } else {
            None
        };
        let mut outcome = self.outcome(
            fill_density,
            end_of_load,
            loaded_robust,
            unloaded,
            ejection_force,
        );
        if let Some(t) = tablet {
            outcome.intact_mass_fraction = Some(t.intact_mass_fraction);
            outcome.out_of_die_recovery_percent = Some(t.out_of_die_recovery_percent);
            outcome.tensile_strength_mpa = t.tensile_strength_mpa;
            let residual = self
                .rows
                .iter()
                .rev()
                .find(|r| r.phase == Phase::Unloading && r.converged)
                .map(|r| r.radial_wall_pressure_mpa);
            outcome.capping_index = match (residual, t.tensile_strength_mpa) {
                (Some(p), Some(s)) if s > 0.0 => Some(p / s),
                _ => None,
            };
            outcome.tablet = Some(t);
        }
        if self.config.material.bonds() {
            outcome.bonds_under_load = Some(bonds_under_load);
            outcome.bonds = Some(self.bond_tally);
        }
        Ok(outcome)
    }

    /// Fill and settle: real gravity, the law frozen, until the rms granule speed is below 1%
    /// of `sqrt(g r)` (the speed scale of a granule rearranging under its weight) or
    /// `settle_steps`; then the feed frame goes and the upper punch comes down to just above
    /// the bed. Returns the fill's relative density.
    fn fill(&mut self, progress: &mut Progress) -> Result<f64, PowderError> {
        self.powder.set_frozen(true);
        let r = 1e-3 * self.config.granules.mean_radius_mm;
        for k in 0..self.config.phases.settle_steps {
            self.advance()?;
            progress(self, Phase::Fill);
            if k % 50 == 49 && k > 200 && self.rms_speed() < 0.01 * (9.81 * r).sqrt() {
                break;
            }
        }
        // The wall is cut to the die's height, which must hold the bed.
        let die_top = 1e-3 * self.config.die.height_mm;
        if self.wall_top > die_top {
            let bed = self.bed_top() - self.lower_y;
            if bed + 0.25 * r > die_top {
                return Err(out_of_range(
                    "die.height_mm (the settled bed stands above the die: raise the die)",
                    self.config.die.height_mm,
                    format!("[{:.2}, inf) mm for this fill", 1e3 * (bed + 0.25 * r)),
                ));
            }
            self.remove_feed_frame();
        }
        self.upper_y = self.bed_top() + 0.25 * r;
        let fill_height = self.upper_y - self.lower_y;
        let fill_density = self.solid_volume / (self.bore_area * fill_height);
        self.record(Phase::Fill, true, true);
        Ok(fill_density)
    }

    /// The granules' rms speed, m/s.
    fn rms_speed(&self) -> f64 {
        self.powder
            .rms_speed(&self.world.bodies, &self.world.colliders)
    }

    /// From compression on: gravity scaled with the forces, the compression's time step and
    /// contact springs, the law thawed, the granules damped.
    fn start_compression(&mut self) {
        self.world.gravity = Vector::new(0.0, -self.scale.simulated_gravity(9.81) as Real, 0.0);
        let n = self.config.numerics;
        self.world.integration_parameters.dt = n.dt_s as Real;
        crate::numerics::set_contact_frequency(
            &mut self.world.integration_parameters,
            n.contact_frequency_hz,
            n.contact_damping_ratio,
        );
        self.powder.set_frozen(false);
        self.damp_granules(n.granule_damping_per_s);
        self.compression_start = self.step;
        self.compression_clock_s = self.clock_s;
    }

    /// One step under load (compression or dwell), recorded, its overlap kept.
    fn loaded_step(&mut self, phase: Phase, progress: &mut Progress) -> Result<(), PowderError> {
        self.advance()?;
        self.max_overlap = self.max_overlap.max(self.last_overlap.0);
        self.record(phase, false, false);
        progress(self, phase);
        Ok(())
    }

    /// Whether the compression has used its step budget (`compression.max_steps`).
    fn compression_over_budget(&self) -> bool {
        self.step - self.compression_start >= self.config.compression.max_steps
    }

    /// Stop-and-go compression by a kinematic punch: each increment accelerates, travels,
    /// decelerates onto its stop, holds, and records the converged point (only the held
    /// points are free of the contacts' dashpot), until a held point meets a target.
    fn compress_stop_and_go(&mut self, progress: &mut Progress) -> Result<(), PowderError> {
        let c = self.config.compression.clone();
        loop {
            let height = self.upper_y - self.lower_y;
            let (stop, ends_on_density) = self.final_stop(&c, self.next_stop(&c));
            self.approach(&c, stop, height, progress)?;
            // The hold's first step closes the last gap (at most `stop_tolerance` of the
            // height, the approach's last travel), so each stop is exact: a hold of 0 steps
            // still takes that one. An approach the budget cut short holds where the punch
            // stands: a jump onto the stop would press the rest of the increment in one step.
            let cut_short = self.upper_y - stop > c.stop_tolerance * height;
            if !cut_short {
                self.upper_y = stop;
            }
            for _ in 0..c.hold_steps.max(1) {
                self.loaded_step(Phase::Compression, progress)?;
            }
            let row = self.measure(Phase::Compression, true);
            self.rows.push(row);
            let on_target = row.punch_pressure_mpa >= c.target_pressure_mpa
                || (ends_on_density && !cut_short)
                || row.relative_density >= c.target_relative_density;
            if on_target || self.compression_over_budget() {
                self.compression_budget_spent = !on_target;
                return Ok(());
            }
        }
    }

    /// The next increment's stop, m: `increment_strain` of the height, or to the density
    /// `increment_heckel` further along `ln(1 / (1 - D))` where that is further.
    fn next_stop(&self, c: &CompressionConfig) -> f64 {
        let height = self.upper_y - self.lower_y;
        let mut next = self.upper_y - c.increment_strain * height;
        if c.increment_heckel > 0.0 {
            let d = self.solid_volume / (self.bore_area * height);
            let d_next = 1.0 - (1.0 - d) * (-c.increment_heckel).exp();
            next = next.min(self.punch_at_density(d_next));
        }
        next
    }

    /// The punch's travel onto `stop`: per step `min(v, remaining / decel_steps)`, its speed
    /// `v` at the current height growing by `v / accel_steps` a step from rest, and at least
    /// `stop_tolerance` of `height` (the height when the increment started). The geometric
    /// approach lets the bed relax on the way; a constant deceleration of the same length
    /// stops short of converged, and the held force then depends on the approach.
    fn approach(
        &mut self,
        c: &CompressionConfig,
        stop: f64,
        height: f64,
        progress: &mut Progress,
    ) -> Result<(), PowderError> {
        let dt = self.config.numerics.dt_s;
        let ramp = c.decel_steps.max(1) as f64;
        let accel = c.accel_steps.unwrap_or(c.decel_steps).max(1) as f64;
        let mut travel = 0.0f64;
        while self.upper_y - stop > c.stop_tolerance * height {
            let remaining = self.upper_y - stop;
            let now = self.upper_y - self.lower_y;
            let v = 1e-3 * c.loading.speed_mm_per_s(1e3 * now).unwrap_or(0.0) * dt;
            travel = (travel + v / accel).min(v).min(remaining / ramp);
            self.upper_y -= travel.max(c.stop_tolerance * height);
            self.loaded_step(Phase::Compression, progress)?;
            if self.compression_over_budget() {
                break;
            }
        }
        Ok(())
    }

    /// Compression by a dynamic punch pushed by a pressure ramped to the target over
    /// `ramp_s`, released onto the bed (the kinematic punch first comes down onto the highest
    /// granule top), until the ramp ends or the density target is met.
    fn compress_by_force(
        &mut self,
        ramp_s: f64,
        progress: &mut Progress,
    ) -> Result<(), PowderError> {
        let target = self.config.compression.target_pressure_mpa;
        let target_density = self.config.compression.target_relative_density;
        self.upper_y = self.bed_top();
        self.set_punches();
        let half = self.world.colliders[self.parts.upper]
            .shape()
            .as_cylinder()
            .map_or(0.0, |c| c.half_height);
        let b = &mut self.world.bodies[self.parts.upper_body];
        b.set_translation(
            Vector::new(0.0, (self.upper_y + self.layer) as Real + half, 0.0),
            true,
        );
        b.set_linvel(Vector::ZERO, true);
        self.make_upper_dynamic(target, ramp_s);
        let ramp_steps = (ramp_s / self.config.numerics.dt_s).ceil() as usize;
        for k in 0..ramp_steps {
            self.push_upper(target * ((k + 1) as f64 / ramp_steps as f64));
            self.advance()?;
            self.upper_y = self.upper_face();
            self.max_overlap = self.max_overlap.max(self.last_overlap.0);
            let row = self.measure(Phase::Compression, false);
            self.record(Phase::Compression, false, false);
            progress(self, Phase::Compression);
            if row.relative_density >= target_density {
                break;
            }
        }
        self.record(Phase::Compression, false, true);
        Ok(())
    }

    /// The dwell: `dwell_steps` with the upper punch held (a force-driven one at the target
    /// pressure).
    fn dwell(&mut self, progress: &mut Progress) -> Result<(), PowderError> {
        let by_force = !self.config.compression.loading.is_kinematic();
        for _ in 0..self.config.phases.dwell_steps {
            if by_force {
                self.push_upper(self.config.compression.target_pressure_mpa);
            }
            self.advance()?;
            if by_force {
                self.upper_y = self.upper_face();
            }
            self.max_overlap = self.max_overlap.max(self.last_overlap.0);
            self.record(Phase::Dwell, false, false);
            progress(self, Phase::Dwell);
        }
        Ok(())
    }

    /// Unloading: the upper punch retracts while it is within four granule radii of the bed,
    /// the granules damped by `unloading_damping_per_s`, until the compact has left it
    /// unloaded for [`UNLOADED_STEPS`] steps (or it has risen the die's height).
    fn unload(&mut self, progress: &mut Progress) -> Result<Unloaded, PowderError> {
        if !self.config.compression.loading.is_kinematic() {
            self.make_upper_kinematic();
        }
        self.damp_granules(self.config.numerics.unloading_damping_per_s);
        let v = 1e-3 * self.config.phases.unloading_speed_mm_per_s * self.config.numerics.dt_s;
        let r = 1e-3 * self.config.granules.mean_radius_mm;
        let clear = 4.0 * r;
        let mut since_free = 0usize;
        let start = self.upper_y;
        while since_free < UNLOADED_STEPS && self.upper_y < start + 1e-3 * self.config.die.height_mm
        {
            if self.powder.force_on(self.parts.upper)[1] <= 0.0 {
                since_free += 1;
            }
            if self.upper_y - self.bed_top() < clear {
                self.upper_y += v;
            }
            self.advance()?;
            self.record(Phase::Unloading, false, false);
            progress(self, Phase::Unloading);
        }
        let row = self.measure(Phase::Unloading, true);
        let unloaded = Unloaded {
            height_mm: row.compact_height_mm,
            robust_height_m: self.robust_height(),
            residual_radial_n: row.radial_wall_force_n,
        };
        self.rows.push(row);
        self.damp_granules(self.config.numerics.granule_damping_per_s);
        Ok(unloaded)
    }

    /// Ejection: the upper punch out of the way, the lower punch started from rest over
    /// `ejection_accel_steps` pushes the tablet out, at the ejection's own time step and
    /// damping, until the tablet's bottom is above the die. Returns the largest upward wall
    /// friction load, N: what the die wall resists with (the punch force itself also carries
    /// the contacts' dashpot at the ejection speed, which at the stiffness scale stands for
    /// forces far larger than any physical one).
    fn eject(&mut self, progress: &mut Progress) -> Result<f64, PowderError> {
        if !self.config.phases.unloading && !self.config.compression.loading.is_kinematic() {
            self.make_upper_kinematic();
        }
        self.upper_y = 1.5e-3 * self.config.die.height_mm;
        let top = 1e-3 * self.config.die.height_mm;
        let n = self.config.numerics;
        let dt = n.ejection_dt_s.unwrap_or(n.dt_s);
        self.world.integration_parameters.dt = dt as Real;
        self.damp_granules(n.ejection_damping_per_s);
        let v = 1e-3 * self.config.phases.ejection_speed_mm_per_s * dt;
        let ramp = self.config.phases.ejection_accel_steps.max(1) as f64;
        let mut max_force = 0.0f64;
        let mut steps = 0usize;
        loop {
            // Done when the tablet is out; a punch face past the die top with granules still
            // below it has lost them (counted in `granules_in_die`).
            // The punch's face stands the excluded layer below `lower_y`.
            let face = self.lower_y - self.layer;
            if self.lowest_granule_bottom() > top || face > top || steps > MAX_PHASE_STEPS {
                break;
            }
            steps += 1;
            self.lower_y += v * (steps as f64 / ramp).min(1.0);
            self.advance()?;
            let row = self.measure(Phase::Ejection, false);
            max_force = max_force.max(-row.wall_friction_n);
            self.record(Phase::Ejection, false, false);
            progress(self, Phase::Ejection);
        }
        let row = self.measure(Phase::Ejection, true);
        self.rows.push(row);
        Ok(max_force)
    }

    /// The bottom of the lowest granule, m.
    fn lowest_granule_bottom(&self) -> f64 {
        self.powder
            .colliders()
            .iter()
            .zip(self.powder.granules())
            .map(|(&c, g)| self.world.colliders[c].translation().y as f64 - g.radius)
            .fold(f64::INFINITY, f64::min)
    }

    /// What the run measured, from its rows and the phases' results.
    fn outcome(
        &self,
        fill_density: f64,
        end_of_load: PressRow,
        loaded_robust: f64,
        unloaded: Option<Unloaded>,
        ejection_force: Option<f64>,
    ) -> PressOutcome {
        let under_load = |r: &&PressRow| r.phase == Phase::Compression || r.phase == Phase::Dwell;
        // The largest pressure of the converged points (the punch at rest): while it moves,
        // the contacts' dashpot adds a speed-dependent force.
        let (max_row_p, max_row) = self
            .rows
            .iter()
            .filter(|r| r.converged && under_load(r))
            .map(|r| (r.punch_pressure_mpa, *r))
            .fold((f64::NEG_INFINITY, end_of_load), |a, b| {
                if b.0 > a.0 { b } else { a }
            });
        let axial = max_row.punch_pressure_mpa;
        PressOutcome {
            fill_relative_density: fill_density,
            max_relative_density: self
                .rows
                .iter()
                .filter(under_load)
                .map(|r| r.relative_density)
                .fold(0.0, f64::max),
            max_punch_pressure_mpa: max_row_p,
            final_relative_density: end_of_load.relative_density,
            min_compact_height_mm: end_of_load.compact_height_mm,
            unloaded_compact_height_mm: unloaded.as_ref().map(|u| u.height_mm),
            elastic_recovery_percent: unloaded
                .as_ref()
                .map(|u| 100.0 * (u.robust_height_m - loaded_robust) / loaded_robust),
            ejection_force_n: ejection_force,
            residual_radial_wall_force_n: unloaded.as_ref().map(|u| u.residual_radial_n),
            stress_ratio_at_max: if axial > 0.0 {
                max_row.radial_wall_pressure_mpa / axial
            } else {
                0.0
            },
            max_overlap: self.max_overlap,
            mean_overlap_at_max: max_row.mean_overlap,
            granules: (self.granule_count, self.powder.len()),
            steps: self.step,
            stiffness_scale: self.scale.value(),
            compression_budget_spent: self.compression_budget_spent,
            intact_mass_fraction: None,
            tensile_strength_mpa: None,
            out_of_die_recovery_percent: None,
            capping_index: None,
            tablet: None,
            bonds_under_load: None,
            bonds: None,
        }
    }

    /// The upper punch face height at which the compact has relative density `d`, m.
    fn punch_at_density(&self, d: f64) -> f64 {
        self.lower_y + self.solid_volume / (self.bore_area * d)
    }

    /// The upper punch's next stop, `stop` shortened so that the stroke ends on its target
    /// rather than up to an increment past it: never below the height at which the compact
    /// reaches `target_relative_density` (geometric, exact), and never past the density at
    /// which a line `ln P` against `D` from the latest held point reaches
    /// [`TARGET_PRESSURE_AIM`] past `target_pressure_mpa` (the form the held curve follows,
    /// the one the convergence test fits), the steeper of the secants to the two held points
    /// before it (a secant step, so an undershoot is corrected by the next increment).
    /// Also returns whether the stop is the density target's, so the stroke ends there (the
    /// density read back from the bodies' positions can differ from the target in the last
    /// bits).
    fn final_stop(&self, c: &CompressionConfig, stop: f64) -> (f64, bool) {
        let densest = self.punch_at_density(c.target_relative_density);
        let mut stop = stop;
        let curve = CompactionCurve::from_rows(&self.rows);
        let mut held = curve.points().iter().rev();
        if let Some(b) = held.next() {
            let (p_b, d_b) = (b.pressure_mpa, b.relative_density);
            // The steeper of the secants from the two held points before the latest: a small
            // bed's single points scatter, and a flat secant through two close ones can aim
            // a whole increment past the target. A steep one at worst lands short, which the
            // next increment corrects.
            let slope = held
                .take(2)
                .filter(|a| a.pressure_mpa > 0.0 && p_b > a.pressure_mpa)
                .filter(|a| d_b > a.relative_density)
                .map(|a| (p_b / a.pressure_mpa).ln() / (d_b - a.relative_density))
                .reduce(f64::max);
            let aim = (1.0 + TARGET_PRESSURE_AIM) * c.target_pressure_mpa;
            if let Some(slope) = slope.filter(|_| p_b < c.target_pressure_mpa) {
                let d = d_b + (aim / p_b).ln() / slope;
                if d.is_finite() && d > d_b {
                    stop = stop.max(self.punch_at_density(d));
                }
            }
        }
        if stop <= densest {
            (densest, true)
        } else {
            (stop, false)
        }
    }
}
