//! Discrete sine transforms between the sine-mode coordinates of a rail and its values at
//! evenly spaced fasteners, through complex FFTs of length N (rustfft).
//!
//! A rail of length L with N fasteners at x_j = (j − ½)·L/N (j = 1..N, measured from the rail
//! end) has sine modes sin(kπx/L) whose values at the fasteners are sin(πk(j − ½)/N): the
//! synthesis w_j = Σ_k c_k sin(πk(j − ½)/N) is a DST-III and the projection
//! X_k = Σ_j f_j sin(πk(j − ½)/N) is a DST-II, so one step costs O(N log N) instead of the
//! O(N²) direct sums.
//!
//! Both run on an N-point complex FFT (Makhoul, "A fast cosine transform in one and two
//! dimensions", IEEE Trans. ASSP 28(1), 1980): sin(πk(2j + 1)/2N) = (−1)^j cos(π(N − k)(2j + 1)/2N)
//! turns the DST-II into a DCT-II of the sign-alternated sequence, which is the real part of
//! e^{−iπm/2N} times the FFT of the sequence reordered even indices up, odd ones down; the DST-III
//! is its transpose. Two real transforms share one complex FFT (real and imaginary parts; for
//! the DST-III through a Hermitian input, whose transform is real). An earlier version read both
//! transforms off a 4N-point FFT of an odd-symmetric sequence: the same values, four times the
//! points.

use rustfft::{Fft, FftPlanner, num_complex::Complex64};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;
use std::sync::Arc;

/// Plans of the sine transforms of one grid of `n` points. Serializes as its size only (the
/// FFT plan is rebuilt on deserialization), so it can sit inside an FMU state.
#[derive(Clone, Serialize, Deserialize)]
#[serde(from = "DstSize", into = "DstSize")]
pub struct Dst {
    n: usize,
    fft: Arc<dyn Fft<f64>>,
    /// e^{−iπm/2N}, m = 0..N−1.
    twiddle: Arc<Vec<Complex64>>,
    /// sin(π(b + 1)(j + ½)/N) row-major [b·N + j], for the direct sums.
    table: Arc<Vec<f64>>,
}

#[derive(Clone, Serialize, Deserialize)]
struct DstSize {
    n: usize,
}

impl From<DstSize> for Dst {
    fn from(s: DstSize) -> Self {
        Dst::new(s.n)
    }
}

impl From<Dst> for DstSize {
    fn from(d: Dst) -> Self {
        DstSize { n: d.n }
    }
}

impl std::fmt::Debug for Dst {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Dst {{ n: {} }}", self.n)
    }
}

/// Reusable buffers of the transforms (not part of any state).
#[derive(Clone, Default)]
pub struct DstScratch {
    buf: Vec<Complex64>,
    fft: Vec<Complex64>,
    za: Vec<Complex64>,
    zb: Vec<Complex64>,
}

impl Dst {
    /// Plans the transforms of an `n`-point grid (n ≥ 1).
    pub fn new(n: usize) -> Self {
        assert!(n >= 1, "a sine transform needs at least one point");
        let fft = FftPlanner::new().plan_fft_forward(n);
        let twiddle = (0..n)
            .map(|m| Complex64::from_polar(1.0, -PI * m as f64 / (2 * n) as f64))
            .collect();
        let table = (0..n * n)
            .map(|i| (PI * ((i / n) as f64 + 1.0) * ((i % n) as f64 + 0.5) / n as f64).sin())
            .collect();
        Dst {
            n,
            fft,
            twiddle: Arc::new(twiddle),
            table: Arc::new(table),
        }
    }

    /// Number of grid points (and of distinct sine bins).
    pub fn len(&self) -> usize {
        self.n
    }

    /// Always false: a grid has at least one point.
    pub fn is_empty(&self) -> bool {
        false
    }

    fn run(&self, s: &mut DstScratch) {
        let need = self.fft.get_inplace_scratch_len();
        if s.fft.len() < need {
            s.fft.resize(need, Complex64::default());
        }
        debug_assert_eq!(s.buf.len(), self.n);
        self.fft
            .process_with_scratch(&mut s.buf, &mut s.fft[..need]);
    }

    /// Synthesis (DST-III): `wa[j] = Σ_b ca[b] sin(π(b + 1)(j + ½)/N)` for j, b = 0..N−1, and the
    /// same for `cb → wb`. Inputs are bin amplitudes of bins 1..N, outputs values at the N points.
    pub fn synth_pair(
        &self,
        ca: &[f64],
        cb: &[f64],
        wa: &mut [f64],
        wb: &mut [f64],
        s: &mut DstScratch,
    ) {
        let n = self.n;
        let tw = &*self.twiddle;
        // Bin b is the DCT-III coefficient m = N − 1 − b; z_m = e^{−iπm/2N} c_m, made Hermitian
        // (z_m + conj z_{N−m})/2 so that its FFT is the real part of FFT(z).
        // Each z_m once: it enters at m and at N − m.
        // Every entry of these is written below.
        for v in [&mut s.za, &mut s.zb, &mut s.buf] {
            v.resize(n, Complex64::default());
        }
        for (z, c) in [(&mut s.za, ca), (&mut s.zb, cb)] {
            for ((z, t), c) in z.iter_mut().zip(tw).zip(c[..n].iter().rev()) {
                *z = t * c;
            }
        }
        let (za, zb) = (&s.za[..], &s.zb[..]);
        let h = |a: Complex64, ar: Complex64, b: Complex64, br: Complex64| {
            let ha = 0.5 * (a + ar.conj());
            let hb = 0.5 * (b + br.conj());
            ha + Complex64::new(0.0, 1.0) * hb
        };
        s.buf[0] = h(za[0], za[0], zb[0], zb[0]);
        // m = 1..N − 1 with N − m running down from N − 1.
        let rev = za[1..].iter().rev().zip(zb[1..].iter().rev());
        for (((o, a), b), (ar, br)) in s.buf[1..].iter_mut().zip(&za[1..]).zip(&zb[1..]).zip(rev) {
            *o = h(*a, *ar, *b, *br);
        }
        self.run(s);
        // The reordered sequence holds the even j up from its start, the odd j down from its
        // end.
        let (wa, wb) = (&mut wa[..n], &mut wb[..n]);
        for (j, r) in s.buf[..n.div_ceil(2)].iter().enumerate() {
            wa[2 * j] = r.re;
            wb[2 * j] = r.im;
        }
        for (j, r) in s.buf[n.div_ceil(2)..].iter().rev().enumerate() {
            wa[2 * j + 1] = -r.re;
            wb[2 * j + 1] = -r.im;
        }
    }

    /// Projection (DST-II): `xa[b] = Σ_j fa[j] sin(π(b + 1)(j + ½)/N)` for b, j = 0..N−1, and the
    /// same for `fb → xb`.
    pub fn analyse_pair(
        &self,
        fa: &[f64],
        fb: &[f64],
        xa: &mut [f64],
        xb: &mut [f64],
        s: &mut DstScratch,
    ) {
        let n = self.n;
        let tw = &*self.twiddle;
        // Every entry is written below.
        s.buf.resize(n, Complex64::default());
        // The reordered sequence: the even j up from its start, the odd j down from its end
        // and negated (±1·x is ±x bit for bit).
        let (fa, fb) = (&fa[..n], &fb[..n]);
        let half = n.div_ceil(2);
        let (front, back) = s.buf.split_at_mut(half);
        let pairs = fa.chunks(2).zip(fb.chunks(2));
        for (o, (a, b)) in front.iter_mut().zip(pairs.clone()) {
            *o = Complex64::new(a[0], b[0]);
        }
        let odd = pairs.filter(|(a, _)| a.len() == 2);
        for (o, (a, b)) in back.iter_mut().rev().zip(odd) {
            *o = Complex64::new(-a[1], -b[1]);
        }
        self.run(s);
        // Z_m = V_a[m] + i V_b[m] with V_a, V_b the transforms of the two real sequences.
        let v = |zm: Complex64, zr: Complex64, t: &Complex64| {
            let zr = zr.conj();
            let va = 0.5 * (zm + zr);
            let vb = Complex64::new(0.0, -0.5) * (zm - zr);
            ((t * va).re, (t * vb).re)
        };
        let (xa, xb) = (&mut xa[..n], &mut xb[..n]);
        let buf = &s.buf[..n];
        (xa[n - 1], xb[n - 1]) = v(buf[0], buf[0], &tw[0]);
        // m = 1..N − 1 into bin N − 1 − m, with N − m running down from N − 1.
        let out = xa[..n - 1]
            .iter_mut()
            .rev()
            .zip(xb[..n - 1].iter_mut().rev());
        let zs = buf[1..].iter().zip(buf[1..].iter().rev()).zip(&tw[1..]);
        for ((a, b), ((zm, zr), t)) in out.zip(zs) {
            (*a, *b) = v(*zm, *zr, t);
        }
    }

    /// The O(N²) direct sum of [`Dst::synth_pair`] for one input (with a precomputed sine
    /// table): the reference the FFT path is tested against and benchmarked with.
    pub fn synth_direct(&self, c: &[f64], w: &mut [f64]) {
        let n = self.n;
        w[..n].fill(0.0);
        for (b, cb) in c.iter().enumerate().take(n) {
            let row = &self.table[b * n..(b + 1) * n];
            for (wj, s) in w.iter_mut().zip(row) {
                *wj += cb * s;
            }
        }
    }

    /// The O(N²) direct sum of [`Dst::analyse_pair`] for one input.
    pub fn analyse_direct(&self, f: &[f64], x: &mut [f64]) {
        let n = self.n;
        for (b, xb) in x.iter_mut().enumerate().take(n) {
            let row = &self.table[b * n..(b + 1) * n];
            *xb = row.iter().zip(f).map(|(s, fj)| s * fj).sum();
        }
    }
}

/// Where sine mode k (1-based) of an N-point grid lands among the N distinct bins: mode k and
/// its aliases 2N·m ± b take the same values at the points, up to a sign. Returns
/// `(bin index 0..N−1, sign)`, or `None` when the mode vanishes at every point (k a multiple
/// of 2N).
pub fn alias(k: usize, n: usize) -> Option<(usize, f64)> {
    let m = k / (2 * n);
    let r = k % (2 * n);
    let sign = if m.is_multiple_of(2) { 1.0 } else { -1.0 };
    if r == 0 {
        None
    } else if r <= n {
        Some((r - 1, sign))
    } else {
        Some((2 * n - r - 1, sign))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pseudo(n: usize, seed: u64) -> Vec<f64> {
        // Small LCG: deterministic test vectors without an RNG dependency here.
        let mut s = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (0..n)
            .map(|_| {
                s = s
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                ((s >> 11) as f64 / (1u64 << 53) as f64) - 0.5
            })
            .collect()
    }

    #[test]
    fn fft_paths_equal_direct_sums() {
        for &n in &[1usize, 2, 7, 64, 250, 317] {
            let dst = Dst::new(n);
            let mut s = DstScratch::default();
            let (a, b) = (pseudo(n, 1), pseudo(n, 2));
            let (mut wa, mut wb) = (vec![0.0; n], vec![0.0; n]);
            dst.synth_pair(&a, &b, &mut wa, &mut wb, &mut s);
            let (mut ra, mut rb) = (vec![0.0; n], vec![0.0; n]);
            dst.synth_direct(&a, &mut ra);
            dst.synth_direct(&b, &mut rb);
            let scale = ra.iter().chain(&rb).fold(0.0f64, |m, v| m.max(v.abs()));
            for j in 0..n {
                assert!((wa[j] - ra[j]).abs() <= 1e-12 * scale, "synth n={n} j={j}");
                assert!((wb[j] - rb[j]).abs() <= 1e-12 * scale, "synth n={n} j={j}");
            }
            dst.analyse_pair(&a, &b, &mut wa, &mut wb, &mut s);
            dst.analyse_direct(&a, &mut ra);
            dst.analyse_direct(&b, &mut rb);
            let scale = ra.iter().chain(&rb).fold(0.0f64, |m, v| m.max(v.abs()));
            for j in 0..n {
                assert!(
                    (wa[j] - ra[j]).abs() <= 1e-12 * scale,
                    "analyse n={n} j={j}"
                );
                assert!(
                    (wb[j] - rb[j]).abs() <= 1e-12 * scale,
                    "analyse n={n} j={j}"
                );
            }
        }
    }

    #[test]
    fn direct_sums_use_the_right_sines() {
        let n = 13;
        let dst = Dst::new(n);
        let c = pseudo(n, 4);
        let mut w = vec![0.0; n];
        dst.synth_direct(&c, &mut w);
        for (j, wj) in w.iter().enumerate() {
            let r: f64 = (0..n)
                .map(|b| c[b] * (PI * (b as f64 + 1.0) * (j as f64 + 0.5) / n as f64).sin())
                .sum();
            assert!((wj - r).abs() < 1e-14);
        }
    }

    #[test]
    fn transforms_are_adjoint_and_invert() {
        // DST-II and DST-III are transposes of each other and DST-II·DST-III = (N/2)·I except
        // for the last bin, which has weight N: a check independent of the direct sums.
        let n = 50;
        let dst = Dst::new(n);
        let mut s = DstScratch::default();
        let c = pseudo(n, 3);
        let (mut w, mut x) = (vec![0.0; n], vec![0.0; n]);
        let zero = vec![0.0; n];
        let mut dump = vec![0.0; n];
        dst.synth_pair(&c, &zero, &mut w, &mut dump, &mut s);
        dst.analyse_pair(&w, &zero, &mut x, &mut dump, &mut s);
        for b in 0..n {
            let g = if b == n - 1 { n as f64 } else { n as f64 / 2.0 };
            assert!((x[b] - g * c[b]).abs() < 1e-12 * n as f64, "bin {b}");
        }
    }

    #[test]
    fn aliases_take_the_same_values() {
        let n = 9;
        for k in 1..60 {
            let v = |k: usize, j: usize| {
                (std::f64::consts::PI * k as f64 * (j as f64 + 0.5) / n as f64).sin()
            };
            match alias(k, n) {
                None => (0..n).for_each(|j| assert!(v(k, j).abs() < 1e-12)),
                Some((b, sg)) => {
                    (0..n).for_each(|j| assert!((v(k, j) - sg * v(b + 1, j)).abs() < 1e-12))
                }
            }
        }
    }
}
