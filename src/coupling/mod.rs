//! The plugin: granule colliders of a Rapier world that compact under contact load.
//!
//! # Data flow of one step
//!
//! ```text
//! PhysicsPipeline::step ──> PowderPipeline::update
//!                            1. refresh: granule centres and reach (skip test of step 2)
//!                            2. gather: narrow-phase solver contacts -> F_i, K_i per granule;
//!                               bonds (when a material bonds): joints' tension T_i, breaks
//!                            3. law: p_this = (F_i - T_i) / (4 pi r_i^2 s Y_i), coupled update (rayon)
//!                            4. commit steps 1-3 (and the bonds' breaks, settings, formations);
//!                               drop granules whose collider was removed
//!                            5. rescale: r_i = r0_i (alpha_min / alpha_i)^beta, mass fixed;
//!                               set bonds' anchors follow the radii
//! ```
//!
//! Steps 1 to 3 write into scratch buffers; an error in step 3 returns before the commit,
//! so a failed update changes nothing.
//!
//! | file | what it holds |
//! |---|---|
//! | `mod.rs` | [`PowderPipeline`]: registration, the update's pipeline |
//! | [`contact_forces`] | step 2, the gather: contact manifolds in, per-granule force sums out |
//! | [`bonds`] | bonds between compacted granules (Rapier impulse joints): read after the gather, their tension into the law, formed, set and broken at the commit |
//! | `config.rs` | [`CouplingConfig`], [`RadiusMapping`], [`MaterialId`] |
//! | `return_mapping.rs` | step 3's maths: [`ContactLoad`], the pressure the contacts carry after the shrink |
//! | `rescale.rs` | step 5: [`effective_radius`] and the rescaled shapes |
//! | `table.rs` | the per-granule columns, pushed and retained together |
//! | `stepped.rs` | the check that an update follows a Rapier step |
//! | `report.rs`, `queries.rs` | [`StepReport`], [`GranuleInfo`], [`Totals`] and the queries |
//!
//! Step 3's maths, [`ContactLoad`] (`return_mapping.rs`), is pure `f64` on the law's public
//! API ([`crate::law`]): the coupling's own, so the law knows nothing of contacts.
//!
//! The pressure is read *after* the step because only then do the contacts hold the impulses
//! the solver applied over that step (`ContactData::impulse`, summed over substeps).
//! `PhysicsHooks` run before the solve, when those impulses do not exist yet, and a hook also
//! switches contact recycling off for its colliders; so this plugin uses none. The new radii
//! take effect in the next step, as a user's own `shape_mut` edit would.
//!
//! # The coupled update (return mapping)
//!
//! Fed the pressure measured before it shrinks, a granule overshoots: its shrink relieves
//! its contacts of more load than their elastic give, and a held punch loses its force.
//! Each granule instead solves for the alpha increment consistent with the force its
//! contacts carry after the shrink ([`ContactLoad::consistent_pressure`]), with the relief
//! stiffness `K` of the gather: a fraction `kappa` ([`CouplingConfig::relief_factor`]) of
//! what the contacts would lose if the granule and its granule neighbours shrank alike and
//! nothing else moved. The bed closes in behind a shrinking granule within the step, so the
//! update is a relaxation over steps towards the plastic equilibrium of each punch position,
//! and `kappa` its factor: it sets how many steps the bed needs to get there, not where it
//! gets (too small, and a granule shrinks past its equilibrium; irreversibly, since alpha
//! never falls back). `K` sums the contact springs' stiffness: Rapier contacts are springs
//! `k = m_eff (2 pi f)^2` plus a dashpot, and `F` is by default the springs' elastic force
//! `sum k_ij delta_ij` ([`LawForce::Spring`]): then `F - K dr` is what the springs carry
//! after the shrink, and a moving contact's dashpot force, which says how fast the bed is
//! squeezed and not how hard, never compacts a granule.
//!
//! # Where the coupling departs from the manual page
//!
//! The law's own departures from the fix powder/update manual page are tabulated in
//! [`crate::law`]; these are the coupling's.
//!
//! | manual page | the coupling | why |
//! |---|---|---|
//! | `f_ij . n_ij`, the contact forces of the step | by default the contact springs' elastic force `k_ij delta_ij` ([`LawForce::Spring`]); the solver's impulse over the step divided by `dt` with [`LawForce::Impulse`] | the two agree at rest (a resting column reads its weight either way); while the bed is squeezed the impulse also carries the dashpot's share, under which the rate-independent law would compact granules (docs/coupling.md, "Why the spring reading") |
//! | `f_ij` from every contact partner | walls and punches read the same way, with `m_eff` the granule's mass | one reading for every contact |
//! | Young's modulus `Y` | the numerical modulus `s Y` ([`CouplingConfig::stiffness_scale`]) | see "Stiffness scale" below |
//! | the law fed the pressure of the step | the coupled update above; [`CouplingConfig::return_mapping`] `false` feeds the measured pressure | the shrink relieves the contacts within the step |
//! | `r` in `4 pi r^2 Y`: the particle's radius | the law's radius `r0 (alpha_min / alpha)^beta`, which the collider holds within [`CouplingConfig::resize_tolerance`], not the radius of the granule's volume `r0 (alpha_min / alpha)^(1/3)` | the contacts press on the collider's surface, and the Love-Weber mean stress of the bed is `Y phi <p>` with `phi` the colliders' volume fraction only when `p` uses their radius (docs/coupling.md, "Which radius the pressure uses"); with `beta > 1/3` it reads `(alpha / alpha_min)^(2 beta - 2/3)` times the volume radius's pressure: 1.57 at alpha 0.9 for `alpha_min` 0.5 and the default `beta` 0.717, and a material calibrated through the press carries it |
//! | no statement on how a particle's size follows `alpha` | effective radius `r0 (alpha_min / alpha)^beta` ([`RadiusMapping`]), mass fixed | rigid balls shrinking by volume jam near a solid fraction of 0.55-0.64; [`RadiusMapping::Jammed`] lets the bed reach full density |
//!
//! # Stiffness scale
//!
//! Rapier's contact stiffness comes from mass and natural frequency, not from a modulus.
//! Keeping overlaps small at the loads the law needs takes a numerical modulus far below the
//! material's: the pressure is computed with `s Y` where `s = stiffness_scale`
//! ([`CouplingConfig::stiffness_scale`]), and all contact forces of the simulation then stand for
//! physical forces `F / s`. Physical stresses are `p Y`. This holds while inertia is
//! negligible (quasi-static compaction), and gravity must be scaled by `s` too (or the law
//! frozen while a bed settles under real gravity: [`PowderPipeline::set_frozen`]).

pub mod bonds;
mod config;
pub mod contact_forces;
mod handle_index;
mod queries;
mod report;
mod rescale;
mod return_mapping;
mod stepped;
mod table;

use std::time::Instant;

use rayon::prelude::*;

use crate::rapier::geometry::{ColliderHandle, ColliderSet, NarrowPhase};
use crate::rapier::math::Real;
use crate::rapier::prelude::{
    ImpulseJointSet, IntegrationParameters, PhysicsWorld, RigidBodySet, SpringCoefficients,
};

use crate::config::{Material, Settings};
use crate::error::PowderError;
use crate::law::{GranuleState, LawParams};
use bonds::{BondContext, BondGranules, BondNetwork, BondStep};
use contact_forces::{
    BallReading, ContactSum, GatherContext, GatherOutput, GranuleSphere, GranuleSums, GranuleView,
    gather,
};
use handle_index::HandleIndex;
use rescale::ShapeKind;
use table::{GranuleTable, NewGranule};

pub use bonds::{
    BOND_COMPACTING_RATE, BOND_JOINT_TAG, BOND_SETTLE_S, BondBreak, BondCounts, BondInfo,
};
pub use config::{CouplingConfig, DEFAULT_PHI_JAM, MaterialId, RadiusMapping};
pub use contact_forces::{BoundaryForce, LawForce};
pub use report::{GranuleInfo, OverlapWarning, StepReport, Totals, UpdateTimings};
pub use rescale::effective_radius;
pub use return_mapping::ContactLoad;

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
    /// The impulse joints, where the bonds live: needed once a granule of a bonded material
    /// is registered ([`Material::bond_strength_pa`]); `None` is refused then, and is free
    /// otherwise.
    pub impulse_joints: Option<&'a mut ImpulseJointSet>,
}

impl<'a> RapierSets<'a> {
    /// Borrows the sets of a [`PhysicsWorld`].
    pub fn from_world(world: &'a mut PhysicsWorld) -> RapierSets<'a> {
        RapierSets {
            bodies: &mut world.bodies,
            colliders: &mut world.colliders,
            narrow_phase: &world.narrow_phase,
            integration_parameters: &world.integration_parameters,
            impulse_joints: Some(&mut world.impulse_joints),
        }
    }
}

#[derive(Debug, Clone)]
struct MaterialEntry {
    material: Material,
    params: LawParams,
    beta: f64,
}

/// The powder plugin: per-granule compaction state in contiguous vectors, one
/// `ColliderHandle -> index` table, a material table. Call [`PowderPipeline::update`] after
/// each `PhysicsPipeline::step`.
#[derive(Debug, Clone)]
pub struct PowderPipeline {
    settings: Settings,
    config: CouplingConfig,
    /// Whether `config.stiffness_scale` is derived at each update (it was 0 at construction).
    auto_stiffness_scale: bool,
    /// The contact frequency (Hz) the automatic scale was last derived at; `None` before the
    /// first derivation and after [`PowderPipeline::rederive_stiffness_scale`].
    auto_scale_at_hz: Option<f64>,
    materials: Vec<MaterialEntry>,
    frozen: bool,
    index: HandleIndex,
    /// The granules' columns.
    table: GranuleTable,
    /// The gather's pair lists, kept to reuse their allocations.
    candidates: Vec<[u32; 3]>,
    ball_readings: Vec<BallReading>,
    /// What an update computes before it commits it (see [`PowderPipeline::update`]).
    next: NextStep,
    boundary: Vec<BoundaryForce>,
    /// The bonds standing and the pairs whose bond broke.
    bonds: BondNetwork,
    /// What the bond pass of an update found, applied at its commit.
    bond_step: BondStep,
    /// Per granule `omega` for the bond pass, kept to reuse its allocation.
    bond_omega: Vec<f64>,
    dropped_total: usize,
    /// A few ball granules the last update resized: collider, radius before, radius after.
    /// Their contact points tell whether Rapier has stepped since (`stepped.rs`).
    step_probes: Vec<(ColliderHandle, f64, f64)>,
    /// A few moving granule bodies as the last update left them: a step moves them
    /// (`stepped.rs`).
    motion_probes: Vec<stepped::MotionProbe>,
    /// The motion candidates' translations at the last update (`stepped.rs`), and the
    /// update's before, kept to reuse their allocations.
    motion_seen: Vec<stepped::SeenBody>,
    motion_seen_before: Vec<stepped::SeenBody>,
    last: StepReport,
    timings: UpdateTimings,
}

/// The per-granule results of an update before it commits them: the refreshed centres,
/// motions and reaches, the gathered sums, the stepped laws. A commit swaps each with the
/// pipeline's own vector (no copy), so both allocations are reused from step to step; an
/// update that fails leaves them here, and the pipeline as it was.
#[derive(Debug, Clone, Default)]
struct NextStep {
    sphere: Vec<GranuleSphere>,
    motion: Vec<Real>,
    sums: Vec<ContactSum>,
    state: Vec<GranuleState>,
    p_this: Vec<f64>,
}

impl PowderPipeline {
    /// A plugin with these law settings and coupling knobs (both validated).
    pub fn new(settings: Settings, config: CouplingConfig) -> Result<PowderPipeline, PowderError> {
        settings.validate()?;
        config.validate()?;
        Ok(PowderPipeline {
            settings,
            auto_stiffness_scale: config.stiffness_scale == 0.0,
            auto_scale_at_hz: None,
            config,
            materials: Vec::new(),
            frozen: false,
            index: HandleIndex::default(),
            table: GranuleTable::default(),
            candidates: Vec::new(),
            ball_readings: Vec::new(),
            next: NextStep::default(),
            boundary: Vec::new(),
            bonds: BondNetwork::default(),
            bond_step: BondStep::default(),
            bond_omega: Vec::new(),
            dropped_total: 0,
            step_probes: Vec::new(),
            motion_probes: Vec::new(),
            motion_seen: Vec::new(),
            motion_seen_before: Vec::new(),
            last: StepReport::default(),
            timings: UpdateTimings::default(),
        })
    }

    /// The law settings.
    pub fn settings(&self) -> &Settings {
        &self.settings
    }

    /// The coupling knobs (with the automatic stiffness scale, `stiffness_scale` is the one the last
    /// update used).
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
    /// without a parent body, a shape other than ball, cuboid, capsule, cylinder or convex
    /// polyhedron, or a shape other than a ball for a bonded material (only balls bond).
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
        let (kind, r0) = ShapeKind::of(co, collider)?;
        if entry.material.bonds() && !matches!(kind, ShapeKind::Ball) {
            return Err(PowderError::BondedShape {
                collider: collider.into_raw_parts(),
                shape: format!("{:?}", co.shape().shape_type()),
            });
        }
        let volume = 4.0 / 3.0 * std::f64::consts::PI * r0.powi(3);
        let mass = entry.material.alpha_min * entry.material.solid_density * volume;
        co.set_mass(mass as Real);
        if let Some(rb) = bodies.get_mut(parent) {
            rb.wake_up(true);
        }

        let i = self.table.len();
        self.index.insert(collider, i);
        self.table.push(NewGranule {
            handle: collider,
            material_of: material.0 as u32,
            state: GranuleState::new(&entry.material),
            shape: kind,
            r0,
            mass,
            bond_strength: entry.material.bond_strength_pa,
        });
        Ok(i)
    }

    /// Drops the granules whose collider is no longer in `colliders` (also done at the start
    /// of every update); returns how many. Order of the others is kept.
    pub fn drop_removed(&mut self, colliders: &ColliderSet) -> usize {
        // The common case, nothing removed, allocates nothing.
        if self
            .table
            .handles
            .iter()
            .all(|&h| colliders.get(h).is_some())
        {
            return 0;
        }
        let keep: Vec<bool> = self
            .table
            .handles
            .iter()
            .map(|&h| colliders.get(h).is_some())
            .collect();
        let dropped = keep.iter().filter(|k| !**k).count();
        if dropped == 0 {
            return 0;
        }
        self.table.retain(&keep);
        self.index.rebuild(&self.table.handles);
        self.dropped_total += dropped;
        dropped
    }

    /// One update after a Rapier step: gather the contact forces, run the coupled law on
    /// every granule, rescale the colliders that changed.
    ///
    /// Atomic: the gather and the law write into scratch storage, committed only once every
    /// granule's law has stepped. On an error every granule's state, force sums and radius,
    /// the colliders, the boundary forces and the last report are as before the call, and
    /// granules whose collider was removed are still to be dropped. The errors of bad input:
    /// a time step `dt` that is not positive and finite ([`PowderError::NonFinite`],
    /// [`PowderError::OutOfRange`]); a granule whose body was removed without its collider
    /// ([`PowderError::NoParentBody`]: remove the collider too, and the next update drops
    /// the granule); a granule whose centre, contact force or contact stiffness is not
    /// finite ([`PowderError::NonFiniteGranule`], naming its collider: a NaN read through
    /// `max(0, ...)` would be a silent zero); a law fed a non-finite pressure
    /// ([`GranuleState::step`]). The misuse: an update with no Rapier step since the last
    /// ([`PowderError::NotStepped`]), told by the contacts of the colliders the last update
    /// resized and by the granule bodies the step before it moved; a world at rest whose
    /// last update resized nothing cannot tell, nor can a repeat of the first update that
    /// resized nothing, and [`PowderPipeline::step_world`] cannot repeat.
    pub fn update(&mut self, sets: RapierSets<'_>) -> Result<StepReport, PowderError> {
        let RapierSets {
            bodies,
            colliders,
            narrow_phase,
            integration_parameters: params,
            impulse_joints,
        } = sets;
        let start = Instant::now();
        // The law integrates over the step: a step that is not positive and finite would
        // skip it (or poison it) without a word.
        let dt = params.dt as f64;
        if !dt.is_finite() {
            return Err(PowderError::NonFinite {
                quantity: "integration_parameters.dt",
                value: dt,
            });
        }
        if dt <= 0.0 {
            return Err(PowderError::OutOfRange {
                field: "integration_parameters.dt".into(),
                value: dt,
                allowed: "(0, inf) s: the law integrates each granule over the step".into(),
            });
        }
        self.check_stepped(narrow_phase, bodies)?;
        let bonding = self.table.bond_strength.iter().any(Option::is_some) || self.bonds.len() > 0;
        let mut joints = match impulse_joints {
            None if bonding => return Err(PowderError::BondsNeedJoints),
            joints => joints,
        };
        self.resolve_stiffness_scale(params)?;
        // One pass over the granule colliders: the refresh also finds removed ones, which
        // are dropped once the update has committed (a removed granule's law is not run).
        let all_present = self.refresh_reach(colliders)?;
        let refreshed = Instant::now();
        let GatherOutput {
            boundary,
            max_overlap,
            overlap_sum,
            overlap_count,
        } = gather(
            &GatherContext {
                granules: GranuleView {
                    index: &self.index,
                    shape: &self.table.shape,
                    mass: &self.table.mass,
                    radius: &self.table.radius,
                    sphere: &self.next.sphere,
                    skip: true,
                },
                narrow_phase,
                colliders,
                bodies,
                params,
                law_force: self.config.law_force,
                relief_factor: self.config.relief_factor,
                solver_list: true,
            },
            GranuleSums {
                sums: &mut self.next.sums,
                candidates: &mut self.candidates,
                ball_readings: &mut self.ball_readings,
            },
        );

        if bonding {
            self.bond_omega.clear();
            let (states, materials) = (&self.table.state, &self.materials);
            self.bond_omega.extend(
                self.table
                    .material_of
                    .iter()
                    .zip(states)
                    .map(|(&m, s)| materials[m as usize].params.omega(s.alpha())),
            );
            let mut step = std::mem::take(&mut self.bond_step);
            let cx = self.bond_context(colliders, bodies, params, &self.next.sphere);
            if let Some(joints) = joints.as_deref() {
                self.bonds.read(&cx, joints, &self.candidates, &mut step);
            }
            self.bond_step = step;
        }
        let gathered = Instant::now();
        let law_runs = !self.frozen;
        if law_runs {
            self.run_law(dt, (!all_present).then_some(&*colliders), bonding)?;
        }
        let stepped = Instant::now();
        self.commit(law_runs);
        self.boundary = boundary;
        if let (true, Some(joints)) = (bonding, joints.as_deref_mut()) {
            let softness = SpringCoefficients::new(
                params.contact_softness.natural_frequency,
                params.contact_softness.damping_ratio,
            );
            let mut network = std::mem::take(&mut self.bonds);
            let cx = self.bond_context(colliders, bodies, params, &self.table.sphere);
            network.commit(&self.bond_step, &cx, softness, joints);
            self.bonds = network;
        }
        let dropped = if all_present {
            0
        } else {
            self.drop_removed(colliders)
        };
        let resized = self.rescale(colliders, bodies);
        self.record_motion_probes(colliders, bodies);
        if let (true, Some(joints)) = (bonding, joints) {
            self.bonds
                .follow_radii(&self.index, &self.table.radius, joints);
        }
        self.timings = UpdateTimings {
            refresh: refreshed - start,
            gather: gathered - refreshed,
            law: stepped - gathered,
            rescale: stepped.elapsed(),
        };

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
            granules: self.table.handles.len(),
            dropped,
            resized,
            max_overlap,
            mean_overlap,
            overlap_warning,
            bonds: self.bonds.counts(),
        };
        Ok(self.last.clone())
    }

    /// The gather's two routes on the world as it is (built against the patched Rapier of
    /// `patches/` only): the wall time of reading the pairs from the solver's list and of
    /// walking the contact graph, in the order `walk_first` says, and the largest relative
    /// difference of their per-granule sums. For `benches/plugin.rs`; changes nothing.
    #[cfg(rapier_solver_pairs)]
    #[doc(hidden)]
    pub fn compare_gather_routes(
        &mut self,
        world: &PhysicsWorld,
        walk_first: bool,
    ) -> ([std::time::Duration; 2], f64) {
        let mut sums = [
            vec![ContactSum::default(); self.table.handles.len()],
            vec![ContactSum::default(); self.table.handles.len()],
        ];
        let mut times = [std::time::Duration::ZERO; 2];
        let order = if walk_first { [1, 0] } else { [0, 1] };
        for route in order {
            let start = Instant::now();
            gather(
                &GatherContext {
                    granules: GranuleView {
                        index: &self.index,
                        shape: &self.table.shape,
                        mass: &self.table.mass,
                        radius: &self.table.radius,
                        sphere: &self.table.sphere,
                        skip: true,
                    },
                    narrow_phase: &world.narrow_phase,
                    colliders: &world.colliders,
                    bodies: &world.bodies,
                    params: &world.integration_parameters,
                    law_force: self.config.law_force,
                    relief_factor: self.config.relief_factor,
                    solver_list: route == 0,
                },
                GranuleSums {
                    sums: &mut sums[route],
                    candidates: &mut self.candidates,
                    ball_readings: &mut self.ball_readings,
                },
            );
            times[route] = start.elapsed();
        }
        let rel = |a: f64, b: f64| {
            let scale = a.abs().max(b.abs());
            if scale > 0.0 {
                (a - b).abs() / scale
            } else {
                0.0
            }
        };
        let diff = sums[0]
            .iter()
            .zip(&sums[1])
            .map(|(a, b)| rel(a.force, b.force).max(rel(a.stiffness, b.stiffness)))
            .fold(0.0, f64::max);
        (times, diff)
    }

    /// [`PowderPipeline::update`] on a [`PhysicsWorld`].
    pub fn update_world(&mut self, world: &mut PhysicsWorld) -> Result<StepReport, PowderError> {
        self.update(RapierSets::from_world(world))
    }

    /// One Rapier step of `world`, then [`PowderPipeline::update_world`]: the one-call form
    /// of "update once after every step".
    pub fn step_world(&mut self, world: &mut PhysicsWorld) -> Result<StepReport, PowderError> {
        world.step();
        self.update_world(world)
    }

    /// What the bond passes read: the granules as this update refreshed them.
    fn bond_context<'a>(
        &'a self,
        colliders: &'a ColliderSet,
        bodies: &'a RigidBodySet,
        params: &IntegrationParameters,
        spheres: &'a [GranuleSphere],
    ) -> BondContext<'a> {
        BondContext {
            granules: BondGranules {
                index: &self.index,
                handles: &self.table.handles,
                strength: &self.table.bond_strength,
                omega: &self.bond_omega,
                radius: &self.table.radius,
                r0: &self.table.r0,
                spheres,
            },
            bodies,
            colliders,
            substeps_over_dt: params.num_solver_iterations.max(1) as f64 / params.dt as f64,
            dt: params.dt as f64,
            settle_updates: (bonds::BOND_SETTLE_S / params.dt as f64).round() as u64,
            stiffness_scale: self.config.stiffness_scale,
        }
    }

    /// Step 1: each granule's centre, the step's motion and its reach (see
    /// [`contact_forces`]'s skip test), into the next step's buffers, which it sizes for the
    /// granules. One pass over the granule colliders in registration order. Returns whether
    /// every granule's collider is still in the set, or the first granule whose collider has
    /// lost its body or whose centre is not finite (a NaN position reads as no overlap:
    /// nothing downstream would notice).
    fn refresh_reach(&mut self, colliders: &ColliderSet) -> Result<bool, PowderError> {
        let n = self.table.handles.len();
        let next = &mut self.next;
        next.sphere.resize(n, GranuleSphere::UNKNOWN);
        next.motion.resize(n, Real::INFINITY);
        next.sums.resize(n, ContactSum::default());
        next.p_this.resize(n, 0.0);
        if let Some(&fill) = self.table.state.first() {
            next.state.resize(n, fill);
        }
        let mut all_present = true;
        for i in 0..n {
            let Some(co) = colliders.get(self.table.handles[i]) else {
                all_present = false;
                // No centre: a removed granule is never skipped (and dropped after the law).
                next.sphere[i] = GranuleSphere::UNKNOWN;
                next.motion[i] = Real::INFINITY;
                continue;
            };
            // A body removed without its colliders leaves them standalone: such a granule
            // would compact as a fixed collider with no mass to move.
            if co.parent().is_none() {
                return Err(PowderError::NoParentBody {
                    collider: self.table.handles[i].into_raw_parts(),
                });
            }
            let c = co.position().translation.to_array();
            if let Some(&x) = c.iter().find(|x| !x.is_finite()) {
                return Err(PowderError::NonFiniteGranule {
                    collider: self.table.handles[i].into_raw_parts(),
                    quantity: "centre",
                    value: x as f64,
                });
            }
            let old = self.table.sphere[i].centre;
            let moved =
                ((c[0] - old[0]).powi(2) + (c[1] - old[1]).powi(2) + (c[2] - old[2]).powi(2))
                    .sqrt();
            // NaN (first update) compares false: such a granule is never skipped.
            let moved = if moved >= 0.0 { moved } else { Real::INFINITY };
            let recent = moved.max(self.table.motion[i]);
            next.motion[i] = moved;
            let reach = match self.table.shape[i] {
                ShapeKind::Ball => self.table.radius[i] as Real + co.contact_skin() + 2.0 * recent,
                ShapeKind::Scaled(_) => Real::INFINITY,
            };
            next.sphere[i] = GranuleSphere {
                centre: c,
                reach,
                radius: self.table.radius[i],
                mass: self.table.mass[i],
            };
        }
        Ok(all_present)
    }

    /// Makes the next step's buffers the pipeline's own (the stepped laws too when
    /// `law_ran`); the pipeline's previous vectors become the next step's buffers.
    fn commit(&mut self, law_ran: bool) {
        let next = &mut self.next;
        std::mem::swap(&mut self.table.sphere, &mut next.sphere);
        std::mem::swap(&mut self.table.motion, &mut next.motion);
        std::mem::swap(&mut self.table.sums, &mut next.sums);
        if law_ran {
            std::mem::swap(&mut self.table.state, &mut next.state);
            std::mem::swap(&mut self.table.p_this, &mut next.p_this);
        }
    }

    /// Step 3: the coupled law on every granule, in parallel above the threshold, from the
    /// committed states and the gathered sums into the next step's states. The result does
    /// not depend on the thread count: every granule is independent, and the error is that
    /// of the first failing granule in registration order. With `removed` (some colliders
    /// left the set) a granule whose collider is gone keeps its state: it is dropped next.
    fn run_law(
        &mut self,
        dt: f64,
        removed: Option<&ColliderSet>,
        bonding: bool,
    ) -> Result<(), PowderError> {
        let tension = bonding.then_some(&*self.bond_step.tension);
        let parallel = self.table.handles.len() >= self.config.parallel_threshold;
        let materials = &self.materials;
        let NextStep {
            sums,
            state: next_state,
            p_this: next_p_this,
            ..
        } = &mut self.next;
        let sums = &*sums;
        let (radius, r0, law_radius) = (&self.table.radius, &self.table.r0, &self.table.law_radius);
        let (state, p_this) = (&self.table.state, &self.table.p_this);
        let (material_of, handles) = (&self.table.material_of, &self.table.handles);
        let scale = self.config.stiffness_scale;
        let return_mapping = self.config.return_mapping;
        let work = |(i, (next, p_next)): (usize, (&mut GranuleState, &mut f64))| {
            *next = state[i];
            *p_next = p_this[i];
            if removed.is_some_and(|c| c.get(handles[i]).is_none()) {
                return Ok(());
            }
            let entry = &materials[material_of[i] as usize];
            for (quantity, value) in [
                ("contact force", sums[i].force),
                ("contact stiffness", sums[i].stiffness),
            ] {
                if !value.is_finite() {
                    return Err(PowderError::NonFiniteGranule {
                        collider: handles[i].into_raw_parts(),
                        quantity,
                        value,
                    });
                }
            }
            let granule = ContactLoad {
                force: sums[i].force,
                stiffness: sums[i].stiffness,
                radius: radius[i],
                r0: r0[i],
                modulus: scale * entry.material.youngs_modulus,
                beta: entry.beta,
                tension: tension.map_or(0.0, |t| t[i]),
            };
            let p = if return_mapping {
                granule.consistent_pressure_knowing(next, dt, &entry.params, Some(law_radius[i]))
            } else {
                granule.pressure_at(radius[i])
            };
            next.step(p, dt, &entry.params)?;
            *p_next = p;
            Ok::<(), PowderError>(())
        };
        let first_error = if parallel {
            next_state
                .par_iter_mut()
                .zip(next_p_this.par_iter_mut())
                .enumerate()
                .filter_map(|g| work(g).err())
                .find_first(|_| true)
        } else {
            next_state
                .iter_mut()
                .zip(next_p_this.iter_mut())
                .enumerate()
                .find_map(|g| work(g).err())
        };
        first_error.map_or(Ok(()), Err)
    }
}
