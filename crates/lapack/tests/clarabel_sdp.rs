//! Semidefinite programs with known optima, solved by Clarabel's PSD cone through this
//! crate's symbols: the proof that Clarabel links against them and that they compute what
//! it expects. The cones are 5 x 5 and 4 x 4 because Clarabel handles cones of order 3 and
//! less by its own closed forms, without calling BLAS or LAPACK.

#![allow(clippy::needless_range_loop)] // index loops read as the equations they check
#![allow(non_snake_case)] // matrix names as in the equations

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
    SupportedConeT::{PSDTriangleConeT, ZeroConeT},
};
use ridelab_lapack as _;

/// Tolerance on the optimal value, against its closed form.
const TOLERANCE: f64 = 1e-7;

/// Position of entry (i, j), i <= j, of the upper triangle in Clarabel's column-wise
/// vectorization of a symmetric matrix.
fn svec_index(i: usize, j: usize) -> usize {
    j * (j + 1) / 2 + i
}

/// The vectorization Clarabel's PSD triangle cone takes: the upper triangle by columns,
/// off-diagonal entries times sqrt(2), so that <X, Y> = svec(X) . svec(Y).
fn svec(x: &[Vec<f64>]) -> Vec<f64> {
    let n = x.len();
    let mut v = vec![0.0; n * (n + 1) / 2];
    for j in 0..n {
        for i in 0..=j {
            let scale = if i == j { 1.0 } else { 2f64.sqrt() };
            v[svec_index(i, j)] = scale * x[i][j];
        }
    }
    v
}

/// The inverse of [`svec`].
fn smat(v: &[f64], n: usize) -> Vec<Vec<f64>> {
    let mut x = vec![vec![0.0; n]; n];
    for j in 0..n {
        for i in 0..=j {
            let scale = if i == j { 1.0 } else { 2f64.sqrt() };
            x[i][j] = v[svec_index(i, j)] / scale;
            x[j][i] = x[i][j];
        }
    }
    x
}

fn matmul(a: &[Vec<f64>], b: &[Vec<f64>]) -> Vec<Vec<f64>> {
    let n = a.len();
    (0..n)
        .map(|i| {
            (0..n)
                .map(|j| (0..n).map(|k| a[i][k] * b[k][j]).sum())
                .collect()
        })
        .collect()
}

fn transpose(a: &[Vec<f64>]) -> Vec<Vec<f64>> {
    let n = a.len();
    (0..n).map(|i| (0..n).map(|j| a[j][i]).collect()).collect()
}

/// A dense matrix (rows of equal length) as Clarabel's compressed sparse columns.
fn csc(rows: &[Vec<f64>]) -> CscMatrix<f64> {
    let (m, n) = (rows.len(), rows[0].len());
    let (mut colptr, mut rowval, mut nzval) = (vec![0], Vec::new(), Vec::new());
    for j in 0..n {
        for (i, row) in rows.iter().enumerate() {
            if row[j] != 0.0 {
                rowval.push(i);
                nzval.push(row[j]);
            }
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(m, n, colptr, rowval, nzval)
}

/// Solves `min q'x` subject to `b - A x` in `cones` and returns (status, value, x).
fn solve(
    q: &[f64],
    A: &[Vec<f64>],
    b: &[f64],
    cones: &[SupportedConeT<f64>],
) -> (SolverStatus, f64, Vec<f64>) {
    let P = CscMatrix::zeros((q.len(), q.len()));
    let settings = DefaultSettings {
        verbose: false,
        ..DefaultSettings::default()
    };
    let mut solver = DefaultSolver::new(&P, q, &csc(A), b, cones, settings).expect("valid data");
    solver.solve();
    let s = &solver.solution;
    (s.status, s.obj_val, s.x.clone())
}

/// `min <C, X>` subject to `trace X = 1`, `X` PSD has the value `lambda_min(C)`: here C is
/// the tridiagonal Toeplitz matrix tridiag(-1, 2, -1) of order 5, whose smallest eigenvalue
/// is 2 - 2 cos(pi / 6).
#[test]
fn smallest_eigenvalue_as_an_sdp() {
    let n: usize = 5;
    let C: Vec<Vec<f64>> = (0..n)
        .map(|i| {
            (0..n)
                .map(|j| match i.abs_diff(j) {
                    0 => 2.0,
                    1 => -1.0,
                    _ => 0.0,
                })
                .collect()
        })
        .collect();
    let q = svec(&C);
    let nvec = q.len();
    // Rows: trace(X) = 1 (zero cone), then svec(X) in the PSD cone (A = -I, b = 0).
    let mut A = vec![vec![0.0; nvec]];
    for j in 0..n {
        A[0][svec_index(j, j)] = 1.0;
    }
    for k in 0..nvec {
        let mut row = vec![0.0; nvec];
        row[k] = -1.0;
        A.push(row);
    }
    let mut b = vec![1.0];
    b.extend(vec![0.0; nvec]);
    let (status, value, x) = solve(&q, &A, &b, &[ZeroConeT(1), PSDTriangleConeT(n)]);

    assert_eq!(status, SolverStatus::Solved);
    let exact = 2.0 - 2.0 * (std::f64::consts::PI / 6.0).cos();
    assert!((value - exact).abs() < TOLERANCE, "{value} vs {exact}");
    // The optimum is v v' with v the eigenvector sin(k pi j / (n + 1)), normalized.
    let v: Vec<f64> = (1..=n)
        .map(|j| (std::f64::consts::PI * j as f64 / 6.0).sin() / 3f64.sqrt())
        .collect();
    let X = smat(&x, n);
    for i in 0..n {
        for j in 0..n {
            assert!((X[i][j] - v[i] * v[j]).abs() < 1e-5, "X[{i}][{j}]");
        }
    }
}

/// `min trace P` subject to `A'P + P A + Q <= 0`, `P >= 0`, with `A` stable, has the
/// solution of the Lyapunov equation `A'P + P A + Q = 0` as its optimum (any feasible P
/// exceeds it by the solution of a Lyapunov equation with a PSD right-hand side). The data
/// are built from the answer: a chosen `P*` and `A = -I + S`, `S` skew-symmetric, give
/// `Q = 2 P* + S P* - P* S`, positive definite for this small S.
#[test]
fn lyapunov_lmi_with_known_solution() {
    let n = 4;
    let P_star = vec![
        vec![2.0, 0.5, 0.0, 0.1],
        vec![0.5, 1.5, 0.3, 0.0],
        vec![0.0, 0.3, 1.0, 0.2],
        vec![0.1, 0.0, 0.2, 0.8],
    ];
    let S = [
        [0.0, 0.3, -0.1, 0.2],
        [-0.3, 0.0, 0.25, -0.1],
        [0.1, -0.25, 0.0, 0.15],
        [-0.2, 0.1, -0.15, 0.0],
    ];
    let A: Vec<Vec<f64>> = (0..n)
        .map(|i| {
            (0..n)
                .map(|j| S[i][j] - f64::from(u8::from(i == j)))
                .collect()
        })
        .collect();
    let lyap = |P: &[Vec<f64>]| -> Vec<Vec<f64>> {
        let (AtP, PA) = (matmul(&transpose(&A), P), matmul(P, &A));
        (0..n)
            .map(|i| (0..n).map(|j| AtP[i][j] + PA[i][j]).collect())
            .collect()
    };
    let Q: Vec<Vec<f64>> = lyap(&P_star)
        .iter()
        .map(|row| row.iter().map(|x| -x).collect())
        .collect();
    let nvec = n * (n + 1) / 2;
    // Column k of the linear map svec(P) -> svec(A'P + P A).
    let columns: Vec<Vec<f64>> = (0..nvec)
        .map(|k| {
            let mut e = vec![0.0; nvec];
            e[k] = 1.0;
            svec(&lyap(&smat(&e, n)))
        })
        .collect();
    // Rows: -(A'P + P A) - Q in the PSD cone, i.e. b - A x with A = L, b = -svec(Q); then
    // P in the PSD cone.
    let mut rows: Vec<Vec<f64>> = (0..nvec)
        .map(|r| (0..nvec).map(|k| columns[k][r]).collect())
        .collect();
    for k in 0..nvec {
        let mut row = vec![0.0; nvec];
        row[k] = -1.0;
        rows.push(row);
    }
    let mut b: Vec<f64> = svec(&Q).iter().map(|x| -x).collect();
    b.extend(vec![0.0; nvec]);
    let q = svec(
        &(0..n)
            .map(|i| {
                (0..n)
                    .map(|j| f64::from(u8::from(i == j)))
                    .collect::<Vec<_>>()
            })
            .collect::<Vec<_>>(),
    );
    let (status, value, x) = solve(&q, &rows, &b, &[PSDTriangleConeT(n), PSDTriangleConeT(n)]);

    assert_eq!(status, SolverStatus::Solved);
    let exact: f64 = (0..n).map(|i| P_star[i][i]).sum();
    assert!((value - exact).abs() < TOLERANCE, "{value} vs {exact}");
    let P = smat(&x, n);
    for i in 0..n {
        for j in 0..n {
            assert!((P[i][j] - P_star[i][j]).abs() < 1e-5, "P[{i}][{j}]");
        }
    }
}
