//! How a solve ended: the status every report carries.

/// How a solve ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Status {
    /// The solution satisfies the equation to the requested accuracy.
    Converged,
    /// A solution was found, but its residual is above the accuracy the settings ask for.
    Inaccurate,
    /// An iteration limit ended the solve before its residual met the settings' tolerance.
    MaxIterations,
}

impl Status {
    /// `Converged` when `residual <= tolerance`; otherwise `MaxIterations` when an
    /// iteration limit ended the solve, else `Inaccurate`.
    pub(crate) fn of(residual: f64, tolerance: f64, limited: bool) -> Self {
        if residual <= tolerance {
            Self::Converged
        } else if limited {
            Self::MaxIterations
        } else {
            Self::Inaccurate
        }
    }
}
