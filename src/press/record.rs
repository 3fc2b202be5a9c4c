//! What the press records: the [`Phase`], one [`PressRow`] of measurements per recorded step,
//! and the [`PressOutcome`] of a finished run.

use serde::{Deserialize, Serialize};

/// The phase a row was recorded in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Phase {
    /// Fill and settle.
    Fill,
    /// Compression.
    Compression,
    /// Dwell.
    Dwell,
    /// Unloading.
    Unloading,
    /// Ejection.
    Ejection,
    /// The ejected tablet at rest on the lower punch (a bonded material only).
    Rest,
    /// The diametral compression test (a bonded material only).
    Diametral,
}

/// One row of `compaction.csv`. Forces are physical (N), pressures MPa, lengths mm.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PressRow {
    /// Step number since the start.
    pub step: usize,
    /// Simulated time since the start of compression, s, each step at its phase's time step
    /// (the fill's rows count from the start of the fill).
    pub time_s: f64,
    /// Phase.
    pub phase: Phase,
    /// True for rows recorded with the punch at rest after a hold (converged points); false
    /// for rows recorded while the punch moves.
    pub converged: bool,
    /// Upper punch face height above the lower punch's initial face, mm.
    pub upper_punch_mm: f64,
    /// Lower punch face height, mm.
    pub lower_punch_mm: f64,
    /// Force the granules exert on the upper punch (downward reaction, positive), N, read as
    /// the law reads a contact (the springs by default,
    /// [`PowderPipeline::force_on`](crate::PowderPipeline::force_on)).
    pub upper_force_n: f64,
    /// Force the granules exert on the lower punch (positive pushing it down), N, read alike.
    pub lower_force_n: f64,
    /// Upper punch pressure, MPa, from `upper_force_n`.
    pub punch_pressure_mpa: f64,
    /// The upper punch's force from the solver's impulses (spring and dashpot,
    /// [`PowderPipeline::impulse_force_on`](crate::PowderPipeline::impulse_force_on)), N:
    /// `upper_force_n` at rest, more while the punch moves.
    pub upper_force_impulse_n: f64,
    /// The lower punch's force from the solver's impulses, N.
    pub lower_force_impulse_n: f64,
    /// Upper punch pressure from `upper_force_impulse_n`, MPa.
    pub punch_pressure_impulse_mpa: f64,
    /// Radial force on the die wall, N.
    pub radial_wall_force_n: f64,
    /// Radial die-wall pressure, MPa.
    pub radial_wall_pressure_mpa: f64,
    /// Axial friction load on the die wall (positive downward, upper - lower), N.
    pub wall_friction_n: f64,
    /// Compact height, mm.
    pub compact_height_mm: f64,
    /// Compact relative density (solid volume over the volume between the punches).
    pub relative_density: f64,
    /// Mass-weighted mean alpha.
    pub mean_alpha: f64,
    /// Smallest alpha.
    pub min_alpha: f64,
    /// Largest alpha.
    pub max_alpha: f64,
    /// Largest overlap relative to radius.
    pub max_overlap: f64,
    /// Mean overlap relative to radius.
    pub mean_overlap: f64,
    /// Granules inside the die.
    pub granules_in_die: usize,
}

impl PressRow {
    /// True for a held point of the compression: recorded with the punch at rest after a
    /// hold, the contacts' dashpots idle ([`crate::curve::CompactionCurve`] holds these, and
    /// says how far they are from a slow loading).
    pub fn is_held(&self) -> bool {
        self.phase == Phase::Compression && self.converged
    }
}

/// What a finished run measured.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PressOutcome {
    /// Relative density after settling.
    pub fill_relative_density: f64,
    /// Largest relative density in the die (under load).
    pub max_relative_density: f64,
    /// Largest upper punch pressure of the converged points (punch at rest), MPa.
    pub max_punch_pressure_mpa: f64,
    /// Relative density at the end of the dwell (or compression).
    pub final_relative_density: f64,
    /// Compact height at the end of the dwell, mm.
    pub min_compact_height_mm: f64,
    /// Compact height after unloading, mm.
    pub unloaded_compact_height_mm: Option<f64>,
    /// In-die elastic recovery, % of the height under load, both measured at the 95th
    /// percentile of the granule tops (robust to a loose granule on top), the unloaded one
    /// once the compact has stopped pushing the retracted punch for 200 steps (the compact
    /// regrows more slowly than the punch retracts, so the punch loses it early).
    pub elastic_recovery_percent: Option<f64>,
    /// Largest ejection force, N: the die wall's friction load while the tablet is pushed out
    /// (the punch force minus the contacts' dashpot and the tablet's inertia). It is the
    /// wall's friction on what stress the tablet keeps against it
    /// (`residual_radial_wall_force_n`) and on what the punch's acceleration and the
    /// ejection's damping add (`phases.ejection_accel_steps`,
    /// `numerics.ejection_damping_per_s`).
    pub ejection_force_n: Option<f64>,
    /// Radial force the unloaded tablet still exerts on the die wall, N (the end of
    /// unloading, when the upper punch has left it): the stress the wall's friction can act
    /// on during the ejection.
    pub residual_radial_wall_force_n: Option<f64>,
    /// Radial-to-axial die-wall stress ratio at the largest pressure.
    pub stress_ratio_at_max: f64,
    /// Largest overlap relative to radius during compression and dwell.
    pub max_overlap: f64,
    /// Mean overlap at the largest pressure.
    pub mean_overlap_at_max: f64,
    /// Granules at the start and at the end.
    pub granules: (usize, usize),
    /// Total steps.
    pub steps: usize,
    /// The stiffness scale used.
    pub stiffness_scale: f64,
    /// True when the stop-and-go compression spent its step budget
    /// (`compression.max_steps`) before a held point met a target: the record ends short of
    /// `target_pressure_mpa` and `target_relative_density`, on a point held where the punch
    /// stood.
    pub compression_budget_spent: bool,
    /// Largest bonded cluster's share of the granules' mass once the ejected tablet has
    /// rested (`None` unless the material bonds): 1 is a tablet in one piece.
    pub intact_mass_fraction: Option<f64>,
    /// Diametral tensile strength `2 F / (pi d t)` of the ejected tablet, MPa (`None`
    /// unless the material bonds and `phases.diametral` is on).
    pub tensile_strength_mpa: Option<f64>,
    /// Axial out-of-die recovery, % of the robust height at the end of the load (`None`
    /// unless the material bonds).
    pub out_of_die_recovery_percent: Option<f64>,
    /// The residual radial die-wall pressure over the tensile strength (`None` without
    /// both): above 1 the tablet is at risk of capping.
    pub capping_index: Option<f64>,
    /// Everything the tablet phases measured (`None` unless the material bonds).
    pub tablet: Option<super::TabletOutcome>,
    /// Bonds formed, set and broken over the fill, compression and dwell, and standing at
    /// the end of the dwell (`None` unless the material bonds).
    pub bonds_under_load: Option<crate::BondCounts>,
    /// The same over the whole run, standing at its end.
    pub bonds: Option<crate::BondCounts>,
}
