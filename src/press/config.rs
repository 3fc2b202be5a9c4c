//! The scene's configuration schema: one struct per section of `assets/punch_press.ron`.

use serde::{Deserialize, Serialize};

use crate::config::{Hardening, Material, Settings};
use crate::error::PowderError;
use crate::{CouplingConfig, LawForce, RadiusMapping};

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

/// [`DieConfig::excluded_layer_radii`]'s default: the layer, in mean granule radii, that
/// makes the default scene's held curve the same at 2,000 and 4,000 granules.
pub const DEFAULT_EXCLUDED_LAYER_RADII: f64 = 0.17;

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
    /// so the tablet is pushed out over the die's height, not the loose column's. Defaults to
    /// 0: no frame, the die holds the loose column.
    pub feed_frame_mm: f64,
    /// Wall staves, in [12, 1024]. Defaults to 48.
    pub wall_segments: usize,
    /// The granule layer a die surface excludes, in mean granule radii, in [0, 0.5]: the
    /// wall's staves and both punch faces stand this far outside the nominal die that the
    /// record's density and pressures are taken over. A granule stands for a parcel of
    /// powder whose particles pack up to a wall; a ball's centre stays a radius from it,
    /// which leaves a looser layer at every die surface that a bed of many granules does not
    /// have. Without it the held curve depends on the granule count (P at D 0.8 from 2,000 to
    /// 4,000 granules: -9%); 0.17 is the layer measured in the default scene
    /// (docs/convergence.md, "Granule count"). Defaults to 0.17.
    pub excluded_layer_radii: f64,
}

impl Default for DieConfig {
    fn default() -> Self {
        DieConfig {
            bore_diameter_mm: 10.0,
            height_mm: 16.0,
            feed_frame_mm: 0.0,
            wall_segments: 48,
            excluded_layer_radii: DEFAULT_EXCLUDED_LAYER_RADII,
        }
    }
}

/// The granules.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GranuleConfig {
    /// Number of granules, in [1, 1,000,000]. Defaults to 2000.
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
    /// Time step of compression, dwell and unloading, s, in [1e-7, 1e-3] and small enough
    /// that a substep resolves the contact spring (`2 pi f dt / substeps <= 12`). Defaults to
    /// 1e-4.
    pub dt_s: f64,
    /// Solver substeps (`num_solver_iterations`), in [1, 64]. Defaults to 4.
    pub substeps: usize,
    /// Projected Gauss-Seidel iterations of each substep (Rapier's
    /// `num_internal_pgs_iterations`): more resolve the contact constraints of a substep more
    /// exactly, at their cost. Range [1, 64]. Defaults to 1 (Rapier's default).
    pub pgs_iterations: usize,
    /// Natural frequency of granule contacts, Hz (twice this against fixed bodies).
    /// Defaults to 32000: stiff enough that at the overlap bound the simulated forces are
    /// large against the granules' inertia (quasi-static compaction), soft enough that a
    /// substep resolves the spring (`2 pi f dt / substeps` = 5 at the default `dt_s`; see
    /// `docs/press.md` for how the curve depends on it).
    pub contact_frequency_hz: f64,
    /// Damping ratio of the contacts. Defaults to 1.
    pub contact_damping_ratio: f64,
    /// Time step during fill and settle, s, in [1e-7, 1e-3]: larger than `dt_s`, since
    /// settling needs no accuracy. Defaults to 2e-4.
    pub fill_dt_s: f64,
    /// Natural frequency of the contacts during fill and settle, Hz (twice this against
    /// fixed bodies); `None` is `contact_frequency_hz`. Defaults to `None`.
    ///
    /// Softer springs, resolved at `fill_dt_s`, let a large bed settle instead of rattling
    /// (the default scene takes 3000). A `Some` value is kept when a study stiffens the
    /// contacts ([`PressConfig::scale_contact_stiffness`]), so that both runs start from the
    /// same bed. The contacts take `contact_frequency_hz` when compression starts.
    pub fill_contact_frequency_hz: Option<f64>,
    /// Viscous damping of the granules' motion from compression on, 1/s, in [0, 1e7]
    /// (Rapier's linear and angular damping; none while the bed settles under real gravity).
    /// It damps rattling at rest, the collapse of force chains and the release of the
    /// contacts' elastic energy on unloading; the drag on the compaction flow, `m c v`, is far
    /// below the contact forces. Defaults to 2000.
    pub granule_damping_per_s: f64,
    /// The same damping while the upper punch retracts, 1/s, in [0, 1e7]: unloading is
    /// measured quasi-statically (the elastic recovery), and a granule the released contacts
    /// launch stops within a fraction of its radius. Defaults to 20000.
    pub unloading_damping_per_s: f64,
    /// Time step of the ejection, s, in [1e-7, 1e-3]; `None` is `dt_s`. The ejection is not
    /// part of the converged curve, so it may run coarser; the lower punch may travel a tenth
    /// of the smallest granule radius a step (checked at this dt). Defaults to `None`.
    pub ejection_dt_s: Option<f64>,
    /// The granules' viscous damping while the lower punch pushes the tablet out, 1/s, in
    /// [0, 1e7]. Defaults to 0: Rapier's damping acts on a body's absolute velocity, so it
    /// would drag the whole moving tablet with `M c v`, a body force the punch and the wall
    /// would carry; undamped, the wall's friction load is what the tablet's own stress gives
    /// it.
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
    /// The loading mode. Defaults to displacement at 30 mm/s.
    pub loading: Loading,
    /// Stop at this upper-punch pressure, MPa (force mode: the dwell pressure). Displacement
    /// loading ends at the first held point at or past it, its last increment aimed
    /// [`TARGET_PRESSURE_AIM`](super::TARGET_PRESSURE_AIM) past it. Defaults to 200.
    pub target_pressure_mpa: f64,
    /// Stop at this compact relative density, in (0, 1], if reached first (displacement
    /// loading ends its last increment exactly there). Defaults to 0.95.
    pub target_relative_density: f64,
    /// Steps over which a kinematic punch decelerates onto a stop (its travel a step
    /// `min(v, remaining / decel_steps)`): the geometric approach lets the bed relax onto the
    /// held point, and too short a one leaves the held curve time-step dependent. Defaults to
    /// 50.
    pub decel_steps: usize,
    /// Steps over which a kinematic punch accelerates from a hold to its speed (its travel
    /// grows by `v / accel_steps` a step); `None` takes `decel_steps`. The start matters less
    /// than the deceleration: it is the deceleration that lets the bed relax onto a held
    /// point. Defaults to `None`.
    pub accel_steps: Option<usize>,
    /// Stop-and-go loading of a displacement-driven punch: it advances by this fraction of
    /// the current compact height, in (0, 0.5), decelerates to rest, holds for `hold_steps`
    /// and records a converged point, until a target is met. Defaults to 0.04.
    pub increment_strain: f64,
    /// The smallest increment in the Heckel coordinate `ln(1 / (1 - D))`, in [0, 1]: each
    /// increment advances to the larger of `increment_strain` of the height and the density
    /// `D' = 1 - (1 - D) exp(-increment_heckel)`, so that a loose bed, where a strain
    /// increment moves the Heckel plot's ordinate little and the pressure less, is not held
    /// at every few MPa. The targets are checked at held points, so a long increment into a
    /// bed that cannot densify (a rigid or nearly rigid material) presses on into
    /// interpenetration (the overlap warning says so): keep it 0 for such a material. 0
    /// switches it off. Defaults to 0.
    pub increment_heckel: f64,
    /// Steps held at each stop (at least one: its first step closes the approach's last gap,
    /// so the punch holds exactly on the stop). After a fast approach the held pressure is
    /// still relaxing (on the default scene 60 steps read 7-9% under its 20), so a curve is
    /// compared with another at the same hold. Defaults to 100.
    pub hold_steps: usize,
    /// The decelerating punch's smallest travel per step, as a fraction of the compact
    /// height, in (0, 0.01]: the geometric approach (`remaining / decel_steps` a step) never
    /// arrives, so its last steps run at this travel onto the stop. Every factor of 10 looser
    /// saves `decel_steps * ln 10` steps per stop; keep the last travel below the contacts'
    /// elastic overlap. The punch holds exactly on its stop whatever the tolerance (see
    /// `hold_steps`). Defaults to 1e-6.
    pub stop_tolerance: f64,
    /// The compression's step budget, at least 1: a stroke that has not met a target by then
    /// holds where its punch stands, records that point and ends
    /// ([`PressOutcome::compression_budget_spent`](super::PressOutcome::compression_budget_spent)
    /// says so). A strain-rate loading needs about `ln(D / D_fill) / (rate x dt)` steps from
    /// the fill's density to D, the stops' and holds' aside (200,000 steps at 5e-5 s take
    /// 0.1 /s from the default fill to about D 0.77). Defaults to 200,000.
    pub max_steps: usize,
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
            max_steps: 200_000,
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
    /// Lower punch speed during ejection, mm/s: at most a tenth of the smallest granule
    /// radius per ejection step. Defaults to 100.
    pub ejection_speed_mm_per_s: f64,
    /// Steps over which the lower punch's speed ramps from rest to
    /// `ejection_speed_mm_per_s` (its travel grows by `v / ejection_accel_steps` a step), in
    /// [0, 100,000]; 0 starts it at full speed. A kinematic punch started at full speed
    /// drives its travel of one step into the tablet's bottom layer at once, and that jolt
    /// reads as ejection force; over a ramp the wall resists the tablet's acceleration only,
    /// a load that halves when the ramp doubles. Defaults to 60.
    pub ejection_accel_steps: usize,
    /// Steps the ejected tablet rests on the lower punch before its out-of-die size is
    /// read, in [0, 1,000,000] (run only when the material bonds). Defaults to 200.
    pub rest_steps: usize,
    /// The diametral compression test of the rested tablet (run only when the material
    /// bonds). Defaults to true.
    pub diametral: bool,
    /// Each diametral platen's speed, mm/s: at most a tenth of the smallest granule radius
    /// per step. Defaults to 1 (a diametral strain rate of 0.2 /s on a 10 mm tablet: halving
    /// it moves the strength by 0.5%, and 2 or 3 mm/s read 16-18% high, docs/tablet.md).
    pub diametral_speed_mm_per_s: f64,
    /// The diametral test ends, the tablet broken, once its load has fallen this fraction
    /// below its peak, in (0, 1): 0.2 ends on the first crack's drop; a lab's 0.5 is rarely
    /// reached by a tablet a few granules thick (`press::TabletOutcome`). Defaults to 0.2.
    pub diametral_break_drop: f64,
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
            rest_steps: 200,
            diametral: true,
            diametral_speed_mm_per_s: 1.0,
            diametral_break_drop: 0.2,
        }
    }
}

/// Everything a punch-press run uses. [`PressConfig::default()`] is the default scene,
/// `assets/punch_press.ron`: an MCC-like tablet (exponential hardening, c0 689, h 6.49, bonds
/// of 68 MPa) of 2000 granules in a 10 mm die under a 9 mm feed frame, loaded at a true strain
/// rate of 20 /s.
///
/// A scene file may leave sections and fields out. A field left out of a section takes
/// that section type's default (each field's doc gives it); a section left out takes its
/// type's default as well, except `settings`, which then has both relaxation times 0, and
/// `coupling`, which then has the automatic stiffness scale (0) and the jammed radius mapping
/// (`phi_jam` 0.45). A section or field given twice, or not known, is refused.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default = "PressConfig::left_out", deny_unknown_fields)]
pub struct PressConfig {
    /// The die.
    pub die: DieConfig,
    /// The granules.
    pub granules: GranuleConfig,
    /// The granule material.
    pub material: Material,
    /// The law's settings.
    pub settings: Settings,
    /// The coupling's knobs. `stiffness_scale` 0 means: choose it from the overlap bound
    /// ([`PressConfig::auto_stiffness_scale`]).
    pub coupling: CouplingConfig,
    /// Friction.
    pub friction: FrictionConfig,
    /// Numerics.
    pub numerics: NumericsConfig,
    /// Compression.
    pub compression: CompressionConfig,
    /// Phases.
    pub phases: PhasesConfig,
    /// Record a CSV row every this many steps, at least 1 (rows at phase ends and converged
    /// holds are always recorded). Defaults to 10.
    pub record_every: usize,
}

impl Default for PressConfig {
    /// The default scene, exactly as `assets/punch_press.ron` states it (`tests/press_default.rs`
    /// checks that they agree). The reasons for its numerics are in `docs/press.md`.
    fn default() -> Self {
        PressConfig {
            die: DieConfig {
                bore_diameter_mm: 10.0,
                height_mm: 7.0,
                feed_frame_mm: 9.0,
                wall_segments: 48,
                excluded_layer_radii: DEFAULT_EXCLUDED_LAYER_RADII,
            },
            granules: GranuleConfig::default(),
            material: Material {
                alpha_min: 0.5,
                compressibility: 689.0,
                dilatability: Some(0.05),
                hardening: Some(6.49),
                compression_exponent: Some(2.0),
                youngs_modulus: 8e9,
                solid_density: 1560.0,
                bond_strength_pa: Some(6.8e7),
            },
            settings: Settings {
                alpha_relaxation_time: 0.0,
                pressure_avg_time: 0.0,
                use_hardening: Hardening::Exponential,
                elastic_dilation: true,
                ..Settings::default()
            },
            coupling: CouplingConfig {
                stiffness_scale: 0.0,
                radius_mapping: RadiusMapping::Jammed { phi_jam: 0.45 },
                resize_tolerance: 1e-5,
                law_force: LawForce::Spring,
                relief_factor: 0.5,
                max_overlap_warning: 0.05,
                ..CouplingConfig::default()
            },
            friction: FrictionConfig {
                granule_granule: 0.3,
                granule_wall: 0.25,
            },
            numerics: NumericsConfig {
                dt_s: 5e-5,
                fill_contact_frequency_hz: Some(3000.0),
                ejection_dt_s: Some(1e-4),
                ..NumericsConfig::default()
            },
            compression: CompressionConfig {
                loading: Loading::StrainRate { per_s: 20.0 },
                target_pressure_mpa: 200.0,
                target_relative_density: 0.95,
                decel_steps: 90,
                accel_steps: Some(30),
                increment_strain: 0.06,
                increment_heckel: 0.2,
                hold_steps: 20,
                stop_tolerance: 3e-4,
                max_steps: 200_000,
            },
            phases: PhasesConfig {
                unloading_speed_mm_per_s: 60.0,
                ejection_speed_mm_per_s: 200.0,
                ..PhasesConfig::default()
            },
            record_every: 10,
        }
    }
}

impl PressConfig {
    /// What a scene file's left-out sections take: each section's own default, the law's
    /// relaxation times 0, the automatic stiffness scale and the jammed radius mapping.
    fn left_out() -> PressConfig {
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
                stiffness_scale: 0.0,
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

    /// The same scene with `count` granules of the same size distribution: the bore, the
    /// die height and the feed frame scale by `(count / granules.count)^(1/3)`, and a
    /// displacement-driven punch's speed with them, so the die keeps its aspect ratio, the
    /// loose column its height-to-bore ratio and the loading its strain rate. The other
    /// speeds are unchanged (the ejection's is bounded by the granule size). A count of 0, or
    /// a scene of 0 granules, changes only the count (validation names it).
    pub fn with_granule_count(mut self, count: usize) -> PressConfig {
        let old = self.granules.count;
        self.granules.count = count;
        if count == 0 || old == 0 {
            return self;
        }
        let k = (count as f64 / old as f64).cbrt();
        self.die.bore_diameter_mm *= k;
        self.die.height_mm *= k;
        self.die.feed_frame_mm *= k;
        if let Loading::Displacement { speed_mm_per_s } = &mut self.compression.loading {
            *speed_mm_per_s *= k;
        }
        self
    }

    /// Reads and validates a scene file.
    pub fn from_ron_file(path: impl AsRef<std::path::Path>) -> Result<PressConfig, PowderError> {
        let c: PressConfig = crate::config::ron_from_file(path.as_ref())?;
        c.validate()?;
        Ok(c)
    }
}
