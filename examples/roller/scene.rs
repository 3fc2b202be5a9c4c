//! The roller scene: a tray holding a layer of compactable granules (balls and cuboids), a
//! few ordinary rigid bodies, and a roller driven across the layer under a physical line load.
//!
//! Shared by `examples/roller/main.rs` and `tests/roller.rs` (included there with
//! `#[path]`), so the test checks the scene the example runs.
//!
//! # Units and scalings (docs/coupling.md, "The numerical stiffness scale")
//!
//! | quantity | rule | default scene |
//! |---|---|---|
//! | contact frequency `f` | the press's: stiff against a granule's inertia | 32 kHz |
//! | time step `dt` | `2 pi f dt / substeps = 2.5` (the press's, converged) | 4.97e-5 s |
//! | contact spring `k` | `0.5 m (2 pi f)^2`, `m` the granule's mass | 1.8e3 N/m |
//! | stiffness scale `s` | the overlap bound `Pi = s Y r / k = 0.05` | 3.7e-5 |
//! | length unit | the granule diameter | 0.6 mm |
//! | gravity | real (9.81 m/s^2) with the law frozen while the layer settles, then `s g` | |
//! | the roller's load | simulated force `s q L`, `q` the physical line load, `L` the roller's length | |
//!
//! # How the roller moves
//!
//! The roller is a dynamic cylinder whose axis lies across the track
//! (along z). Its axle is towed along the track by a carriage moving at the drive speed,
//! through a critically damped spring whose pull is capped at twice the load; its spin is
//! free, so it **rolls**, turned by its friction with the layer, as a towed compactor drum
//! or a wheel does (it slides only where the layer cannot hold it). A velocity set on the
//! body each step would be a drive of unbounded force: where the layer ahead jams it would
//! push the roller through the granules (overlaps of several radii), where a real drum stalls
//! or climbs. Its vertical motion is free: the constant load `s q L` (on top of its own,
//! scaled, weight) presses it into the layer, and how deep it sinks is the layer's answer.
//! Its other axes are locked (no drift across the track, no tilt).

use std::error::Error;
use std::f64::consts::PI;

use rapier_powder::numerics;
use rapier_powder::rapier::prelude::*;
use rapier_powder::{
    CouplingConfig, Material, PowderPipeline, RadiusMapping, Settings, StiffnessScale,
};

/// The material file the scene's granules are made of (MCC-like).
pub const MATERIAL_FILE: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/assets/materials/exponential/mcc.ron"
);

/// Real gravity, m/s^2.
const G: f64 = 9.81;

/// The overlap bound `Pi = s Y r / k` the stiffness scale is chosen for (the press's).
pub const OVERLAP_BOUND: f64 = 0.05;

/// Contact frequency while the layer settles under real gravity, Hz (the press's fill: soft
/// springs that a 2e-4 s step resolves).
const SETTLE_FREQUENCY_HZ: f64 = 3000.0;

/// Time step while the layer settles, s (the press's `fill_dt_s`).
const SETTLE_DT_S: f64 = 2e-4;

/// The granules' linear and angular damping once the roller is on, 1/s (the press's
/// `granule_damping_per_s`: damps rattling at rest; its drag at the roller's speed is
/// below 1e-4 of a loaded contact's force).
const GRANULE_DAMPING_PER_S: f64 = 2000.0;

/// The numbers a world of compactable granules needs (docs/coupling.md), derived from the
/// granule and the material.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Numerics {
    /// Time step, s: `2 pi f dt / substeps = 2.5`.
    pub dt_s: f64,
    /// Solver substeps a step.
    pub substeps: usize,
    /// Contact spring frequency `f`, Hz.
    pub contact_frequency_hz: f64,
    /// Stiffness scale `s`: simulated force = `s` x physical force.
    pub stiffness_scale: StiffnessScale,
    /// Rapier's length unit, m: the granule diameter.
    pub length_unit_m: f64,
    /// A granule's contact spring `k = 0.5 m (2 pi f)^2`, N/m.
    pub contact_stiffness_n_per_m: f64,
}

/// The numbers for granules of radius `radius_m` of `material` on contact springs of
/// `frequency_hz`, by `rapier_powder::numerics`' rules: `k = 0.5 m (2 pi f)^2`, the stiffness
/// scale from the overlap bound `s = Pi k / (Y r)` ([`StiffnessScale::for_granule`]), the time step
/// from `2 pi f dt / substeps = 2.5` at four substeps, the length unit the diameter.
pub fn numerics(
    radius_m: f64,
    material: &Material,
    frequency_hz: f64,
    overlap_bound: f64,
) -> Numerics {
    let mass = numerics::granule_mass(radius_m, material);
    let k = 0.5 * mass * (2.0 * PI * frequency_hz).powi(2);
    let substeps = numerics::SUBSTEPS;
    Numerics {
        dt_s: 2.5 * substeps as f64 / (2.0 * PI * frequency_hz),
        substeps,
        contact_frequency_hz: frequency_hz,
        stiffness_scale: StiffnessScale::for_granule(
            radius_m,
            material,
            frequency_hz,
            overlap_bound,
        ),
        length_unit_m: 2.0 * radius_m,
        contact_stiffness_n_per_m: k,
    }
}

/// The scene's knobs, in physical units (names carry the unit).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct RollerScene {
    /// Inner length of the tray along the track (x), mm.
    pub tray_length_mm: f64,
    /// Inner width of the tray across the track (z), mm.
    pub tray_width_mm: f64,
    /// Radius of the ball granules (the cuboids have the same volume), mm.
    pub granule_radius_mm: f64,
    /// Layers of granules placed (the layer settles from a loose lattice).
    pub layers: usize,
    /// Share of the granules that are cubes (the rest are balls), in [0, 1].
    pub cuboid_fraction: f64,
    /// Roller radius, mm.
    pub roller_radius_mm: f64,
    /// Roller length across the track, mm (centred: the layer beyond its ends is "beside").
    pub roller_length_mm: f64,
    /// Physical line load on the roller, N per mm of its length.
    pub line_load_n_per_mm: f64,
    /// Drive speed along the track, mm/s.
    pub roller_speed_mm_per_s: f64,
    /// Contact spring frequency while compacting, Hz.
    pub contact_frequency_hz: f64,
    /// Steps at most for the layer to settle under real gravity (it stops earlier once at rest).
    pub settle_steps: usize,
    /// Steps the loaded roller rests at its start before it is driven (it sinks in).
    pub press_steps: usize,
    /// Steps after the roller is lifted off, for the layer's elastic recovery.
    pub recover_steps: usize,
    /// Granule-granule and granule-roller friction coefficient.
    pub friction: f64,
    /// Seed of the placement jitter and of which granules are cubes.
    pub seed: u64,
}

impl Default for RollerScene {
    fn default() -> Self {
        RollerScene {
            tray_length_mm: 15.0,
            tray_width_mm: 10.8,
            granule_radius_mm: 0.3,
            layers: 4,
            cuboid_fraction: 0.3,
            roller_radius_mm: 2.4,
            roller_length_mm: 4.8,
            line_load_n_per_mm: 30.0,
            roller_speed_mm_per_s: 100.0,
            contact_frequency_hz: 32_000.0,
            settle_steps: 2000,
            press_steps: 400,
            recover_steps: 200,
            friction: 0.3,
            seed: 7,
        }
    }
}

impl RollerScene {
    /// A small tray for tests: a few hundred granules, a short track.
    pub fn quick() -> RollerScene {
        RollerScene {
            tray_length_mm: 9.6,
            tray_width_mm: 7.2,
            layers: 3,
            roller_radius_mm: 1.8,
            roller_length_mm: 2.4,
            settle_steps: 1200,
            press_steps: 200,
            recover_steps: 100,
            ..RollerScene::default()
        }
    }

    /// Checks every field: the first one out of range is the error, naming the field, its
    /// value and the allowed range.
    pub fn validate(&self) -> Result<(), String> {
        let positive = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(format!("{name} = {v} is out of range: allowed (0, inf)"))
            }
        };
        positive("tray_length_mm", self.tray_length_mm)?;
        positive("tray_width_mm", self.tray_width_mm)?;
        positive("granule_radius_mm", self.granule_radius_mm)?;
        positive("roller_radius_mm", self.roller_radius_mm)?;
        positive("roller_length_mm", self.roller_length_mm)?;
        positive("line_load_n_per_mm", self.line_load_n_per_mm)?;
        positive("roller_speed_mm_per_s", self.roller_speed_mm_per_s)?;
        positive("contact_frequency_hz", self.contact_frequency_hz)?;
        if !(0.0..=1.0).contains(&self.cuboid_fraction) {
            return Err(format!(
                "cuboid_fraction = {} is out of range: allowed [0, 1]",
                self.cuboid_fraction
            ));
        }
        if !(self.friction.is_finite() && self.friction >= 0.0) {
            return Err(format!(
                "friction = {} is out of range: allowed [0, inf)",
                self.friction
            ));
        }
        if !(1..=20).contains(&self.layers) {
            return Err(format!(
                "layers = {} is out of range: allowed [1, 20]",
                self.layers
            ));
        }
        let d = 2.0 * self.granule_radius_mm;
        let width_max = self.tray_width_mm - 4.0 * d;
        if self.roller_length_mm > width_max {
            return Err(format!(
                "roller_length_mm = {} is out of range: allowed (0, {width_max}] (the tray's \
                 width less four granule diameters each side, so a layer lies beside the track)",
                self.roller_length_mm
            ));
        }
        if self.track_mm().0 >= self.track_mm().1 {
            return Err(format!(
                "roller_radius_mm = {} is out of range: allowed (0, {}) (the roller must fit \
                 the tray's length with room to travel)",
                self.roller_radius_mm,
                0.5 * (self.tray_length_mm - 3.0 * d)
            ));
        }
        let cells = (self.tray_length_mm / d) * (self.tray_width_mm / d) * self.layers as f64;
        if cells > 20_000.0 {
            return Err(format!(
                "tray_length_mm x tray_width_mm x layers = {cells:.0} granule places is out of \
                 range: allowed [1, 20000]"
            ));
        }
        Ok(())
    }

    /// The roller centre's start and end along the track, mm: a granule diameter and a half
    /// clear of the end walls.
    pub fn track_mm(&self) -> (f64, f64) {
        let clear = self.roller_radius_mm + 3.0 * self.granule_radius_mm;
        (
            -0.5 * self.tray_length_mm + clear,
            0.5 * self.tray_length_mm - clear,
        )
    }

    /// Steps the drive takes from the start to the end of the track.
    pub fn roll_steps(&self, dt_s: f64) -> usize {
        let (a, b) = self.track_mm();
        ((b - a) / self.roller_speed_mm_per_s / dt_s).ceil() as usize
    }
}

/// The stage a step ran in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Stage {
    /// The layer settles under real gravity, the law frozen.
    Settle,
    /// The compaction numerics and scaled gravity switched on, the law still frozen, until
    /// the springs shed the settling's overlaps.
    Relax,
    /// The loaded roller rests at its start.
    Press,
    /// The roller is driven along the track.
    Roll,
    /// The roller is lifted off; the layer recovers elastically.
    Recover,
}

/// An ordinary rigid body of the scene (not a granule) and what the test checks on it.
#[derive(Debug, Clone, Copy)]
pub struct Ordinary {
    /// Its name in reports.
    pub name: &'static str,
    /// Its body.
    pub body: RigidBodyHandle,
    /// Its collider.
    pub collider: ColliderHandle,
    /// Its collider's mass, kg, and shape's dimensions (half extents or radius), m, as
    /// built, bit for bit.
    pub built: (u64, [u64; 3]),
}

/// A collider's mass and shape dimensions as bits: a cuboid's half extents or a ball's
/// radius (the ordinary bodies' shapes).
pub fn fingerprint(co: &Collider) -> (u64, [u64; 3]) {
    let bits = |v: Real| (v as f64).to_bits();
    let dims = if let Some(c) = co.shape().as_cuboid() {
        let h = c.half_extents;
        [bits(h.x), bits(h.y), bits(h.z)]
    } else if let Some(b) = co.shape().as_ball() {
        [bits(b.radius), 0, 0]
    } else {
        [u64::MAX; 3]
    };
    (bits(co.mass()), dims)
}

/// The built scene and its state.
pub struct Roller {
    /// The scene's knobs.
    pub scene: RollerScene,
    /// The compaction numbers.
    pub numerics: Numerics,
    /// The Rapier world.
    pub world: PhysicsWorld,
    /// The plugin.
    pub powder: PowderPipeline,
    /// The ordinary bodies: two boxes on the tray's rim, a steel ball in a corner.
    pub ordinary: Vec<Ordinary>,
    /// The roller's body and collider, once placed.
    pub roller: Option<(RigidBodyHandle, ColliderHandle)>,
    /// Cube granules (the rest are balls).
    pub cuboids: usize,
    /// Steps run.
    pub steps: usize,
    /// The stage of the last step.
    pub stage: Stage,
    /// The roller's centre height right after it was placed on the layer, m.
    pub roller_start_y: f64,
    /// Sum and count of the physical vertical force of the granules on the roller over the
    /// roll, N (the load it carries: equals the line load times the length at equilibrium).
    pub roll_reaction: (f64, usize),
    /// How far along the track the roller's centre got, m.
    pub rolled_to_m: f64,
    /// Largest overlap over the radius while the roller is on, and the steps that warned.
    pub max_overlap: f64,
    /// Steps whose overlap passed the coupling's warning bound.
    pub overlap_warnings: usize,
}

/// Radius of the steel ball resting in a corner, in granule radii.
pub const BALL_RADII: f64 = 3.0;

/// The drive's natural frequency along the track, Hz: the roller follows its carriage within
/// a few milliseconds.
const DRIVE_HZ: f64 = 50.0;

/// The drive's largest pull along the track over the roller's load (a roller in its rut
/// pushes a bow wave: half the load stalled it half way).
const DRIVE_PULL: f64 = 2.0;

/// Thickness of the tray's floor and walls, m: wide enough for a box on the rim.
const WALL_M: f64 = 2e-3;

/// Half side of the aluminium boxes on the rim, m.
pub const BOX_HALF_M: f64 = 0.35 * WALL_M;

impl Roller {
    /// Builds the tray, the granules (on a jittered lattice above the floor, falling into
    /// place) and the ordinary bodies; the roller is placed once the layer has settled.
    pub fn new(scene: RollerScene) -> Result<Roller, Box<dyn Error>> {
        scene.validate()?;
        // Bonds off: a quarter of the layer is cubes, which do not bond, and the figures of
        // docs/roller.md are the unbonded layer's.
        let material = Material {
            bond_strength_pa: None,
            ..Material::from_ron_file(MATERIAL_FILE)?
        };
        let r = 1e-3 * scene.granule_radius_mm;
        let numerics = numerics(r, &material, scene.contact_frequency_hz, OVERLAP_BOUND);
        let settings = Settings::from_fix_command(
            "use_hardening exponential elastic_dilation yes alpha_relaxation_time 0 pressure_avg_time 0",
        )?;
        let coupling = CouplingConfig {
            stiffness_scale: numerics.stiffness_scale.value(),
            // The press's mapping: the bed's ball fraction stays near 0.5 as granules shrink.
            radius_mapping: RadiusMapping::Jammed { phi_jam: 0.45 },
            ..CouplingConfig::default()
        };
        let mut powder = PowderPipeline::new(settings, coupling)?;
        let mcc = powder.add_material(material)?;
        let mut world = rapier_powder::numerics::compaction_world(
            SETTLE_DT_S as Real,
            SETTLE_FREQUENCY_HZ as Real,
            G as Real,
            numerics.length_unit_m as Real,
        );
        world.integration_parameters.num_solver_iterations = numerics.substeps;

        let (hl, hw) = (0.5e-3 * scene.tray_length_mm, 0.5e-3 * scene.tray_width_mm);
        let t = WALL_M;
        let wall_h = (2.5 * r * scene.layers as f64 + 4.0 * r).max(1.5e-3);
        let fixed = |world: &mut PhysicsWorld, half: [f64; 3], centre: [f64; 3], mu: f64| {
            world.insert(
                RigidBodyBuilder::fixed().translation(Vector::new(
                    centre[0] as Real,
                    centre[1] as Real,
                    centre[2] as Real,
                )),
                ColliderBuilder::cuboid(half[0] as Real, half[1] as Real, half[2] as Real)
                    .friction(mu as Real)
                    .friction_combine_rule(CoefficientCombineRule::Min),
            )
        };
        // The floor is frictional (the layer does not slide on it); the walls are not.
        fixed(
            &mut world,
            [hl + 2.0 * t, 0.5 * t, hw + 2.0 * t],
            [0.0, -0.5 * t, 0.0],
            scene.friction,
        );
        for s in [-1.0, 1.0] {
            fixed(
                &mut world,
                [0.5 * t, 0.5 * wall_h, hw + t],
                [s * (hl + 0.5 * t), 0.5 * wall_h, 0.0],
                0.0,
            );
            fixed(
                &mut world,
                [hl, 0.5 * wall_h, 0.5 * t],
                [0.0, 0.5 * wall_h, s * (hw + 0.5 * t)],
                0.0,
            );
        }

        // Granules: a loose lattice (pitch 2.2 r across and up, odd layers shifted by half
        // a pitch) with a 0.05 r jitter; cuboids sit upright, turned about the vertical by up
        // to 15 degrees and tilted by up to 5 (their corners then stay 0.1 r inside the
        // lattice's cell). A cube of half side (pi / 6)^(1/3) r has a ball's volume.
        let cube_half = (PI / 6.0).cbrt() * r;
        let pitch = 2.2 * r;
        let mut rng = Lcg(scene.seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1);
        let mut cuboids = 0;
        for l in 0..scene.layers {
            let shift = if l % 2 == 1 { 0.5 * pitch } else { 0.0 };
            let nx = ((2.0 * hl - 2.0 * r - shift) / pitch).floor() as usize + 1;
            let nz = ((2.0 * hw - 2.0 * r - shift) / pitch).floor() as usize + 1;
            for i in 0..nx {
                for k in 0..nz {
                    let mut jitter = || (rng.next() - 0.5) * 0.1 * r;
                    let x = -hl + r + shift + pitch * i as f64 + jitter();
                    let z = -hw + r + shift + pitch * k as f64 + jitter();
                    let y = 1.1 * r + 2.2 * r * l as f64;
                    let cuboid = rng.next() < scene.cuboid_fraction;
                    let (x, z) = (x.clamp(-hl + r, hl - r), z.clamp(-hw + r, hw - r));
                    let mut body = RigidBodyBuilder::dynamic()
                        .translation(Vector::new(x as Real, y as Real, z as Real))
                        .can_sleep(false);
                    let collider = if cuboid {
                        cuboids += 1;
                        let mut angle =
                            |deg: f64| ((rng.next() - 0.5) * 2.0 * deg.to_radians()) as Real;
                        body = body.rotation(Vector::new(angle(5.0), angle(15.0), angle(5.0)));
                        let h = cube_half as Real;
                        ColliderBuilder::cuboid(h, h, h)
                    } else {
                        ColliderBuilder::ball(r as Real)
                    };
                    let (_, c) = world.insert(
                        body,
                        collider
                            .friction(scene.friction as Real)
                            .friction_combine_rule(CoefficientCombineRule::Average)
                            .restitution(0.0),
                    );
                    powder.add_granule(c, mcc, &mut world.colliders, &mut world.bodies)?;
                }
            }
        }

        // Ordinary bodies: two aluminium boxes on the side walls' rim, a steel ball on the
        // layer in a corner beside the track (its weight presses the layer by a few kPa).
        let mut ordinary = Vec::new();
        let box_half = BOX_HALF_M as Real;
        for (name, s) in [("box_left", -1.0), ("box_right", 1.0)] {
            let (body, collider) = world.insert(
                RigidBodyBuilder::dynamic().translation(Vector::new(
                    (0.5 * s * hl) as Real,
                    wall_h as Real + box_half * 1.01,
                    (s * (hw + 0.5 * t)) as Real,
                )),
                ColliderBuilder::cuboid(box_half, box_half, box_half).density(2700.0),
            );
            let built = fingerprint(&world.colliders[collider]);
            ordinary.push(Ordinary {
                name,
                body,
                collider,
                built,
            });
        }
        let rb = BALL_RADII * r;
        let (body, collider) = world.insert(
            RigidBodyBuilder::dynamic().translation(Vector::new(
                (hl - rb - 0.5 * r) as Real,
                (2.2 * r * scene.layers as f64 + rb) as Real,
                (hw - rb - 0.5 * r) as Real,
            )),
            ColliderBuilder::ball(rb as Real)
                .density(7800.0)
                .friction(scene.friction as Real),
        );
        let built = fingerprint(&world.colliders[collider]);
        ordinary.push(Ordinary {
            name: "steel_ball",
            body,
            collider,
            built,
        });

        // The layer settles under real gravity: the law frozen (docs/coupling.md).
        powder.set_frozen(true);
        Ok(Roller {
            scene,
            numerics,
            world,
            powder,
            ordinary,
            roller: None,
            cuboids,
            steps: 0,
            stage: Stage::Settle,
            roller_start_y: 0.0,
            roll_reaction: (0.0, 0),
            rolled_to_m: f64::NEG_INFINITY,
            max_overlap: 0.0,
            overlap_warnings: 0,
        })
    }

    /// One Rapier step and one plugin update.
    fn advance(&mut self) -> Result<(), Box<dyn Error>> {
        self.world.step();
        let report = self.powder.update_world(&mut self.world)?;
        if matches!(self.stage, Stage::Press | Stage::Roll | Stage::Recover) {
            self.max_overlap = self.max_overlap.max(report.max_overlap);
            self.overlap_warnings += usize::from(report.overlap_warning.is_some());
        }
        self.steps += 1;
        Ok(())
    }

    /// The granules' rms speed, m/s.
    fn rms_speed(&self) -> f64 {
        self.powder
            .rms_speed(&self.world.bodies, &self.world.colliders)
    }

    /// Runs every stage, calling `progress` after each step.
    pub fn run(&mut self, mut progress: impl FnMut(&Roller)) -> Result<(), Box<dyn Error>> {
        // Settle until the rms speed is under 1% of sqrt(g r), as the press's fill does.
        let r = 1e-3 * self.scene.granule_radius_mm;
        for k in 0..self.scene.settle_steps {
            self.advance()?;
            progress(self);
            if k % 50 == 49 && k > 200 && self.rms_speed() < 0.01 * (G * r).sqrt() {
                break;
            }
        }
        // Compaction numerics, gravity scaled by s; the law stays frozen while the springs
        // shed the settling's overlaps (a 3 kHz overlap read at 32 kHz would compact).
        self.stage = Stage::Relax;
        let n = self.numerics;
        let ip = &mut self.world.integration_parameters;
        ip.dt = n.dt_s as Real;
        rapier_powder::numerics::set_contact_frequency(ip, n.contact_frequency_hz, 1.0);
        self.world.gravity = Vector::new(0.0, -n.stiffness_scale.simulated_gravity(G) as Real, 0.0);
        for &c in self.powder.colliders() {
            if let Some(b) = self.world.colliders[c].parent() {
                let body = &mut self.world.bodies[b];
                body.set_linear_damping(GRANULE_DAMPING_PER_S as Real);
                body.set_angular_damping(GRANULE_DAMPING_PER_S as Real);
            }
        }
        for _ in 0..200 {
            self.advance()?;
            progress(self);
        }
        self.powder.set_frozen(false);
        self.place_roller();

        self.stage = Stage::Press;
        let (x0, x_end) = (
            1e-3 * self.scene.track_mm().0,
            1e-3 * self.scene.track_mm().1,
        );
        for _ in 0..self.scene.press_steps {
            self.drive(x0, 0.0);
            self.advance()?;
            progress(self);
        }
        self.stage = Stage::Roll;
        let v = 1e-3 * self.scene.roller_speed_mm_per_s;
        // The carriage moves at `v` to the track's end and waits there for the roller, at
        // most a quarter of the travel's time (a stalled roller ends the drive).
        let travel = self.scene.roll_steps(n.dt_s);
        for k in 0..travel + travel / 4 {
            let target = (x0 + v * n.dt_s * (k + 1) as f64).min(x_end);
            let speed = if target < x_end { v } else { 0.0 };
            self.drive(target, speed);
            self.advance()?;
            let (_, c) = self.roller.expect("placed");
            let reaction = n
                .stiffness_scale
                .physical_force(self.powder.impulse_force_on(c)[1]);
            self.roll_reaction.0 += reaction;
            self.roll_reaction.1 += 1;
            self.rolled_to_m = self.rolled_to_m.max(self.roller_centre()[0]);
            progress(self);
            if target >= x_end && self.roller_centre()[0] >= x_end - 0.5 * r {
                break;
            }
        }
        // Lift the roller off and let the layer recover.
        self.stage = Stage::Recover;
        if let Some((b, _)) = self.roller.take() {
            self.world.remove_body(b);
        }
        for _ in 0..self.scene.recover_steps {
            self.advance()?;
            progress(self);
        }
        Ok(())
    }

    /// The step count of the whole run at most (the settling and the drive may stop earlier).
    pub fn planned_steps(&self) -> usize {
        let s = &self.scene;
        let roll = s.roll_steps(self.numerics.dt_s);
        s.settle_steps + 200 + s.press_steps + roll + roll / 4 + s.recover_steps
    }

    /// Places the roller on the layer at the track's start (its load comes with [`Roller::drive`]).
    fn place_roller(&mut self) {
        let s = &self.scene;
        let (rr, half_len) = (1e-3 * s.roller_radius_mm, 0.5e-3 * s.roller_length_mm);
        let x0 = 1e-3 * s.track_mm().0;
        // The top of the layer under the roller's footprint.
        let top = self
            .powder
            .granules()
            .filter_map(|g| {
                let p = self.world.colliders[g.collider].translation();
                ((p.x as f64 - x0).abs() < rr && (p.z as f64).abs() < half_len + rr)
                    .then_some(p.y as f64 + g.radius)
            })
            .fold(0.0, f64::max);
        let y0 = top + rr + 0.05e-3;
        let body = RigidBodyBuilder::dynamic()
            .translation(Vector::new(x0 as Real, y0 as Real, 0.0))
            .locked_axes(
                LockedAxes::TRANSLATION_LOCKED_Z
                    | LockedAxes::ROTATION_LOCKED_X
                    | LockedAxes::ROTATION_LOCKED_Y,
            )
            .can_sleep(false);
        // The cylinder's axis (its local y) turned onto z.
        let collider = ColliderBuilder::cylinder(half_len as Real, rr as Real)
            .rotation(Vector::new(0.5 * PI as Real, 0.0, 0.0));
        let collider = collider
            .density(7800.0)
            .friction(s.friction as Real)
            .friction_combine_rule(CoefficientCombineRule::Average);
        let (b, c) = self.world.insert(body, collider);
        self.roller = Some((b, c));
        self.roller_start_y = y0;
    }

    /// The forces on the roller's axle for this step: the load `s q L` down, and along the
    /// track a critically damped spring (`DRIVE_HZ`) towards the carriage at `target_x`, m,
    /// moving at `speed`, m/s, its pull capped at `DRIVE_PULL` times the load (the drive's
    /// traction: a roller that meets more resistance stalls instead of crushing granules).
    fn drive(&mut self, target_x: f64, speed: f64) {
        let Some((b, _)) = self.roller else { return };
        let s = &self.scene;
        let load = self
            .numerics
            .stiffness_scale
            .simulated_force(s.line_load_n_per_mm * s.roller_length_mm);
        let body = &mut self.world.bodies[b];
        let m = body.mass() as f64;
        let w = 2.0 * PI * DRIVE_HZ;
        let (x, vx) = (body.translation().x as f64, body.linvel().x as f64);
        let pull = (m * w * w * (target_x - x) + 2.0 * m * w * (speed - vx))
            .clamp(-DRIVE_PULL * load, DRIVE_PULL * load);
        body.reset_forces(false);
        body.add_force(Vector::new(pull as Real, -load as Real, 0.0), true);
    }

    /// The roller's centre, m (zero before it is placed).
    pub fn roller_centre(&self) -> [f64; 3] {
        self.roller.map_or([0.0; 3], |(b, _)| {
            let p = self.world.bodies[b].translation();
            [p.x as f64, p.y as f64, p.z as f64]
        })
    }

    /// The physical line load the roller carries from the layer now, N/mm (the solver's
    /// impulses, as `Summary::roller_mean_reaction_n_per_mm`).
    pub fn roller_reaction_n_per_mm(&self) -> f64 {
        self.roller.map_or(0.0, |(_, c)| {
            let reaction = self.powder.impulse_force_on(c)[1];
            self.numerics.stiffness_scale.physical_force(reaction) / self.scene.roller_length_mm
        })
    }

    /// Whether an ordinary body's collider has the mass and shape it was built with, bit for
    /// bit, and is no granule.
    pub fn ordinary_unchanged(&self, o: &Ordinary) -> bool {
        self.powder.index_of(o.collider).is_none()
            && self
                .world
                .colliders
                .get(o.collider)
                .is_some_and(|co| fingerprint(co) == o.built)
    }

    /// The granules' positions (m), radii (m), alphas and last pressures, for VTK.
    pub fn snapshot(&self) -> (Vec<[f64; 3]>, Vec<f64>, Vec<f64>, Vec<f64>) {
        let mut out = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for g in self.powder.granules() {
            let p = self.world.colliders[g.collider].translation();
            out.0.push([p.x as f64, p.y as f64, p.z as f64]);
            out.1.push(g.radius);
            out.2.push(g.alpha);
            out.3.push(g.p_this);
        }
        out
    }
}

/// A small deterministic generator (64-bit LCG, top bits), uniform in [0, 1).
struct Lcg(u64);

impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}
