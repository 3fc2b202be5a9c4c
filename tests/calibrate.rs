//! The calibrate example (`examples/calibrate/`), end to end:
//! - recovery from the default start (MCC, c0 689, h 6.49) of three materials far from it
//!   (softer: c0 2000, h 5; harder: c0 200, h 6; more strongly hardening: c0 1500, h 10),
//!   each synthesised on the calibration scene from [`MEASURED_FILLS`] fills with granule seeds
//!   the calibration does not use (101 on), read at 12 pressures from 5 MPa to 200 MPa (or the
//!   fills' last held pressure): the fit finds c0 and h within 10% and the curve within 0.01 in
//!   relative density (rms), and its summary carries the verdict, each parameter's standard
//!   error and their correlation;
//! - a curve no model follows (a jump in density between two pressures) gets the verdict "did
//!   not fit";
//! - jobs: `--emit-jobs`, the manifest run by a shell loop, `--collect` until it finishes,
//!   give the same fit, bit for bit, as the fit in-process (on the curve's points up to 60 MPa,
//!   a short stroke, two fills a job and two rounds: the route is what is checked);
//! - bad arguments are errors naming the argument.
//!
//! The manifest's commands run this test binary's `job_runner` (through a small shell script
//! that passes the command's arguments on), since a test cannot count on the example's
//! executable being built; it runs the example's own `--run-job`.
// With `f64`, Rapier's `Real` is `f64` and the casts to it are no-ops.
#![cfg_attr(feature = "f64", allow(clippy::unnecessary_cast))]

#[allow(dead_code)]
#[path = "../examples/calibrate/app.rs"]
mod app;
#[allow(dead_code)]
#[path = "../examples/calibrate/fit.rs"]
mod fit;
#[allow(dead_code)]
#[path = "../examples/calibrate/jobs.rs"]
mod jobs;
#[allow(dead_code)]
#[path = "../examples/calibrate/output.rs"]
mod output;

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use clap::Parser;
use rapier_powder::Material;
use rapier_powder::calibrate::{evaluation_scene, fill_densities, press_fills};
use rapier_powder::curve::CompactionCurve;
use rapier_powder::press::PressConfig;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn out_dir(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn scene() -> PressConfig {
    PressConfig::from_ron_file(root().join("assets/calibration_scene.ron")).unwrap()
}

/// Fills the measured curves are the mean of: a measured curve is a large tablet's, far less
/// noisy than one fill of the calibration scene (whose spread is 0.009-0.015 in relative
/// density).
const MEASURED_FILLS: usize = 16;

/// The first granule seed of the measured curves' fills: the calibration's are 1 to 4.
const MEASURED_SEED: u64 = 101;

/// `(c0, h)` pressed on the calibration scene from `fills` fills (seeds from
/// [`MEASURED_SEED`]), their mean density at 12 pressures evenly spaced in `ln P` from 5 MPa to
/// 200 MPa or the lowest last held pressure of the fills, if lower.
fn synthesise(c0: f64, h: f64, fills: usize) -> CompactionCurve {
    let mut config = scene();
    config.material.compressibility = c0;
    config.material.hardening = Some(h);
    config.granules.seed = MEASURED_SEED;
    config.compression.target_pressure_mpa = 200.0;
    let fills = press_fills(&config, fills).unwrap();
    let top = fills
        .iter()
        .filter_map(|c| c.last().map(|p| p.pressure_mpa))
        .fold(200.0, f64::min);
    let pressures: Vec<f64> = (0..12)
        .map(|k| 5.0 * (top / 5.0f64).powf(k as f64 / 11.0))
        .collect();
    let d = fill_densities(&pressures, &fills);
    println!(
        "c0 {c0}, h {h}, {} fills: P {pressures:.1?}, D {:.4?}, spread {:.4?}",
        fills.len(),
        d.mean,
        d.spread
    );
    CompactionCurve::from_points(pressures.into_iter().zip(d.mean))
}

/// The scene's own material (MCC) from the calibration's default number of fills: the jobs
/// test's curve (the route is what it checks, not the fit).
fn truth() -> &'static CompactionCurve {
    static CURVE: OnceLock<CompactionCurve> = OnceLock::new();
    CURVE.get_or_init(|| {
        let m = scene().material;
        synthesise(m.compressibility, m.hardening.unwrap(), app::DEFAULT_FILLS)
    })
}

fn write_measured(path: &Path, points: &[(f64, f64)]) {
    let mut text = String::from(
        "# the calibration scene's fills, their mean density\npressure_mpa,relative_density\n",
    );
    for (p, d) in points {
        text.push_str(&format!("{p:?},{d:?}\n"));
    }
    std::fs::write(path, text).unwrap();
}

fn start_material(dir: &Path, c0: f64, h: f64) -> PathBuf {
    let mut m = scene().material;
    m.compressibility = c0;
    m.hardening = Some(h);
    let path = dir.join("start.ron");
    std::fs::write(
        &path,
        ron::ser::to_string_pretty(&m, ron::ser::PrettyConfig::default()).unwrap(),
    )
    .unwrap();
    path
}

fn args(list: &[&str]) -> app::Args {
    app::Args::try_parse_from(std::iter::once("calibrate").chain(list.iter().copied())).unwrap()
}

/// Calibrates from the defaults against the curve of (c0, h) and checks the recovery.
fn recover(name: &str, c0: f64, h: f64) {
    let dir = out_dir(&format!("calibrate_recovery_{name}"));
    let measured = dir.join("measured.csv");
    let curve = synthesise(c0, h, MEASURED_FILLS);
    write_measured(&measured, &curve.pairs());
    let out = dir.join("fit");
    app::run(&args(&[
        "--measured",
        measured.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]))
    .unwrap();

    let fitted = Material::from_ron_file(out.join("material.ron")).unwrap();
    let dc0 = fitted.compressibility / c0 - 1.0;
    let dh = fitted.hardening.unwrap() / h - 1.0;
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    println!(
        "{name}: c0 {:.1} ({:+.1}%), h {:.3} ({:+.1}%), {summary:#}",
        fitted.compressibility,
        100.0 * dc0,
        fitted.hardening.unwrap(),
        100.0 * dh
    );
    assert!(dc0.abs() < 0.1, "{name}: c0 off by {:.1}%", 100.0 * dc0);
    assert!(dh.abs() < 0.1, "{name}: h off by {:.1}%", 100.0 * dh);
    let rms = summary["residual_rms"].as_f64().unwrap();
    assert!(rms < 0.01, "{name}: the curve is off by {rms} rms");
    assert_eq!(summary["fills"].as_u64(), Some(app::DEFAULT_FILLS as u64));
    assert_eq!(
        summary["press_runs"].as_u64(),
        Some(app::DEFAULT_FILLS as u64 * summary["evaluations"].as_u64().unwrap())
    );
    // The fills scatter: a spread of 0 would mean one fill pressed N times.
    let spread = summary["fill_spread_rms"].as_f64().unwrap();
    assert!(spread > 1e-4 && spread < 0.03, "fill spread {spread}");
    // The verdict follows its two rules from the summary's own figures.
    let verdict = &summary["verdict"];
    let noise = spread / (app::DEFAULT_FILLS as f64).sqrt();
    assert!((verdict["noise_rms"].as_f64().unwrap() - noise).abs() < 1e-12);
    let span = verdict["span"].as_f64().expect("a fit ran");
    let converged = rms <= rapier_powder::calibrate::CONVERGED_RESIDUAL_FACTOR * noise
        && span <= rapier_powder::calibrate::CONVERGED_SPAN;
    assert_eq!(verdict["converged"].as_bool(), Some(converged), "{verdict}");
    assert_eq!(verdict["advice"].is_null(), converged, "{verdict}");
    // Each parameter's standard error, its interval about the value, and the correlation.
    let parameters = summary["parameters"].as_array().unwrap();
    assert_eq!(parameters.len(), 2);
    for p in parameters {
        let e = p["standard_error"].as_f64().expect("a standard error");
        assert!(e > 0.0 && e < 0.5, "{p}");
        let lo = p["interval"][0].as_f64().unwrap();
        let hi = p["interval"][1].as_f64().unwrap();
        let v = p["value"].as_f64().unwrap();
        assert!(lo < v && v < hi, "{p}");
    }
    let rho = summary["correlation"][0][1].as_f64().unwrap();
    assert!(rho.abs() <= 1.0 && summary["correlation"][1][0].as_f64() == Some(rho));

    // fit.csv: one row per measured point, the measured column as read; evaluations.csv:
    // every press and every search candidate.
    let fit = std::fs::read_to_string(out.join("fit.csv")).unwrap();
    let mut lines = fit.lines();
    assert_eq!(
        lines.next(),
        Some("pressure_mpa,measured_relative_density,simulated_relative_density,simulated_spread")
    );
    assert_eq!(lines.count(), curve.len());
    assert!(out.join("fit.png").exists());
    let evaluations = std::fs::read_to_string(out.join("evaluations.csv")).unwrap();
    let presses = evaluations
        .lines()
        .filter(|l| l.starts_with("press,"))
        .count();
    let searched = evaluations
        .lines()
        .filter(|l| l.starts_with("search,"))
        .count();
    assert_eq!(Some(presses as u64), summary["evaluations"].as_u64());
    assert_eq!(Some(searched as u64), summary["search_candidates"].as_u64());
}

#[test]
fn a_softer_material_is_recovered_from_the_default_start() {
    recover("softer", 2000.0, 5.0);
}

#[test]
fn a_harder_material_is_recovered_from_the_default_start() {
    recover("harder", 200.0, 6.0);
}

#[test]
fn a_more_strongly_hardening_material_is_recovered_from_the_default_start() {
    recover("hardening", 1500.0, 10.0);
}

/// A curve no model follows (a jump of 0.33 in density between 40 and 60 MPa, flat on either
/// side) says it did not fit, with what to try.
#[test]
fn a_curve_no_model_follows_says_it_did_not_fit() {
    let dir = out_dir("calibrate_no_fit");
    let measured = dir.join("measured.csv");
    write_measured(
        &measured,
        &[
            (5.0, 0.45),
            (20.0, 0.46),
            (40.0, 0.47),
            (60.0, 0.80),
            (80.0, 0.81),
            (100.0, 0.82),
        ],
    );
    let out = dir.join("fit");
    app::run(&args(&[
        "--measured",
        measured.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--max-rounds",
        "2",
        "--fills",
        "2",
        "--quiet",
    ]))
    .unwrap();
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    println!("{summary:#}");
    let verdict = &summary["verdict"];
    assert_eq!(verdict["converged"].as_bool(), Some(false), "{verdict}");
    let reason = verdict["reason"].as_str().unwrap();
    assert!(reason.starts_with("did not fit"), "{reason}");
    assert!(
        verdict["advice"]
            .as_str()
            .unwrap()
            .contains("use_hardening")
    );
    let rms = summary["residual_rms"].as_f64().unwrap();
    assert!(
        rms > rapier_powder::calibrate::CONVERGED_RESIDUAL_FACTOR
            * verdict["noise_rms"].as_f64().unwrap()
    );
}

/// The manifest's command: `CALIBRATE_JOB_ARGS` holds the arguments a manifest line gave.
#[test]
#[ignore = "run by the jobs test's manifest, not on its own"]
fn job_runner() {
    let Ok(line) = std::env::var("CALIBRATE_JOB_ARGS") else {
        return;
    };
    let words: Vec<&str> = line.split_whitespace().collect();
    app::run(&args(&words)).unwrap();
}

#[test]
fn emitted_jobs_run_by_a_shell_loop_collect_to_the_in_process_fit() {
    let dir = out_dir("calibrate_jobs");
    // The curve's points up to 60 MPa: a short stroke.
    let points: Vec<(f64, f64)> = truth()
        .pairs()
        .into_iter()
        .filter(|&(p, _)| p <= 60.0)
        .collect();
    assert!(points.len() >= 4, "{points:?}");
    let measured = dir.join("measured.csv");
    write_measured(&measured, &points);
    let start = start_material(&dir, 592.5, 5.84);
    let common = [
        "--measured",
        measured.to_str().unwrap(),
        "--material",
        start.to_str().unwrap(),
        "--max-rounds",
        "2",
        "--fills",
        "2",
        "--quiet",
    ];

    let in_process = dir.join("in_process");
    let mut list = common.to_vec();
    list.extend(["--out", in_process.to_str().unwrap()]);
    app::run(&args(&list)).unwrap();

    // Jobs: emit, run the manifest with a shell loop, collect, until the fit is written.
    let jobs_dir = dir.join("jobs");
    let runner = dir.join("runner.sh");
    std::fs::write(
        &runner,
        format!(
            "#!/bin/sh\nCALIBRATE_JOB_ARGS=\"$*\" exec '{}' --exact job_runner --ignored --quiet --test-threads 1 > /dev/null\n",
            std::env::current_exe().unwrap().display()
        ),
    )
    .unwrap();
    let runner = format!("sh '{}'", runner.display());
    let mut list = common.to_vec();
    list.extend(["--emit-jobs", jobs_dir.to_str().unwrap()]);
    let calibration = app::setup(&args(&list)).unwrap();
    jobs::create(&jobs_dir, &calibration).unwrap();
    let collected = dir.join("collected");
    let mut rounds = 0;
    loop {
        app::collect(&jobs_dir, Some(collected.clone()), &runner, true).unwrap();
        if collected.join("summary.json").exists() {
            break;
        }
        rounds += 1;
        assert!(rounds < 20, "the jobs never finished");
        let status = std::process::Command::new("sh")
            .arg("-c")
            .arg("while IFS= read -r cmd; do sh -c \"$cmd\" || exit 1; done < manifest.txt")
            .current_dir(&jobs_dir)
            .status()
            .unwrap();
        assert!(status.success());
    }
    let read = |dir: &Path, file: &str| std::fs::read_to_string(dir.join(file)).unwrap();
    assert_eq!(read(&collected, "fit.csv"), read(&in_process, "fit.csv"));
    let params = |dir: &Path| -> serde_json::Value {
        serde_json::from_str::<serde_json::Value>(&read(dir, "summary.json")).unwrap()["parameters"]
            .clone()
    };
    assert_eq!(params(&collected), params(&in_process));
    assert_eq!(
        read(&collected, "evaluations.csv"),
        read(&in_process, "evaluations.csv")
    );
    println!(
        "{rounds} rounds of jobs, {} evaluations; in-process {}",
        read(&collected, "evaluations.csv").lines().count() - 1,
        read(&in_process, "evaluations.csv").lines().count() - 1
    );

    // A job's scene file is a press scene of its own, the point's material in it.
    let job = PressConfig::from_ron_file(jobs_dir.join("jobs/0000.ron")).unwrap();
    let expected = evaluation_scene(
        &calibration.scene,
        &calibration.measured_curve(),
        &fit::values(&calibration.spec, &fit::start(&calibration.spec)),
    )
    .unwrap();
    assert_eq!(job, expected);
    // The next press fills the die afresh: its seeds follow the start's two.
    let second = PressConfig::from_ron_file(jobs_dir.join("jobs/0001.ron")).unwrap();
    assert_eq!(second.granules.seed, calibration.scene.granules.seed + 2);
    // Its result holds both fills: the scene's seed and the next.
    let result = read(&jobs_dir, "results/0000.csv");
    let seeds: std::collections::BTreeSet<&str> = result
        .lines()
        .skip(1)
        .filter_map(|l| l.split(',').next())
        .collect();
    let first = calibration.scene.granules.seed;
    let want: std::collections::BTreeSet<String> =
        [first, first + 1].iter().map(u64::to_string).collect();
    assert_eq!(
        seeds
            .into_iter()
            .map(String::from)
            .collect::<std::collections::BTreeSet<_>>(),
        want
    );
}

#[test]
fn bad_input_is_an_error_naming_it() {
    let dir = out_dir("calibrate_bad");
    let measured = dir.join("few.csv");
    write_measured(&measured, &[(10.0, 0.5), (20.0, 0.6), (40.0, 0.7)]);
    let run = |extra: &[&str]| -> String {
        let mut list = vec!["--measured", measured.to_str().unwrap(), "--out", "unused"];
        list.extend(extra);
        app::run(&args(&list)).unwrap_err().to_string()
    };
    let e = run(&[]);
    assert!(e.contains("number of measured points = 3"), "{e}");
    let measured = dir.join("four.csv");
    write_measured(
        &measured,
        &[(10.0, 0.5), (20.0, 0.6), (40.0, 0.7), (80.0, 0.8)],
    );
    let run = |extra: &[&str]| -> String {
        let mut list = vec!["--measured", measured.to_str().unwrap(), "--out", "unused"];
        list.extend(extra);
        app::run(&args(&list)).unwrap_err().to_string()
    };
    let e = run(&["--max-rounds", "0"]);
    assert!(e.contains("--max-rounds = 0 is out of range"), "{e}");
    let e = run(&["--range", "hardening=2"]);
    assert!(e.contains("--range hardening=2: no `:`"), "{e}");
    let e = run(&["--range", "hardness=1:2"]);
    assert!(e.contains("the name is not compressibility"), "{e}");
    let e = run(&["--range", "hardening=3:1"]);
    assert!(
        e.contains("search range of hardening") && e.contains("3"),
        "{e}"
    );
    let e = run(&["--range", "alpha_min=0.3:0.7"]);
    assert!(e.contains("alpha_min is not fitted"), "{e}");
    let e = run(&["--fills", "0"]);
    assert!(
        e.contains("--fills = 0 is out of range: allowed [1, 256]"),
        "{e}"
    );
    let e = app::run(&args(&[
        "--run-job",
        "unused.ron",
        "--result",
        "unused.csv",
        "--fills",
        "300",
    ]))
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("--fills = 300 is out of range: allowed [1, 256]"),
        "{e}"
    );
    let no_columns = dir.join("columns.csv");
    std::fs::write(&no_columns, "p,d\n10,0.5\n").unwrap();
    let e = app::run(&args(&[
        "--measured",
        no_columns.to_str().unwrap(),
        "--out",
        "unused",
    ]))
    .unwrap_err()
    .to_string();
    assert!(e.contains("no column `pressure_mpa`"), "{e}");
    assert!(!Path::new("unused").exists());
    // The spelling of the extra parameter.
    let a = args(&["--measured", "m.csv", "--out", "o", "--fit", "alpha_min"]);
    assert_eq!(a.fit, vec![app::Extra::AlphaMin]);
}
