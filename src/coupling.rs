//! The plugin: granule colliders of a Rapier world that compact under contact load.
//!
//! # Data flow of one step
//!
//! ```text
//! PhysicsPipeline::step ──> PowderPipeline::update
//!                            1. drop granules whose collider was removed
//!                            2. gather: narrow-phase solver contacts -> F_i, K_i per granule
//!                            3. law: p_this = F_i / (4 pi r_i^2 s Y_i), coupled update (rayon)
//!                            4. rescale: r_i = r0_i (alpha_min / alpha_i)^beta, mass fixed
//! ```
//!
//! The pressure is read *after* the step because only then do the contacts hold the impulses
//! the solver actually applied over that step (`ContactData::impulse`, summed over substeps).
//! `PhysicsHooks` run before the solve, when those impulses do not exist yet, and a hook also
//! switches contact recycling off for its colliders; so this plugin uses none. The new radii
//! take effect in the next step, as a user's own `shape_mut` edit would.
//!
//! # The coupled update (return mapping)
//!
//! Feeding the law the pressure measured before a granule shrinks overshoots: the shrink
//! relieves far more load than the contacts' elastic give, and a held punch loses its force.
//! Instead each granule solves for the alpha increment `da` that is consistent with the force
//! its contacts carry *after* the shrink:
//!
//! | quantity | formula |
//! |---|---|
//! | radius after `da` | `r(da) = r0 (alpha_min / alpha')^beta`, `alpha'` the relaxed alpha for the target `alpha_target + da` |
//! | force after `da` | `F(da) = max(0, F - K (r_c - r(da)))`, `r_c` the collider's radius in the step |
//! | pressure after `da` | `p(da) = F(da) / (4 pi r(da)^2 s Y)` |
//! | consistency | `da = L(p(da))`, `L(p)` the law's target increment for pressure `p` |
//!
//! `r(0)` is the law's radius of the granule as it stands, which the collider holds within the
//! resize tolerance: a shrink the tolerance has held back is relief the contacts are about to
//! get, not load to compact again (counted as load, a held granule would creep by the
//! tolerance every step).
//! `L` is non-decreasing in `p` and `p(da)` is decreasing in `da`, so the root between 0 and
//! the explicit increment `L(p(0))` is unique; it is found by false position (Illinois), and the law is then
//! stepped with `p(da)`. The granule's `pressure.max` becomes the hardened yield state (the
//! old maximum plus `da / c`), not the largest pressure measured. The same root finding
//! applies on the elastic branch (`elastic_dilation`, where `da < 0` and the granule grows
//! back into its contacts). `K` (see [`crate::pressure`]) is the relief the shrink gets, a
//! fraction `kappa` ([`CouplingConfig::relief_factor`]) of what it would get if the granule
//! and its granule neighbours shrank alike and nothing else moved: the bed closes in behind a
//! shrinking granule within the step. The update is then a relaxation over steps towards the
//! plastic equilibrium of each punch position, and `kappa` its factor: it sets how many steps
//! the bed needs to get there, not where it gets (too small, and a granule shrinks past its
//! equilibrium; irreversibly, since alpha never falls back). `K` sums the contact springs' stiffness:
//! Rapier contacts are springs `k = m_eff (2 pi f)^2` plus a dashpot, and `F` is by default
//! the springs' elastic force `sum k_ij delta_ij` ([`LawForce::Spring`]): then `F(da)` is
//! exactly what the springs carry after the shrink, and a moving contact's dashpot force,
//! which says how fast the bed is squeezed and not how hard, never compacts a granule.
//!
//! # Where the coupling departs from `MODEL.md`
//!
//! | `MODEL.md` | the coupling | why |
//! |---|---|---|
//! | "forces come from the contact impulses of the step divided by dt" | by default the contact springs' elastic force `k_ij delta_ij` ([`LawForce::Spring`]); the impulses with [`LawForce::Impulse`] | the two agree at rest (the resting column reads its weight either way); while the bed is squeezed the impulse carries the dashpot's share, and the rate-independent law then compacted granules under it (20% less punch pressure at D 0.8 and 0.9 on a 300-granule tablet) |
//! | `F_ij` from walls and punches | the same spring reading against a fixed or kinematic body (`m_eff` = the granule's mass) | one reading for every contact |
//!
//! # Stiffness scale
//!
//! Rapier's contact stiffness comes from mass and natural frequency, not from a modulus.
//! Keeping overlaps small at the loads the law needs takes a numerical modulus far below the
//! material's: the pressure is computed with `s Y` where `s = force_scale`
//! ([`CouplingConfig::force_scale`]), and all contact forces of the simulation then stand for
//! physical forces `F / s`. Physical stresses are `p Y`. This holds while inertia is
//! negligible (quasi-static compaction), and gravity must be scaled by `s` too (or the law
//! frozen while a bed settles under real gravity: [`PowderPipeline::set_frozen`]).

use rayon::prelude::*;

use crate::rapier::geometry::{ColliderHandle, ColliderSet, NarrowPhase, ShapeType, SharedShape};
use crate::rapier::math::{Real, Vector};
use crate::rapier::prelude::{IntegrationParameters, PhysicsWorld, RigidBodySet};
use serde::{Deserialize, Serialize};

use crate::config::{Material, Settings};
use crate::error::PowderError;
use crate::law::{GranuleState, LawParams, PressureVector};
use crate::pressure::{BoundaryForce, GatherOutput, GranuleView, HandleIndex, LawForce, gather};

/// A material registered with [`PowderPipeline::add_material`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct MaterialId(pub usize);

/// How alpha maps to the collider's effective contact radius:
/// `r_eff = r0 (alpha_min / alpha)^beta`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RadiusMapping {
    /// `beta = 1/3`: the radius of the sphere with the granule's volume. A bed of rigid balls
    /// that shrink this way jams near a solid fraction of 0.55-0.64.
    Volume,
    /// `beta = (1 + ln(phi_jam) / ln(alpha_min)) / 3`: granules flatten and fill the gaps, so a
    /// bed jammed at ball solid fraction `phi_jam` reaches full density as alpha -> 1.
    Jammed {
        /// The ball solid fraction at which the bed jams (0 < phi_jam < 1), e.g. 0.565.
        phi_jam: f64,
    },
    /// A given exponent `beta >= 0`.
    Exponent(f64),
}

impl RadiusMapping {
    /// The exponent `beta` for a material with this `alpha_min`.
    pub fn beta(&self, alpha_min: f64) -> f64 {
        match *self {
            RadiusMapping::Volume => 1.0 / 3.0,
            RadiusMapping::Jammed { phi_jam } => (1.0 + phi_jam.ln() / alpha_min.ln()) / 3.0,
            RadiusMapping::Exponent(beta) => beta,
        }
    }

    fn validate(&self) -> Result<(), PowderError> {
        match *self {
            RadiusMapping::Volume => Ok(()),
            RadiusMapping::Jammed { phi_jam } if phi_jam > 0.0 && phi_jam < 1.0 => Ok(()),
            RadiusMapping::Jammed { phi_jam } => Err(PowderError::OutOfRange {
                field: "coupling.radius_mapping.phi_jam".into(),
                value: phi_jam,
                allowed: "(0, 1)".into(),
            }),
            RadiusMapping::Exponent(b) if b.is_finite() && b >= 0.0 => Ok(()),
            RadiusMapping::Exponent(b) => Err(PowderError::OutOfRange {
                field: "coupling.radius_mapping.beta".into(),
                value: b,
                allowed: "[0, inf)".into(),
            }),
        }
    }
}

/// The coupling's own knobs (the law's are in [`Settings`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CouplingConfig {
    /// The stiffness scale `s`: the pressure uses the numerical modulus `s Y`, and a
    /// simulated force `F` stands for the physical force `F / s`. Defaults to 1 (physical).
    pub force_scale: f64,
    /// Alpha to effective contact radius. Defaults to [`RadiusMapping::Volume`].
    pub radius_mapping: RadiusMapping,
    /// Relative radius change below which a collider is not resized (each resize costs the
    /// pair its contact recycling and a broad-phase refit). The return mapping counts a
    /// held-back shrink as relief to come, so the tolerance only delays a resize; keep it well
    /// below the contacts' elastic overlap (`delta / r`, see [`crate::pressure`]), or the
    /// delay is as large as the elastic strain. Defaults to 1e-5.
    pub resize_tolerance: f64,
    /// Which contact force the law reads: the springs' elastic part (default) or the
    /// solver's impulse over the step (spring and dashpot).
    pub law_force: LawForce,
    /// Solve the coupled update (return mapping); off gives the explicit scheme (the law fed
    /// the pressure measured before the shrink), for comparison. Defaults to true.
    pub return_mapping: bool,
    /// The return mapping's relief stiffness as a fraction `kappa` of the relief a granule's
    /// shrink would get if it and its granule neighbours shrank alike within the step and
    /// nothing else moved: `K_i = kappa sum_j k_ij (1 + [j is a granule])` (see
    /// [`crate::pressure`]). The bed closes in behind a shrinking granule within the same
    /// step, so the relief it gets is less than that; `kappa` sets how many steps the bed
    /// takes to reach the plastic equilibrium of a punch position, not that equilibrium.
    /// Range (0, 1]. Defaults to 0.5: on the punch press's convergence scene (300 granules,
    /// sixteen fills) the held curve at D 0.8 moved -4.5% when its stops were halved in length
    /// (deceleration 30 and hold 40 steps instead of 60 and 80), against -8.4% at 1, and sat
    /// 2.4% higher at the full stops (the plastic equilibrium is reached in fewer steps); 0.35 still
    /// converged, 0.25 did not (every granule shrinking past its equilibrium, the curve 36%
    /// low): 0.5 keeps a factor of two from that edge. Its price is a slow relaxation under a
    /// held punch, where the granules do yield alike: `tests/hold.rs`'s bed loses 4.6% of its
    /// load over 1,000 held steps (+0.2% at 1; -4.3% and -1.6% in the f64 build), the default
    /// press 0.8% over its 200-step dwell (0.02% at 1); take 1 for a study of long holds.
    pub relief_factor: f64,
    /// Granule count from which the law runs on rayon's thread pool.
    /// Defaults to 2048.
    pub parallel_threshold: usize,
    /// The largest overlap of a granule contact, relative to the granule radius, that the run
    /// accepts without a warning in its [`StepReport`]. Defaults to 0.05.
    pub max_overlap_warning: f64,
}

impl Default for CouplingConfig {
    fn default() -> Self {
        CouplingConfig {
            force_scale: 1.0,
            radius_mapping: RadiusMapping::Volume,
            resize_tolerance: 1e-5,
            law_force: LawForce::Spring,
            return_mapping: true,
            relief_factor: 0.5,
            parallel_threshold: 2048,
            max_overlap_warning: 0.05,
        }
    }
}

impl CouplingConfig {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), PowderError> {
        if !(self.force_scale.is_finite() && self.force_scale > 0.0) {
            return Err(PowderError::OutOfRange {
                field: "coupling.force_scale".into(),
                value: self.force_scale,
                allowed: "(0, inf)".into(),
            });
        }
        if !(self.resize_tolerance.is_finite() && self.resize_tolerance >= 0.0) {
            return Err(PowderError::OutOfRange {
                field: "coupling.resize_tolerance".into(),
                value: self.resize_tolerance,
                allowed: "[0, inf)".into(),
            });
        }
        if !(self.relief_factor > 0.0 && self.relief_factor <= 1.0) {
            return Err(PowderError::OutOfRange {
                field: "coupling.relief_factor".into(),
                value: self.relief_factor,
                allowed: "(0, 1]".into(),
            });
        }
        if !(self.max_overlap_warning.is_finite() && self.max_overlap_warning > 0.0) {
            return Err(PowderError::OutOfRange {
                field: "coupling.max_overlap_warning".into(),
                value: self.max_overlap_warning,
                allowed: "(0, inf)".into(),
            });
        }
        self.radius_mapping.validate()
    }
}

/// The Rapier sets one update reads and writes.
pub struct RapierSets<'a> {
    /// The rigid bodies (granule bodies are woken when their granule changes).
    pub bodies: &'a mut RigidBodySet,
    /// The colliders (granule shapes are rescaled).
    pub colliders: &'a mut ColliderSet,
    /// The narrow phase after the step (contact impulses).
    pub narrow_phase: &'a NarrowPhase,
    /// The step's parameters (`dt`, contact softness).
    pub integration_parameters: &'a IntegrationParameters,
}

impl<'a> RapierSets<'a> {
    /// Borrows the sets of a [`PhysicsWorld`].
    pub fn from_world(world: &'a mut PhysicsWorld) -> RapierSets<'a> {
        RapierSets {
            bodies: &mut world.bodies,
            colliders: &mut world.colliders,
            narrow_phase: &world.narrow_phase,
            integration_parameters: &world.integration_parameters,
        }
    }
}

/// A warning about the run's numerical quality.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OverlapWarning {
    /// The largest contact overlap relative to the granule radius this step.
    pub max_overlap: f64,
    /// The bound it exceeded ([`CouplingConfig::max_overlap_warning`]).
    pub bound: f64,
}

/// What one [`PowderPipeline::update`] did.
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
    /// dominated by contact softness (raise the contact frequency or lower `force_scale`).
    pub overlap_warning: Option<OverlapWarning>,
}

/// Whole-set figures ([`PowderPipeline::totals`]).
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

/// One granule's figures ([`PowderPipeline::granule`]).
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
    /// the force scale).
    pub contact_force: f64,
    /// Mass, kg (fixed at registration).
    pub mass: f64,
}

#[derive(Debug, Clone)]
struct MaterialEntry {
    material: Material,
    params: LawParams,
    beta: f64,
}

/// How a granule's collider is rescaled.
#[derive(Debug, Clone)]
enum ShapeKind {
    Ball,
    /// Rebuilt from the shape at registration, scaled by `r / r0`.
    Scaled(SharedShape),
}

/// The powder plugin: per-granule compaction state in contiguous vectors, one
/// `ColliderHandle -> index` table, a material table. Call [`PowderPipeline::update`] after
/// each `PhysicsPipeline::step`.
#[derive(Debug, Clone)]
pub struct PowderPipeline {
    settings: Settings,
    config: CouplingConfig,
    materials: Vec<MaterialEntry>,
    frozen: bool,
    index: HandleIndex,
    handles: Vec<ColliderHandle>,
    material_of: Vec<u32>,
    state: Vec<GranuleState>,
    shape: Vec<ShapeKind>,
    r0: Vec<f64>,
    radius: Vec<f64>,
    mass: Vec<f64>,
    force: Vec<f64>,
    stiffness: Vec<f64>,
    p_this: Vec<f64>,
    /// World centre of each granule collider at the last update, m (the gather's skip test).
    centre: Vec<[Real; 3]>,
    /// How far each granule moved in the last step, m (infinite before its first update).
    motion: Vec<Real>,
    /// Each granule's share of the distance within which a pair may hold solver contacts,
    /// m (infinite for non-balls and new granules: never skipped).
    reach: Vec<Real>,
    /// The gather's pair list, kept to reuse its allocation.
    candidates: Vec<[u32; 3]>,
    boundary: Vec<BoundaryForce>,
    dropped_total: usize,
    last: StepReport,
}

impl PowderPipeline {
    /// A plugin with these law settings and coupling knobs (both validated).
    pub fn new(settings: Settings, config: CouplingConfig) -> Result<PowderPipeline, PowderError> {
        settings.validate()?;
        config.validate()?;
        Ok(PowderPipeline {
            settings,
            config,
            materials: Vec::new(),
            frozen: false,
            index: HandleIndex::default(),
            handles: Vec::new(),
            material_of: Vec::new(),
            state: Vec::new(),
            shape: Vec::new(),
            r0: Vec::new(),
            radius: Vec::new(),
            mass: Vec::new(),
            force: Vec::new(),
            stiffness: Vec::new(),
            p_this: Vec::new(),
            centre: Vec::new(),
            motion: Vec::new(),
            reach: Vec::new(),
            candidates: Vec::new(),
            boundary: Vec::new(),
            dropped_total: 0,
            last: StepReport::default(),
        })
    }

    /// The law settings.
    pub fn settings(&self) -> &Settings {
        &self.settings
    }

    /// The coupling knobs.
    pub fn config(&self) -> &CouplingConfig {
        &self.config
    }

    /// Registers a material (validated against the settings); granules refer to it by id.
    pub fn add_material(&mut self, material: Material) -> Result<MaterialId, PowderError> {
        let params = LawParams::new(&material, &self.settings)?;
        let beta = self.config.radius_mapping.beta(material.alpha_min);
        self.materials.push(MaterialEntry {
            material,
            params,
            beta,
        });
        Ok(MaterialId(self.materials.len() - 1))
    }

    /// A registered material.
    pub fn material(&self, id: MaterialId) -> Option<&Material> {
        self.materials.get(id.0).map(|m| &m.material)
    }

    /// Freezes (or thaws) the law: while frozen, forces are still gathered and reported but
    /// no granule compacts (for filling and settling under real gravity).
    pub fn set_frozen(&mut self, frozen: bool) {
        self.frozen = frozen;
    }

    /// Makes a collider a granule of `material`. Its current size is its uncompressed size
    /// (`alpha = alpha_min`); its mass is set to `alpha_min * solid_density * volume` and stays
    /// so (the collider's density setting is replaced by a fixed mass).
    ///
    /// Errors: an unknown handle or material, a collider already registered, a collider
    /// without a parent body, or a shape other than ball, cuboid, capsule, cylinder or convex
    /// polyhedron.
    pub fn add_granule(
        &mut self,
        collider: ColliderHandle,
        material: MaterialId,
        colliders: &mut ColliderSet,
        bodies: &mut RigidBodySet,
    ) -> Result<usize, PowderError> {
        let entry = self
            .materials
            .get(material.0)
            .ok_or(PowderError::UnknownMaterial { id: material.0 })?;
        if self.index.get(collider).is_some() {
            return Err(PowderError::AlreadyGranule {
                collider: collider.into_raw_parts(),
            });
        }
        let co = colliders
            .get_mut(collider)
            .ok_or(PowderError::UnknownCollider {
                collider: collider.into_raw_parts(),
            })?;
        let parent = co.parent().ok_or(PowderError::NoParentBody {
            collider: collider.into_raw_parts(),
        })?;
        let shape_type = co.shape().shape_type();
        let (kind, r0) = match shape_type {
            ShapeType::Ball => {
                let r = co.shape().as_ball().map(|b| b.radius as f64).unwrap_or(0.0);
                (ShapeKind::Ball, r)
            }
            ShapeType::Cuboid
            | ShapeType::Capsule
            | ShapeType::Cylinder
            | ShapeType::ConvexPolyhedron => {
                let volume = co.volume() as f64;
                let r = (3.0 * volume / (4.0 * std::f64::consts::PI)).cbrt();
                (ShapeKind::Scaled(co.shared_shape().clone()), r)
            }
            other => {
                return Err(PowderError::UnsupportedShape {
                    collider: collider.into_raw_parts(),
                    shape: format!("{other:?}"),
                });
            }
        };
        if !(r0.is_finite() && r0 > 0.0) {
            return Err(PowderError::OutOfRange {
                field: "granule radius".into(),
                value: r0,
                allowed: "(0, inf) m".into(),
            });
        }
        let volume = 4.0 / 3.0 * std::f64::consts::PI * r0.powi(3);
        let mass = entry.material.alpha_min * entry.material.solid_density * volume;
        co.set_mass(mass as Real);
        if let Some(rb) = bodies.get_mut(parent) {
            rb.wake_up(true);
        }

        let i = self.handles.len();
        self.index.insert(collider, i);
        self.handles.push(collider);
        self.material_of.push(material.0 as u32);
        self.state.push(GranuleState::new(&entry.material));
        self.shape.push(kind);
        self.r0.push(r0);
        self.radius.push(r0);
        self.mass.push(mass);
        self.force.push(0.0);
        self.stiffness.push(0.0);
        self.p_this.push(0.0);
        self.centre.push([Real::NAN; 3]);
        self.motion.push(Real::INFINITY);
        self.reach.push(Real::INFINITY);
        Ok(i)
    }

    /// Drops the granules whose collider is no longer in `colliders` (also done at the start
    /// of every update); returns how many. Order of the others is kept.
    pub fn drop_removed(&mut self, colliders: &ColliderSet) -> usize {
        // The common case, nothing removed, allocates nothing.
        if self.handles.iter().all(|&h| colliders.get(h).is_some()) {
            return 0;
        }
        let keep: Vec<bool> = self
            .handles
            .iter()
            .map(|&h| colliders.get(h).is_some())
            .collect();
        let dropped = keep.iter().filter(|k| !**k).count();
        if dropped == 0 {
            return 0;
        }
        fn retain<T>(v: &mut Vec<T>, keep: &[bool]) {
            let mut k = keep.iter();
            v.retain(|_| *k.next().unwrap_or(&true));
        }
        retain(&mut self.handles, &keep);
        retain(&mut self.material_of, &keep);
        retain(&mut self.state, &keep);
        retain(&mut self.shape, &keep);
        retain(&mut self.r0, &keep);
        retain(&mut self.radius, &keep);
        retain(&mut self.mass, &keep);
        retain(&mut self.force, &keep);
        retain(&mut self.stiffness, &keep);
        retain(&mut self.p_this, &keep);
        retain(&mut self.centre, &keep);
        retain(&mut self.motion, &keep);
        retain(&mut self.reach, &keep);
        self.index.rebuild(&self.handles);
        self.dropped_total += dropped;
        dropped
    }

    /// One update after a Rapier step: gather the contact forces, run the coupled law on
    /// every granule, rescale the colliders that changed.
    pub fn update(&mut self, sets: RapierSets<'_>) -> Result<StepReport, PowderError> {
        let RapierSets {
            bodies,
            colliders,
            narrow_phase,
            integration_parameters: params,
        } = sets;
        // One pass over the granule colliders: the refresh also finds removed ones, and
        // dropping them keeps the survivors' refreshed entries (the vectors are retained).
        let dropped = if self.refresh_reach(colliders) {
            0
        } else {
            self.drop_removed(colliders)
        };
        let GatherOutput {
            boundary,
            max_overlap,
            overlap_sum,
            overlap_count,
        } = gather(
            &GranuleView {
                index: &self.index,
                mass: &self.mass,
                radius: &self.radius,
                centre: &self.centre,
                reach: &self.reach,
                skip: true,
            },
            narrow_phase,
            colliders,
            bodies,
            params,
            self.config.law_force,
            self.config.relief_factor,
            &mut self.force,
            &mut self.stiffness,
            &mut self.candidates,
        );
        self.boundary = boundary;

        let dt = params.dt as f64;
        if !self.frozen && dt > 0.0 {
            self.run_law(dt)?;
        }
        let resized = self.rescale(colliders, bodies);

        let mean_overlap = if overlap_count > 0 {
            overlap_sum / overlap_count as f64
        } else {
            0.0
        };
        let overlap_warning =
            (max_overlap > self.config.max_overlap_warning).then_some(OverlapWarning {
                max_overlap,
                bound: self.config.max_overlap_warning,
            });
        self.last = StepReport {
            granules: self.handles.len(),
            dropped,
            resized,
            max_overlap,
            mean_overlap,
            overlap_warning,
        };
        Ok(self.last.clone())
    }

    /// [`PowderPipeline::update`] on a [`PhysicsWorld`].
    pub fn update_world(&mut self, world: &mut PhysicsWorld) -> Result<StepReport, PowderError> {
        self.update(RapierSets::from_world(world))
    }

    /// Step 1b: each granule's centre, the step's motion and its reach (see
    /// [`crate::pressure`]'s skip test). One pass over the granule colliders in registration
    /// order. Returns whether every granule's collider is still in the set.
    fn refresh_reach(&mut self, colliders: &ColliderSet) -> bool {
        let mut all_present = true;
        for i in 0..self.handles.len() {
            let Some(co) = colliders.get(self.handles[i]) else {
                all_present = false;
                continue;
            };
            let c = co.position().translation.to_array();
            let old = self.centre[i];
            let moved =
                ((c[0] - old[0]).powi(2) + (c[1] - old[1]).powi(2) + (c[2] - old[2]).powi(2))
                    .sqrt();
            // NaN (first update) compares false: such a granule is never skipped.
            let moved = if moved >= 0.0 { moved } else { Real::INFINITY };
            let recent = moved.max(self.motion[i]);
            self.centre[i] = c;
            self.motion[i] = moved;
            self.reach[i] = match self.shape[i] {
                ShapeKind::Ball => co.contact_skin() + 2.0 * recent,
                ShapeKind::Scaled(_) => Real::INFINITY,
            };
        }
        all_present
    }

    /// Step 3: the coupled law on every granule, in parallel above the threshold. The result
    /// does not depend on the thread count: every granule is independent.
    fn run_law(&mut self, dt: f64) -> Result<(), PowderError> {
        let materials = &self.materials;
        let (force, stiffness, radius, r0) = (&self.force, &self.stiffness, &self.radius, &self.r0);
        let material_of = &self.material_of;
        let scale = self.config.force_scale;
        let return_mapping = self.config.return_mapping;
        let work = |(i, (state, p_this)): (usize, (&mut GranuleState, &mut f64))| {
            let entry = &materials[material_of[i] as usize];
            let granule = ContactLoad {
                force: force[i],
                stiffness: stiffness[i],
                radius: radius[i],
                r0: r0[i],
                modulus: scale * entry.material.youngs_modulus,
                beta: entry.beta,
            };
            let p = if return_mapping {
                granule.consistent_pressure(state, dt, &entry.params)
            } else {
                granule.pressure_at(radius[i])
            };
            state.step(p, dt, &entry.params)?;
            *p_this = p;
            Ok::<(), PowderError>(())
        };
        if self.handles.len() >= self.config.parallel_threshold {
            self.state
                .par_iter_mut()
                .zip(self.p_this.par_iter_mut())
                .enumerate()
                .try_for_each(work)
        } else {
            self.state
                .iter_mut()
                .zip(self.p_this.iter_mut())
                .enumerate()
                .try_for_each(work)
        }
    }

    /// Step 4: new radii from alpha; colliders whose radius moved past the tolerance are
    /// rescaled and their bodies woken. Mass is never touched (it is a fixed mass, so the
    /// inertia follows the new shape: `2/5 m r^2` for a ball).
    fn rescale(&mut self, colliders: &mut ColliderSet, bodies: &mut RigidBodySet) -> usize {
        let tol = self.config.resize_tolerance;
        let mut resized = 0;
        for i in 0..self.handles.len() {
            let entry = &self.materials[self.material_of[i] as usize];
            let r_new = effective_radius(
                self.r0[i],
                entry.material.alpha_min,
                self.state[i].alpha(),
                entry.beta,
            );
            if (r_new - self.radius[i]).abs() <= tol * self.radius[i] {
                continue;
            }
            let Some(co) = colliders.get_mut(self.handles[i]) else {
                continue;
            };
            match &self.shape[i] {
                ShapeKind::Ball => {
                    if let Some(ball) = co.shape_mut().as_ball_mut() {
                        ball.radius = r_new as Real;
                    }
                }
                ShapeKind::Scaled(base) => {
                    if let Some(shape) = scaled_shape(base, (r_new / self.r0[i]) as Real) {
                        co.set_shape(shape);
                    }
                }
            }
            self.radius[i] = r_new;
            resized += 1;
            if let Some(rb) = co.parent().and_then(|b| bodies.get_mut(b))
                && rb.is_sleeping()
            {
                rb.wake_up(true);
            }
        }
        resized
    }

    // ---- queries ----

    /// Number of granules.
    pub fn len(&self) -> usize {
        self.handles.len()
    }

    /// Whether there are no granules.
    pub fn is_empty(&self) -> bool {
        self.handles.is_empty()
    }

    /// Granules dropped since the start because their collider was removed.
    pub fn dropped_total(&self) -> usize {
        self.dropped_total
    }

    /// The report of the last update.
    pub fn last_report(&self) -> &StepReport {
        &self.last
    }

    /// The granule index of a collider, if it is a granule.
    pub fn index_of(&self, collider: ColliderHandle) -> Option<usize> {
        self.index.get(collider)
    }

    /// The granule colliders, in registration order (the order of every per-granule query).
    pub fn colliders(&self) -> &[ColliderHandle] {
        &self.handles
    }

    /// One granule's figures, by index.
    pub fn granule(&self, i: usize) -> Option<GranuleInfo> {
        let state = self.state.get(i)?;
        Some(GranuleInfo {
            collider: self.handles[i],
            material: MaterialId(self.material_of[i] as usize),
            alpha: state.alpha(),
            alpha_target: state.alpha_target(),
            pressure: state.pressure(),
            p_this: self.p_this[i],
            initial_radius: self.r0[i],
            radius: self.radius[i],
            contact_force: self.force[i],
            mass: self.mass[i],
        })
    }

    /// Every granule's figures, in registration order.
    pub fn granules(&self) -> impl Iterator<Item = GranuleInfo> + '_ {
        (0..self.len()).filter_map(|i| self.granule(i))
    }

    /// The laws' states, in registration order.
    pub fn states(&self) -> &[GranuleState] {
        &self.state
    }

    /// The forces the granules exerted on non-granule colliders at the last update (walls,
    /// punches), sorted by handle.
    pub fn boundary_forces(&self) -> &[BoundaryForce] {
        &self.boundary
    }

    /// The force the granules exerted on one non-granule collider at the last update, N.
    pub fn force_on(&self, collider: ColliderHandle) -> [f64; 3] {
        self.boundary
            .iter()
            .find(|b| b.collider == collider)
            .map_or([0.0; 3], |b| b.force)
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
            let m = self.mass[i];
            let rho = self.materials[self.material_of[i] as usize]
                .material
                .solid_density;
            let a = self.state[i].alpha();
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

/// `r0 (alpha_min / alpha)^beta`.
pub fn effective_radius(r0: f64, alpha_min: f64, alpha: f64, beta: f64) -> f64 {
    r0 * (alpha_min / alpha).powf(beta)
}

/// A shape at registration scaled uniformly by `factor`.
fn scaled_shape(base: &SharedShape, factor: Real) -> Option<SharedShape> {
    let s = base.as_ref();
    if let Some(c) = s.as_cuboid() {
        return Some(SharedShape::cuboid(
            c.half_extents.x * factor,
            c.half_extents.y * factor,
            c.half_extents.z * factor,
        ));
    }
    if let Some(c) = s.as_capsule() {
        return Some(SharedShape::capsule(
            c.segment.a * factor,
            c.segment.b * factor,
            c.radius * factor,
        ));
    }
    if let Some(c) = s.as_cylinder() {
        return Some(SharedShape::cylinder(
            c.half_height * factor,
            c.radius * factor,
        ));
    }
    if let Some(c) = s.as_convex_polyhedron() {
        return c
            .clone()
            .scaled(Vector::splat(factor))
            .map(SharedShape::new);
    }
    None
}

/// One granule's contact situation, as the coupled update sees it: what
/// [`PowderPipeline::update`] solves per granule, public so that a benchmark or a user's own
/// loop can run the same return mapping on granules of its own.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactLoad {
    /// The normal-force sum of the granule's contacts, N.
    pub force: f64,
    /// The relief stiffness `K`: how much force the granule's own shrink `dr` gives up
    /// (`K dr`), N/m.
    pub stiffness: f64,
    /// The collider's radius, m (what the contacts felt in the step).
    pub radius: f64,
    /// The granule's radius at registration `r0`, m: the law's radius is
    /// `r0 (alpha_min / alpha)^beta`, which the collider reaches within the resize tolerance.
    pub r0: f64,
    /// The numerical modulus `s Y`, Pa.
    pub modulus: f64,
    /// The radius mapping's exponent `beta` (`r = r0 (alpha_min / alpha)^beta`).
    pub beta: f64,
}

impl ContactLoad {
    /// The pressure the contacts carry with the collider at radius `r`:
    /// `max(0, F - K (radius - r)) / (4 pi r^2 s Y)`.
    pub fn pressure_at(&self, r: f64) -> f64 {
        let f = (self.force - self.stiffness * (self.radius - r)).max(0.0);
        f / (4.0 * std::f64::consts::PI * r * r * self.modulus)
    }

    /// The pressure consistent with the law: `p(da)` at the root of `L(p(da)) = da` (the
    /// return mapping; see the module docs). `state` is not changed: feed the result to
    /// [`GranuleState::step`].
    pub fn consistent_pressure(&self, state: &GranuleState, dt: f64, params: &LawParams) -> f64 {
        let target = state.alpha_target();
        let alpha_min = params.alpha_min();
        // The radius the collider gets when the target moves by `da`: the law's radius of the
        // relaxed alpha, measured from the registration radius, not from the collider as it is
        // now. A shrink the resize tolerance has held back (or a relaxation still under way)
        // is then relief the contacts are about to get, not load to compact again.
        let radius_after = |da: f64| {
            let alpha = state.relaxed_alpha(target + da, dt, params);
            self.r0 * (alpha_min / alpha).powf(self.beta)
        };
        let p0 = self.pressure_at(radius_after(0.0));
        if self.stiffness <= 0.0 {
            return p0;
        }
        let increment = |p: f64| -> f64 {
            let mut trial = *state;
            match trial.step(p, dt, params) {
                Ok(()) => trial.alpha_target() - target,
                Err(_) => 0.0,
            }
        };
        let explicit = increment(p0);
        if explicit == 0.0 {
            return p0;
        }
        // h(da) = L(p(da)) - da changes sign between 0 (where it is the explicit increment)
        // and the explicit increment; the Illinois variant of false position keeps the root
        // bracketed and converges superlinearly (a handful of law evaluations, where
        // bisection to the same tolerance takes about forty).
        let h = |da: f64| increment(self.pressure_at(radius_after(da))) - da;
        // The linearised root brackets it tightly: with the law's slope `c` (`d c` on the
        // elastic branch) and the contacts' `dp/dda = -K beta / (4 pi r alpha s Y)`,
        // `da ~ explicit / (1 + c K beta / (4 pi r alpha s Y))`.
        let omega = params.omega(target);
        let slope = params.compressibility(omega)
            * if explicit < 0.0 {
                params.dilatability()
            } else {
                1.0
            };
        let ratio = slope * self.stiffness * self.beta
            / (4.0 * std::f64::consts::PI * self.radius * target * self.modulus);
        let guess = explicit / (1.0 + ratio.max(0.0));
        let f_guess = h(guess);
        let ((mut a, mut fa), (mut b, mut fb)) = if f_guess * explicit > 0.0 {
            ((guess, f_guess), (explicit, h(explicit)))
        } else {
            ((0.0f64, explicit), (guess, f_guess))
        };
        if fb * fa > 0.0 {
            // The explicit increment is already consistent (a saturated target).
            return self.pressure_at(radius_after(b));
        }
        // 1e-9 of the increment: far below the resize tolerance and any physical figure.
        let tol = 1e-9 * explicit.abs();
        for _ in 0..60 {
            if fb == 0.0 || (b - a).abs() <= tol {
                break;
            }
            let c = b - fb * (b - a) / (fb - fa);
            let fc = h(c);
            if fc * fb < 0.0 {
                (a, fa) = (b, fb);
            } else {
                fa *= 0.5;
            }
            (b, fb) = (c, fc);
        }
        self.pressure_at(radius_after(b))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{BoxBed, compaction_world};

    /// The gather's skip test (ball pairs provably apart are not read) never changes what
    /// the gather sums: a bed falling under gravity, bouncing and settling, then pressed by
    /// a fast punch, gives bit-identical forces and stiffnesses with and without skipping.
    #[test]
    fn skipping_pairs_apart_changes_no_sum() {
        let r: Real = 0.01;
        let mut world = compaction_world(5e-4, 400.0, 20.0, 2.0 * r);
        let config = CouplingConfig {
            force_scale: 1e-3,
            radius_mapping: RadiusMapping::Jammed { phi_jam: 0.565 },
            ..CouplingConfig::default()
        };
        let settings = Settings {
            pressure_avg_time: 0.0,
            alpha_relaxation_time: 0.0,
            ..Settings::default()
        };
        let mut p = PowderPipeline::new(settings, config).unwrap();
        let id = p.add_material(Material::default()).unwrap();
        let bed = BoxBed {
            n_side: 6,
            layers: 8,
            radius_m: r,
            kinematic_punch: true,
            friction: 0.3,
            ..BoxBed::default()
        }
        .build(&mut world, &mut p, id)
        .unwrap();
        let mut y = world.bodies[bed.punch_body].translation().y;
        let (mut skipped_total, mut read_total) = (0usize, 0usize);
        let mut punch_force = 0.0f64;
        for step in 0..900 {
            if step >= 300 {
                y -= 0.02 * r;
                world.bodies[bed.punch_body]
                    .set_next_kinematic_translation(Vector::new(0.0, y, 0.0));
            }
            world.step();
            p.drop_removed(&world.colliders);
            assert!(p.refresh_reach(&world.colliders));
            let (mut fa, mut ka) = (vec![0.0; p.len()], vec![0.0; p.len()]);
            let (mut fb, mut kb) = (fa.clone(), ka.clone());
            let mut scratch = Vec::new();
            let params = &world.integration_parameters;
            fn view(p: &PowderPipeline, skip: bool) -> GranuleView<'_> {
                GranuleView {
                    index: &p.index,
                    mass: &p.mass,
                    radius: &p.radius,
                    centre: &p.centre,
                    reach: &p.reach,
                    skip,
                }
            }
            let (np, co, bo) = (&world.narrow_phase, &world.colliders, &world.bodies);
            // Both readings the law can take: the impulses and the springs' elastic part.
            let mut a = None;
            for law_force in [LawForce::Impulse, LawForce::Spring] {
                let with = gather(
                    &view(&p, true),
                    np,
                    co,
                    bo,
                    params,
                    law_force,
                    1.0,
                    &mut fa,
                    &mut ka,
                    &mut scratch,
                );
                let without = gather(
                    &view(&p, false),
                    np,
                    co,
                    bo,
                    params,
                    law_force,
                    1.0,
                    &mut fb,
                    &mut kb,
                    &mut scratch,
                );
                assert_eq!(fa, fb, "{law_force:?} force sums differ at step {step}");
                assert_eq!(ka, kb, "stiffness sums differ at step {step}");
                assert_eq!(
                    with.boundary, without.boundary,
                    "boundary forces differ at step {step}"
                );
                assert_eq!(with.overlap_count, without.overlap_count, "step {step}");
                assert_eq!(with.max_overlap, without.max_overlap, "step {step}");
                a = Some(with);
            }
            let a = a.expect("two readings");
            let on_punch = a.boundary.iter().find(|f| f.collider == bed.punch);
            punch_force = punch_force.max(on_punch.map_or(0.0, |f| f.force[1]));
            let margin = params.prediction_distance() + params.contact_recycle_distance();
            let v = view(&p, true);
            for pair in np.contact_pairs() {
                if let (Some(i), Some(j)) =
                    (p.index.get(pair.collider1), p.index.get(pair.collider2))
                {
                    if v.apart(i, j, margin) {
                        skipped_total += 1;
                    } else {
                        read_total += 1;
                    }
                }
            }
            p.run_law(params.dt as f64).unwrap();
            p.rescale(&mut world.colliders, &mut world.bodies);
        }
        assert!(
            skipped_total > read_total / 4,
            "the skip test should skip many pairs: {skipped_total} skipped, {read_total} read"
        );
        assert!(punch_force > 0.0, "the punch should have been loaded");
    }
}
