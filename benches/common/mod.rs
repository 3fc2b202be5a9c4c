//! The set-up both benches share: a square die bed pressed by its kinematic punch, with one or
//! more powder pipelines on the same granules, and the command-line switches.
//!
//! The bed is `scene::BoxBed` (frictionless square die, kinematic punch, 1 cm balls) in
//! `numerics::compaction_world(5e-4, 400.0, 0.0, length_unit)`. The punch starts just above the
//! top layer and presses at 0.002 radius per step; the weightless bed's layers start 0.05
//! radius apart, so the bed carries load only once these gaps are closed (about 25 steps a
//! layer).
// Each bench uses a part of this module.
#![allow(dead_code)]
#![cfg_attr(feature = "f64", allow(clippy::unnecessary_cast))]

use std::time::{Duration, Instant};

use criterion::Criterion;
use rapier_powder::numerics::compaction_world;
use rapier_powder::rapier::prelude::*;
use rapier_powder::scene::{BoxBed, BoxBedHandles};
use rapier_powder::{CouplingConfig, Material, PowderPipeline, Settings};

/// Granule radius, m.
pub const R: Real = 0.01;
/// Punch travel per step while compacting, m.
pub const SPEED: Real = 0.002 * R;
/// Force on the floor, N, taken for a bed jammed from punch to floor.
pub const JAM_FORCE: f64 = 0.5;

/// `cargo bench` passes `--bench`; `cargo test --benches` does not.
pub fn bench_mode() -> bool {
    std::env::args().any(|a| a == "--bench")
}

/// Whether `part` is in the comma-separated list of the environment variable `var` (every
/// part when `var` is unset).
pub fn part_selected(var: &str, part: &str) -> bool {
    std::env::var(var).map_or(true, |p| p.split(',').any(|q| q.trim() == part))
}

/// The benches' criterion: no plots (the `plotters` features stay the library's), 10,000
/// bootstrap resamples.
pub fn criterion() -> Criterion {
    Criterion::default().without_plots().nresamples(10_000)
}

/// A bed and its timing: nominal granule count, lattice, timed iterations per criterion
/// sample, steps of pressing after the load first reaches the floor and before timing.
#[derive(Debug, Clone, Copy)]
pub struct Size {
    pub n: usize,
    pub n_side: usize,
    pub layers: usize,
    pub iters: u64,
    pub press_steps: usize,
}

/// Medians of one [`Press::summary`], s.
#[derive(Debug, Clone, Copy)]
pub struct Summary {
    /// Rapier's step.
    pub step: f64,
    /// The plugin's update.
    pub update: f64,
    /// The update's phases: refresh, gather, law, rescale.
    pub phases: [f64; 4],
}

/// The median of `v` (0 for none).
pub fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// What one timed step times.
#[derive(Debug, Clone, Copy)]
pub enum Timed {
    /// `world.step()`.
    Step,
    /// The update of pipeline `k` (run first after the step).
    Update(usize),
}

/// A die bed pressed by its kinematic punch, with one or more pipelines on the same granules.
pub struct Press {
    pub world: PhysicsWorld,
    /// Pipeline 0 built the bed; the others hold the same colliders.
    pub powders: Vec<PowderPipeline>,
    pub bed: BoxBedHandles,
    pub alpha_min: f64,
    /// Punch height, m.
    pub y: Real,
    /// Punch travel per step, m, downward (0: held; negative: retracting).
    pub speed: Real,
    /// Steps taken so far.
    pub steps: usize,
    /// Resized colliders and steps since the last `take_resized` (pipeline 0).
    pub resized: (usize, usize),
    /// The last Rapier step's wall time.
    pub last_step: Duration,
}

impl Press {
    /// The bed of `size` with one pipeline per entry of `configs`, all on `material` and
    /// `settings`, the punch held just above the top layer.
    pub fn new(
        size: Size,
        material: Material,
        settings: Settings,
        configs: &[CouplingConfig],
        length_unit: Real,
    ) -> Press {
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
        Press {
            world,
            powders,
            bed,
            alpha_min: material.alpha_min,
            y,
            speed: 0.0,
            steps: 0,
            resized: (0, 0),
            last_step: Duration::ZERO,
        }
    }

    /// Granules of the bed.
    pub fn granules(&self) -> usize {
        self.powders[0].len()
    }

    /// Upward force of the granules on the punch, N.
    pub fn punch_force(&self) -> f64 {
        self.powders[0].force_on(self.bed.punch)[1]
    }

    /// Downward force of the granules on the floor, N.
    pub fn floor_force(&self) -> f64 {
        -self.powders[0].force_on(self.bed.floor)[1]
    }

    /// Fraction of granules denser than `alpha_min`.
    pub fn compacted_fraction(&self) -> f64 {
        let states = self.powders[0].states();
        let n = states
            .iter()
            .filter(|s| s.alpha() > self.alpha_min + 1e-12)
            .count();
        n as f64 / states.len().max(1) as f64
    }

    /// One step of the press (Rapier's, then every pipeline's update); returns the time of
    /// the `timed` part.
    pub fn step(&mut self, timed: Option<Timed>) -> Duration {
        if self.speed != 0.0 {
            self.y -= self.speed;
            self.world.bodies[self.bed.punch_body]
                .set_next_kinematic_translation(Vector::new(0.0, self.y, 0.0));
        }
        let mut elapsed = Duration::ZERO;
        let t = Instant::now();
        self.world.step();
        self.last_step = t.elapsed();
        if matches!(timed, Some(Timed::Step)) {
            elapsed = self.last_step;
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
    pub fn take_resized(&mut self) -> f64 {
        let (r, s) = std::mem::take(&mut self.resized);
        r as f64 / s.max(1) as f64
    }

    /// Sets the punch moving at [`SPEED`] and presses until the floor carries [`JAM_FORCE`]
    /// (or `30 layers + 100` steps have gone); whether the floor carries it.
    pub fn press_until_loaded(&mut self, layers: usize) -> bool {
        self.speed = SPEED;
        let cap = 30 * layers + 100;
        while self.floor_force() < JAM_FORCE && self.steps < cap {
            self.step(None);
        }
        self.floor_force() >= JAM_FORCE
    }

    /// `steps` untimed steps.
    pub fn advance(&mut self, steps: usize) {
        for _ in 0..steps {
            self.step(None);
        }
    }

    /// `steps` steps timing Rapier's step and the update of pipeline `k`: the medians of the
    /// step, of the update and of each of its phases.
    pub fn summary(&mut self, k: usize, steps: usize) -> Summary {
        let (mut step, mut update) = (Vec::new(), Vec::new());
        let mut phases: [Vec<f64>; 4] = Default::default();
        for _ in 0..steps {
            update.push(self.step(Some(Timed::Update(k))).as_secs_f64());
            step.push(self.last_step.as_secs_f64());
            let t = self.powders[k].last_timings();
            for (v, d) in phases
                .iter_mut()
                .zip([t.refresh, t.gather, t.law, t.rescale])
            {
                v.push(d.as_secs_f64());
            }
        }
        Summary {
            step: median(step),
            update: median(update),
            phases: phases.map(median),
        }
    }

    /// Mean time of `timed` over `steps` steps (to size criterion's measurement).
    pub fn probe(&mut self, timed: Timed, steps: usize) -> Duration {
        let total: Duration = (0..steps).map(|_| self.step(Some(timed))).sum();
        total / steps.max(1) as u32
    }
}
