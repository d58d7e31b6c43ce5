//! Input validation shared by the solvers: shapes, finiteness, symmetry.

use nalgebra::DMatrix;

use crate::SolverError;

/// Fails unless `m` is `rows x cols`.
pub(crate) fn shape(
    name: &'static str,
    m: &DMatrix<f64>,
    rows: usize,
    cols: usize,
) -> Result<(), SolverError> {
    if m.nrows() != rows || m.ncols() != cols {
        return Err(SolverError::DimensionMismatch {
            name,
            rows: m.nrows(),
            cols: m.ncols(),
            expected: format!("{rows}x{cols}"),
        });
    }
    Ok(())
}

/// Fails unless `m` is square and non-empty; returns its order.
pub(crate) fn square(name: &'static str, m: &DMatrix<f64>) -> Result<usize, SolverError> {
    if m.nrows() != m.ncols() || m.nrows() == 0 {
        return Err(SolverError::DimensionMismatch {
            name,
            rows: m.nrows(),
            cols: m.ncols(),
            expected: "a non-empty square matrix".to_string(),
        });
    }
    Ok(m.nrows())
}

/// Fails on the first NaN or infinite entry.
pub(crate) fn finite(name: &'static str, m: &DMatrix<f64>) -> Result<(), SolverError> {
    for c in 0..m.ncols() {
        for r in 0..m.nrows() {
            let value = m[(r, c)];
            if !value.is_finite() {
                return Err(SolverError::NonFinite {
                    name,
                    row: r,
                    col: c,
                    value,
                });
            }
        }
    }
    Ok(())
}

/// Fails unless `m` is symmetric to `tol` relative to its largest entry.
pub(crate) fn symmetric(name: &'static str, m: &DMatrix<f64>, tol: f64) -> Result<(), SolverError> {
    let n = m.ncols();
    let s = m.as_slice();
    // Exactly symmetric (the common case): nothing to measure.
    if (0..n).all(|c| (0..c).all(|r| s[r + c * n] == s[c + r * n])) {
        return Ok(());
    }
    let scale = m.amax().max(f64::MIN_POSITIVE);
    let mut worst = 0.0_f64;
    for c in 0..m.ncols() {
        for r in 0..c {
            worst = worst.max((m[(r, c)] - m[(c, r)]).abs());
        }
    }
    let asymmetry = worst / scale;
    if asymmetry > tol {
        return Err(SolverError::NotSymmetric { name, asymmetry });
    }
    Ok(())
}

/// Fails unless the setting is finite and > 0.
pub(crate) fn positive_setting(name: &'static str, value: f64) -> Result<(), SolverError> {
    if !(value.is_finite() && value > 0.0) {
        return Err(SolverError::InvalidSetting {
            name,
            value,
            expected: "a finite value > 0",
        });
    }
    Ok(())
}

/// Fails unless every entry is finite.
pub(crate) fn no_overflow(what: &'static str, m: &DMatrix<f64>) -> Result<(), SolverError> {
    if m.as_slice().iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(SolverError::Overflow { what })
    }
}
