//! Numerics chosen for the user: the world-wide numbers of a compaction scene derived from
//! what a user knows about the granules, and a check of what a world cannot resolve.
//!
//! A [`NumericsRequest`] holds the granule radius `r`, the material (`alpha_min`, the solid
//! density `rho_s`, Young's modulus `Y`), the highest physical pressure `P` the scene reaches,
//! the overlap bound `Pi` and the loading rate; [`NumericsRequest::derive`] turns it into
//! [`Numerics`]: time step, substeps, contact frequency, stiffness scale, length unit and
//! corrective-velocity cap. The punch press takes its automatic stiffness scale from
//! [`StiffnessScale::for_granule`], and [`CouplingConfig::default()`](crate::CouplingConfig)
//! (stiffness scale 0) derives its own from the registered granules by the same rule, so
//! there is one rule.
//!
//! # The rules
//!
//! | number | rule | why |
//! |---|---|---|
//! | granule mass | `m = alpha_min rho_s 4/3 pi r^3` | the mass the plugin gives a granule |
//! | contact spring | `k = m/2 (2 pi f)^2` | Rapier's spring of natural frequency `f` between two granules (`m_eff = m/2`) |
//! | overlap bound | `Pi = min(Pi_req, 0.05 / (2 * 4 pi P / Y))` | a granule at the dimensionless pressure `p` overlaps its contacts by about `4 pi p Pi` of its radius (the force `4 pi r^2 s Y p` on springs `k`); the largest contact overlap runs about twice the mean granule's (the default press: 3.2% at 200 MPa against `4 pi p Pi` = 1.6%), and `Pi` is lowered until that stays under 5% at `p = P / Y` |
//! | stiffness scale | `s = Pi k / (Y r)` | `Pi = s Y r / k` is the overlap, in radii, of a contact carrying `Y r^2`; see "Why these rules" |
//! | contact frequency | `f = 1600 Hz x strain rate x sqrt(0.05 / Pi)` | the granules' inertial number at a pressure, `I = (rate / 2 pi f) sqrt(6 / (pi Pi p))`, kept at the default press's (20 /s at 32 kHz) |
//! | substeps | 4 | two move the press's curve by 8-14% (`docs/convergence.md`) |
//! | time step | `dt = substeps / (2.5 f)`, at most 1e-3 s | a substep lasts 0.4 of the spring's period: `2 pi f dt / substeps = 0.8 pi = 2.51`, the default press's, where its held curve is converged in `dt` |
//! | length unit | `2 r` | Rapier scales its prediction distance, slop and contact-recycling distance by it; at 1 m a millimetre granule carries predictive contacts radii away |
//! | corrective-velocity cap | normalised `max(1000, e 0.05 r / L)` | Rapier pushes a contact `delta` deep apart at `e delta` (`e = omega / (h omega + 2 zeta)` per substep `h`), capped at the cap times the length unit `L`: below `e delta` a loaded contact creeps; this holds one at the overlap bound of 5% |
//!
//! The default press (0.3 mm MCC granules, `Y` = 8 GPa, 200 MPa, 20 /s) gives back its own
//! numbers: 32 kHz, 5e-5 s, 4 substeps, `s` = 3.71e-5 bit for bit (`tests/numerics.rs`). Its
//! corrective-velocity cap is 1000, which holds its largest overlaps (3.2%); the rule's 1114
//! holds any contact up to 5%.
//!
//! # Why these rules
//!
//! A Rapier contact is a spring of the bodies' mass and one global frequency, not of Young's
//! modulus. The law reads the pressure with a numerical modulus `s Y`, so a simulated force
//! `F` stands for the physical force `F / s`, and a granule at physical pressure `P` overlaps
//! by `4 pi (P / Y) Pi` of its radius whatever `f`. `Pi` alone sets the overlaps; `f` sets how
//! quasi-static the bed is at a loading rate (a larger `f` is a larger `s`, larger simulated
//! forces against the same inertia) and, through `dt`, the cost.
//!
//! # What the crate changes in a world, and what it does to the other bodies
//!
//! [`Numerics::apply`] and [`Numerics::world`] set world-wide parameters: every body of the
//! world shares them, not only the granules.
//!
//! | setting | value | effect on ordinary bodies |
//! |---|---|---|
//! | `dt`, `num_solver_iterations` | `dt`, 4 | their motion is integrated at the granules' small step |
//! | `contact_softness`, `static_contact_softness` | `f`, `2 f`, damping ratio 1 ([`set_contact_frequency`]) | their contacts are the same stiff springs: they overlap little and ring at kHz |
//! | `normalized_max_corrective_velocity` | the cap above | deep penetrations (a body dropped into another) are pushed apart faster |
//! | `length_unit` | `2 r` | prediction distance (`0.02 L`), slop and recycling distance shrink to the granules' scale: a body that moves more than the prediction distance in a step meets its contacts late, overlapping them, unless CCD catches it |
//! | gravity | `s g` ([`Numerics::world`]) | a weight in simulated units |
//!
//! Because contact forces are simulated forces (`s` times the physical ones), a body's weight
//! and any force an actuator applies must be scaled by `s` too, or they lose their physical
//! proportion to the contacts: a 1 N actuator applied unscaled pushes like `1 / s` N of
//! physical force. [`StiffnessScale::simulated_force`] scales forces in (the scale is
//! [`Numerics::stiffness_scale`], or the pipeline's
//! [`PowderPipeline::stiffness_scale`](crate::PowderPipeline::stiffness_scale));
//! [`PowderPipeline::physical_force_on`](crate::PowderPipeline::physical_force_on) reads a
//! collider's load back in newtons. This holds while inertia is negligible
//! (quasi-static loading); a body's momentum is not scaled.
//!
//! # What a world cannot resolve
//!
//! [`check`] reads a world's parameters against a request and returns [`Finding`]s: springs a
//! substep does not resolve (`2 pi f dt / substeps` above the default 2.51; above 12 the press
//! refuses it), a length unit more than 10 times off the granule diameter, an overlap bound
//! `Pi` past 0.05, a largest overlap past 5% at the highest pressure, a corrective-velocity cap
//! below what that overlap needs, contacts too soft for the loading rate.
//!
//! ```
//! use rapier_powder::numerics::{self, NumericsRequest};
//! use rapier_powder::Material;
//!
//! let request = NumericsRequest {
//!     radius_m: 0.3e-3,
//!     max_pressure_pa: 200e6,
//!     ..NumericsRequest::new(Material::default())
//! };
//! let numbers = request.derive()?;
//! assert_eq!(numbers.contact_frequency_hz, 32_000.0);
//! assert_eq!(numbers.dt_s, 5e-5);
//! let world = numbers.world(9.81); // gravity s g
//! let s = Some(numbers.stiffness_scale);
//! assert!(numerics::check(&request, &world.integration_parameters, s)?.is_empty());
//! // Rapier's defaults: 30 Hz contacts, a 1 m length unit.
//! let default = rapier_powder::rapier::prelude::IntegrationParameters::default();
//! assert!(!numerics::check(&request, &default, None)?.is_empty());
//! # Ok::<(), rapier_powder::PowderError>(())
//! ```

use std::f64::consts::PI;
use std::fmt;
use std::ops::Bound::{Excluded, Included, Unbounded};

use crate::config::{Material, in_range, positive};
use crate::error::PowderError;
use crate::rapier::math::Real;
use crate::rapier::math::Vector;
use crate::rapier::prelude::{IntegrationParameters, PhysicsWorld, SpringCoefficients};
pub use crate::stiffness::{StiffnessScale, granule_mass};

/// The overlap bound `Pi = s Y r / k` of the press and of the coupling's automatic stiffness
/// scale: a contact carrying `Y r^2` overlaps by 5% of the radius, which keeps the default
/// press's largest overlap at 3.2% at 200 MPa (`docs/validation.md`).
pub const DEFAULT_OVERLAP_BOUND: f64 = 5e-2;

/// The largest contact overlap, over the granule radius, a run accepts without a warning
/// ([`CouplingConfig::max_overlap_warning`](crate::CouplingConfig::max_overlap_warning)'s
/// default): past it the compact's geometry is set by contact softness.
pub const MAX_OVERLAP: f64 = 5e-2;

/// The largest contact overlap over the mean granule's `4 pi p Pi`: 2, the default press's
/// at its held points (3.2% at 200 MPa against 1.6%). An estimate, not a bound: the trade-off
/// study's reference reached 2.8 with its punch moving at 269 MPa (`docs/tradeoff.md`).
pub const LARGEST_OVERLAP_RATIO: f64 = 2.0;

/// Substeps (`num_solver_iterations`) of a derived world: 4, the default press's; two move
/// its curve by 8-14%, so they are not a speed knob.
pub const SUBSTEPS: usize = 4;

/// Substeps per period of the contact spring in a derived world: 2.5, so that
/// `2 pi f dt / substeps = 0.8 pi` ([`DEFAULT_SPRING_PHASE`]).
pub const SUBSTEPS_PER_PERIOD: f64 = 2.5;

/// `2 pi f dt / substeps` of a derived world and of the default press: `0.8 pi = 2.51`. The
/// press's held curve is converged in `dt` there; at 5 halving `dt` moves it by 7%.
/// [`check`] warns above it.
pub const DEFAULT_SPRING_PHASE: f64 = 2.0 * PI / SUBSTEPS_PER_PERIOD;

/// The largest `2 pi f dt / substeps` the press accepts: beyond it the held load depends on
/// `dt` (at 20 the curve sat 20-35% low yet looked converged).
pub const MAX_SPRING_PHASE: f64 = 12.0;

/// Contact frequency per unit of strain rate at [`DEFAULT_OVERLAP_BOUND`], Hz s: 1600, the
/// default press's 32 kHz at 20 /s, where halving the punch travel per step moves its curve by
/// less than 5%.
pub const HZ_PER_STRAIN_RATE: f64 = 1600.0;

/// The loading rate a request assumes unless told, 1/s: 20, the default press's.
pub const DEFAULT_STRAIN_RATE_PER_S: f64 = 20.0;

/// The longest derived time step, s: 1e-3 (a slow loading would otherwise take steps in which
/// granules and bodies travel far).
pub const MAX_DT_S: f64 = 1e-3;

/// The smallest corrective-velocity cap, normalised by the length unit (Rapier's
/// `normalized_max_corrective_velocity`): 1000, which [`compaction_world`] and
/// the press set (Rapier's default of 3 lets loaded contacts creep).
pub const NORMALIZED_MAX_CORRECTIVE_VELOCITY: f64 = 1000.0;

/// The damping ratio of the contact springs of a derived world: 1 (critical), the press's.
pub const CONTACT_DAMPING_RATIO: f64 = 1.0;

/// How far the length unit may be from the granule diameter, as a factor, before [`check`]
/// warns: 10.
pub const LENGTH_UNIT_FACTOR: f64 = 10.0;

/// Relative slack of [`check`]'s comparisons against the defaults' own values (a time step
/// rounded to f32, a stiffness scale recomputed from a frequency).
const ROUNDING: f64 = 1e-6;

/// The largest contact overlap, over the radius, expected at the physical pressure
/// `pressure_pa` with the overlap bound `overlap_bound`: `2 x 4 pi (P / Y) Pi`
/// ([`LARGEST_OVERLAP_RATIO`]).
pub fn largest_overlap(pressure_pa: f64, youngs_modulus_pa: f64, overlap_bound: f64) -> f64 {
    LARGEST_OVERLAP_RATIO * 4.0 * PI * (pressure_pa / youngs_modulus_pa) * overlap_bound
}

/// The contact frequency that keeps the granules as quasi-static at `strain_rate_per_s` and
/// the overlap bound `overlap_bound` as the default press is at 20 /s, Hz:
/// `1600 x rate x sqrt(0.05 / Pi)`.
pub fn contact_frequency_for(strain_rate_per_s: f64, overlap_bound: f64) -> f64 {
    HZ_PER_STRAIN_RATE * strain_rate_per_s * (DEFAULT_OVERLAP_BOUND / overlap_bound).sqrt()
}

/// The rate, 1/s, at which Rapier pushes a contact apart per metre of overlap between two
/// dynamic bodies (its `erp_inv_dt` at the substep `dt / substeps`): `omega / (h omega + 2
/// zeta)`.
fn corrective_rate(frequency_hz: f64, damping_ratio: f64, dt_s: f64, substeps: usize) -> f64 {
    let omega = 2.0 * PI * frequency_hz;
    let h = dt_s / substeps.max(1) as f64;
    omega / (h * omega + 2.0 * damping_ratio)
}

/// What a user knows about the granules of a scene; [`NumericsRequest::derive`] turns it into
/// [`Numerics`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NumericsRequest {
    /// Granule radius, m, > 0 (the mean radius of a mix). Defaults to 0.3e-3, the press's.
    pub radius_m: f64,
    /// The granule material; `alpha_min`, `solid_density` and `youngs_modulus` are read.
    /// Defaults to [`Material::default()`].
    pub material: Material,
    /// The highest physical pressure the scene reaches, Pa, > 0 (a punch pressure, a load
    /// over the area it presses). Defaults to 200e6, the press's target.
    pub max_pressure_pa: f64,
    /// The overlap bound `Pi = s Y r / k` asked for, in (0, 0.5]: the overlap, over the radius,
    /// of a contact carrying `Y r^2`; lowered when the highest pressure needs it. Defaults to
    /// [`DEFAULT_OVERLAP_BOUND`] (0.05).
    pub overlap_bound: f64,
    /// The loading rate, 1/s, > 0: a punch's or plate's speed over the height of the bed it
    /// presses. Defaults to [`DEFAULT_STRAIN_RATE_PER_S`] (20).
    pub strain_rate_per_s: f64,
}

impl Default for NumericsRequest {
    fn default() -> Self {
        NumericsRequest::new(Material::default())
    }
}

impl NumericsRequest {
    /// A request for granules of `material`, every other field at its default.
    pub fn new(material: Material) -> NumericsRequest {
        NumericsRequest {
            radius_m: 0.3e-3,
            material,
            max_pressure_pa: 200e6,
            overlap_bound: DEFAULT_OVERLAP_BOUND,
            strain_rate_per_s: DEFAULT_STRAIN_RATE_PER_S,
        }
    }

    /// Checks every field read; the first one out of range is the error.
    pub fn validate(&self) -> Result<(), PowderError> {
        let open = (Excluded(0.0), Unbounded);
        in_range("numerics.radius_m", self.radius_m, open, " m")?;
        in_range(
            "numerics.material.alpha_min",
            self.material.alpha_min,
            (Excluded(0.0), Excluded(1.0)),
            "",
        )?;
        in_range(
            "numerics.material.solid_density",
            self.material.solid_density,
            open,
            " kg/m^3",
        )?;
        in_range(
            "numerics.material.youngs_modulus",
            self.material.youngs_modulus,
            open,
            " Pa",
        )?;
        in_range(
            "numerics.max_pressure_pa",
            self.max_pressure_pa,
            open,
            " Pa",
        )?;
        in_range(
            "numerics.overlap_bound",
            self.overlap_bound,
            (Excluded(0.0), Included(0.5)),
            "",
        )?;
        in_range(
            "numerics.strain_rate_per_s",
            self.strain_rate_per_s,
            open,
            " 1/s",
        )
    }

    /// The mass of one granule, kg ([`granule_mass`]).
    pub fn granule_mass_kg(&self) -> f64 {
        granule_mass(self.radius_m, &self.material)
    }

    /// The overlap bound the highest pressure allows: the one asked for, lowered until the
    /// largest overlap expected at `max_pressure_pa` ([`largest_overlap`]) is [`MAX_OVERLAP`].
    pub fn overlap_bound_at_pressure(&self) -> f64 {
        let per_bound = largest_overlap(self.max_pressure_pa, self.material.youngs_modulus, 1.0);
        self.overlap_bound.min(MAX_OVERLAP / per_bound)
    }

    /// The numbers of the module's table, from this request (validated first).
    pub fn derive(&self) -> Result<Numerics, PowderError> {
        self.validate()?;
        let r = self.radius_m;
        let pi = self.overlap_bound_at_pressure();
        let f = contact_frequency_for(self.strain_rate_per_s, pi);
        let dt = (SUBSTEPS as f64 / (SUBSTEPS_PER_PERIOD * f)).min(MAX_DT_S);
        let length_unit = 2.0 * r;
        let e = corrective_rate(f, CONTACT_DAMPING_RATIO, dt, SUBSTEPS);
        let cap = (e * MAX_OVERLAP * r / length_unit).max(NORMALIZED_MAX_CORRECTIVE_VELOCITY);
        Ok(Numerics {
            dt_s: dt,
            substeps: SUBSTEPS,
            contact_frequency_hz: f,
            contact_damping_ratio: CONTACT_DAMPING_RATIO,
            overlap_bound: pi,
            stiffness_scale: StiffnessScale::for_granule(r, &self.material, f, pi),
            length_unit_m: length_unit,
            normalized_max_corrective_velocity: cap,
            largest_overlap: largest_overlap(
                self.max_pressure_pa,
                self.material.youngs_modulus,
                pi,
            ),
        })
    }
}

/// The world-wide numbers of a compaction scene ([`NumericsRequest::derive`]; the module docs
/// give each rule).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Numerics {
    /// Time step, s.
    pub dt_s: f64,
    /// Substeps a step (Rapier's `num_solver_iterations`).
    pub substeps: usize,
    /// Natural frequency of the contact springs between dynamic bodies, Hz (twice it against
    /// fixed and kinematic ones).
    pub contact_frequency_hz: f64,
    /// Damping ratio of the contact springs.
    pub contact_damping_ratio: f64,
    /// The overlap bound `Pi = s Y r / k` these numbers give.
    pub overlap_bound: f64,
    /// The stiffness scale `s`: a simulated force `F` stands for the physical force `F / s`.
    pub stiffness_scale: StiffnessScale,
    /// Rapier's `length_unit`, m: the granule diameter.
    pub length_unit_m: f64,
    /// Rapier's `normalized_max_corrective_velocity` (the cap in m/s is this times the length
    /// unit).
    pub normalized_max_corrective_velocity: f64,
    /// The largest contact overlap expected at the highest pressure, over the radius.
    pub largest_overlap: f64,
}

impl Numerics {
    /// Sets these numbers in a world's parameters: `dt`, the substeps, the contact springs
    /// ([`set_contact_frequency`]), the corrective-velocity cap and the length
    /// unit. Gravity is the world's, not a parameter: scale it with
    /// [`StiffnessScale::simulated_gravity`].
    pub fn apply(&self, params: &mut IntegrationParameters) {
        params.dt = self.dt_s as Real;
        params.num_solver_iterations = self.substeps;
        set_contact_frequency(
            params,
            self.contact_frequency_hz,
            self.contact_damping_ratio,
        );
        params.normalized_max_corrective_velocity = self.normalized_max_corrective_velocity as Real;
        params.length_unit = self.length_unit_m as Real;
    }

    /// A world with these numbers ([`compaction_world`], then
    /// [`apply`](Self::apply)) and the physical gravity `gravity_m_per_s2` along -y, scaled by
    /// `s` (the world's gravity is `s g`).
    pub fn world(&self, gravity_m_per_s2: f64) -> PhysicsWorld {
        let mut world = compaction_world(
            self.dt_s as Real,
            self.contact_frequency_hz as Real,
            self.stiffness_scale.simulated_gravity(gravity_m_per_s2) as Real,
            self.length_unit_m as Real,
        );
        self.apply(&mut world.integration_parameters);
        world
    }
}

/// How serious a [`Finding`] is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Severity {
    /// The results depend on the numerics more than the defaults' do.
    Warning,
    /// The press refuses it: the results are the numerics'.
    Refused,
}

/// One thing a world cannot resolve ([`check`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Finding {
    /// `2 pi f dt / substeps` above [`DEFAULT_SPRING_PHASE`] (2.51); above
    /// [`MAX_SPRING_PHASE`] (12) the press refuses it.
    UnresolvedSpring {
        /// `2 pi f dt / substeps` of the world.
        phase: f64,
    },
    /// A length unit more than [`LENGTH_UNIT_FACTOR`] times off the granule diameter.
    LengthUnit {
        /// The world's `length_unit`, m.
        length_unit_m: f64,
        /// The granule diameter, m.
        granule_diameter_m: f64,
    },
    /// An overlap bound `Pi = s Y r / k` past [`DEFAULT_OVERLAP_BOUND`] (0.05).
    OverlapBound {
        /// The world's `Pi`.
        overlap_bound: f64,
    },
    /// A largest overlap expected at the highest pressure past [`MAX_OVERLAP`] (5%).
    OverlapAtPressure {
        /// The expected largest overlap, over the radius ([`largest_overlap`]).
        largest_overlap: f64,
    },
    /// A corrective-velocity cap below what the expected largest overlap needs: loaded
    /// contacts creep.
    CorrectiveVelocity {
        /// The world's cap, m/s (`max_corrective_velocity()`).
        cap_m_per_s: f64,
        /// The corrective velocity a contact at the expected largest overlap needs, m/s.
        needed_m_per_s: f64,
    },
    /// Contacts softer than the loading rate needs ([`contact_frequency_for`]): the granules'
    /// inertia is not negligible.
    SoftContacts {
        /// The world's contact frequency, Hz.
        frequency_hz: f64,
        /// The frequency the loading rate needs, Hz.
        needed_hz: f64,
    },
}

impl Finding {
    /// How serious it is: [`Severity::Refused`] for a spring phase above 12, else a warning.
    pub fn severity(&self) -> Severity {
        match *self {
            Finding::UnresolvedSpring { phase } if phase > MAX_SPRING_PHASE => Severity::Refused,
            _ => Severity::Warning,
        }
    }
}

impl fmt::Display for Finding {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Finding::UnresolvedSpring { phase } => write!(
                f,
                "2 pi f dt / substeps = {phase:.3}: a substep does not resolve the contact \
                 spring (default {DEFAULT_SPRING_PHASE:.2}, the press refuses more than \
                 {MAX_SPRING_PHASE}); shorten dt or add substeps"
            ),
            Finding::LengthUnit {
                length_unit_m,
                granule_diameter_m,
            } => write!(
                f,
                "length_unit = {length_unit_m:e} m is more than {LENGTH_UNIT_FACTOR} times off \
                 the granule diameter {granule_diameter_m:e} m: Rapier's prediction distance, \
                 slop and recycling distance scale with it"
            ),
            Finding::OverlapBound { overlap_bound } => write!(
                f,
                "overlap bound Pi = s Y r / k = {overlap_bound:.3e} is past \
                 {DEFAULT_OVERLAP_BOUND}: lower the stiffness scale or stiffen the contacts"
            ),
            Finding::OverlapAtPressure { largest_overlap } => write!(
                f,
                "the largest overlap at the highest pressure would be {:.1}% of the radius, \
                 past {:.0}%: lower the stiffness scale",
                100.0 * largest_overlap,
                100.0 * MAX_OVERLAP
            ),
            Finding::CorrectiveVelocity {
                cap_m_per_s,
                needed_m_per_s,
            } => write!(
                f,
                "the corrective-velocity cap {cap_m_per_s:.3e} m/s is below the \
                 {needed_m_per_s:.3e} m/s the largest overlap needs: loaded contacts creep \
                 (raise normalized_max_corrective_velocity)"
            ),
            Finding::SoftContacts {
                frequency_hz,
                needed_hz,
            } => write!(
                f,
                "contacts of {frequency_hz:.0} Hz are too soft for the loading rate (it needs \
                 {needed_hz:.0} Hz): the granules' inertia is not negligible"
            ),
        }
    }
}

/// What the world of `params` cannot resolve for the granules of `request`, at the stiffness
/// scale `stiffness_scale` (`None`: the coupling's automatic one, which gives
/// [`DEFAULT_OVERLAP_BOUND`]). The
/// request is validated first; an empty list is a world the defaults would accept.
pub fn check(
    request: &NumericsRequest,
    params: &IntegrationParameters,
    stiffness_scale: Option<StiffnessScale>,
) -> Result<Vec<Finding>, PowderError> {
    request.validate()?;
    let f = params.contact_softness.natural_frequency as f64;
    positive(
        "integration_parameters.contact_softness.natural_frequency",
        f,
    )?;
    let r = request.radius_m;
    let dt = params.dt as f64;
    let substeps = params.num_solver_iterations.max(1);
    let mut findings = Vec::new();

    let phase = 2.0 * PI * f * dt / substeps as f64;
    if phase > DEFAULT_SPRING_PHASE * (1.0 + ROUNDING) {
        findings.push(Finding::UnresolvedSpring { phase });
    }
    let length_unit = params.length_unit as f64;
    let ratio = length_unit / (2.0 * r);
    if !(1.0 / LENGTH_UNIT_FACTOR..=LENGTH_UNIT_FACTOR).contains(&ratio) {
        findings.push(Finding::LengthUnit {
            length_unit_m: length_unit,
            granule_diameter_m: 2.0 * r,
        });
    }
    let pi = match stiffness_scale {
        None => DEFAULT_OVERLAP_BOUND,
        Some(s) => s.overlap_bound(r, &request.material, f),
    };
    if pi > DEFAULT_OVERLAP_BOUND * (1.0 + ROUNDING) {
        findings.push(Finding::OverlapBound { overlap_bound: pi });
    }
    let overlap = largest_overlap(request.max_pressure_pa, request.material.youngs_modulus, pi);
    if overlap > MAX_OVERLAP * (1.0 + ROUNDING) {
        findings.push(Finding::OverlapAtPressure {
            largest_overlap: overlap,
        });
    }
    let damping = params.contact_softness.damping_ratio as f64;
    let needed = corrective_rate(f, damping, dt, substeps) * overlap * r;
    let cap = params.max_corrective_velocity() as f64;
    if cap < needed {
        findings.push(Finding::CorrectiveVelocity {
            cap_m_per_s: cap,
            needed_m_per_s: needed,
        });
    }
    let needed_hz = contact_frequency_for(request.strain_rate_per_s, pi);
    if f < needed_hz * (1.0 - ROUNDING) {
        findings.push(Finding::SoftContacts {
            frequency_hz: f,
            needed_hz,
        });
    }
    Ok(findings)
}

/// A world tuned for compaction: contact springs of `frequency_hz` with damping ratio 1
/// (twice the frequency against fixed bodies, [`set_contact_frequency`]), the corrective-velocity
/// cap raised to [`NORMALIZED_MAX_CORRECTIVE_VELOCITY`]
/// (1000; Rapier's default lets loaded contacts creep), gravity `gravity_m_per_s2` along -y
/// (simulated: `s g` for a physical `g`), and Rapier's `length_unit` set to `length_unit_m`
/// (use the granule diameter: Rapier's prediction distance, slop and recycling distance scale
/// with it, and at the default 1 m a centimetre granule would carry predictive contacts two
/// radii away). [`Numerics::world`] derives every number
/// from the granules.
pub fn compaction_world(
    dt_s: Real,
    frequency_hz: Real,
    gravity_m_per_s2: Real,
    length_unit_m: Real,
) -> PhysicsWorld {
    let mut w = PhysicsWorld {
        gravity: Vector::new(0.0, -gravity_m_per_s2, 0.0),
        ..PhysicsWorld::default()
    };
    w.integration_parameters.dt = dt_s;
    set_contact_frequency(
        &mut w.integration_parameters,
        frequency_hz as f64,
        CONTACT_DAMPING_RATIO,
    );
    w.integration_parameters.normalized_max_corrective_velocity =
        NORMALIZED_MAX_CORRECTIVE_VELOCITY as Real;
    w.integration_parameters.length_unit = length_unit_m;
    w
}

/// Rapier's contact softness, the one place the crate sets it: springs of natural frequency
/// `hz` with `damping_ratio` for contacts between dynamic bodies, and of `2 hz` against fixed
/// and kinematic ones (walls, dies, punches), whose side of the contact does not move. The
/// springs are world-wide: ordinary bodies' contacts get them too.
pub fn set_contact_frequency(params: &mut IntegrationParameters, hz: f64, damping_ratio: f64) {
    params.contact_softness = SpringCoefficients::new(hz as Real, damping_ratio as Real);
    params.static_contact_softness =
        SpringCoefficients::new(2.0 * hz as Real, damping_ratio as Real);
}
