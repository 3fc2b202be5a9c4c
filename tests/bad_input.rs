//! Bad input: malformed or out-of-range scene files, out-of-range scene fields, bad
//! fix lines and scenes whose granules do not fit the die each give one clear error naming
//! the field (or the line and column of the file), and the example writes no output that
//! could pass for a result.
//!
//! Scene fixtures are under `tests/bad/press/`, each with the header of `tests/bad/`:
//!
//! ```text
//! // variant: Ron | OutOfRange | MissingField
//! // error: <text the error's message contains>
//! ```
//!
//! (The material and settings fixtures directly under `tests/bad/` are checked by
//! `tests/assets.rs`; the fix-command parser's common errors by `tests/fix_command.rs`.)
#![cfg(feature = "report")]

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

use rapier_powder::press::{Loading, Press, PressConfig, SizeDistribution};
use rapier_powder::{FixCommandError, PowderError, RadiusMapping, Settings};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The value of the `// key: value` header line of a fixture, if it has one.
fn header<'a>(text: &'a str, key: &str) -> Option<&'a str> {
    let prefix = format!("// {key}: ");
    text.lines()
        .find_map(|l| l.strip_prefix(&prefix))
        .map(str::trim)
}

/// A scene fixture: its path, the error variant and the text its message contains.
struct Fixture {
    path: PathBuf,
    variant: String,
    error: String,
}

/// Every `.ron` file of `tests/bad/press/`, sorted (at least one).
fn press_fixtures() -> Vec<Fixture> {
    let dir = root().join("tests/bad/press");
    let mut paths: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|entry| entry.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "ron"))
        .collect();
    paths.sort();
    assert!(!paths.is_empty());
    paths
        .into_iter()
        .map(|path| {
            let text = std::fs::read_to_string(&path).unwrap();
            let name = path.display().to_string();
            Fixture {
                variant: header(&text, "variant").expect(&name).to_string(),
                error: header(&text, "error").expect(&name).to_string(),
                path,
            }
        })
        .collect()
}

/// The variant's name, and for a RON error that the message names the file.
fn variant_of(e: &PowderError, path: &Path) -> &'static str {
    match e {
        PowderError::Ron { path: p, .. } => {
            assert_eq!(p.as_deref(), Some(path), "the error names the file");
            "Ron"
        }
        PowderError::OutOfRange { .. } => "OutOfRange",
        PowderError::MissingField { .. } => "MissingField",
        other => panic!("{}: unexpected {other:?}", path.display()),
    }
}

#[test]
fn every_bad_scene_fixture_fails_with_its_error() {
    for f in press_fixtures() {
        let name = f.path.file_name().unwrap().to_string_lossy();
        let e = PressConfig::from_ron_file(&f.path).expect_err(&name);
        assert_eq!(variant_of(&e, &f.path), f.variant, "{name}: {e}");
        let msg = e.to_string();
        assert!(
            msg.contains(&f.error),
            "{name}: `{msg}` does not contain `{}`",
            f.error
        );
        // One error, on one line; a RON error starts with the file and its line:column.
        assert!(!msg.contains('\n'), "{name}: {msg}");
        if f.variant == "Ron" {
            let prefix = format!("{}: ", f.path.display());
            let rest = msg.strip_prefix(&prefix).unwrap_or_else(|| panic!("{msg}"));
            // `line:column` or `line:column-line:column`
            let (line, rest) = rest.split_once(':').unwrap_or_default();
            let column: String = rest.chars().take_while(char::is_ascii_digit).collect();
            assert!(
                line.parse::<u32>().is_ok() && !column.is_empty(),
                "{name}: no line:column in `{msg}`"
            );
        }
    }
}

// ---------------------------------------------------------------------------------------
// Every range check of a scene.
// ---------------------------------------------------------------------------------------

/// A valid small scene (300 granules in a 5 mm bore, as in `tests/press.rs`).
fn small() -> PressConfig {
    let mut c = PressConfig::from_ron_file(root().join("assets/punch_press.ron")).unwrap();
    c.granules.count = 300;
    c.die.bore_diameter_mm = 5.0;
    c.die.height_mm = 12.0;
    c
}

#[test]
fn every_out_of_range_scene_field_is_named_with_its_value_and_range() {
    small().validate().expect("the base scene is valid");
    type Edit = fn(&mut PressConfig);
    let cases: Vec<(Edit, &str, f64, &str)> = vec![
        (
            |c| c.die.bore_diameter_mm = 0.0,
            "die.bore_diameter_mm",
            0.0,
            "(0, inf)",
        ),
        (
            |c| c.die.height_mm = -1.0,
            "die.height_mm",
            -1.0,
            "(0, inf)",
        ),
        (
            |c| c.die.feed_frame_mm = -1.0,
            "die.feed_frame_mm",
            -1.0,
            "[0, inf)",
        ),
        (
            |c| c.die.excluded_layer_radii = 0.6,
            "die.excluded_layer_radii",
            0.6,
            "[0, 0.5]",
        ),
        (
            |c| c.die.excluded_layer_radii = -0.1,
            "die.excluded_layer_radii",
            -0.1,
            "[0, 0.5]",
        ),
        (
            |c| c.die.wall_segments = 11,
            "die.wall_segments",
            11.0,
            "[12, 1024]",
        ),
        (
            |c| c.die.wall_segments = 1025,
            "die.wall_segments",
            1025.0,
            "[12, 1024]",
        ),
        (
            |c| c.granules.count = 1_000_001,
            "granules.count",
            1_000_001.0,
            "[1, 1000000]",
        ),
        (
            |c| c.granules.mean_radius_mm = f64::NAN,
            "granules.mean_radius_mm",
            f64::NAN,
            "(0, inf)",
        ),
        (
            |c| c.granules.size = SizeDistribution::Uniform { spread: 1.0 },
            "granules.size.spread",
            1.0,
            "[0, 1)",
        ),
        (
            |c| c.granules.size = SizeDistribution::Uniform { spread: -0.1 },
            "granules.size.spread",
            -0.1,
            "[0, 1)",
        ),
        (
            |c| c.granules.size = SizeDistribution::Fractions(vec![]),
            "granules.size.fractions (count)",
            0.0,
            "[1, inf)",
        ),
        (
            |c| c.granules.size = SizeDistribution::Fractions(vec![(0.3, 1.0), (0.0, 1.0)]),
            "granules.size.fractions radius_mm",
            0.0,
            "(0, inf)",
        ),
        (
            |c| c.granules.size = SizeDistribution::Fractions(vec![(0.3, -1.0)]),
            "granules.size.fractions fraction",
            -1.0,
            "[0, inf)",
        ),
        (
            |c| c.granules.size = SizeDistribution::Fractions(vec![(0.3, 0.0), (0.2, 0.0)]),
            "granules.size.fractions (sum)",
            0.0,
            "(0, inf)",
        ),
        (
            |c| c.friction.granule_granule = -0.1,
            "friction.granule_granule",
            -0.1,
            "[0, inf)",
        ),
        (
            |c| c.friction.granule_wall = f64::INFINITY,
            "friction.granule_wall",
            f64::INFINITY,
            "[0, inf)",
        ),
        (
            |c| c.numerics.substeps = 65,
            "numerics.substeps",
            65.0,
            "[1, 64]",
        ),
        (
            |c| c.numerics.pgs_iterations = 0,
            "numerics.pgs_iterations",
            0.0,
            "[1, 64]",
        ),
        (
            |c| c.numerics.contact_frequency_hz = 0.0,
            "numerics.contact_frequency_hz",
            0.0,
            "(0, inf)",
        ),
        (
            |c| c.numerics.contact_damping_ratio = -1.0,
            "numerics.contact_damping_ratio",
            -1.0,
            "(0, inf)",
        ),
        (
            |c| c.compression.loading = Loading::Force { ramp_s: 0.0 },
            "compression.loading.ramp_s",
            0.0,
            "(0, inf)",
        ),
        (
            |c| c.compression.target_pressure_mpa = -200.0,
            "compression.target_pressure_mpa",
            -200.0,
            "(0, inf)",
        ),
        (
            |c| c.compression.target_relative_density = 0.0,
            "compression.target_relative_density",
            0.0,
            "(0, 1]",
        ),
        (
            |c| c.compression.target_relative_density = 1.01,
            "compression.target_relative_density",
            1.01,
            "(0, 1]",
        ),
        (
            |c| c.compression.increment_strain = 0.0,
            "compression.increment_strain",
            0.0,
            "(0, 0.5)",
        ),
        (
            |c| c.compression.increment_heckel = -0.1,
            "compression.increment_heckel",
            -0.1,
            "[0, 1]",
        ),
        (
            |c| c.compression.increment_heckel = 1.5,
            "compression.increment_heckel",
            1.5,
            "[0, 1]",
        ),
        (
            |c| c.compression.loading = Loading::StrainRate { per_s: 0.0 },
            "compression.loading.per_s",
            0.0,
            "(0, inf)",
        ),
        (
            |c| c.phases.unloading_speed_mm_per_s = 0.0,
            "phases.unloading_speed_mm_per_s",
            0.0,
            "(0, inf)",
        ),
        (
            |c| c.phases.ejection_accel_steps = 100_001,
            "phases.ejection_accel_steps",
            100_001.0,
            "[0, 100000]",
        ),
        (|c| c.record_every = 0, "record_every", 0.0, "[1, inf)"),
        (
            |c| c.compression.max_steps = 0,
            "compression.max_steps",
            0.0,
            "[1, inf)",
        ),
        (
            |c| c.coupling.stiffness_scale = -1.0,
            "coupling.stiffness_scale",
            -1.0,
            "(0, inf)",
        ),
        (
            |c| c.coupling.resize_tolerance = -1e-4,
            "coupling.resize_tolerance",
            -1e-4,
            "[0, inf)",
        ),
        (
            |c| c.coupling.relief_factor = 0.0,
            "coupling.relief_factor",
            0.0,
            "(0, 1]",
        ),
        (
            |c| c.coupling.relief_factor = 1.5,
            "coupling.relief_factor",
            1.5,
            "(0, 1]",
        ),
        (
            |c| c.coupling.max_overlap_warning = 0.0,
            "coupling.max_overlap_warning",
            0.0,
            "(0, inf)",
        ),
        (
            |c| c.coupling.radius_mapping = RadiusMapping::Jammed { phi_jam: 0.0 },
            "coupling.radius_mapping.phi_jam",
            0.0,
            "(0, 1)",
        ),
        (
            |c| c.coupling.radius_mapping = RadiusMapping::Exponent(-1.0),
            "coupling.radius_mapping.beta",
            -1.0,
            "[0, inf)",
        ),
    ];
    for (edit, field, value, allowed) in cases {
        let mut c = small();
        edit(&mut c);
        let e = Press::new(c)
            .err()
            .unwrap_or_else(|| panic!("{field} accepted"));
        common::assert_out_of_range_error(&e, field, value, allowed);
        assert_eq!(
            e.to_string(),
            format!("{field} = {value} is out of range: allowed {allowed}")
        );
    }
}

#[test]
fn a_scene_that_does_not_fit_reports_the_fields_own_value_and_the_limit() {
    let base = || PressConfig::from_ron_file(root().join("assets/punch_press.ron")).unwrap();
    let out_of_range = |c: PressConfig| match c.validate().unwrap_err() {
        PowderError::OutOfRange {
            field,
            value,
            allowed,
        } => (field, value, allowed),
        other => panic!("{other:?}"),
    };
    // The loose column: the default scene fills from a 9 mm feed frame over its 7 mm die, so
    // the frame is the wall that is short; without a frame, the die.
    let mut c = base();
    c.granules.count = 20_000;
    let (field, value, allowed) = out_of_range(c);
    assert!(field.starts_with("die.feed_frame_mm"), "{field}");
    assert_eq!(value, 9.0, "{field} = {value}: the frame is 9 mm high");
    let mut c = base();
    c.granules.count = 20_000;
    c.die.feed_frame_mm = 0.0;
    let (field, value, _) = out_of_range(c);
    assert!(field.starts_with("die.height_mm"), "{field}");
    assert_eq!(value, 7.0, "{field} = {value}: the die is 7 mm high");
    // The column's limit for the frame is what the die leaves to it.
    let (needed, _) = common::range_ends(&allowed);
    assert!(needed > 9.0, "{allowed}");
    // The settled bed: a frame tall enough for the column, a die too low for the bed.
    let mut c = base();
    c.die.height_mm = 4.0;
    c.die.feed_frame_mm = 20.0;
    let (field, value, _) = out_of_range(c);
    assert!(
        field.starts_with("die.height_mm") && field.contains("settled bed"),
        "{field}"
    );
    assert_eq!(value, 4.0);
    let mut c = base();
    c.granules.count = 300;
    let (field, value, _) = out_of_range(c);
    assert!(field.starts_with("granules.count"), "{field}");
    assert_eq!(value, 300.0, "{field} = {value}: the count is 300");
    let mut c = base();
    c.granules.mean_radius_mm = 3.0;
    let (field, _, allowed) = out_of_range(c);
    // the limit for a 10 mm bore: 0.8 x 5 mm = 4 mm
    assert!(allowed.contains('4'), "{field}: allowed {allowed}");
}

// ---------------------------------------------------------------------------------------
// Fix lines: the cases `tests/fix_command.rs` does not have.
// ---------------------------------------------------------------------------------------

/// The fix-command error of `line` and its message (one line).
fn fix_error(line: &str) -> (FixCommandError, String) {
    match Settings::from_fix_command(line) {
        Err(e @ PowderError::FixCommand(_)) => {
            let message = e.to_string();
            assert!(!message.contains('\n'), "{message}");
            let PowderError::FixCommand(inner) = e else {
                unreachable!()
            };
            (inner, message)
        }
        other => panic!("`{line}`: expected a fix command error, got {other:?}"),
    }
}

fn bad_value(keyword: &str, value: &str, expected: &'static str) -> FixCommandError {
    FixCommandError::BadValue {
        keyword: keyword.into(),
        value: value.into(),
        expected,
    }
}

const TIME: &str = "a time >= 0 (s)";
const FLAG: &str = "yes or no";
const MODEL: &str = "yes, no, base, exponent or exponential";

#[test]
fn a_value_left_out_mid_line_names_the_keyword_that_lost_it() {
    // The next keyword is read as the missing value: the error names the keyword whose value
    // is missing, and shows what stood in its place.
    let (e, msg) =
        fix_error("fix powder all powder/update alpha_relaxation_time use_hardening yes");
    assert_eq!(e, bad_value("alpha_relaxation_time", "use_hardening", TIME));
    assert!(
        msg.contains("keyword `alpha_relaxation_time` has bad value `use_hardening`"),
        "{msg}"
    );
    let (e, _) = fix_error("slow_compression elastic_dilation yes");
    assert_eq!(e, bad_value("slow_compression", "elastic_dilation", FLAG));
    let (e, _) = fix_error("use_hardening non_linear yes");
    assert_eq!(e, bad_value("use_hardening", "non_linear", MODEL));
    // values of another keyword's kind
    let (e, _) = fix_error("use_hardening 0.5");
    assert_eq!(e, bad_value("use_hardening", "0.5", MODEL));
    let (e, _) = fix_error("alpha_relaxation_time yes");
    assert_eq!(e, bad_value("alpha_relaxation_time", "yes", TIME));
}

#[test]
fn the_first_bad_pair_of_a_long_script_is_named() {
    // A misspelt keyword after good pairs: that one is named, not its neighbours.
    let (e, msg) = fix_error(
        "fix powder all powder/update use_hardening yes non_linear yes slow_compresion yes \
         elastic_dilation yes",
    );
    assert!(
        matches!(&e, FixCommandError::UnknownKeyword { keyword, .. } if keyword == "slow_compresion"),
        "{e:?}"
    );
    assert!(msg.contains("unknown keyword `slow_compresion`"), "{msg}");
    // A bad value on the third line of a continued script.
    let (e, _) = fix_error(
        "fix powder all powder/update &\n  alpha_relaxation_time 0.5 &\n  use_hardening maybe &\n  \
         non_linear yes",
    );
    assert_eq!(e, bad_value("use_hardening", "maybe", MODEL));
    // A `&` in the middle of a line is not a continuation: it is a token, and named.
    let (e, msg) = fix_error("alpha_relaxation_time 0.5 & pressure_avg_time 0.01");
    assert!(
        matches!(&e, FixCommandError::UnknownKeyword { keyword, .. } if keyword == "&"),
        "{e:?}"
    );
    assert!(msg.contains("unknown keyword `&`"), "{msg}");
    // The style in the keywords' place, without the `fix ID group` prefix.
    let (e, _) = fix_error("powder/update alpha_relaxation_time 0.5");
    assert!(
        matches!(&e, FixCommandError::UnknownKeyword { keyword, .. } if keyword == "powder/update"),
        "{e:?}"
    );
}

#[test]
fn numbers_a_time_does_not_take() {
    for value in ["0,5", "1e400", "infinity", "-inf", "0x10", "1_000", "½"] {
        let (e, msg) = fix_error(&format!("pressure_avg_time {value}"));
        assert_eq!(e, bad_value("pressure_avg_time", value, TIME), "{value}");
        assert!(msg.contains(&format!("bad value `{value}`")), "{msg}");
    }
}

// ---------------------------------------------------------------------------------------
// The example end to end: one error on stderr, exit status 2, nothing written.
// ---------------------------------------------------------------------------------------

/// The built `punch_press` example (built on first use when a filtered `cargo test` did not
/// build the examples), as `tests/press.rs` finds it.
fn example() -> &'static Path {
    static EXE: OnceLock<PathBuf> = OnceLock::new();
    EXE.get_or_init(|| {
        let exe = std::env::current_exe()
            .unwrap()
            .parent()
            .and_then(|p| p.parent())
            .map(|p| {
                p.join("examples")
                    .join(format!("punch_press{}", std::env::consts::EXE_SUFFIX))
            })
            .unwrap();
        if !exe.exists() {
            let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
            let built = Command::new(cargo)
                .args(["build", "--example", "punch_press"])
                .status()
                .unwrap();
            assert!(built.success() && exe.exists(), "{} missing", exe.display());
        }
        exe
    })
}

/// A fresh, empty scratch folder for one test.
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("rapier_powder_bad_{}_{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Runs the example with `args` and `--out <dir>/out` (the out folder created beforehand,
/// empty); asserts it failed with status 2 and wrote nothing there nor in its scratch
/// folder; returns stderr.
fn run_failing(dir: &Path, args: &[&std::ffi::OsStr]) -> String {
    let out = dir.join("out");
    std::fs::create_dir_all(&out).unwrap();
    let o: Output = Command::new(example())
        .arg("--quiet")
        .args(args)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(o.status.code(), Some(2), "{args:?}: {stderr}");
    assert!(
        o.stdout.is_empty(),
        "{args:?}: {}",
        String::from_utf8_lossy(&o.stdout)
    );
    let written: Vec<_> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert!(written.is_empty(), "{args:?}: wrote {written:?}");
    assert!(!out.join("compaction.csv").exists() && !out.join("summary.json").exists());
    assert!(
        !dir.join(".out.partial").exists(),
        "{args:?}: scratch folder left"
    );
    stderr
}

#[test]
fn the_example_refuses_every_bad_scene_fixture_and_writes_nothing() {
    let dir = scratch("fixtures");
    for f in press_fixtures() {
        let stderr = run_failing(&dir, &["--config".as_ref(), f.path.as_os_str()]);
        let name = f.path.file_name().unwrap().to_string_lossy();
        // One error line, prefixed with the program's name.
        assert_eq!(stderr.lines().count(), 1, "{name}: {stderr}");
        assert!(stderr.starts_with("punch_press: "), "{name}: {stderr}");
        assert!(stderr.contains(&f.error), "{name}: {stderr}");
        if f.variant == "Ron" {
            assert!(
                stderr.contains(&f.path.display().to_string()),
                "{name}: {stderr}"
            );
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_example_refuses_bad_command_lines_and_writes_nothing() {
    let dir = scratch("args");
    let scene = root().join("assets/punch_press.ron");
    let scene = scene.as_os_str();

    // --granules scales the scene to the count, which is validated like the scene's.
    let e = run_failing(
        &dir,
        &[
            "--config".as_ref(),
            scene,
            "--granules".as_ref(),
            "0".as_ref(),
        ],
    );
    // Refused with the counts the scene scales to: the fewest (found by bisection on
    // validation) is well above 0, and the message says what the scaled scene failed on.
    let fewest = |e: &str| -> usize {
        e.split("allowed [")
            .nth(1)
            .and_then(|rest| rest.split(',').next())
            .and_then(|n| n.parse().ok())
            .unwrap_or_else(|| panic!("no allowed range in {e}"))
    };
    assert!(
        e.contains("--granules 0: granules.count (the scene scaled to it")
            && e.contains("= 0 is out of range")
            && e.contains(", 1000000] for this scene")
            && e.contains("fails on granules.count = 0"),
        "{e}"
    );
    assert!(fewest(&e) > 100, "{e}");
    let e = run_failing(
        &dir,
        &[
            "--config".as_ref(),
            scene,
            "--granules".as_ref(),
            "5".as_ref(),
        ],
    );
    // Five granules scale the bore below the granules' size: refused, naming the flag, the
    // count's range for this scene and the field the scaled scene fails on.
    assert!(
        e.contains("--granules 5: granules.count")
            && e.contains("= 5 is out of range")
            && e.contains("fails on granules.mean_radius_mm"),
        "{e}"
    );
    assert!(fewest(&e) > 5, "{e}");
    // --vtk-every 0 would never write a snapshot.
    let e = run_failing(
        &dir,
        &[
            "--config".as_ref(),
            scene,
            "--vtk-every".as_ref(),
            "0".as_ref(),
        ],
    );
    assert!(e.contains("--vtk-every must be at least 1"), "{e}");
    // A scene file that does not exist: named.
    let missing = dir.join("no_such_scene.ron");
    let e = run_failing(&dir, &["--config".as_ref(), missing.as_os_str()]);
    assert!(e.contains(&missing.display().to_string()), "{e}");
    assert_eq!(e.lines().count(), 1, "{e}");
    // The argument parser's own errors name the option.
    let e = run_failing(&dir, &["--granules".as_ref(), "many".as_ref()]);
    assert!(e.contains("--granules") && e.contains("many"), "{e}");
    let e = run_failing(&dir, &["--scene".as_ref(), scene]);
    assert!(e.contains("--scene"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_failed_run_leaves_an_earlier_result_alone() {
    // A result folder from an earlier run stays as it was: a refused scene neither deletes
    // nor overwrites it, nor adds to it.
    let dir = scratch("earlier");
    let out = dir.join("out");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("summary.json"), "{\"earlier\": true}").unwrap();
    let bad = root().join("tests/bad/press/press_substeps_zero.ron");
    let o = Command::new(example())
        .arg("--quiet")
        .arg("--config")
        .arg(&bad)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let names: Vec<_> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names, ["summary.json"]);
    assert_eq!(
        std::fs::read_to_string(out.join("summary.json")).unwrap(),
        "{\"earlier\": true}"
    );
    assert!(!dir.join(".out.partial").exists());
    let _ = std::fs::remove_dir_all(&dir);
}
