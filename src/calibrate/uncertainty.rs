//! What a measured curve determines: each fitted parameter's standard error and the
//! parameters' correlations, from the residual's curvature at the fit (Gauss-Newton).
//!
//! With `r_i(u)` the residuals at the measured points (`n` of them, `D_sim - D`), `J` their
//! Jacobian in the parameters' coordinates (`J_ij = d r_i / d u_j`) and
//! `s^2 = sum r_i^2 / (n - k)` the residual's variance (`k` parameters), the coordinates'
//! covariance is `s^2 (J^T J)^-1`: the least-squares estimate's, to first order. Its diagonal
//! gives each coordinate's standard error (in `ln c0`, `ln h`: the relative error), the
//! off-diagonal over the errors the correlation. The variance counts everything the fit left
//! (the fills' scatter on either side, and whatever the model cannot follow), so a curve
//! that a model follows badly gives wide errors too.

use serde::{Deserialize, Serialize};

use crate::rapier::na::DMatrix;

/// The fitted coordinates' standard errors and correlations.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Uncertainty {
    /// Each coordinate's standard error, in the order of the Jacobian's columns.
    pub standard_errors: Vec<f64>,
    /// The correlation matrix (1 on the diagonal), row by row.
    pub correlation: Vec<Vec<f64>>,
    /// The residual's variance `s^2`, relative density squared.
    pub residual_variance: f64,
}

/// The uncertainty of a least-squares fit whose residuals at the fit are `residuals` and
/// whose Jacobian is `jacobian` (one row per residual, one column per coordinate). `None`
/// when there are no more residuals than coordinates, or `J^T J` is singular (a coordinate
/// the residuals do not depend on: the curve does not determine it at all).
pub fn uncertainty(jacobian: &[Vec<f64>], residuals: &[f64]) -> Option<Uncertainty> {
    let n = residuals.len();
    let k = jacobian.first().map_or(0, Vec::len);
    if k == 0 || n <= k || jacobian.len() != n || jacobian.iter().any(|row| row.len() != k) {
        return None;
    }
    let j = DMatrix::from_fn(n, k, |i, c| jacobian[i][c]);
    let s2 = residuals.iter().map(|r| r * r).sum::<f64>() / (n - k) as f64;
    let covariance = (j.transpose() * &j).try_inverse()? * s2;
    let standard_errors: Vec<f64> = (0..k).map(|c| covariance[(c, c)].sqrt()).collect();
    if standard_errors.iter().any(|e| !e.is_finite()) {
        return None;
    }
    let correlation = (0..k)
        .map(|a| {
            (0..k)
                .map(|b| {
                    let d = standard_errors[a] * standard_errors[b];
                    if a == b {
                        1.0
                    } else if d > 0.0 {
                        covariance[(a, b)] / d
                    } else {
                        0.0
                    }
                })
                .collect()
        })
        .collect();
    Some(Uncertainty {
        standard_errors,
        correlation,
        residual_variance: s2,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_straight_line_gets_the_textbook_errors() {
        // y = a + b x at x = 0..5, residuals e: the standard errors of ordinary least squares,
        // s^2 / Sxx for b and s^2 (1/n + mean^2 / Sxx) for a, and their correlation
        // -mean / sqrt(Sxx / n + mean^2).
        let x: Vec<f64> = (0..6).map(f64::from).collect();
        let e = [0.01, -0.02, 0.015, 0.0, -0.01, 0.005];
        let jacobian: Vec<Vec<f64>> = x.iter().map(|&x| vec![1.0, x]).collect();
        let u = uncertainty(&jacobian, &e).unwrap();
        let n = 6.0;
        let mean = 2.5;
        let sxx: f64 = x.iter().map(|x| (x - mean) * (x - mean)).sum();
        let s2 = e.iter().map(|r| r * r).sum::<f64>() / (n - 2.0);
        assert!((u.residual_variance - s2).abs() < 1e-15);
        assert!((u.standard_errors[1] - (s2 / sxx).sqrt()).abs() < 1e-12);
        assert!((u.standard_errors[0] - (s2 * (1.0 / n + mean * mean / sxx)).sqrt()).abs() < 1e-12);
        let rho = -mean / (sxx / n + mean * mean).sqrt();
        assert!((u.correlation[0][1] - rho).abs() < 1e-12, "{u:?}");
        assert_eq!(u.correlation[0][0], 1.0);
    }

    #[test]
    fn a_coordinate_the_curve_ignores_has_no_error() {
        let jacobian = vec![vec![1.0, 0.0]; 4];
        assert_eq!(uncertainty(&jacobian, &[0.01; 4]), None);
        assert_eq!(uncertainty(&[vec![1.0]], &[0.01]), None);
    }
}
