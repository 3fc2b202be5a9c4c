//! The fit: a search of the parameters' plausible ranges through the law, then rounds that
//! press the search's best and search again from the presses near it, until the search's best
//! is a point already pressed, with presses about it on every side.
//!
//! An evaluation is the held curves of the calibration's fills
//! (`rapier_powder::calibrate::press_fills`), each press from fresh granule seeds
//! ([`seed_of`]), read from a cache keyed by the point's coordinates. A round maps the fills
//! of every pressed point within [`POOL_RADIUS`] of the
//! newest onto each candidate of a grid over the ranges (`rapier_powder::calibrate::search`):
//! the first round maps from the start alone, so the search does not depend on the start being
//! near the answer; later rounds map from presses ever nearer it, and pool their fills, so the
//! map's curve carries the scatter of all of them. The fit stops when the round's best lies
//! within [`SETTLED`] of a pressed point in every coordinate and the star about that point
//! ([`STAR_STEP`]) is pressed (it is the fit), or after `max_rounds` presses past the start
//! (the press nearest the last round's best is the fit: the pooled map averages many presses'
//! scatter, one press's own residual does not).
//!
//! The fit is a function of the evaluations alone: [`next`] replays it from the start against
//! the cache and returns the first point it lacks, so an in-process fit and jobs on a
//! scheduler (`jobs.rs`) take the same path and end on the same point, bit for bit.
//!
//! Coordinates: `ln c0` and `ln h`, `ln(a / (1 - a))` for `alpha_min`
//! (`Parameter::coordinate`).

use std::collections::BTreeMap;

use rapier_powder::calibrate::search::{
    MapScene, Reference, SearchCandidate, SearchRange, mapped_jacobian, search,
};
use rapier_powder::calibrate::uncertainty::{Uncertainty, uncertainty};
use rapier_powder::calibrate::{Parameter, residual_of_fills};
use rapier_powder::curve::CompactionCurve;
use rapier_powder::press::PressConfig;
use rapier_powder::{Material, PowderError};
use serde::{Deserialize, Serialize};

/// A round pools the presses within this of the newest in every coordinate: 0.12, the star
/// about a settling point ([`STAR_STEP`]) and a little more, so that the pool the fit ends on
/// lies evenly about its point. The map from a press is nearly exact at its neighbours but
/// not at a distance: pooled from presses on one side only (the side the rounds came from),
/// it pulls the answer that way.
pub const POOL_RADIUS: f64 = 0.12;

/// A round whose best lies within this of a pressed point in every coordinate settles on it:
/// 0.02, two steps of the search's middle grid.
pub const SETTLED: f64 = 0.02;

/// The fit ends on a settled point only once the star about it is pressed: the point plus
/// and minus this along each coordinate (a pressed point within [`SETTLED`] of a star point
/// counts). Until then each round presses the next star point, so that the map the fit ends
/// on averages presses on every side of its point, not one lucky press. 0.1, 10% in `c0`
/// and `h`.
pub const STAR_STEP: f64 = 0.1;

/// What the fit does.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FitSpec {
    /// The parameters moved, in order.
    pub parameters: Vec<Parameter>,
    /// Their starting values: the first press, the first round's map.
    pub start: Vec<f64>,
    /// The range searched for each parameter, in order.
    pub ranges: Vec<SearchRange>,
    /// Presses after the start, at most.
    pub max_rounds: usize,
}

/// The parameter values of a point.
pub fn values(spec: &FitSpec, u: &[f64]) -> Vec<(Parameter, f64)> {
    spec.parameters
        .iter()
        .zip(u)
        .map(|(&p, &x)| (p, p.value(x)))
        .collect()
}

/// The coordinates of the start.
pub fn start(spec: &FitSpec) -> Vec<f64> {
    spec.parameters
        .iter()
        .zip(&spec.start)
        .map(|(&p, &v)| p.coordinate(v))
        .collect()
}

/// The cache's key of a point: its coordinates' bits.
pub type Key = Vec<u64>;

/// The key of `u`.
pub fn key(u: &[f64]) -> Key {
    u.iter().map(|x| x.to_bits()).collect()
}

/// The evaluations so far: each point's coordinates and its fills' held curves (in seed
/// order), and the searches already run (by the keys of the presses they pooled).
#[derive(Debug, Default, Clone)]
pub struct Cache {
    /// The evaluations by key.
    pub entries: BTreeMap<Key, (Vec<f64>, Vec<CompactionCurve>)>,
    searches: BTreeMap<Vec<Key>, Round>,
}

impl Cache {
    /// Whether `u` was evaluated.
    pub fn contains(&self, u: &[f64]) -> bool {
        self.entries.contains_key(&key(u))
    }

    /// Adds one evaluation: its fills' held curves.
    pub fn insert(&mut self, u: Vec<f64>, fills: Vec<CompactionCurve>) {
        self.entries.insert(key(&u), (u, fills));
    }

    /// The number of evaluations (points pressed).
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// The number of press runs: every evaluation's fills.
    pub fn press_runs(&self) -> usize {
        self.entries.values().map(|(_, fills)| fills.len()).sum()
    }
}

/// One round: the search from the presses near the newest.
#[derive(Debug, Clone, PartialEq)]
pub struct Round {
    /// The newest press, the round's anchor.
    pub from: Vec<f64>,
    /// The presses pooled (within [`POOL_RADIUS`] of `from`).
    pub pooled: usize,
    /// The search's best.
    pub best: Vec<f64>,
    /// Its residual rms through the map.
    pub map_rms: f64,
    /// Every candidate the search read.
    pub candidates: Vec<SearchCandidate>,
}

/// The finished fit.
#[derive(Debug, Clone, PartialEq)]
pub struct FitResult {
    /// The fit's coordinates: a pressed point.
    pub coordinates: Vec<f64>,
    /// Its parameter values.
    pub values: Vec<(Parameter, f64)>,
    /// Its residual's rms (relative density).
    pub rms: f64,
    /// The rounds, in order.
    pub rounds: Vec<Round>,
    /// The presses, in the order the fit asked for them (the start first).
    pub used: Vec<Key>,
    /// Why it stopped.
    pub termination: String,
    /// The last round's best's distance from the fit, largest over the coordinates (`None`
    /// for a start pressed alone).
    pub last_move: Option<f64>,
    /// The coordinates' standard errors and correlation at the fit, from the map's slopes and
    /// the fit's residual (`None` when the curve does not determine them).
    pub uncertainty: Option<Uncertainty>,
}

/// A point to press and the granule seed of its first fill.
#[derive(Debug, Clone, PartialEq)]
pub struct Press {
    /// The point's coordinates.
    pub u: Vec<f64>,
    /// The first fill's granule seed ([`seed_of`]).
    pub seed: u64,
}

/// What to do next.
pub enum Step {
    /// The fit is done.
    Done(FitResult),
    /// Press these points, then call [`next`] again.
    Evaluate(Vec<Press>),
}

/// The first granule seed of the `k`-th press on the fit's path (0 the start): the scene's
/// seed plus `k fills`, so that every press fills the die afresh. A round pools the maps of
/// several presses; with the same fills at each, their beds' own offsets would be common to
/// all of them and never average out (on the calibration scene they moved a recovered `c0`
/// by 9%).
pub fn seed_of(scene: &PressConfig, fills: usize, k: usize) -> u64 {
    scene
        .granules
        .seed
        .wrapping_add((k as u64).wrapping_mul(fills as u64))
}

type AnyError = Box<dyn std::error::Error>;

/// The largest coordinate distance between two points.
fn distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// The material of a point: the scene's with the point's values.
fn material_at(spec: &FitSpec, scene: &PressConfig, u: &[f64]) -> Material {
    let mut m = scene.material;
    for (p, v) in values(spec, u) {
        p.set(&mut m, v);
    }
    m
}

/// The pressed points of `path` within [`POOL_RADIUS`] of `anchor`, their materials and fills.
fn pool(
    spec: &FitSpec,
    scene: &PressConfig,
    cache: &Cache,
    path: &[Vec<f64>],
    anchor: &[f64],
) -> Vec<(Key, Material, Vec<CompactionCurve>)> {
    path.iter()
        .filter(|u| distance(u, anchor) <= POOL_RADIUS)
        .filter_map(|u| {
            let (_, fills) = cache.entries.get(&key(u))?;
            Some((key(u), material_at(spec, scene, u), fills.clone()))
        })
        .collect()
}

fn map_scene(scene: &PressConfig) -> MapScene<'_> {
    MapScene {
        settings: &scene.settings,
        radius_mapping: &scene.coupling.radius_mapping,
    }
}

fn references(pooled: &[(Key, Material, Vec<CompactionCurve>)]) -> Vec<Reference<'_>> {
    pooled
        .iter()
        .map(|(_, material, fills)| Reference { material, fills })
        .collect()
}

/// The next step of the fit: the next point to press, or the finished fit.
pub fn next(
    spec: &FitSpec,
    cache: &mut Cache,
    measured: &CompactionCurve,
    scene: &PressConfig,
    fills: usize,
) -> Result<Step, AnyError> {
    let u0 = start(spec);
    if !cache.contains(&u0) {
        return Ok(Step::Evaluate(vec![Press {
            u: u0,
            seed: seed_of(scene, fills, 0),
        }]));
    }
    let mut path = vec![u0];
    let mut rounds: Vec<Round> = Vec::new();
    let (fit, termination) = loop {
        let anchor = path[path.len() - 1].clone();
        let pooled = pool(spec, scene, cache, &path, &anchor);
        let keys: Vec<Key> = pooled.iter().map(|p| p.0.clone()).collect();
        let round = match cache.searches.get(&keys) {
            Some(r) => r.clone(),
            None => {
                let found = search(
                    measured,
                    &references(&pooled),
                    &scene.material,
                    map_scene(scene),
                    &spec.ranges,
                )?;
                let r = Round {
                    from: anchor.clone(),
                    pooled: pooled.len(),
                    best: found.coordinates,
                    map_rms: found.rms,
                    candidates: found.candidates,
                };
                cache.searches.insert(keys, r.clone());
                r
            }
        };
        let best = round.best.clone();
        rounds.push(round);
        let nearest = path
            .iter()
            .min_by(|a, b| distance(a, &best).total_cmp(&distance(b, &best)))
            .cloned()
            .expect("the path holds the start");
        let mut next_point = best.clone();
        if distance(&nearest, &best) <= SETTLED {
            let star = (0..best.len()).flat_map(|j| {
                [STAR_STEP, -STAR_STEP].map(|d| {
                    let mut u = nearest.clone();
                    u[j] += d;
                    u
                })
            });
            let mut unpressed = star.filter(|u| !path.iter().any(|p| distance(p, u) <= SETTLED));
            match unpressed.next() {
                Some(u) => next_point = u,
                None => {
                    break (
                        nearest,
                        format!(
                            "settled: round {}'s best lies within {SETTLED} of a pressed point, \
                             the star about it pressed",
                            rounds.len()
                        ),
                    );
                }
            }
        }
        if path.len() > spec.max_rounds {
            break (
                nearest,
                format!(
                    "stopped after {} presses past the start (--max-rounds): the last round's \
                     best still moved; the fit is the press nearest it",
                    spec.max_rounds
                ),
            );
        }
        if !cache.contains(&next_point) {
            return Ok(Step::Evaluate(vec![Press {
                u: next_point,
                seed: seed_of(scene, fills, path.len()),
            }]));
        }
        path.push(next_point);
    };
    let last = rounds.last().map(|r| distance(&r.best, &fit));
    let pooled = pool(spec, scene, cache, &path, &fit);
    let (_, fills) = cache
        .entries
        .get(&key(&fit))
        .ok_or("the fit's point has no evaluation")?;
    let r = residual_of_fills(measured, fills);
    let residuals: Vec<f64> = r
        .simulated
        .iter()
        .zip(measured.points())
        .map(|(s, m)| s - m.relative_density)
        .collect();
    let jacobian = mapped_jacobian(
        measured,
        &references(&pooled),
        &scene.material,
        map_scene(scene),
        &spec.parameters,
        &fit,
    )
    .map_err(|e: PowderError| e.to_string())?;
    Ok(Step::Done(FitResult {
        values: values(spec, &fit),
        rms: r.rms,
        used: path.iter().map(|u| key(u)).collect(),
        coordinates: fit,
        rounds,
        termination,
        last_move: last,
        uncertainty: uncertainty(&jacobian, &residuals),
    }))
}
