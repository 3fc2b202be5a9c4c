//! The granule compaction law of `fix powder/update`, as pure `f64` maths.
//!
//! This module knows nothing of Rapier: it turns a history of dimensionless granule pressures
//! into a history of relative densities. The coupling ([`crate::coupling`]) computes the
//! pressure from contact forces and applies the density to colliders; everything here can be
//! (and is) checked against closed forms on its own. This page is the law's specification;
//! where it differs from the fix powder/update manual page, the last section says how and why.
//!
//! # State
//!
//! | quantity | meaning | initial |
//! |---|---|---|
//! | `alpha` | relative density (solid fraction) of the granule, in `[alpha_min, 1]` | `alpha_min` |
//! | `alpha_target` | value `alpha` relaxes toward, in `[alpha_min, 1]` | `alpha_min` |
//! | `pressure.average` (`p`) | sliding average of the instantaneous pressure | 0 |
//! | `pressure.max_lower` (`pl`) | pressure at which the granule sits on its elastic branch | 0 |
//! | `pressure.max` (`pm`) | yield state: the largest `p` carried (lowered only by tension) | 0 |
//!
//! The material ([`Material`]) gives `alpha_min`, the compressibility `c0`, the dilatability
//! `d`, the hardening coefficient `h`, the compression exponent `n` (all dimensionless),
//! Young's modulus `Y` (Pa) and the solid density (kg/m^3); the settings ([`Settings`], the
//! command's keywords) give the two times (s) and the four switches.
//!
//! # The pressure
//!
//! The instantaneous pressure of granule `i` is dimensionless:
//!
//! | quantity | formula | unit |
//! |---|---|---|
//! | instantaneous pressure | `p_this = sum_j F_ij / (4 pi r_i^2 Y_i)` | - |
//! | `F_ij` | normal contact force on `i` from body `j` (granule, wall, punch), positive in compression, negative when cohesive | N |
//! | `r_i` | the granule's current radius; for a non-ball shape, the radius of the sphere of equal volume | m |
//!
//! The coupling computes `p_this`; this module takes it as given.
//!
//! # One update with step `dt > 0` and instantaneous pressure `p_this`
//!
//! 1. Average: `w = min(1, dt / pressure_avg_time)` (1 when the time is 0),
//!    `p = w p_this + (1 - w) p_average`; `p` is the new `pressure.average`.
//! 2. Compressibility, with `omega = (alpha_target - alpha_min) / (1 - alpha_min)` in
//!    `[0, 1]` and the power `x^[n]` meaning `x^n` when `non_linear` and `x` otherwise:
//!
//!    | `use_hardening` | `c` |
//!    |---|---|
//!    | `no` | `c0` |
//!    | `base` (`yes`) | `c0 (1 - h omega^[n])` |
//!    | `exponent` | `c0^(1 - (h omega)^[n])` |
//!    | `exponential` | `c0 exp(-1 - (h omega)^[n])` |
//!
//!    then `c = max(c, 0)`.
//! 3. Branches (the alpha increment), with `d` the dilatability:
//!    - loading, `p > pm`: `alpha_target += c (p - pm)`, plus `d c (pm - pl)` first with
//!      `elastic_dilation` (the elastic reload up to `pm`); then `pm = pl = p`;
//!    - `elastic_dilation`, `p <= pm`: `alpha_target += d c (p - pl)` (negative on
//!      unloading, positive on reloading), `pl = p`, for `p < 0` too;
//!    - no `elastic_dilation`, `min(0, pl) <= p <= pm`: nothing but `pl = p` (plastic
//!      compaction is irreversible);
//!    - no `elastic_dilation`, `p < min(0, pl)` (tension): with `drop = min(0, pl) - p`,
//!      `alpha_target -= d c drop`, `pm = max(0, pm - drop)`, `pl = p`.
//! 4. Bounds: clamp `alpha_target` to `[alpha_min, 1]`.
//! 5. Relaxation (slow compression), with `rate = dt / alpha_relaxation_time` (unbounded when
//!    the time is 0): with the target below `alpha` (dilation),
//!    `alpha = max(alpha_target, alpha - rate)`; with the target above it (compression),
//!    `alpha = alpha_target`, or `min(alpha_target, alpha + rate)` with `slow_compression`.
//!
//! The increments of step 3 depend on the pressure path alone, not on how many steps it took
//! (exactly so without hardening). Step 3 is explicit: `c` is evaluated before the increment.
//! For base and exponential hardening (linear) the continuous law `d alpha / dp = c(alpha)`
//! has the closed forms of [`closed_form::base_hardening_alpha`] and
//! [`closed_form::exponential_hardening_alpha`], which the explicit update approaches at
//! first order in the pressure increment per step.
//!
//! An update with a non-finite `p_this` or `dt`, or `dt <= 0`, is an error and leaves the
//! state as it was; so does one whose result would not be finite. For finite input and a
//! validated material every state stays finite and `alpha` stays in `[alpha_min, 1]`.
//!
//! Inside a bed the pressure is not given: a granule's own shrink relieves its contacts
//! within the step. The coupling's [`ContactLoad`](crate::coupling::ContactLoad) solves for
//! the pressure that the contacts carry after the increment and the law together agree on (a
//! return mapping onto the yield state), and the update above is then stepped with it.
//!
//! # Defaults
//!
//! | setting | default | material field | default |
//! |---|---|---|---|
//! | `alpha_relaxation_time` | 0.01 s | `alpha_min` | 0.5 |
//! | `pressure_avg_time` | 0.01 s | `compressibility` | 50 |
//! | `use_hardening` | `no` | `dilatability` | 0.05 |
//! | `slow_compression` | `no` | `hardening` | 0.5 |
//! | `elastic_dilation` | `no` | `compression_exponent` | none |
//! | `non_linear` | `no` | `youngs_modulus`, `solid_density` | 8e9 Pa, 1560 kg/m^3 |
//!
//! The settings' defaults are the manual page's; the material's are a generic,
//! microcrystalline-cellulose-like granule of this crate's own (the page gives none).
//!
//! # Where this law departs from the manual page
//!
//! The fix powder/update manual page has typos and gaps; this table lists every statement
//! of the page that this module reads otherwise, or fills in.
//!
//! | manual page statement | this law | why |
//! |---|---|---|
//! | `p_this = sum f.n / (4 r pi Y)` | `sum F / (4 pi r^2 Y)` | with `r` the pressure would carry a length unit while `c` is dimensionless; `4 pi r^2` is the sphere's surface |
//! | "if the previous maximum pressure exceeds the current particle pressure ... then the particle is compressed" | compress when `p > pm` | the printed condition is reversed: a granule compacts when the load exceeds what it has carried |
//! | `alpha^n += alpha^(n-1) + c (p - pmax)` | `alpha_target += c (p - pm)` | `+=` of the previous value as well would double alpha each step |
//! | `omega(alpha)` | `omega(alpha_target)` | the increment is applied to the target; with `slow_compression` alpha lags and `omega(alpha)` would make the result depend on the relaxation and the step count |
//! | `w = dt / tau`, `p = p_this w + p (1 - w)` | `w = min(1, dt / tau)`, `w = 1` for `tau = 0` | `dt > tau` would give the old value a negative weight |
//! | alpha changes by at most `dt / alpha_relaxation_time` per step | no limit when the time is 0 | the page's rate is a division by zero there; 0 means instant |
//! | tension: `alpha += d c p`, `p_max = p_max - p` | `alpha_target -= d c (min(0, pl) - p)` whenever `p` falls below `min(0, pl)` (`pl` the previous pressure, so every new descent in tension dilates again), `pm = max(0, pm - drop)` | adding `d c p` every step makes dilation grow with the step count; `p_max - p` with `p < 0` would raise `p_max`, while re-compression should restart plastically at a lower pressure |
//! | elastic dilation "below the previously experienced p_max" | the elastic branch `d c (p - pl)` for every `p <= pm`, negative `p` included | one reversible branch; reload at `d c` up to `pm` then plastic, as the page says |
//! | exponential `c exp(-1 - h omega)` | as printed | kept, though it gives `c0 / e` at `omega = 0` |
//! | no `c >= 0` statement; `h` "e.g. 0.5" | `c = max(c, 0)`; `h` in `[0, 1]` for `base` and `exponent`, `[0, inf)` for `exponential` | a granule never decompresses under rising load; `h > 1` would make base `c` negative and exponent `c` leave `[min(c0, 1), max(c0, 1)]` |
//! | `hardening` "only required if use_hardening is not no", `compression_exponent` "only required if non_linear yes" | a missing field the settings need is an error; `compression_exponent` is needed when `non_linear` is on with a hardening model, `dilatability` when `elastic_dilation` is on (omitted otherwise: `d = 0`) | `non_linear` without hardening changes nothing; a model silently run without its coefficient is a calibration error |
//! | pressure vector components "average, max_lower, max_lower" | `average`, `max_lower`, `max` | the third is the all-time maximum |
//! | defaults for `elastic_dilation`, `non_linear`: none | both `no` | off unless asked for |
//! | `elastic_dilation`, `non_linear` listed as "value", not keyword | keywords like the others | the page's example line uses them as keywords |
//! | a keyword given twice: unspecified | an error | a silently ignored value is a calibration error waiting to happen |
//! | no statement on bad input | a non-finite `p_this` or `dt`, or `dt <= 0`, is an error that leaves the state unchanged | a non-finite state would reach the collider's radius |
//! | `r` of a particle | for a non-ball shape, the radius of the sphere of equal volume | the page knows only spheres |
//!
//! How the coupling reads the contact forces departs from the page as well; those
//! departures are tabulated in [`crate::coupling`].

use crate::config::{Hardening, Material, Settings};
use crate::error::PowderError;

/// The pressure vector of a granule (the command's per-particle `pressure`), dimensionless.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PressureVector {
    /// Sliding average `p` of the instantaneous pressure (component 1).
    pub average: f64,
    /// Pressure `pl` at which the granule sits on its elastic branch (component 2).
    pub max_lower: f64,
    /// All-time maximum `pm` of `average`, the yield state (component 3).
    pub max: f64,
}

/// A material and settings checked once and flattened for the per-granule update.
///
/// [`GranuleState::update`] builds one on every call (it validates); loops over many
/// granules build it once and call [`GranuleState::step`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LawParams {
    alpha_min: f64,
    inv_span: f64,
    c0: f64,
    d: f64,
    h: f64,
    n: f64,
    hardening: Hardening,
    non_linear: bool,
    elastic_dilation: bool,
    slow_compression: bool,
    pressure_avg_time: f64,
    alpha_relaxation_time: f64,
}

impl LawParams {
    /// Validates `material` with `settings` and flattens them.
    pub fn new(material: &Material, settings: &Settings) -> Result<LawParams, PowderError> {
        settings.validate()?;
        material.validate(settings)?;
        Ok(LawParams {
            alpha_min: material.alpha_min,
            inv_span: 1.0 / (1.0 - material.alpha_min),
            c0: material.compressibility,
            d: material.dilatability_or_zero(),
            h: material.hardening.unwrap_or(0.0),
            n: material.compression_exponent.unwrap_or(1.0),
            hardening: settings.use_hardening,
            non_linear: settings.non_linear,
            elastic_dilation: settings.elastic_dilation,
            slow_compression: settings.slow_compression,
            pressure_avg_time: settings.pressure_avg_time,
            alpha_relaxation_time: settings.alpha_relaxation_time,
        })
    }

    /// The uncompressed relative density `alpha_min`.
    pub fn alpha_min(&self) -> f64 {
        self.alpha_min
    }

    /// The dilatability `d` (0 when the material has none).
    pub fn dilatability(&self) -> f64 {
        self.d
    }

    /// Whether the elastic branch is on.
    pub fn elastic_dilation(&self) -> bool {
        self.elastic_dilation
    }

    /// The compaction measure `omega = (alpha - alpha_min) / (1 - alpha_min)`, clamped to [0, 1].
    pub fn omega(&self, alpha: f64) -> f64 {
        ((alpha - self.alpha_min) * self.inv_span).clamp(0.0, 1.0)
    }

    /// The compressibility at a target density: `compressibility(omega(alpha_target))`, without
    /// computing `omega` when no hardening model uses it.
    pub fn compressibility_at(&self, alpha_target: f64) -> f64 {
        match self.hardening {
            // `compressibility` of any omega: c0, clamped at 0 the same way.
            Hardening::No => self.c0.max(0.0),
            _ => self.compressibility(self.omega(alpha_target)),
        }
    }

    /// The hardened compressibility `c(omega) >= 0` (step 2 of the update).
    pub fn compressibility(&self, omega: f64) -> f64 {
        let power = |x: f64| if self.non_linear { x.powf(self.n) } else { x };
        let c = match self.hardening {
            Hardening::No => self.c0,
            Hardening::Base => self.c0 * (1.0 - self.h * power(omega)),
            Hardening::Exponent => self.c0.powf(1.0 - power(self.h * omega)),
            Hardening::Exponential => self.c0 * (-1.0 - power(self.h * omega)).exp(),
        };
        // `max` also maps a NaN (impossible for validated input) to 0.
        c.max(0.0)
    }
}

/// `a * b`, with 0 when either factor is 0 (so an infinite pressure difference times a zero
/// compressibility is no change, not NaN).
fn times(a: f64, b: f64) -> f64 {
    if a == 0.0 || b == 0.0 { 0.0 } else { a * b }
}

/// The compaction state of one granule.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GranuleState {
    alpha: f64,
    alpha_target: f64,
    pressure: PressureVector,
}

impl GranuleState {
    /// An uncompressed granule: `alpha = alpha_target = alpha_min`, all pressures 0.
    pub fn new(material: &Material) -> GranuleState {
        GranuleState {
            alpha: material.alpha_min,
            alpha_target: material.alpha_min,
            pressure: PressureVector::default(),
        }
    }

    /// The relative density `alpha` of the granule.
    pub fn alpha(&self) -> f64 {
        self.alpha
    }

    /// The value `alpha` relaxes toward.
    pub fn alpha_target(&self) -> f64 {
        self.alpha_target
    }

    /// The pressure vector (average, max_lower, max).
    pub fn pressure(&self) -> PressureVector {
        self.pressure
    }

    /// One update of the law with instantaneous pressure `p_this` over a step `dt` (s).
    ///
    /// Validates `material` and `settings` first (an out-of-range field is the error); loops
    /// over many granules should validate once with [`LawParams::new`] and call
    /// [`GranuleState::step`]. On any error the state is unchanged.
    ///
    /// ```
    /// use rapier_powder::{GranuleState, Material, Settings};
    /// let material = Material { hardening: None, ..Material::default() };
    /// let settings = Settings::default(); // no hardening, instant compression
    /// let mut g = GranuleState::new(&material);
    /// g.update(0.004, 1e-4, &material, &Settings { pressure_avg_time: 0.0, ..settings })?;
    /// // alpha = alpha_min + c0 (p - 0) = 0.5 + 50 * 0.004 = 0.7
    /// assert!((g.alpha() - 0.7).abs() < 1e-12);
    /// # Ok::<(), rapier_powder::PowderError>(())
    /// ```
    pub fn update(
        &mut self,
        p_this: f64,
        dt: f64,
        material: &Material,
        settings: &Settings,
    ) -> Result<(), PowderError> {
        let params = LawParams::new(material, settings)?;
        self.step(p_this, dt, &params)
    }

    /// [`GranuleState::update`] with a material already validated into `params`.
    pub fn step(&mut self, p_this: f64, dt: f64, params: &LawParams) -> Result<(), PowderError> {
        if !p_this.is_finite() {
            return Err(PowderError::NonFinite {
                quantity: "p_this",
                value: p_this,
            });
        }
        if !dt.is_finite() {
            return Err(PowderError::NonFinite {
                quantity: "dt",
                value: dt,
            });
        }
        if dt <= 0.0 {
            return Err(PowderError::OutOfRange {
                field: "dt".into(),
                value: dt,
                allowed: "(0, inf) s".into(),
            });
        }

        // Only step 1 can fail (a finite pressure averaged into an overflow); it fails before
        // anything is written, so an error leaves the state as it was.
        self.average_pressure(p_this, dt, params)?;
        self.apply_branches(params);
        self.relax(dt, params);
        // Given a finite average every result is finite: `max_lower` is the average, `max` is
        // the average, unchanged, or `max(0, pm - drop)` with `pm` in `[0, MAX]` and `drop` in
        // `(0, MAX]`; so the finiteness check is step 1's alone.
        debug_assert!(
            self.pressure.max_lower.is_finite() && self.pressure.max.is_finite(),
            "{:?}",
            self.pressure
        );
        Ok(())
    }

    /// Step 1: the sliding average. Without averaging (`pressure_avg_time` 0, or a step at
    /// least as long) it is the finite input itself and needs no check.
    fn average_pressure(
        &mut self,
        p_this: f64,
        dt: f64,
        params: &LawParams,
    ) -> Result<(), PowderError> {
        let tau = params.pressure_avg_time;
        if tau == 0.0 || dt >= tau {
            self.pressure.average = p_this;
            return Ok(());
        }
        let w = dt / tau;
        let average = w * p_this + (1.0 - w) * self.pressure.average;
        if !average.is_finite() {
            return Err(PowderError::NonFinite {
                quantity: "pressure.average",
                value: average,
            });
        }
        self.pressure.average = average;
        Ok(())
    }

    /// Steps 2 to 4: compressibility, the branches and the clamp of the target.
    ///
    /// The compressibility (a hardening model's `omega`, `powf` or `exp`) is evaluated only on
    /// a branch that moves the target, and the dilatability's product only where it is not
    /// zero anyway: without elastic dilation, holding and unloading in compression cost a
    /// comparison, and an unchanged target (already in range) is not clamped again.
    fn apply_branches(&mut self, params: &LawParams) {
        let p = self.pressure.average;
        let pl = self.pressure.max_lower;
        let pm = self.pressure.max;
        let target = self.alpha_target;
        let c = || params.compressibility_at(target);
        // `times(times(d, c), dp)`, skipping `c` when the product is 0 for either other factor.
        let elastic = |c: f64, dp: f64| {
            if params.d == 0.0 || dp == 0.0 {
                0.0
            } else {
                times(times(params.d, c), dp)
            }
        };

        if p > pm {
            let c = c();
            let mut increment = times(c, p - pm);
            if params.elastic_dilation {
                increment += elastic(c, pm - pl);
            }
            self.set_target(target + increment, params);
            self.pressure.max = p;
        } else if params.elastic_dilation {
            if params.d != 0.0 && p != pl {
                self.set_target(target + elastic(c(), p - pl), params);
            }
        } else {
            let floor = pl.min(0.0);
            if p < floor {
                let drop = floor - p;
                if params.d != 0.0 {
                    self.set_target(target - elastic(c(), drop), params);
                }
                self.pressure.max = (pm - drop).max(0.0);
            }
        }
        self.pressure.max_lower = p;
    }

    /// The `alpha` that step 5 (relaxation) would give this granule over a step `dt` if its
    /// target were `target`; the state is not changed. The coupled update uses it to know the
    /// radius a trial target increment would give the collider.
    pub fn relaxed_alpha(&self, target: f64, dt: f64, params: &LawParams) -> f64 {
        let mut trial = *self;
        trial.alpha_target = target.clamp(params.alpha_min, 1.0);
        trial.relax(dt, params);
        trial.alpha
    }

    /// Step 4: a moved target, clamped to `[alpha_min, 1]`. Increments are finite or +-inf
    /// (never NaN), so the clamp always lands in range.
    fn set_target(&mut self, target: f64, params: &LawParams) {
        self.alpha_target = target.clamp(params.alpha_min, 1.0);
    }

    /// Step 5: relaxation of alpha toward its target. The rate `dt / alpha_relaxation_time`
    /// is computed only when a finite rate limits the move (instant relaxation, and
    /// compression without `slow_compression`, set alpha to the target).
    fn relax(&mut self, dt: f64, params: &LawParams) {
        let tau = params.alpha_relaxation_time;
        let target = self.alpha_target;
        if target < self.alpha {
            self.alpha = if tau == 0.0 {
                target
            } else {
                target.max(self.alpha - dt / tau)
            };
        } else if target > self.alpha {
            self.alpha = if params.slow_compression && tau != 0.0 {
                target.min(self.alpha + dt / tau)
            } else {
                target
            };
        }
    }
}

/// Exact solutions of the continuous law `d alpha / dp = c(alpha)` on monotonic loading from
/// an uncompressed state (pressure measured from 0), for tests and accuracy studies.
pub mod closed_form {
    /// No hardening: `alpha = min(1, alpha_min + c0 p)` for `p >= 0`.
    pub fn no_hardening_alpha(p: f64, alpha_min: f64, c0: f64) -> f64 {
        (alpha_min + c0 * p.max(0.0)).min(1.0)
    }

    /// Base hardening, linear: `omega(p) = (1 - exp(-h c0 p / (1 - alpha_min))) / h`, so
    /// `alpha = alpha_min + (1 - alpha_min) min(1, omega)` (`omega = c0 p / (1 - alpha_min)`
    /// in the limit `h -> 0`).
    ///
    /// Derivation: `d omega / dp = c0 (1 - h omega) / (1 - alpha_min)` with `omega(0) = 0`.
    pub fn base_hardening_alpha(p: f64, alpha_min: f64, c0: f64, h: f64) -> f64 {
        let span = 1.0 - alpha_min;
        let x = c0 * p.max(0.0) / span;
        let omega = if h == 0.0 { x } else { -(-h * x).exp_m1() / h };
        alpha_min + span * omega.min(1.0)
    }

    /// Exponential hardening, linear (`c = c0 exp(-1 - h omega)`, the model of the default
    /// punch-press scene `assets/punch_press.ron`):
    /// `omega(p) = ln(1 + h c0 p / (e (1 - alpha_min))) / h`, so
    /// `alpha = alpha_min + (1 - alpha_min) min(1, omega)` (`omega = c0 p / (e (1 - alpha_min))`
    /// in the limit `h -> 0`). A granule densifies with the logarithm of its pressure (the
    /// Walker form) and becomes fully dense at the finite `p = (e^h - 1) e (1 - alpha_min) /
    /// (h c0)`.
    ///
    /// Derivation: `d omega / dp = c0 exp(-1 - h omega) / (1 - alpha_min)` with `omega(0) = 0`
    /// separates into `exp(h omega) d omega = c0 / (e (1 - alpha_min)) dp`.
    pub fn exponential_hardening_alpha(p: f64, alpha_min: f64, c0: f64, h: f64) -> f64 {
        let span = 1.0 - alpha_min;
        let x = c0 * p.max(0.0) / (std::f64::consts::E * span);
        let omega = if h == 0.0 { x } else { (h * x).ln_1p() / h };
        alpha_min + span * omega.min(1.0)
    }
}
