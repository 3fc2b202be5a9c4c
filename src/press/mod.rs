//! The punch press: one tablet compacted in a cylindrical die, phase by phase.
//!
//! # The scene
//!
//! The die axis is `y`. A lower punch (kinematic cylinder, nominal top face at `y = 0`) closes
//! the bore from below, the die wall is a ring of overlapping fixed staves (a regular polygon
//! of `wall_segments` sides, thick enough that no granule catches on or leaks between staves)
//! around the bore radius `R`, and an upper punch comes down from above. Every die surface
//! stands the excluded layer `g` ([`DieConfig::excluded_layer_radii`] mean granule radii)
//! outside the nominal die: the staves' faces at `R + g`, the punch faces `g` below and above
//! their nominal heights. A ball's centre stays a radius from a flat surface, so a bed is
//! looser along it than in its bulk, a looser layer a powder of fine particles does not have;
//! the nominal die, over which density and pressures are taken, leaves that layer out, so the
//! held curve moves little with the number of granules across the die (`docs/convergence.md`,
//! "Granule count").
//! Granules (balls, radii from the scene's size distribution) are placed at random without
//! overlap in a tall column and settled under real gravity with the law frozen. With a feed
//! frame ([`DieConfig::feed_frame_mm`]) the wall stands die + frame high while they settle and
//! is cut to the die's height before compression, as a press fills its die from a feed frame
//! and compacts near the die's top: the tablet is then pushed out over the die's height, not
//! the loose column's. [`PressConfig::default()`] is the default scene,
//! `assets/punch_press.ron`.
//!
//! # Phases
//!
//! | phase | what happens | ends when |
//! |---|---|---|
//! | fill | granules placed and settled, law frozen, real gravity, contacts at `fill_contact_frequency_hz`; then the feed frame goes | the rms granule speed is below 1% of `sqrt(g r)`, or `settle_steps` |
//! | compression | stop-and-go: the upper punch (at a speed, or at a strain rate: speed = rate x height) advances by `increment_strain` of the height (or `increment_heckel` along `ln(1 / (1 - D))` where that is more), accelerating over `accel_steps`, decelerates to rest over `decel_steps`, holds, records a converged point (or a dynamic punch follows a pressure ramp); gravity scaled by `s` | a converged point reaches the target pressure or density (the last increment is shortened to end on it: see [`TARGET_PRESSURE_AIM`]) |
//! | dwell | upper punch held | `dwell_steps` |
//! | unloading | upper punch retracts | it has left the compact |
//! | ejection | lower punch starts from rest over `ejection_accel_steps` and pushes the tablet up and out, at `ejection_dt_s` when set, the granules damped by `ejection_damping_per_s` | the tablet's bottom is above the die |
//! | rest (bonded materials) | the tablet rests on the lower punch at the die top, granules damped by `granule_damping_per_s`; its size, out-of-die recovery and intact fraction are read | `rest_steps` |
//! | diametral (bonded materials, `diametral`) | two flat platens close on the tablet across its diameter at `diametral_speed_mm_per_s` each ([`TabletOutcome`]) | the force falls below half its peak, or the platens have closed [`DIAMETRAL_MAX_STRAIN`] of the diameter |
//!
//! # Units and scaling
//!
//! Inputs are in the units their names say (mm, mm/s, MPa). Internally lengths are metres and
//! Rapier's `length_unit` is the mean granule diameter. The simulation runs at the numerical
//! stiffness scale `s = stiffness_scale`: simulated forces are `s` times the physical ones, every
//! force this module reports is physical (`F_sim / s`), and gravity during compaction is
//! scaled by `s` so that the bed's weight keeps its physical proportion to the punch load.
//!
//! # What is measured
//!
//! | quantity | formula |
//! |---|---|
//! | punch pressure | `F_upper / A`, `A = N R^2 tan(pi / N)` (the polygon bore); every force `F` on a punch or stave is read as the law reads a contact, the springs by default ([`PowderPipeline::force_on`](crate::PowderPipeline::force_on)) |
//! | punch pressure, impulse reading | the same from the solver's impulses (spring and dashpot, [`PowderPipeline::impulse_force_on`](crate::PowderPipeline::impulse_force_on)): equal at rest, larger while the punch moves |
//! | compact height | upper punch face - lower punch face, nominal (after unloading: the highest granule top less `g`) |
//! | relative density | `D = sum(m_i / rho_s) / (A h)` |
//! | radial die-wall force | `sum_staves F . e_r` |
//! | radial die-wall pressure | radial force / (perimeter of the bore x compact height) |
//! | wall friction load | `sum_staves F_y` |
//! | residual radial die-wall force | the radial force at the end of unloading |
//! | ejection force | the largest upward wall friction load, `-sum_staves F_y`, while the tablet is pushed out |
//!
//! The stress ratio `sigma_radial / sigma_axial` compares with the 0.3-0.5 measured for MCC.
//!
//! A bonded compact (the default material bonds) keeps its elastic recovery against the wall
//! after unloading: its bonds hold it, and the ejection force is the wall's friction on that
//! residual radial stress. An unbonded compact keeps none (Rapier's friction has no
//! tangential spring, so it relaxes onto the retracting punch), and its ejection force is the
//! wall's friction on the tablet's acceleration over `ejection_accel_steps`, an inertial load
//! that vanishes as the ramp lengthens. `docs/press.md` gives the measurements behind the
//! defaults, `docs/tablet.md` the tablet's.
//!
//! # Files
//!
//! | file | what it holds |
//! |---|---|
//! | `config.rs` | the configuration schema, its defaults, [`PressConfig::from_ron_file`] |
//! | `validate.rs` | [`PressConfig::validate`], one check per section |
//! | `scaling.rs` | the radii, the stiffness scale, the studies' scalings |
//! | `build.rs` | the die, the punches, the placement of the fill, [`Press::new`] |
//! | `phases.rs` | [`Press::run`], one function per phase |
//! | `record.rs` | [`Phase`], [`PressRow`], [`PressOutcome`] |
//! | `measure.rs` | the measurements of a step: heights, density, punch and wall forces, overlaps |
//! | `analysis.rs` | a record read as a curve: [`CompactionCurve::from_rows`](crate::curve::CompactionCurve::from_rows), the moving rows, the work of compaction |
//! | `tablet.rs` | the ejected tablet: rest, out-of-die size, the diametral test, [`TabletOutcome`] |

mod analysis;
mod build;
mod config;
mod measure;
mod phases;
mod record;
mod scaling;
mod tablet;
mod validate;

pub use build::Press;
pub use config::{
    CompressionConfig, DEFAULT_EXCLUDED_LAYER_RADII, DieConfig, FrictionConfig, GranuleConfig,
    Loading, NumericsConfig, PhasesConfig, PressConfig, SizeDistribution,
};
pub use phases::TARGET_PRESSURE_AIM;
pub use record::{Phase, PressOutcome, PressRow};
pub use tablet::{
    DIAMETRAL_ACCEL_S, DIAMETRAL_MAX_STRAIN, DIAMETRAL_MEAN_S, DIAMETRAL_SEATING_MPA, DiametralRow,
    TabletOutcome,
};
