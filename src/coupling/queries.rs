//! The plugin's read-only queries: per granule, per boundary collider, for the whole set, and
//! the stiffness scale between simulated and physical forces.

use super::bonds::{BondInfo, largest_cluster};
use super::{GranuleInfo, MaterialId, PowderPipeline, StepReport, Totals, UpdateTimings};
use crate::coupling::contact_forces::BoundaryForce;
use crate::law::GranuleState;
use crate::rapier::dynamics::RigidBodySet;
use crate::rapier::geometry::{ColliderHandle, ColliderSet};
use crate::stiffness::StiffnessScale;

impl PowderPipeline {
    /// Number of granules.
    pub fn len(&self) -> usize {
        self.table.handles.len()
    }

    /// Whether there are no granules.
    pub fn is_empty(&self) -> bool {
        self.table.handles.is_empty()
    }

    /// Granules dropped since the start because their collider was removed.
    pub fn dropped_total(&self) -> usize {
        self.dropped_total
    }

    /// The report of the last update.
    pub fn last_report(&self) -> &StepReport {
        &self.last
    }

    /// Where the last successful update spent its time, per phase.
    pub fn last_timings(&self) -> &UpdateTimings {
        &self.timings
    }

    /// The standing bonds as the last update read them (none unless a material bonds).
    pub fn bonds(&self) -> impl Iterator<Item = BondInfo> + '_ {
        self.bonds.infos(self.config.stiffness_scale)
    }

    /// How many bonds the collider's granule has lost (broken or removed) since the start.
    pub fn broken_bonds_of(&self, collider: ColliderHandle) -> u32 {
        self.bonds.breaks_of(collider)
    }

    /// The largest set of granules joined by standing bonds: its granules' indices and its
    /// share of the granules' mass (one granule alone is a set; 0 without granules). A tablet
    /// that holds together is one set of share near 1.
    pub fn largest_bonded_cluster(&self) -> (Vec<usize>, f64) {
        largest_cluster(self.bonds.granule_pairs(&self.index), &self.table.mass)
    }

    /// The granule index of a collider, if it is a granule.
    pub fn index_of(&self, collider: ColliderHandle) -> Option<usize> {
        self.index.get(collider)
    }

    /// The granules' rms speed, m/s (of their bodies' linear velocities): how far a bed is
    /// from rest, the settling criterion of a fill. 0 without granules.
    pub fn rms_speed(&self, bodies: &RigidBodySet, colliders: &ColliderSet) -> f64 {
        let sum: f64 = self
            .table
            .handles
            .iter()
            .filter_map(|&c| colliders.get(c)?.parent())
            .map(|b| bodies[b].linvel().length_squared() as f64)
            .sum();
        (sum / self.table.handles.len().max(1) as f64).sqrt()
    }

    /// The granule colliders, in registration order (the order of every per-granule query).
    pub fn colliders(&self) -> &[ColliderHandle] {
        &self.table.handles
    }

    /// One granule's figures, by index.
    pub fn granule(&self, i: usize) -> Option<GranuleInfo> {
        let state = self.table.state.get(i)?;
        Some(GranuleInfo {
            collider: self.table.handles[i],
            material: MaterialId(self.table.material_of[i] as usize),
            alpha: state.alpha(),
            alpha_target: state.alpha_target(),
            pressure: state.pressure(),
            p_this: self.table.p_this[i],
            initial_radius: self.table.r0[i],
            radius: self.table.radius[i],
            contact_force: self.table.sums[i].force,
            mass: self.table.mass[i],
        })
    }

    /// Every granule's figures, in registration order.
    pub fn granules(&self) -> impl Iterator<Item = GranuleInfo> + '_ {
        (0..self.len()).filter_map(|i| self.granule(i))
    }

    /// The laws' states, in registration order.
    pub fn states(&self) -> &[GranuleState] {
        &self.table.state
    }

    /// The forces the granules exerted on non-granule colliders at the last update (walls,
    /// punches), sorted by handle.
    pub fn boundary_forces(&self) -> &[BoundaryForce] {
        &self.boundary
    }

    /// The force the granules exerted on one non-granule collider at the last update, N
    /// (simulated: [`physical_force_on`](Self::physical_force_on) divides it by `s`), its
    /// normal part read as the law reads the granules' contacts ([`BoundaryForce::force`]):
    /// by default the springs, so that a punch reads the load the granules under it compact
    /// by, without the dashpot's share of a moving contact.
    pub fn force_on(&self, collider: ColliderHandle) -> [f64; 3] {
        self.boundary_force(collider).map_or([0.0; 3], |b| b.force)
    }

    /// The same force with its normal part the solver's impulse over the step
    /// ([`BoundaryForce::impulse_force`]: spring and dashpot), N, simulated. It equals
    /// [`force_on`](Self::force_on) at rest; the difference on a moving collider is the
    /// contacts' dashpot share.
    pub fn impulse_force_on(&self, collider: ColliderHandle) -> [f64; 3] {
        self.boundary_force(collider)
            .map_or([0.0; 3], |b| b.impulse_force)
    }

    /// The last update's reading of one non-granule collider, if a granule touched it.
    fn boundary_force(&self, collider: ColliderHandle) -> Option<&BoundaryForce> {
        self.boundary.iter().find(|b| b.collider == collider)
    }

    /// The physical force the granules exerted on one non-granule collider at the last
    /// update, N: [`force_on`](Self::force_on) over the stiffness scale `s` (zero before the
    /// first update, which reads no force).
    pub fn physical_force_on(&self, collider: ColliderHandle) -> [f64; 3] {
        match self.stiffness_scale() {
            Some(s) => self.force_on(collider).map(|f| s.physical_force(f)),
            None => [0.0; 3],
        }
    }

    /// The stiffness scale `s` in use: [`CouplingConfig::stiffness_scale`](super::CouplingConfig::stiffness_scale),
    /// or with the automatic scale the one the last update (or
    /// [`resolve_stiffness_scale`](Self::resolve_stiffness_scale)) derived; `None` before.
    /// Its conversions scale forces and gravity in and read forces out.
    pub fn stiffness_scale(&self) -> Option<StiffnessScale> {
        StiffnessScale::new(self.config.stiffness_scale).ok()
    }

    /// Whole-set figures.
    pub fn totals(&self) -> Totals {
        let mut t = Totals {
            granules: self.len(),
            mass: 0.0,
            solid_volume: 0.0,
            mean_alpha: 0.0,
            min_alpha: f64::INFINITY,
            max_alpha: f64::NEG_INFINITY,
        };
        let mut weighted = 0.0;
        for i in 0..self.len() {
            let m = self.table.mass[i];
            let rho = self.materials[self.table.material_of[i] as usize]
                .material
                .solid_density;
            let a = self.table.state[i].alpha();
            t.mass += m;
            t.solid_volume += m / rho;
            weighted += m * a;
            t.min_alpha = t.min_alpha.min(a);
            t.max_alpha = t.max_alpha.max(a);
        }
        t.mean_alpha = if t.mass > 0.0 { weighted / t.mass } else { 0.0 };
        if t.granules == 0 {
            t.min_alpha = 0.0;
            t.max_alpha = 0.0;
        }
        t
    }
}
