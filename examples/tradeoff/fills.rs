//! `--fills N`: the reference against chosen variants over N fills, compared on the means.

use indicatif::{ProgressBar, ProgressStyle};
use rapier_powder::curve::CompactionCurve;
use rapier_powder::press::{Press, PressConfig};
use rapier_powder::report::write_csv;
use serde::Serialize;

use crate::args::Args;
use crate::variants::variants;
use crate::{publish, scratch_dir};

/// What a `--fills` measure reads off one run's held points.
#[derive(Clone, Copy)]
pub enum Quantity {
    /// The pressure at this density, interpolated between two held points, MPa.
    PressureAt(f64),
    /// The pressure at this density off one `ln P - D` line through the held points with
    /// `FILL_FIT_RANGE.0 <= D <= FILL_FIT_RANGE.1`
    /// ([`CompactionCurve::pressure_at_density_fit`], as `tests/convergence.rs` reads its
    /// curve), MPa.
    PressureFitAt(f64),
    /// The density at this pressure (MPa), interpolated at its first crossing, as the study's
    /// `ΔD@P`.
    DensityAt(f64),
    /// The Heckel yield pressure of all the held points ([`CompactionCurve::heckel`]), MPa.
    HeckelPy,
}

/// What `--fills` compares: its CSV column and the quantity.
pub const FILL_MEASURES: [(&str, Quantity); 10] = [
    ("p_at_d0.6_mpa", Quantity::PressureAt(0.6)),
    ("p_at_d0.7_mpa", Quantity::PressureAt(0.7)),
    ("p_at_d0.8_mpa", Quantity::PressureAt(0.8)),
    ("p_fit_at_d0.7_mpa", Quantity::PressureFitAt(0.7)),
    ("p_fit_at_d0.8_mpa", Quantity::PressureFitAt(0.8)),
    ("d_at_25_mpa", Quantity::DensityAt(25.0)),
    ("d_at_50_mpa", Quantity::DensityAt(50.0)),
    ("d_at_100_mpa", Quantity::DensityAt(100.0)),
    ("d_at_200_mpa", Quantity::DensityAt(200.0)),
    ("heckel_py_mpa", Quantity::HeckelPy),
];
/// The held points the `--fills` line goes through: above the loose bed's rearrangement, up
/// to the stroke's end (D 0.84-0.91 on the study scene).
pub const FILL_FIT_RANGE: (f64, f64) = (0.6, 0.95);

/// The [`FILL_MEASURES`] of one run's held points; `None` where the curve does not reach the
/// density or pressure, or no Heckel window fits.
pub fn fill_measures(curve: &CompactionCurve) -> [Option<f64>; FILL_MEASURES.len()] {
    FILL_MEASURES.map(|(_, q)| match q {
        Quantity::PressureAt(d) => curve.pressure_at(d),
        Quantity::PressureFitAt(d) => curve.pressure_at_density_fit(d, FILL_FIT_RANGE),
        Quantity::DensityAt(p) => curve.density_at(p),
        Quantity::HeckelPy => curve.heckel().map(|h| h.yield_pressure_mpa),
    })
}

/// A held point of one fill's run.
#[derive(Serialize)]
pub struct FillCurvePoint {
    pub seed: u64,
    pub variant: &'static str,
    pub relative_density: f64,
    pub punch_pressure_mpa: f64,
}

/// Steps, the [`FILL_MEASURES`] and the held points of one run.
pub type FillRun = (usize, [Option<f64>; FILL_MEASURES.len()], CompactionCurve);

/// How one variant's mean over the fills differs from the reference's, for one measure.
pub struct MeanChange {
    pub fills: usize,
    pub reference: f64,
    pub other: f64,
    /// `100 (mean other / mean reference - 1)`, %.
    pub change: f64,
    /// Its standard error from the fills' paired differences, %.
    pub standard_error: f64,
    /// The paired differences' standard deviation over the mean reference, %.
    pub spread: f64,
}

/// The change of the mean over the fills where both runs define the measure (at least two).
pub fn mean_change(pairs: &[(f64, f64)]) -> Option<MeanChange> {
    if pairs.len() < 2 {
        return None;
    }
    let n = pairs.len() as f64;
    let mean = |f: &dyn Fn(&(f64, f64)) -> f64| pairs.iter().map(f).sum::<f64>() / n;
    let (reference, other) = (mean(&|p| p.0), mean(&|p| p.1));
    // The two runs of a fill share their bed: the standard error comes from the paired
    // differences.
    let mean_diff = other - reference;
    let var = pairs
        .iter()
        .map(|p| (p.1 - p.0 - mean_diff).powi(2))
        .sum::<f64>()
        / (n - 1.0);
    Some(MeanChange {
        fills: pairs.len(),
        reference,
        other,
        change: 100.0 * (other / reference - 1.0),
        standard_error: 100.0 * (var / n).sqrt() / reference,
        spread: 100.0 * var.sqrt() / reference,
    })
}

/// `--fills N`: `reference` and each of `--against` on N fills, the change of the mean of each
/// [`FILL_MEASURES`] with its standard error. A single fill's trajectory is chaotic (halving
/// the step gives another sequence of force-chain collapses), so the reference's convergence
/// is a statement about the mean over fills.
pub fn reference_over_fills(
    args: &Args,
    base: &PressConfig,
    fills: usize,
) -> Result<(), Box<dyn std::error::Error>> {
    if fills < 2 {
        return Err(format!(
            "--fills must be at least 2 (a standard error needs two), got {fills}"
        )
        .into());
    }
    let list = variants(base);
    let pick = |key: &str| {
        list.iter().find(|v| v.key == key.trim()).ok_or_else(|| {
            let keys: Vec<&str> = list.iter().map(|v| v.key).collect();
            format!("--against: no variant {key:?} (one of {})", keys.join(", "))
        })
    };
    // Index 0 is the reference, then `--against` in its order.
    let mut chosen = vec![pick("reference")?];
    for key in &args.against {
        let v = pick(key)?;
        if chosen.iter().any(|c| c.key == v.key) {
            return Err(format!("--against: {:?} is the reference or listed twice", v.key).into());
        }
        chosen.push(v);
    }
    if chosen.len() < 2 {
        return Err("--against: name at least one variant to compare with the reference".into());
    }
    let seeds: Vec<u64> = (0..fills as u64).map(|k| base.granules.seed + k).collect();
    // Every run's scene is checked before anything runs.
    let mut tasks = Vec::new();
    for &seed in &seeds {
        for v in &chosen {
            let mut c = base.clone();
            c.granules.seed = seed;
            (v.apply)(&mut c);
            c.validate()
                .map_err(|e| format!("{} seed {seed}: {e}", v.key))?;
            tasks.push(c);
        }
    }
    let bar = if args.quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(tasks.len() as u64)
    };
    bar.set_style(ProgressStyle::with_template(
        "{elapsed_precise} [{bar:30}] {pos}/{len} runs  {msg}",
    )?);
    let press_at = |c: &PressConfig| -> Result<FillRun, String> {
        let mut press = Press::new(c.clone()).map_err(|e| e.to_string())?;
        press.run(|_, _| {}).map_err(|e| e.to_string())?;
        let curve = CompactionCurve::from_rows(press.rows());
        Ok((press.steps(), fill_measures(&curve), curve))
    };
    // Two presses at a time (one per core of the development machine), each whole run on
    // one thread, so a fill's figures do not depend on the thread count.
    let next = std::sync::atomic::AtomicUsize::new(0);
    let slots: Vec<std::sync::Mutex<Option<Result<FillRun, String>>>> =
        tasks.iter().map(|_| std::sync::Mutex::new(None)).collect();
    std::thread::scope(|s| {
        for _ in 0..2 {
            s.spawn(|| {
                loop {
                    let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    let Some(c) = tasks.get(i) else { break };
                    let r = press_at(c);
                    let failed = r.is_err();
                    *slots[i].lock().expect("a result slot") = Some(r);
                    bar.inc(1);
                    if failed {
                        // The other worker stops at its next run.
                        next.store(tasks.len(), std::sync::atomic::Ordering::Relaxed);
                    }
                }
            });
        }
    });
    let mut results = Vec::with_capacity(tasks.len());
    for slot in slots {
        match slot.into_inner().expect("a result slot") {
            Some(r) => results.push(r?),
            None => return Err("a run did not finish".into()),
        }
    }
    bar.finish_and_clear();
    // One fill's runs, in `chosen`'s order.
    let per_fill: Vec<&[FillRun]> = results.chunks(chosen.len()).collect();

    let cell = |x: Option<f64>| x.map_or(String::new(), |x| x.to_string());
    let mut table = vec![
        ["seed", "variant", "steps"]
            .into_iter()
            .map(String::from)
            .chain(FILL_MEASURES.iter().map(|(name, _)| name.to_string()))
            .collect::<Vec<String>>(),
    ];
    let mut curves = Vec::new();
    for (seed, runs) in seeds.iter().zip(&per_fill) {
        for (v, (steps, measures, curve)) in chosen.iter().zip(runs.iter()) {
            table.push(
                [seed.to_string(), v.key.to_string(), steps.to_string()]
                    .into_iter()
                    .chain(measures.iter().map(|&m| cell(m)))
                    .collect(),
            );
            curves.extend(curve.points().iter().map(|p| FillCurvePoint {
                seed: *seed,
                variant: v.key,
                relative_density: p.relative_density,
                punch_pressure_mpa: p.pressure_mpa,
            }));
        }
    }

    let mean_steps = |k: usize| per_fill.iter().map(|r| r[k].0 as f64).sum::<f64>() / fills as f64;
    let mut md = format!(
        "# The reference over {fills} fills (seeds {}-{})\n\n`reference` ({:.0} steps a fill on \
         average): {}.\n",
        seeds[0],
        seeds[seeds.len() - 1],
        mean_steps(0),
        chosen[0].change,
    );
    for (k, v) in chosen.iter().enumerate().skip(1) {
        md.push_str(&format!(
            "\n## `{}` against `reference`\n\n`{}` ({:.0} steps a fill on average): {}.\n\n\
             | measure | fills | mean, reference | mean, `{}` | change of the mean | standard \
             error | fill to fill, paired (sd) |\n|---|---|---|---|---|---|---|\n",
            v.key,
            v.key,
            mean_steps(k),
            v.change,
            v.key
        ));
        for (m, (label, _)) in FILL_MEASURES.iter().enumerate() {
            let pairs: Vec<(f64, f64)> = per_fill
                .iter()
                .filter_map(|r| r[0].1[m].zip(r[k].1[m]))
                .collect();
            match mean_change(&pairs) {
                Some(c) => md.push_str(&format!(
                    "| {label} | {} | {:.4} | {:.4} | {:+.2}% | {:.2}% | {:.1}% |\n",
                    c.fills, c.reference, c.other, c.change, c.standard_error, c.spread
                )),
                None => md.push_str(&format!("| {label} | {} | | | | | |\n", pairs.len())),
            }
        }
    }
    let (lo, hi) = FILL_FIT_RANGE;
    md.push_str(&format!(
        "\nThe change of the mean is `100 (mean / mean of the reference - 1)` over the fills where \
         both runs define the measure; its standard error comes from the fills' paired \
         differences, whose standard deviation (over the reference's mean) is the last column. \
         `p_at` interpolates between two held points, `p_fit` reads one `ln P - D` line through \
         the held points with {lo} <= D <= {hi}, `d_at` interpolates the density at the first \
         held crossing of the pressure, `heckel_py` is the Heckel fit of all the held points.\n",
    ));
    let scratch = scratch_dir(&args.out);
    let _ = std::fs::remove_dir_all(&scratch);
    std::fs::create_dir_all(&scratch)?;
    let written = write_csv(&scratch.join("reference_fills.csv"), &table)
        .and_then(|()| write_csv(&scratch.join("reference_fills_curves.csv"), &curves))
        .map_err(|e| e.to_string())
        .and_then(|()| {
            std::fs::write(scratch.join("reference_fills.md"), &md).map_err(|e| e.to_string())
        });
    if let Err(e) = written {
        let _ = std::fs::remove_dir_all(&scratch);
        return Err(e.into());
    }
    publish(&scratch, &args.out)?;
    println!("{md}");
    println!("results in {}", args.out.display());
    Ok(())
}
