//! Property tests (proptest) on random problems. CARE: random stabilizable systems with
//! `n` in 2..=8 and `m` in 1..=3, some with a block of uncontrollable stable modes (not
//! reached by `B`, coupled one way into the controllable part or not, the block structure
//! optionally hidden by an orthogonal change of coordinates) and some with a cross term `N`
//! (`Q = Q0 + N R^-1 N'` with `Q0` PSD of any rank and scale 1e-2..1e2, so `Q - N R^-1 N'` is
//! PSD); cases too close to the edge of that domain (a mode with `Re >= -0.01` barely
//! reached by `B`, an eigenvalue of `A - B R^-1 N'` within 1e-3 of the imaginary axis) are
//! rejected. The solution must have a small residual (the report's, and one recomputed
//! here), be symmetric and PSD, stabilize the closed loop (checked on the returned
//! eigenvalues and, independently, by a Lyapunov certificate) and come with the gain
//! `R^-1 (B'X + N')`. Lyapunov: `lyap` against the Kronecker-product solution.

use nalgebra::DMatrix;
use proptest::collection::vec;
use proptest::prelude::*;
use ridelab_solver::{care, lyap, CareSettings, LyapSettings, Status};

fn rel(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
    (a - b).norm() / b.norm().max(f64::MIN_POSITIVE)
}

fn norm1(m: &DMatrix<f64>) -> f64 {
    m.column_iter()
        .map(|c| c.iter().map(|v| v.abs()).sum::<f64>())
        .fold(0.0, f64::max)
}

fn sym_max(m: &DMatrix<f64>) -> f64 {
    ((m + m.transpose()) * 0.5).symmetric_eigenvalues().max()
}

/// A problem `(A, B, Q, R, N)`.
#[derive(Debug, Clone)]
struct Problem {
    a: DMatrix<f64>,
    b: DMatrix<f64>,
    q: DMatrix<f64>,
    r: DMatrix<f64>,
    n: Option<DMatrix<f64>>,
}

#[derive(Debug, Clone)]
struct Raw {
    n: usize,
    m: usize,
    uncontrollable: usize,
    rank_q: usize,
    coupled: bool,
    cross: bool,
    rotated: bool,
    a: Vec<f64>,
    b: Vec<f64>,
    c: Vec<f64>,
    r: Vec<f64>,
    nn: Vec<f64>,
    rot: Vec<f64>,
    /// Distance of the uncontrollable block's numerical range from the imaginary axis.
    margin: f64,
    /// `Q0 = 10^q_exp C'C`.
    q_exp: f64,
}

fn raw() -> impl Strategy<Value = Raw> {
    (2usize..=8, 1usize..=3)
        .prop_flat_map(|(n, m)| {
            (
                (Just(n), Just(m), 0..n, 1..=n),
                (any::<bool>(), any::<bool>(), any::<bool>()),
                vec(-1.0..1.0f64, n * n),
                vec(-1.0..1.0f64, n * m),
                vec(-1.0..1.0f64, n * n),
                vec(-1.0..1.0f64, m * m),
                vec(-1.0..1.0f64, n * m),
                vec(-1.0..1.0f64, n * n),
                (1e-3..1.0f64, -2.0..2.0f64),
            )
        })
        .prop_map(
            |(
                (n, m, uncontrollable, rank_q),
                (coupled, cross, rotated),
                a,
                b,
                c,
                r,
                nn,
                rot,
                (margin, q_exp),
            )| Raw {
                n,
                m,
                uncontrollable,
                rank_q,
                coupled,
                cross,
                rotated,
                a,
                b,
                c,
                r,
                nn,
                rot,
                margin,
                q_exp,
            },
        )
}

fn build(raw: &Raw) -> Problem {
    let (n, m, k) = (raw.n, raw.m, raw.uncontrollable);
    let nc = n - k;
    let full = DMatrix::from_column_slice(n, n, &raw.a) * 2.0;
    let mut a = DMatrix::zeros(n, n);
    a.view_mut((0, 0), (nc, nc))
        .copy_from(&full.view((0, 0), (nc, nc)));
    if k > 0 {
        let a22 = full.view((nc, nc), (k, k)).into_owned();
        let shift = sym_max(&a22) + raw.margin;
        let a22 = &a22 - DMatrix::identity(k, k) * shift;
        a.view_mut((nc, nc), (k, k)).copy_from(&a22);
        if raw.coupled {
            a.view_mut((0, nc), (nc, k))
                .copy_from(&full.view((0, nc), (nc, k)));
        }
    }
    let mut b = DMatrix::from_column_slice(n, m, &raw.b);
    for r in nc..n {
        for c in 0..m {
            b[(r, c)] = 0.0;
        }
    }
    let c = DMatrix::from_column_slice(n, n, &raw.c);
    let c = c.rows(0, raw.rank_q).into_owned();
    let q0 = c.transpose() * &c * 10f64.powf(raw.q_exp);
    let l = DMatrix::from_column_slice(m, m, &raw.r);
    let r = &l * l.transpose() + DMatrix::identity(m, m) * 0.1;
    let mut nmat = if raw.cross {
        Some(DMatrix::from_column_slice(n, m, &raw.nn))
    } else {
        None
    };
    let mut q = match &nmat {
        Some(nm) => {
            let rinv_nt = r.clone().cholesky().expect("R > 0").solve(&nm.transpose());
            &q0 + nm * rinv_nt
        }
        None => q0,
    };
    if raw.rotated {
        let u = DMatrix::from_column_slice(n, n, &raw.rot).qr().q();
        a = &u * a * u.transpose();
        b = &u * b;
        q = &u * q * u.transpose();
        if let Some(nm) = nmat.as_mut() {
            *nm = &u * &*nm;
        }
    }
    // Exact symmetry, as a caller would pass it.
    q = (&q + q.transpose()) * 0.5;
    Problem {
        a,
        b,
        q,
        r,
        n: nmat,
    }
}

/// Whether the problem is in the domain the properties speak of, with some room: every mode
/// of `A` with `Re >= -0.01` is reached by `B` (PBH: `sigma_min([A - lambda I, B]) >= 1e-3
/// ||[A, B]||`), and the reduced `A - B R^-1 N'` has no eigenvalue within 1e-3 of the
/// imaginary axis (where a `Q0` of low rank could leave a mode unobserved). Shrinking
/// otherwise wanders out of the domain (to `B = 0`, say).
fn well_posed(p: &Problem) -> bool {
    let n = p.a.nrows();
    let scale = p.a.norm().max(p.b.norm());
    for l in p.a.complex_eigenvalues().iter() {
        if l.re < -0.01 {
            continue;
        }
        let mut pbh = DMatrix::<nalgebra::Complex<f64>>::zeros(n, n + p.b.ncols());
        for c in 0..n {
            for r in 0..n {
                pbh[(r, c)] = nalgebra::Complex::new(p.a[(r, c)], 0.0);
            }
            pbh[(c, c)] -= l;
        }
        for c in 0..p.b.ncols() {
            for r in 0..n {
                pbh[(r, n + c)] = nalgebra::Complex::new(p.b[(r, c)], 0.0);
            }
        }
        if pbh.singular_values().min() < 1e-3 * scale {
            return false;
        }
    }
    let ar = match &p.n {
        Some(nm) => &p.a - &p.b * p.r.clone().lu().solve(&nm.transpose()).expect("R > 0"),
        None => p.a.clone(),
    };
    ar.complex_eigenvalues().iter().all(|l| l.re.abs() >= 1e-3)
}

/// `(I (x) M + M (x) I) vec(P) = -vec(W)`; `None` if singular to working precision.
fn kron_lyap(m: &DMatrix<f64>, w: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let n = m.nrows();
    let i = DMatrix::<f64>::identity(n, n);
    let op = i.kronecker(m) + m.kronecker(&i);
    let rhs = -DMatrix::from_column_slice(n * n, 1, w.as_slice());
    let v = op.lu().solve(&rhs)?;
    Some(DMatrix::from_column_slice(n, n, v.as_slice()))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn care_solution_is_stabilizing_and_accurate(raw in raw()) {
        let p = build(&raw);
        prop_assume!(well_posed(&p));
        let p_ctx = format!(
            "n={} m={} uncontrollable={} coupled={} rotated={} cross={} rank_q={}\n{:?}",
            raw.n, raw.m, raw.uncontrollable, raw.coupled, raw.rotated, raw.cross, raw.rank_q, p
        );
        let sol = care(&p.a, &p.b, &p.q, &p.r, p.n.as_ref(), &CareSettings::default());
        prop_assert!(sol.is_ok(), "{:?} for {}", sol.as_ref().err(), p_ctx);
        let sol = sol.expect("checked");
        let x = &sol.x;
        let nx = x.norm().max(f64::MIN_POSITIVE);

        prop_assert!(sol.report.residual <= 1e-11, "residual {:e} for {}", sol.report.residual, p_ctx);
        prop_assert_eq!(sol.report.status, Status::Converged);
        prop_assert!(x.iter().chain(sol.k.iter()).all(|v| v.is_finite()));

        let asym = (x - x.transpose()).norm() / nx;
        prop_assert!(asym <= 1e-13, "asymmetry {:e}", asym);
        let min = x.clone().symmetric_eigenvalues().min();
        // (Relative to ||X||, plus rounding level of the data for an X that is zero.)
        prop_assert!(min >= -1e-10 * nx - 1e-15 * p.q.norm(), "min eigenvalue {:e}, ||X|| {:e} for {}", min, nx, p_ctx);

        // K = R^-1 (B'X + N').
        let mut bxn = p.b.transpose() * x;
        if let Some(nm) = &p.n {
            bxn += nm.transpose();
        }
        let k = p.r.clone().lu().solve(&bxn).expect("R invertible");
        prop_assert!(rel(&sol.k, &k) <= 1e-11, "K {} vs {}", sol.k, k);

        // The closed loop: the returned eigenvalues are in the open left half plane and
        // sum to the trace of A - B K ...
        let acl = &p.a - &p.b * &sol.k;
        prop_assert_eq!(sol.closed_loop_eigenvalues.len(), p.a.nrows());
        prop_assert!(sol.closed_loop_eigenvalues.iter().all(|l| l.re < 0.0),
            "closed loop {:?}", sol.closed_loop_eigenvalues);
        let tr: f64 = sol.closed_loop_eigenvalues.iter().map(|l| l.re).sum();
        prop_assert!((tr - acl.trace()).abs() <= 1e-9 * acl.norm() * acl.nrows() as f64,
            "trace {} vs eigenvalue sum {}", acl.trace(), tr);
        // ... and, independently, (A - BK)' P + P (A - BK) + I = 0 has a positive definite
        // solution (Lyapunov's theorem).
        let cert = kron_lyap(&acl.transpose(), &DMatrix::identity(acl.nrows(), acl.nrows()));
        prop_assert!(cert.is_some(), "Lyapunov operator of the closed loop is singular");
        let cert = cert.expect("checked");
        let cert = (&cert + cert.transpose()) * 0.5;
        prop_assert!(cert.clone().cholesky().is_some(),
            "closed-loop Lyapunov certificate not positive definite: {}", cert);

        // The residual recomputed here: Res = A_r'X + X A_r - X G X + Q_r with
        // A_r = A - B R^-1 N', Q_r = Q - N R^-1 N', G = B R^-1 B', relative to
        // ||Q||_1 + ||N R^-1 N'||_1 + 2 ||A_r||_1 ||X||_1 + ||G||_1 ||X||_1^2: the CAREX measure
        // of the report, with the size of Q and N R^-1 N' in place of that of Q_r (Q_r is
        // only known to rounding of those, and is zero when Q0 is).
        let zero = DMatrix::zeros(p.b.nrows(), p.b.ncols());
        let nm = p.n.as_ref().unwrap_or(&zero);
        let rlu = p.r.clone().lu();
        let rinv_nt = rlu.solve(&nm.transpose()).expect("R invertible");
        let ar = &p.a - &p.b * &rinv_nt;
        let qr = &p.q - nm * &rinv_nt;
        let qr = (&qr + qr.transpose()) * 0.5;
        let g = &p.b * rlu.solve(&p.b.transpose()).expect("R invertible");
        let lin = ar.transpose() * x;
        let res = &lin + lin.transpose() - x * &g * x + &qr;
        let x1 = norm1(x);
        let den = norm1(&p.q) + norm1(&(nm * &rinv_nt)) + 2.0 * norm1(&ar) * x1
            + norm1(&g) * x1 * x1;
        // (X = 0 when A_r is stable and Q = 0: then the residual itself must vanish.)
        let own = if den == 0.0 { norm1(&res) } else { norm1(&res) / den };
        prop_assert!(own <= 1e-11, "own residual {:e} for {}", own, p_ctx);
    }

    #[test]
    fn lyap_matches_kronecker(
        (a, w) in (1usize..=10).prop_flat_map(|n| (
            vec(-1.0..1.0f64, n * n),
            vec(-1.0..1.0f64, n * n),
            vec(-1.0..1.0f64, n * n),
            0.05..1.0f64,
            any::<bool>(),
        ).prop_map(move |(m, s, w, margin, shifted)| {
            let m = DMatrix::from_column_slice(n, n, &m) * 2.0;
            let a = if shifted {
                &m - DMatrix::identity(n, n) * (sym_max(&m) + margin)
            } else {
                let s = DMatrix::from_column_slice(n, n, &s);
                -(&s * s.transpose() + DMatrix::identity(n, n) * margin) + (&m - m.transpose())
            };
            let w = DMatrix::from_column_slice(n, n, &w);
            (a, &w + w.transpose())
        }))
    ) {
        let sol = lyap(&a, &w, &LyapSettings::default());
        prop_assert!(sol.is_ok(), "{:?}", sol.as_ref().err());
        let sol = sol.expect("checked");
        let want = kron_lyap(&a, &w).expect("stable A: non-singular operator");
        let err = rel(&sol.p, &want);
        prop_assert!(err <= 1e-10, "relative difference {:e} for A = {}, W = {}", err, a, w);
        prop_assert_eq!(&sol.p, &sol.p.transpose());
        prop_assert!(sol.report.residual <= 1e-12, "residual {:e}", sol.report.residual);
        prop_assert!(sol.eigenvalues.iter().all(|l| l.re < 0.0));
    }
}
