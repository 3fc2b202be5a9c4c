//! The coupled update of one granule (return mapping), in pure `f64` maths.

use crate::law::{GranuleState, LawParams};

/// One granule's contact situation, as the coupled update sees it, and the return mapping
/// that finds the pressure consistent with the law.
///
/// Fed the pressure measured before it shrinks, a granule in a bed overshoots: its shrink
/// relieves its contacts of more load than their elastic give. The coupled update solves
/// instead for the target increment `da` consistent with the force the contacts carry after
/// the shrink:
///
/// | quantity | formula | unit |
/// |---|---|---|
/// | radius after `da` | `r(da) = r0 (alpha_min / alpha')^beta`, `alpha'` the relaxed alpha ([`GranuleState::relaxed_alpha`]) for the target `alpha_target + da` | m |
/// | force after `da` | `F(da) = max(0, F - K (r_c - r(da))) - T`, `r_c` the collider's radius in the step, `T` the bonds' tension | N |
/// | pressure after `da` | `p(da) = F(da) / (4 pi r(da)^2 s Y)` (negative where the bonds pull harder than the contacts push) | - |
/// | consistency | `da = L(p(da))`, `L(p)` the law's target increment for the pressure `p` | - |
///
/// `r(0)` is the law's radius of the granule as it stands, which the collider holds within
/// the coupling's resize tolerance: a shrink the tolerance holds back is relief the contacts
/// are about to get, not load to compact under again (counted as load, a held granule would
/// creep by the tolerance every step). `L` is non-decreasing in `p` and `p(da)` decreasing in
/// `da`, so the root between 0 and the explicit increment `L(p(0))` is unique. It is found by
/// false position (the Illinois variant) started from the linearised root, and the law is
/// then stepped with `p(da)`: the granule's `pressure.max` becomes the hardened yield state
/// (the previous maximum plus `da / c`), not the largest pressure measured. The same root
/// finding applies on the elastic branch (`elastic_dilation`, where `da < 0` and the granule
/// grows back into its contacts).
///
/// [`crate::PowderPipeline::update`] builds one per granule per step; it is public so that a
/// benchmark or a user's own loop can run the same return mapping on granules of its own.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactLoad {
    /// The normal-force sum `F` of the granule's contacts, N.
    pub force: f64,
    /// The relief stiffness `K`: how much force the granule's own shrink `dr` gives up
    /// (`K dr`), N/m.
    pub stiffness: f64,
    /// The collider's radius `r_c`, m (what the contacts felt in the step).
    pub radius: f64,
    /// The granule's radius at registration `r0`, m: the law's radius is
    /// `r0 (alpha_min / alpha)^beta`, which the collider reaches within the resize tolerance.
    pub r0: f64,
    /// The numerical modulus `s Y`, Pa.
    pub modulus: f64,
    /// The radius mapping's exponent `beta` (`r = r0 (alpha_min / alpha)^beta`), -.
    pub beta: f64,
    /// The tensile force `T` of the granule's bonds, N, >= 0 (0 without bonds): it is taken
    /// off the contacts' push, so a granule whose bonds pull reads a negative pressure and
    /// the law's tension branch acts. The shrink's relief does not change it.
    pub tension: f64,
}

impl ContactLoad {
    /// The pressure the contacts and bonds carry with the collider at radius `r` (m):
    /// `(max(0, F - K (r_c - r)) - T) / (4 pi r^2 s Y)`, dimensionless.
    pub fn pressure_at(&self, r: f64) -> f64 {
        let f = (self.force - self.stiffness * (self.radius - r)).max(0.0) - self.tension;
        f / (4.0 * std::f64::consts::PI * r * r * self.modulus)
    }

    /// The pressure consistent with the law: `p(da)` at the root of `L(p(da)) = da` (see
    /// [`ContactLoad`]). `state` is not changed: feed the result to [`GranuleState::step`].
    pub fn consistent_pressure(&self, state: &GranuleState, dt: f64, params: &LawParams) -> f64 {
        self.consistent_pressure_knowing(state, dt, params, None)
    }

    /// [`ContactLoad::consistent_pressure`], given a radius already known for one alpha:
    /// `known = (alpha, r0 (alpha_min / alpha)^beta)` computed by that same expression (the
    /// pipeline keeps it from its last rescale), so that the root finding need not raise a
    /// power again where the relaxed alpha is that one. The result is the same bit for bit.
    pub(crate) fn consistent_pressure_knowing(
        &self,
        state: &GranuleState,
        dt: f64,
        params: &LawParams,
        known: Option<(f64, f64)>,
    ) -> f64 {
        let target = state.alpha_target();
        let alpha_min = params.alpha_min();
        // The radius the collider gets when the target moves by `da`: the law's radius of the
        // relaxed alpha, measured from the registration radius, not from the collider as it
        // stands. A shrink the resize tolerance has held back (or a relaxation under way) is
        // then relief the contacts are about to get, not load to compact again.
        let radius_after = |da: f64| {
            let alpha = state.relaxed_alpha(target + da, dt, params);
            match known {
                Some((a, r)) if a == alpha => r,
                _ => self.r0 * (alpha_min / alpha).powf(self.beta),
            }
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
        // `h` with the pressure it was evaluated at, kept for each end of the bracket.
        let h = |da: f64| {
            let p = self.pressure_at(radius_after(da));
            (increment(p) - da, p)
        };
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
        let (f_guess, p_guess) = h(guess);
        let ((mut a, mut fa, mut pa), (mut b, mut fb, mut pb)) = if f_guess * explicit > 0.0 {
            let (f_explicit, p_explicit) = h(explicit);
            (
                (guess, f_guess, p_guess),
                (explicit, f_explicit, p_explicit),
            )
        } else {
            ((0.0f64, explicit, p0), (guess, f_guess, p_guess))
        };
        if fb * fa > 0.0 {
            // The explicit increment is already consistent (a saturated target).
            return pb;
        }
        // 1e-9 of the increment: far below the resize tolerance and any physical figure.
        let tol = 1e-9 * explicit.abs();
        for _ in 0..60 {
            if fb == 0.0 || (b - a).abs() <= tol {
                break;
            }
            let c = b - fb * (b - a) / (fb - fa);
            let (fc, pc) = h(c);
            if fc * fb < 0.0 {
                (a, fa, pa) = (b, fb, pb);
            } else {
                fa *= 0.5;
            }
            (b, fb, pb) = (c, fc, pc);
        }
        // Against a stiff relief the last iterate can sit just past the root, where the
        // relieved pressure is below the yield state: the law would leave a loaded granule
        // still (`L(p(b)) = 0`, so `fb = -b` exactly). It is then handed the bracket's loaded
        // end, within the tolerance of the root, where the law moves it by about the root.
        let frozen = b != 0.0 && fb == -b;
        if frozen { pa } else { pb }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{Material, Settings};

    /// A granule whose contacts give up their whole load for a tiny shrink (a stiff relief
    /// against a soft law) compacts by the consistent increment instead of sitting still: the
    /// pressure handed to the law is never one at which it does not move while the root
    /// says it should.
    #[test]
    fn a_stiff_relief_never_freezes_a_loaded_granule() {
        let material = Material::default();
        let settings = Settings {
            pressure_avg_time: 0.0,
            ..Settings::default()
        };
        let params = LawParams::new(&material, &settings).unwrap();
        let state = GranuleState::new(&material);
        let (r0, modulus) = (1e-3, 1e4);
        let p0 = 0.02;
        for stiffness in [1e2, 1e4, 1e6, 1e8, 1e10, 1e12] {
            let load = ContactLoad {
                force: p0 * 4.0 * std::f64::consts::PI * r0 * r0 * modulus,
                stiffness,
                radius: r0,
                r0,
                modulus,
                beta: 0.4,
                tension: 0.0,
            };
            let p = load.consistent_pressure(&state, 1e-4, &params);
            let mut stepped = state;
            stepped.step(p, 1e-4, &params).unwrap();
            assert!(
                stepped.alpha_target() > state.alpha_target(),
                "stiffness {stiffness}: p {p} leaves alpha at {}",
                stepped.alpha_target()
            );
        }
    }
}
