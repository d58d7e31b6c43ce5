//! Properties on random sizes and entries: `dgemm_` against the defining triple sum,
//! `dsyevr_` against its defining identities (A v = lambda v, V'V = I, ascending, trace) and
//! `dgesdd_` against its own (A = U diag(s) V', orthonormal factors, descending, the
//! Frobenius norm).

#![allow(clippy::needless_range_loop)] // index loops read as the equations they check

use std::ffi::{c_char, c_int};

use blas_sys::dgemm_;
use lapack_sys::{dgesdd_, dsyevr_};
use proptest::prelude::*;
use ridelab_lapack as _;

fn entries(len: usize) -> impl Strategy<Value = Vec<f64>> {
    prop::collection::vec(-10.0..10.0f64, len)
}

/// Dimensions (m, n, k), transposes, padding of the leading dimensions, and entries.
type GemmCase = ((usize, usize, usize), (bool, bool), usize, Vec<f64>);

fn gemm_case() -> impl Strategy<Value = GemmCase> {
    (
        1..9usize,
        1..9usize,
        0..9usize,
        any::<(bool, bool)>(),
        0..3usize,
    )
        .prop_flat_map(|(m, n, k, t, pad)| {
            let len = (m.max(k) + pad) * m.max(k).max(n) * 3;
            (Just((m, n, k)), Just(t), Just(pad), entries(len))
        })
}

proptest! {
    #[test]
    fn gemm_matches_the_triple_sum(((m, n, k), (ta, tb), pad, x) in gemm_case()) {
        let (ra, ca) = if ta { (k, m) } else { (m, k) };
        let (rb, cb) = if tb { (n, k) } else { (k, n) };
        let (lda, ldb, ldc) = (ra.max(1) + pad, rb.max(1) + pad, m + pad);
        let a = &x[..lda * ca.max(1)];
        let b = &x[lda * ca.max(1)..lda * ca.max(1) + ldb * cb.max(1)];
        let c0: Vec<f64> = x[..ldc * n].iter().map(|v| v * 0.5).collect();
        let op_a = |i: usize, l: usize| if ta { a[l + i * lda] } else { a[i + l * lda] };
        let op_b = |l: usize, j: usize| if tb { b[j + l * ldb] } else { b[l + j * ldb] };
        let (alpha, beta) = (1.5, -0.5);
        let mut c = c0.clone();
        let chars = [ta, tb].map(|t| (if t { b'T' } else { b'N' }) as c_char);
        let dims = [m, n, k, lda, ldb, ldc].map(|d| d as c_int);
        unsafe {
            dgemm_(&chars[0], &chars[1], &dims[0], &dims[1], &dims[2], &alpha, a.as_ptr(),
                &dims[3], b.as_ptr(), &dims[4], &beta, c.as_mut_ptr(), &dims[5]);
        }
        for j in 0..n {
            for i in 0..ldc {
                let expected = if i < m {
                    alpha * (0..k).map(|l| op_a(i, l) * op_b(l, j)).sum::<f64>()
                        + beta * c0[i + j * ldc]
                } else {
                    c0[i + j * ldc]
                };
                prop_assert!((c[i + j * ldc] - expected).abs() < 1e-11);
            }
        }
    }

    #[test]
    fn syevr_satisfies_the_eigen_identities(
        (n, x) in (1..16usize).prop_flat_map(|n| (Just(n), entries(n * n)))
    ) {
        let full = |i: usize, j: usize| x[i.min(j) + i.max(j) * n];
        let mut a: Vec<f64> = (0..n * n).map(|p| full(p % n, p / n)).collect();
        let ni = n as c_int;
        let (mut m, mut info) = (0, 0);
        let (mut w, mut z, mut isuppz) = (vec![0.0; n], vec![0.0; n * n], vec![0; 2 * n]);
        let (mut work, mut iwork) = (vec![0.0; 26 * n], vec![0; 10 * n]);
        let (lwork, liwork) = (26 * ni, 10 * ni);
        unsafe {
            dsyevr_(&(b'V' as c_char), &(b'A' as c_char), &(b'U' as c_char), &ni,
                a.as_mut_ptr(), &ni, &0.0, &0.0, &0, &0, &-1.0, &mut m, w.as_mut_ptr(),
                z.as_mut_ptr(), &ni, isuppz.as_mut_ptr(), work.as_mut_ptr(), &lwork,
                iwork.as_mut_ptr(), &liwork, &mut info);
        }
        prop_assert_eq!((info, m), (0, ni));
        let scale = 10.0 * n as f64;
        prop_assert!(w.windows(2).all(|p| p[0] <= p[1]));
        let trace: f64 = (0..n).map(|i| full(i, i)).sum();
        prop_assert!((w.iter().sum::<f64>() - trace).abs() < 1e-12 * scale * n as f64);
        for k in 0..n {
            for l in 0..n {
                let dot: f64 = (0..n).map(|i| z[i + k * n] * z[i + l * n]).sum();
                prop_assert!((dot - f64::from(u8::from(k == l))).abs() < 1e-12 * n as f64);
            }
            for i in 0..n {
                let av: f64 = (0..n).map(|j| full(i, j) * z[j + k * n]).sum();
                prop_assert!((av - w[k] * z[i + k * n]).abs() < 1e-13 * scale * n as f64);
            }
        }
    }

    #[test]
    fn gesdd_satisfies_the_svd_identities(
        (m, n, x) in (1..10usize, 1..10usize)
            .prop_flat_map(|(m, n)| (Just(m), Just(n), entries(m * n)))
    ) {
        let mn = m.min(n);
        let mut a = x.clone();
        let (mi, ni, mni) = (m as c_int, n as c_int, mn as c_int);
        let (mut s, mut u, mut vt) = (vec![0.0; mn], vec![0.0; m * mn], vec![0.0; mn * n]);
        let lwork = (4 * mn * mn + 7 * mn) as c_int;
        let (mut work, mut iwork, mut info) = (vec![0.0; lwork as usize], vec![0; 8 * mn], 0);
        unsafe {
            dgesdd_(&(b'S' as c_char), &mi, &ni, a.as_mut_ptr(), &mi, s.as_mut_ptr(),
                u.as_mut_ptr(), &mi, vt.as_mut_ptr(), &mni, work.as_mut_ptr(), &lwork,
                iwork.as_mut_ptr(), &mut info);
        }
        prop_assert_eq!(info, 0);
        prop_assert!(s.windows(2).all(|p| p[0] >= p[1]) && s[mn - 1] >= 0.0);
        let frobenius: f64 = x.iter().map(|v| v * v).sum();
        let sum_s2: f64 = s.iter().map(|v| v * v).sum();
        prop_assert!((frobenius - sum_s2).abs() < 1e-11 * frobenius.max(1.0));
        let tol = 1e-12 * 10.0 * (m * n) as f64;
        for i in 0..m {
            for j in 0..n {
                let r: f64 = (0..mn).map(|k| u[i + k * m] * s[k] * vt[k + j * mn]).sum();
                prop_assert!((r - x[i + j * m]).abs() < tol);
            }
        }
        for k in 0..mn {
            for l in 0..mn {
                let delta = f64::from(u8::from(k == l));
                let uu: f64 = (0..m).map(|i| u[i + k * m] * u[i + l * m]).sum();
                let vv: f64 = (0..n).map(|j| vt[k + j * mn] * vt[l + j * mn]).sum();
                prop_assert!((uu - delta).abs() < 1e-12 * 10.0 && (vv - delta).abs() < 1e-12 * 10.0);
            }
        }
    }
}
