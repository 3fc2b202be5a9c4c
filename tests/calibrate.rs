//! The calibrate example (`examples/calibrate/`), end to end:
//! - recovery: the default MCC material (c0 689, h 6.49) pressed on the calibration scene from
//!   the default number of fills gives their mean curve at 12 pressures from 5 to 200 MPa;
//!   calibrated from that curve with the same fills, starting 14% and 10% off, in 10
//!   Nelder-Mead iterations, the fit finds c0 and h within 10% and the curve within 0.01 in
//!   relative density (rms; the mean of the fills scatters by about 0.005 between
//!   neighbouring parameter sets);
//! - jobs: `--emit-jobs`, the manifest run by a shell loop, `--collect` until it finishes,
//!   give the same fit, bit for bit, as the fit in-process one evaluation at a time (on the
//!   curve's points up to 60 MPa, a short stroke, two fills a job and two iterations: the
//!   route is what is checked);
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

/// The pressures of the measured curve, MPa.
const PRESSURES: [f64; 12] = [
    5.0, 10.0, 20.0, 30.0, 45.0, 60.0, 80.0, 100.0, 125.0, 150.0, 175.0, 200.0,
];

/// The scene's own material pressed to 200 MPa from the calibration's default fills, read the
/// way a calibration reads an evaluation: the fills' mean density at each of [`PRESSURES`].
fn truth() -> &'static CompactionCurve {
    static CURVE: OnceLock<CompactionCurve> = OnceLock::new();
    CURVE.get_or_init(|| {
        let mut config = scene();
        config.compression.target_pressure_mpa = 200.0;
        let fills = press_fills(&config, app::DEFAULT_FILLS).unwrap();
        let d = fill_densities(&PRESSURES, &fills);
        println!(
            "truth, {} fills: D {:.4?}, spread {:.4?}",
            fills.len(),
            d.mean,
            d.spread
        );
        CompactionCurve::from_points(PRESSURES.into_iter().zip(d.mean))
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

#[test]
fn a_pressed_material_is_recovered_from_its_own_curve() {
    let dir = out_dir("calibrate_recovery");
    let measured = dir.join("measured.csv");
    write_measured(&measured, &truth().pairs());
    let start = start_material(&dir, 592.5, 5.84);
    let out = dir.join("fit");
    let a = args(&[
        "--measured",
        measured.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--material",
        start.to_str().unwrap(),
        "--max-iters",
        "10",
        "--quiet",
    ]);
    app::run(&a).unwrap();

    let fitted = Material::from_ron_file(out.join("material.ron")).unwrap();
    let truth_material = scene().material;
    let c0 = fitted.compressibility / truth_material.compressibility - 1.0;
    let h = fitted.hardening.unwrap() / truth_material.hardening.unwrap() - 1.0;
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    println!(
        "c0 {:.1} ({:+.1}%), h {:.3} ({:+.1}%), {summary}",
        fitted.compressibility,
        100.0 * c0,
        fitted.hardening.unwrap(),
        100.0 * h
    );
    assert!(c0.abs() < 0.1, "c0 off by {:.1}%", 100.0 * c0);
    assert!(h.abs() < 0.1, "h off by {:.1}%", 100.0 * h);
    let rms = summary["residual_rms"].as_f64().unwrap();
    assert!(rms < 0.01, "the curve is off by {rms} rms");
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

    // fit.csv: one row per measured point, the measured column as read.
    let fit = std::fs::read_to_string(out.join("fit.csv")).unwrap();
    let mut lines = fit.lines();
    assert_eq!(
        lines.next(),
        Some("pressure_mpa,measured_relative_density,simulated_relative_density,simulated_spread")
    );
    assert_eq!(lines.count(), truth().len());
    assert!(out.join("fit.png").exists());
}

/// The manifest's command: `CALIBRATE_JOB_ARGS` holds the arguments a manifest line gave.
/// A fit that ends far from the curve (one iteration from MCC towards a curve denser at 5 MPa
/// than MCC at 100) says it did not fit, with what to try, however its optimiser stopped.
#[test]
fn a_fit_far_from_its_curve_says_it_did_not_fit() {
    let dir = out_dir("calibrate_no_fit");
    let measured = dir.join("measured.csv");
    write_measured(
        &measured,
        &[(5.0, 0.90), (10.0, 0.91), (20.0, 0.92), (40.0, 0.93)],
    );
    let out = dir.join("fit");
    app::run(&args(&[
        "--measured",
        measured.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--max-iters",
        "1",
        "--fills",
        "2",
        "--quiet",
    ]))
    .unwrap();
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let verdict = &summary["verdict"];
    assert_eq!(verdict["converged"].as_bool(), Some(false), "{verdict}");
    let reason = verdict["reason"].as_str().unwrap();
    assert!(reason.starts_with("did not fit"), "{reason}");
    assert!(verdict["advice"].as_str().unwrap().contains("--material"));
    let rms = summary["residual_rms"].as_f64().unwrap();
    assert!(
        rms > rapier_powder::calibrate::CONVERGED_RESIDUAL_FACTOR
            * verdict["noise_rms"].as_f64().unwrap()
    );
}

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
        "--max-iters",
        "2",
        "--fills",
        "2",
        "--quiet",
    ];

    // In-process, one evaluation at a time (no speculation; the jobs speculate, two
    // a round).
    let in_process = dir.join("in_process");
    let mut list = common.to_vec();
    list.extend(["--out", in_process.to_str().unwrap(), "--batch", "1"]);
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
    list.extend(["--emit-jobs", jobs_dir.to_str().unwrap(), "--batch", "2"]);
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
        &fit::values(&calibration.spec, &fit::simplex(&calibration.spec)[0]),
    )
    .unwrap();
    assert_eq!(job, expected);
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
    let e = run(&["--step", "0"]);
    assert!(e.contains("--step = 0 is out of range"), "{e}");
    let e = run(&["--max-iters", "0"]);
    assert!(e.contains("--max-iters = 0 is out of range"), "{e}");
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
