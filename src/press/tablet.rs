//! The tablet after ejection: its rest on the lower punch, its size out of the die, and its
//! diametral compression (Brazilian) test. These phases run when the material bonds
//! ([`Material::bond_strength_pa`](crate::Material::bond_strength_pa)); an unbonded compact
//! has no strength to test.
//!
//! | quantity | formula |
//! |---|---|
//! | tablet thickness `t` | the 95th percentile of the granule tops less the 5th of their bottoms, less twice the excluded layer (the ejected tablet leaves the punch: it is measured on itself) |
//! | tablet diameter `d` | twice the 95th percentile of the granules' outer radial reach `sqrt(x^2 + z^2) + r`, less twice the excluded layer |
//! | out-of-die relative density | the granules' solid volume over `pi d^2 t / 4` |
//! | out-of-die recovery | `100 (t - t_load) / t_load`, `t_load` the thickness measured so at the end of the load; the diameter's against the bore |
//! | intact mass fraction | the largest bonded cluster's share of the granules' mass |
//! | diametral test | two flat platens, normal to `x`, close on the tablet at `diametral_speed_mm_per_s` each (from rest over [`DIAMETRAL_ACCEL_S`]); the load `F` is the mean of their `x` loads over the last [`DIAMETRAL_MEAN_S`] |
//! | tensile strength | `sigma_t = 2 F_max / (pi d t)`, `F_max` the peak load, the test ending once `F` has fallen `diametral_break_drop` (0.2) below it after passing the seating load `DIAMETRAL_SEATING_MPA pi d t / 2`: the first crack's peak |
//!
//! A lab test runs until the load falls to half its peak. A tablet a few granules thick,
//! as the default scene's (1.6 mm of 0.6 mm granules), rarely gets there: after the first
//! crack's drop the platens crush its edges and the load climbs again past the first peak
//! (docs/tablet.md has the curves). The first crack's peak is the tensile failure, so the test
//! ends on a drop of a fifth; `diametral_break_drop` 0.5 asks for the lab's.
//! | capping index | the residual radial die-wall pressure over `sigma_t`: above 1 the tablet is at risk of capping |

use serde::{Deserialize, Serialize};

use crate::rapier::prelude::*;

use super::build::Press;
use crate::error::PowderError;

/// The diametral test stops after the platens have closed this fraction of the diameter,
/// broken or not.
pub const DIAMETRAL_MAX_STRAIN: f64 = 0.1;

/// The diametral platens' speed ramps from rest over this time, s (200 steps at the default
/// 5e-5 s): a platen started at full speed strikes the tablet's outer granules, whose inertia
/// (magnified by the stiffness scale) would read as a peak load.
pub const DIAMETRAL_ACCEL_S: f64 = 0.01;

/// The diametral load is the mean platen load over this time, s (20 steps at 5e-5 s).
pub const DIAMETRAL_MEAN_S: f64 = 1e-3;

/// A diametral test's load must pass the force of this tensile stress, MPa, before a fall to
/// half its peak counts as the break: below it the platens are still seating on the
/// tablet's outer granules.
pub const DIAMETRAL_SEATING_MPA: f64 = 0.05;

/// One step of the diametral test.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DiametralRow {
    /// Each platen's travel from its first contact position, mm.
    pub platen_travel_mm: f64,
    /// The mean of the two platens' loads, physical N.
    pub force_n: f64,
    /// Bonds standing.
    pub bonds: usize,
}

/// What the tablet phases measured.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TabletOutcome {
    /// Largest bonded cluster's share of the granules' mass after the rest.
    pub intact_mass_fraction: f64,
    /// Tablet thickness out of the die, mm.
    pub thickness_mm: f64,
    /// Tablet diameter out of the die, mm.
    pub diameter_mm: f64,
    /// The tablet's relative density out of the die, the granules' solid volume over the
    /// cylinder `pi d^2 t / 4`.
    pub relative_density: f64,
    /// Axial out-of-die recovery, % of the thickness at the end of the load (both measured
    /// on the granules, the 95th percentile of their tops less the 5th of their bottoms).
    pub out_of_die_recovery_percent: f64,
    /// Radial out-of-die recovery, % of the bore diameter.
    pub out_of_die_diameter_recovery_percent: f64,
    /// Peak diametral force, N (`None` without the test).
    pub diametral_peak_force_n: Option<f64>,
    /// Diametral tensile strength `2 F / (pi d t)`, MPa.
    pub tensile_strength_mpa: Option<f64>,
    /// Whether the load fell `diametral_break_drop` below its peak before
    /// [`DIAMETRAL_MAX_STRAIN`].
    pub broke: Option<bool>,
}

/// The `q` quantile of `values` (sorted in place), 0 when empty.
fn quantile(values: &mut [f64], q: f64) -> f64 {
    values.sort_by(f64::total_cmp);
    let k = ((values.len() as f64 - 1.0) * q).round() as usize;
    values.get(k).copied().unwrap_or(0.0)
}

impl Press {
    /// The compact's nominal thickness and mid-height, m: the 95th percentile of the granule
    /// tops less the 5th of their bottoms, less twice the excluded layer.
    pub(super) fn tablet_thickness(&self) -> (f64, f64) {
        let (mut tops, mut bottoms): (Vec<f64>, Vec<f64>) = self
            .powder
            .colliders()
            .iter()
            .zip(self.powder.granules())
            .map(|(&c, g)| {
                let y = self.world.colliders[c].translation().y as f64;
                (y + g.radius, y - g.radius)
            })
            .unzip();
        let (top, bottom) = (quantile(&mut tops, 0.95), quantile(&mut bottoms, 0.05));
        (top - bottom - 2.0 * self.layer, 0.5 * (top + bottom))
    }

    /// The tablet's nominal diameter, m, and the x-z centre of its granules.
    fn tablet_diameter(&self) -> (f64, [f64; 2]) {
        let pos: Vec<([f64; 3], f64)> = self
            .powder
            .colliders()
            .iter()
            .zip(self.powder.granules())
            .map(|(&c, g)| {
                let t = self.world.colliders[c].translation();
                ([t.x as f64, t.y as f64, t.z as f64], g.radius)
            })
            .collect();
        let n = pos.len().max(1) as f64;
        let cx = pos.iter().map(|p| p.0[0]).sum::<f64>() / n;
        let cz = pos.iter().map(|p| p.0[2]).sum::<f64>() / n;
        let mut reach: Vec<f64> = pos
            .iter()
            .map(|(p, r)| ((p[0] - cx).powi(2) + (p[2] - cz).powi(2)).sqrt() + r)
            .collect();
        (2.0 * (quantile(&mut reach, 0.95) - self.layer), [cx, cz])
    }

    /// The tablet phases: rest on the lower punch, out-of-die size, intact fraction, and the
    /// diametral test when `phases.diametral` is on. `loaded` is the thickness at the end of
    /// the load ([`Press::tablet_thickness`]), m.
    pub(super) fn tablet(
        &mut self,
        loaded: f64,
        progress: &mut dyn FnMut(&Press, super::Phase),
    ) -> Result<TabletOutcome, PowderError> {
        let n = self.config.numerics;
        self.world.integration_parameters.dt = n.dt_s as Real;
        self.damp_granules(n.granule_damping_per_s);
        for _ in 0..self.config.phases.rest_steps {
            self.advance()?;
            self.record(super::Phase::Rest, false, false);
            progress(self, super::Phase::Rest);
        }
        let row = self.measure(super::Phase::Rest, true);
        self.rows.push(row);
        let (thickness, mid) = self.tablet_thickness();
        let (diameter, centre) = self.tablet_diameter();
        let bore = 1e-3 * self.config.die.bore_diameter_mm;
        let (_, intact) = self.powder.largest_bonded_cluster();
        let mut outcome = TabletOutcome {
            intact_mass_fraction: intact,
            thickness_mm: 1e3 * thickness,
            diameter_mm: 1e3 * diameter,
            relative_density: self.solid_volume
                / (0.25 * std::f64::consts::PI * diameter * diameter * thickness),
            out_of_die_recovery_percent: 100.0 * (thickness - loaded) / loaded,
            out_of_die_diameter_recovery_percent: 100.0 * (diameter - bore) / bore,
            diametral_peak_force_n: None,
            tensile_strength_mpa: None,
            broke: None,
        };
        if self.config.phases.diametral {
            let (peak, broke) =
                self.diametral(diameter, thickness, [centre[0], mid, centre[1]], progress)?;
            outcome.diametral_peak_force_n = Some(peak);
            outcome.broke = Some(broke);
            outcome.tensile_strength_mpa =
                Some(1e-6 * 2.0 * peak / (std::f64::consts::PI * diameter * thickness));
        }
        Ok(outcome)
    }

    /// The diametral test: returns the peak force, N, and whether the tablet broke.
    fn diametral(
        &mut self,
        diameter: f64,
        thickness: f64,
        centre: [f64; 3],
        progress: &mut dyn FnMut(&Press, super::Phase),
    ) -> Result<(f64, bool), PowderError> {
        let r = 1e-3 * self.config.granules.mean_radius_mm;
        let half_x = 2.0 * r;
        let half_y = 0.5 * thickness + 2.0 * r;
        let half_z = 0.5 * diameter + 4.0 * r;
        let y = centre[1];
        // The platens' faces start at the tablet's outermost granule surface.
        let outer = self.outer_reach(centre[0]);
        let mu = self.config.friction.granule_wall as Real;
        let mut platens = Vec::new();
        for side in [-1.0, 1.0] {
            let x = centre[0] + side * (outer + half_x);
            let (body, collider) = self.world.insert(
                RigidBodyBuilder::kinematic_position_based().translation(Vector::new(
                    x as Real,
                    y as Real,
                    centre[2] as Real,
                )),
                ColliderBuilder::cuboid(half_x as Real, half_y as Real, half_z as Real)
                    .friction(mu)
                    .friction_combine_rule(CoefficientCombineRule::Min),
            );
            platens.push((body, collider, side, x));
        }
        let v = 1e-3 * self.config.phases.diametral_speed_mm_per_s * self.config.numerics.dt_s;
        let drop = self.config.phases.diametral_break_drop;
        let dt = self.config.numerics.dt_s;
        let ramp = (DIAMETRAL_ACCEL_S / dt).round().max(1.0);
        let window = ((DIAMETRAL_MEAN_S / dt).round() as usize).max(1);
        let seating =
            DIAMETRAL_SEATING_MPA * 1e6 * std::f64::consts::PI * diameter * thickness / 2.0;
        let max_travel = 0.5 * DIAMETRAL_MAX_STRAIN * diameter;
        let (mut travel, mut peak) = (0.0f64, 0.0f64);
        let mut broke = false;
        let mut steps = 0usize;
        while travel < max_travel {
            steps += 1;
            travel += v * (steps as f64 / ramp).min(1.0);
            for &(body, _, side, x) in &platens {
                self.world.bodies[body].set_next_kinematic_translation(Vector::new(
                    (x - side * travel) as Real,
                    y as Real,
                    centre[2] as Real,
                ));
            }
            self.advance()?;
            let force = platens
                .iter()
                .map(|&(_, c, side, _)| side * self.powder.force_on(c)[0])
                .sum::<f64>();
            let force = self.scale.physical_force(force) / 2.0;
            self.diametral_rows.push(super::DiametralRow {
                platen_travel_mm: 1e3 * travel,
                force_n: force,
                bonds: self.powder.bonds().count(),
            });
            progress(self, super::Phase::Diametral);
            // The load over the last steps: a single step's reading rattles as granules
            // under the platens settle.
            let recent = &self.diametral_rows[self.diametral_rows.len().saturating_sub(window)..];
            let mean = recent.iter().map(|r| r.force_n).sum::<f64>() / recent.len() as f64;
            peak = peak.max(mean);
            if peak > seating && mean < (1.0 - drop) * peak {
                broke = true;
                break;
            }
        }
        Ok((peak, broke))
    }

    /// The largest reach of a granule surface from `x = centre` along x, m.
    fn outer_reach(&self, centre: f64) -> f64 {
        self.powder
            .colliders()
            .iter()
            .zip(self.powder.granules())
            .map(|(&c, g)| {
                (self.world.colliders[c].translation().x as f64 - centre).abs() + g.radius
            })
            .fold(0.0, f64::max)
    }
}
