//! The roller example (`examples/roller/`), run end to end on its small tray (`--quick`,
//! 448 granules, a quarter of them cubes): a towed steel roller under a 30 N/mm line load
//! rolls along the middle of a settled layer of MCC-like granules and is lifted off.
//!
//! One run is shared by the tests (it takes most of the file's time); each test checks one
//! invariant on it:
//! - the layer under the track densifies and the layer beside it does not;
//! - mass and granule count are conserved;
//! - the ordinary rigid bodies (two boxes on the rim, a steel ball) are untouched by the law;
//! - no NaN in the scene's state or in any output file;
//! - the example writes its files (and VTK on request) and leaves no scratch folder;
//! - bad arguments are errors naming the argument, and write nothing.
// With `f64`, Rapier's `Real` is `f64` and the casts to it are no-ops.
#![cfg_attr(feature = "f64", allow(clippy::unnecessary_cast))]

#[allow(dead_code)]
#[path = "../examples/roller/app.rs"]
mod app;
#[allow(dead_code)]
#[path = "../examples/roller/measure.rs"]
mod measure;
#[path = "../examples/roller/scene.rs"]
mod scene;

use std::path::PathBuf;
use std::sync::{Mutex, OnceLock};

use clap::Parser;
use rapier_powder::rapier::math::Real;

fn out_dir(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(name)
}

/// The shared run: `roller --quick --quiet --vtk-every 1000`.
fn outcome() -> &'static Mutex<app::Outcome> {
    static RUN: OnceLock<Mutex<app::Outcome>> = OnceLock::new();
    RUN.get_or_init(|| {
        let out = out_dir("roller_quick");
        let args = app::Args::try_parse_from([
            "roller",
            "--quick",
            "--quiet",
            "--vtk-every",
            "1000",
            "--out",
            out.to_str().expect("a UTF-8 path"),
        ])
        .expect("valid arguments");
        Mutex::new(app::run(&args).expect("the quick run succeeds"))
    })
}

#[test]
fn the_layer_densifies_under_the_track_and_not_beside_it() {
    let o = outcome().lock().unwrap();
    let (u, b) = (&o.summary.under, &o.summary.beside);
    // Measured on this scene: mean alpha under the track 0.500 -> 0.536 in f64 (0.551 in
    // f32, where cubes sunk into the roller compact at once), beside 0.500 -> 0.501 (0.503):
    // granules the roller pushed aside, loaded on their way.
    let rise_under = u.after.mean_alpha - u.settled.mean_alpha;
    let rise_beside = b.after.mean_alpha - b.settled.mean_alpha;
    assert!(
        rise_under > 0.03,
        "under the track: alpha rose by {rise_under:.4}"
    );
    assert!(
        rise_beside.abs() < 0.025,
        "beside the track: alpha moved by {rise_beside:.4}"
    );
    assert!(rise_under > 4.0 * rise_beside.abs());
    // The relative density the radius mapping implies: 0.225 -> 0.263 under in f64 (0.283 in
    // f32), 0.226 (0.228) beside.
    let d_under = u.after.relative_density - u.settled.relative_density;
    let d_beside = b.after.relative_density - b.settled.relative_density;
    assert!(
        d_under > 0.03,
        "under the track: relative density rose by {d_under:.4}"
    );
    assert!(
        d_beside.abs() < 0.04,
        "beside the track: relative density moved by {d_beside:.4}"
    );
    // The roller carried its load: the layer's mean reaction over the drive within 35% of
    // the 30 N/mm line load (measured 33.4 N/mm in f64, 36.0 in f32, from the solver's
    // impulses: the bow wave it pushes adds to the load).
    let q = o.summary.scene.line_load_n_per_mm;
    let carried = o.summary.roller_mean_reaction_n_per_mm;
    assert!(
        (carried - q).abs() < 0.35 * q,
        "carried {carried:.1} N/mm of {q}"
    );
    // It travelled the track: from its start to within 15% of the track's length of its end
    // (the towed roller lags its carriage by the pull that tows it; measured 2.01 of 2.10 mm).
    let (a, z) = o.summary.scene.track_mm();
    let (from, to) = o.summary.roller_travel_mm;
    assert!(
        (from - a).abs() < 0.1,
        "start {from:.2} mm, track from {a:.2}"
    );
    assert!(
        to > z - 0.15 * (z - a) && to <= z + 0.1,
        "end {to:.2} mm, track to {z:.2}"
    );
}

#[test]
fn mass_and_granule_count_are_conserved() {
    let o = outcome().lock().unwrap();
    let s = &o.summary;
    assert_eq!(s.granules.0, s.granules.1);
    assert_eq!(s.granules.1, o.roller.powder.len());
    assert!(s.granules.0 > 300, "{} granules", s.granules.0);
    assert_eq!(o.roller.powder.dropped_total(), 0);
    // The same masses summed in the same order: bit for bit.
    assert_eq!(s.mass_kg.0.to_bits(), s.mass_kg.1.to_bits());
    // Each granule's collider still carries the mass it was registered with.
    for g in o.roller.powder.granules() {
        let co = &o.roller.world.colliders[g.collider];
        assert_eq!(co.mass(), g.mass as Real, "granule {:?}", g.collider);
    }
    // Every granule is counted in the maps once, before and after.
    let count = |m: &[measure::Cell]| m.iter().map(|c| c.granules).sum::<usize>();
    assert_eq!(count(&o.settled), s.granules.0);
    assert_eq!(count(&o.after), s.granules.0);
}

#[test]
fn ordinary_bodies_are_untouched_by_the_law() {
    let o = outcome().lock().unwrap();
    let r = &o.roller;
    let granule_r = 1e-3 * r.scene.granule_radius_mm;
    assert_eq!(r.ordinary.len(), 3);
    for body in &r.ordinary {
        assert!(
            r.powder.index_of(body.collider).is_none(),
            "{} is a granule",
            body.name
        );
        assert!(r.ordinary_unchanged(body), "{} changed", body.name);
        let co = &r.world.colliders[body.collider];
        // The shapes as the scene built them, bit for bit.
        match body.name {
            "steel_ball" => {
                let ball = co.shape().as_ball().expect("a ball");
                assert_eq!(ball.radius, (scene::BALL_RADII * granule_r) as Real);
            }
            _ => {
                let cube = co.shape().as_cuboid().expect("a cuboid");
                let h = scene::BOX_HALF_M as Real;
                assert_eq!(cube.half_extents.to_array(), [h, h, h]);
            }
        }
        let p = r.world.bodies[body.body].translation();
        assert!(p.to_array().iter().all(|v| v.is_finite()));
    }
    assert!(o.summary.ordinary.iter().all(|b| b.unchanged));
}

#[test]
fn no_nan_anywhere() {
    let o = outcome().lock().unwrap();
    let r = &o.roller;
    for g in r.powder.granules() {
        assert!(g.alpha.is_finite() && g.radius.is_finite() && g.p_this.is_finite());
        let body = &r.world.bodies[r.world.colliders[g.collider].parent().expect("a body")];
        let values = [body.translation().to_array(), body.linvel().to_array()];
        assert!(
            values.iter().flatten().all(|v| v.is_finite()),
            "{:?}",
            g.collider
        );
    }
    for file in ["density_map.csv", "profile.csv"] {
        let text = std::fs::read_to_string(out_dir("roller_quick").join(file)).unwrap();
        for line in text.lines().skip(1) {
            for field in line.split(',') {
                let v: f64 = field.parse().unwrap_or_else(|_| panic!("{file}: {field}"));
                assert!(v.is_finite(), "{file}: {line}");
            }
        }
    }
    let s = &o.summary;
    for v in [
        s.max_overlap,
        s.mean_alpha,
        s.roller_sink_mm,
        s.roller_mean_reaction_n_per_mm,
    ] {
        assert!(v.is_finite());
    }
}

#[test]
fn the_example_writes_its_files() {
    let o = outcome().lock().unwrap();
    let out = out_dir("roller_quick");
    let map = std::fs::read_to_string(out.join("density_map.csv")).unwrap();
    assert!(
        map.starts_with("x_mm,z_mm,relative_density,granules,"),
        "{}",
        &map[..60]
    );
    // One row a cell: 8 x 6 cells of 1.2 mm on the 9.6 x 7.2 mm tray.
    assert_eq!(map.lines().count(), 1 + 8 * 6);
    let profile = std::fs::read_to_string(out.join("profile.csv")).unwrap();
    assert!(profile.starts_with("x_mm,under_relative_density,"));
    assert_eq!(profile.lines().count(), 1 + 8);
    let png = std::fs::read(out.join("density_map.png")).unwrap();
    assert!(png.starts_with(b"\x89PNG") && png.len() > 10_000);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["granules"][0], o.summary.granules.0);
    let vtk = std::fs::read_dir(out.join("vtk")).unwrap().count();
    assert_eq!(vtk, o.summary.steps / 1000 + 1);
    assert!(!out_dir(".roller_quick.partial").exists());
}

#[test]
fn bad_arguments_are_errors_and_write_nothing() {
    for (flag, value, field) in [
        ("--line-load", "-1", "--line-load"),
        ("--speed", "0", "--speed"),
        ("--cell-mm", "0.1", "--cell-mm"),
        ("--vtk-every", "0", "--vtk-every"),
    ] {
        let out = out_dir(&format!("roller_bad_{}", flag.trim_start_matches('-')));
        let _ = std::fs::remove_dir_all(&out);
        let args = app::Args::try_parse_from([
            "roller",
            "--quick",
            "--quiet",
            &format!("{flag}={value}"),
            "--out",
            out.to_str().unwrap(),
        ])
        .expect("parses");
        let Err(e) = app::run(&args) else {
            panic!("{flag} {value} was accepted");
        };
        let message = e.to_string();
        assert!(
            message.contains(field) && message.contains(value),
            "{message}"
        );
        assert!(!out.exists(), "{flag} {value} wrote {}", out.display());
    }
}

/// The default tray (`roller --quiet`, 1,364 granules, some 25 s in f32, 45 s in f64): the
/// layer's mean reaction over the drive, read from the solver's impulses, within 10% of the
/// 30 N/mm line load (measured 31.8 N/mm in f32, 32.1 in f64). In f64 every contact holds: the
/// largest overlap stays under 5% of the radius (measured 4.5%) and no step warns. In f32
/// parry misses most cube-cylinder overlaps at this scale (`tests/parry_cylinder_cuboid.rs`),
/// cubes sink into the roller, and the overlaps are not checked (docs/roller.md).
#[test]
fn the_default_tray_carries_its_line_load() {
    let out = out_dir("roller_default");
    let args = app::Args::try_parse_from([
        "roller",
        "--quiet",
        "--out",
        out.to_str().expect("a UTF-8 path"),
    ])
    .expect("valid arguments");
    let o = app::run(&args).expect("the default run succeeds");
    let q = o.summary.scene.line_load_n_per_mm;
    let carried = o.summary.roller_mean_reaction_n_per_mm;
    assert!(
        (carried - q).abs() < 0.1 * q,
        "carried {carried:.1} N/mm of {q}"
    );
    if cfg!(feature = "f64") {
        assert!(
            o.summary.max_overlap < 0.05,
            "largest overlap {:.3} of the radius",
            o.summary.max_overlap
        );
        assert_eq!(o.summary.overlap_warning_steps, 0);
    }
}
