//! What each optional feature of the model costs: the law alone, the coupled law, and the
//! plugin's update, with every option off against each option on by itself.
//!
//! Run `cargo bench --bench features` (its run time and a table it printed:
//! `docs/performance.md`); the table at the end goes to stderr. `FEATURES_BENCH_PARTS=law` or `plugin` selects a part.
//! Without `--bench` (`cargo test --benches`) every variant runs once on a tiny input.
//!
//! "All off" is `use_hardening no`, `elastic_dilation no`, `alpha_relaxation_time 0`,
//! `pressure_avg_time 0`, `slow_compression no`, `non_linear no`; each other row turns one
//! option on (slow compression needs a relaxation time, so its row sets 0.01 s too). The
//! material is `Material::default()` (`c0` 50, `d` 0.05, `h` 0.5) with `n` = 2.
//!
//! | block | one call | input |
//! |---|---|---|
//! | `law` | `GranuleState::step` | 10,000 granules along a pressure path (below) |
//! | `coupled` | the plugin's per-granule update: pressure from force and stiffness, return mapping off (explicit) or on, `step`, new radius | 1,000 granules pressed along the same path |
//! | `plugin_explicit`, `plugin_rm` | `PowderPipeline::update_world`, return mapping off / on | a compacting 1,000-granule `scene::BoxBed` |
//!
//! The path: 50 steps of loading from 0 to a peak, 50 of holding, 50 of unloading to 0, dt =
//! 5e-4 s, with a peak dimensionless pressure of 0.005 times a per-granule factor in [0.5,
//! 1.5] and a 2% per-granule, per-step jitter (so granules do not all take the same branch).
//! Every timed call runs the whole path from uncompressed granules. The `coupled` block drives
//! 1 cm granules (`s Y` = 1e-4 x 8 GPa, jammed radius mapping) by the approach of their
//! contacts instead: springs of 0.9-1.5e5 N/m in all (twelve 1e4 N/m springs, as the 400 Hz
//! contacts of the plugin's scene give) pressed along the same path up to the approach at which
//! a granule without hardening carries the same peak pressure in equilibrium, less what the
//! granule's shrink has relieved (the jitter is on the force), through the plugin's own return
//! mapping ([`ContactLoad::consistent_pressure`]).
//!
//! The plugin scene is the 1,000-granule bed of `benches/common` (`compaction_world(5e-4,
//! 400.0, 0.0, 0.02)`, kinematic punch at 0.002 radius per step, serial): each variant builds
//! its own bed, presses until the floor carries the load and 20 steps more, then times about
//! 100 further steps of the same press (`update_world` only, not Rapier's step). The beds
//! diverge with the settings (the table shows the colliders resized per step), so small
//! differences between plugin rows are partly the scenes'.
//!
//! The table: median time per call (of criterion's sample means: the last `sample_size` calls
//! of each routine), its ratio to all off (for `coupled` the law alone on the same granules;
//! for `plugin_rm` the explicit plugin with all off), and its ratio to the block's first row.
//! The law blocks end with all off once more, to show drift (other load on the machine).
#![cfg_attr(feature = "f64", allow(clippy::unnecessary_cast))]

mod common;

use std::hint::black_box;
use std::sync::Mutex;
use std::time::{Duration, Instant};

use criterion::{Criterion, SamplingMode, criterion_group, criterion_main};
use rapier_powder::coupling::{ContactLoad, effective_radius};
use rapier_powder::{
    CouplingConfig, GranuleState, Hardening, LawParams, Material, RadiusMapping, Settings,
};

use common::{Press, R, Size, Timed, bench_mode};

/// Time step, s (the plugin scene's).
const DT: f64 = 5e-4;
/// The numerical modulus `s Y`, Pa (`stiffness_scale` 1e-4 of 8 GPa).
const MODULUS: f64 = 1e-4 * 8e9;
/// Peak dimensionless pressure of the path.
const P_PEAK: f64 = 0.005;
/// Relief stiffness of a granule, N/m (a per-granule factor in [0.75, 1.25] applies).
const STIFFNESS: f64 = 1.2e5;
fn part_selected(part: &str) -> bool {
    common::part_selected("FEATURES_BENCH_PARTS", part)
}

/// The material of every block: `Material::default()` with an exponent for `non_linear`.
fn material() -> Material {
    Material {
        compression_exponent: Some(2.0),
        ..Material::default()
    }
}

fn all_off() -> Settings {
    Settings {
        alpha_relaxation_time: 0.0,
        pressure_avg_time: 0.0,
        use_hardening: Hardening::No,
        slow_compression: false,
        elastic_dilation: false,
        non_linear: false,
    }
}

/// The rows: all off, then one option on at a time.
fn variants() -> Vec<(&'static str, Settings)> {
    let off = all_off();
    let hardening = |h: Hardening, non_linear: bool| Settings {
        use_hardening: h,
        non_linear,
        ..off
    };
    vec![
        ("all off", off),
        ("hardening base", hardening(Hardening::Base, false)),
        ("hardening exponent", hardening(Hardening::Exponent, false)),
        (
            "hardening exponential",
            hardening(Hardening::Exponential, false),
        ),
        (
            "hardening base, non_linear",
            hardening(Hardening::Base, true),
        ),
        (
            "hardening exponent, non_linear",
            hardening(Hardening::Exponent, true),
        ),
        (
            "hardening exponential, non_linear",
            hardening(Hardening::Exponential, true),
        ),
        (
            "elastic_dilation",
            Settings {
                elastic_dilation: true,
                ..off
            },
        ),
        (
            "alpha_relaxation_time 0.01",
            Settings {
                alpha_relaxation_time: 0.01,
                ..off
            },
        ),
        (
            "pressure_avg_time 0.01",
            Settings {
                pressure_avg_time: 0.01,
                ..off
            },
        ),
        (
            "slow_compression (relax. 0.01)",
            Settings {
                slow_compression: true,
                alpha_relaxation_time: 0.01,
                ..off
            },
        ),
    ]
}

/// One line of the final table.
struct Row {
    block: &'static str,
    name: String,
    /// Median time per call, s.
    median: f64,
    /// What one call is, for the header.
    unit: &'static str,
    /// What else the table shows of the row.
    note: String,
}

static ROWS: Mutex<Vec<Row>> = Mutex::new(Vec::new());

/// Median of the last `n` per-call times recorded by an `iter_custom` routine (criterion
/// calls it for the warm-up first, then once per sample).
fn median_of_last(times: &[f64], n: usize) -> f64 {
    let mut last: Vec<f64> = times[times.len().saturating_sub(n)..].to_vec();
    last.sort_by(f64::total_cmp);
    match last.len() {
        0 => f64::NAN,
        k if k % 2 == 1 => last[k / 2],
        k => 0.5 * (last[k / 2 - 1] + last[k / 2]),
    }
}

// ---- the law and the coupled law ----

/// How the law block drives a granule.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Drive {
    /// `step` with the path's pressure.
    Law,
    /// The explicit coupling: `p = F / (4 pi r^2 s Y)` at the current radius, then `step`.
    Explicit,
    /// The return mapping, then `step`.
    ReturnMapping,
}

/// Granules along the load-hold-unload path.
struct LawBed {
    material: Material,
    beta: f64,
    r0: f64,
    init: Vec<GranuleState>,
    states: Vec<GranuleState>,
    radius: Vec<f64>,
    /// Peak pressure of the `law` drive.
    scale: Vec<f64>,
    /// Relief stiffness, N/m.
    stiffness: Vec<f64>,
    /// Peak approach of the contacts of the coupled drives, m.
    approach: Vec<f64>,
    /// The path, 0 to 1 and back.
    path: Vec<f64>,
    /// The jitter, `1 + 0.02 u` with `u` in [-1, 1].
    jitter: [f64; 1024],
}

impl LawBed {
    fn new(n: usize, ramp: usize) -> LawBed {
        let material = material();
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        let mut uniform = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut path: Vec<f64> = (1..=ramp).map(|k| k as f64 / ramp as f64).collect();
        path.extend(std::iter::repeat_n(1.0, ramp));
        path.extend((0..ramp).rev().map(|k| k as f64 / ramp as f64));
        let scale: Vec<f64> = (0..n).map(|_| P_PEAK * (0.5 + uniform())).collect();
        let stiffness: Vec<f64> = (0..n)
            .map(|_| STIFFNESS * (0.75 + 0.5 * uniform()))
            .collect();
        // The approach at which a granule without hardening carries `scale` in equilibrium:
        // its shrink to `alpha_min + c0 scale` plus the springs' give under that pressure.
        let beta = RadiusMapping::Jammed { phi_jam: 0.565 }.beta(material.alpha_min);
        let r0 = R as f64;
        let area = 4.0 * std::f64::consts::PI * r0 * r0 * MODULUS;
        let approach = scale
            .iter()
            .zip(&stiffness)
            .map(|(&p, &k)| {
                let alpha = (material.alpha_min + material.compressibility * p).min(1.0);
                r0 - effective_radius(r0, material.alpha_min, alpha, beta) + p * area / k
            })
            .collect();
        let mut jitter = [0.0; 1024];
        jitter
            .iter_mut()
            .for_each(|j| *j = 1.0 + 0.02 * (2.0 * uniform() - 1.0));
        let init = vec![GranuleState::new(&material); n];
        LawBed {
            material,
            beta,
            r0,
            states: init.clone(),
            init,
            radius: vec![R as f64; n],
            scale,
            stiffness,
            approach,
            path,
            jitter,
        }
    }

    /// Granule updates in one run of the path.
    fn calls(&self) -> usize {
        self.states.len() * self.path.len()
    }

    /// Every granule from uncompressed along the whole path.
    fn run(&mut self, drive: Drive, params: &LawParams) {
        self.states.copy_from_slice(&self.init);
        self.radius.fill(self.r0);
        for (t, &along) in self.path.iter().enumerate() {
            let states = self.states.iter_mut().zip(&mut self.radius);
            for (i, (state, radius)) in states.enumerate() {
                let jitter = self.jitter[(i * 31 + t) & 1023];
                let p = match drive {
                    Drive::Law => along * self.scale[i] * jitter,
                    Drive::Explicit | Drive::ReturnMapping => {
                        // Springs pressed by the path's approach, less what the granule's
                        // shrink has relieved; the jitter on the force.
                        let k = self.stiffness[i];
                        let overlap = along * self.approach[i] - (self.r0 - *radius);
                        let contact = ContactLoad {
                            force: (k * overlap).max(0.0) * jitter,
                            stiffness: k,
                            radius: *radius,
                            r0: self.r0,
                            modulus: MODULUS,
                            beta: self.beta,
                            tension: 0.0,
                        };
                        if drive == Drive::Explicit {
                            contact.pressure_at(*radius)
                        } else {
                            contact.consistent_pressure(state, DT, params)
                        }
                    }
                };
                state.step(p, DT, params).expect("finite input");
                if drive != Drive::Law {
                    *radius = effective_radius(
                        self.r0,
                        self.material.alpha_min,
                        state.alpha(),
                        self.beta,
                    );
                }
            }
        }
        black_box(&self.states);
    }
}

fn law(c: &mut Criterion) {
    if !part_selected("law") {
        return;
    }
    let off = all_off();
    let again = || (Drive::Law, "all off, again (drift check)".to_string(), off);
    let mut law_rows: Vec<_> = variants()
        .into_iter()
        .map(|(name, s)| (Drive::Law, name.to_string(), s))
        .collect();
    law_rows.push(again());
    let mut coupled_rows = vec![
        (Drive::Law, "law alone, all off".to_string(), off),
        (
            Drive::Explicit,
            "explicit (return mapping off), all off".to_string(),
            off,
        ),
    ];
    coupled_rows.extend(variants().into_iter().map(|(name, s)| {
        let label = match name {
            "all off" => "return mapping, all off".to_string(),
            _ => format!("return mapping + {name}"),
        };
        (Drive::ReturnMapping, label, s)
    }));
    coupled_rows.push(again());
    let (ramp, n_law, n_coupled) = if bench_mode() {
        (50, 10_000, 1_000)
    } else {
        (3, 50, 20)
    };
    let samples = 10;
    for (block, n, rows) in [
        ("law", n_law, law_rows),
        ("coupled", n_coupled, coupled_rows),
    ] {
        let mut bed = LawBed::new(n, ramp);
        let calls = bed.calls() as f64;
        for (drive, name, settings) in rows {
            let params = LawParams::new(&bed.material, &settings).expect("valid");
            let mut g = c.benchmark_group(block);
            g.sample_size(samples)
                .sampling_mode(SamplingMode::Flat)
                .warm_up_time(Duration::from_millis(300))
                .measurement_time(Duration::from_millis(1200));
            let mut times = Vec::new();
            g.bench_function(name.as_str(), |b| {
                b.iter_custom(|iters| {
                    let t = Instant::now();
                    for _ in 0..iters {
                        bed.run(drive, &params);
                    }
                    let elapsed = t.elapsed();
                    times.push(elapsed.as_secs_f64() / (iters as f64 * calls));
                    elapsed
                })
            });
            g.finish();
            let alpha = bed.states.iter().map(|s| s.alpha());
            let mean_alpha = alpha.clone().sum::<f64>() / n as f64;
            let max_alpha = alpha.fold(0.0, f64::max);
            eprintln!(
                "[{block}/{name}] {n} granules; after the path mean alpha {mean_alpha:.4}, \
                 max {max_alpha:.4}"
            );
            ROWS.lock().unwrap().push(Row {
                block,
                name,
                median: median_of_last(&times, samples),
                unit: "ns per granule update",
                note: String::new(),
            });
        }
    }
}

// ---- the plugin ----

/// The plugin block's compacting bed with one serial pipeline, return mapping on or off;
/// pressed until the floor carries the load, then `size.press_steps` more.
fn compacted(size: Size, settings: Settings, return_mapping: bool) -> Press {
    let config = CouplingConfig {
        stiffness_scale: 1e-4,
        radius_mapping: RadiusMapping::Jammed { phi_jam: 0.565 },
        parallel_threshold: usize::MAX,
        return_mapping,
        ..CouplingConfig::default()
    };
    let mut press = Press::new(size, material(), settings, &[config], 2.0 * R);
    press.press_until_loaded(size.layers);
    press.advance(size.press_steps);
    press
}

fn plugin(c: &mut Criterion) {
    if !part_selected("plugin") {
        return;
    }
    let size = if bench_mode() {
        Size {
            n: 1_000,
            n_side: 10,
            layers: 10,
            press_steps: 20,
            iters: 5,
        }
    } else {
        Size {
            n: 64,
            n_side: 4,
            layers: 4,
            press_steps: 2,
            iters: 1,
        }
    };
    let samples = 20;
    for (block, return_mapping) in [("plugin_explicit", false), ("plugin_rm", true)] {
        for (name, settings) in variants() {
            let t0 = Instant::now();
            let mut press = compacted(size, settings, return_mapping);
            let jammed = press.steps;
            // Size criterion's measurement from two timed updates (each iteration also takes a
            // Rapier step, which is not timed).
            let met = press.probe(Timed::Update(0), 2);
            let mut g = c.benchmark_group(block);
            g.sample_size(samples)
                .sampling_mode(SamplingMode::Flat)
                .warm_up_time(met.mul_f64(10.0).max(Duration::from_nanos(1)))
                .measurement_time(
                    met.mul_f64((samples as u64 * size.iters) as f64)
                        .max(Duration::from_micros(1)),
                );
            let steps_before = press.steps;
            press.take_resized();
            let mut times = Vec::new();
            g.bench_function(name, |b| {
                b.iter_custom(|iters| {
                    let elapsed: Duration =
                        (0..iters).map(|_| press.step(Some(Timed::Update(0)))).sum();
                    times.push(elapsed.as_secs_f64() / iters as f64);
                    elapsed
                })
            });
            g.finish();
            let timed = press.steps - steps_before;
            let totals = press.powders[0].totals();
            let resized = press.take_resized();
            eprintln!(
                "[{block}/{name}] {} granules, floor loaded after {jammed} steps, {timed} timed \
                 steps, resized/step {:.1}, mean alpha {:.4}, max alpha {:.4}, floor force \
                 {:.2} N ({:.1} s)",
                press.granules(),
                resized,
                totals.mean_alpha,
                totals.max_alpha,
                press.floor_force(),
                t0.elapsed().as_secs_f64(),
            );
            ROWS.lock().unwrap().push(Row {
                block,
                name: name.to_string(),
                median: median_of_last(&times, samples),
                unit: "ms per update",
                note: format!("resized/step {resized:.0}"),
            });
        }
    }
}

/// The table: median per call, its ratio to all off (`coupled`: the law alone with all off
/// on the same granules; `plugin_rm`: the plugin with all off, return mapping included) and
/// to its block's first row.
fn table(_: &mut Criterion) {
    let rows = ROWS.lock().unwrap();
    let first = |block: &str| {
        rows.iter()
            .find(|r| r.block == block)
            .map_or(f64::NAN, |r| r.median)
    };
    let mut last_block = "";
    eprintln!("\nmedian per call; ratio to all off; ratio to the block's first row");
    for row in rows.iter() {
        if row.block != last_block {
            eprintln!("{} [{}]", row.block, row.unit);
            last_block = row.block;
        }
        let all_off = first(match row.block {
            "plugin_rm" => "plugin_explicit",
            b => b,
        });
        let (value, digits) = if row.unit.starts_with("ns") {
            (row.median * 1e9, 1)
        } else {
            (row.median * 1e3, 3)
        };
        eprintln!(
            "  {:<48} {:>9.*} {:>7.2} {:>7.2}  {}",
            row.name,
            digits,
            value,
            row.median / all_off,
            row.median / first(row.block),
            row.note,
        );
    }
}

criterion_group! {
    name = benches;
    config = common::criterion();
    targets = law, plugin, table
}
criterion_main!(benches);
