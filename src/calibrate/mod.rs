//! Calibration against a measured in-die curve: the pieces a fit needs.
//!
//! A calibration moves a few material parameters until the press, run on a calibration scene,
//! reproduces a measured loading curve. This module holds what every route to that fit shares
//! (an in-process fit, jobs on a batch scheduler, a parameter sweep): the evaluation, the
//! residual, the search through the law ([`search`]), the uncertainty ([`uncertainty`]) and
//! the verdict; the rounds that drive them live with their driver (`examples/calibrate/`).
//!
//! | step | function | rule |
//! |---|---|---|
//! | read the measured curve | [`read_measured_csv`], [`measured_from_csv`] | columns `pressure_mpa,relative_density` (others ignored), at least [`MIN_MEASURED_POINTS`] rows, `0 < D < 1`, pressures positive and rising |
//! | the scene of one evaluation | [`evaluation_scene`] | the calibration scene with the parameters set, pressed to the measured curve's highest pressure |
//! | one press run | [`press_curve`] | its held points ([`CompactionCurve::from_rows`]) |
//! | one evaluation | [`press_fills`] | the scene pressed from `fills` fills ([`fill_scenes`]: granule seeds `seed`, `seed + 1`, ...), on rayon's threads |
//! | the fills' curve | [`fill_densities`] | at each measured pressure, the mean of the fills' densities and their spread |
//! | the residual | [`residual_of_fills`], [`residual`] (one fill) | `sqrt(mean (D_sim(P_i) - D_i)^2)` over the measured points, `D_sim` the fills' mean |
//! | the search | [`search::search`] | the measured curve through the law: pressed fills mapped onto every candidate of a grid over the plausible ranges ([`search::SearchRange`]) |
//! | what the curve determines | [`uncertainty::uncertainty`] | each coordinate's standard error and their correlation, `s^2 (J^T J)^-1` |
//! | the verdict | [`fit_verdict`] | converged when the residual is within [`CONVERGED_RESIDUAL_FACTOR`] of the fills' mean's own scatter and the last search's best lies within [`CONVERGED_SPAN`] of the fit |
//!
//! The simulated density of one fill at a measured pressure is read off its held points
//! ([`simulated_density_at`]): linear between them ([`CompactionCurve::density_at`]); below
//! the first held point or past the last it is held at that point's density, so the residual
//! stays finite and still grows as the curves part.
//!
//! Why fills: a small bed's held curve is one realisation of its fill. Its force chains form
//! and give way differently for another fill or for a change of the parameters in their last
//! bits, which moves single held points by a per cent or two in density at the same pressure;
//! a fit reading one fill stops wherever that scatter lets it. The mean over `N` fills
//! scatters about `1 / sqrt(N)` as much (docs/calibration.md has the calibration scene's
//! figures).
//!
//! ```
//! use rapier_powder::calibrate::{measured_from_csv, residual};
//! use rapier_powder::curve::CompactionCurve;
//! let measured = measured_from_csv(
//!     "pressure_mpa,relative_density\n25,0.6\n50,0.7\n100,0.8\n200,0.9\n".as_bytes(),
//!     "inline.csv",
//! )?;
//! let simulated = CompactionCurve::from_points([(10.0, 0.5), (100.0, 0.81), (300.0, 0.95)]);
//! let r = residual(&measured, &simulated);
//! assert_eq!(r.simulated.len(), 4);
//! assert!((r.simulated[2] - 0.81).abs() < 1e-12);
//! assert!(r.rms > 0.0 && r.max_abs <= 0.1);
//! # Ok::<(), rapier_powder::PowderError>(())
//! ```

use std::io::Read;
use std::path::Path;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::config::Material;
use crate::curve::CompactionCurve;
use crate::error::PowderError;
use crate::press::{Press, PressConfig};

pub mod search;
pub mod uncertainty;

/// The fewest measured points a calibration accepts: two parameters (three with `alpha_min`)
/// and one more to tell a fit from an interpolation.
pub const MIN_MEASURED_POINTS: usize = 4;

/// The columns a measured curve must have.
pub const MEASURED_COLUMNS: [&str; 2] = ["pressure_mpa", "relative_density"];

/// A material parameter a calibration can move.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Parameter {
    /// `compressibility` (`c0`), > 0.
    Compressibility,
    /// `hardening` (`h`), > 0.
    Hardening,
    /// `alpha_min`, in (0, 1).
    AlphaMin,
}

impl Parameter {
    /// The field's name in a material file.
    pub fn name(self) -> &'static str {
        match self {
            Parameter::Compressibility => "compressibility",
            Parameter::Hardening => "hardening",
            Parameter::AlphaMin => "alpha_min",
        }
    }

    /// The parameter's value in `material` (a missing `hardening` reads 0).
    pub fn get(self, material: &Material) -> f64 {
        match self {
            Parameter::Compressibility => material.compressibility,
            Parameter::Hardening => material.hardening.unwrap_or(0.0),
            Parameter::AlphaMin => material.alpha_min,
        }
    }

    /// The parameter's coordinate at `value`, the scale a search and a fit move it on:
    /// `ln value` for `compressibility` and `hardening` (positive and scale-like),
    /// `ln(value / (1 - value))` for `alpha_min` (in (0, 1)).
    pub fn coordinate(self, value: f64) -> f64 {
        match self {
            Parameter::AlphaMin => (value / (1.0 - value)).ln(),
            _ => value.ln(),
        }
    }

    /// The value at coordinate `u` (the inverse of [`Parameter::coordinate`]).
    pub fn value(self, u: f64) -> f64 {
        match self {
            Parameter::AlphaMin => 1.0 / (1.0 + (-u).exp()),
            _ => u.exp(),
        }
    }

    /// Sets the parameter in `material`.
    pub fn set(self, material: &mut Material, value: f64) {
        match self {
            Parameter::Compressibility => material.compressibility = value,
            Parameter::Hardening => material.hardening = Some(value),
            Parameter::AlphaMin => material.alpha_min = value,
        }
    }
}

/// Reads a measured loading curve from a CSV file ([`measured_from_csv`]).
pub fn read_measured_csv(path: impl AsRef<Path>) -> Result<CompactionCurve, PowderError> {
    let path = path.as_ref();
    let file = std::fs::File::open(path).map_err(|source| PowderError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    measured_from_csv(file, path)
}

/// Reads a measured loading curve: CSV with a header row holding the columns
/// [`MEASURED_COLUMNS`] (`pressure_mpa` in MPa, `relative_density` the solid fraction), in
/// any order among other columns, which are ignored; lines starting with `#` are comments.
///
/// Errors name the file, the row and the value: a missing column, a cell that is not a
/// number, a relative density outside (0, 1), a pressure that is not positive or does not
/// rise from the row before, a relative density below the row before's (a loading branch
/// densifies as its pressure rises; an equal one is kept), or fewer than
/// [`MIN_MEASURED_POINTS`] rows.
pub fn measured_from_csv(
    reader: impl Read,
    path: impl AsRef<Path>,
) -> Result<CompactionCurve, PowderError> {
    let path = path.as_ref();
    let bad = |line: Option<u64>, message: String| PowderError::Input {
        path: path.to_path_buf(),
        line,
        message,
    };
    let mut csv = csv::ReaderBuilder::new()
        .comment(Some(b'#'))
        .trim(csv::Trim::All)
        .from_reader(reader);
    let header = csv.headers().map_err(|e| bad(None, e.to_string()))?.clone();
    let mut columns = [0usize; 2];
    for (slot, name) in columns.iter_mut().zip(MEASURED_COLUMNS) {
        *slot = header.iter().position(|h| h == name).ok_or_else(|| {
            bad(
                Some(1),
                format!(
                    "no column `{name}` (the header has: {}); a measured curve needs the \
                     columns {}",
                    header.iter().collect::<Vec<_>>().join(","),
                    MEASURED_COLUMNS.join(",")
                ),
            )
        })?;
    }
    let mut points: Vec<(f64, f64)> = Vec::new();
    for record in csv.records() {
        let record = record.map_err(|e| bad(e.position().map(|p| p.line()), e.to_string()))?;
        let line = record.position().map(|p| p.line());
        let mut values = [0.0f64; 2];
        for ((value, &column), name) in values.iter_mut().zip(&columns).zip(MEASURED_COLUMNS) {
            let cell = record.get(column).unwrap_or("");
            *value = cell
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| bad(line, format!("{name} = `{cell}` is not a finite number")))?;
        }
        let [p, d] = values;
        let field = |name: &str| match line {
            Some(l) => format!("{} line {l}: {name}", path.display()),
            None => format!("{}: {name}", path.display()),
        };
        if !(d > 0.0 && d < 1.0) {
            return Err(PowderError::OutOfRange {
                field: field("relative_density").into(),
                value: d,
                allowed: "(0, 1)".into(),
            });
        }
        let floor = points.last().map_or(0.0, |&(p0, _)| p0);
        if p <= floor {
            return Err(PowderError::OutOfRange {
                field: field("pressure_mpa").into(),
                value: p,
                allowed: format!("({floor}, inf) MPa: the loading branch's pressures rise").into(),
            });
        }
        if let Some(&(p0, d0)) = points.last().filter(|&&(_, d0)| d < d0) {
            return Err(PowderError::OutOfRange {
                field: field("relative_density").into(),
                value: d,
                allowed: format!(
                    "[{d0}, 1) at {p} MPa: the row before reads {d0} at {p0} MPa, and a \
                     loading branch densifies as the pressure rises"
                )
                .into(),
            });
        }
        points.push((p, d));
    }
    if points.len() < MIN_MEASURED_POINTS {
        return Err(PowderError::OutOfRange {
            field: format!("{}: number of measured points", path.display()).into(),
            value: points.len() as f64,
            allowed: format!("[{MIN_MEASURED_POINTS}, inf)").into(),
        });
    }
    Ok(CompactionCurve::from_points(points))
}

/// The scene of one evaluation: `scene` with each `(parameter, value)` set in its material,
/// pressed to the measured curve's highest pressure (the last increment aims past it, so the
/// held points span the measured pressures), validated. The phases after the compression
/// (dwell, unloading, ejection, the diametral test) are off: the fit reads the loading
/// branch only, so any press scene (the default `assets/punch_press.ron` included) costs
/// its compression alone.
pub fn evaluation_scene(
    scene: &PressConfig,
    measured: &CompactionCurve,
    parameters: &[(Parameter, f64)],
) -> Result<PressConfig, PowderError> {
    let mut config = scene.clone();
    for &(parameter, value) in parameters {
        parameter.set(&mut config.material, value);
    }
    if let Some(last) = measured.last() {
        config.compression.target_pressure_mpa = last.pressure_mpa;
    }
    config.phases.dwell = false;
    config.phases.unloading = false;
    config.phases.ejection = false;
    config.phases.diametral = false;
    config.validate()?;
    Ok(config)
}

/// One evaluation: the press run on `config`, its held points.
pub fn press_curve(config: PressConfig) -> Result<CompactionCurve, PowderError> {
    let mut press = Press::new(config)?;
    press.run(|_, _| {})?;
    Ok(CompactionCurve::from_rows(press.rows()))
}

/// The most fills one evaluation accepts ([`fill_scenes`]).
pub const MAX_FILLS: usize = 256;

/// The fills of one evaluation: `config` once per granule seed `seed`, `seed + 1`, ...,
/// `seed + fills - 1` (wrapping), `seed` the config's own, so one fill is `config` itself.
/// `fills` must lie in `[1, MAX_FILLS]`.
pub fn fill_scenes(config: &PressConfig, fills: usize) -> Result<Vec<PressConfig>, PowderError> {
    if !(1..=MAX_FILLS).contains(&fills) {
        return Err(PowderError::OutOfRange {
            field: "fills".into(),
            value: fills as f64,
            allowed: format!("[1, {MAX_FILLS}]").into(),
        });
    }
    Ok((0..fills as u64)
        .map(|k| {
            let mut c = config.clone();
            c.granules.seed = config.granules.seed.wrapping_add(k);
            c
        })
        .collect())
}

/// One evaluation over `fills` fills ([`fill_scenes`]): each fill pressed ([`press_curve`]) on
/// rayon's threads, their held points in seed order. The fills are independent press runs, so
/// the result does not depend on the threads.
pub fn press_fills(
    config: &PressConfig,
    fills: usize,
) -> Result<Vec<CompactionCurve>, PowderError> {
    fill_scenes(config, fills)?
        .into_par_iter()
        .map(press_curve)
        .collect()
}

/// One fill's density at `pressure_mpa` (module docs: the rule at the ends); a curve without
/// held points reads density 0.
pub fn simulated_density_at(simulated: &CompactionCurve, pressure_mpa: f64) -> f64 {
    let p = pressure_mpa;
    let (Some(first), Some(last)) = (simulated.points().first(), simulated.last()) else {
        return 0.0;
    };
    if p <= first.pressure_mpa {
        return first.relative_density;
    }
    simulated.density_at(p).unwrap_or_else(|| {
        // Past the last held point, or in a scattered stretch that never spans `p`.
        let below = simulated
            .points()
            .iter()
            .filter(|h| h.pressure_mpa <= p)
            .max_by(|a, b| a.pressure_mpa.total_cmp(&b.pressure_mpa));
        below.unwrap_or(&last).relative_density
    })
}

/// The fills' densities at a list of pressures.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FillDensities {
    /// The mean over the fills of [`simulated_density_at`], at each pressure.
    pub mean: Vec<f64>,
    /// The fills' spread about it: their sample standard deviation (`n - 1`), 0 for one fill.
    pub spread: Vec<f64>,
}

/// The fills' mean density and spread at each of `pressures_mpa`. No fills read density 0.
pub fn fill_densities(pressures_mpa: &[f64], fills: &[CompactionCurve]) -> FillDensities {
    let n = fills.len();
    let (mean, spread) = pressures_mpa
        .iter()
        .map(|&p| {
            let d: Vec<f64> = fills.iter().map(|c| simulated_density_at(c, p)).collect();
            if n == 0 {
                return (0.0, 0.0);
            }
            let mean = d.iter().sum::<f64>() / n as f64;
            let spread = if n > 1 {
                (d.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (n - 1) as f64).sqrt()
            } else {
                0.0
            };
            (mean, spread)
        })
        .unzip();
    FillDensities { mean, spread }
}

/// How far a simulated curve is from the measured one.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Residual {
    /// Root mean square of `D_sim(P_i) - D_i` over the measured points (relative density).
    pub rms: f64,
    /// Largest `|D_sim(P_i) - D_i|` (relative density).
    pub max_abs: f64,
    /// `D_sim(P_i)` at each measured pressure, in the measured order: the fills' mean.
    pub simulated: Vec<f64>,
    /// The fills' spread at each measured pressure ([`FillDensities::spread`]).
    pub spread: Vec<f64>,
}

/// The residual of one fill's curve against `measured` ([`residual_of_fills`] with one fill).
pub fn residual(measured: &CompactionCurve, simulated: &CompactionCurve) -> Residual {
    residual_of_fills(measured, std::slice::from_ref(simulated))
}

/// The residual of the fills' mean curve against `measured` (module docs: the rule at the
/// ends).
pub fn residual_of_fills(measured: &CompactionCurve, fills: &[CompactionCurve]) -> Residual {
    let pressures: Vec<f64> = measured.points().iter().map(|m| m.pressure_mpa).collect();
    let FillDensities {
        mean: simulated,
        spread,
    } = fill_densities(&pressures, fills);
    let errors = measured
        .points()
        .iter()
        .zip(&simulated)
        .map(|(m, s)| s - m.relative_density);
    let (sum_sq, max_abs) = errors.fold((0.0, 0.0f64), |(s, m), e| (s + e * e, m.max(e.abs())));
    let n = measured.len().max(1) as f64;
    Residual {
        rms: (sum_sq / n).sqrt(),
        max_abs,
        simulated,
        spread,
    }
}

/// A fit has converged only when its residual's rms is at most this many times the scatter
/// of the fills' mean (`fill_spread_rms / sqrt(fills)`): the curve a perfect material would
/// leave, within twice its noise.
pub const CONVERGED_RESIDUAL_FACTOR: f64 = 2.0;

/// A fit has converged only when its last search's best lies within this of the fit's point
/// in every coordinate (`ln c0`, `ln h`, `logit alpha_min`): 0.05, 5% in the parameters.
pub const CONVERGED_SPAN: f64 = 0.05;

/// How a fit ended: converged, or stopped, with why and what to try.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FitVerdict {
    /// Whether both rules of [`fit_verdict`] hold.
    pub converged: bool,
    /// One line: what the rules found.
    pub reason: String,
    /// What to try when it did not converge.
    pub advice: Option<String>,
    /// The scatter of the fills' mean, `fill_spread_rms / sqrt(fills)` (relative density;
    /// `None` with one fill, whose scatter the fit cannot know).
    pub noise_rms: Option<f64>,
    /// How far the last search's best lies from the fit, largest over the coordinates (`None`
    /// for a start pressed alone).
    pub span: Option<f64>,
}

/// The verdict on a fit whose residual is `residual_rms`, whose fills (`fills` of them)
/// spread by `fill_spread_rms` about their mean at the fit, and whose last search's best lies
/// `span` from it in its coordinates (`None`: no fit was run). Converged needs both rules:
/// `residual_rms <= CONVERGED_RESIDUAL_FACTOR fill_spread_rms / sqrt(fills)` and
/// `span <= CONVERGED_SPAN`.
pub fn fit_verdict(
    residual_rms: f64,
    fill_spread_rms: f64,
    fills: usize,
    span: Option<f64>,
) -> FitVerdict {
    let noise = (fills > 1).then(|| fill_spread_rms / (fills as f64).sqrt());
    let stopped = |reason: String, advice: &str| FitVerdict {
        converged: false,
        reason,
        advice: Some(advice.to_string()),
        noise_rms: noise,
        span,
    };
    let Some(span_value) = span else {
        return stopped(
            "not fitted: the start pressed alone".into(),
            "run without --press-only to fit",
        );
    };
    let Some(noise_value) = noise else {
        return stopped(
            format!(
                "unknown: residual rms {residual_rms:.4} against one fill, whose scatter the fit cannot know"
            ),
            "fit the mean of 2 fills or more (--fills 4)",
        );
    };
    let within_noise = residual_rms <= CONVERGED_RESIDUAL_FACTOR * noise_value;
    if !within_noise {
        return stopped(
            format!(
                "did not fit: residual rms {residual_rms:.4} is {:.1} times the fills' mean's scatter {noise_value:.4} (at most {CONVERGED_RESIDUAL_FACTOR})",
                residual_rms / noise_value
            ),
            "the model may not follow this curve: try another use_hardening model or fit \
             alpha_min too (--fit alpha_min); if a parameter ended at its range's end, widen \
             the range (--range); a measured curve that scatters by more than the fills needs \
             more measured points, not more fills",
        );
    }
    let settled = span_value <= CONVERGED_SPAN;
    if !settled {
        return stopped(
            format!(
                "stopped before the parameters settled: the last search's best lies {span_value:.3} from the fit in its coordinates (at most {CONVERGED_SPAN}), the residual rms {residual_rms:.4} within the fills' scatter"
            ),
            "the search was still moving: raise --max-rounds, or add fills (--fills) so that \
             each press scatters less",
        );
    }
    FitVerdict {
        converged: true,
        reason: format!(
            "converged: residual rms {residual_rms:.4} within {CONVERGED_RESIDUAL_FACTOR} times the fills' mean's scatter {noise_value:.4}, the last search's best within {span_value:.3} of the fit"
        ),
        advice: None,
        noise_rms: noise,
        span,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_fit_converges_only_within_the_fills_scatter_and_a_small_span() {
        // The recovery of docs/calibration.md: rms 0.0056, 4 fills spreading 0.0093.
        let v = fit_verdict(0.0056, 0.0093, 4, Some(0.02));
        assert!(v.converged, "{v:?}");
        assert_eq!(v.advice, None);
        assert!((v.noise_rms.unwrap() - 0.00465).abs() < 1e-12);
        // A curve the fit did not reach: rms 0.026 against the same noise.
        let v = fit_verdict(0.026, 0.009, 4, Some(0.01));
        assert!(!v.converged);
        assert!(v.reason.starts_with("did not fit"), "{}", v.reason);
        assert!(v.reason.contains("5.8 times"), "{}", v.reason);
        // Within the noise but the simplex still wide.
        let v = fit_verdict(0.005, 0.009, 4, Some(0.2));
        assert!(!v.converged);
        assert!(v.reason.starts_with("stopped before"), "{}", v.reason);
        // The bounds themselves pass; NaN fails.
        assert!(fit_verdict(0.009, 0.009, 4, Some(CONVERGED_SPAN)).converged);
        assert!(!fit_verdict(f64::NAN, 0.009, 4, Some(0.0)).converged);
        assert!(!fit_verdict(0.001, 0.009, 4, Some(f64::NAN)).converged);
        // One fill: its scatter is unknown; no fit: not fitted.
        let v = fit_verdict(0.001, 0.0, 1, Some(0.0));
        assert!(!v.converged && v.noise_rms.is_none(), "{v:?}");
        let v = fit_verdict(0.001, 0.009, 4, None);
        assert!(!v.converged && v.reason.starts_with("not fitted"), "{v:?}");
    }

    fn read(text: &str) -> Result<CompactionCurve, PowderError> {
        measured_from_csv(text.as_bytes(), "m.csv")
    }

    #[test]
    fn extra_columns_comments_and_any_order_are_read() {
        let c = read(
            "# a comment\nnote,relative_density,pressure_mpa\na,0.5,10\nb,0.6,20\nc,0.7,40\nd,0.8,80\n",
        )
        .unwrap();
        assert_eq!(
            c.pairs(),
            vec![(10.0, 0.5), (20.0, 0.6), (40.0, 0.7), (80.0, 0.8)]
        );
    }

    #[test]
    fn bad_files_name_the_problem() {
        let e = read("pressure,relative_density\n1,0.5\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("no column `pressure_mpa`"), "{e}");
        let e = read("pressure_mpa,relative_density\n10,0.5\n20,1.2\n")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("line 3: relative_density = 1.2") && e.contains("(0, 1)"),
            "{e}"
        );
        let e = read("pressure_mpa,relative_density\n10,0.5\n20,0.6\n30,0.7\n")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("number of measured points = 3") && e.contains("[4, inf)"),
            "{e}"
        );
        let e = read("pressure_mpa,relative_density\n10,0.5\n5,0.6\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("pressure_mpa = 5"), "{e}");
        // A falling density (the issue's 0.79 at 100 MPa, then 0.75 at 150) names its line.
        let e = read("pressure_mpa,relative_density\n50,0.70\n100,0.79\n150,0.75\n200,0.85\n")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("line 4: relative_density = 0.75") && e.contains("0.79 at 100 MPa"),
            "{e}"
        );
        // An equal density is kept (a plateau within the measurement's rounding).
        assert!(
            read("pressure_mpa,relative_density\n50,0.7\n100,0.8\n150,0.8\n200,0.85\n").is_ok()
        );
        let e = read("pressure_mpa,relative_density\n10,x\n")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("relative_density = `x` is not a finite number"),
            "{e}"
        );
    }

    #[test]
    fn the_residual_holds_the_ends() {
        let measured = CompactionCurve::from_points([(5.0, 0.4), (50.0, 0.7), (500.0, 0.95)]);
        let simulated = CompactionCurve::from_points([(10.0, 0.5), (100.0, 0.8)]);
        let r = residual(&measured, &simulated);
        // 0.5 held below 10 MPa, 0.5 + 0.3 x 40 / 90 at 50, 0.8 held past 100.
        let mid = 0.5 + 0.3 * 40.0 / 90.0;
        assert_eq!(r.simulated[0], 0.5);
        assert!((r.simulated[1] - mid).abs() < 1e-12);
        assert_eq!(r.simulated[2], 0.8);
        let e = [0.1, mid - 0.7, -0.15];
        let rms = (e.iter().map(|x| x * x).sum::<f64>() / 3.0).sqrt();
        assert!((r.rms - rms).abs() < 1e-12 && (r.max_abs - 0.15).abs() < 1e-12);
        assert_eq!(r.spread, vec![0.0; 3]);
    }

    #[test]
    fn fills_are_averaged_at_each_measured_pressure() {
        let measured = CompactionCurve::from_points([(10.0, 0.5), (20.0, 0.6), (40.0, 0.7)]);
        let a = CompactionCurve::from_points([(10.0, 0.50), (20.0, 0.62), (40.0, 0.70)]);
        let b = CompactionCurve::from_points([(10.0, 0.52), (30.0, 0.66), (40.0, 0.74)]);
        let r = residual_of_fills(&measured, &[a, b]);
        // b at 20 MPa: 0.52 + 0.14 / 2.
        let mean = [0.51, 0.5 * (0.62 + 0.59), 0.72];
        let sd = [0.02, 0.03, 0.04].map(|d: f64| d / 2f64.sqrt());
        for i in 0..3 {
            assert!((r.simulated[i] - mean[i]).abs() < 1e-12, "{r:?}");
            assert!((r.spread[i] - sd[i]).abs() < 1e-12, "{r:?}");
        }
        let e = [0.01, mean[1] - 0.6, 0.02];
        let rms = (e.iter().map(|x| x * x).sum::<f64>() / 3.0).sqrt();
        assert!((r.rms - rms).abs() < 1e-12 && (r.max_abs - 0.02).abs() < 1e-12);
    }

    #[test]
    fn fills_take_consecutive_seeds_and_a_count_in_range() {
        let mut config = PressConfig::default();
        config.granules.seed = 7;
        let scenes = fill_scenes(&config, 3).unwrap();
        let seeds: Vec<u64> = scenes.iter().map(|c| c.granules.seed).collect();
        assert_eq!(seeds, vec![7, 8, 9]);
        assert_eq!(scenes[0], config);
        for bad in [0, MAX_FILLS + 1] {
            let e = fill_scenes(&config, bad).unwrap_err().to_string();
            assert!(
                e.contains(&format!("fills = {bad} is out of range")) && e.contains("[1, 256]"),
                "{e}"
            );
        }
    }
}
