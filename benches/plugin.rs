//! What the powder plugin costs next to Rapier's own step, and what resizing costs Rapier.
//!
//! Scene: `scene::BoxBed` (frictionless square die, kinematic punch, 1 cm balls) in
//! `scene::compaction_world(5e-4, 400.0, 0.0, 0.02)` (length unit: the granule diameter). The
//! punch starts just above the top layer and presses at 0.002 radius per step; the weightless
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
//! The serial and the rayon plugin are two `PowderPipeline`s registered on the same colliders
//! of one world, both updated after every step (the timed one first): a granule's update does
//! not depend on the thread count, so both follow the same press and one (slow to build) scene
//! serves all three ids. The resize study has one scene per tolerance, with elastic dilation on
//! throughout (the at-rest phase continues the compacting one). Every timed id prints to stderr
//! the mean number of resized colliders per step it saw (`resized/step`).
//!
//! `cargo bench --bench plugin`. `PLUGIN_BENCH_SIZES=10000` (comma-separated, among 1000,
//! 10000, 50000) and `PLUGIN_BENCH_PARTS=scaling` or `resize` select a subset;
//! `PLUGIN_BENCH_LENGTH_UNIT=1` overrides the world's `length_unit` (an experiment knob, not
//! the benchmarked configuration). Without `--bench` (`cargo test --benches`) one small
//! scene of each part runs briefly.
#![cfg_attr(feature = "f64", allow(clippy::unnecessary_cast))]

use std::time::{Duration, Instant};

use criterion::{Criterion, SamplingMode, criterion_group, criterion_main};
use rapier_powder::rapier::prelude::*;
use rapier_powder::scene::{BoxBed, BoxBedHandles, compaction_world};
use rapier_powder::{CouplingConfig, Material, PowderPipeline, RadiusMapping, Settings};

/// Granule radius, m.
const R: Real = 0.01;
/// Punch travel per step while compacting.
const SPEED: Real = 0.002 * R;
/// Force on the floor, N, taken for a bed jammed from punch to floor.
const JAM_FORCE: f64 = 0.5;
/// Steps with the punch stopped before the at-rest measurement.
const SETTLE_STEPS: usize = 50;

/// A scene: nominal granule count, lattice, timed iterations per criterion sample, steps of
/// pressing after the load first reaches the floor and before timing. (The frictionless bed
/// compacts most right after it jams; later it rearranges and the punch force decays.)
#[derive(Debug, Clone, Copy)]
struct Size {
    n: usize,
    n_side: usize,
    layers: usize,
    iters: u64,
    press_steps: usize,
}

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

/// `cargo bench` passes `--bench`; `cargo test --benches` does not.
fn bench_mode() -> bool {
    std::env::args().any(|a| a == "--bench")
}

fn size_selected(n: usize) -> bool {
    std::env::var("PLUGIN_BENCH_SIZES").map_or(true, |list| {
        list.split(',')
            .any(|s| s.trim().parse::<usize>().ok() == Some(n))
    })
}

fn part_selected(part: &str) -> bool {
    std::env::var("PLUGIN_BENCH_PARTS").map_or(true, |p| p.split(',').any(|q| q.trim() == part))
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
        force_scale: 1e-4,
        radius_mapping: RadiusMapping::Jammed { phi_jam: 0.565 },
        parallel_threshold,
        resize_tolerance,
        ..CouplingConfig::default()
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

/// What one timed iteration times.
#[derive(Debug, Clone, Copy)]
enum Timed {
    /// `world.step()`.
    Step,
    /// The update of pipeline `k` (run first after the step).
    Update(usize),
}

/// A die bed pressed by its kinematic punch, with one or more plugins on the same granules.
struct Press {
    world: PhysicsWorld,
    powders: Vec<PowderPipeline>,
    bed: BoxBedHandles,
    alpha_min: f64,
    /// Punch height, m.
    y: Real,
    /// Punch travel per step, m (0: held).
    speed: Real,
    /// Steps taken so far.
    steps: usize,
    /// Resized colliders and steps since the last `take_resized` (pipeline 0).
    resized: (usize, usize),
}

impl Press {
    fn new(size: Size, settings: Settings, configs: &[CouplingConfig]) -> Press {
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
        let mut world = compaction_world(5e-4, 400.0, 0.0, length_unit);
        let mut powders: Vec<PowderPipeline> = configs
            .iter()
            .map(|c| PowderPipeline::new(settings, *c).expect("valid settings"))
            .collect();
        let ids: Vec<_> = powders
            .iter_mut()
            .map(|p| p.add_material(material).expect("valid material"))
            .collect();
        let bed = BoxBed {
            n_side: size.n_side,
            layers: size.layers,
            radius_m: R,
            kinematic_punch: true,
            ..BoxBed::default()
        }
        .build(&mut world, &mut powders[0], ids[0])
        .expect("bed");
        let handles = powders[0].colliders().to_vec();
        for (p, &id) in powders.iter_mut().zip(&ids).skip(1) {
            for &h in &handles {
                p.add_granule(h, id, &mut world.colliders, &mut world.bodies)
                    .expect("granule");
            }
        }
        // Start the punch just above the top layer: the scene leaves 1.55 radii between them,
        // and the approach would only cost steps.
        let top_of_bed = R * (2.05 * size.layers as Real - 0.05);
        let y = top_of_bed + 0.005 * R + 0.5 * R;
        let punch = &mut world.bodies[bed.punch_body];
        punch.set_translation(Vector::new(0.0, y, 0.0), true);
        punch.set_next_kinematic_translation(Vector::new(0.0, y, 0.0));
        let press = Press {
            world,
            powders,
            bed,
            alpha_min: material.alpha_min,
            y,
            speed: 0.0,
            steps: 0,
            resized: (0, 0),
        };
        eprintln!(
            "[build {}] {} granules in {:.1} s (length_unit {})",
            size.n,
            press.granules(),
            t0.elapsed().as_secs_f64(),
            press.world.integration_parameters.length_unit
        );
        press
    }

    fn granules(&self) -> usize {
        self.powders[0].len()
    }

    /// Upward force of the granules on the punch, N.
    fn punch_force(&self) -> f64 {
        self.powders[0].force_on(self.bed.punch)[1]
    }

    /// Downward force of the granules on the floor, N.
    fn floor_force(&self) -> f64 {
        -self.powders[0].force_on(self.bed.floor)[1]
    }

    /// Fraction of granules denser than `alpha_min`.
    fn compacted_fraction(&self) -> f64 {
        let states = self.powders[0].states();
        let n = states
            .iter()
            .filter(|s| s.alpha() > self.alpha_min + 1e-12)
            .count();
        n as f64 / states.len().max(1) as f64
    }

    /// One step of the press; returns the time of the `timed` part.
    fn step(&mut self, timed: Option<Timed>) -> Duration {
        if self.speed > 0.0 {
            self.y -= self.speed;
            self.world.bodies[self.bed.punch_body]
                .set_next_kinematic_translation(Vector::new(0.0, self.y, 0.0));
        }
        let mut elapsed = Duration::ZERO;
        let t = Instant::now();
        self.world.step();
        if matches!(timed, Some(Timed::Step)) {
            elapsed = t.elapsed();
        }
        let first = match timed {
            Some(Timed::Update(k)) => k,
            _ => 0,
        };
        let order = std::iter::once(first).chain((0..self.powders.len()).filter(|&k| k != first));
        for k in order {
            let t = Instant::now();
            let report = self.powders[k]
                .update_world(&mut self.world)
                .expect("update");
            if k == first && matches!(timed, Some(Timed::Update(_))) {
                elapsed = t.elapsed();
            }
            if k == 0 {
                self.resized.0 += report.resized;
                self.resized.1 += 1;
            }
        }
        self.steps += 1;
        elapsed
    }

    /// The mean number of resized colliders per step since the last call.
    fn take_resized(&mut self) -> f64 {
        let (r, s) = std::mem::take(&mut self.resized);
        r as f64 / s.max(1) as f64
    }

    /// Presses until the load reaches the floor (the bed's layers start 0.05 radius apart, and
    /// the weightless bed only carries load once these gaps are closed), then `press_steps`
    /// more.
    fn compact(&mut self, label: &str, layers: usize, press_steps: usize) {
        let t0 = Instant::now();
        self.speed = SPEED;
        let cap = 30 * layers + 100;
        while self.floor_force() < JAM_FORCE && self.steps < cap {
            self.step(None);
        }
        let jammed = self.steps;
        if self.floor_force() < JAM_FORCE {
            eprintln!("[{label}] WARNING: no load on the floor after {jammed} steps");
        }
        for _ in 0..press_steps {
            self.step(None);
        }
        let totals = self.powders[0].totals();
        let resized = self.take_resized();
        if self.punch_force() <= 0.0 || totals.max_alpha <= self.alpha_min {
            eprintln!("[{label}] WARNING: the bed is not compacting");
        }
        eprintln!(
            "[{label}] floor loaded at step {jammed}; {} steps in \
             {:.1} s; punch force {:.3} N, floor force {:.3} N, {:.1}% of granules above \
             alpha_min, mean alpha {:.5}, max alpha {:.4}, max overlap {:.4} r, \
             resized/step {resized:.1}",
            self.steps,
            t0.elapsed().as_secs_f64(),
            self.punch_force(),
            self.floor_force(),
            100.0 * self.compacted_fraction(),
            totals.mean_alpha,
            totals.max_alpha,
            self.powders[0].last_report().max_overlap,
        );
    }

    /// Mean time of `timed` over `steps` steps (to size criterion's measurement).
    fn probe(&mut self, timed: Timed, steps: usize) -> Duration {
        let total: Duration = (0..steps).map(|_| self.step(Some(timed))).sum();
        total / steps.max(1) as u32
    }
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
        let mut press = Press::new(
            size,
            settings(false),
            &[coupling(usize::MAX, 1e-4), coupling(0, 1e-4)],
        );
        press.compact(&format!("scaling {n}"), size.layers, size.press_steps);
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
        let (a, b) = (press.powders[0].totals(), press.powders[1].totals());
        assert_eq!(
            (a.mean_alpha, a.min_alpha, a.max_alpha),
            (b.mean_alpha, b.min_alpha, b.max_alpha),
            "the serial and rayon plugins followed the same press"
        );
    }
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
        let mut press = Press::new(size, settings(true), &[coupling(2048, tol)]);
        press.compact(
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
        for _ in 0..SETTLE_STEPS {
            press.step(None);
        }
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
    config = Criterion::default().without_plots().nresamples(10_000);
    targets = scaling, resize
}
criterion_main!(benches);
