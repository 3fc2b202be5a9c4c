//! Typed configuration: the granule [`Material`] and the command's [`Settings`].
//!
//! Field names are the model's own vocabulary (the material properties and keywords of
//! `fix powder/update`), so values copied from an existing DEM input keep their names; each
//! field's doc gives its unit and default. Both types load from RON (`assets/materials/*.ron`,
//! `assets/settings/*.ron`); [`Settings`] also parses the command line itself
//! ([`Settings::from_fix_command`]).
//!
//! Validation is separate from parsing so that a value can be built in code and checked the
//! same way: [`Settings::validate`] and [`Material::validate`] return the first field that is
//! out of range as a [`PowderError`] naming the field, the value and the allowed range.

use std::borrow::Cow;
use std::ops::{Bound, RangeBounds};
use std::path::Path;

use serde::{Deserialize, Serialize, de::DeserializeOwned};

use crate::error::{FixCommandError, PowderError};

/// Which hardening law varies the compressibility with compaction (`use_hardening`).
///
/// With `omega = (alpha_target - alpha_min) / (1 - alpha_min)` and `k = n` if `non_linear`
/// else 1 (see [`crate::law`] for the full statement):
///
/// | variant | linear | non_linear |
/// |---|---|---|
/// | `No` | `c0` | `c0` |
/// | `Base` (`yes`) | `c0 (1 - h omega)` | `c0 (1 - h omega^n)` |
/// | `Exponent` | `c0^(1 - h omega)` | `c0^(1 - (h omega)^n)` |
/// | `Exponential` | `c0 exp(-1 - h omega)` | `c0 exp(-1 - (h omega)^n)` |
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Hardening {
    /// No hardening: the compressibility stays `c0` (the manual page's default).
    #[default]
    No,
    /// The base model; the command's `yes` means this one.
    #[serde(alias = "yes")]
    Base,
    /// The exponent model.
    Exponent,
    /// The exponential model.
    Exponential,
}

impl Hardening {
    /// The keyword value of this model in the command syntax.
    pub fn keyword(self) -> &'static str {
        match self {
            Hardening::No => "no",
            Hardening::Base => "base",
            Hardening::Exponent => "exponent",
            Hardening::Exponential => "exponential",
        }
    }

    /// Every model, in a stable order (for drivers that compare them).
    pub const ALL: [Hardening; 4] = [
        Hardening::No,
        Hardening::Base,
        Hardening::Exponent,
        Hardening::Exponential,
    ];
}

/// The keywords of `fix powder/update`, with the manual page's defaults.
///
/// Times are in seconds. `elastic_dilation` and `non_linear` have no default on the manual
/// page; they default to off here.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Settings {
    /// Time scale over which alpha relaxes toward its target, s: within one step alpha moves
    /// by at most `dt / alpha_relaxation_time` while dilating (and while compressing when
    /// `slow_compression` is on). 0 means instant. Defaults to 0.01.
    pub alpha_relaxation_time: f64,
    /// Time scale of the sliding average of the pressure, s: the new pressure is weighted by
    /// `min(1, dt / pressure_avg_time)`. 0 means no averaging. Defaults to 0.01.
    pub pressure_avg_time: f64,
    /// The hardening law. Defaults to [`Hardening::No`].
    pub use_hardening: Hardening,
    /// Compress at the rate limit of `alpha_relaxation_time` too, instead of instantly.
    /// Defaults to false.
    pub slow_compression: bool,
    /// A reversible elastic branch of slope `dilatability * compressibility` below the
    /// all-time maximum pressure. Defaults to false.
    pub elastic_dilation: bool,
    /// Hardening non-linear in omega, with exponent `compression_exponent`. Defaults to false.
    pub non_linear: bool,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            alpha_relaxation_time: 0.01,
            pressure_avg_time: 0.01,
            use_hardening: Hardening::No,
            slow_compression: false,
            elastic_dilation: false,
            non_linear: false,
        }
    }
}

/// The keywords [`Settings::from_fix_command`] accepts, for error messages.
const FIX_KEYWORDS: &str = "alpha_relaxation_time, pressure_avg_time, use_hardening, \
                            slow_compression, elastic_dilation, non_linear";

impl Settings {
    /// Parses the DEM command line, so a line copied from an existing input script works:
    ///
    /// ```
    /// use rapier_powder::{Hardening, Settings};
    /// let s = Settings::from_fix_command(
    ///     "fix powder all powder/update alpha_relaxation_time 0.5 pressure_avg_time 0.01 \
    ///      use_hardening yes elastic_dilation yes non_linear yes",
    /// )?;
    /// assert_eq!(s.alpha_relaxation_time, 0.5);
    /// assert_eq!(s.use_hardening, Hardening::Base);
    /// assert!(s.elastic_dilation && s.non_linear && !s.slow_compression);
    /// # Ok::<(), rapier_powder::PowderError>(())
    /// ```
    ///
    /// The line is `fix ID group powder/update` followed by keyword/value pairs; the prefix may
    /// be left out (a line of pairs alone). A `#` starts a comment and `&` joins lines, as in
    /// the DEM code's input scripts. Keywords not given keep their defaults. Errors name the
    /// keyword: unknown keyword, missing value, bad value, or a keyword given twice (the DEM
    /// code would silently take the last; here that is refused). The result is validated.
    pub fn from_fix_command(line: &str) -> Result<Settings, PowderError> {
        let joined: String = line
            .lines()
            .map(|l| l.split('#').next().unwrap_or(""))
            .map(|l| l.trim_end().strip_suffix('&').unwrap_or(l))
            .collect::<Vec<_>>()
            .join(" ");
        let tokens: Vec<&str> = joined.split_whitespace().collect();
        let mut rest: &[&str] = &tokens;
        if rest.first() == Some(&"fix") {
            let style = rest.get(3).copied().unwrap_or("");
            if style != "powder/update" {
                return Err(FixCommandError::WrongStyle {
                    found: style.to_string(),
                }
                .into());
            }
            rest = &rest[4..];
        }

        let mut settings = Settings::default();
        let mut seen: Vec<&str> = Vec::new();
        let mut pairs = rest.iter();
        while let Some(&keyword) = pairs.next() {
            let expected = match keyword {
                "alpha_relaxation_time" | "pressure_avg_time" => "a time >= 0 (s)",
                "use_hardening" => "yes, no, base, exponent or exponential",
                "slow_compression" | "elastic_dilation" | "non_linear" => "yes or no",
                _ => {
                    return Err(FixCommandError::UnknownKeyword {
                        keyword: keyword.to_string(),
                        allowed: FIX_KEYWORDS,
                    }
                    .into());
                }
            };
            if seen.contains(&keyword) {
                return Err(FixCommandError::Duplicate {
                    keyword: keyword.to_string(),
                }
                .into());
            }
            seen.push(keyword);
            let Some(&value) = pairs.next() else {
                return Err(FixCommandError::MissingValue {
                    keyword: keyword.to_string(),
                    expected,
                }
                .into());
            };
            let bad = || FixCommandError::BadValue {
                keyword: keyword.to_string(),
                value: value.to_string(),
                expected,
            };
            let time = || -> Result<f64, FixCommandError> {
                match value.parse::<f64>() {
                    Ok(t) if t.is_finite() && t >= 0.0 => Ok(t),
                    _ => Err(bad()),
                }
            };
            let flag = || -> Result<bool, FixCommandError> {
                match value {
                    "yes" => Ok(true),
                    "no" => Ok(false),
                    _ => Err(bad()),
                }
            };
            match keyword {
                "alpha_relaxation_time" => settings.alpha_relaxation_time = time()?,
                "pressure_avg_time" => settings.pressure_avg_time = time()?,
                "use_hardening" => {
                    settings.use_hardening = match value {
                        "no" => Hardening::No,
                        "yes" | "base" => Hardening::Base,
                        "exponent" => Hardening::Exponent,
                        "exponential" => Hardening::Exponential,
                        _ => return Err(bad().into()),
                    }
                }
                "slow_compression" => settings.slow_compression = flag()?,
                "elastic_dilation" => settings.elastic_dilation = flag()?,
                _ => settings.non_linear = flag()?,
            }
        }
        settings.validate()?;
        Ok(settings)
    }

    /// The command line that [`Settings::from_fix_command`] parses back into these settings.
    pub fn to_fix_command(&self) -> String {
        let yn = |b: bool| if b { "yes" } else { "no" };
        format!(
            "fix powder all powder/update alpha_relaxation_time {} pressure_avg_time {} \
             use_hardening {} slow_compression {} elastic_dilation {} non_linear {}",
            self.alpha_relaxation_time,
            self.pressure_avg_time,
            self.use_hardening.keyword(),
            yn(self.slow_compression),
            yn(self.elastic_dilation),
            yn(self.non_linear),
        )
    }

    /// Checks every field; the first one out of range is the error.
    pub fn validate(&self) -> Result<(), PowderError> {
        non_negative("settings.alpha_relaxation_time", self.alpha_relaxation_time)?;
        non_negative("settings.pressure_avg_time", self.pressure_avg_time)?;
        Ok(())
    }

    /// Reads settings from a RON string and validates them.
    pub fn from_ron_str(text: &str) -> Result<Settings, PowderError> {
        let s: Settings = ron_from_str(text, None)?;
        s.validate()?;
        Ok(s)
    }

    /// Reads settings from a RON file and validates them.
    pub fn from_ron_file(path: impl AsRef<Path>) -> Result<Settings, PowderError> {
        let s: Settings = ron_from_file(path.as_ref())?;
        s.validate()?;
        Ok(s)
    }
}

/// A granule material: the material properties of `fix powder/update`, plus the two the
/// collider needs (Young's modulus for the pressure scale, solid density for the mass).
///
/// Dimensionless unless stated. `dilatability`, `hardening` and `compression_exponent` are
/// needed only by some models and may be omitted from RON ([`Material::validate`] says when
/// one is missing). The default is a generic, microcrystalline-cellulose-like granule,
/// equal to `assets/materials/default.ron`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Material {
    /// Relative density of an uncompressed granule (`alphaI_min`), in (0, 1). Defaults to 0.5.
    pub alpha_min: f64,
    /// Compressibility `c0`: the alpha gained per unit of dimensionless pressure, >= 0.
    /// Defaults to 50.
    pub compressibility: f64,
    /// Dilatability `d`: the elastic (and tensile) branch has slope `d * c`, >= 0. Needed by
    /// `elastic_dilation`; when omitted, dilation by tension is off (d = 0). Defaults to 0.05.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dilatability: Option<f64>,
    /// Hardening coefficient `h`, >= 0 (at most 1 for the base and exponent models, which
    /// would otherwise turn the compressibility negative or past 1). Needed when
    /// `use_hardening` is not `no`. Defaults to 0.5.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hardening: Option<f64>,
    /// Exponent `n` of the non-linear hardening models, > 0. Needed when `non_linear` is on
    /// with a hardening model. Defaults to none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub compression_exponent: Option<f64>,
    /// Young's modulus `Y` of the solid, Pa, > 0: the pressure is `sum F / (4 pi r^2 Y)`.
    /// Defaults to 8e9 (microcrystalline cellulose is 7-10 GPa).
    pub youngs_modulus: f64,
    /// Density of the fully dense solid, kg/m^3, > 0; a new granule has density
    /// `alpha_min * solid_density`. Defaults to 1560 (cellulose).
    pub solid_density: f64,
    /// Bond strength `sigma_b`, Pa, > 0: two ball granules of bonded materials that touch
    /// while compacted bond, and the bond breaks when its tensile or shear force passes
    /// `sigma_b` times its bonded area ([`crate::coupling::bonds`]). The one number to
    /// calibrate against a measured tablet tensile strength. Omitted (the default): the
    /// material never bonds, and its granules cost nothing for it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bond_strength_pa: Option<f64>,
}

impl Default for Material {
    fn default() -> Self {
        Material {
            alpha_min: 0.5,
            compressibility: 50.0,
            dilatability: Some(0.05),
            hardening: Some(0.5),
            compression_exponent: None,
            youngs_modulus: 8e9,
            solid_density: 1560.0,
            bond_strength_pa: None,
        }
    }
}

impl Material {
    /// The dilatability, 0 when it was omitted.
    pub fn dilatability_or_zero(&self) -> f64 {
        self.dilatability.unwrap_or(0.0)
    }

    /// Checks every field against the range the model with these `settings` needs; the
    /// first one out of range, or missing, is the error.
    pub fn validate(&self, settings: &Settings) -> Result<(), PowderError> {
        let open = |lo: f64| (Bound::Excluded(lo), Bound::Unbounded);
        in_range(
            "material.alpha_min",
            self.alpha_min,
            (Bound::Excluded(0.0), Bound::Excluded(1.0)),
            "",
        )?;
        non_negative("material.compressibility", self.compressibility)?;
        if let Some(d) = self.dilatability {
            non_negative("material.dilatability", d)?;
        } else if settings.elastic_dilation {
            return Err(PowderError::MissingField {
                field: "material.dilatability",
                because: "because elastic_dilation is yes".into(),
            });
        }
        if settings.use_hardening != Hardening::No {
            let because = || {
                format!(
                    "because use_hardening is {}",
                    settings.use_hardening.keyword()
                )
            };
            let Some(h) = self.hardening else {
                return Err(PowderError::MissingField {
                    field: "material.hardening",
                    because: because(),
                });
            };
            match settings.use_hardening {
                // c0 (1 - h omega^k) turns negative for omega near 1 when h > 1; c0^(1 - h
                // omega) leaves the range between c0 and 1 (and 0^x blows up) when h > 1.
                Hardening::Base | Hardening::Exponent => {
                    in_range("material.hardening", h, 0.0..=1.0, "")?
                }
                _ => non_negative("material.hardening", h)?,
            }
            if settings.non_linear {
                let Some(n) = self.compression_exponent else {
                    return Err(PowderError::MissingField {
                        field: "material.compression_exponent",
                        because: format!("{} and non_linear is yes", because()),
                    });
                };
                positive("material.compression_exponent", n)?;
            }
        }
        in_range(
            "material.youngs_modulus",
            self.youngs_modulus,
            open(0.0),
            " Pa",
        )?;
        in_range(
            "material.solid_density",
            self.solid_density,
            open(0.0),
            " kg/m^3",
        )?;
        if let Some(sigma) = self.bond_strength_pa {
            in_range("material.bond_strength_pa", sigma, open(0.0), " Pa")?;
        }
        Ok(())
    }

    /// Whether granules of this material bond ([`Material::bond_strength_pa`] is set).
    pub fn bonds(&self) -> bool {
        self.bond_strength_pa.is_some()
    }

    /// Reads a material from a RON string (not validated: that needs the settings).
    pub fn from_ron_str(text: &str) -> Result<Material, PowderError> {
        ron_from_str(text, None)
    }

    /// Reads a material from a RON file (not validated: that needs the settings).
    pub fn from_ron_file(path: impl AsRef<Path>) -> Result<Material, PowderError> {
        ron_from_file(path.as_ref())
    }
}

/// The [`PowderError::OutOfRange`] of one field.
pub(crate) fn out_of_range(
    field: impl Into<Cow<'static, str>>,
    value: f64,
    allowed: impl Into<Cow<'static, str>>,
) -> PowderError {
    PowderError::OutOfRange {
        field: field.into(),
        value,
        allowed: allowed.into(),
    }
}

/// `value` finite and in `range`, or the field's error, whose allowed range reads like
/// `(0, 1]` followed by `unit` (`""` for a dimensionless value, `" s"` for a time).
pub(crate) fn in_range(
    field: impl Into<Cow<'static, str>>,
    value: f64,
    range: impl RangeBounds<f64>,
    unit: &str,
) -> Result<(), PowderError> {
    if value.is_finite() && range.contains(&value) {
        return Ok(());
    }
    let start = match range.start_bound() {
        Bound::Included(x) => format!("[{}", short(*x)),
        Bound::Excluded(x) => format!("({}", short(*x)),
        Bound::Unbounded => "(-inf".to_string(),
    };
    let end = match range.end_bound() {
        Bound::Included(x) => format!("{}]", short(*x)),
        Bound::Excluded(x) => format!("{})", short(*x)),
        Bound::Unbounded => "inf)".to_string(),
    };
    Err(out_of_range(field, value, format!("{start}, {end}{unit}")))
}

/// A count in `range`, or the field's error (allowed range `[lo, hi]` or `[lo, inf)`).
pub(crate) fn count_in_range(
    field: impl Into<Cow<'static, str>>,
    count: usize,
    range: impl RangeBounds<usize>,
) -> Result<(), PowderError> {
    if range.contains(&count) {
        return Ok(());
    }
    let start = match range.start_bound() {
        Bound::Included(n) => *n,
        Bound::Excluded(n) => n + 1,
        Bound::Unbounded => 0,
    };
    let end = match range.end_bound() {
        Bound::Included(n) => format!("{n}]"),
        Bound::Excluded(n) => format!("{}]", n.saturating_sub(1)),
        Bound::Unbounded => "inf)".to_string(),
    };
    Err(out_of_range(
        field,
        count as f64,
        format!("[{start}, {end}"),
    ))
}

/// `value` finite and `>= 0`, or the field's error (allowed `[0, inf)`).
pub(crate) fn non_negative(
    field: impl Into<Cow<'static, str>>,
    value: f64,
) -> Result<(), PowderError> {
    in_range(field, value, 0.0.., "")
}

/// `value` finite and `> 0`, or the field's error (allowed `(0, inf)`).
pub(crate) fn positive(field: impl Into<Cow<'static, str>>, value: f64) -> Result<(), PowderError> {
    in_range(field, value, (Bound::Excluded(0.0), Bound::Unbounded), "")
}

/// An interval's end as the shorter of its plain and its exponent form (`0.5`, `1e-7`).
fn short(x: f64) -> String {
    let plain = format!("{x}");
    let exponent = format!("{x:e}");
    if exponent.len() < plain.len() {
        exponent
    } else {
        plain
    }
}

/// Deserializes RON text, naming the file in the error when there is one. Optional fields
/// take a bare value (`hardening: 0.5`; RON's `implicit_some`), `Some(0.5)` works too.
pub(crate) fn ron_from_str<T: DeserializeOwned>(
    text: &str,
    path: Option<&Path>,
) -> Result<T, PowderError> {
    ron::Options::default()
        .with_default_extension(ron::extensions::Extensions::IMPLICIT_SOME)
        .from_str(text)
        .map_err(|source| PowderError::Ron {
            path: path.map(Path::to_path_buf),
            source: Box::new(source),
        })
}

/// Reads and deserializes a RON file the way the crate's own types are read (bare values for
/// optional fields), with errors that name the file; for drivers' own input types.
pub fn ron_from_file<T: DeserializeOwned>(path: &Path) -> Result<T, PowderError> {
    let text = std::fs::read_to_string(path).map_err(|source| PowderError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    ron_from_str(&text, Some(path))
}
