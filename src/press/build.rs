//! Building the press: the world, the die wall's staves, the punches and the random
//! placement of the fill; the [`Press`] itself and its one step.

use std::collections::HashMap;
use std::f64::consts::PI;

use crate::rapier::prelude::*;

use super::config::{FrictionConfig, PressConfig};
use super::record::PressRow;
use crate::coupling::{MaterialId, PowderPipeline};
use crate::error::PowderError;
use crate::rng::SplitMix;
use crate::stiffness::StiffnessScale;

/// Handles of the press's bodies.
#[derive(Debug, Clone)]
pub(super) struct Parts {
    pub(super) lower_body: RigidBodyHandle,
    pub(super) lower: ColliderHandle,
    pub(super) upper_body: RigidBodyHandle,
    pub(super) upper: ColliderHandle,
    /// The die wall's staves: body, collider and the outward normal `(cos, sin)` in `x, z`.
    pub(super) staves: Vec<(RigidBodyHandle, ColliderHandle, [f64; 2])>,
}

/// A punch press being run: the world, the plugin and the record.
pub struct Press {
    pub(super) config: PressConfig,
    /// The Rapier world.
    pub world: PhysicsWorld,
    /// The powder plugin.
    pub powder: PowderPipeline,
    pub(super) parts: Parts,
    /// The stiffness scale `s`.
    pub(super) scale: StiffnessScale,
    pub(super) bore_radius: f64,
    /// The excluded layer, m: the die's surfaces stand this far outside the nominal die
    /// ([`DieConfig::excluded_layer_radii`](super::DieConfig::excluded_layer_radii)).
    pub(super) layer: f64,
    /// The polygon bore's area, m^2.
    pub(super) bore_area: f64,
    /// The granules' solid volume, m^3.
    pub(super) solid_volume: f64,
    /// The punch faces' heights, m.
    pub(super) upper_y: f64,
    pub(super) lower_y: f64,
    /// The wall's top, m: the die's, plus the feed frame's while it stands.
    pub(super) wall_top: f64,
    pub(super) step: usize,
    pub(super) compression_start: usize,
    /// Whether the compression ended on its step budget, short of a target.
    pub(super) compression_budget_spent: bool,
    /// Simulated time, s, and its value when compression started.
    pub(super) clock_s: f64,
    pub(super) compression_clock_s: f64,
    pub(super) rows: Vec<PressRow>,
    /// The largest and the mean overlap of the last update.
    pub(super) last_overlap: (f64, f64),
    /// The largest overlap under load (compression and dwell) so far.
    pub(super) max_overlap: f64,
    pub(super) granule_count: usize,
    pub(super) material: MaterialId,
    /// The diametral test's record.
    pub(super) diametral_rows: Vec<super::DiametralRow>,
    /// The bonds formed, set and broken so far (`standing`: after the last step).
    pub(super) bond_tally: crate::BondCounts,
}

/// The die wall touches granules, never the punches: a dynamic (force-loaded) punch would
/// otherwise catch on the wall's staves.
const WALL_GROUPS: InteractionGroups = InteractionGroups::new(
    Group::GROUP_1,
    Group::ALL.difference(Group::GROUP_2),
    InteractionTestMode::And,
);
/// The punches' groups (see [`WALL_GROUPS`]).
const PUNCH_GROUPS: InteractionGroups = InteractionGroups::new(
    Group::GROUP_2,
    Group::ALL.difference(Group::GROUP_1),
    InteractionTestMode::And,
);

/// The wall's friction combine rule: it outranks the granules' Average, so granule-wall
/// friction is exactly `granule_wall` (Min when it is below the granule friction, Max above).
fn wall_combine_rule(f: &FrictionConfig) -> CoefficientCombineRule {
    if f.granule_wall <= f.granule_granule {
        CoefficientCombineRule::Min
    } else {
        CoefficientCombineRule::Max
    }
}

/// The excluded layer, m ([`DieConfig::excluded_layer_radii`](super::DieConfig::excluded_layer_radii)
/// mean granule radii).
pub(super) fn excluded_layer(config: &PressConfig) -> f64 {
    1e-3 * config.die.excluded_layer_radii * config.granules.mean_radius_mm
}

/// The radius of the wall's faces, m: the bore radius plus the excluded layer.
fn face_radius(config: &PressConfig) -> f64 {
    0.5e-3 * config.die.bore_diameter_mm + excluded_layer(config)
}

/// The die wall's and the punches' thickness, m: four granule radii, at least a fifth of the
/// bore radius.
fn wall_thickness(config: &PressConfig) -> f64 {
    (4.0 * 1e-3 * config.granules.mean_radius_mm).max(0.1e-3 * config.die.bore_diameter_mm)
}

/// Inserts the die wall from the lower punch face up to `height`, m: a ring of overlapping
/// fixed staves whose flat faces lie the excluded layer outside the bore radius.
pub(super) fn insert_wall(
    world: &mut PhysicsWorld,
    config: &PressConfig,
    height: f64,
) -> Vec<(RigidBodyHandle, ColliderHandle, [f64; 2])> {
    let bore_radius = face_radius(config);
    let segments = config.die.wall_segments;
    let thickness = wall_thickness(config);
    let half_width = (bore_radius + thickness) * (PI / segments as f64).tan() * 1.05;
    let wall_mu = config.friction.granule_wall as Real;
    let wall_rule = wall_combine_rule(&config.friction);
    let mut staves = Vec::with_capacity(segments);
    for k in 0..segments {
        let theta = 2.0 * PI * k as f64 / segments as f64;
        let (s, c) = theta.sin_cos();
        let centre = bore_radius + 0.5 * thickness;
        let (b, h) = world.insert(
            RigidBodyBuilder::fixed()
                .translation(Vector::new(
                    (centre * c) as Real,
                    (0.5 * height) as Real,
                    (centre * s) as Real,
                ))
                .rotation(Vector::new(0.0, -theta as Real, 0.0)),
            ColliderBuilder::cuboid(
                (0.5 * thickness) as Real,
                (0.5 * height) as Real,
                half_width as Real,
            )
            .friction(wall_mu)
            .friction_combine_rule(wall_rule)
            .collision_groups(WALL_GROUPS),
        );
        staves.push((b, h, [c, s]));
    }
    staves
}

/// A kinematic punch (a cylinder 0.5% narrower than the wall's faces) whose face is at
/// `face_y`, m, facing up (`up`, the lower punch) or down; returns its body and collider.
fn insert_punch(
    world: &mut PhysicsWorld,
    config: &PressConfig,
    face_y: f64,
    up: bool,
) -> (RigidBodyHandle, ColliderHandle) {
    let bore_radius = face_radius(config);
    let punch_r = (bore_radius * 0.995) as Real;
    let punch_half = (0.5 * wall_thickness(config)) as Real;
    let centre = if up {
        face_y as Real - punch_half
    } else {
        face_y as Real + punch_half
    };
    world.insert(
        RigidBodyBuilder::kinematic_position_based().translation(Vector::new(0.0, centre, 0.0)),
        ColliderBuilder::cylinder(punch_half, punch_r)
            .friction(config.friction.granule_wall as Real)
            .friction_combine_rule(wall_combine_rule(&config.friction))
            .collision_groups(PUNCH_GROUPS),
    )
}

/// The world of the fill: its time step, solver counts and contact springs, Rapier's
/// `length_unit` the mean granule diameter, the corrective-velocity cap raised (loaded
/// contacts creep under the default), real gravity.
fn fill_world(config: &PressConfig) -> PhysicsWorld {
    let n = &config.numerics;
    let mut world = PhysicsWorld::default();
    let ip = &mut world.integration_parameters;
    ip.dt = n.fill_dt_s as Real;
    ip.length_unit = (2e-3 * config.granules.mean_radius_mm) as Real;
    ip.num_solver_iterations = n.substeps;
    ip.num_internal_pgs_iterations = n.pgs_iterations;
    crate::numerics::set_contact_frequency(
        ip,
        n.fill_contact_frequency_hz
            .unwrap_or(n.contact_frequency_hz),
        n.contact_damping_ratio,
    );
    ip.normalized_max_corrective_velocity =
        crate::numerics::NORMALIZED_MAX_CORRECTIVE_VELOCITY as Real;
    world.gravity = Vector::new(0.0, -9.81, 0.0);
    world
}

/// Random sequential placement without overlap in a bore of `bore_radius`, m, layer by layer
/// upward: each granule (in the order of `radii`) is tried at uniform random points of a
/// slab `4 r_max` high above a floor that rises by `r_max / 2` every 200 failed tries.
/// Returns the centres and radii, m; deterministic in `seed`.
fn place_granules(radii: &[f64], bore_radius: f64, seed: u64) -> Vec<([f64; 3], f64)> {
    let r_max = radii.iter().cloned().fold(0.0, f64::max);
    let mut rng = SplitMix::new(seed);
    let mut placed: Vec<([f64; 3], f64)> = Vec::with_capacity(radii.len());
    let cell = 2.0 * r_max;
    let mut grid: HashMap<(i64, i64, i64), Vec<usize>> = HashMap::new();
    let key = |p: [f64; 3]| {
        (
            (p[0] / cell).floor() as i64,
            (p[1] / cell).floor() as i64,
            (p[2] / cell).floor() as i64,
        )
    };
    // Whether a ball at `p` of radius `r` overlaps none placed (the grid's cells around it).
    let is_free = |grid: &HashMap<(i64, i64, i64), Vec<usize>>,
                   placed: &[([f64; 3], f64)],
                   p: [f64; 3],
                   r: f64| {
        let (i, j, k) = key(p);
        for di in -1..=1 {
            for dj in -1..=1 {
                for dk in -1..=1 {
                    let Some(list) = grid.get(&(i + di, j + dj, k + dk)) else {
                        continue;
                    };
                    for &q in list {
                        let (c, rq) = placed[q];
                        let d2 =
                            (c[0] - p[0]).powi(2) + (c[1] - p[1]).powi(2) + (c[2] - p[2]).powi(2);
                        if d2 < (r + rq).powi(2) * 1.0001 {
                            return false;
                        }
                    }
                }
            }
        }
        true
    };
    let mut y_floor = 0.0f64;
    for &r in radii {
        let mut attempts = 0usize;
        loop {
            attempts += 1;
            if attempts.is_multiple_of(200) {
                y_floor += 0.5 * r_max;
            }
            let reach = bore_radius - r * 1.05;
            let (x, z) = loop {
                let x = (2.0 * rng.next_f64() - 1.0) * reach;
                let z = (2.0 * rng.next_f64() - 1.0) * reach;
                if x * x + z * z <= reach * reach {
                    break (x, z);
                }
            };
            let y = y_floor + r + rng.next_f64() * 4.0 * r_max;
            let p = [x, y, z];
            if is_free(&grid, &placed, p, r) {
                grid.entry(key(p)).or_default().push(placed.len());
                placed.push((p, r));
                break;
            }
        }
    }
    placed
}

impl Press {
    /// Builds the die, fills it and returns the press ready to settle.
    pub fn new(config: PressConfig) -> Result<Press, PowderError> {
        config.validate()?;
        let mut coupling = config.coupling;
        let scale = config.stiffness_scale();
        coupling.stiffness_scale = scale.value();
        let mut powder = PowderPipeline::new(config.settings, coupling)?;
        let material = powder.add_material(config.material)?;
        let mut world = fill_world(&config);

        let bore_radius = 0.5e-3 * config.die.bore_diameter_mm;
        let segments = config.die.wall_segments;
        let bore_area = segments as f64 * bore_radius.powi(2) * (PI / segments as f64).tan();
        let height = 1e-3 * config.die.height_mm;
        // With a feed frame the wall stands die + frame high while filling; it is cut to the
        // die's height once the bed has settled.
        let frame = 1e-3 * config.die.feed_frame_mm;
        // The die's surfaces stand the excluded layer outside the nominal die: `lower_y` and
        // `upper_y` are the nominal faces, the punches' colliders `layer` beyond them.
        let layer = excluded_layer(&config);
        let staves = insert_wall(&mut world, &config, height + frame);
        let (lower_body, lower) = insert_punch(&mut world, &config, -layer, true);
        let upper_start = height + frame + 2.0 * wall_thickness(&config);
        let (upper_body, upper) = insert_punch(&mut world, &config, upper_start + layer, false);

        let placed = place_granules(
            &config.radii_m(),
            face_radius(&config),
            config.granules.seed,
        );
        let mu = config.friction.granule_granule as Real;
        for &(p, r) in &placed {
            let (_, c) = world.insert(
                RigidBodyBuilder::dynamic()
                    .translation(Vector::new(p[0] as Real, p[1] as Real, p[2] as Real))
                    .can_sleep(false)
                    // A ball's inertia is isotropic: its gyroscopic torque is zero, and
                    // Rapier's per-substep correction of it only costs time.
                    .gyroscopic_forces_enabled(false),
                ColliderBuilder::ball(r as Real)
                    .friction(mu)
                    .restitution(0.0),
            );
            powder.add_granule(c, material, &mut world.colliders, &mut world.bodies)?;
        }
        let solid_volume = powder.totals().solid_volume;
        let granule_count = powder.len();
        Ok(Press {
            config,
            world,
            powder,
            parts: Parts {
                lower_body,
                lower,
                upper_body,
                upper,
                staves,
            },
            scale,
            bore_radius,
            layer,
            bore_area,
            solid_volume,
            upper_y: upper_start,
            lower_y: 0.0,
            wall_top: height + frame,
            step: 0,
            compression_start: 0,
            compression_budget_spent: false,
            clock_s: 0.0,
            compression_clock_s: 0.0,
            rows: Vec::new(),
            last_overlap: (0.0, 0.0),
            max_overlap: 0.0,
            granule_count,
            material,
            diametral_rows: Vec::new(),
            bond_tally: crate::BondCounts::default(),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &PressConfig {
        &self.config
    }

    /// The rows recorded so far.
    pub fn rows(&self) -> &[PressRow] {
        &self.rows
    }

    /// The bonds formed, set and broken since the start, summed over every step, and the
    /// bonds standing after the last (all zero unless the material bonds).
    pub fn bond_tally(&self) -> crate::BondCounts {
        self.bond_tally
    }

    /// The diametral test's record, one row a step (empty without the test).
    pub fn diametral_rows(&self) -> &[super::DiametralRow] {
        &self.diametral_rows
    }

    /// The stiffness scale in use.
    pub fn stiffness_scale(&self) -> StiffnessScale {
        self.scale
    }

    /// The material id of the granules.
    pub fn material(&self) -> MaterialId {
        self.material
    }

    /// Steps taken so far.
    pub fn steps(&self) -> usize {
        self.step
    }

    /// The punch cylinders' half height, m.
    fn punch_half_height(&self) -> f64 {
        self.world.colliders[self.parts.lower]
            .shape()
            .as_cylinder()
            .map_or(0.0, |c| c.half_height) as f64
    }

    /// Moves the kinematic punches' faces to the excluded layer beyond `lower_y` and
    /// `upper_y` over the next step.
    pub(super) fn set_punches(&mut self) {
        let half = self.punch_half_height() + self.layer;
        self.world.bodies[self.parts.lower_body].set_next_kinematic_translation(Vector::new(
            0.0,
            (self.lower_y - half) as Real,
            0.0,
        ));
        self.world.bodies[self.parts.upper_body].set_next_kinematic_translation(Vector::new(
            0.0,
            (self.upper_y + half) as Real,
            0.0,
        ));
    }

    /// One Rapier step and one plugin update.
    pub(super) fn advance(&mut self) -> Result<(), PowderError> {
        self.set_punches();
        self.world.step();
        let report = self.powder.update_world(&mut self.world)?;
        self.last_overlap = (report.max_overlap, report.mean_overlap);
        let (b, t) = (report.bonds, &mut self.bond_tally);
        t.formed += b.formed;
        t.set += b.set;
        t.broken_tension += b.broken_tension;
        t.broken_shear += b.broken_shear;
        t.broken_range += b.broken_range;
        t.removed += b.removed;
        t.parted += b.parted;
        t.standing = b.standing;
        self.step += 1;
        self.clock_s += self.world.integration_parameters.dt as f64;
        Ok(())
    }

    /// Cuts the die wall to the die's height (the feed frame goes).
    pub(super) fn remove_feed_frame(&mut self) {
        for (body, _, _) in std::mem::take(&mut self.parts.staves) {
            self.world.remove_body(body);
        }
        let die_top = 1e-3 * self.config.die.height_mm;
        self.parts.staves = insert_wall(&mut self.world, &self.config, die_top);
        self.wall_top = die_top;
    }

    /// Sets the granules' linear and angular damping, 1/s.
    pub(super) fn damp_granules(&mut self, per_s: f64) {
        for &c in self.powder.colliders() {
            if let Some(b) = self.world.colliders[c].parent() {
                let body = &mut self.world.bodies[b];
                body.set_linear_damping(per_s as Real);
                body.set_angular_damping(per_s as Real);
            }
        }
    }

    /// The upper punch's nominal face height, m (from its body): its collider's face less
    /// the excluded layer.
    pub(super) fn upper_face(&self) -> f64 {
        let half = self.world.colliders[self.parts.upper]
            .shape()
            .as_cylinder()
            .map_or(0.0, |c| c.half_height) as f64;
        self.world.bodies[self.parts.upper_body].translation().y as f64 - half - self.layer
    }

    /// The upper punch made dynamic for force loading: its mass that of the granules, and a
    /// drag (linear damping) that holds it to a terminal speed of two bed heights per ramp
    /// under the target force, so it presses the bed quasi-statically instead of striking
    /// it (the forces are scaled by `s`, the punch's inertia is not). The drag vanishes at
    /// rest, so a held punch carries exactly the applied force.
    pub(super) fn make_upper_dynamic(&mut self, target_pressure_mpa: f64, ramp_s: f64) {
        let m = self.powder.totals().mass;
        let f = self
            .scale
            .simulated_force(target_pressure_mpa * 1e6 * self.bore_area);
        let height = (self.upper_y - self.lower_y).max(1e-9);
        let terminal = 2.0 * height / ramp_s.max(self.config.numerics.dt_s);
        let damping = f / (m * terminal);
        let b = &mut self.world.bodies[self.parts.upper_body];
        b.set_body_type(RigidBodyType::Dynamic, true);
        b.set_gravity_scale(0.0, true);
        b.set_enabled_rotations(false, false, false, true);
        b.set_enabled_translations(false, true, false, true);
        b.set_additional_mass(m as Real, true);
        b.set_linear_damping(damping as Real);
    }

    /// The upper punch made kinematic again where it stands.
    pub(super) fn make_upper_kinematic(&mut self) {
        self.upper_y = self.upper_face();
        let b = &mut self.world.bodies[self.parts.upper_body];
        b.set_body_type(RigidBodyType::KinematicPositionBased, true);
    }

    /// Sets the force on the dynamic upper punch for a punch pressure, MPa.
    pub(super) fn push_upper(&mut self, pressure_mpa: f64) {
        let f = self
            .scale
            .simulated_force(pressure_mpa * 1e6 * self.bore_area);
        let b = &mut self.world.bodies[self.parts.upper_body];
        b.reset_forces(true);
        b.add_force(Vector::new(0.0, -f as Real, 0.0), true);
    }
}
