//! The `fix ID group powder/update keyword value ...` parser ([`Settings::from_fix_command`]).
//!
//! The manual page's two example lines, every keyword and value, the script syntax
//! (`#` comments, `&` continuation, a line of pairs without the `fix` prefix), the round trip
//! through [`Settings::to_fix_command`], and every bad line with its error variant and
//! message.

use rapier_powder::{FixCommandError, Hardening, PowderError, Settings};

/// The manual page's second example line.
const MANUAL_EXAMPLE: &str = "fix powder all powder/update alpha_relaxation_time 0.5 \
                              pressure_avg_time 0.01 use_hardening yes elastic_dilation yes \
                              non_linear yes";

fn parse(line: &str) -> Settings {
    Settings::from_fix_command(line).unwrap_or_else(|e| panic!("`{line}`: {e}"))
}

fn fix_error(line: &str) -> (FixCommandError, String) {
    match Settings::from_fix_command(line) {
        Err(e @ PowderError::FixCommand(_)) => {
            let message = e.to_string();
            let PowderError::FixCommand(inner) = e else {
                unreachable!()
            };
            (inner, message)
        }
        other => panic!("`{line}`: expected a fix command error, got {other:?}"),
    }
}

#[test]
fn manual_first_example_is_the_defaults() {
    let s = parse("fix powder all powder/update");
    assert_eq!(s, Settings::default());
    // the manual page's defaults: 0.01 s, 0.01 s, no, no (and our no, no)
    assert_eq!(s.alpha_relaxation_time, 0.01);
    assert_eq!(s.pressure_avg_time, 0.01);
    assert_eq!(s.use_hardening, Hardening::No);
    assert!(!s.slow_compression && !s.elastic_dilation && !s.non_linear);
}

#[test]
fn manual_second_example() {
    let s = parse(MANUAL_EXAMPLE);
    assert_eq!(
        s,
        Settings {
            alpha_relaxation_time: 0.5,
            pressure_avg_time: 0.01,
            use_hardening: Hardening::Base,
            slow_compression: false,
            elastic_dilation: true,
            non_linear: true,
        }
    );
}

#[test]
fn the_fix_id_and_group_are_free() {
    let s = parse("fix compact granules powder/update slow_compression yes");
    assert!(s.slow_compression);
}

#[test]
fn every_keyword() {
    let d = Settings::default();
    assert_eq!(
        parse("fix p all powder/update alpha_relaxation_time 0.25"),
        Settings {
            alpha_relaxation_time: 0.25,
            ..d
        }
    );
    assert_eq!(
        parse("fix p all powder/update pressure_avg_time 2e-3"),
        Settings {
            pressure_avg_time: 0.002,
            ..d
        }
    );
    assert_eq!(
        parse("fix p all powder/update use_hardening exponent"),
        Settings {
            use_hardening: Hardening::Exponent,
            ..d
        }
    );
    assert_eq!(
        parse("fix p all powder/update slow_compression yes"),
        Settings {
            slow_compression: true,
            ..d
        }
    );
    assert_eq!(
        parse("fix p all powder/update elastic_dilation yes"),
        Settings {
            elastic_dilation: true,
            ..d
        }
    );
    assert_eq!(
        parse("fix p all powder/update non_linear yes"),
        Settings {
            non_linear: true,
            ..d
        }
    );
}

#[test]
fn times_may_be_zero() {
    let s = parse("alpha_relaxation_time 0 pressure_avg_time 0.0");
    assert_eq!(s.alpha_relaxation_time, 0.0);
    assert_eq!(s.pressure_avg_time, 0.0);
}

#[test]
fn every_hardening_value() {
    for (value, model) in [
        ("yes", Hardening::Base),
        ("no", Hardening::No),
        ("base", Hardening::Base),
        ("exponent", Hardening::Exponent),
        ("exponential", Hardening::Exponential),
    ] {
        let s = parse(&format!(
            "fix powder all powder/update use_hardening {value}"
        ));
        assert_eq!(s.use_hardening, model, "use_hardening {value}");
        assert_eq!(
            s,
            Settings {
                use_hardening: model,
                ..Settings::default()
            }
        );
    }
}

#[test]
fn yes_and_no_flags() {
    let all_yes = parse("slow_compression yes elastic_dilation yes non_linear yes");
    assert!(all_yes.slow_compression && all_yes.elastic_dilation && all_yes.non_linear);
    let all_no = parse("slow_compression no elastic_dilation no non_linear no");
    assert_eq!(all_no, Settings::default());
}

#[test]
fn a_line_of_pairs_without_the_fix_prefix() {
    let s = parse(
        "alpha_relaxation_time 0.5 pressure_avg_time 0.01 use_hardening yes \
         elastic_dilation yes non_linear yes",
    );
    assert_eq!(s, parse(MANUAL_EXAMPLE));
    assert_eq!(parse(""), Settings::default());
    assert_eq!(parse("   "), Settings::default());
}

#[test]
fn comments_and_continuation() {
    let script = "fix powder all powder/update &   # the compaction law\n\
                  \talpha_relaxation_time 0.5 pressure_avg_time 0.01 & \n\
                  use_hardening yes &\n\
                  elastic_dilation yes non_linear yes # as on the manual page\n";
    assert_eq!(parse(script), parse(MANUAL_EXAMPLE));
    // a comment hides what follows it, keywords included
    assert_eq!(
        parse("fix powder all powder/update # use_hardening yes"),
        Settings::default()
    );
    assert_eq!(parse("# only a comment"), Settings::default());
}

#[test]
fn round_trip() {
    let cases = [
        Settings::default(),
        parse(MANUAL_EXAMPLE),
        Settings {
            alpha_relaxation_time: 0.0,
            pressure_avg_time: 1.0 / 3.0,
            use_hardening: Hardening::Exponential,
            slow_compression: true,
            elastic_dilation: false,
            non_linear: true,
        },
        Settings {
            alpha_relaxation_time: 1e-300,
            pressure_avg_time: 1e300,
            use_hardening: Hardening::Exponent,
            ..Settings::default()
        },
    ];
    for s in cases {
        let line = s.to_fix_command();
        assert!(line.starts_with("fix powder all powder/update "), "{line}");
        assert_eq!(parse(&line), s, "{line}");
    }
    assert_eq!(
        Settings::default().to_fix_command(),
        "fix powder all powder/update alpha_relaxation_time 0.01 pressure_avg_time 0.01 \
         use_hardening no slow_compression no elastic_dilation no non_linear no"
    );
}

// ---------------------------------------------------------------------------------------
// Bad lines.
// ---------------------------------------------------------------------------------------

#[test]
fn unknown_keyword() {
    let (e, msg) = fix_error("fix powder all powder/update alpha_relax_time 0.5");
    assert_eq!(
        e,
        FixCommandError::UnknownKeyword {
            keyword: "alpha_relax_time".into(),
            allowed: "alpha_relaxation_time, pressure_avg_time, use_hardening, \
                      slow_compression, elastic_dilation, non_linear",
        }
    );
    assert!(msg.contains("unknown keyword `alpha_relax_time`"), "{msg}");
    assert!(
        msg.contains("allowed: alpha_relaxation_time, pressure_avg_time"),
        "{msg}"
    );
    // keywords are case-sensitive, as in the DEM code
    let (e, _) = fix_error("Use_Hardening yes");
    assert!(
        matches!(e, FixCommandError::UnknownKeyword { keyword, .. } if keyword == "Use_Hardening")
    );
}

#[test]
fn missing_value() {
    let (e, msg) =
        fix_error("fix powder all powder/update alpha_relaxation_time 0.5 use_hardening");
    assert_eq!(
        e,
        FixCommandError::MissingValue {
            keyword: "use_hardening".into(),
            expected: "yes, no, base, exponent or exponential",
        }
    );
    assert_eq!(
        msg,
        "fix command: keyword `use_hardening` has no value; expected yes, no, base, \
         exponent or exponential"
    );
    let (e, msg) = fix_error("pressure_avg_time");
    assert!(
        matches!(&e, FixCommandError::MissingValue { keyword, .. } if keyword == "pressure_avg_time")
    );
    assert!(msg.contains("`pressure_avg_time` has no value"), "{msg}");
    assert!(msg.contains("a time >= 0 (s)"), "{msg}");
    let (e, msg) = fix_error("slow_compression # yes");
    assert!(
        matches!(&e, FixCommandError::MissingValue { keyword, .. } if keyword == "slow_compression")
    );
    assert!(msg.contains("expected yes or no"), "{msg}");
}

/// Asserts that `line` fails with `BadValue { keyword, value, .. }` and a message naming
/// both.
fn assert_bad_value(line: &str, keyword: &str, value: &str, expected: &str) {
    let (e, msg) = fix_error(line);
    assert_eq!(
        e,
        FixCommandError::BadValue {
            keyword: keyword.into(),
            value: value.into(),
            expected: match expected {
                "time" => "a time >= 0 (s)",
                "flag" => "yes or no",
                _ => "yes, no, base, exponent or exponential",
            },
        },
        "{line}"
    );
    assert!(
        msg.contains(&format!("keyword `{keyword}` has bad value `{value}`")),
        "{line}: {msg}"
    );
}

#[test]
fn bad_values() {
    // a non-number time, a negative time, non-finite times
    assert_bad_value(
        "fix powder all powder/update alpha_relaxation_time fast",
        "alpha_relaxation_time",
        "fast",
        "time",
    );
    assert_bad_value(
        "pressure_avg_time -0.01",
        "pressure_avg_time",
        "-0.01",
        "time",
    );
    assert_bad_value("pressure_avg_time inf", "pressure_avg_time", "inf", "time");
    assert_bad_value("pressure_avg_time NaN", "pressure_avg_time", "NaN", "time");
    assert_bad_value(
        "alpha_relaxation_time 0.5s",
        "alpha_relaxation_time",
        "0.5s",
        "time",
    );
    // a flag that is neither yes nor no
    assert_bad_value(
        "slow_compression maybe",
        "slow_compression",
        "maybe",
        "flag",
    );
    assert_bad_value("elastic_dilation true", "elastic_dilation", "true", "flag");
    assert_bad_value("non_linear 1", "non_linear", "1", "flag");
    // an unknown hardening model
    assert_bad_value("use_hardening strong", "use_hardening", "strong", "model");
    assert_bad_value("use_hardening Base", "use_hardening", "Base", "model");
    // the full message of one of them
    let (_, msg) = fix_error("pressure_avg_time -0.01");
    assert_eq!(
        msg,
        "fix command: keyword `pressure_avg_time` has bad value `-0.01`; expected a time >= 0 (s)"
    );
}

#[test]
fn wrong_style() {
    let (e, msg) = fix_error("fix p all nve");
    assert_eq!(
        e,
        FixCommandError::WrongStyle {
            found: "nve".into()
        }
    );
    assert_eq!(
        msg,
        "fix command: expected `fix ID group powder/update keyword value ...`, found style `nve`"
    );
    // a fix line cut short: no style at all
    let (e, msg) = fix_error("fix powder all");
    assert_eq!(e, FixCommandError::WrongStyle { found: "".into() });
    assert!(msg.contains("found style ``"), "{msg}");
    // the style in the group's place
    let (e, _) = fix_error("fix powder powder/update alpha_relaxation_time 0.5");
    assert_eq!(
        e,
        FixCommandError::WrongStyle {
            found: "alpha_relaxation_time".into()
        }
    );
}

#[test]
fn duplicate_keyword() {
    let (e, msg) =
        fix_error("fix powder all powder/update pressure_avg_time 0.1 pressure_avg_time 0.2");
    assert_eq!(
        e,
        FixCommandError::Duplicate {
            keyword: "pressure_avg_time".into()
        }
    );
    assert_eq!(
        msg,
        "fix command: keyword `pressure_avg_time` is given twice"
    );
    // also when the two values agree, and across a continuation
    let (e, _) = fix_error("use_hardening yes &\n use_hardening base");
    assert!(matches!(e, FixCommandError::Duplicate { keyword } if keyword == "use_hardening"));
}
