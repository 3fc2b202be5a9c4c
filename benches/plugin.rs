//! What the powder plugin costs next to Rapier's own step, and what resizing costs Rapier.
//!
//! Scene: the bed of `benches/common`: `scene::BoxBed` (frictionless square die, kinematic
//! punch, 1 cm balls) in `numerics::compaction_world(5e-4, 400.0, 0.0, 0.02)` (length unit: the
//! granule diameter). The punch starts just above the top layer and presses at 0.002 radius per step; the weightless
//! bed's layers start 0.05 radius apart, and once these gaps are closed and the load reaches
//! the floor (about 25 steps a layer), 20 more steps are taken; only then is anything timed,
//! and each timed iteration is one more step of that press.
//!
//! | bench id | times | scene |
//! |---|---|---|
//! | `rapier_step/<n>` | `world.step()` | `n` granules, compacting |
//! | `plugin_update/<n>/serial` | `update_world`, `parallel_threshold = usize::MAX` | same scene |
//! | `plugin_update/<n>/rayon` | `update_world`, `parallel_threshold = 0` | same scene |
//! | `resize_compacting/<tol>` | `world.step()` | 10k granules, compacting, `resize_tolerance = tol` |
//! | `resize_at_rest/<tol>` | `world.step()` | the same bed, punch stopped, elastic dilation on |
//!
//! The `bonds` part (no criterion ids; medians printed) builds the 10k bed twice, its material
//! unbonded and bonded (`bond_strength_pa` 60 MPa), presses both as above, then retracts the
//! punch by 0.05 radius over 50 steps: the bonded bed's pending bonds set as its contacts
//! open. It prints Rapier's step and the update, bonded against unbonded, while compacting
//! and once unloaded (bonds set: Rapier solves their joints), and the bonds' share of the
//! bonded step plus update. The two beds are two scenes, not one: this bed's contacts open as
//! its layers close in (1 cm balls at 5e-4 s, 10 steps to the settle time), bonds set
//! mid-press and the bonded bed compacts differently, so each row compares two states.
//!
//! The serial and the rayon plugin are two `PowderPipeline`s registered on the same colliders
//! of one world, both updated after every step (the timed one first): a granule's update does
//! not depend on the thread count, so both follow the same press and one (slow to build) scene
//! serves all three ids. The resize study has one scene per tolerance, with elastic dilation on
//! throughout (the at-rest phase continues the compacting one). Every timed id prints to stderr
//! the mean number of resized colliders per step it saw (`resized/step`).
//!
//! `cargo bench --bench plugin`. `PLUGIN_BENCH_SIZES=10000` (comma-separated, among 1000,
//! 10000, 50000) and `PLUGIN_BENCH_PARTS=scaling`, `resize` or `bonds` select a subset;
//! `PLUGIN_BENCH_LENGTH_UNIT=1` overrides the world's `length_unit` (an experiment knob, not
//! the benchmarked configuration). Without `--bench` (`cargo test --benches`) one small
//! scene of each part runs briefly.
#![cfg_attr(feature = "f64", allow(clippy::unnecessary_cast))]

mod common;

use std::time::{Duration, Instant};

use criterion::{Criterion, SamplingMode, criterion_group, criterion_main};
use rapier_powder::{CouplingConfig, Material, RadiusMapping, Settings};

use common::{Press, R, Size, Timed, bench_mode};

/// Steps with the punch stopped before the at-rest measurement.
const SETTLE_STEPS: usize = 50;

const SIZES: [Size; 3] = [
    Size {
        n: 1_000,
        n_side: 10,
        layers: 10,
        iters: 5,
        press_steps: 20,
    },
    Size {
        n: 10_000,
        n_side: 22,
        layers: 21,
        iters: 3,
        press_steps: 20,
    },
    Size {
        n: 50_000,
        n_side: 37,
        layers: 37,
        iters: 1,
        press_steps: 20,
    },
];

/// The resize study's bed.
const RESIZE: Size = Size {
    n: 10_000,
    n_side: 22,
    layers: 21,
    iters: 2,
    press_steps: 20,
};

/// The resize tolerances and their labels (1e9: never resized).
const TOLERANCES: [(f64, &str); 5] = [
    (0.0, "0"),
    (1e-4, "1e-4"),
    (1e-3, "1e-3"),
    (1e-2, "1e-2"),
    (1e9, "1e9"),
];

fn size_selected(n: usize) -> bool {
    std::env::var("PLUGIN_BENCH_SIZES").map_or(true, |list| {
        list.split(',')
            .any(|s| s.trim().parse::<usize>().ok() == Some(n))
    })
}

fn part_selected(part: &str) -> bool {
    common::part_selected("PLUGIN_BENCH_PARTS", part)
}

/// The scene actually run: the full one under `cargo bench`, a small brief one otherwise.
fn effective(size: Size) -> Size {
    if bench_mode() {
        size
    } else {
        Size {
            press_steps: 5,
            iters: 1,
            ..SIZES[0]
        }
    }
}

fn coupling(parallel_threshold: usize, resize_tolerance: f64) -> CouplingConfig {
    CouplingConfig {
        stiffness_scale: 1e-4,
        radius_mapping: RadiusMapping::Jammed { phi_jam: 0.565 },
        parallel_threshold,
        resize_tolerance,
        ..CouplingConfig::default()
    }
}

/// Bonds' cost at 10k granules: the bed unbonded and bonded, compacting and unloaded (see the
/// module docs).
fn bonds(_c: &mut Criterion) {
    if !part_selected("bonds") {
        return;
    }
    let size = effective(RESIZE);
    let n = size.n;
    let material = |bond: Option<f64>| Material {
        dilatability: Some(0.05),
        bond_strength_pa: bond,
        ..Material::default()
    };
    let steps = if bench_mode() { 40 } else { 5 };
    let mut rows = Vec::new();
    for bond in [None, Some(6e7)] {
        let t0 = Instant::now();
        let mut press = Press::new(
            size,
            material(bond),
            settings(true),
            &[coupling(CouplingConfig::default().parallel_threshold, 1e-5)],
            2.0 * R,
        );
        let label = if bond.is_some() { "bonded" } else { "unbonded" };
        compact(
            &mut press,
            &format!("bonds {n} {label}"),
            size.layers,
            size.press_steps,
        );
        let compacting = press.summary(0, steps);
        let pending = press.powders[0].last_report().bonds.standing;
        // Retract the punch 0.05 radius over 50 steps, then hold it: the contacts open.
        press.speed = -0.001 * R;
        press.advance(50);
        press.speed = 0.0;
        press.advance(20);
        let unloaded = press.summary(0, steps);
        let set = press.world.impulse_joints.len();
        eprintln!(
            "[bonds {n} {label}] built and pressed in {:.1} s; {pending} bonds standing while compacting, {set} joints once unloaded",
            t0.elapsed().as_secs_f64()
        );
        rows.push((compacting, unloaded));
    }
    let ms = |t: f64| 1e3 * t;
    let [(c0, u0), (c1, u1)] = [rows[0], rows[1]];
    for (what, a, b) in [("compacting", c0, c1), ("unloaded", u0, u1)] {
        let extra = (b.step + b.update) - (a.step + a.update);
        eprintln!(
            "granules {n}, {what}: rapier step {:.2} ms bonded against {:.2} ms, plugin {:.2} against {:.2} ms; the bonds' share of the bonded step and update {:.1}% ({steps} steps each, medians)",
            ms(b.step),
            ms(a.step),
            ms(b.update),
            ms(a.update),
            100.0 * extra / (b.step + b.update)
        );
    }
}

fn settings(elastic_dilation: bool) -> Settings {
    Settings {
        pressure_avg_time: 0.0,
        alpha_relaxation_time: 0.0,
        elastic_dilation,
        ..Settings::default()
    }
}

/// The bed of `size` with one pipeline per entry of `configs` (material: the default with
/// `dilatability` 0.05); prints its size and build time.
fn build(size: Size, settings: Settings, configs: &[CouplingConfig]) -> Press {
    let t0 = Instant::now();
    let material = Material {
        dilatability: Some(0.05),
        ..Material::default()
    };
    // The length unit is the granule diameter; the variable is an experiment knob only.
    let length_unit = std::env::var("PLUGIN_BENCH_LENGTH_UNIT")
        .ok()
        .and_then(|u| u.parse().ok())
        .unwrap_or(2.0 * R);
    let press = Press::new(size, material, settings, configs, length_unit);
    eprintln!(
        "[build {}] {} granules in {:.1} s (length_unit {})",
        size.n,
        press.granules(),
        t0.elapsed().as_secs_f64(),
        press.world.integration_parameters.length_unit
    );
    press
}

/// Presses until the load reaches the floor, then `press_steps` more; prints the bed's state.
fn compact(press: &mut Press, label: &str, layers: usize, press_steps: usize) {
    let t0 = Instant::now();
    let loaded = press.press_until_loaded(layers);
    let jammed = press.steps;
    if !loaded {
        eprintln!("[{label}] WARNING: no load on the floor after {jammed} steps");
    }
    press.advance(press_steps);
    let totals = press.powders[0].totals();
    let resized = press.take_resized();
    if press.punch_force() <= 0.0 || totals.max_alpha <= press.alpha_min {
        eprintln!("[{label}] WARNING: the bed is not compacting");
    }
    eprintln!(
        "[{label}] floor loaded at step {jammed}; {} steps in \
         {:.1} s; punch force {:.3} N, floor force {:.3} N, {:.1}% of granules above \
         alpha_min, mean alpha {:.5}, max alpha {:.4}, max overlap {:.4} r, \
         resized/step {resized:.1}",
        press.steps,
        t0.elapsed().as_secs_f64(),
        press.punch_force(),
        press.floor_force(),
        100.0 * press.compacted_fraction(),
        totals.mean_alpha,
        totals.max_alpha,
        press.powders[0].last_report().max_overlap,
    );
}

/// One criterion benchmark of `timed` on `press`: 10 samples of about `iters_per_sample`
/// timed steps each; prints the mean resized colliders per step it saw.
fn bench_timed(
    c: &mut Criterion,
    group: &str,
    id: &str,
    press: &mut Press,
    timed: Timed,
    iters_per_sample: u64,
) {
    let t0 = Instant::now();
    let met = press.probe(timed, 2);
    let mut g = c.benchmark_group(group);
    g.sample_size(10)
        .sampling_mode(SamplingMode::Flat)
        .warm_up_time(met.mul_f64(2.0).max(Duration::from_nanos(1)))
        .measurement_time(
            met.mul_f64(9.0 * iters_per_sample as f64)
                .max(Duration::from_micros(1)),
        );
    press.take_resized();
    let steps_before = press.steps;
    g.bench_function(id, |b| {
        b.iter_custom(|iters| (0..iters).map(|_| press.step(Some(timed))).sum())
    });
    g.finish();
    let steps = press.steps - steps_before;
    eprintln!(
        "[{group}/{id}] resized/step {:.1} over {steps} steps ({:.1} s wall); punch force \
         {:.3} N, floor force {:.3} N, {:.1}% of granules above alpha_min, mean alpha {:.5}",
        press.take_resized(),
        t0.elapsed().as_secs_f64(),
        press.punch_force(),
        press.floor_force(),
        100.0 * press.compacted_fraction(),
        press.powders[0].totals().mean_alpha,
    );
}

/// Plugin update against Rapier's step at 1k, 10k and 50k granules, serial and rayon.
fn scaling(c: &mut Criterion) {
    if !part_selected("scaling") {
        return;
    }
    for &size in &SIZES {
        if !size_selected(size.n) || (!bench_mode() && size.n != SIZES[0].n) {
            continue;
        }
        let size = effective(size);
        let n = size.n;
        let mut press = build(
            size,
            settings(false),
            &[coupling(usize::MAX, 1e-4), coupling(0, 1e-4)],
        );
        compact(
            &mut press,
            &format!("scaling {n}"),
            size.layers,
            size.press_steps,
        );
        bench_timed(
            c,
            "rapier_step",
            &n.to_string(),
            &mut press,
            Timed::Step,
            size.iters,
        );
        for (k, mode) in [(0, "serial"), (1, "rayon")] {
            bench_timed(
                c,
                "plugin_update",
                &format!("{n}/{mode}"),
                &mut press,
                Timed::Update(k),
                size.iters,
            );
        }
        summarise(&mut press, n);
        #[cfg(rapier_solver_pairs)]
        compare_routes(&mut press, n);
        let (a, b) = (press.powders[0].totals(), press.powders[1].totals());
        assert_eq!(
            (a.mean_alpha, a.min_alpha, a.max_alpha),
            (b.mean_alpha, b.min_alpha, b.max_alpha),
            "the serial and rayon plugins followed the same press"
        );
    }
}

/// Prints the summary line of `n` granules: medians over interleaved steps of Rapier's step
/// and of the update of the pipeline a default `CouplingConfig` gives at this size (serial
/// law below `parallel_threshold`, rayon above), its phases, and the serial and rayon laws.
fn summarise(press: &mut Press, n: usize) {
    let steps = (300_000 / n).clamp(5, 100);
    let default_rayon = press.granules() >= CouplingConfig::default().parallel_threshold;
    let runs = [press.summary(0, steps), press.summary(1, steps)];
    let s = runs[usize::from(default_rayon)];
    let ms = |t: f64| 1e3 * t;
    // Both routes read Rapier's data after the step and ask it for no events: they add
    // nothing to Rapier's step.
    let route = if cfg!(rapier_solver_pairs) {
        "the solver's list of solved manifolds (patched Rapier, patches/)"
    } else {
        "a walk of the contact graph"
    };
    eprintln!(
        "granules {n}: rapier step {:.2} ms, plugin {:.2} ms, share {:.1}%",
        ms(s.step),
        ms(s.update),
        100.0 * s.update / s.step
    );
    eprintln!(
        "  plugin: refresh {:.2} ms, gather {:.2} ms, law {:.2} ms ({}), commit and rescale \
         {:.2} ms; serial law {:.2} ms against rayon {:.2} ms (Rapier step {:.2} / {:.2} ms); \
         {steps} steps each; pairs from {route}, no Rapier events (nothing added to its step)",
        ms(s.phases[0]),
        ms(s.phases[1]),
        ms(s.phases[2]),
        if default_rayon { "rayon" } else { "serial" },
        ms(s.phases[3]),
        ms(runs[0].phases[2]),
        ms(runs[1].phases[2]),
        ms(runs[0].step),
        ms(runs[1].step),
    );
}

/// With the patched Rapier: both routes of the gather after the same steps, each first on
/// every other step (so each reads a cache as cold as a real update's), medians.
#[cfg(rapier_solver_pairs)]
fn compare_routes(press: &mut Press, n: usize) {
    let steps = 2 * (300_000 / n).clamp(5, 100);
    let (mut list, mut walk, mut worst) = (Vec::new(), Vec::new(), 0.0f64);
    for k in 0..steps {
        press.step(None);
        let walk_first = k % 2 == 1;
        let (times, diff) = press.powders[0].compare_gather_routes(&press.world, walk_first);
        worst = worst.max(diff);
        if walk_first {
            walk.push(times[1].as_secs_f64());
        } else {
            list.push(times[0].as_secs_f64());
        }
    }
    let (list, walk) = (common::median(list), common::median(walk));
    eprintln!(
        "granules {n}: gather from the solver's list {:.2} ms, by the walk {:.2} ms ({:.2}x), \
         sums agreeing to {worst:.1e}; {steps} steps",
        1e3 * list,
        1e3 * walk,
        walk / list
    );
}

/// Rapier's step against the resize tolerance at 10k granules, compacting and at rest.
fn resize(c: &mut Criterion) {
    if !part_selected("resize") {
        return;
    }
    let size = effective(RESIZE);
    let n = size.n;
    for &(tol, label) in &TOLERANCES {
        if !bench_mode() && tol != 1e-4 {
            continue;
        }
        let mut press = build(size, settings(true), &[coupling(2048, tol)]);
        compact(
            &mut press,
            &format!("resize {n} tol {label}"),
            size.layers,
            size.press_steps,
        );
        bench_timed(
            c,
            "resize_compacting",
            label,
            &mut press,
            Timed::Step,
            size.iters,
        );
        press.speed = 0.0;
        press.advance(SETTLE_STEPS);
        eprintln!(
            "[resize {n} tol {label}] punch held {SETTLE_STEPS} steps: punch force {:.3} N, \
             resized/step while settling {:.1}",
            press.punch_force(),
            press.take_resized()
        );
        bench_timed(
            c,
            "resize_at_rest",
            label,
            &mut press,
            Timed::Step,
            size.iters,
        );
    }
}

criterion_group! {
    name = benches;
    config = common::criterion();
    targets = scaling, resize, bonds
}
criterion_main!(benches);
