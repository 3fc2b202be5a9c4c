//! # rapier-powder
//!
//! Plastic powder compaction for [Rapier](https://rapier.rs) rigid-body worlds: the DEM
//! command `fix powder/update` (tabletting, uniaxial die compaction) re-implemented as a
//! plugin that runs after each Rapier step.
//!
//! Each granule carries a relative density `alpha` in `[alpha_min, 1]`. Contact forces give it
//! a dimensionless pressure; the compaction law raises `alpha` when the pressure exceeds what
//! the granule has carried before, and the granule's collider shrinks to match while its mass
//! stays exactly the same.
//!
//! # Layers
//!
//! | module | what it holds |
//! |---|---|
//! | [`law`] | the per-granule compaction law and its specification, in pure `f64` maths, no Rapier types |
//! | [`config`] | [`Material`] and [`Settings`], RON loading, the command-line parser, validation |
//! | [`error`] | [`PowderError`], the one structured error type |
//! | [`coupling`] | [`PowderPipeline`], the plugin: gather, coupled law, rescale |
//! | [`coupling::contact_forces`] | the gather: contact manifolds in, per-granule normal-force sums out |
//! | [`coupling::bonds`] | bonds that form under pressure, as Rapier impulse joints: their rule, route and limits |
//! | [`numerics`] | [`NumericsRequest`] to [`Numerics`]: time step, contact springs, stiffness scale, length unit from the granules; [`numerics::check`] of a world |
//! | [`stiffness`] | [`StiffnessScale`]: what a simulated force stands for, and its conversions (forces, gravity, modulus) |
//! | [`scene`] | ready-made test scenes (a square die bed) and a world tuned for compaction |
//! | [`curve`] | [`curve::CompactionCurve`]: held points, density at a pressure, pressure at a density, Heckel and Kawakita fits |
//! | [`press`] | the cylindrical punch press: scene, phases, measurements |
//! | `calibrate` (feature `report`) | a measured curve read and checked, one evaluation of a parameter set on a calibration scene, the residual |
//! | `report` (feature `report`) | CSV, PNG and VTK output (the fits are re-exported from [`curve::fits`]) |
//!
//! # Features
//!
//! `report` (default): the `report` module. `f32` (default) or `f64`: Rapier's precision
//! (rapier3d or rapier3d-f64, re-exported as [`rapier`]; `f64` wins when both are on).
//! `parallel`: Rapier's own threads. The law is `f64` whatever the build.
//!
//! # Units
//!
//! SI throughout: metres, seconds, kilograms, pascals. The pressure the law sees is
//! dimensionless (force over `4 pi r^2 Y`); compressibility, dilatability and hardening are
//! dimensionless too.
//!
//! # Quick start: one granule along a pressure path
//!
//! ```
//! use rapier_powder::{GranuleState, Material, Settings};
//! let settings = Settings::from_fix_command("fix powder all powder/update use_hardening yes")?;
//! let material = Material::default();
//! let mut granule = GranuleState::new(&material);
//! for step in 1..=100 {
//!     let p = 1e-4 * step as f64; // a rising dimensionless pressure
//!     granule.update(p, 1e-3, &material, &settings)?;
//! }
//! assert!(granule.alpha() > material.alpha_min && granule.alpha() <= 1.0);
//! # Ok::<(), rapier_powder::PowderError>(())
//! ```
#![warn(missing_docs)]
// With `f64`, Rapier's `Real` is `f64` and the casts to it are no-ops.
#![cfg_attr(feature = "f64", allow(clippy::unnecessary_cast))]

#[cfg(feature = "report")]
pub mod calibrate;
pub mod config;
pub mod coupling;
pub mod curve;
pub mod error;
pub mod law;
pub mod numerics;
pub mod press;
#[cfg(feature = "report")]
pub mod report;
mod rng;
pub mod scene;
pub mod stiffness;

pub use config::{Hardening, Material, Settings};
pub use coupling::LawForce;
pub use coupling::{
    BOND_JOINT_TAG, BondBreak, BondCounts, BondInfo, CouplingConfig, GranuleInfo, MaterialId,
    PowderPipeline, RadiusMapping, RapierSets, StepReport, Totals, UpdateTimings,
};
pub use error::{FixCommandError, PowderError};
pub use law::{GranuleState, LawParams, PressureVector};
pub use numerics::{Numerics, NumericsRequest};
pub use stiffness::StiffnessScale;

#[cfg(not(any(feature = "f32", feature = "f64")))]
compile_error!("rapier-powder needs Rapier's precision: the `f32` feature (default) or `f64`");

/// The Rapier this crate is built against (rapier3d 0.36, or rapier3d-f64 0.36 with the `f64`
/// feature), re-exported so users and the crate share one copy; `rapier::na` is its nalgebra
/// and `rapier::math::Real` its scalar.
#[cfg(not(feature = "f64"))]
pub use rapier3d as rapier;
/// The Rapier this crate is built against (rapier3d 0.36, or rapier3d-f64 0.36 with the `f64`
/// feature), re-exported so users and the crate share one copy; `rapier::na` is its nalgebra
/// and `rapier::math::Real` its scalar.
#[cfg(feature = "f64")]
pub use rapier3d_f64 as rapier;

/// The names most programs need.
pub mod prelude {
    pub use crate::config::{Hardening, Material, Settings};
    pub use crate::coupling::LawForce;
    pub use crate::coupling::{
        CouplingConfig, MaterialId, PowderPipeline, RadiusMapping, RapierSets,
    };
    pub use crate::error::PowderError;
    pub use crate::law::{GranuleState, LawParams, PressureVector};
    pub use crate::numerics::{Numerics, NumericsRequest};
}

/// The README's examples, compiled and run by `cargo test --doc`.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
pub struct ReadmeDoctests;
