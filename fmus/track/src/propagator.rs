//! Exact propagation of the rails' modal equations over an interval, for inputs that vary as a
//! quadratic in time (an exponential integrator: Hochbruck & Ostermann, "Exponential
//! integrators", Acta Numerica 19, 2010).
//!
//! With evenly spaced identical fasteners, the fasteners' stiffness and damping in modal
//! coordinates are SᵀDS with S the sine matrix of the fastener grid, and SᵀS is block diagonal
//! over the N_f sine bins: DST-II·DST-III = (N_f/2)·I with N_f on the last bin (module
//! [`crate::dst`]). So the rails on their fasteners fall apart into small independent blocks,
//! one per bin and direction group (vertical; lateral with torsion, which the lateral pad's
//! height couples), holding the modes that alias onto that bin: with one mode per fastener, a
//! 1-DOF vertical and a 2-DOF lateral–torsion block per mode and rail. Everything else — the
//! deck under the seats and the wheels — is a known force on the blocks. Each block
//!
//!   q̈ + C q̇ + K q = F(τ)
//!
//! is integrated exactly for F quadratic in τ through its values at the start, middle and end
//! of the interval: y(Δ) = E y(0) + G₀ F(0) + G₁ F(Δ/2) + G₂ F(Δ), y = (q, q̇), with E = e^{AΔ}
//! and the G from one exponential of the block matrix augmented by the polynomial's
//! derivatives (Van Loan, "Computing integrals involving the matrix exponential", IEEE TAC 23,
//! 1978). There is no stability limit, and the stiff fastener and the rails' damping are exact;
//! the error is that of the quadratic through three samples of the forcing.

use crate::rails::Basis;
use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

/// The propagator of one block over Δ.
#[derive(Clone, Debug)]
pub(crate) struct BlockPropagator {
    /// State indices of the block's modes within one rail's (direction, mode) layout
    /// `d·N_m + k`.
    pub idx: Vec<usize>,
    /// e^{AΔ}, (2p × 2p) row-major, acting on (q, q̇).
    pub e: Vec<f64>,
    /// G₀, G₁, G₂, each (2p × p) row-major.
    pub g: [Vec<f64>; 3],
}

/// A one-mode block (a vertical mode alone in its bin): E (2 × 2) and G₀..G₂ (2 × 1) in one
/// row: [E₀₀, E₀₁, E₁₀, E₁₁, G₀, G₁, G₂ (q rows), G₀, G₁, G₂ (q̇ rows)].
#[derive(Clone, Copy, Debug)]
struct One {
    i: usize,
    m: [f64; 10],
}

/// A two-mode block (a lateral and a torsion mode alone in their bin): E (4 × 4) and
/// G₀..G₂ (4 × 2).
#[derive(Clone, Copy, Debug)]
struct Two {
    i: [usize; 2],
    e: [[f64; 4]; 4],
    g: [[[f64; 2]; 3]; 4],
}

/// Blocks propagated side by side: [`W`] blocks at consecutive state indices.
const W: usize = 2;

/// [`W`] lanes of f64 in a vector register (SSE2, always there on x86-64); each operation is
/// the scalar one lane by lane.
#[cfg(target_arch = "x86_64")]
#[derive(Clone, Copy)]
struct P(std::arch::x86_64::__m128d);

#[cfg(target_arch = "x86_64")]
impl P {
    #[inline(always)]
    fn new(x: [f64; W]) -> P {
        // SAFETY: SSE2 is part of every x86-64 target; `x` holds two f64.
        P(unsafe { std::arch::x86_64::_mm_loadu_pd(x.as_ptr()) })
    }
    #[inline(always)]
    fn load(x: &[f64], i: usize) -> P {
        P::new(x[i..i + W].try_into().unwrap())
    }
    #[inline(always)]
    fn store(self, x: &mut [f64], i: usize) {
        let x = &mut x[i..i + W];
        // SAFETY: SSE2 as above; `x` holds two f64.
        unsafe { std::arch::x86_64::_mm_storeu_pd(x.as_mut_ptr(), self.0) }
    }
}

#[cfg(target_arch = "x86_64")]
impl std::ops::Add for P {
    type Output = P;
    #[inline(always)]
    fn add(self, o: P) -> P {
        // SAFETY: SSE2 as above.
        P(unsafe { std::arch::x86_64::_mm_add_pd(self.0, o.0) })
    }
}

#[cfg(target_arch = "x86_64")]
impl std::ops::Mul for P {
    type Output = P;
    #[inline(always)]
    fn mul(self, o: P) -> P {
        // SAFETY: SSE2 as above.
        P(unsafe { std::arch::x86_64::_mm_mul_pd(self.0, o.0) })
    }
}

#[cfg(not(target_arch = "x86_64"))]
#[derive(Clone, Copy)]
struct P([f64; W]);

#[cfg(not(target_arch = "x86_64"))]
impl P {
    fn new(x: [f64; W]) -> P {
        P(x)
    }
    fn load(x: &[f64], i: usize) -> P {
        P(x[i..i + W].try_into().unwrap())
    }
    fn store(self, x: &mut [f64], i: usize) {
        x[i..i + W].copy_from_slice(&self.0);
    }
}

#[cfg(not(target_arch = "x86_64"))]
impl std::ops::Add for P {
    type Output = P;
    fn add(self, o: P) -> P {
        P(std::array::from_fn(|l| self.0[l] + o.0[l]))
    }
}

#[cfg(not(target_arch = "x86_64"))]
impl std::ops::Mul for P {
    type Output = P;
    fn mul(self, o: P) -> P {
        P(std::array::from_fn(|l| self.0[l] * o.0[l]))
    }
}

/// [`W`] one-mode blocks at state indices `i..i + W`, each coefficient of [`One::m`] for the
/// W of them together.
#[derive(Clone, Copy, Debug)]
struct OneW {
    i: usize,
    m: [[f64; W]; 10],
}

/// [`W`] two-mode blocks at state indices `i[0]..i[0] + W` and `i[1]..i[1] + W` (disjoint,
/// `i[0]` below), coefficients as [`Two`]'s lane by lane.
#[derive(Clone, Copy, Debug)]
struct TwoW {
    i: [usize; 2],
    e: [[[f64; W]; 4]; 4],
    g: [[[[f64; W]; 2]; 3]; 4],
}

/// All blocks of a basis for one interval length.
#[derive(Clone, Debug)]
pub(crate) struct Propagator {
    /// Interval Δ, s.
    pub dt: f64,
    /// The damping added above a cutoff ([`Unresolved`]) these propagators were made with.
    pub unresolved: Unresolved,
    /// The blocks are independent (disjoint state indices), so their order is free: runs of
    /// consecutive indices go by [`W`] (the same operations per block, but contiguous loads
    /// and one vector instruction for W blocks), the rest one by one.
    one_w: Vec<OneW>,
    two_w: Vec<TwoW>,
    one: Vec<One>,
    two: Vec<Two>,
    /// Blocks of other sizes (several modes aliasing onto one bin).
    general: Vec<BlockPropagator>,
}

/// Damping added to the modes a macro step does not resolve (their diagonal frequency
/// √K_ii above π/h, the Nyquist frequency of the communication points): 2ζω_i on the
/// diagonal of the block's damping. `zeta = 0` is the plain exact propagation.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, Default)]
pub struct Unresolved {
    /// Added damping ratio.
    pub zeta: f64,
    /// Cutoff, rad/s.
    pub omega: f64,
}

/// One block's modal stiffness and damping (p × p, row-major) and its indices.
struct Block {
    idx: Vec<usize>,
    k: Vec<f64>,
    c: Vec<f64>,
}

/// The blocks of `b`: per bin, the vertical modes in it and the lateral with the torsion modes
/// in it; a mode that vanishes at every fastener (k a multiple of 2N_f) is a block of its own
/// per direction, the bare rail's oscillator.
fn blocks(b: &Basis) -> Vec<Block> {
    let (nf, nm) = (b.nf, b.nm);
    let f = &b.cfg.fastener;
    let r = &b.cfg.rail;
    let weight = |bin: usize| {
        if bin == nf - 1 {
            nf as f64
        } else {
            nf as f64 / 2.0
        }
    };
    let mut by_bin: Vec<Vec<(usize, f64)>> = vec![Vec::new(); nf];
    let mut free = Vec::new();
    for k in 0..nm {
        match b.bins[k] {
            Some((bin, s)) => by_bin[bin].push((k, s)),
            None => free.push(k),
        }
    }
    let mut out = Vec::new();
    let (nz, ny, np) = (b.norm[0], b.norm[1], b.norm[2]);
    let kt = f.kv * r.b * r.b + f.kh * r.a * r.a;
    let ct = f.cv * r.b * r.b + f.ch * r.a * r.a;
    for (bin, modes) in by_bin.iter().enumerate() {
        if modes.is_empty() {
            continue;
        }
        let g = weight(bin);
        let p = modes.len();
        // Vertical: diag(ω², 2ζω) plus the pads' k_v, c_v through the bin's rank-one coupling.
        let mut k = vec![0.0; p * p];
        let mut c = vec![0.0; p * p];
        for (i, &(ki, si)) in modes.iter().enumerate() {
            for (j, &(_, sj)) in modes.iter().enumerate() {
                k[i * p + j] = f.kv * nz * nz * g * si * sj;
                c[i * p + j] = f.cv * nz * nz * g * si * sj;
            }
            k[i * p + i] += b.omega2[0][ki];
            c[i * p + i] += b.damp[0][ki];
        }
        out.push(Block {
            idx: modes.iter().map(|&(ki, _)| ki).collect(),
            k,
            c,
        });
        // Lateral (first p) and torsion (next p): the lateral pad acts a_r below the torsion
        // centre, the vertical pad halves ±b_r beside it.
        let q = 2 * p;
        let mut k = vec![0.0; q * q];
        let mut c = vec![0.0; q * q];
        for (i, &(ki, si)) in modes.iter().enumerate() {
            for (j, &(_, sj)) in modes.iter().enumerate() {
                let ss = g * si * sj;
                k[i * q + j] = f.kh * ny * ny * ss;
                c[i * q + j] = f.ch * ny * ny * ss;
                k[i * q + p + j] = f.kh * r.a * ny * np * ss;
                c[i * q + p + j] = f.ch * r.a * ny * np * ss;
                k[(p + i) * q + j] = f.kh * r.a * ny * np * ss;
                c[(p + i) * q + j] = f.ch * r.a * ny * np * ss;
                k[(p + i) * q + p + j] = kt * np * np * ss;
                c[(p + i) * q + p + j] = ct * np * np * ss;
            }
            k[i * q + i] += b.omega2[1][ki];
            c[i * q + i] += b.damp[1][ki];
            k[(p + i) * q + p + i] += b.omega2[2][ki];
            c[(p + i) * q + p + i] += b.damp[2][ki];
        }
        let mut idx: Vec<usize> = modes.iter().map(|&(ki, _)| nm + ki).collect();
        idx.extend(modes.iter().map(|&(ki, _)| 2 * nm + ki));
        out.push(Block { idx, k, c });
    }
    for &ki in &free {
        for d in 0..3 {
            out.push(Block {
                idx: vec![d * nm + ki],
                k: vec![b.omega2[d][ki]],
                c: vec![b.damp[d][ki]],
            });
        }
    }
    out
}

/// E and G₀..G₂ of q̈ + C q̇ + K q = F over Δ (see the module documentation).
fn propagate_block(k: &[f64], c: &[f64], p: usize, dt: f64) -> (Vec<f64>, [Vec<f64>; 3]) {
    // Time in units of Δ and the state (q, Δ·q̇): entries of order (ωΔ)², not ω², so the
    // exponential's scaling and squaring works on a balanced matrix.
    let n = 5 * p;
    let mut m = DMatrix::<f64>::zeros(n, n);
    for i in 0..p {
        m[(i, p + i)] = 1.0;
        for j in 0..p {
            m[(p + i, j)] = -k[i * p + j] * dt * dt;
            m[(p + i, p + j)] = -c[i * p + j] * dt;
        }
        m[(p + i, 2 * p + i)] = dt * dt;
        m[(2 * p + i, 3 * p + i)] = 1.0;
        m[(3 * p + i, 4 * p + i)] = 1.0;
    }
    let x = m.exp();
    // Unscaled: rows of q̇ divided by Δ, columns of q̇ multiplied by it.
    let row = |i: usize| if i < p { 1.0 } else { 1.0 / dt };
    let mut e = vec![0.0; 4 * p * p];
    for i in 0..2 * p {
        for j in 0..2 * p {
            let col = if j < p { 1.0 } else { dt };
            e[i * 2 * p + j] = x[(i, j)] * row(i) * col;
        }
    }
    // The forcing F(σ) = c₀ + c₁σ + c₂σ² enters as (F, F', F'') = (c₀, c₁, 2c₂) at σ = 0;
    // through the samples f₀, f½, f₁: c₁ = −3f₀ + 4f½ − f₁, 2c₂ = 4f₀ − 8f½ + 4f₁.
    let mut g = [
        vec![0.0; 2 * p * p],
        vec![0.0; 2 * p * p],
        vec![0.0; 2 * p * p],
    ];
    for i in 0..2 * p {
        for j in 0..p {
            let (p0, p1, p2) = (x[(i, 2 * p + j)], x[(i, 3 * p + j)], x[(i, 4 * p + j)]);
            g[0][i * p + j] = (p0 - 3.0 * p1 + 4.0 * p2) * row(i);
            g[1][i * p + j] = (4.0 * p1 - 8.0 * p2) * row(i);
            g[2][i * p + j] = (-p1 + 4.0 * p2) * row(i);
        }
    }
    (e, g)
}

impl Propagator {
    /// The propagators of every block of `basis` over `dt`.
    pub fn new(basis: &Basis, dt: f64, unresolved: Unresolved) -> Self {
        let mut p = Propagator {
            dt,
            unresolved,
            one_w: Vec::new(),
            two_w: Vec::new(),
            one: Vec::new(),
            two: Vec::new(),
            general: Vec::new(),
        };
        for mut bl in blocks(basis) {
            let n = bl.idx.len();
            if unresolved.zeta > 0.0 {
                for i in 0..n {
                    let w = bl.k[i * n + i].sqrt();
                    if w > unresolved.omega {
                        bl.c[i * n + i] += 2.0 * unresolved.zeta * w;
                    }
                }
            }
            let (e, g) = propagate_block(&bl.k, &bl.c, n, dt);
            match n {
                1 => p.one.push(One {
                    i: bl.idx[0],
                    m: [
                        e[0], e[1], e[2], e[3], g[0][0], g[1][0], g[2][0], g[0][1], g[1][1],
                        g[2][1],
                    ],
                }),
                2 => {
                    let mut t = Two {
                        i: [bl.idx[0], bl.idx[1]],
                        e: [[0.0; 4]; 4],
                        g: [[[0.0; 2]; 3]; 4],
                    };
                    for r in 0..4 {
                        t.e[r].copy_from_slice(&e[r * 4..r * 4 + 4]);
                        for (ts, gs) in t.g[r].iter_mut().zip(&g) {
                            ts.copy_from_slice(&gs[r * 2..r * 2 + 2]);
                        }
                    }
                    p.two.push(t);
                }
                _ => p.general.push(BlockPropagator { idx: bl.idx, e, g }),
            }
        }
        p.group();
        p
    }

    /// Moves runs of [`W`] blocks at consecutive indices from `one`, `two` to `one_w`, `two_w`.
    fn group(&mut self) {
        let mut one = std::mem::take(&mut self.one);
        one.sort_by_key(|b| b.i);
        let mut t = 0;
        while t < one.len() {
            let run = &one[t..(t + W).min(one.len())];
            if run.len() == W && run.iter().enumerate().all(|(l, b)| b.i == run[0].i + l) {
                self.one_w.push(OneW {
                    i: run[0].i,
                    m: std::array::from_fn(|c| std::array::from_fn(|l| run[l].m[c])),
                });
                t += W;
            } else {
                self.one.push(one[t]);
                t += 1;
            }
        }
        let mut two = std::mem::take(&mut self.two);
        two.sort_by_key(|b| b.i);
        let mut t = 0;
        while t < two.len() {
            let run = &two[t..(t + W).min(two.len())];
            let [i0, i1] = run[0].i;
            let consecutive = run.iter().enumerate().all(|(l, b)| b.i == [i0 + l, i1 + l]);
            if run.len() == W && consecutive && i0 + W <= i1 {
                self.two_w.push(TwoW {
                    i: [i0, i1],
                    e: std::array::from_fn(|r| {
                        std::array::from_fn(|c| std::array::from_fn(|l| run[l].e[r][c]))
                    }),
                    g: std::array::from_fn(|r| {
                        std::array::from_fn(|s| {
                            std::array::from_fn(|c| std::array::from_fn(|l| run[l].g[r][s][c]))
                        })
                    }),
                });
                t += W;
            } else {
                self.two.push(two[t]);
                t += 1;
            }
        }
    }

    /// Advances (q, v) of both rails (layout of [`crate::rails::Track`]) over Δ under the modal
    /// forces `f` sampled at its start, middle and end.
    pub fn apply(&self, nm: usize, q: &mut [f64], v: &mut [f64], f: [&[f64]; 3], y: &mut Vec<f64>) {
        #[cfg(target_arch = "x86_64")]
        let avx = std::arch::is_x86_feature_detected!("avx");
        for rail in 0..2 {
            let base = rail * 3 * nm;
            #[cfg(target_arch = "x86_64")]
            if avx {
                // SAFETY: the CPU has AVX.
                unsafe { self.pairs_avx(base, q, v, f) };
            } else {
                self.pairs(base, q, v, f);
            }
            #[cfg(not(target_arch = "x86_64"))]
            self.pairs(base, q, v, f);
            for b in &self.one {
                let i = base + b.i;
                let (qi, vi) = (q[i], v[i]);
                let (f0, f1, f2) = (f[0][i], f[1][i], f[2][i]);
                let m = &b.m;
                q[i] = m[0] * qi + m[1] * vi + m[4] * f0 + m[5] * f1 + m[6] * f2;
                v[i] = m[2] * qi + m[3] * vi + m[7] * f0 + m[8] * f1 + m[9] * f2;
            }
            for b in &self.two {
                let (i0, i1) = (base + b.i[0], base + b.i[1]);
                let st = [q[i0], q[i1], v[i0], v[i1]];
                let fs = [
                    [f[0][i0], f[0][i1]],
                    [f[1][i0], f[1][i1]],
                    [f[2][i0], f[2][i1]],
                ];
                let mut out = [0.0; 4];
                for (r, o) in out.iter_mut().enumerate() {
                    let e = &b.e[r];
                    let g = &b.g[r];
                    *o = e[0] * st[0]
                        + e[1] * st[1]
                        + e[2] * st[2]
                        + e[3] * st[3]
                        + (g[0][0] * fs[0][0] + g[0][1] * fs[0][1])
                        + (g[1][0] * fs[1][0] + g[1][1] * fs[1][1])
                        + (g[2][0] * fs[2][0] + g[2][1] * fs[2][1]);
                }
                q[i0] = out[0];
                q[i1] = out[1];
                v[i0] = out[2];
                v[i1] = out[3];
            }
            for bl in &self.general {
                let p = bl.idx.len();
                y.clear();
                y.extend(bl.idx.iter().map(|&i| q[base + i]));
                y.extend(bl.idx.iter().map(|&i| v[base + i]));
                for (row, &i) in bl.idx.iter().enumerate() {
                    q[base + i] = combine(bl, row, p, y, f, base);
                }
                for (row, &i) in bl.idx.iter().enumerate() {
                    v[base + i] = combine(bl, p + row, p, y, f, base);
                }
            }
        }
    }

    /// The blocks of `one_w` and `two_w` of the rail at `base`, [`W`] at a time (SSE2 on
    /// x86-64).
    fn pairs(&self, base: usize, q: &mut [f64], v: &mut [f64], f: [&[f64]; 3]) {
        self.pairs_one(&self.one_w, base, q, v, f);
        self.pairs_two(&self.two_w, base, q, v, f);
    }

    fn pairs_one(&self, one: &[OneW], base: usize, q: &mut [f64], v: &mut [f64], f: [&[f64]; 3]) {
        for b in one {
            let i = base + b.i;
            let (qi, vi) = (P::load(q, i), P::load(v, i));
            let (f0, f1, f2) = (P::load(f[0], i), P::load(f[1], i), P::load(f[2], i));
            let m = b.m.map(P::new);
            let qo = m[0] * qi + m[1] * vi + m[4] * f0 + m[5] * f1 + m[6] * f2;
            let vo = m[2] * qi + m[3] * vi + m[7] * f0 + m[8] * f1 + m[9] * f2;
            qo.store(q, i);
            vo.store(v, i);
        }
    }

    fn pairs_two(&self, two: &[TwoW], base: usize, q: &mut [f64], v: &mut [f64], f: [&[f64]; 3]) {
        for b in two {
            let (i0, i1) = (base + b.i[0], base + b.i[1]);
            let st = [
                P::load(q, i0),
                P::load(q, i1),
                P::load(v, i0),
                P::load(v, i1),
            ];
            let fs = f.map(|f| [P::load(f, i0), P::load(f, i1)]);
            let row = |r: usize| {
                let e = b.e[r].map(P::new);
                let g = b.g[r].map(|g| g.map(P::new));
                e[0] * st[0]
                    + e[1] * st[1]
                    + e[2] * st[2]
                    + e[3] * st[3]
                    + (g[0][0] * fs[0][0] + g[0][1] * fs[0][1])
                    + (g[1][0] * fs[1][0] + g[1][1] * fs[1][1])
                    + (g[2][0] * fs[2][0] + g[2][1] * fs[2][1])
            };
            let out = [row(0), row(1), row(2), row(3)];
            out[0].store(q, i0);
            out[1].store(q, i1);
            out[2].store(v, i0);
            out[3].store(v, i1);
        }
    }

    /// [`Propagator::pairs`] with AVX: two of its W-lane blocks side by side in one register
    /// where two follow each other, the same operations lane by lane (no FMA: a fused
    /// multiply-add would round differently).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    fn pairs_avx(&self, base: usize, q: &mut [f64], v: &mut [f64], f: [&[f64]; 3]) {
        use std::arch::x86_64::*;
        let ld = |x: &[f64], i: usize| {
            let x = &x[i..i + 2 * W];
            // SAFETY: `x` holds four f64.
            unsafe { _mm256_loadu_pd(x.as_ptr()) }
        };
        let st = |y: __m256d, x: &mut [f64], i: usize| {
            let x = &mut x[i..i + 2 * W];
            // SAFETY: `x` holds four f64.
            unsafe { _mm256_storeu_pd(x.as_mut_ptr(), y) }
        };
        let c = |a: [f64; W], b: [f64; W]| _mm256_setr_pd(a[0], a[1], b[0], b[1]);
        let (mul, add) = (_mm256_mul_pd, _mm256_add_pd);
        let mut t = 0;
        while t < self.one_w.len() {
            let (a, b) = (&self.one_w[t], self.one_w.get(t + 1));
            let Some(b) = b.filter(|b| b.i == a.i + W) else {
                self.pairs_one(&self.one_w[t..t + 1], base, q, v, f);
                t += 1;
                continue;
            };
            let i = base + a.i;
            let (qi, vi) = (ld(q, i), ld(v, i));
            let (f0, f1, f2) = (ld(f[0], i), ld(f[1], i), ld(f[2], i));
            let m: [__m256d; 10] = std::array::from_fn(|k| c(a.m[k], b.m[k]));
            let sum = |x: [(__m256d, __m256d); 5]| {
                let mut s = mul(x[0].0, x[0].1);
                for &(p, r) in &x[1..] {
                    s = add(s, mul(p, r));
                }
                s
            };
            let qo = sum([(m[0], qi), (m[1], vi), (m[4], f0), (m[5], f1), (m[6], f2)]);
            let vo = sum([(m[2], qi), (m[3], vi), (m[7], f0), (m[8], f1), (m[9], f2)]);
            st(qo, q, i);
            st(vo, v, i);
            t += 2;
        }
        let mut t = 0;
        while t < self.two_w.len() {
            let (a, b) = (&self.two_w[t], self.two_w.get(t + 1));
            let Some(b) = b.filter(|b| b.i == [a.i[0] + W, a.i[1] + W]) else {
                self.pairs_two(&self.two_w[t..t + 1], base, q, v, f);
                t += 1;
                continue;
            };
            let (i0, i1) = (base + a.i[0], base + a.i[1]);
            let s = [ld(q, i0), ld(q, i1), ld(v, i0), ld(v, i1)];
            let fs = f.map(|f| [ld(f, i0), ld(f, i1)]);
            let row = |r: usize| {
                let e: [__m256d; 4] = std::array::from_fn(|k| c(a.e[r][k], b.e[r][k]));
                let g = |j: usize, k: usize| c(a.g[r][j][k], b.g[r][j][k]);
                let mut o = mul(e[0], s[0]);
                o = add(o, mul(e[1], s[1]));
                o = add(o, mul(e[2], s[2]));
                o = add(o, mul(e[3], s[3]));
                for (j, fj) in fs.iter().enumerate() {
                    o = add(o, add(mul(g(j, 0), fj[0]), mul(g(j, 1), fj[1])));
                }
                o
            };
            let out = [row(0), row(1), row(2), row(3)];
            st(out[0], q, i0);
            st(out[1], q, i1);
            st(out[2], v, i0);
            st(out[3], v, i1);
            t += 2;
        }
    }
}

/// Row `row` of E y + Σ G_s f_s for one block.
fn combine(
    bl: &BlockPropagator,
    row: usize,
    p: usize,
    y: &[f64],
    f: [&[f64]; 3],
    base: usize,
) -> f64 {
    let mut s = 0.0;
    let er = &bl.e[row * 2 * p..(row + 1) * 2 * p];
    for (a, b) in er.iter().zip(y) {
        s += a * b;
    }
    for (gs, fs) in bl.g.iter().zip(f) {
        let gr = &gs[row * p..(row + 1) * p];
        for (a, &i) in gr.iter().zip(&bl.idx) {
            s += a * fs[base + i];
        }
    }
    s
}
