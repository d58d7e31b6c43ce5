//! The lanes of the Monte Carlo kernel as one value: `L` samples' numbers side by side and
//! the few operations the right side and RK4 use. Every operation is the IEEE operation
//! lane by lane (`mul_add` rounded once), so every implementation gives the same bits:
//!
//! - [`Portable`]: `[f64; L]` element-wise, for any target (the compiler vectorizes what it
//!   can);
//! - `Avx2x4` (x86-64): one `__m256d` with AVX2 and FMA3 intrinsics.
//!   Written element-wise, LLVM's vectorizer mixed 128- and 256-bit operations with
//!   insertions and extractions between them; the intrinsics leave it nothing to decide.
//!
//! A value is created from another one ([`Vector::splat`], [`Vector::load`] take `self`), so
//! the first one decides the implementation; for the AVX2 types it is made by an `unsafe`
//! constructor that the caller may use only after detecting the CPU's features, and a value's
//! existence then proves them for every operation on it.

use std::ops::{Add, Mul, Sub};

/// `L` lanes of `f64` (see the module's documentation).
pub(crate) trait Vector<const L: usize>:
    Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self>
{
    /// `v` in every lane.
    fn splat(self, v: f64) -> Self;
    fn load(self, a: &[f64; L]) -> Self;
    fn to_array(self) -> [f64; L];
    /// `self * a + b`, rounded once.
    fn mul_add(self, a: Self, b: Self) -> Self;
    fn abs(self) -> Self;
    /// `f` of every lane (scalar code).
    #[inline(always)]
    fn map(self, f: impl Fn(f64) -> f64) -> Self {
        self.load(&self.to_array().map(f))
    }
}

/// `[f64; L]` element-wise.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Portable<const L: usize>(pub [f64; L]);

macro_rules! portable_op {
    ($trait:ident, $f:ident, $op:tt) => {
        impl<const L: usize> $trait for Portable<L> {
            type Output = Self;
            #[inline(always)]
            fn $f(self, o: Self) -> Self {
                Self(std::array::from_fn(|l| self.0[l] $op o.0[l]))
            }
        }
    };
}
portable_op!(Add, add, +);
portable_op!(Sub, sub, -);
portable_op!(Mul, mul, *);

impl<const L: usize> Vector<L> for Portable<L> {
    #[inline(always)]
    fn splat(self, v: f64) -> Self {
        Self([v; L])
    }
    #[inline(always)]
    fn load(self, a: &[f64; L]) -> Self {
        Self(*a)
    }
    #[inline(always)]
    fn to_array(self) -> [f64; L] {
        self.0
    }
    #[inline(always)]
    fn mul_add(self, a: Self, b: Self) -> Self {
        Self(std::array::from_fn(|l| self.0[l].mul_add(a.0[l], b.0[l])))
    }
    #[inline(always)]
    fn abs(self) -> Self {
        Self(self.0.map(f64::abs))
    }
}

#[cfg(target_arch = "x86_64")]
pub(crate) use avx2::Avx2x4;

#[cfg(target_arch = "x86_64")]
mod avx2 {
    // SAFETY (for every `unsafe` block of this module): the intrinsics need AVX and FMA3,
    // which the existence of a value proves: values are made only by `zero`, whose contract
    // is that the CPU has AVX2 and FMA, and by operations on values.

    use super::Vector;
    use std::arch::x86_64::{
        __m256d, _mm256_add_pd, _mm256_andnot_pd, _mm256_fmadd_pd, _mm256_loadu_pd, _mm256_mul_pd,
        _mm256_set1_pd, _mm256_setzero_pd, _mm256_storeu_pd, _mm256_sub_pd,
    };
    use std::ops::{Add, Mul, Sub};

    /// Four lanes in one AVX2 register.
    #[derive(Debug, Clone, Copy)]
    pub(crate) struct Avx2x4(__m256d);

    impl Avx2x4 {
        /// Zero in every lane.
        ///
        /// # Safety
        ///
        /// The CPU must have AVX2 and FMA.
        #[inline(always)]
        pub(crate) unsafe fn zero() -> Self {
            Self(unsafe { _mm256_setzero_pd() })
        }
    }

    macro_rules! binary {
        ($trait:ident, $f:ident, $intrinsic:ident) => {
            impl $trait for Avx2x4 {
                type Output = Self;
                #[inline(always)]
                fn $f(self, o: Self) -> Self {
                    Self(unsafe { $intrinsic(self.0, o.0) })
                }
            }
        };
    }
    binary!(Add, add, _mm256_add_pd);
    binary!(Sub, sub, _mm256_sub_pd);
    binary!(Mul, mul, _mm256_mul_pd);

    /// The sign bit of every lane.
    #[inline(always)]
    unsafe fn sign() -> __m256d {
        unsafe { _mm256_set1_pd(-0.0) }
    }

    impl Vector<4> for Avx2x4 {
        #[inline(always)]
        fn splat(self, v: f64) -> Self {
            Self(unsafe { _mm256_set1_pd(v) })
        }
        #[inline(always)]
        fn load(self, a: &[f64; 4]) -> Self {
            Self(unsafe { _mm256_loadu_pd(a.as_ptr()) })
        }
        #[inline(always)]
        fn to_array(self) -> [f64; 4] {
            let mut a = [0.0; 4];
            unsafe { _mm256_storeu_pd(a.as_mut_ptr(), self.0) };
            a
        }
        #[inline(always)]
        fn mul_add(self, a: Self, b: Self) -> Self {
            Self(unsafe { _mm256_fmadd_pd(self.0, a.0, b.0) })
        }
        #[inline(always)]
        fn abs(self) -> Self {
            Self(unsafe { _mm256_andnot_pd(sign(), self.0) })
        }
    }
}
