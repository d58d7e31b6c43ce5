//! The fast Fourier transform on lanes: `L` independent complex sequences side by side
//! (`[f64; L]` per element), of a length `2^k` or `3 2^k`. Radix 2, decimation in time
//! (Cooley & Tukey 1965), two stages a pass; a length `3 2^k` is first decimated by 3 (three
//! transforms of length `2^k` on the strided thirds, then a twiddled 3-point DFT), so that
//! the road generator's period can be chosen within a factor 4/3 of the run instead of 2.
//! Each lane performs exactly the operations a scalar transform would, so the result of a
//! lane does not depend on `L` or on the instruction set. Used by the `fft` road generator
//! (inverse, `L` samples at once) and by the Welch estimate of the road PSD (forward, one
//! lane).
//!
//! [`Plan::transform_placed`] takes its input already permuted ([`Plan::position`]: bit
//! reversed, within each third for `3 2^k`), so that a caller that writes its input once
//! anyway (the road generator) saves the permutation's pass of random accesses and the
//! thirds' scratch copy, and the transform runs in place; [`Plan::transform`] is the same
//! transform of an input in natural order. Both give the same bits.

/// Twiddle factors and the bit-reversal permutation of one length and direction.
#[derive(Debug, Clone)]
pub struct Plan {
    n: usize,
    /// The length of the radix-2 transforms: `n`, or `n / 3`.
    m: usize,
    /// `exp(sign i 2 pi k / m)` for `k < m / 2`, real and imaginary parts.
    twiddle: Vec<(f64, f64)>,
    reverse: Vec<u32>,
    /// For `n = 3 m`: `exp(sign i 2 pi k / n)` and `exp(sign i 2 pi 2k / n)`, `k < m`, and
    /// `sign sqrt(3) / 2`; empty for a power of two.
    thirds: Vec<((f64, f64), (f64, f64))>,
    root3: f64,
}

impl Plan {
    /// A plan for `sum_k x_k exp(sign i 2 pi j k / n)` (`inverse`: sign +1, unnormalized).
    /// `n` must be `2^k >= 2` or `3 2^k >= 6`.
    pub fn new(n: usize, inverse: bool) -> Self {
        let m = if n % 3 == 0 { n / 3 } else { n };
        assert!(m.is_power_of_two() && m >= 2, "FFT length {n}");
        let sign = if inverse { 1.0 } else { -1.0 };
        let turn = |k: usize, n: usize| {
            let angle = 2.0 * std::f64::consts::PI * k as f64 / n as f64;
            (angle.cos(), sign * angle.sin())
        };
        let twiddle = (0..m / 2).map(|k| turn(k, m)).collect();
        let bits = m.trailing_zeros();
        let reverse = (0..m as u32)
            .map(|i| i.reverse_bits() >> (32 - bits))
            .collect();
        let thirds = if m == n {
            Vec::new()
        } else {
            (0..m).map(|k| (turn(k, n), turn(2 * k, n))).collect()
        };
        Self {
            n,
            m,
            twiddle,
            reverse,
            thirds,
            root3: sign * 0.75f64.sqrt(),
        }
    }

    /// The length of `n` or more that a plan takes (`2^k` or `3 2^k`, at least 2): the
    /// smallest.
    pub fn length_at_least(n: usize) -> usize {
        let two = n.max(2).next_power_of_two();
        let three = 3 * n.max(6).div_ceil(3).next_power_of_two();
        two.min(three)
    }

    pub fn len(&self) -> usize {
        self.n
    }

    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Where input `k` goes for [`Self::transform_placed`]: `rev(k)` for a power of two,
    /// `(k mod 3) m + rev(k div 3)` for `n = 3 m`, with `rev` the bit reversal of length `m`
    /// (the thirds `x_(3 j + s)` side by side, each in bit-reversed order).
    #[inline(always)]
    pub fn position(&self, k: usize) -> usize {
        if self.m == self.n {
            self.reverse[k] as usize
        } else {
            (k % 3) * self.m + self.reverse[k / 3] as usize
        }
    }

    /// Transforms `re + i im` in place, lane by lane.
    #[inline(always)]
    pub fn transform<const L: usize>(&self, re: &mut [[f64; L]], im: &mut [[f64; L]]) {
        let n = self.n;
        assert!(re.len() == n && im.len() == n);
        if self.m == n {
            for i in 0..n {
                let j = self.reverse[i] as usize;
                if j > i {
                    re.swap(i, j);
                    im.swap(i, j);
                }
            }
        } else {
            let (sr, si) = (re.to_vec(), im.to_vec());
            for k in 0..n {
                let at = self.position(k);
                re[at] = sr[k];
                im[at] = si[k];
            }
        }
        self.transform_placed(re, im);
    }

    /// The transform of the input `x_k` stored at [`Self::position`]`(k)`, in place, the
    /// output in natural order; the bits of [`Self::transform`].
    #[inline(always)]
    pub fn transform_placed<const L: usize>(&self, re: &mut [[f64; L]], im: &mut [[f64; L]]) {
        let (n, m) = (self.n, self.m);
        assert!(re.len() == n && im.len() == n);
        if m == n {
            self.passes(re, im);
            return;
        }
        // X_(k + q m) = sum_s w^(s (k + q m)) Y_s(k), w = exp(sign i 2 pi / n), with Y_s
        // the transform of length m of x_(3 j + s) (third s, in place): three radix-2
        // transforms, then per k the twiddles of thirds 1 and 2 and a 3-point DFT, which
        // reads and writes the same three places.
        for s in 0..3 {
            let block = s * m..(s + 1) * m;
            self.passes(&mut re[block.clone()], &mut im[block]);
        }
        for k in 0..m {
            let ((w1r, w1i), (w2r, w2i)) = self.thirds[k];
            let (a_r, a_i) = (re[k], im[k]);
            let (y1r, y1i) = (re[m + k], im[m + k]);
            let (y2r, y2i) = (re[2 * m + k], im[2 * m + k]);
            let (mut x0r, mut x0i, mut x1r, mut x1i, mut x2r, mut x2i) =
                ([0.0; L], [0.0; L], [0.0; L], [0.0; L], [0.0; L], [0.0; L]);
            for l in 0..L {
                let (ar, ai) = (a_r[l], a_i[l]);
                let (yr, yi) = (y1r[l], y1i[l]);
                let (br, bi) = (yr.mul_add(w1r, -(yi * w1i)), yr.mul_add(w1i, yi * w1r));
                let (yr, yi) = (y2r[l], y2i[l]);
                let (cr, ci) = (yr.mul_add(w2r, -(yi * w2i)), yr.mul_add(w2i, yi * w2r));
                // X_k = a + b + c and X_(k + m), X_(k + 2m) = a - (b + c) / 2 +- i d,
                // d = sign sqrt(3) / 2 (b - c), from exp(sign i 2 pi / 3) = -1/2 + sign i
                // sqrt(3) / 2.
                let (tr, ti) = (br + cr, bi + ci);
                let (dr, di) = ((br - cr) * self.root3, (bi - ci) * self.root3);
                let (ur, ui) = (tr.mul_add(-0.5, ar), ti.mul_add(-0.5, ai));
                x0r[l] = ar + tr;
                x0i[l] = ai + ti;
                x1r[l] = ur - di;
                x1i[l] = ui + dr;
                x2r[l] = ur + di;
                x2i[l] = ui - dr;
            }
            (re[k], im[k]) = (x0r, x0i);
            (re[k + m], im[k + m]) = (x1r, x1i);
            (re[k + 2 * m], im[k + 2 * m]) = (x2r, x2i);
        }
    }

    /// The butterflies of the radix-2 transform of length `m`, in place, on an input in
    /// bit-reversed order.
    #[inline(always)]
    fn passes<const L: usize>(&self, re: &mut [[f64; L]], im: &mut [[f64; L]]) {
        let n = self.m;
        debug_assert!(re.len() == n && im.len() == n);
        // Radix 2, two stages per pass where it can: the butterflies of spans len and 2 len
        // on the four elements they share, in registers, are the butterflies of the two
        // stages on the same values (the same bits), with half the passes over memory.
        let mut len = 2;
        if n.trailing_zeros() % 2 == 1 {
            for start in (0..n).step_by(2) {
                let (a, b) = butterfly(
                    re[start],
                    im[start],
                    re[start + 1],
                    im[start + 1],
                    (1.0, 0.0),
                );
                (re[start], im[start], re[start + 1], im[start + 1]) = (a.0, a.1, b.0, b.1);
            }
            len = 4;
        }
        while len < n {
            let half = len / 2;
            let (stride, stride2) = (n / len, n / (2 * len));
            for start in (0..n).step_by(2 * len) {
                for k in 0..half {
                    let (i0, i1) = (start + k, start + k + half);
                    let (i2, i3) = (i0 + len, i1 + len);
                    let w = self.twiddle[k * stride];
                    let (x0, x1) = butterfly(re[i0], im[i0], re[i1], im[i1], w);
                    let (x2, x3) = butterfly(re[i2], im[i2], re[i3], im[i3], w);
                    let (y0, y2) = butterfly(x0.0, x0.1, x2.0, x2.1, self.twiddle[k * stride2]);
                    let (y1, y3) =
                        butterfly(x1.0, x1.1, x3.0, x3.1, self.twiddle[(k + half) * stride2]);
                    (re[i0], im[i0], re[i2], im[i2]) = (y0.0, y0.1, y2.0, y2.1);
                    (re[i1], im[i1], re[i3], im[i3]) = (y1.0, y1.1, y3.0, y3.1);
                }
            }
            len *= 4;
        }
    }
}

type Lane<const L: usize> = ([f64; L], [f64; L]);

/// `(a + w b, a - w b)` on lanes, for complex a, b and twiddle w.
#[inline(always)]
fn butterfly<const L: usize>(
    ra: [f64; L],
    ia: [f64; L],
    rb: [f64; L],
    ib: [f64; L],
    (wr, wi): (f64, f64),
) -> (Lane<L>, Lane<L>) {
    let (mut ra2, mut ia2, mut rb2, mut ib2) = ([0.0; L], [0.0; L], [0.0; L], [0.0; L]);
    for l in 0..L {
        // w b with fused products (`mul_add` is rounded once: the same bits on every path).
        let tr = rb[l].mul_add(wr, -(ib[l] * wi));
        let ti = rb[l].mul_add(wi, ib[l] * wr);
        rb2[l] = ra[l] - tr;
        ib2[l] = ia[l] - ti;
        ra2[l] = ra[l] + tr;
        ia2[l] = ia[l] + ti;
    }
    ((ra2, ia2), (rb2, ib2))
}

/// The two-sided PSD of a series sampled every `dt` by Welch's method: segments of
/// `segment` points overlapping by half, a Hann window, periodograms averaged. Returns the
/// estimate at `w_k = 2 pi k / (segment dt)`, `k = 0 ..= segment / 2`, normalized so that
/// its integral over `[-pi/dt, pi/dt]` is the series' mean square.
///
/// ## Reference
///
/// Welch, P. D. (1967), "The use of fast Fourier transform for the estimation of power
/// spectra", *IEEE Trans. Audio and Electroacoustics* 15(2).
pub fn welch(series: &[f64], segment: usize, dt: f64, plan: &Plan) -> Vec<f64> {
    welch_lanes::<4>(series, segment, dt, plan)
}

/// [`welch`] with `L` segments transformed side by side. Each segment's periodogram is the
/// one-lane transform's (each lane does the scalar operations), and they are added in
/// segment order, so the result does not depend on `L`. Inlined, so that it runs at the
/// width of the caller's code path.
#[inline(always)]
pub(crate) fn welch_lanes<const L: usize>(
    series: &[f64],
    segment: usize,
    dt: f64,
    plan: &Plan,
) -> Vec<f64> {
    debug_assert_eq!(plan.len(), segment);
    let window: Vec<f64> = (0..segment)
        .map(|j| {
            let s = (std::f64::consts::PI * j as f64 / segment as f64).sin();
            s * s
        })
        .collect();
    let power: f64 = window.iter().map(|w| w * w).sum();
    let mut psd = vec![0.0; segment / 2 + 1];
    let segments = if series.len() >= segment {
        (series.len() - segment) / (segment / 2) + 1
    } else {
        0
    };
    let mut re = vec![[0.0; L]; segment];
    let mut im = vec![[0.0; L]; segment];
    for group in (0..segments).step_by(L) {
        let count = (segments - group).min(L);
        for l in 0..L {
            let start = (group + l.min(count - 1)) * (segment / 2);
            let x = &series[start..start + segment];
            for ((r, &v), &w) in re.iter_mut().zip(x).zip(&window) {
                r[l] = v * w;
            }
        }
        im.iter_mut().for_each(|v| *v = [0.0; L]);
        plan.transform(&mut re, &mut im);
        for l in 0..count {
            for (k, p) in psd.iter_mut().enumerate() {
                *p += re[k][l] * re[k][l] + im[k][l] * im[k][l];
            }
        }
    }
    let scale = dt / (2.0 * std::f64::consts::PI * power * segments.max(1) as f64);
    psd.iter_mut().for_each(|p| *p *= scale);
    psd
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn welch_gives_the_same_bits_for_any_number_of_segments_side_by_side() {
        let series: Vec<f64> = (0..1000).map(|j| ((j * j) % 17) as f64 - 8.0).collect();
        let plan = Plan::new(64, false);
        let one = welch_lanes::<1>(&series, 64, 0.01, &plan);
        assert_eq!(one, welch_lanes::<4>(&series, 64, 0.01, &plan));
        assert_eq!(one, welch_lanes::<8>(&series, 64, 0.01, &plan));
    }

    #[test]
    fn two_stages_a_pass_give_the_bits_of_one_stage_a_pass() {
        for n in [2, 4, 8, 32, 64, 128] {
            for inverse in [false, true] {
                let plan = Plan::new(n, inverse);
                let mut re: Vec<[f64; 2]> = (0..n)
                    .map(|j| [(j as f64 * 0.37).sin(), -(j as f64).sqrt()])
                    .collect();
                let mut im: Vec<[f64; 2]> =
                    (0..n).map(|j| [0.1 * j as f64, (j % 3) as f64]).collect();
                let (mut r2, mut i2) = (re.clone(), im.clone());
                plan.transform(&mut re, &mut im);
                // One radix-2 stage a pass, as the transform was first written.
                for i in 0..n {
                    let j = plan.reverse[i] as usize;
                    if j > i {
                        r2.swap(i, j);
                        i2.swap(i, j);
                    }
                }
                let mut len = 2;
                while len <= n {
                    for start in (0..n).step_by(len) {
                        for k in 0..len / 2 {
                            let (a, b) = (start + k, start + k + len / 2);
                            let w = plan.twiddle[k * (n / len)];
                            let (x, y) = butterfly(r2[a], i2[a], r2[b], i2[b], w);
                            (r2[a], i2[a], r2[b], i2[b]) = (x.0, x.1, y.0, y.1);
                        }
                    }
                    len *= 2;
                }
                let bits = |v: &Vec<[f64; 2]>| -> Vec<u64> {
                    v.iter().flat_map(|x| x.map(f64::to_bits)).collect()
                };
                assert_eq!(bits(&re), bits(&r2), "n = {n}");
                assert_eq!(bits(&im), bits(&i2), "n = {n}");
            }
        }
    }

    #[test]
    fn a_placed_input_gives_the_bits_of_the_natural_one() {
        for n in [2, 4, 8, 64, 6, 12, 48, 96, 3072] {
            for inverse in [false, true] {
                let plan = Plan::new(n, inverse);
                let mut taken = vec![false; n];
                for k in 0..n {
                    let at = plan.position(k);
                    assert!(!taken[at], "n = {n}: position {at} twice");
                    taken[at] = true;
                }
                let re: Vec<[f64; 2]> = (0..n)
                    .map(|j| [(j as f64 * 0.37).sin(), -(j as f64).sqrt()])
                    .collect();
                let im: Vec<[f64; 2]> = (0..n).map(|j| [0.1 * j as f64, (j % 3) as f64]).collect();
                let (mut pr, mut pi) = (re.clone(), im.clone());
                for k in 0..n {
                    pr[plan.position(k)] = re[k];
                    pi[plan.position(k)] = im[k];
                }
                let (mut nr, mut ni) = (re, im);
                plan.transform(&mut nr, &mut ni);
                plan.transform_placed(&mut pr, &mut pi);
                let bits = |v: &Vec<[f64; 2]>| -> Vec<u64> {
                    v.iter().flat_map(|x| x.map(f64::to_bits)).collect()
                };
                assert_eq!(bits(&pr), bits(&nr), "n = {n}");
                assert_eq!(bits(&pi), bits(&ni), "n = {n}");
            }
        }
    }

    #[test]
    fn lengths_are_the_smallest_power_of_two_or_three_times_one() {
        for (n, want) in [
            (1, 2),
            (2, 2),
            (3, 4),
            (5, 6),
            (7, 8),
            (9, 12),
            (13, 16),
            (17, 24),
            (4201, 6144),
            (5000, 6144),
            (6145, 8192),
            (44001, 49152),
        ] {
            assert_eq!(Plan::length_at_least(n), want, "{n}");
            assert_eq!(Plan::new(want, true).len(), want);
        }
    }

    #[test]
    fn the_lane_transform_is_the_direct_sum_in_every_lane() {
        for (n, inverse) in [(64, true), (48, true), (96, false), (6, true), (12, false)] {
            direct_sum(n, inverse);
        }
    }

    fn direct_sum(n: usize, inverse: bool) {
        let sign = if inverse { 1.0 } else { -1.0 };
        let plan = Plan::new(n, inverse);
        let input: Vec<[f64; 2]> = (0..n)
            .map(|j| [(j as f64 * 0.7).sin(), (j * j % 7) as f64])
            .collect();
        let mut re = input.clone();
        let mut im: Vec<[f64; 2]> = (0..n).map(|j| [0.3 * j as f64, -1.0]).collect();
        let im0 = im.clone();
        plan.transform(&mut re, &mut im);
        for l in 0..2 {
            for j in 0..n {
                let (mut sr, mut si) = (0.0, 0.0);
                for k in 0..n {
                    let a = sign * 2.0 * std::f64::consts::PI * ((j * k) % n) as f64 / n as f64;
                    sr += input[k][l] * a.cos() - im0[k][l] * a.sin();
                    si += input[k][l] * a.sin() + im0[k][l] * a.cos();
                }
                assert!(
                    (re[j][l] - sr).abs() < 1e-11 && (im[j][l] - si).abs() < 1e-11,
                    "n = {n}, inverse {inverse}, j = {j}: {} {} vs {sr} {si}",
                    re[j][l],
                    im[j][l]
                );
            }
        }
    }
}
