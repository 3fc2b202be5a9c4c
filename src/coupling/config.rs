//! The coupling's own knobs, their validation, and the automatic stiffness scale.

use serde::{Deserialize, Serialize};

use super::PowderPipeline;
use super::contact_forces::LawForce;
use crate::config::{non_negative, out_of_range, positive};
use crate::error::PowderError;
use crate::numerics::{DEFAULT_OVERLAP_BOUND, MAX_OVERLAP, Numerics};
use crate::rapier::prelude::IntegrationParameters;
use crate::stiffness::StiffnessScale;

/// The default radius mapping's jamming fraction, [`RadiusMapping::Jammed`]'s `phi_jam`: 0.45,
/// below the ball solid fraction a bed of balls keeps under load, so that the bed reaches
/// tablet densities with its granules short of `alpha = 1`. Frictional balls pack no looser
/// than random loose packing, about 0.55 (Onoda and Liniger, Phys. Rev. Lett. 64 (1990)
/// 2727); a die's walls and uneven shrinking take a bed lower (the default press's settles to
/// 0.51 and stays near 0.5). With `alpha_min` 0.5, relative density 0.9 takes `alpha` 0.91
/// at a ball fraction of 0.5 and 0.83 at 0.6 (`D = phi (alpha / alpha_min)^(3 beta)
/// alpha_min`). A `phi_jam` at the bed's own fraction needs `alpha` 1, where granules stop
/// shrinking: with 0.5-0.55 the press's held load fell as the density passed 0.86
/// (`docs/validation.md`). The press uses 0.45 too.
pub const DEFAULT_PHI_JAM: f64 = 0.45;

/// A material registered with [`PowderPipeline::add_material`](super::PowderPipeline::add_material).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct MaterialId(pub usize);

/// How alpha maps to the collider's effective contact radius:
/// `r_eff = r0 (alpha_min / alpha)^beta`. Defaults to `Jammed { phi_jam: 0.45 }`
/// ([`DEFAULT_PHI_JAM`]).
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
            RadiusMapping::Jammed { phi_jam } => Err(out_of_range(
                "coupling.radius_mapping.phi_jam",
                phi_jam,
                "(0, 1)",
            )),
            RadiusMapping::Exponent(b) => non_negative("coupling.radius_mapping.beta", b),
        }
    }
}

/// The coupling's own knobs (the law's are in [`Settings`](crate::Settings)).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CouplingConfig {
    /// The stiffness scale `s`, >= 0: the pressure uses the numerical modulus `s Y`, and a
    /// simulated force `F` stands for the physical force `F / s` (see the coupling's
    /// "Stiffness scale"). 0 derives it at the first update from the registered granules and
    /// the world's contact springs, by the rule of [`crate::numerics`]: `s = Pi k / (Y r)`
    /// with `Pi` 0.05, `k = m/2 (2 pi f)^2`, `r` the granules' mean initial radius, `m` the
    /// mass of a granule of that radius, `Y` their mean modulus, `f` the world's
    /// `contact_softness.natural_frequency`; it is kept while granules come and go
    /// ([`PowderPipeline::resolve_stiffness_scale`]; [`PowderPipeline::stiffness_scale`] reads the
    /// one in use). Defaults to 0: overlaps near
    /// `4 pi p Pi` of the radius at any granule size, where a fixed scale fits one size.
    /// Read from files also as `force_scale`.
    #[serde(alias = "force_scale")]
    pub stiffness_scale: f64,
    /// Alpha to effective contact radius. Defaults to `Jammed { phi_jam: 0.45 }`
    /// ([`DEFAULT_PHI_JAM`]), which reaches tablet densities; balls shrinking by volume
    /// ([`RadiusMapping::Volume`]) jam below a relative density of 0.64.
    pub radius_mapping: RadiusMapping,
    /// Relative radius change, >= 0, below which a collider is not resized (each resize costs
    /// the pair its contact recycling and a broad-phase refit). The return mapping counts a
    /// held-back shrink as relief to come, so the tolerance only delays a resize; keep it well
    /// below the contacts' elastic overlap (`delta / r`), or the delay is as large as the
    /// elastic strain. Defaults to 1e-5.
    pub resize_tolerance: f64,
    /// Which contact force the law reads: the springs' elastic part or the solver's impulse
    /// over the step (spring and dashpot). Defaults to [`LawForce::Spring`] (rate
    /// independent, as the law is).
    pub law_force: LawForce,
    /// Solve the coupled update (return mapping, [`ContactLoad`](super::ContactLoad));
    /// off gives the explicit scheme (the law fed the pressure measured before the shrink),
    /// for comparison. Defaults to true.
    pub return_mapping: bool,
    /// The return mapping's relief stiffness as a fraction `kappa`, in (0, 1], of the relief
    /// a granule's shrink would get if it and its granule neighbours shrank alike within the
    /// step and nothing else moved: `K_i = kappa sum_j k_ij (1 + [j is a granule])`. The bed
    /// closes in behind a shrinking granule within the step, so the relief it gets is less;
    /// `kappa` sets how many steps the bed takes to reach the plastic equilibrium of a punch
    /// position, not that equilibrium. Too small, and granules shrink past their equilibrium
    /// (irreversibly); close to 1, a held punch relaxes less but a moving one needs more
    /// steps. Defaults to 0.5 (docs/coupling.md, "The relief factor", has the measurements);
    /// take 1 for a study of long holds.
    pub relief_factor: f64,
    /// Granule count from which the law runs on rayon's thread pool. Defaults to
    /// `usize::MAX` (always on the calling thread): on two cores rayon's law was slower than
    /// the serial one at 1,000, 10,000 and 50,000 granules (docs/performance.md); set it on a
    /// machine with more cores, where the law's work splits further.
    pub parallel_threshold: usize,
    /// The largest overlap of a granule contact, relative to the granule radius, > 0, that
    /// the run accepts without a warning in its [`StepReport`](super::StepReport). Defaults to
    /// 0.05.
    pub max_overlap_warning: f64,
}

impl Default for CouplingConfig {
    fn default() -> Self {
        CouplingConfig {
            stiffness_scale: 0.0,
            radius_mapping: RadiusMapping::Jammed {
                phi_jam: DEFAULT_PHI_JAM,
            },
            resize_tolerance: 1e-5,
            law_force: LawForce::Spring,
            return_mapping: true,
            relief_factor: 0.5,
            parallel_threshold: usize::MAX,
            max_overlap_warning: MAX_OVERLAP,
        }
    }
}

impl CouplingConfig {
    /// Checks every field; the first one out of range is the error.
    pub fn validate(&self) -> Result<(), PowderError> {
        // 0 is the automatic scale; any other value must be a scale.
        if self.stiffness_scale != 0.0 {
            positive("coupling.stiffness_scale", self.stiffness_scale)?;
        }
        non_negative("coupling.resize_tolerance", self.resize_tolerance)?;
        if !(self.relief_factor > 0.0 && self.relief_factor <= 1.0) {
            return Err(out_of_range(
                "coupling.relief_factor",
                self.relief_factor,
                "(0, 1]",
            ));
        }
        positive("coupling.max_overlap_warning", self.max_overlap_warning)?;
        self.radius_mapping.validate()
    }
}

impl PowderPipeline {
    /// The stiffness scale of this pipeline, derived first if it is automatic
    /// ([`CouplingConfig::stiffness_scale`] 0 at construction) from the registered granules
    /// and the contact frequency of `params` (`contact_softness.natural_frequency`). Every
    /// update does this first; call it after registering the granules to read the scale
    /// before the first step (to scale gravity or an actuator's force). `None`: automatic,
    /// and no granule registered yet.
    ///
    /// The rule is [`StiffnessScale::for_overlap_bound`] for the granule of the registered
    /// granules' mean radius (their radius at registration; for a non-ball the equal-volume
    /// one), mean `alpha_min rho_s` and mean modulus, at [`DEFAULT_OVERLAP_BOUND`]: a
    /// `NumericsRequest` whose `radius_m` is the bed's mean radius derives the same scale.
    /// It is derived once, at the first call with granules, and kept while granules are
    /// added or removed (a scale that moved would change what every contact force stands for
    /// mid-run); a new contact frequency derives it again, as does
    /// [`PowderPipeline::rederive_stiffness_scale`].
    ///
    /// Errors: a contact frequency that is not > 0 while granules are registered.
    pub fn resolve_stiffness_scale(
        &mut self,
        params: &IntegrationParameters,
    ) -> Result<Option<StiffnessScale>, PowderError> {
        if !self.auto_stiffness_scale || self.table.handles.is_empty() {
            return Ok(self.stiffness_scale());
        }
        let f = params.contact_softness.natural_frequency as f64;
        positive(
            "integration_parameters.contact_softness.natural_frequency (the automatic \
             stiffness scale)",
            f,
        )?;
        if self.auto_scale_at_hz == Some(f) {
            return Ok(self.stiffness_scale());
        }
        // The granule of the mean radius (at registration), of the granules' mean
        // `alpha_min rho_s` and modulus: the one a `NumericsRequest` of that radius describes.
        let (mut radius, mut density, mut modulus) = (0.0, 0.0, 0.0);
        for i in 0..self.table.handles.len() {
            let m = &self.materials[self.table.material_of[i] as usize].material;
            radius += self.table.r0[i];
            density += m.alpha_min * m.solid_density;
            modulus += m.youngs_modulus;
        }
        let n = self.table.handles.len() as f64;
        let r = radius / n;
        let mass = density / n * 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
        let scale =
            StiffnessScale::for_overlap_bound(r, mass, modulus / n, f, DEFAULT_OVERLAP_BOUND);
        self.config.stiffness_scale = scale.value();
        self.auto_scale_at_hz = Some(f);
        Ok(Some(scale))
    }

    /// Forgets the automatic stiffness scale: the next update (or
    /// [`PowderPipeline::resolve_stiffness_scale`]) derives it again from the granules registered
    /// then. Nothing with a given scale.
    pub fn rederive_stiffness_scale(&mut self) {
        self.auto_scale_at_hz = None;
    }
}

impl Numerics {
    /// The coupling's default knobs with this stiffness scale pinned (the default's automatic
    /// scale comes out the same for granules of the request's radius, up to the radius's
    /// rounding to Rapier's `Real`). Defined with the coupling, which builds on the numbers.
    pub fn coupling(&self) -> CouplingConfig {
        CouplingConfig {
            stiffness_scale: self.stiffness_scale.value(),
            ..CouplingConfig::default()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::CouplingConfig;

    /// A coupling file may name the stiffness scale `force_scale` too.
    #[test]
    fn the_stiffness_scale_reads_under_both_keys() {
        for key in ["stiffness_scale", "force_scale"] {
            let c: CouplingConfig = ron::from_str(&format!("({key}: 2e-5)")).unwrap();
            assert_eq!(c.stiffness_scale, 2e-5, "{key}");
        }
    }
}
