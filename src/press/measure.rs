//! What the press measures of its world at a step: the bed's top, the compact's height and
//! density, the punches' and the wall's forces, the overlaps (the figures of a [`PressRow`]).

use std::f64::consts::PI;

use super::build::Press;
use super::record::{Phase, PressRow};

impl Press {
    /// The bed's nominal top, m: the highest granule's top less the excluded layer (a free
    /// surface's, as a punch face's).
    pub(super) fn bed_top(&self) -> f64 {
        self.granule_tops()
            .last()
            .map_or(self.lower_y, |t| t - self.layer)
    }

    /// The granule tops `y + r`, sorted, m.
    pub(super) fn granule_tops(&self) -> Vec<f64> {
        let mut tops: Vec<f64> = self
            .powder
            .colliders()
            .iter()
            .zip(self.powder.granules())
            .map(|(&c, g)| self.world.colliders[c].translation().y as f64 + g.radius)
            .collect();
        tops.sort_by(f64::total_cmp);
        tops
    }

    /// A compact height robust to a loose granule on top: the 95th percentile of the granule
    /// tops, less the excluded layer, above the lower punch's nominal face, m (used for the elastic recovery, under load and after).
    pub(super) fn robust_height(&self) -> f64 {
        let tops = self.granule_tops();
        let k = ((tops.len() as f64 - 1.0) * 0.95).round() as usize;
        tops.get(k).map_or(0.0, |t| t - self.layer - self.lower_y)
    }

    /// The current measurements as a row (the module docs' table of what is measured).
    pub(super) fn measure(&self, phase: Phase, converged: bool) -> PressRow {
        // While filling, gravity is real and the forces physical; afterwards they are scaled.
        let s = if phase == Phase::Fill {
            1.0
        } else {
            self.scale.value()
        };
        let up = self.powder.force_on(self.parts.upper);
        let low = self.powder.force_on(self.parts.lower);
        let up_impulse = self.powder.impulse_force_on(self.parts.upper)[1] / s;
        let low_impulse = -self.powder.impulse_force_on(self.parts.lower)[1] / s;
        let mut radial = 0.0;
        let mut wall_axial = 0.0;
        for (_, h, [c, sn]) in &self.parts.staves {
            let f = self.powder.force_on(*h);
            radial += f[0] * c + f[2] * sn;
            wall_axial += -f[1];
        }
        let upper_force = up[1] / s;
        let lower_force = -low[1] / s;
        let height = match phase {
            Phase::Unloading | Phase::Ejection | Phase::Rest | Phase::Diametral
                if upper_force <= 0.0 =>
            {
                self.bed_top() - self.lower_y
            }
            _ => self.upper_y - self.lower_y,
        };
        let t = self.powder.totals();
        let in_die = self
            .powder
            .colliders()
            .iter()
            .filter(|&&c| {
                let p = self.world.colliders[c].translation();
                let rr = (p.x as f64).hypot(p.z as f64);
                // Inside the wall's and the lower punch's faces (the excluded layer out).
                rr < self.bore_radius + self.layer
                    && (p.y as f64) > self.lower_y - self.layer - 1e-9
                    && (p.y as f64) < self.wall_top
            })
            .count();
        let perimeter = 2.0
            * self.config.die.wall_segments as f64
            * self.bore_radius
            * (PI / self.config.die.wall_segments as f64).tan();
        PressRow {
            step: self.step,
            time_s: self.clock_s - self.compression_clock_s,
            phase,
            converged,
            upper_punch_mm: 1e3 * self.upper_y,
            lower_punch_mm: 1e3 * self.lower_y,
            upper_force_n: upper_force,
            lower_force_n: lower_force,
            punch_pressure_mpa: upper_force / self.bore_area * 1e-6,
            upper_force_impulse_n: up_impulse,
            lower_force_impulse_n: low_impulse,
            punch_pressure_impulse_mpa: up_impulse / self.bore_area * 1e-6,
            radial_wall_force_n: radial / s,
            radial_wall_pressure_mpa: if height > 0.0 {
                radial / s / (perimeter * height) * 1e-6
            } else {
                0.0
            },
            wall_friction_n: wall_axial / s,
            compact_height_mm: 1e3 * height,
            relative_density: if height > 0.0 {
                self.solid_volume / (self.bore_area * height)
            } else {
                0.0
            },
            mean_alpha: t.mean_alpha,
            min_alpha: t.min_alpha,
            max_alpha: t.max_alpha,
            max_overlap: self.last_overlap.0,
            mean_overlap: self.last_overlap.1,
            granules_in_die: in_die,
        }
    }

    /// Records the current row every `record_every` steps, or at once when `force`.
    pub(super) fn record(&mut self, phase: Phase, converged: bool, force: bool) {
        if force || self.step.is_multiple_of(self.config.record_every) {
            let row = self.measure(phase, converged);
            self.rows.push(row);
        }
    }

    /// Positions, radii, alpha and pressure of every granule (for VTK snapshots).
    pub fn granule_snapshot(&self) -> (Vec<[f64; 3]>, Vec<f64>, Vec<f64>, Vec<f64>) {
        let mut pos = Vec::with_capacity(self.powder.len());
        let mut rad = Vec::with_capacity(self.powder.len());
        let mut alpha = Vec::with_capacity(self.powder.len());
        let mut p = Vec::with_capacity(self.powder.len());
        for (g, &c) in self.powder.granules().zip(self.powder.colliders()) {
            let t = self.world.colliders[c].translation();
            pos.push([t.x as f64, t.y as f64, t.z as f64]);
            rad.push(g.radius);
            alpha.push(g.alpha);
            p.push(g.pressure.average);
        }
        (pos, rad, alpha, p)
    }
}
