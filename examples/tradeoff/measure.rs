//! Running the variants and reading their held points: the converged compression rows, the
//! interpolation between them, the Heckel fit, the force kept over the dwell.

use std::time::Instant;

use indicatif::{ProgressBar, ProgressStyle};
use rapier_powder::press::{Phase, Press, PressConfig, PressOutcome, PressRow};
use rapier_powder::report::fits::{HeckelFit, heckel_fit_auto};

use crate::args::Args;
use crate::variants::Variant;
/// What one variant measured (its first run) and its wall times.
pub struct Measured {
    pub name: String,
    pub change: String,
    pub outcome: PressOutcome,
    pub rows: Vec<PressRow>,
    pub wall_s: Vec<f64>,
}

/// Runs every variant `--repeats` times, one press at a time, in rounds (all variants, then
/// all again), so a slow spell of the machine spreads over the variants instead of hitting
/// one.
pub fn measure_all(
    args: &Args,
    list: &[Variant],
    configs: &[PressConfig],
    notes: &mut Vec<String>,
) -> Result<Vec<Measured>, Box<dyn std::error::Error>> {
    let total = (list.len() * args.repeats) as u64;
    let bar = if args.quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(total)
    };
    bar.set_style(ProgressStyle::with_template(
        "{elapsed_precise} [{bar:30}] {pos}/{len} runs  {msg}",
    )?);
    let mut measured: Vec<Option<Measured>> = list.iter().map(|_| None).collect();
    for round in 0..args.repeats {
        for (i, (v, config)) in list.iter().zip(configs).enumerate() {
            let label = format!("{} (run {}/{})", v.name, round + 1, args.repeats);
            bar.set_message(label.clone());
            let started = Instant::now();
            let mut press = Press::new(config.clone()).map_err(|e| format!("{}: {e}", v.name))?;
            let outcome = press
                .run(|press, phase| {
                    if press.steps().is_multiple_of(1000) {
                        bar.set_message(format!("{label}: step {} {phase:?}", press.steps()));
                    }
                })
                .map_err(|e| format!("{}: {e}", v.name))?;
            let wall = started.elapsed().as_secs_f64();
            match &mut measured[i] {
                None => {
                    measured[i] = Some(Measured {
                        name: v.name.clone(),
                        change: v.change.clone(),
                        outcome,
                        rows: press.rows().to_vec(),
                        wall_s: vec![wall],
                    });
                }
                Some(m) => {
                    if m.outcome != outcome || m.rows.as_slice() != press.rows() {
                        notes.push(format!(
                            "{}: run {} differs from run 1 (the physics columns are run 1's)",
                            v.name,
                            round + 1
                        ));
                    }
                    m.wall_s.push(wall);
                }
            }
            bar.inc(1);
        }
    }
    bar.finish_and_clear();
    Ok(measured.into_iter().flatten().collect())
}

/// The converged compression points as `(D, P)`, in the order recorded.
pub fn converged(rows: &[PressRow]) -> Vec<(f64, f64)> {
    rows.iter()
        .filter(|r| r.phase == Phase::Compression && r.converged)
        .map(|r| (r.relative_density, r.punch_pressure_mpa))
        .collect()
}

/// Linear interpolation of `y` at `x` on the first segment of `points` that spans it.
pub fn interpolate(points: &[(f64, f64)], x: f64) -> Option<f64> {
    points.windows(2).find_map(|w| {
        let ((x0, y0), (x1, y1)) = (w[0], w[1]);
        (x0 <= x && x <= x1 && x1 > x0).then(|| y0 + (y1 - y0) * (x - x0) / (x1 - x0))
    })
}

/// Upper punch force at the end of the dwell over that at its start, %.
pub fn residual_force(rows: &[PressRow]) -> Option<f64> {
    // The compression's last row is its last converged point, measured with the punch at
    // rest the step before the dwell's first; the dwell ends with a forced row.
    let start = rows
        .iter()
        .rfind(|r| r.phase == Phase::Compression && r.converged)?;
    let end = rows.iter().rfind(|r| r.phase == Phase::Dwell)?;
    (start.upper_force_n > 0.0).then(|| 100.0 * end.upper_force_n / start.upper_force_n)
}

/// The Heckel fit of the converged points with `0 < P <= p_max` ([`heckel_of_curve`]).
pub fn heckel(rows: &[PressRow], p_max: f64) -> Option<HeckelFit> {
    heckel_of_curve(&converged(rows), p_max)
}

/// The Heckel fit of held points `(D, P)` with `0 < P <= p_max`.
pub fn heckel_of_curve(curve: &[(f64, f64)], p_max: f64) -> Option<HeckelFit> {
    let pd: Vec<(f64, f64)> = curve
        .iter()
        .filter(|&&(_, p)| p > 0.0 && p <= p_max)
        .map(|&(d, p)| (p, d))
        .collect();
    heckel_fit_auto(&pd)
}

pub fn median(xs: &[f64]) -> f64 {
    let mut v = xs.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}
