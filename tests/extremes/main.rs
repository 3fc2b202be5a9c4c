//! Stability at the extremes: every parameter of the law and of the punch press
//! pushed to the ends of its valid range, and just past them.
//!
//! The press tests run a small scene ([`support::small`]: 150 granules in a 3.5 mm bore, a
//! few thousand steps) through [`support::run_checked`], which checks after every step:
//!
//! - no NaN or infinite value in any granule's alpha, target, radius, pressure vector, fed
//!   pressure, contact force or position, nor in any force on a punch or wall;
//! - alpha and its target in `[alpha_min, 1]`; the radius between `r0 alpha_min^beta` and `r0`;
//! - the granule count, every granule's mass and the total mass unchanged;
//! - every granule centre inside the die (within the bore, between the punch faces) until
//!   the ejection;
//!
//! and after the run that every row and every outcome value is finite, that the rows survive
//! a CSV round trip unchanged, and that an overlap beyond the configured bound was reported as
//! a warning. A value past the end of a range is refused by [`Press::new`] before anything is
//! built, with an error naming the field, the value and the allowed range. The law tests drive
//! [`GranuleState`] through pressure paths at the corners of the parameter space.
//!
//! Tests marked `#[ignore]` expose bugs of the press module, each described in its reason.
#![cfg_attr(feature = "f64", allow(clippy::unnecessary_cast))]
#![cfg(feature = "report")]

#[path = "../common/mod.rs"]
mod common;
mod law;
mod loads;
mod material;
mod numerics;
mod support;

use rapier_powder::law::closed_form;
use rapier_powder::press::{Loading, Phase, Press, PressConfig, SizeDistribution};
use rapier_powder::rapier::math::Real;
use rapier_powder::{GranuleState, Hardening, LawParams, Material, PowderError, Settings};
use support::{assert_refused, assert_refused_because, converged, run_checked, run_with, small};

/// A stroke cut at its density target reads that density back from the punches' `f32`
/// positions: to a few parts in 1e7 (0.95 reads 0.9499999).
const F32_D: f64 = 1e-6;

/// The speed of a displacement-driven punch, mm/s.
fn set_speed(c: &mut PressConfig, speed_mm_per_s: f64) {
    c.compression.loading = Loading::Displacement { speed_mm_per_s };
}
