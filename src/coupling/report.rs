//! What the plugin reports: per step, per granule, for the whole set.

use std::time::Duration;

use super::MaterialId;
use super::bonds::BondCounts;
use crate::law::PressureVector;
use crate::rapier::geometry::ColliderHandle;

/// A warning about the run's numerical quality.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OverlapWarning {
    /// The largest contact overlap relative to the granule radius this step.
    pub max_overlap: f64,
    /// The bound it exceeded ([`CouplingConfig::max_overlap_warning`](super::CouplingConfig::max_overlap_warning)).
    pub bound: f64,
}

/// What one [`PowderPipeline::update`](super::PowderPipeline::update) did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct StepReport {
    /// Granules updated.
    pub granules: usize,
    /// Granules dropped because their collider left the Rapier world.
    pub dropped: usize,
    /// Colliders resized this step.
    pub resized: usize,
    /// Largest overlap of a granule contact relative to the (smaller) granule radius.
    pub max_overlap: f64,
    /// Mean overlap of the granule contacts relative to radius.
    pub mean_overlap: f64,
    /// Set when `max_overlap` exceeds the configured bound: the compact's geometry is then
    /// dominated by contact softness (raise the contact frequency or lower `stiffness_scale`).
    pub overlap_warning: Option<OverlapWarning>,
    /// Bonds standing, formed and broken ([`crate::coupling::bonds`]); all zero when no
    /// material bonds.
    pub bonds: BondCounts,
}

/// Where the last successful [`PowderPipeline::update`](super::PowderPipeline::update) spent
/// its time ([`PowderPipeline::last_timings`](super::PowderPipeline::last_timings)), wall
/// clock: the plugin's cost per phase, to set against Rapier's step.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct UpdateTimings {
    /// Step 1: granule centres and reaches, and the stiffness scale when it is derived.
    pub refresh: Duration,
    /// Step 2: the contact forces read into per-granule sums.
    pub gather: Duration,
    /// Step 3: the coupled law on every granule.
    pub law: Duration,
    /// Steps 4 and 5: commit, dropping removed granules, rescaling the colliders.
    pub rescale: Duration,
}

impl UpdateTimings {
    /// The whole update.
    pub fn total(&self) -> Duration {
        self.refresh + self.gather + self.law + self.rescale
    }
}

/// Whole-set figures ([`PowderPipeline::totals`](super::PowderPipeline::totals)).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Totals {
    /// Number of granules.
    pub granules: usize,
    /// Total mass, kg.
    pub mass: f64,
    /// Total solid volume `sum m / rho_s`, m^3 (constant in time).
    pub solid_volume: f64,
    /// Mass-weighted mean alpha.
    pub mean_alpha: f64,
    /// Smallest alpha.
    pub min_alpha: f64,
    /// Largest alpha.
    pub max_alpha: f64,
}

/// One granule's figures ([`PowderPipeline::granule`](super::PowderPipeline::granule)).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GranuleInfo {
    /// Its collider.
    pub collider: ColliderHandle,
    /// Its material.
    pub material: MaterialId,
    /// Relative density.
    pub alpha: f64,
    /// Target alpha.
    pub alpha_target: f64,
    /// Pressure vector (dimensionless).
    pub pressure: PressureVector,
    /// The instantaneous pressure the law was last fed (dimensionless).
    pub p_this: f64,
    /// Radius at registration, m (equal-volume sphere radius for non-ball shapes).
    pub initial_radius: f64,
    /// Current effective radius of the collider, m.
    pub radius: f64,
    /// Sum of the normal contact forces gathered last update, N (simulated, not divided by
    /// the stiffness scale).
    pub contact_force: f64,
    /// Mass, kg (fixed at registration).
    pub mass: f64,
}
