//! Validation of [`Material`] and [`Settings`]: each out-of-range or missing field is a
//! structured error naming the field, the value and the allowed range.

mod common;

use rapier_powder::{GranuleState, Hardening, LawParams, Material, PowderError, Settings};

fn with_hardening(model: Hardening) -> Settings {
    Settings {
        use_hardening: model,
        ..Settings::default()
    }
}

/// Asserts that `material` fails to validate with `settings` as `OutOfRange { field, value,
/// allowed }`, with the message `"{field} = {value} is out of range: allowed {allowed}"`,
/// and that the law refuses it too.
fn assert_out_of_range(
    material: Material,
    settings: Settings,
    field: &str,
    value: f64,
    allowed: &str,
    message: &str,
) {
    let e = material.validate(&settings).unwrap_err();
    common::assert_out_of_range_error(&e, field, value, allowed);
    assert_eq!(e.to_string(), message);
    // the law validates on every update, and LawParams::new too
    assert!(LawParams::new(&material, &settings).is_err());
    let mut g = GranuleState::new(&Material::default());
    assert!(g.update(0.001, 1e-3, &material, &settings).is_err());
}

fn assert_missing(material: Material, settings: Settings, field: &str, message: &str) {
    let e = material.validate(&settings).unwrap_err();
    assert!(
        matches!(&e, PowderError::MissingField { field: f, .. } if *f == field),
        "{field}: {e:?}"
    );
    assert_eq!(e.to_string(), message);
    assert!(LawParams::new(&material, &settings).is_err());
}

#[test]
fn the_defaults_are_valid() {
    let m = Material::default();
    for model in Hardening::ALL {
        m.validate(&with_hardening(model)).unwrap();
    }
    m.validate(&Settings {
        elastic_dilation: true,
        slow_compression: true,
        ..Settings::default()
    })
    .unwrap();
    Settings::default().validate().unwrap();
}

#[test]
fn alpha_min_must_be_strictly_between_0_and_1() {
    let s = Settings::default();
    for (a, shown) in [
        (0.0, "0"),
        (1.0, "1"),
        (-0.1, "-0.1"),
        (1.5, "1.5"),
        (f64::NAN, "NaN"),
        (f64::INFINITY, "inf"),
    ] {
        assert_out_of_range(
            Material {
                alpha_min: a,
                ..Material::default()
            },
            s,
            "material.alpha_min",
            a,
            "(0, 1)",
            &format!("material.alpha_min = {shown} is out of range: allowed (0, 1)"),
        );
    }
    // just inside is fine
    for a in [1e-9, 0.999_999] {
        Material {
            alpha_min: a,
            ..Material::default()
        }
        .validate(&s)
        .unwrap();
    }
}

#[test]
fn compressibility_must_be_non_negative() {
    assert_out_of_range(
        Material {
            compressibility: -1.0,
            ..Material::default()
        },
        Settings::default(),
        "material.compressibility",
        -1.0,
        "[0, inf)",
        "material.compressibility = -1 is out of range: allowed [0, inf)",
    );
    assert_out_of_range(
        Material {
            compressibility: f64::INFINITY,
            ..Material::default()
        },
        Settings::default(),
        "material.compressibility",
        f64::INFINITY,
        "[0, inf)",
        "material.compressibility = inf is out of range: allowed [0, inf)",
    );
    // 0 is allowed: an incompressible granule
    Material {
        compressibility: 0.0,
        ..Material::default()
    }
    .validate(&Settings::default())
    .unwrap();
}

#[test]
fn dilatability_must_be_non_negative() {
    assert_out_of_range(
        Material {
            dilatability: Some(-0.05),
            ..Material::default()
        },
        Settings::default(),
        "material.dilatability",
        -0.05,
        "[0, inf)",
        "material.dilatability = -0.05 is out of range: allowed [0, inf)",
    );
}

#[test]
fn hardening_range_depends_on_the_model() {
    let m = |h: f64| Material {
        hardening: Some(h),
        ..Material::default()
    };
    // base: c0 (1 - 1.5 omega) < 0 for omega > 2/3
    assert_out_of_range(
        m(1.5),
        with_hardening(Hardening::Base),
        "material.hardening",
        1.5,
        "[0, 1]",
        "material.hardening = 1.5 is out of range: allowed [0, 1]",
    );
    assert_out_of_range(
        m(1.5),
        with_hardening(Hardening::Exponent),
        "material.hardening",
        1.5,
        "[0, 1]",
        "material.hardening = 1.5 is out of range: allowed [0, 1]",
    );
    assert_out_of_range(
        m(-0.5),
        with_hardening(Hardening::Base),
        "material.hardening",
        -0.5,
        "[0, 1]",
        "material.hardening = -0.5 is out of range: allowed [0, 1]",
    );
    assert_out_of_range(
        m(-1.0),
        with_hardening(Hardening::Exponential),
        "material.hardening",
        -1.0,
        "[0, inf)",
        "material.hardening = -1 is out of range: allowed [0, inf)",
    );
    // exponential takes any h >= 0; base and exponent take the ends of [0, 1]
    m(1.5)
        .validate(&with_hardening(Hardening::Exponential))
        .unwrap();
    for h in [0.0, 1.0] {
        m(h).validate(&with_hardening(Hardening::Base)).unwrap();
        m(h).validate(&with_hardening(Hardening::Exponent)).unwrap();
    }
    // without hardening h is not read at all
    m(1.5).validate(&with_hardening(Hardening::No)).unwrap();
}

#[test]
fn compression_exponent_must_be_positive_when_used() {
    let settings = Settings {
        use_hardening: Hardening::Base,
        non_linear: true,
        ..Settings::default()
    };
    for n in [0.0, -2.0] {
        assert_out_of_range(
            Material {
                compression_exponent: Some(n),
                ..Material::default()
            },
            settings,
            "material.compression_exponent",
            n,
            "(0, inf)",
            &format!("material.compression_exponent = {n} is out of range: allowed (0, inf)"),
        );
    }
}

#[test]
fn youngs_modulus_must_be_positive() {
    for (y, shown) in [(0.0, "0"), (-8e9, "-8000000000")] {
        assert_out_of_range(
            Material {
                youngs_modulus: y,
                ..Material::default()
            },
            Settings::default(),
            "material.youngs_modulus",
            y,
            "(0, inf) Pa",
            &format!("material.youngs_modulus = {shown} is out of range: allowed (0, inf) Pa"),
        );
    }
}

#[test]
fn solid_density_must_be_positive() {
    assert_out_of_range(
        Material {
            solid_density: 0.0,
            ..Material::default()
        },
        Settings::default(),
        "material.solid_density",
        0.0,
        "(0, inf) kg/m^3",
        "material.solid_density = 0 is out of range: allowed (0, inf) kg/m^3",
    );
}

#[test]
fn times_must_be_non_negative() {
    let e = Settings {
        alpha_relaxation_time: -0.5,
        ..Settings::default()
    }
    .validate()
    .unwrap_err();
    assert!(matches!(
        &e,
        PowderError::OutOfRange { field, value: -0.5, allowed }
            if field == "settings.alpha_relaxation_time" && allowed == "[0, inf)"
    ));
    assert_eq!(
        e.to_string(),
        "settings.alpha_relaxation_time = -0.5 is out of range: allowed [0, inf)"
    );

    let bad = Settings {
        pressure_avg_time: -0.01,
        ..Settings::default()
    };
    let e = bad.validate().unwrap_err();
    assert!(matches!(
        &e,
        PowderError::OutOfRange { field, value: -0.01, allowed }
            if field == "settings.pressure_avg_time" && allowed == "[0, inf)"
    ));
    assert_eq!(
        e.to_string(),
        "settings.pressure_avg_time = -0.01 is out of range: allowed [0, inf)"
    );
    // the law refuses the settings too, whatever the material
    assert!(LawParams::new(&Material::default(), &bad).is_err());
    let e = Settings {
        pressure_avg_time: f64::NAN,
        ..Settings::default()
    }
    .validate()
    .unwrap_err();
    assert_eq!(
        e.to_string(),
        "settings.pressure_avg_time = NaN is out of range: allowed [0, inf)"
    );
}

#[test]
fn non_linear_hardening_needs_an_exponent() {
    let m = Material {
        compression_exponent: None,
        ..Material::default()
    };
    let settings = Settings {
        use_hardening: Hardening::Exponential,
        non_linear: true,
        ..Settings::default()
    };
    assert_missing(
        m,
        settings,
        "material.compression_exponent",
        "material.compression_exponent is required because use_hardening is exponential \
         and non_linear is yes",
    );
    // without hardening non_linear needs no exponent
    m.validate(&Settings {
        non_linear: true,
        ..Settings::default()
    })
    .unwrap();
}

#[test]
fn hardening_needs_a_coefficient() {
    let m = Material {
        hardening: None,
        ..Material::default()
    };
    assert_missing(
        m,
        with_hardening(Hardening::Base),
        "material.hardening",
        "material.hardening is required because use_hardening is base",
    );
    // `yes` is base, and says so
    assert_missing(
        m,
        Settings::from_fix_command("use_hardening yes").unwrap(),
        "material.hardening",
        "material.hardening is required because use_hardening is base",
    );
    m.validate(&with_hardening(Hardening::No)).unwrap();
}

#[test]
fn elastic_dilation_needs_a_dilatability() {
    let m = Material {
        dilatability: None,
        ..Material::default()
    };
    assert_missing(
        m,
        Settings {
            elastic_dilation: true,
            ..Settings::default()
        },
        "material.dilatability",
        "material.dilatability is required because elastic_dilation is yes",
    );
    // without elastic dilation it may be left out (no dilation by tension then)
    m.validate(&Settings::default()).unwrap();
}
