//! The stiffness scale `s`: what a simulated force stands for.
//!
//! Rapier's contacts are springs of stiffness `m_eff (2 pi f)^2`, set by the granules' mass
//! and a global frequency, far softer than the granules' material. The plugin keeps the
//! overlaps small by computing each granule's pressure with the numerical modulus `s Y`
//! instead of `Y`: every simulated force `F` then stands for the physical force `F / s`, and
//! anything the user applies (an actuator's force, a body's weight) goes in as `s` times its
//! physical value. [`StiffnessScale`] holds `s` with those conversions; the rule that derives
//! it from an overlap bound is [`StiffnessScale::for_granule`] (`docs/coupling.md`, "Stiffness
//! scale").

use std::f64::consts::PI;
use std::fmt;

use serde::{Deserialize, Serialize};

use crate::config::Material;
use crate::error::PowderError;

/// The mass of a granule of radius `radius_m` of `material`, kg: `alpha_min rho_s 4/3 pi r^3`.
pub fn granule_mass(radius_m: f64, material: &Material) -> f64 {
    material.alpha_min * material.solid_density * 4.0 / 3.0 * PI * radius_m.powi(3)
}

/// The stiffness scale `s` > 0: a simulated force `F` stands for the physical force `F / s`,
/// and the pressure uses the numerical modulus `s Y`. Written to files as the number `s`, and
/// read back through [`StiffnessScale::new`].
#[derive(Debug, Clone, Copy, PartialEq, PartialOrd, Serialize, Deserialize)]
#[serde(into = "f64", try_from = "f64")]
pub struct StiffnessScale(f64);

impl StiffnessScale {
    /// The scale `value`. Errors: a value that is not finite and > 0.
    pub fn new(value: f64) -> Result<StiffnessScale, PowderError> {
        if value.is_finite() && value > 0.0 {
            Ok(StiffnessScale(value))
        } else {
            Err(PowderError::OutOfRange {
                field: "stiffness scale".into(),
                value,
                allowed: "(0, inf): a simulated force F stands for the physical F / s".into(),
            })
        }
    }

    /// The scale `value` as it is, for the crate's own configurations before their
    /// validation (which refuses a scale that is not > 0).
    pub(crate) fn unchecked(value: f64) -> StiffnessScale {
        StiffnessScale(value)
    }

    /// The scale that gives the overlap bound `overlap_bound` (`Pi = s Y r / k`, the overlap
    /// in radii of a contact carrying `Y r^2`) to granules of radius `radius_m` and mass
    /// `mass_kg` of modulus `youngs_modulus_pa` on contact springs of `frequency_hz`:
    /// `s = Pi k / (Y r)`, `k = m/2 (2 pi f)^2` (Rapier's spring between two such granules).
    /// The inputs are the caller's, validated where they come from; a non-positive one gives
    /// a scale that is not > 0, which the plugin's validation refuses.
    pub fn for_overlap_bound(
        radius_m: f64,
        mass_kg: f64,
        youngs_modulus_pa: f64,
        frequency_hz: f64,
        overlap_bound: f64,
    ) -> StiffnessScale {
        let k = 0.5 * mass_kg * (2.0 * PI * frequency_hz).powi(2);
        StiffnessScale(overlap_bound * k / (youngs_modulus_pa * radius_m))
    }

    /// [`for_overlap_bound`](Self::for_overlap_bound) for a granule of radius `radius_m` of
    /// `material` (its mass from [`granule_mass`]): the rule of the press's and the
    /// coupling's automatic scale.
    pub fn for_granule(
        radius_m: f64,
        material: &Material,
        frequency_hz: f64,
        overlap_bound: f64,
    ) -> StiffnessScale {
        StiffnessScale::for_overlap_bound(
            radius_m,
            granule_mass(radius_m, material),
            material.youngs_modulus,
            frequency_hz,
            overlap_bound,
        )
    }

    /// `s`.
    pub fn value(self) -> f64 {
        self.0
    }

    /// The overlap bound `Pi = s Y r / k` this scale gives granules of radius `radius_m` of
    /// `material` on contact springs of `frequency_hz`.
    pub fn overlap_bound(self, radius_m: f64, material: &Material, frequency_hz: f64) -> f64 {
        self.0 / StiffnessScale::for_granule(radius_m, material, frequency_hz, 1.0).0
    }

    /// A physical force, N (an actuator's, a load), as the simulated force to apply: `s F`.
    pub fn simulated_force(self, force_n: f64) -> f64 {
        self.0 * force_n
    }

    /// A simulated force (a contact's, a joint's) as the physical force it stands for, N:
    /// `F / s`.
    pub fn physical_force(self, simulated: f64) -> f64 {
        simulated / self.0
    }

    /// The gravity to give the world for a physical `gravity_m_per_s2`: `s g`, so that weights
    /// keep their physical proportion to the contact forces.
    pub fn simulated_gravity(self, gravity_m_per_s2: f64) -> f64 {
        self.0 * gravity_m_per_s2
    }

    /// The numerical modulus the pressure uses for a material of modulus `youngs_modulus_pa`:
    /// `s Y`, Pa.
    pub fn numerical_modulus(self, youngs_modulus_pa: f64) -> f64 {
        self.0 * youngs_modulus_pa
    }
}

impl From<StiffnessScale> for f64 {
    fn from(s: StiffnessScale) -> f64 {
        s.0
    }
}

impl TryFrom<f64> for StiffnessScale {
    type Error = PowderError;

    fn try_from(value: f64) -> Result<StiffnessScale, PowderError> {
        StiffnessScale::new(value)
    }
}

impl fmt::Display for StiffnessScale {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:.4e}", self.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_conversions_invert_one_another() {
        let s = StiffnessScale::new(3.7e-5).unwrap();
        assert_eq!(s.physical_force(s.simulated_force(144.0)), 144.0);
        assert_eq!(s.simulated_gravity(9.81), 3.7e-5 * 9.81);
        assert_eq!(s.numerical_modulus(8e9), 3.7e-5 * 8e9);
    }

    #[test]
    fn the_overlap_bound_is_the_one_the_scale_was_derived_for() {
        let m = Material::default();
        let s = StiffnessScale::for_granule(0.3e-3, &m, 32_000.0, 0.05);
        approx::assert_relative_eq!(
            s.overlap_bound(0.3e-3, &m, 32_000.0),
            0.05,
            max_relative = 1e-12
        );
    }

    #[test]
    fn a_scale_not_finite_and_positive_is_refused() {
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let e = StiffnessScale::new(bad).unwrap_err();
            assert!(e.to_string().contains("stiffness scale"), "{e}");
        }
    }
}
