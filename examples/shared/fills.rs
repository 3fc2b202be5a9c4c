//! What the fill-by-fill studies (`granule_count`, `loading_rate`) share.

/// `--fills` in [1, 64], or the error naming it.
pub fn check_fills(fills: usize) -> Result<(), String> {
    if (1..=64).contains(&fills) {
        Ok(())
    } else {
        Err(format!(
            "--fills = {fills} is out of range: allowed [1, 64]"
        ))
    }
}

/// Mean and standard error of the values present, and how many there are; the standard error
/// is NaN for a single value.
pub fn mean_se(values: impl Iterator<Item = Option<f64>>) -> Option<(f64, f64, usize)> {
    let v: Vec<f64> = values.flatten().collect();
    let n = v.len();
    if n == 0 {
        return None;
    }
    let mean = v.iter().sum::<f64>() / n as f64;
    let se = if n > 1 {
        (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / ((n - 1) * n) as f64).sqrt()
    } else {
        f64::NAN
    };
    Some((mean, se, n))
}

/// A table cell for a pressure over `runs` fills: `mean +- standard error MPa`, the change
/// against `reference` (MPa) when given, and how many fills gave a value when not all did;
/// `-` when none did. One fill has no standard error.
pub fn pressure_cell(
    values: impl Iterator<Item = Option<f64>>,
    runs: usize,
    reference: Option<f64>,
) -> String {
    let Some((m, se, k)) = mean_se(values) else {
        return "-".to_string();
    };
    let se = if se.is_finite() {
        format!(" +- {se:.1}")
    } else {
        String::new()
    };
    let change = reference.map_or(String::new(), |r| {
        format!(" ({:+.1}%)", 100.0 * (m / r - 1.0))
    });
    let missing = if k < runs {
        format!(" [{k} fills]")
    } else {
        String::new()
    };
    format!("{m:.1}{se} MPa{change}{missing}")
}
