//! Multi-point simulation of the along-wind fluctuation u(t) at fixed points in space
//! (paper Eqs. 12–15) by the spectral representation with Deodatis' double-indexed
//! frequencies, in its FFT form (Deodatis 1996, J. Eng. Mech. 122(8):778–787).
//!
//! Target: the cross-spectral matrix S_jk(n) = S(n) Coh_jk(n) with the Davenport spectrum S
//! (the same at every point: Eq. 16 depends on U10 only) and Davenport's coherence.
//! With Coh = L Lᵀ (lower Cholesky factor at each frequency), H = √S L and
//!
//!   u_j(t) = Σ_{m≤j} Σ_l √(2 σ_l²) L_jm(l) cos(2π f_ml t + φ_ml),
//!   f_ml = l Δf + (m+1) Δf / n_p   (l = 0..N−1, m = 0..n_p−1, 0-based),
//!
//! where σ_l² is the exact Davenport variance of bin [lΔf, (l+1)Δf] (so the variance of every
//! point is right however coarse Δf is) and φ_ml are independent uniform phases from a seeded
//! ChaCha20 generator. One factor L per bin serves all m (the double-indexing offsets stay
//! inside the bin): L is the Cholesky factor of the bin's spectrum-weighted mean coherence,
//! so the simulated zero-lag covariance matrix equals the target's integral over each bin
//! exactly, even for the coarse Δf = 1/T of a short run; the test of the sample coherence
//! shows the within-bin approximation is below the estimator's scatter.
//!
//! FFT form: with Δt = 1/(M Δf), u_j(pΔt) = Re Σ_m e^{i2π(m+1)p/(n_p M)} g_jm(p), where
//! g_jm = the length-M inverse DFT of B_jm(l) = √(2σ_l²) L_jm(l) e^{iφ_ml}: n_p(n_p+1)/2 FFTs
//! instead of n_p² N cosines per sample.

use crate::profile::{Davenport, coherence};
use rand::RngExt;
use rand_chacha::ChaCha20Rng;
use rand_chacha::rand_core::SeedableRng;
use rustfft::{FftPlanner, num_complex::Complex64};
use serde::{Deserialize, Serialize};

/// A point where the field is simulated: x along the track, z above the ground, m, and the
/// mean wind speed there, m/s.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Point {
    /// x along the track (across the wind), m.
    pub x: f64,
    /// Height above the ground, m.
    pub z: f64,
    /// Mean speed U(z), m/s (sets the coherence's Ū).
    pub mean: f64,
}

/// The numerical and statistical settings of one simulation.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct FieldConfig {
    /// Time step of the stored samples, s.
    pub dt: f64,
    /// Length of time the field must cover, s (from 0).
    pub duration: f64,
    /// Highest simulated frequency, Hz (must be below the Nyquist frequency 1/(2 dt)).
    pub f_cut: f64,
    /// Seed of the phase generator.
    pub seed: u64,
    /// Coherence decay across the wind, horizontal (along the track).
    pub cx: f64,
    /// Coherence decay, vertical.
    pub cz: f64,
    /// Target spectrum.
    pub spectrum: Davenport,
}

/// Most samples per point of a field (duration/dt).
pub const MAX_SAMPLES: usize = 50_000_000;

/// Sizes that follow from a configuration.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Grid {
    /// Stored samples per point (they cover [0, (n_t − 1) dt] ⊇ [0, duration]).
    pub n_t: usize,
    /// FFT length M (≥ n_t, a product of 2, 3 and 5).
    pub m: usize,
    /// Frequency step Δf = 1/(M dt), Hz.
    pub df: f64,
    /// Number of frequency bins N (N Δf ≈ f_cut).
    pub bins: usize,
}

impl FieldConfig {
    /// Checks the settings and derives the sizes.
    pub fn grid(&self) -> Result<Grid, String> {
        if !(self.dt > 0.0 && self.duration >= 0.0 && self.duration.is_finite()) {
            return Err(format!(
                "need dt > 0 and a finite duration >= 0 (dt = {}, duration = {})",
                self.dt, self.duration
            ));
        }
        if !(self.f_cut > 0.0 && self.f_cut * self.dt < 0.5) {
            return Err(format!(
                "f_cut = {} Hz must be in (0, 1/(2 dt)) = (0, {} Hz) for dt = {} s",
                self.f_cut,
                0.5 / self.dt,
                self.dt
            ));
        }
        // Counted in f64 first: a huge duration/dt saturates the cast to usize and the + 2 then
        // wrapped round to a tiny grid (a panic further on, found by the parameter audit).
        let samples = (self.duration / self.dt).ceil();
        if samples > MAX_SAMPLES as f64 {
            return Err(format!(
                "duration = {} s and dt = {} s give {samples} samples per point, more than \
                 {MAX_SAMPLES}",
                self.duration, self.dt
            ));
        }
        let n_t = samples as usize + 2;
        let m = smooth_size(n_t);
        let df = 1.0 / (m as f64 * self.dt);
        let bins = ((self.f_cut / df).round() as usize).clamp(1, m / 2);
        Ok(Grid { n_t, m, df, bins })
    }
}

/// Most memory a field simulation may take, bytes: a few GB stay within an ordinary machine.
pub const MAX_MEMORY: f64 = 4e9;

impl Grid {
    /// Bytes a simulation of `np` points needs: the Cholesky coefficients of every bin (the
    /// n_p (n_p + 1)/2 lower triangle) and the stored samples.
    pub fn memory(&self, np: usize) -> f64 {
        let tri = np as f64 * (np as f64 + 1.0) / 2.0;
        8.0 * (self.bins as f64 * tri + np as f64 * self.n_t as f64)
    }
}

/// The smallest 2^a 3^b 5^c ≥ n (fast FFT lengths for rustfft).
pub fn smooth_size(n: usize) -> usize {
    let mut k = n.max(1);
    loop {
        let mut r = k;
        for p in [2, 3, 5] {
            while r.is_multiple_of(p) {
                r /= p;
            }
        }
        if r == 1 {
            return k;
        }
        k += 1;
    }
}

/// The simulated fluctuations u_j(t) at the points, sampled every `dt` from t = 0.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Field {
    /// Sample spacing, s.
    pub dt: f64,
    /// Samples per point.
    pub n_t: usize,
    /// Number of points.
    pub n_points: usize,
    /// u_j(p dt) at index j n_t + p, m/s.
    pub u: Vec<f64>,
}

impl Field {
    /// A field that is zero everywhere (turbulence off).
    pub fn zero(n_points: usize, dt: f64) -> Field {
        Field {
            dt,
            n_t: 2,
            n_points,
            u: vec![0.0; 2 * n_points],
        }
    }

    /// Samples of point j.
    pub fn series(&self, j: usize) -> &[f64] {
        &self.u[j * self.n_t..(j + 1) * self.n_t]
    }

    /// Time covered by the samples, s.
    pub fn span(&self) -> f64 {
        (self.n_t - 1) as f64 * self.dt
    }

    /// Index and weight for linear interpolation at time t ≥ 0 (s); times beyond the span wrap
    /// around periodically (the caller warns).
    #[inline]
    pub fn locate(&self, t: f64) -> (usize, f64) {
        let span = self.span();
        let t = if t > span {
            t.rem_euclid(span)
        } else {
            t.max(0.0)
        };
        let s = t / self.dt;
        let i = (s.floor() as usize).min(self.n_t - 2);
        (i, s - i as f64)
    }

    /// u_j at a location from [`Self::locate`], m/s (linear interpolation in time).
    #[inline]
    pub fn at(&self, j: usize, (i, w): (usize, f64)) -> f64 {
        let s = &self.u[j * self.n_t + i..j * self.n_t + i + 2];
        s[0] + w * (s[1] - s[0])
    }
}

/// Lower Cholesky factor of a symmetric positive semi-definite matrix, in place (row-major,
/// the upper triangle is left as zero). A pivot below `1e-12 ×` its diagonal marks a
/// direction already spanned by earlier points (at n → 0 every coherence tends to 1 and the
/// matrix to rank one); its column is set to zero, which keeps L Lᵀ = A for a semi-definite
/// A where a plain LLᵀ would fail.
pub fn cholesky_semidefinite(a: &mut [f64], n: usize) {
    assert_eq!(a.len(), n * n);
    for j in 0..n {
        let diag = a[j * n + j];
        let d = diag - a[j * n..j * n + j].iter().map(|v| v * v).sum::<f64>();
        a[j * n + j + 1..(j + 1) * n].fill(0.0);
        if d <= 1e-12 * diag.abs().max(f64::MIN_POSITIVE) {
            for i in j..n {
                a[i * n + j] = 0.0;
            }
            continue;
        }
        let ljj = d.sqrt();
        a[j * n + j] = ljj;
        for i in j + 1..n {
            let (up, low) = a.split_at_mut(i * n);
            let rj = &up[j * n..j * n + j];
            let ri = &mut low[..n];
            let s = ri[j] - ri[..j].iter().zip(rj).map(|(x, y)| x * y).sum::<f64>();
            ri[j] = s / ljj;
        }
    }
}

/// The coherence matrix at frequency n (Hz) for the points, row-major n_p × n_p.
pub fn coherence_matrix(points: &[Point], n: f64, cx: f64, cz: f64, out: &mut [f64]) {
    let np = points.len();
    for j in 0..np {
        out[j * np + j] = 1.0;
        for k in 0..j {
            let (a, b) = (points[j], points[k]);
            let c = coherence(n, a.x - b.x, a.z - b.z, 0.5 * (a.mean + b.mean), cx, cz);
            out[j * np + k] = c;
            out[k * np + j] = c;
        }
    }
}

/// Reduced separations r_jk = √((C_x Δx)² + (C_z Δz)²) / Ū_jk in s, packed lower triangle
/// (j > k): the coherence is exp(−n r_jk).
fn separations(points: &[Point], cx: f64, cz: f64) -> Vec<f64> {
    let np = points.len();
    let mut r = Vec::with_capacity(np * np.saturating_sub(1) / 2);
    for j in 0..np {
        for k in 0..j {
            let (a, b) = (points[j], points[k]);
            let d = ((cx * (a.x - b.x)).powi(2) + (cz * (a.z - b.z)).powi(2)).sqrt();
            let ubar = 0.5 * (a.mean + b.mean);
            r.push(if d == 0.0 {
                0.0
            } else if ubar <= 0.0 {
                f64::INFINITY
            } else {
                d / ubar
            });
        }
    }
    r
}

/// Gauss–Legendre (node, weight) pairs on [−1, 1].
type Rule = [(f64, f64)];

/// Gauss–Legendre nodes and weights on [−1, 1]: 3 and 8 points.
const GL3: [(f64, f64); 3] = [
    (-0.774_596_669_241_483_4, 5.0 / 9.0),
    (0.0, 8.0 / 9.0),
    (0.774_596_669_241_483_4, 5.0 / 9.0),
];
const GL8: [(f64, f64); 8] = [
    (-0.960_289_856_497_536_3, 0.101_228_536_290_376_3),
    (-0.796_666_477_413_626_7, 0.222_381_034_453_374_5),
    (-0.525_532_409_916_329, 0.313_706_645_877_887_3),
    (-0.183_434_642_495_649_8, 0.362_683_783_378_362),
    (0.183_434_642_495_649_8, 0.362_683_783_378_362),
    (0.525_532_409_916_329, 0.313_706_645_877_887_3),
    (0.796_666_477_413_626_7, 0.222_381_034_453_374_5),
    (0.960_289_856_497_536_3, 0.101_228_536_290_376_3),
];

/// The spectrum-weighted mean coherence matrix of the bin [f1, f2] (Hz),
/// C̄ = ∫ S Coh dn / ∫ S dn, so that σ_bin² C̄ is the bin's exact share of the cross-covariance
/// and the simulated zero-lag covariance matrix matches the target however coarse Δf is (a
/// value at the bin centre would decorrelate the energetic first bin of a short run).
/// Gauss–Legendre: 3 nodes per bin, and 8 nodes on each of five geometric pieces of the
/// first bin, where S rises from 0 through its peak and Coh falls from 1. Writes the diagonal and lower triangle of `out`
/// (row-major n_p × n_p), which is all [`cholesky_semidefinite`] reads.
fn bin_coherence(r: &[f64], np: usize, f1: f64, f2: f64, s: &Davenport, out: &mut [f64]) {
    // The first bin holds the spectral peak (S peaks at x = √0.6, n = 0.65 U10/1200) close
    // to n = 0, so it is split geometrically: [0, Δf/256], then ×4 up to Δf.
    let pieces: Vec<(f64, f64, &Rule)> = if f1 <= 0.0 {
        let mut v = vec![(0.0, f2 / 256.0, &GL8[..])];
        let mut a = f2 / 256.0;
        while a < f2 {
            v.push((a, (4.0 * a).min(f2), &GL8[..]));
            a *= 4.0;
        }
        v
    } else {
        vec![(f1, f2, &GL3[..])]
    };
    let mut nodes = Vec::new();
    for (a, b, rule) in pieces {
        let (mid, half) = (0.5 * (a + b), 0.5 * (b - a));
        for &(x, w) in rule {
            let n = mid + half * x;
            nodes.push((n, half * w * s.psd(n)));
        }
    }
    let mid = 0.5 * (f1 + f2);
    let wsum: f64 = nodes.iter().map(|&(_, w)| w).sum();
    let mut idx = 0;
    for j in 0..np {
        out[j * np + j] = 1.0;
        for k in 0..j {
            let rj = r[idx];
            idx += 1;
            out[j * np + k] = if wsum > 0.0 {
                nodes.iter().map(|&(n, w)| w * (-n * rj).exp()).sum::<f64>() / wsum
            } else {
                (-mid * rj).exp()
            };
        }
    }
}

/// The covariance matrix the simulation reproduces at zero lag, Σ_l σ_l² C̄_l (m/s)², row-major
/// lower triangle: what [`simulate`] targets after discretization (tested against the exact
/// ∫₀^{NΔf} S Coh dn).
pub fn discrete_covariance(points: &[Point], cfg: &FieldConfig) -> Result<Vec<f64>, String> {
    let g = cfg.grid()?;
    let np = points.len();
    let r = separations(points, cfg.cx, cfg.cz);
    let mut mat = vec![0.0; np * np];
    let mut cov = vec![0.0; np * np];
    for l in 0..g.bins {
        let (f1, f2) = (l as f64 * g.df, (l + 1) as f64 * g.df);
        bin_coherence(&r, np, f1, f2, &cfg.spectrum, &mut mat);
        let v = cfg.spectrum.band_variance(f1, f2);
        for j in 0..np {
            for k in 0..=j {
                cov[j * np + k] += v * mat[j * np + k];
            }
        }
    }
    Ok(cov)
}

/// The double-indexing coefficients: per bin l, √(2σ_l²) L(l) packed lower-triangular
/// (row j, columns 0..=j), and the phases φ_ml (bin-major). Shared by the FFT form and the
/// direct sum used to check it.
struct Coefficients {
    bins: usize,
    /// a[l][tri(j, m)] = √(2σ_l²) L_jm(l).
    a: Vec<f64>,
    /// phase[l np + m], rad.
    phase: Vec<f64>,
}

#[inline]
fn tri(j: usize, m: usize) -> usize {
    j * (j + 1) / 2 + m
}

fn coefficients(points: &[Point], cfg: &FieldConfig, g: &Grid) -> Coefficients {
    let np = points.len();
    let ntri = np * (np + 1) / 2;
    let mut a = vec![0.0; g.bins * ntri];
    let mut mat = vec![0.0; np * np];
    let r = separations(points, cfg.cx, cfg.cz);
    for l in 0..g.bins {
        let (f1, f2) = (l as f64 * g.df, (l + 1) as f64 * g.df);
        let amp = (2.0 * cfg.spectrum.band_variance(f1, f2)).sqrt();
        bin_coherence(&r, np, f1, f2, &cfg.spectrum, &mut mat);
        cholesky_semidefinite(&mut mat, np);
        let al = &mut a[l * ntri..(l + 1) * ntri];
        for j in 0..np {
            for m in 0..=j {
                al[tri(j, m)] = amp * mat[j * np + m];
            }
        }
    }
    let mut rng = ChaCha20Rng::seed_from_u64(cfg.seed);
    let phase = (0..g.bins * np)
        .map(|_| rng.random::<f64>() * std::f64::consts::TAU)
        .collect();
    Coefficients {
        bins: g.bins,
        a,
        phase,
    }
}

/// Simulates the fluctuation at the points (FFT form). Cost: one Cholesky factorization of an
/// n_p × n_p matrix per frequency bin and n_p(n_p+1)/2 complex FFTs of length M.
pub fn simulate(points: &[Point], cfg: &FieldConfig) -> Result<Field, String> {
    let g = cfg.grid()?;
    let np = points.len();
    let bytes = g.memory(np);
    if bytes > MAX_MEMORY {
        return Err(format!(
            "the field of {np} points, {} samples and {} frequency bins would need {:.1} GB, \
             more than {:.1} GB",
            g.n_t,
            g.bins,
            bytes / 1e9,
            MAX_MEMORY / 1e9
        ));
    }
    let mut u = vec![0.0; np * g.n_t];
    if np == 0 {
        return Ok(Field {
            dt: cfg.dt,
            n_t: g.n_t,
            n_points: 0,
            u,
        });
    }
    let c = coefficients(points, cfg, &g);
    let ntri = np * (np + 1) / 2;
    let fft = FftPlanner::<f64>::new().plan_fft_inverse(g.m);
    let mut scratch = vec![Complex64::new(0.0, 0.0); fft.get_inplace_scratch_len()];
    let mut buf = vec![Complex64::new(0.0, 0.0); g.m];
    // e^{iφ_ml}, bin-major like the phases.
    let rot: Vec<Complex64> = c
        .phase
        .iter()
        .map(|&p| Complex64::from_polar(1.0, p))
        .collect();
    let mut modulation = vec![Complex64::new(0.0, 0.0); g.n_t];
    for m in 0..np {
        // e^{i2π(m+1)p/(n_p M)}: the double-indexing offset of column m; the integer part of
        // the phase is reduced first so that the argument stays accurate for long records.
        let w = std::f64::consts::TAU / (np as f64 * g.m as f64);
        for (p, z) in modulation.iter_mut().enumerate() {
            let turns = ((m + 1) * p) % (np * g.m);
            *z = Complex64::from_polar(1.0, w * turns as f64);
        }
        for j in m..np {
            buf.fill(Complex64::new(0.0, 0.0));
            for l in 0..c.bins {
                buf[l] = rot[l * np + m] * c.a[l * ntri + tri(j, m)];
            }
            fft.process_with_scratch(&mut buf, &mut scratch);
            let uj = &mut u[j * g.n_t..(j + 1) * g.n_t];
            for ((y, b), z) in uj.iter_mut().zip(&buf).zip(&modulation) {
                *y += b.re * z.re - b.im * z.im;
            }
        }
    }
    Ok(Field {
        dt: cfg.dt,
        n_t: g.n_t,
        n_points: np,
        u,
    })
}

/// The same field by direct summation of every cosine (O(n_p² N n_t)): the reference the FFT
/// form is tested against. Only for small cases.
pub fn simulate_direct(points: &[Point], cfg: &FieldConfig) -> Result<Field, String> {
    let g = cfg.grid()?;
    let np = points.len();
    let c = coefficients(points, cfg, &g);
    let ntri = np * (np + 1) / 2;
    let mut u = vec![0.0; np * g.n_t];
    for j in 0..np {
        for p in 0..g.n_t {
            let t = p as f64 * cfg.dt;
            let mut s = 0.0;
            for m in 0..=j {
                for l in 0..c.bins {
                    let f = l as f64 * g.df + (m + 1) as f64 * g.df / np as f64;
                    let arg = std::f64::consts::TAU * f * t + c.phase[l * np + m];
                    s += c.a[l * ntri + tri(j, m)] * arg.cos();
                }
            }
            u[j * g.n_t + p] = s;
        }
    }
    Ok(Field {
        dt: cfg.dt,
        n_t: g.n_t,
        n_points: np,
        u,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn smooth_sizes() {
        assert_eq!(smooth_size(2002), 2025);
        assert_eq!(smooth_size(1024), 1024);
        assert_eq!(smooth_size(7), 8);
    }

    #[test]
    fn cholesky_reconstructs_definite_and_semidefinite() {
        // Definite: a coherence matrix of 6 points.
        let pts: Vec<Point> = (0..6)
            .map(|i| Point {
                x: 3.0 * i as f64,
                z: 50.0 - 7.0 * (i % 2) as f64,
                mean: 10.0,
            })
            .collect();
        for n in [0.0, 1e-9, 0.05, 0.5, 5.0] {
            let mut a = vec![0.0; 36];
            coherence_matrix(&pts, n, 16.0, 10.0, &mut a);
            let orig = a.clone();
            cholesky_semidefinite(&mut a, 6);
            for i in 0..6 {
                for k in 0..6 {
                    let s: f64 = (0..6).map(|q| a[i * 6 + q] * a[k * 6 + q]).sum();
                    assert!((s - orig[i * 6 + k]).abs() < 1e-9, "n={n} ({i},{k}) {s}");
                }
            }
        }
    }

    #[test]
    fn fft_form_equals_direct_sum() {
        let pts = [
            Point {
                x: 0.0,
                z: 52.0,
                mean: 10.9,
            },
            Point {
                x: 4.0,
                z: 52.0,
                mean: 10.9,
            },
            Point {
                x: 0.0,
                z: 30.0,
                mean: 9.0,
            },
        ];
        let cfg = FieldConfig {
            dt: 0.05,
            duration: 12.0,
            f_cut: 3.0,
            seed: 7,
            cx: 16.0,
            cz: 10.0,
            spectrum: Davenport { u10: 6.2, k: 0.03 },
        };
        let a = simulate(&pts, &cfg).unwrap();
        let b = simulate_direct(&pts, &cfg).unwrap();
        let max =
            a.u.iter()
                .zip(&b.u)
                .map(|(x, y)| (x - y).abs())
                .fold(0.0, f64::max);
        let scale = b.u.iter().map(|x| x.abs()).fold(0.0, f64::max);
        assert!(
            max < 1e-10 * scale.max(1.0),
            "max diff {max} (scale {scale})"
        );
    }

    /// A long sample at three points: two 5 m apart along the deck, one 22 m lower.
    fn long_sample(seed: u64, duration: f64) -> (Vec<Point>, FieldConfig, Field) {
        let pts = vec![
            Point {
                x: 0.0,
                z: 52.0,
                mean: 10.9,
            },
            Point {
                x: 5.0,
                z: 52.0,
                mean: 10.9,
            },
            Point {
                x: 0.0,
                z: 30.0,
                mean: 9.0,
            },
        ];
        let cfg = FieldConfig {
            dt: 0.1,
            duration,
            f_cut: 2.0,
            seed,
            cx: 16.0,
            cz: 10.0,
            spectrum: Davenport {
                u10: 6.15,
                k: 0.0302,
            },
        };
        let f = simulate(&pts, &cfg).unwrap();
        (pts, cfg, f)
    }

    /// Log-spaced bands over [f1, f2] with their band-averaged values of `est` and `target`.
    fn bands(
        f: &[f64],
        est: &[f64],
        target: impl Fn(f64) -> f64,
        f1: f64,
        f2: f64,
        nb: usize,
    ) -> Vec<(f64, f64, f64)> {
        (0..nb)
            .map(|b| {
                let lo = f1 * (f2 / f1).powf(b as f64 / nb as f64);
                let hi = f1 * (f2 / f1).powf((b + 1) as f64 / nb as f64);
                let idx: Vec<usize> = (0..f.len()).filter(|&k| f[k] >= lo && f[k] < hi).collect();
                let e = idx.iter().map(|&k| est[k]).sum::<f64>() / idx.len() as f64;
                let t = idx.iter().map(|&k| target(f[k])).sum::<f64>() / idx.len() as f64;
                ((lo * hi).sqrt(), e, t)
            })
            .collect()
    }

    #[test]
    fn sample_psd_matches_davenport() {
        let (pts, cfg, f) = long_sample(11, 4000.0);
        for j in 0..pts.len() {
            let s = crate::stats::welch(f.series(j), f.series(j), cfg.dt, 2000);
            let b = bands(&s.f, &s.s11, |n| cfg.spectrum.psd(n), 0.01, 1.0, 10);
            let log_mean = b.iter().map(|(_, e, t)| (e / t).ln()).sum::<f64>() / b.len() as f64;
            assert!(
                (log_mean.exp() - 1.0).abs() < 0.10,
                "point {j}: log-averaged ratio {}",
                log_mean.exp()
            );
            eprintln!("psd point {j}: log-averaged ratio {:.4}", log_mean.exp());
            for (fc, e, t) in &b {
                eprintln!("  {fc:.4} Hz: ratio {:.3}", e / t);
                assert!(
                    (e / t - 1.0).abs() < 0.35,
                    "point {j} band {fc:.3} Hz: {e} vs {t}"
                );
            }
        }
    }

    #[test]
    fn sample_coherence_matches_target() {
        let (pts, cfg, f) = long_sample(12, 40000.0);
        for (a, b) in [(0, 1), (0, 2)] {
            let s = crate::stats::welch(f.series(a), f.series(b), cfg.dt, 2000);
            let est: Vec<f64> = (0..s.f.len())
                .map(|k| s.s12[k].re / (s.s11[k] * s.s22[k]).sqrt())
                .collect();
            let (pa, pb) = (pts[a], pts[b]);
            let target = |n: f64| {
                coherence(
                    n,
                    pa.x - pb.x,
                    pa.z - pb.z,
                    0.5 * (pa.mean + pb.mean),
                    16.0,
                    10.0,
                )
            };
            for (fc, e, t) in bands(&s.f, &est, target, 0.01, 0.5, 8) {
                eprintln!("coherence {a}-{b} {fc:.4} Hz: sample {e:.3} target {t:.3}");
                assert!(
                    (e - t).abs() < 0.05,
                    "pair {a}-{b} at {fc:.3} Hz: {e} vs {t}"
                );
            }
        }
    }

    #[test]
    fn sample_mean_and_std() {
        let (pts, cfg, f) = long_sample(13, 4000.0);
        let g = cfg.grid().unwrap();
        let sigma_cut = cfg.spectrum.band_variance(0.0, g.bins as f64 * g.df).sqrt();
        let sigma_all = cfg.spectrum.variance().sqrt();
        // Less than 1.3 % of the Davenport variance lies above 2 Hz here.
        assert!(sigma_cut / sigma_all > 0.99);
        for j in 0..pts.len() {
            let (m, s) = crate::stats::mean_std(f.series(j));
            eprintln!("point {j}: mean {m:.4} std {s:.4} target std {sigma_cut:.4}");
            assert!(m.abs() < 0.15 * sigma_all, "point {j}: mean {m}");
            assert!(
                (s / sigma_cut - 1.0).abs() < 0.05,
                "point {j}: std {s} vs {sigma_cut}"
            );
        }
    }

    #[test]
    fn same_seed_same_field_bit_for_bit() {
        let pts: Vec<Point> = (0..8)
            .map(|i| Point {
                x: 3.0 * i as f64,
                z: 52.0,
                mean: 10.9,
            })
            .collect();
        let mut cfg = FieldConfig {
            dt: 0.01,
            duration: 5.0,
            f_cut: 5.0,
            seed: 42,
            cx: 16.0,
            cz: 10.0,
            spectrum: Davenport {
                u10: 6.15,
                k: 0.0302,
            },
        };
        let a = simulate(&pts, &cfg).unwrap();
        let b = simulate(&pts, &cfg).unwrap();
        assert!(
            a.u.iter()
                .zip(&b.u)
                .all(|(x, y)| x.to_bits() == y.to_bits())
        );
        cfg.seed = 43;
        let c = simulate(&pts, &cfg).unwrap();
        assert!(a.u.iter().zip(&c.u).any(|(x, y)| x != y));
    }

    /// The discretized zero-lag covariance equals ∫₀^{NΔf} S(n) Coh(n) dn for the coarse
    /// Δf = 1/(20 s) of a default run, for points up to the bridge length apart.
    #[test]
    fn discrete_covariance_matches_the_integral() {
        let pts = vec![
            Point {
                x: 0.0,
                z: 51.4,
                mean: 10.9,
            },
            Point {
                x: 3.0,
                z: 51.4,
                mean: 10.9,
            },
            Point {
                x: 90.0,
                z: 51.4,
                mean: 10.9,
            },
            Point {
                x: 30.0,
                z: 25.0,
                mean: 8.5,
            },
        ];
        let cfg = FieldConfig {
            dt: 0.01,
            duration: 20.0,
            f_cut: 5.0,
            seed: 1,
            cx: 16.0,
            cz: 10.0,
            spectrum: Davenport {
                u10: 6.15,
                k: 0.0302,
            },
        };
        let g = cfg.grid().unwrap();
        let cov = discrete_covariance(&pts, &cfg).unwrap();
        let top = g.bins as f64 * g.df;
        for j in 0..pts.len() {
            for k in 0..=j {
                let (a, b) = (pts[j], pts[k]);
                let integrand = |n: f64| {
                    cfg.spectrum.psd(n)
                        * coherence(n, a.x - b.x, a.z - b.z, 0.5 * (a.mean + b.mean), 16.0, 10.0)
                };
                // Simpson in u = ln n from 1e-7 Hz (what lies below is < 1e-9 of σ²).
                let s = crate::profile::simpson_ln(integrand, 1e-7, top, 200_000);
                let got = cov[j * pts.len() + k];
                let sigma2 = cfg.spectrum.variance();
                eprintln!("cov {j}{k}: discrete {got:.5} exact {s:.5}");
                assert!((got - s).abs() < 1e-4 * sigma2, "({j},{k}): {got} vs {s}");
            }
        }
    }
}
