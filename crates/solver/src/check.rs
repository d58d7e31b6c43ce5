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

/// Fails on the first NaN or infinite entry (column by column).
pub(crate) fn finite(name: &'static str, m: &DMatrix<f64>) -> Result<(), SolverError> {
    let entries = m.as_slice();
    // Every entry finite: the sum of the entries times zero is zero, and NaN otherwise
    // (inf 0 is NaN), in a loop without branches (the solvers check every matrix of every
    // call).
    if entries.iter().fold(0.0, |sum, v| sum + v * 0.0) == 0.0 {
        return Ok(());
    }
    let rows = m.nrows().max(1);
    match entries.iter().position(|v| !v.is_finite()) {
        Some(i) => Err(SolverError::NonFinite {
            name,
            row: i % rows,
            col: i / rows,
            value: entries[i],
        }),
        None => Ok(()),
    }
}

/// Fails unless `m` is symmetric to `tol` relative to its largest entry.
pub(crate) fn symmetric(name: &'static str, m: &DMatrix<f64>, tol: f64) -> Result<(), SolverError> {
    let n = m.ncols();
    let s = m.as_slice();
    // Exactly symmetric (the common case): nothing to measure. The pairs that differ are
    // counted without a branch (a NaN differs from itself).
    let differing = (0..n).fold(0_usize, |count, c| {
        let column = &s[c * n..c * n + c];
        column.iter().enumerate().fold(count, |count, (r, &v)| {
            count + usize::from(v != s[c + r * n])
        })
    });
    if differing == 0 {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finite_names_the_first_bad_entry_column_by_column() {
        let mut m = DMatrix::from_fn(3, 2, |r, c| (r + 3 * c) as f64 - 2.5e300);
        assert!(finite("M", &m).is_ok());
        m[(1, 1)] = f64::INFINITY;
        m[(2, 0)] = f64::NAN;
        match finite("M", &m) {
            Err(SolverError::NonFinite {
                name,
                row,
                col,
                value,
            }) => {
                assert_eq!((name, row, col), ("M", 2, 0));
                assert!(value.is_nan());
            }
            other => panic!("{other:?}"),
        }
        m[(2, 0)] = 0.0;
        assert!(matches!(
            finite("M", &m),
            Err(SolverError::NonFinite { row: 1, col: 1, value, .. }) if value == f64::INFINITY
        ));
    }
}
