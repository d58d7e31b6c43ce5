//! The CAREX benchmark collection (`tests/data/carex`, with its provenance and licences):
//! residuals against SciPy's and forward errors against closed-form solutions.

use nalgebra::DMatrix;
use ridelab_solver::{care, CareSettings, NoStabilizingCause, SolverError, Status};
use serde_json::Value;

fn carex_dir() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/carex")
}

fn load(name: &str) -> Vec<Value> {
    let path = carex_dir().join(name);
    let text = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    serde_json::from_str::<Vec<Value>>(&text).expect("CAREX file is a JSON array")
}

fn matrix(v: &Value) -> DMatrix<f64> {
    let rows: Vec<Vec<f64>> = v
        .as_array()
        .expect("matrix is an array of rows")
        .iter()
        .map(|r| {
            r.as_array()
                .expect("row is an array")
                .iter()
                .map(|x| x.as_f64().expect("entry is a number"))
                .collect()
        })
        .collect();
    DMatrix::from_fn(rows.len(), rows[0].len(), |i, j| rows[i][j])
}

/// Settings for benchmark problems, some of which have an indefinite Q.
fn settings() -> CareSettings {
    CareSettings {
        require_psd_q: false,
        ..CareSettings::default()
    }
}

#[test]
fn carex_residuals_match_or_beat_scipy() {
    let cases = load("cases.json");
    let mut checked = 0;
    let mut report = String::new();
    for case in &cases {
        let id = case["carex"].as_str().unwrap_or("?");
        let n = case["n"].as_u64().expect("n") as usize;
        if n > 100 || !case["knownfailure"].is_null() {
            continue;
        }
        // #11 is exact.json's 2.5, which has no stabilizing solution: the closed loop of
        // its exact X has eigenvalues +-i, so the Hamiltonian's lie on the imaginary axis
        // (SciPy's tiny residual belongs to that non-stabilizing X). The issue asks for
        // an error there, and its Q is indefinite; the next test checks both.
        if id == "#11" {
            continue;
        }
        let (a, b, q, r) = (
            matrix(&case["A"]),
            matrix(&case["B"]),
            matrix(&case["Q"]),
            matrix(&case["R"]),
        );
        let scipy = case["scipy_rel_residual"].as_f64().expect("scipy residual");
        let bound = (10.0 * scipy).max(1e-14);
        let sol =
            care(&a, &b, &q, &r, None, &settings()).unwrap_or_else(|e| panic!("CAREX {id}: {e}"));
        report.push_str(&format!(
            "{id}: n={n} residual {:.3e} (bound {bound:.1e}, scipy {scipy:.1e}), sign {} newton {}\n",
            sol.report.residual, sol.report.sign_iterations, sol.report.newton_iterations
        ));
        assert!(
            sol.report.residual <= bound,
            "CAREX {id}: residual {:e} above {bound:e}\n{report}",
            sol.report.residual
        );
        assert!(
            sol.closed_loop_eigenvalues.iter().all(|l| l.re < 0.0),
            "CAREX {id}: closed loop not stable"
        );
        checked += 1;
    }
    println!("{report}");
    assert_eq!(
        checked, 14,
        "all CAREX problems with n <= 100 and no SciPy failure are checked"
    );
}

#[test]
fn carex_forward_errors_against_exact_solutions() {
    let cases = load("exact.json");
    let mut report = String::new();
    for case in &cases {
        let id = case["carex"].as_str().unwrap_or("?");
        let (a, b, q, r, x_exact) = (
            matrix(&case["A"]),
            matrix(&case["B"]),
            matrix(&case["Q"]),
            matrix(&case["R"]),
            matrix(&case["X_exact"]),
        );
        let result = care(&a, &b, &q, &r, None, &settings());
        if id == "2.5" {
            // No stabilizing solution exists: the exact X leaves the closed loop
            // A - B R^-1 B' X = [[0, -1], [1, 0]] with eigenvalues +-i. The error must say
            // so, and the default settings refuse the indefinite Q first.
            let closed = &a - &b * r.clone().try_inverse().expect("R") * b.transpose() * &x_exact;
            let eig = closed.complex_eigenvalues();
            assert!(eig
                .iter()
                .all(|l| l.re.abs() < 1e-12 && (l.im.abs() - 1.0).abs() < 1e-12));
            assert!(matches!(
                ridelab_solver::care(&a, &b, &q, &r, None, &CareSettings::default()),
                Err(SolverError::QNotPositiveSemidefinite { .. })
            ));
            assert!(
                matches!(
                    result,
                    Err(SolverError::NoStabilizingSolution {
                        cause: NoStabilizingCause::ImaginaryAxisEigenvalue { .. }
                    })
                ),
                "CAREX 2.5: {result:?}"
            );
            report.push_str(
                "2.5: refused, no stabilizing solution (closed loop of X_exact at +-i)\n",
            );
            continue;
        }
        let sol = result.unwrap_or_else(|e| panic!("CAREX {id}: {e}"));
        let forward = (&sol.x - &x_exact).norm() / x_exact.norm();
        report.push_str(&format!(
            "{id}: forward error {forward:.3e}, residual {:.3e}, status {:?}\n",
            sol.report.residual, sol.report.status
        ));
        let bound = 1e-10;
        assert!(
            forward <= bound,
            "CAREX {id}: forward error {forward:e} above {bound:e}\n{report}"
        );
        assert_eq!(sol.report.status, Status::Converged, "CAREX {id}\n{report}");
    }
    println!("{report}");
}
