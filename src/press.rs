//! The punch press: one tablet compacted in a cylindrical die, phase by phase.
//!
//! # The scene
//!
//! The die axis is `y`. A lower punch (kinematic cylinder, top face at `y = 0`) closes the
//! bore from below, the die wall is a ring of overlapping fixed staves whose flat faces lie at
//! the bore radius `R` (a regular polygon of `wall_segments` sides, thick enough that no
//! granule catches on or leaks between staves), and an upper punch comes down from above.
//! Granules (balls, radii from the scene's size distribution) are placed at random without
//! overlap in a tall column and settled under real gravity with the law frozen. With a feed
//! frame ([`DieConfig::feed_frame_mm`]) the wall stands die + frame high while they settle and
//! is cut to the die's height before compression, as a press fills its die from a feed frame
//! and compacts near the die's top: the tablet is then pushed out over the die's height, not
//! the loose column's.
//!
//! # Phases
//!
//! | phase | what happens | ends when |
//! |---|---|---|
//! | fill | granules placed and settled, law frozen, real gravity, contacts at `fill_contact_frequency_hz`; then the feed frame goes | the rms granule speed is below 1% of `sqrt(g r)`, or `settle_steps` |
//! | compression | stop-and-go: the upper punch (at a speed, or at a strain rate: speed = rate x height) advances by `increment_strain` of the height (or `increment_heckel` along `ln(1 / (1 - D))` where that is more), accelerating over `accel_steps`, decelerates to rest over `decel_steps`, holds, records a converged point (or a dynamic punch follows a pressure ramp); gravity scaled by `s` | a converged point reaches the target pressure or density (the last increment is shortened to end on it: see [`TARGET_PRESSURE_AIM`]) |
//! | dwell | upper punch held | `dwell_steps` |
//! | unloading | upper punch retracts | it has left the compact |
//! | ejection | lower punch starts from rest over `ejection_accel_steps` and pushes the tablet up and out, at `ejection_dt_s` when set, the granules damped by `ejection_damping_per_s` (none by default: Rapier's damping would drag the moving tablet) | the tablet's bottom is above the die |
//!
//! # Units and scaling
//!
//! Inputs are in the units their names say (mm, mm/s, MPa). Internally lengths are metres and
//! Rapier's `length_unit` is the mean granule diameter's order (1e-3). The simulation runs at
//! the numerical stiffness scale `s = force_scale`: simulated forces are `s` times the physical
//! ones, every force this module reports is physical (`F_sim / s`), and gravity during
//! compaction is scaled by `s` so that the bed's weight keeps its physical proportion to the
//! punch load.
//!
//! # What is measured
//!
//! | quantity | formula |
//! |---|---|
//! | punch pressure | `F_upper / A`, `A = N R^2 tan(pi / N)` (the polygon bore) |
//! | compact height | upper punch face - lower punch face (after unloading: the highest granule top) |
//! | relative density | `D = sum(m_i / rho_s) / (A h)` |
//! | radial die-wall force | `sum_staves F . e_r` |
//! | radial die-wall pressure | radial force / (perimeter of the bore x compact height) |
//! | wall friction load | `sum_staves F_y` |
//! | residual radial die-wall force | the radial force at the end of unloading |
//! | ejection force | the largest upward wall friction load, `-sum_staves F_y`, while the tablet is pushed out |
//!
//! The stress ratio `sigma_radial / sigma_axial` is reported for comparison with the 0.3-0.5
//! measured for MCC.
//!
//! A real tablet keeps a residual radial stress in the die after unloading (its elastic
//! recovery, constrained by the wall), and its ejection force is the wall's friction on it.
//! This model's compact keeps none: its granules have no cohesion and Rapier's friction no
//! tangential spring, so the compact relaxes onto the retracting punch (7e-6 N on the wall
//! after 1 kN under load, `tests/press.rs`). What the ejection then measures is the wall's
//! friction on the tablet's acceleration over `ejection_accel_steps`, an inertial load that
//! vanishes as the ramp lengthens: read the ejection force as this model's lack of residual
//! stress, not as a prediction of a press's.

use std::f64::consts::PI;

use crate::rapier::prelude::*;
use serde::{Deserialize, Serialize};

use crate::config::{Material, Settings, out_of_range, positive};
use crate::coupling::{CouplingConfig, MaterialId, PowderPipeline, RadiusMapping};
use crate::error::PowderError;

/// A displacement-driven stroke aims its last increment this fraction past
/// `target_pressure_mpa` (by a secant on the held curve), so that it lands on or just past
/// the target rather than up to an increment beyond it; a landing short of the target takes
/// one more, shorter increment.
pub const TARGET_PRESSURE_AIM: f64 = 0.02;

/// The lowest ball fraction a settled bed is assumed to reach when the die is checked for
/// holding it ([`DieConfig::feed_frame_mm`]).
const SETTLED_BALL_FRACTION: f64 = 0.45;

/// The overlap bound `Pi = s Y r / k` the automatic force scale sets (see
/// [`PressConfig::auto_force_scale`]).
const OVERLAP_BOUND: f64 = 5e-2;

/// The longest start ramp of the ejection, steps ([`PhasesConfig::ejection_accel_steps`]):
/// half the ejection's budget of 200,000 steps, so the lower punch reaches its speed with
/// steps to spare.
const MAX_EJECTION_ACCEL_STEPS: usize = 100_000;

/// The largest `2 pi f dt / substeps` the press accepts for compression (see
/// [`NumericsConfig::contact_frequency_hz`]).
const MAX_SPRING_PHASE: f64 = 12.0;

/// Granule sizes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SizeDistribution {
    /// Radii uniform in `mean (1 +- spread)`, `0 <= spread < 1`.
    Uniform {
        /// Relative half width of the distribution.
        spread: f64,
    },
    /// Discrete radii, mm, with their number fractions (normalised).
    Fractions(Vec<(f64, f64)>),
}

/// The die.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DieConfig {
    /// Bore diameter, mm (flat-to-flat of the polygon). Defaults to 10.
    pub bore_diameter_mm: f64,
    /// Height of the die wall above the lower punch face, mm: the settled bed must lie below
    /// it (the upper punch enters the bore), and the ejection pushes the tablet this far.
    /// Defaults to 16.
    pub height_mm: f64,
    /// A feed frame: the wall extended this far above the die while the granules are filled
    /// and settled, removed before compression, mm. A press fills its die from a feed frame
    /// and compacts near the die's top; here it lets the loose column be taller than the die,
    /// so the tablet is pushed out over the die's height, not the loose column's. 0 (the
    /// default): no frame, the die holds the loose column.
    pub feed_frame_mm: f64,
    /// Wall staves. Defaults to 48.
    pub wall_segments: usize,
}

impl Default for DieConfig {
    fn default() -> Self {
        DieConfig {
            bore_diameter_mm: 10.0,
            height_mm: 16.0,
            feed_frame_mm: 0.0,
            wall_segments: 48,
        }
    }
}

/// The granules.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GranuleConfig {
    /// Number of granules. Defaults to 2000.
    pub count: usize,
    /// Mean radius, mm. Defaults to 0.3.
    pub mean_radius_mm: f64,
    /// Size distribution. Defaults to uniform with spread 0.15.
    pub size: SizeDistribution,
    /// Seed of the placement and sizes. Defaults to 1.
    pub seed: u64,
}

impl Default for GranuleConfig {
    fn default() -> Self {
        GranuleConfig {
            count: 2000,
            mean_radius_mm: 0.3,
            size: SizeDistribution::Uniform { spread: 0.15 },
            seed: 1,
        }
    }
}

/// Friction coefficients.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FrictionConfig {
    /// Granule-granule friction. Defaults to 0.5.
    pub granule_granule: f64,
    /// Granule-die wall and granule-punch friction (0 is really frictionless). Defaults to 0.25.
    pub granule_wall: f64,
}

impl Default for FrictionConfig {
    fn default() -> Self {
        FrictionConfig {
            granule_granule: 0.5,
            granule_wall: 0.25,
        }
    }
}

/// Rapier's numerics for the press.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NumericsConfig {
    /// Time step, s. Defaults to 1e-4.
    pub dt_s: f64,
    /// Solver substeps (`num_solver_iterations`). Defaults to 4.
    pub substeps: usize,
    /// Projected Gauss-Seidel iterations of each substep (Rapier's
    /// `num_internal_pgs_iterations`): more resolve the contact constraints of a substep more
    /// exactly, at their cost. Range [1, 64]. Defaults to 1 (Rapier's default).
    pub pgs_iterations: usize,
    /// Natural frequency of granule contacts, Hz (twice this against fixed bodies).
    /// Defaults to 32000: stiff enough that at the overlap bound the simulated forces are
    /// large against the granules' inertia (the compaction is quasi-static at the default
    /// punch speed), soft enough that a substep resolves the spring (`2 pi f dt / substeps`
    /// = 5; at 20 and above the springs are not resolved and the compaction curve depends on
    /// dt, see the crate README's convergence section).
    pub contact_frequency_hz: f64,
    /// Damping ratio of the contacts. Defaults to 1.
    pub contact_damping_ratio: f64,
    /// Time step during fill and settle, s (larger: settling needs no accuracy). Defaults to
    /// 2e-4.
    pub fill_dt_s: f64,
    /// Natural frequency of the contacts during fill and settle, Hz (twice this against
    /// fixed bodies); `None`, the default, is `contact_frequency_hz`.
    ///
    /// The default scene takes `Some(3000.0)`. At the fill's step the compression's 32 kHz
    /// springs are not resolved (`2 pi f fill_dt / substeps` = 10) and kept the 2,000-granule
    /// bed rattling at 2 mm/s rms, four times the settle criterion, creeping down like a
    /// tapped bed until `settle_steps` (3,000 steps, to D 0.260; the tests' 300-granule beds
    /// settle either way, in 500 steps). At 3000 Hz (a phase of 0.9; the springs carry only
    /// the bed's weight, at an overlap near 1e-3 of the radius) it settles in 450 steps, to
    /// D 0.253. A `Some` value is kept when a study stiffens the contacts
    /// ([`PressConfig::scale_contact_stiffness`]), so that both runs start from the same bed.
    /// The contacts take `contact_frequency_hz` when compression starts: stiffer springs push
    /// the fill's overlaps out (a fraction of a micrometre), damped by
    /// `granule_damping_per_s` long before the punch arrives.
    pub fill_contact_frequency_hz: Option<f64>,
    /// Viscous damping of the granules' motion from compression on, 1/s (Rapier's linear and
    /// angular damping; none while the bed settles under real gravity). It damps the
    /// rattling and the collapse of force chains at rest and the release of the contacts'
    /// elastic energy on unloading (without it, a tablet unloaded from D = 0.95 sprang to
    /// 2.6 times its height); the drag on the compaction flow, `m c v`, is far below the
    /// contact forces. Defaults to 2000.
    pub granule_damping_per_s: f64,
    /// The same damping while the upper punch retracts, 1/s: unloading is measured
    /// quasi-statically (the elastic recovery), and a granule the released contacts launch
    /// stops within a fraction of its radius. Defaults to 20000.
    pub unloading_damping_per_s: f64,
    /// Time step of the ejection, s; `None`, the default, is `dt_s`. The ejection is not part
    /// of the converged curve, and the lower punch may travel a tenth of the smallest granule
    /// radius a step (checked at this dt). The default scene takes `Some(1e-4)` with 200 mm/s:
    /// 20 um a step, the ejection in half the steps of `dt_s` 5e-5. (Session 8, before the
    /// start ramp `phases.ejection_accel_steps`: at 250 mm/s, and at 400 mm/s with 5e-5 s,
    /// the punch started at full speed wedged the bottom granules against the wall and drove
    /// through them.)
    pub ejection_dt_s: Option<f64>,
    /// The granules' viscous damping while the lower punch pushes the tablet out, 1/s.
    /// Defaults to 0.
    ///
    /// Rapier's damping acts on a body's absolute velocity, so during the ejection it drags
    /// the whole moving tablet with `M c v`, a body force the punch must overcome: at
    /// `granule_damping_per_s` 2000 and 200 mm/s it pressed the default scene's tablet onto
    /// the lower punch with 1.8 kN (at the stiffness scale), whose radial share then read as
    /// 100 N of wall friction, all of it drag. Undamped, the wall's friction load is what
    /// the tablet's own stress gives it.
    pub ejection_damping_per_s: f64,
}

impl Default for NumericsConfig {
    fn default() -> Self {
        NumericsConfig {
            dt_s: 1e-4,
            substeps: 4,
            pgs_iterations: 1,
            contact_frequency_hz: 32_000.0,
            contact_damping_ratio: 1.0,
            fill_dt_s: 2e-4,
            fill_contact_frequency_hz: None,
            granule_damping_per_s: 2000.0,
            unloading_damping_per_s: 20_000.0,
            ejection_dt_s: None,
            ejection_damping_per_s: 0.0,
        }
    }
}

/// How the upper punch is driven during compression.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Loading {
    /// Kinematic, position-based punch at a speed, to a target, decelerated onto it.
    Displacement {
        /// Punch speed, mm/s.
        speed_mm_per_s: f64,
    },
    /// Kinematic, position-based punch at a constant true (logarithmic) strain rate: its
    /// speed is `per_s` times the current compact height, so a loose bed is crossed quickly
    /// and the dense end, where the curve is steep, slowly (a compaction simulator's constant
    /// strain-rate profile). Stops, holds and targets as for [`Loading::Displacement`].
    StrainRate {
        /// True strain rate `-d ln h / dt`, 1/s.
        per_s: f64,
    },
    /// A dynamic punch pushed by a pressure ramp, then held at that pressure.
    Force {
        /// Time to ramp the pressure up to the target, s.
        ramp_s: f64,
    },
}

impl Loading {
    /// Whether the punch is kinematic and driven by its travel (stop-and-go loading).
    pub fn is_kinematic(&self) -> bool {
        !matches!(self, Loading::Force { .. })
    }

    /// The kinematic punch's speed times `k` (the speed or the strain rate); a force-driven
    /// punch is left as it is.
    pub fn scale_speed(&mut self, k: f64) {
        match self {
            Loading::Displacement { speed_mm_per_s } => *speed_mm_per_s *= k,
            Loading::StrainRate { per_s } => *per_s *= k,
            Loading::Force { .. } => {}
        }
    }

    /// The kinematic punch's speed at a compact height, mm/s (`None` for a force-driven one).
    pub fn speed_mm_per_s(&self, height_mm: f64) -> Option<f64> {
        match *self {
            Loading::Displacement { speed_mm_per_s } => Some(speed_mm_per_s),
            Loading::StrainRate { per_s } => Some(per_s * height_mm),
            Loading::Force { .. } => None,
        }
    }
}

/// Compression.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CompressionConfig {
    /// The loading mode. Defaults to displacement at 30 mm/s; the default scene loads at a
    /// true strain rate of 20 /s (117 mm/s at its fill, 33 mm/s at D 0.9), which takes 18%
    /// fewer compression steps than session 8's constant 40 mm/s and leaves the held curve
    /// within the fills' scatter of it (sixteen fills of the convergence scene: -1.7% / -1.0%
    /// at D 0.8 / 0.9, standard errors 1.2-2.0%).
    pub loading: Loading,
    /// Stop at this upper-punch pressure, MPa (force mode: the dwell pressure). Displacement
    /// loading ends at the first held point at or past it, its last increment aimed
    /// [`TARGET_PRESSURE_AIM`] past it. Defaults to 200.
    pub target_pressure_mpa: f64,
    /// Stop at this compact relative density, if reached first (displacement loading ends its
    /// last increment exactly there). Defaults to 0.95.
    pub target_relative_density: f64,
    /// Steps over which a kinematic punch decelerates onto a stop (its travel a step
    /// `min(v, remaining / decel_steps)`; it accelerates over `accel_steps`). The default
    /// scene takes 90: on the convergence test's scene (sixteen fills, the MCC curve, the
    /// strain-rate loading) 60 passed the travel check but not the time step's (halving dt at
    /// the same travel per step, which halves each stop's duration, moved P at D 0.8 by
    /// -6.2%: the bed relaxes on the way in, over time), 90 by -1.6% (the test). At session
    /// 8's constant speed, 60 left the held curve 5.5% low at D 0.8 against half the travel
    /// per step. Defaults to 50.
    pub decel_steps: usize,
    /// Steps over which a kinematic punch accelerates from a hold to its speed
    /// (its travel grows by `v / accel_steps` a step); `None`, the default, takes
    /// `decel_steps`. The default scene takes 30: on the convergence test's scene (sixteen
    /// fills) it moved the pressure at D 0.8 / 0.9 by +0.1% / -1.7% from 120's (inside the
    /// fills' scatter) for 6% fewer steps; the deceleration, not the start, is what lets the
    /// bed relax onto a held point.
    pub accel_steps: Option<usize>,
    /// Stop-and-go loading of a displacement-driven punch: it advances by this fraction of
    /// the current compact height, decelerates to rest, holds for `hold_steps` and records a
    /// converged point, until a target is met. Defaults to 0.04.
    pub increment_strain: f64,
    /// The smallest increment in the Heckel coordinate `ln(1 / (1 - D))`: each increment
    /// advances to the larger of `increment_strain` of the height and the density
    /// `D' = 1 - (1 - D) exp(-increment_heckel)`, so that a loose bed, where a strain
    /// increment moves the Heckel plot's ordinate little and the pressure less, is not held
    /// at every few MPa. The default scene takes 0.2: from its fill (D 0.253) the first
    /// increment is 35% of the height, and from D 0.74 on the strain step is the larger. The
    /// targets are checked at held points, so a long increment into a bed that cannot
    /// densify (a rigid or nearly rigid material) presses on into interpenetration (the
    /// overlap warning says so): keep it 0 for such a material. 0 switches it off. Range
    /// [0, 1]. Defaults to 0.
    pub increment_heckel: f64,
    /// Steps held at each stop (at least one: its first step closes the approach's last gap,
    /// so the punch holds exactly on the stop). Defaults to 100.
    pub hold_steps: usize,
    /// The decelerating punch's smallest travel per step, as a fraction of the compact height:
    /// the geometric approach (`remaining / decel_steps` a step) never arrives, so its last
    /// `decel_steps` steps run at this travel onto the stop. Every factor of 10 looser saves
    /// `decel_steps * ln 10` steps per stop. On the convergence test's 300-granule scene
    /// (sixteen fills, the scene's settings before `relief_factor` 0.5) 1e-5 moved the
    /// pressure at D 0.8 / 0.9 by -0.1% / -0.3% from 1e-6's, for 22% fewer steps; 1e-4 by
    /// -2.1% / -1.4%, for 43% fewer. The base-hardening scene takes 3e-5 (a last travel of
    /// 50-150 nm, a tenth of the contacts' mean elastic overlap): against 1e-5, +0.4% / +0.4%
    /// for 12% fewer steps. The default scene, decelerating over 120 steps, takes 3e-4 (about
    /// 1 um a step, half its cruise): against 1e-4, 157.3 against 156.1 MPa at D 0.8 (within
    /// the fills' scatter) for 27% fewer steps. The punch holds exactly on its stop whatever
    /// the tolerance (see `hold_steps`). Defaults to 1e-6.
    pub stop_tolerance: f64,
}

impl Default for CompressionConfig {
    fn default() -> Self {
        CompressionConfig {
            loading: Loading::Displacement {
                speed_mm_per_s: 30.0,
            },
            target_pressure_mpa: 200.0,
            target_relative_density: 0.95,
            decel_steps: 50,
            accel_steps: None,
            increment_strain: 0.04,
            increment_heckel: 0.0,
            hold_steps: 100,
            stop_tolerance: 1e-6,
        }
    }
}

/// Which phases run, and their lengths.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PhasesConfig {
    /// Settle steps at most. Defaults to 3000.
    pub settle_steps: usize,
    /// Dwell. Defaults to true.
    pub dwell: bool,
    /// Steps of dwell. Defaults to 200.
    pub dwell_steps: usize,
    /// Unloading. Defaults to true.
    pub unloading: bool,
    /// Upper punch retraction speed, mm/s. Defaults to 30.
    pub unloading_speed_mm_per_s: f64,
    /// Ejection. Defaults to true.
    pub ejection: bool,
    /// Lower punch speed during ejection, mm/s. Defaults to 100.
    pub ejection_speed_mm_per_s: f64,
    /// Steps over which the lower punch's speed ramps from rest to
    /// `ejection_speed_mm_per_s` (its travel grows by `v / ejection_accel_steps` a step); 0
    /// starts it at full speed; at most 100,000. Defaults to 60.
    ///
    /// A kinematic punch started at full speed drives its travel of one step into the
    /// tablet's bottom layer at once: on the default scene that jolt was the whole 473 N
    /// "ejection force" of session 9 (one step; the tablet then slid out against the drag of
    /// `granule_damping_per_s`, see `numerics.ejection_damping_per_s`). Over a ramp the wall
    /// resists the tablet's acceleration only, a load that halves when the ramp doubles.
    pub ejection_accel_steps: usize,
}

impl Default for PhasesConfig {
    fn default() -> Self {
        PhasesConfig {
            settle_steps: 3000,
            dwell: true,
            dwell_steps: 200,
            unloading: true,
            unloading_speed_mm_per_s: 30.0,
            ejection: true,
            ejection_speed_mm_per_s: 100.0,
            ejection_accel_steps: 60,
        }
    }
}

/// Everything a punch-press run uses (`assets/punch_press.ron`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PressConfig {
    /// The die.
    pub die: DieConfig,
    /// The granules.
    pub granules: GranuleConfig,
    /// The granule material.
    pub material: Material,
    /// The law's settings.
    pub settings: Settings,
    /// The coupling's knobs. `force_scale` 0 means: choose it from the overlap bound
    /// ([`PressConfig::auto_force_scale`]).
    pub coupling: CouplingConfig,
    /// Friction.
    pub friction: FrictionConfig,
    /// Numerics.
    pub numerics: NumericsConfig,
    /// Compression.
    pub compression: CompressionConfig,
    /// Phases.
    pub phases: PhasesConfig,
    /// Record a CSV row every this many steps (rows at phase ends and converged holds are
    /// always recorded). Defaults to 10.
    pub record_every: usize,
}

impl Default for PressConfig {
    fn default() -> Self {
        PressConfig {
            die: DieConfig::default(),
            granules: GranuleConfig::default(),
            material: Material::default(),
            settings: Settings {
                pressure_avg_time: 0.0,
                alpha_relaxation_time: 0.0,
                ..Settings::default()
            },
            coupling: CouplingConfig {
                force_scale: 0.0,
                radius_mapping: RadiusMapping::Jammed { phi_jam: 0.45 },
                ..CouplingConfig::default()
            },
            friction: FrictionConfig::default(),
            numerics: NumericsConfig::default(),
            compression: CompressionConfig::default(),
            phases: PhasesConfig::default(),
            record_every: 10,
        }
    }
}

impl PressConfig {
    /// Reads and validates a scene file.
    pub fn from_ron_file(path: impl AsRef<std::path::Path>) -> Result<PressConfig, PowderError> {
        let c: PressConfig = crate::config::ron_from_file(path.as_ref())?;
        c.validate()?;
        Ok(c)
    }

    /// Checks every field, and that the granules fit in the die.
    pub fn validate(&self) -> Result<(), PowderError> {
        self.settings.validate()?;
        self.material.validate(&self.settings)?;
        let mut coupling = self.coupling;
        if coupling.force_scale == 0.0 {
            coupling.force_scale = 1.0;
        }
        coupling.validate()?;
        positive("die.bore_diameter_mm", self.die.bore_diameter_mm)?;
        positive("die.height_mm", self.die.height_mm)?;
        crate::config::non_negative("die.feed_frame_mm", self.die.feed_frame_mm)?;
        if self.die.wall_segments < 12 || self.die.wall_segments > 1024 {
            return Err(out_of_range(
                "die.wall_segments",
                self.die.wall_segments as f64,
                "[12, 1024]",
            ));
        }
        if self.granules.count == 0 || self.granules.count > 1_000_000 {
            return Err(out_of_range(
                "granules.count",
                self.granules.count as f64,
                "[1, 1000000]",
            ));
        }
        positive("granules.mean_radius_mm", self.granules.mean_radius_mm)?;
        match &self.granules.size {
            SizeDistribution::Uniform { spread } => {
                if !(spread.is_finite() && (0.0..1.0).contains(spread)) {
                    return Err(out_of_range("granules.size.spread", *spread, "[0, 1)"));
                }
            }
            SizeDistribution::Fractions(list) => {
                if list.is_empty() {
                    return Err(out_of_range(
                        "granules.size.fractions (count)",
                        0.0,
                        "[1, inf)",
                    ));
                }
                for &(r, f) in list {
                    positive("granules.size.fractions radius_mm", r)?;
                    if !(f.is_finite() && f >= 0.0) {
                        return Err(out_of_range(
                            "granules.size.fractions fraction",
                            f,
                            "[0, inf)",
                        ));
                    }
                }
                if list.iter().map(|x| x.1).sum::<f64>() <= 0.0 {
                    return Err(out_of_range(
                        "granules.size.fractions (sum)",
                        0.0,
                        "(0, inf)",
                    ));
                }
            }
        }
        for (field, v) in [
            ("friction.granule_granule", self.friction.granule_granule),
            ("friction.granule_wall", self.friction.granule_wall),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(out_of_range(field, v, "[0, inf)"));
            }
        }
        // Below 1e-7 s Rapier's f32 positions stop moving (a 1e-7 s step of a settled bed
        // moves granules by less than an f32 ulp); above 1e-3 s granules escape the die
        // (measured in `tests/extremes.rs`).
        for (field, dt) in [
            ("numerics.dt_s", Some(self.numerics.dt_s)),
            ("numerics.fill_dt_s", Some(self.numerics.fill_dt_s)),
            ("numerics.ejection_dt_s", self.numerics.ejection_dt_s),
        ]
        .into_iter()
        .filter_map(|(f, dt)| dt.map(|dt| (f, dt)))
        {
            if !(1e-7..=1e-3).contains(&dt) {
                return Err(out_of_range(field, dt, "[1e-7, 1e-3] s"));
            }
        }
        positive(
            "numerics.contact_frequency_hz",
            self.numerics.contact_frequency_hz,
        )?;
        if let Some(f) = self.numerics.fill_contact_frequency_hz {
            positive("numerics.fill_contact_frequency_hz", f)?;
        }
        positive(
            "numerics.contact_damping_ratio",
            self.numerics.contact_damping_ratio,
        )?;
        for (field, g) in [
            (
                "numerics.granule_damping_per_s",
                self.numerics.granule_damping_per_s,
            ),
            (
                "numerics.unloading_damping_per_s",
                self.numerics.unloading_damping_per_s,
            ),
            (
                "numerics.ejection_damping_per_s",
                self.numerics.ejection_damping_per_s,
            ),
        ] {
            if !(g.is_finite() && (0.0..=1e7).contains(&g)) {
                return Err(out_of_range(field, g, "[0, 1e7] 1/s"));
            }
        }
        for (field, n) in [
            ("numerics.substeps", self.numerics.substeps),
            ("numerics.pgs_iterations", self.numerics.pgs_iterations),
        ] {
            if !(1..=64).contains(&n) {
                return Err(out_of_range(field, n as f64, "[1, 64]"));
            }
        }
        // A substep must resolve the contact spring: `2 pi f dt / substeps` at most 12
        // (measured on a 300-granule tablet at a fixed overlap bound: the pressures at D 0.8
        // and 0.9 fell by 12-15% from 5 to 10, by 10-16% more from 10 to 20, and the held
        // load collapsed at 40).
        // (substeps >= 1 and f > 0 are checked above.)
        // Not the fill's: settling needs no accuracy, and the default scene's own fill runs at
        // 10 (20 with two substeps), rattling but sound.
        let omega = 2.0 * PI * self.numerics.contact_frequency_hz;
        let substeps = self.numerics.substeps as f64;
        let limit = MAX_SPRING_PHASE * substeps / omega;
        for (field, dt) in [
            ("numerics.dt_s", Some(self.numerics.dt_s)),
            ("numerics.ejection_dt_s", self.numerics.ejection_dt_s),
        ] {
            if let Some(dt) = dt.filter(|&dt| omega * dt / substeps > MAX_SPRING_PHASE) {
                return Err(out_of_range(
                    format!(
                        "{field} (a substep must resolve the contact spring: 2 pi f dt / \
                         substeps <= 12)"
                    ),
                    dt,
                    format!("[1e-7, {limit:.3e}] s at this contact frequency and substep count"),
                ));
            }
        }
        match self.compression.loading {
            Loading::Displacement { speed_mm_per_s } => {
                positive("compression.loading.speed_mm_per_s", speed_mm_per_s)?
            }
            Loading::StrainRate { per_s } => positive("compression.loading.per_s", per_s)?,
            Loading::Force { ramp_s } => positive("compression.loading.ramp_s", ramp_s)?,
        }
        positive(
            "compression.target_pressure_mpa",
            self.compression.target_pressure_mpa,
        )?;
        if matches!(self.compression.loading, Loading::Force { .. }) {
            // A force-driven punch applies its target whatever the bed does: beyond the
            // pressure at which a granule's contacts overlap it by half its radius
            // (`delta / r = 4 pi p Pi`), the springs push granules through the punches.
            let p_max = self.max_force_target_mpa();
            if self.compression.target_pressure_mpa > p_max {
                return Err(out_of_range(
                    "compression.target_pressure_mpa (force loading: the contacts would \
                     overlap a granule by more than half its radius)",
                    self.compression.target_pressure_mpa,
                    format!("(0, {p_max:.0}] MPa at this force scale and contact frequency"),
                ));
            }
        }
        let d = self.compression.target_relative_density;
        if !(d > 0.0 && d <= 1.0) {
            return Err(out_of_range(
                "compression.target_relative_density",
                d,
                "(0, 1]",
            ));
        }
        let t = self.compression.stop_tolerance;
        if !(t > 0.0 && t <= 0.01) {
            return Err(out_of_range("compression.stop_tolerance", t, "(0, 0.01]"));
        }
        let e = self.compression.increment_strain;
        if !(e > 0.0 && e < 0.5) {
            return Err(out_of_range("compression.increment_strain", e, "(0, 0.5)"));
        }
        let h = self.compression.increment_heckel;
        if !(0.0..=1.0).contains(&h) {
            return Err(out_of_range("compression.increment_heckel", h, "[0, 1]"));
        }
        positive(
            "phases.unloading_speed_mm_per_s",
            self.phases.unloading_speed_mm_per_s,
        )?;
        positive(
            "phases.ejection_speed_mm_per_s",
            self.phases.ejection_speed_mm_per_s,
        )?;
        // A start ramp near the ejection's step budget would still be crawling when the
        // budget runs out, the tablet left in the die.
        if self.phases.ejection_accel_steps > MAX_EJECTION_ACCEL_STEPS {
            return Err(out_of_range(
                "phases.ejection_accel_steps",
                self.phases.ejection_accel_steps as f64,
                format!("[0, {MAX_EJECTION_ACCEL_STEPS}]"),
            ));
        }
        if self.record_every == 0 {
            return Err(out_of_range("record_every", 0.0, "[1, inf)"));
        }
        // The granules must fit: their solid volume in a loose bed (solid fraction 0.3 of
        // balls) must stand below the die top, and the largest must pass the bore.
        let radii = self.radii_m();
        let r_max = radii.iter().cloned().fold(0.0, f64::max);
        let bore_r = 0.5e-3 * self.die.bore_diameter_mm;
        if 2.0 * r_max >= 0.8 * bore_r {
            // The mean radius whose largest granule (mean x (1 + spread)) just fits.
            let limit_mm = 1e3 * 0.4 * bore_r * self.granules.mean_radius_mm / (1e3 * r_max);
            return Err(out_of_range(
                "granules.mean_radius_mm (the largest granule's diameter must stay below 0.8 x \
                 the bore radius)",
                self.granules.mean_radius_mm,
                format!(
                    "(0, {limit_mm:.4}) mm for this bore and size distribution (largest \
                     diameter < {:.3} mm)",
                    0.8e3 * bore_r
                ),
            ));
        }
        // The lower punch pushing the tablet out must not pass through a granule in a step.
        let r_min = radii.iter().cloned().fold(f64::INFINITY, f64::min);
        let ejection_dt = self.numerics.ejection_dt_s.unwrap_or(self.numerics.dt_s);
        let max_ejection = 1e3 * 0.1 * r_min / ejection_dt;
        if self.phases.ejection && self.phases.ejection_speed_mm_per_s > max_ejection {
            return Err(out_of_range(
                "phases.ejection_speed_mm_per_s (the lower punch may travel a tenth of the \
                 smallest granule radius per step)",
                self.phases.ejection_speed_mm_per_s,
                format!("(0, {max_ejection:.1}] mm/s at the ejection's dt and this granule size"),
            ));
        }
        let ball_volume: f64 = radii.iter().map(|r| 4.0 / 3.0 * PI * r.powi(3)).sum();
        let per_granule = ball_volume / radii.len().max(1) as f64;
        let bore_area = PI * bore_r * bore_r;
        // A bed shallower than four granule diameters (at a settled ball fraction of 0.6) is
        // a few layers carried by single force chains, not a powder compact.
        let bed_mm = 1e3 * ball_volume / 0.6 / bore_area;
        let min_mm = 8.0 * self.granules.mean_radius_mm;
        if bed_mm < min_mm {
            let min_count = (min_mm * 1e-3 * 0.6 * bore_area / per_granule).ceil();
            return Err(out_of_range(
                format!(
                    "granules.count (the settled bed would be {bed_mm:.2} mm deep, under 4 granule \
                     diameters: add granules or narrow the bore)"
                ),
                self.granules.count as f64,
                format!(
                    "about [{min_count}, inf) for this bore and granule size (each count draws \
                     its own radii)"
                ),
            ));
        }
        let column_mm = 1e3 * ball_volume / 0.3 / bore_area;
        let wall_mm = self.die.height_mm + self.die.feed_frame_mm;
        if column_mm > wall_mm {
            // The wall that is short: the feed frame when there is one, else the die.
            let (field, value, needed) = if self.die.feed_frame_mm > 0.0 {
                (
                    "die.feed_frame_mm",
                    self.die.feed_frame_mm,
                    column_mm - self.die.height_mm,
                )
            } else {
                ("die.height_mm", self.die.height_mm, column_mm)
            };
            return Err(out_of_range(
                format!(
                    "{field} (the granules' loose column needs {column_mm:.1} mm of wall, die and \
                     feed frame: raise it or use fewer granules)"
                ),
                value,
                format!("[{needed:.1}, inf) mm for these granules"),
            ));
        }
        // With a feed frame the settled bed must still lie in the die: balls settle to a
        // solid fraction above 0.45 (the default scene's bed: 0.51).
        let settled_mm = 1e3 * ball_volume / SETTLED_BALL_FRACTION / bore_area;
        if self.die.feed_frame_mm > 0.0 && settled_mm > self.die.height_mm {
            return Err(out_of_range(
                format!(
                    "die.height_mm (the settled bed may reach {settled_mm:.1} mm, at a ball \
                     fraction of {SETTLED_BALL_FRACTION}: the die must hold it)"
                ),
                self.die.height_mm,
                format!("[{settled_mm:.1}, inf) mm for these granules"),
            ));
        }
        Ok(())
    }

    /// The granule radii, m, in placement order (deterministic in the seed).
    pub fn radii_m(&self) -> Vec<f64> {
        let g = &self.granules;
        let mut rng = SplitMix(g.seed ^ 0x5EED);
        let mean = 1e-3 * g.mean_radius_mm;
        match &g.size {
            SizeDistribution::Uniform { spread } => (0..g.count)
                .map(|_| mean * (1.0 + spread * (2.0 * rng.next() - 1.0)))
                .collect(),
            SizeDistribution::Fractions(list) => {
                let total: f64 = list.iter().map(|x| x.1).sum();
                let mut out = Vec::with_capacity(g.count);
                let mut assigned = 0usize;
                for (k, &(r, f)) in list.iter().enumerate() {
                    let n = if k + 1 == list.len() {
                        g.count - assigned
                    } else {
                        ((f / total) * g.count as f64).round() as usize
                    };
                    let n = n.min(g.count - assigned);
                    out.extend(std::iter::repeat_n(1e-3 * r, n));
                    assigned += n;
                }
                // Shuffle so sizes are mixed in the fill (Fisher-Yates).
                for i in (1..out.len()).rev() {
                    let j = (rng.next() * (i + 1) as f64) as usize;
                    out.swap(i, j.min(i));
                }
                out
            }
        }
    }

    /// The largest force-loading target, MPa: the punch pressure at which a granule's
    /// contacts overlap it by half its radius, `p = 0.5 / (4 pi Pi)` in units of Y.
    pub fn max_force_target_mpa(&self) -> f64 {
        let pi_ratio = OVERLAP_BOUND * self.force_scale() / self.auto_force_scale();
        0.5 / (4.0 * PI * pi_ratio) * self.material.youngs_modulus * 1e-6
    }

    /// A force scale that keeps overlaps small: with `Pi = s Y r / (m/2 (2 pi f)^2)` the
    /// contact spring's compliance against the granule's modulus, a granule at pressure `p`
    /// overlaps its contacts by about `delta / r = 4 pi p Pi` summed over them. This returns
    /// the `s` giving `Pi = 5e-2` for the mean granule: measured on a 300-granule tablet,
    /// mean overlaps 0.1% and the largest about 1% of the radius at D = 0.9. A larger `Pi`
    /// makes the simulated forces larger against the granules' inertia (more quasi-static)
    /// and the overlaps larger; the overlaps' share of the compact's volume is then the error
    /// of D.
    pub fn auto_force_scale(&self) -> f64 {
        let r = 1e-3 * self.granules.mean_radius_mm;
        let m = self.material.alpha_min * self.material.solid_density * 4.0 / 3.0 * PI * r.powi(3);
        let k = 0.5 * m * (2.0 * PI * self.numerics.contact_frequency_hz).powi(2);
        OVERLAP_BOUND * k / (self.material.youngs_modulus * r)
    }

    /// The force scale a press built from this configuration runs at:
    /// `coupling.force_scale`, or [`auto_force_scale`](Self::auto_force_scale) when that is 0.
    pub fn force_scale(&self) -> f64 {
        if self.coupling.force_scale == 0.0 {
            self.auto_force_scale()
        } else {
            self.coupling.force_scale
        }
    }

    /// Contact stiffness times `k` at the force scale in effect now: the natural frequency
    /// times `sqrt k`, and `coupling.force_scale` pinned to [`force_scale`](Self::force_scale)
    /// so that it does not follow the frequency. With `scale_dt` the time step is divided by
    /// `sqrt k` too, so a substep resolves the stiffer spring as it did the old one
    /// (`2 pi f dt / substeps` unchanged: the DEM practice of a time step set as a fraction
    /// of `sqrt(m / k)`). The convergence checks and the trade-off study use it.
    pub fn scale_contact_stiffness(&mut self, k: f64, scale_dt: bool) {
        self.coupling.force_scale = self.force_scale();
        self.numerics.contact_frequency_hz *= k.sqrt();
        if scale_dt {
            self.numerics.dt_s /= k.sqrt();
        }
    }

    /// The punch travel per step times `k` at the same time step: a kinematic punch's speed
    /// (or strain rate) times `k`, the acceleration, deceleration and hold `1 / k` times the
    /// steps (at least one; 0 stays 0), and the approach's last travel (`stop_tolerance`)
    /// times `k`. Every start, stop and hold covers the same strain in `1 / k` times the
    /// steps, and so lasts `1 / k` times as long. The convergence checks, the trade-off study
    /// and the presets use it.
    pub fn scale_travel(&mut self, k: f64) {
        let c = &mut self.compression;
        c.loading.scale_speed(k);
        c.decel_steps = steps_over(c.decel_steps, k);
        c.accel_steps = c.accel_steps.map(|a| steps_over(a, k));
        c.hold_steps = steps_over(c.hold_steps, k);
        c.stop_tolerance *= k;
    }

    /// The time step times `k` with every phase as long in time and the punch as fast: the
    /// compression's time step `numerics.dt_s` times `k`; the steps of its start, stops and
    /// holds and of the dwell `1 / k` times as many (at least one; a count of 0 stays 0); the
    /// approach's last travel per step (`stop_tolerance`) times `k`, so that it moves as fast.
    /// The fill (at `fill_dt_s`) is left as it is, and so is the ejection when it runs at its
    /// own `ejection_dt_s` (otherwise its start, `phases.ejection_accel_steps`, scales too).
    /// The trade-off study's time-step variants use it.
    pub fn scale_time_step(&mut self, k: f64) {
        let steps = |n: usize| steps_over(n, k);
        self.numerics.dt_s *= k;
        let c = &mut self.compression;
        c.decel_steps = steps(c.decel_steps);
        c.accel_steps = c.accel_steps.map(steps);
        c.hold_steps = steps(c.hold_steps);
        c.stop_tolerance *= k;
        self.phases.dwell_steps = steps(self.phases.dwell_steps);
        if self.numerics.ejection_dt_s.is_none() {
            self.phases.ejection_accel_steps = steps(self.phases.ejection_accel_steps);
        }
    }
}

/// A count of steps for a phase `1 / k` times as long in steps: `n / k` rounded, at least one
/// (a count of 0 stays 0: the press reads 0 as its own setting).
fn steps_over(n: usize, k: f64) -> usize {
    match n {
        0 => 0,
        n => ((n as f64 / k).round() as usize).max(1),
    }
}

/// Rapier's contact softness: `f` for contacts between dynamic bodies, `2 f` against fixed
/// and kinematic ones (the die and the punches).
fn set_contact_frequency(ip: &mut IntegrationParameters, f: f64, damping_ratio: f64) {
    ip.contact_softness = SpringCoefficients::new(f as Real, damping_ratio as Real);
    ip.static_contact_softness = SpringCoefficients::new(2.0 * f as Real, damping_ratio as Real);
}

/// A small deterministic generator (SplitMix64), so runs repeat exactly on any machine.
struct SplitMix(u64);

impl SplitMix {
    /// Uniform in [0, 1).
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E3779B97F4A7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D049BB133111EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }
}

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
    /// Force the granules exert on the upper punch (downward reaction, positive), N.
    pub upper_force_n: f64,
    /// Force the granules exert on the lower punch (positive pushing it down), N.
    pub lower_force_n: f64,
    /// Upper punch pressure, MPa.
    pub punch_pressure_mpa: f64,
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

/// Handles of the press's bodies.
#[derive(Debug, Clone)]
struct Parts {
    lower_body: RigidBodyHandle,
    lower: ColliderHandle,
    upper_body: RigidBodyHandle,
    upper: ColliderHandle,
    /// The die wall's staves: body, collider and the outward normal `(cos, sin)` in `x, z`.
    staves: Vec<(RigidBodyHandle, ColliderHandle, [f64; 2])>,
}

/// The wall's friction combine rule: it outranks the granules' Average, so granule-wall
/// friction is exactly `granule_wall` (Min when it is below the granule friction, Max above).
fn wall_combine_rule(f: &FrictionConfig) -> CoefficientCombineRule {
    if f.granule_wall <= f.granule_granule {
        CoefficientCombineRule::Min
    } else {
        CoefficientCombineRule::Max
    }
}

/// The die wall's and the punches' thickness, m: four granule radii, at least a fifth of the
/// bore radius.
fn wall_thickness(config: &PressConfig) -> f64 {
    (4.0 * 1e-3 * config.granules.mean_radius_mm).max(0.1e-3 * config.die.bore_diameter_mm)
}

/// Inserts the die wall from the lower punch face up to `height`, m: a ring of overlapping
/// fixed staves whose flat faces lie at the bore radius.
fn insert_wall(
    world: &mut PhysicsWorld,
    config: &PressConfig,
    height: f64,
) -> Vec<(RigidBodyHandle, ColliderHandle, [f64; 2])> {
    let bore_radius = 0.5e-3 * config.die.bore_diameter_mm;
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

/// A punch press being run: the world, the plugin and the record.
pub struct Press {
    config: PressConfig,
    /// The Rapier world.
    pub world: PhysicsWorld,
    /// The powder plugin.
    pub powder: PowderPipeline,
    parts: Parts,
    scale: f64,
    bore_radius: f64,
    bore_area: f64,
    solid_volume: f64,
    upper_y: f64,
    lower_y: f64,
    /// The wall's top, m: the die's, plus the feed frame's while it stands.
    wall_top: f64,
    step: usize,
    compression_start: usize,
    /// Simulated time, s, and its value when compression started.
    clock_s: f64,
    compression_clock_s: f64,
    rows: Vec<PressRow>,
    /// The overlaps of the last update.
    last_overlap: (f64, f64),
    granule_count: usize,
    material: MaterialId,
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
    /// The force scale used.
    pub force_scale: f64,
}

/// The die wall touches granules, never the punches: a dynamic (force-loaded) punch would
/// otherwise catch on the wall's staves (its cylinder, 0.5% narrower than the bore, was
/// measured held by one).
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

impl Press {
    /// Builds the die, fills it and returns the press ready to settle.
    pub fn new(config: PressConfig) -> Result<Press, PowderError> {
        config.validate()?;
        let mut coupling = config.coupling;
        coupling.force_scale = config.force_scale();
        let scale = coupling.force_scale;
        let mut powder = PowderPipeline::new(config.settings, coupling)?;
        let material = powder.add_material(config.material)?;

        let n = &config.numerics;
        let mut world = PhysicsWorld::default();
        let ip = &mut world.integration_parameters;
        ip.dt = n.fill_dt_s as Real;
        ip.length_unit = (2e-3 * config.granules.mean_radius_mm) as Real;
        ip.num_solver_iterations = n.substeps;
        ip.num_internal_pgs_iterations = n.pgs_iterations;
        set_contact_frequency(
            ip,
            n.fill_contact_frequency_hz
                .unwrap_or(n.contact_frequency_hz),
            n.contact_damping_ratio,
        );
        ip.normalized_max_corrective_velocity = 1000.0;
        world.gravity = Vector::new(0.0, -9.81, 0.0);

        let bore_radius = 0.5e-3 * config.die.bore_diameter_mm;
        let segments = config.die.wall_segments;
        let bore_area = segments as f64 * bore_radius.powi(2) * (PI / segments as f64).tan();
        let height = 1e-3 * config.die.height_mm;

        let wall_mu = config.friction.granule_wall as Real;
        let wall_rule = wall_combine_rule(&config.friction);
        let thickness = wall_thickness(&config);
        // With a feed frame the wall stands die + frame high while filling; it is cut to the
        // die's height once the bed has settled.
        let frame = 1e-3 * config.die.feed_frame_mm;
        let staves = insert_wall(&mut world, &config, height + frame);
        let punch_r = (bore_radius * 0.995) as Real;
        let punch_half = (0.5 * thickness) as Real;
        let (lower_body, lower) = world.insert(
            RigidBodyBuilder::kinematic_position_based().translation(Vector::new(
                0.0,
                -punch_half,
                0.0,
            )),
            ColliderBuilder::cylinder(punch_half, punch_r)
                .friction(wall_mu)
                .friction_combine_rule(wall_rule)
                .collision_groups(PUNCH_GROUPS),
        );
        let upper_start = height + frame + 2.0 * thickness;
        let (upper_body, upper) = world.insert(
            RigidBodyBuilder::kinematic_position_based().translation(Vector::new(
                0.0,
                (upper_start as Real) + punch_half,
                0.0,
            )),
            ColliderBuilder::cylinder(punch_half, punch_r)
                .friction(wall_mu)
                .friction_combine_rule(wall_rule)
                .collision_groups(PUNCH_GROUPS),
        );

        // Random sequential placement without overlap in the bore, layer by layer upward.
        let radii = config.radii_m();
        let r_max = radii.iter().cloned().fold(0.0, f64::max);
        let mut rng = SplitMix(config.granules.seed);
        let mut placed: Vec<([f64; 3], f64)> = Vec::with_capacity(radii.len());
        let cell = 2.0 * r_max;
        let mut grid: std::collections::HashMap<(i64, i64, i64), Vec<usize>> =
            std::collections::HashMap::new();
        let key = |p: [f64; 3]| {
            (
                (p[0] / cell).floor() as i64,
                (p[1] / cell).floor() as i64,
                (p[2] / cell).floor() as i64,
            )
        };
        let mut y_floor = 0.0f64;
        for &r in &radii {
            let mut attempts = 0usize;
            loop {
                attempts += 1;
                if attempts.is_multiple_of(200) {
                    y_floor += 0.5 * r_max;
                }
                let reach = bore_radius - r * 1.05;
                let (x, z) = loop {
                    let x = (2.0 * rng.next() - 1.0) * reach;
                    let z = (2.0 * rng.next() - 1.0) * reach;
                    if x * x + z * z <= reach * reach {
                        break (x, z);
                    }
                };
                let y = y_floor + r + rng.next() * 4.0 * r_max;
                let p = [x, y, z];
                let (i, j, k) = key(p);
                let mut free = true;
                'search: for di in -1..=1 {
                    for dj in -1..=1 {
                        for dk in -1..=1 {
                            if let Some(list) = grid.get(&(i + di, j + dj, k + dk)) {
                                for &q in list {
                                    let (c, rq) = placed[q];
                                    let d2 = (c[0] - x).powi(2)
                                        + (c[1] - y).powi(2)
                                        + (c[2] - z).powi(2);
                                    if d2 < (r + rq).powi(2) * 1.0001 {
                                        free = false;
                                        break 'search;
                                    }
                                }
                            }
                        }
                    }
                }
                if free {
                    grid.entry((i, j, k)).or_default().push(placed.len());
                    placed.push((p, r));
                    break;
                }
            }
        }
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
            bore_area,
            solid_volume,
            upper_y: upper_start,
            lower_y: 0.0,
            wall_top: height + frame,
            step: 0,
            compression_start: 0,
            clock_s: 0.0,
            compression_clock_s: 0.0,
            rows: Vec::new(),
            last_overlap: (0.0, 0.0),
            granule_count,
            material,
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

    /// The force scale in use.
    pub fn force_scale(&self) -> f64 {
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

    fn set_punches(&mut self) {
        let half = self.world.colliders[self.parts.lower]
            .shape()
            .as_cylinder()
            .map_or(0.0, |c| c.half_height) as f64;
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
    fn advance(&mut self) -> Result<(), PowderError> {
        self.set_punches();
        self.world.step();
        let report = self.powder.update_world(&mut self.world)?;
        self.last_overlap = (report.max_overlap, report.mean_overlap);
        self.step += 1;
        self.clock_s += self.world.integration_parameters.dt as f64;
        Ok(())
    }

    /// The top of the highest granule inside the bore, m.
    fn bed_top(&self) -> f64 {
        self.granule_tops().last().copied().unwrap_or(self.lower_y)
    }

    /// The granule tops `y + r`, sorted, m.
    fn granule_tops(&self) -> Vec<f64> {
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
    /// tops above the lower punch, m (used for the elastic recovery, under load and after).
    fn robust_height(&self) -> f64 {
        let tops = self.granule_tops();
        let k = ((tops.len() as f64 - 1.0) * 0.95).round() as usize;
        tops.get(k).map_or(0.0, |t| t - self.lower_y)
    }

    /// Sets the granules' linear and angular damping, 1/s.
    fn damp_granules(&mut self, per_s: f64) {
        for &c in self.powder.colliders() {
            if let Some(b) = self.world.colliders[c].parent() {
                let body = &mut self.world.bodies[b];
                body.set_linear_damping(per_s as Real);
                body.set_angular_damping(per_s as Real);
            }
        }
    }

    /// The current measurements as a row.
    fn measure(&self, phase: Phase, converged: bool) -> PressRow {
        // While filling, gravity is real and the forces physical; afterwards they are scaled.
        let s = if phase == Phase::Fill {
            1.0
        } else {
            self.scale
        };
        let up = self.powder.force_on(self.parts.upper);
        let low = self.powder.force_on(self.parts.lower);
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
            Phase::Unloading | Phase::Ejection if upper_force <= 0.0 => {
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
                rr < self.bore_radius
                    && (p.y as f64) > self.lower_y - 1e-9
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

    fn record(&mut self, phase: Phase, converged: bool, force: bool) {
        if force || self.step.is_multiple_of(self.config.record_every) {
            let row = self.measure(phase, converged);
            self.rows.push(row);
        }
    }

    /// Runs every enabled phase; `progress(press, phase)` is called after every step (for a
    /// progress bar or snapshots; the library itself prints nothing). Returns what was
    /// measured.
    pub fn run(
        &mut self,
        mut progress: impl FnMut(&Press, Phase),
    ) -> Result<PressOutcome, PowderError> {
        // ---- fill and settle: real gravity, law frozen ----
        self.powder.set_frozen(true);
        let settle = self.config.phases.settle_steps;
        let r = 1e-3 * self.config.granules.mean_radius_mm;
        for k in 0..settle {
            self.advance()?;
            progress(self, Phase::Fill);
            if k % 50 == 49 {
                let ke: f64 = self
                    .powder
                    .colliders()
                    .iter()
                    .filter_map(|&c| self.world.colliders[c].parent())
                    .map(|b| self.world.bodies[b].linvel().length_squared() as f64)
                    .sum::<f64>()
                    / self.granule_count as f64;
                // Settled: the rms speed is below 1% of sqrt(g r), the speed scale of a
                // granule rearranging under its weight.
                if k > 200 && ke.sqrt() < 0.01 * (9.81 * r).sqrt() {
                    break;
                }
            }
        }
        // The feed frame goes: the wall is cut to the die's height, which must hold the bed.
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
            for (body, _, _) in std::mem::take(&mut self.parts.staves) {
                self.world.remove_body(body);
            }
            self.parts.staves = insert_wall(&mut self.world, &self.config, die_top);
            self.wall_top = die_top;
        }
        // The upper punch comes down to just above the bed.
        self.upper_y = self.bed_top() + 0.25 * r;
        let fill_height = self.upper_y - self.lower_y;
        let fill_density = self.solid_volume / (self.bore_area * fill_height);
        self.record(Phase::Fill, true, true);

        // ---- compression: gravity scaled with the forces, the law thawed ----
        self.world.gravity = Vector::new(0.0, (-9.81 * self.scale) as Real, 0.0);
        let n = self.config.numerics;
        self.world.integration_parameters.dt = n.dt_s as Real;
        set_contact_frequency(
            &mut self.world.integration_parameters,
            n.contact_frequency_hz,
            n.contact_damping_ratio,
        );
        self.powder.set_frozen(false);
        self.damp_granules(self.config.numerics.granule_damping_per_s);
        self.compression_start = self.step;
        self.compression_clock_s = self.clock_s;
        let c = self.config.compression.clone();
        let dt = self.config.numerics.dt_s;
        let mut max_overlap = 0.0f64;
        let max_steps = 200_000usize;
        match c.loading {
            Loading::Displacement { .. } | Loading::StrainRate { .. } => {
                // Stop-and-go: each increment accelerates, travels, decelerates onto its stop
                // (travel per step min(v, remaining / decel_steps)), holds, and records the
                // converged point. Only the held points are free of the contacts' dashpot.
                // `v` is the travel per step at the current height.
                let loading = c.loading;
                let travel_at =
                    |height: f64| 1e-3 * loading.speed_mm_per_s(1e3 * height).unwrap_or(0.0) * dt;
                let ramp = c.decel_steps.max(1) as f64;
                let accel = c.accel_steps.unwrap_or(c.decel_steps).max(1) as f64;
                loop {
                    let height = self.upper_y - self.lower_y;
                    let mut next = self.upper_y - c.increment_strain * height;
                    if c.increment_heckel > 0.0 {
                        let d = self.solid_volume / (self.bore_area * height);
                        let d_next = 1.0 - (1.0 - d) * (-c.increment_heckel).exp();
                        next = next.min(self.punch_at_density(d_next));
                    }
                    let (stop, ends_on_density) = self.final_stop(&c, next);
                    // Travel per step min(v, remaining / decel_steps): the punch comes onto
                    // its stop geometrically, which lets the bed relax on the way (a constant
                    // deceleration of the same length, tried, stops short of converged: the
                    // held force then depends on the approach).
                    let mut travel = 0.0f64;
                    while self.upper_y - stop > c.stop_tolerance * height {
                        let remaining = self.upper_y - stop;
                        let v = travel_at(self.upper_y - self.lower_y);
                        travel = (travel + v / accel).min(v).min(remaining / ramp);
                        self.upper_y -= travel.max(c.stop_tolerance * height);
                        self.advance()?;
                        max_overlap = max_overlap.max(self.last_overlap.0);
                        self.record(Phase::Compression, false, false);
                        progress(self, Phase::Compression);
                        if self.step - self.compression_start > max_steps {
                            break;
                        }
                    }
                    // The hold's first step closes the last gap (at most `stop_tolerance` of
                    // the height, the approach's last travel), so each stop is exact: a hold
                    // of 0 steps still takes that one.
                    self.upper_y = stop;
                    for _ in 0..c.hold_steps.max(1) {
                        self.advance()?;
                        max_overlap = max_overlap.max(self.last_overlap.0);
                        self.record(Phase::Compression, false, false);
                        progress(self, Phase::Compression);
                    }
                    let row = self.measure(Phase::Compression, true);
                    self.rows.push(row);
                    if row.punch_pressure_mpa >= c.target_pressure_mpa
                        || ends_on_density
                        || row.relative_density >= c.target_relative_density
                        || self.step - self.compression_start > max_steps
                    {
                        break;
                    }
                }
            }
            Loading::Force { ramp_s } => {
                // A dynamic punch pushed by the ramped pressure, released onto the bed: the
                // kinematic punch first comes down onto the highest granule top.
                self.upper_y = self.bed_top();
                self.set_punches();
                let half = self.world.colliders[self.parts.upper]
                    .shape()
                    .as_cylinder()
                    .map_or(0.0, |c| c.half_height);
                let b = &mut self.world.bodies[self.parts.upper_body];
                b.set_translation(Vector::new(0.0, self.upper_y as Real + half, 0.0), true);
                b.set_linvel(Vector::ZERO, true);
                self.make_upper_dynamic(c.target_pressure_mpa, ramp_s);
                let ramp_steps = (ramp_s / dt).ceil() as usize;
                for k in 0..ramp_steps {
                    let p = c.target_pressure_mpa * ((k + 1) as f64 / ramp_steps as f64);
                    self.push_upper(p);
                    self.advance()?;
                    self.upper_y = self.upper_face();
                    max_overlap = max_overlap.max(self.last_overlap.0);
                    let row = self.measure(Phase::Compression, false);
                    self.record(Phase::Compression, false, false);
                    progress(self, Phase::Compression);
                    if row.relative_density >= c.target_relative_density {
                        break;
                    }
                }
                self.record(Phase::Compression, false, true);
            }
        }

        // ---- dwell ----
        if self.config.phases.dwell {
            for _ in 0..self.config.phases.dwell_steps {
                if matches!(c.loading, Loading::Force { .. }) {
                    self.push_upper(c.target_pressure_mpa);
                }
                self.advance()?;
                if matches!(c.loading, Loading::Force { .. }) {
                    self.upper_y = self.upper_face();
                }
                max_overlap = max_overlap.max(self.last_overlap.0);
                self.record(Phase::Dwell, false, false);
                progress(self, Phase::Dwell);
            }
        }
        let end_of_load = self.measure(Phase::Dwell, true);
        let loaded_robust = self.robust_height();
        self.rows.push(end_of_load);
        // The largest pressure of the converged points (the punch at rest): while it moves,
        // the contacts' dashpot adds a speed-dependent force.
        let (max_row_p, max_row) = self
            .rows
            .iter()
            .filter(|r| r.converged && (r.phase == Phase::Compression || r.phase == Phase::Dwell))
            .map(|r| (r.punch_pressure_mpa, *r))
            .fold((f64::NEG_INFINITY, end_of_load), |a, b| {
                if b.0 > a.0 { b } else { a }
            });

        // ---- unloading ----
        let mut unloaded_height = None;
        let mut unloaded_robust = None;
        let mut residual_radial = None;
        if self.config.phases.unloading {
            if matches!(c.loading, Loading::Force { .. }) {
                self.make_upper_kinematic();
            }
            self.damp_granules(self.config.numerics.unloading_damping_per_s);
            let v = 1e-3 * self.config.phases.unloading_speed_mm_per_s * dt;
            let clear = 4.0 * r;
            let mut since_free = 0usize;
            let start = self.upper_y;
            while since_free < 200 && self.upper_y < start + 1e-3 * self.config.die.height_mm {
                let f = self.powder.force_on(self.parts.upper)[1];
                if f <= 0.0 {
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
            unloaded_height = Some(row.compact_height_mm);
            residual_radial = Some(row.radial_wall_force_n);
            unloaded_robust = Some(self.robust_height());
            self.rows.push(row);
            self.damp_granules(self.config.numerics.granule_damping_per_s);
        }

        // ---- ejection ----
        let mut ejection_force = None;
        if self.config.phases.ejection {
            if !self.config.phases.unloading && matches!(c.loading, Loading::Force { .. }) {
                self.make_upper_kinematic();
            }
            // The upper punch out of the way, then the lower punch pushes the tablet out, at
            // the ejection's own time step when the scene sets one.
            self.upper_y = 1.5e-3 * self.config.die.height_mm;
            let dt = self.config.numerics.ejection_dt_s.unwrap_or(dt);
            self.world.integration_parameters.dt = dt as Real;
            self.damp_granules(self.config.numerics.ejection_damping_per_s);
            let v = 1e-3 * self.config.phases.ejection_speed_mm_per_s * dt;
            let ramp = self.config.phases.ejection_accel_steps.max(1) as f64;
            let top = 1e-3 * self.config.die.height_mm;
            let mut max_force = 0.0f64;
            let mut guard = 0usize;
            loop {
                let lowest = self
                    .powder
                    .colliders()
                    .iter()
                    .zip(self.powder.granules())
                    .map(|(&c, g)| self.world.colliders[c].translation().y as f64 - g.radius)
                    .fold(f64::INFINITY, f64::min);
                // Done when the tablet is out; a punch face past the die top with granules
                // still below it has lost them (counted in `granules_in_die`).
                if lowest > top || self.lower_y > top || guard > max_steps {
                    break;
                }
                guard += 1;
                self.lower_y += v * (guard as f64 / ramp).min(1.0);
                self.advance()?;
                let row = self.measure(Phase::Ejection, false);
                // The ejection force is what the die wall resists with (its friction load,
                // upward): the punch force itself also carries the contacts' dashpot at the
                // ejection speed, which at the stiffness scale s stands for forces far larger
                // than any physical one.
                max_force = max_force.max(-row.wall_friction_n);
                self.record(Phase::Ejection, false, false);
                progress(self, Phase::Ejection);
            }
            ejection_force = Some(max_force);
            let row = self.measure(Phase::Ejection, true);
            self.rows.push(row);
        }

        let min_h = end_of_load.compact_height_mm;
        let axial = max_row.punch_pressure_mpa;
        Ok(PressOutcome {
            fill_relative_density: fill_density,
            max_relative_density: self
                .rows
                .iter()
                .filter(|r| r.phase == Phase::Compression || r.phase == Phase::Dwell)
                .map(|r| r.relative_density)
                .fold(0.0, f64::max),
            max_punch_pressure_mpa: max_row_p,
            final_relative_density: end_of_load.relative_density,
            min_compact_height_mm: min_h,
            unloaded_compact_height_mm: unloaded_height,
            elastic_recovery_percent: unloaded_robust
                .map(|h| 100.0 * (h - loaded_robust) / loaded_robust),
            ejection_force_n: ejection_force,
            residual_radial_wall_force_n: residual_radial,
            stress_ratio_at_max: if axial > 0.0 {
                max_row.radial_wall_pressure_mpa / axial
            } else {
                0.0
            },
            max_overlap,
            mean_overlap_at_max: max_row.mean_overlap,
            granules: (self.granule_count, self.powder.len()),
            steps: self.step,
            force_scale: self.scale,
        })
    }

    /// The upper punch face height at which the compact has relative density `d`, m.
    fn punch_at_density(&self, d: f64) -> f64 {
        self.lower_y + self.solid_volume / (self.bore_area * d)
    }

    /// The upper punch face height, m (from its body).
    fn upper_face(&self) -> f64 {
        let half = self.world.colliders[self.parts.upper]
            .shape()
            .as_cylinder()
            .map_or(0.0, |c| c.half_height) as f64;
        self.world.bodies[self.parts.upper_body].translation().y as f64 - half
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
        let mut held = self
            .rows
            .iter()
            .rev()
            .filter(|r| r.phase == Phase::Compression && r.converged);
        if let Some(b) = held.next() {
            let (p_b, d_b) = (b.punch_pressure_mpa, b.relative_density);
            // The steeper of the secants from the two held points before the latest: a small
            // bed's single points scatter, and a flat secant through two of them (219 MPa
            // 0.018 in D past 214) aimed the study's reference a whole increment on, to 351
            // MPa against a 250 MPa target. A steep one at worst lands short, which the next
            // increment corrects.
            let slope = held
                .take(2)
                .filter(|a| a.punch_pressure_mpa > 0.0 && p_b > a.punch_pressure_mpa)
                .filter(|a| d_b > a.relative_density)
                .map(|a| (p_b / a.punch_pressure_mpa).ln() / (d_b - a.relative_density))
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

    /// The upper punch made dynamic for force loading: its mass that of the granules, and a
    /// drag (linear damping) that holds it to a terminal speed of two bed heights per ramp
    /// under the target force, so it presses the bed quasi-statically instead of striking
    /// it (the forces are scaled by `s`, the punch's inertia is not). The drag vanishes at
    /// rest, so a held punch carries exactly the applied force.
    fn make_upper_dynamic(&mut self, target_pressure_mpa: f64, ramp_s: f64) {
        let m = self.powder.totals().mass;
        let f = target_pressure_mpa * 1e6 * self.bore_area * self.scale;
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

    fn make_upper_kinematic(&mut self) {
        self.upper_y = self.upper_face();
        let b = &mut self.world.bodies[self.parts.upper_body];
        b.set_body_type(RigidBodyType::KinematicPositionBased, true);
    }

    /// Sets the force on the dynamic upper punch for a punch pressure, MPa.
    fn push_upper(&mut self, pressure_mpa: f64) {
        let f = pressure_mpa * 1e6 * self.bore_area * self.scale;
        let b = &mut self.world.bodies[self.parts.upper_body];
        b.reset_forces(true);
        b.add_force(Vector::new(0.0, -f as Real, 0.0), true);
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
