//! Running the variants, and what the table reads off a run besides its compaction curve: the
//! held rows, the force kept over the dwell, the median wall time.

use std::time::Instant;

use indicatif::{ProgressBar, ProgressStyle};
use rapier_powder::curve::CompactionCurve;
use rapier_powder::press::{Phase, Press, PressConfig, PressOutcome, PressRow};

use crate::args::Args;
use crate::variants::Variant;

/// What one variant measured (its first run) and its wall times.
pub struct Measured {
    pub name: String,
    pub change: String,
    pub outcome: PressOutcome,
    pub rows: Vec<PressRow>,
    /// The held points of `rows`.
    pub curve: CompactionCurve,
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
                        curve: CompactionCurve::from_rows(press.rows()),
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

/// The held rows (the compression's converged rows, the points of
/// [`CompactionCurve::from_rows`]) with every column the press records.
pub fn held_rows(rows: &[PressRow]) -> impl Iterator<Item = &PressRow> {
    rows.iter().filter(|r| r.is_held())
}

/// Upper punch force at the end of the dwell over that at its start, %.
pub fn residual_force(rows: &[PressRow]) -> Option<f64> {
    // The compression's last row is its last held point, measured with the punch at rest the
    // step before the dwell's first; the dwell ends with a forced row.
    let start = held_rows(rows).last()?;
    let end = rows.iter().rfind(|r| r.phase == Phase::Dwell)?;
    (start.upper_force_n > 0.0).then(|| 100.0 * end.upper_force_n / start.upper_force_n)
}

/// The median of `xs` (the mean of the middle two for an even count).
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
