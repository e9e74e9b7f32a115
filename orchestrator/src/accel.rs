//! Acceleration of the fixed-point iteration x ↦ H(x) on the stacked coupling-input vector,
//! kept apart from the coupling scheme as preCICE does it (Uekermann 2016; Degroote et al. 2009;
//! Haelterman et al. 2016 for the QR filter).
//!
//! In one time window, iteration k hands in the iterate xᵏ (the inputs the FMUs stepped with)
//! and x̃ᵏ = H(xᵏ) (the inputs their outputs now imply); the residual is rᵏ = x̃ᵏ − xᵏ. The
//! acceleration writes xᵏ⁺¹ into `x`. The master also uses these methods, one window long, for
//! the fixed point of the initial coupling (x = G(x) in initialization mode).

/// One acceleration method.
pub trait Acceleration: Send {
    /// Short name for reports.
    fn name(&self) -> &'static str;
    /// Computes the next iterate into `x` from the current iterate `x` and `xt` = H(x);
    /// `k` counts iterations in the current window from 0.
    fn next(&mut self, k: usize, x: &mut [f64], xt: &[f64]);
    /// Called once a window is accepted (lets methods reuse information across windows).
    fn end_window(&mut self) {}
}

/// Plain fixed-point iteration: xᵏ⁺¹ = x̃ᵏ.
#[derive(Debug, Default, Clone)]
pub struct NoAcceleration;

impl Acceleration for NoAcceleration {
    fn name(&self) -> &'static str {
        "none"
    }
    fn next(&mut self, _k: usize, x: &mut [f64], xt: &[f64]) {
        x.copy_from_slice(xt);
    }
}

/// Constant under-relaxation: xᵏ⁺¹ = xᵏ + ω rᵏ.
#[derive(Debug, Clone)]
pub struct Constant {
    /// Relaxation factor ω (0 < ω ≤ 1 under-relaxes).
    pub omega: f64,
}

impl Acceleration for Constant {
    fn name(&self) -> &'static str {
        "constant"
    }
    fn next(&mut self, _k: usize, x: &mut [f64], xt: &[f64]) {
        for (xi, &ti) in x.iter_mut().zip(xt) {
            *xi += self.omega * (ti - *xi);
        }
    }
}

/// Aitken's dynamic relaxation (Küttler & Wall 2008):
/// ωₖ = −ωₖ₋₁ (rᵏ⁻¹ · (rᵏ − rᵏ⁻¹)) / ‖rᵏ − rᵏ⁻¹‖², starting each window from the initial ω.
///
/// `bounded` keeps ω in (0, 1] (a non-positive or undefined estimate restarts from the initial
/// ω): for parallel (Jacobi) iterations. Their iteration map between two units is block
/// off-diagonal, its eigenvalues come in pairs ±λ and successive residuals alternate between
/// the two eigenvectors' directions, so the secant estimate of one factor is noise; on the
/// two-mass system it cycled through ω ≈ −0.95, 1.9, 2.7, 0.33, 0.67, 0.6, where ω < 0 and
/// ω > 2/(1 + |λ|) each amplify one of the pair, and the run diverged. With ω in (0, 1] each
/// update is a convex combination of x and x̃, and |1 − ω + ωλ| ≤ 1 − ω + ω|λ| < 1 for every
/// eigenvalue with |λ| < 1: it converges whenever plain iteration does.
#[derive(Debug, Clone)]
pub struct Aitken {
    /// Initial relaxation factor of each window.
    pub initial: f64,
    /// ω kept in (0, 1] (parallel iterations).
    pub bounded: bool,
    omega: f64,
    r_prev: Vec<f64>,
}

impl Aitken {
    /// Aitken relaxation starting each window at `initial`, unbounded.
    pub fn new(initial: f64) -> Aitken {
        Aitken {
            initial,
            bounded: false,
            omega: initial,
            r_prev: Vec::new(),
        }
    }

    /// As [`Aitken::new`] with ω kept in (0, 1], for parallel iterations.
    pub fn bounded(initial: f64) -> Aitken {
        Aitken {
            bounded: true,
            ..Aitken::new(initial)
        }
    }
}

impl Acceleration for Aitken {
    fn name(&self) -> &'static str {
        "aitken"
    }
    fn next(&mut self, k: usize, x: &mut [f64], xt: &[f64]) {
        let r: Vec<f64> = xt.iter().zip(x.iter()).map(|(t, xi)| t - xi).collect();
        if k == 0 || self.r_prev.len() != r.len() {
            // preCICE keeps the sign of the last factor but caps its size at the initial one.
            self.omega = self.omega.signum() * self.initial.min(self.omega.abs());
            if self.omega == 0.0 || !self.omega.is_finite() {
                self.omega = self.initial;
            }
        } else {
            let mut num = 0.0;
            let mut den = 0.0;
            for (ri, pi) in r.iter().zip(&self.r_prev) {
                let d = ri - pi;
                num += pi * d;
                den += d * d;
            }
            if den > 0.0 {
                self.omega = -self.omega * num / den;
            }
        }
        if self.bounded {
            if self.omega.is_nan() || self.omega <= 0.0 {
                self.omega = self.initial;
            }
            self.omega = self.omega.min(1.0);
        }
        for (xi, ri) in x.iter_mut().zip(&r) {
            *xi += self.omega * ri;
        }
        self.r_prev = r;
    }
    fn end_window(&mut self) {
        self.r_prev.clear();
    }
}

/// IQN-ILS (interface quasi-Newton with inverse Jacobian from a least-squares model,
/// Degroote et al. 2009), as in preCICE: columns Vᵢ = rᵏ − rⁱ-differences and
/// Wᵢ = x̃-differences; α = argmin ‖V α + rᵏ‖ with the QR2 filter (Haelterman et al. 2016: in
/// the order newest to oldest, a column whose part orthogonal to the newer columns kept is
/// below `filter` times its norm is dropped); xᵏ⁺¹ = x̃ᵏ + W α. Columns of up to `reuse` past
/// windows are kept.
///
/// The least squares are solved through R of V's QR factorisation in that order, without Q:
/// R is the Cholesky factor of VᵀV, and the Gram matrix VᵀV is kept up to date column by
/// column (a new column costs its dot products with the others; dropping a window drops its
/// rows), so an iteration costs O(n·m) for m columns of length n, plus O(m³) for the small
/// factorisation. The QR2 criterion is the same: the squared norm of a column's part
/// orthogonal to the newer kept ones is the Cholesky pivot G_ii − Σ_j R_ji². Re-orthogonalising
/// every column at every iteration (modified Gram–Schmidt on V, as preCICE's QR2 filter does)
/// costs O(n·m²), and keeping Q up to date with Givens rotations as preCICE inserts a column at
/// the front costs about 7 times the O(n·m) of the dot products here (every rotation touches two
/// columns of Q). Without Q, α is found from the normal equations, so its relative error grows
/// with the square of V's condition number; the filter bounds that (every kept column has at
/// least a fraction `filter` of its norm outside the newer ones), and an α off by 1e-8 of itself
/// changes an update by far less than the convergence limit.
#[derive(Debug, Clone)]
pub struct IqnIls {
    /// Relaxation factor for the first iteration when there are no columns.
    pub initial: f64,
    /// Number of past windows whose columns are reused.
    pub reuse: usize,
    /// QR2 filter limit (relative).
    pub filter: f64,
    /// Most columns kept in total.
    pub max_columns: usize,
    /// Secant columns, oldest first.
    cols: Vec<Column>,
    /// Gram matrix of `cols`: gram[i][j] = vᵢ·vⱼ for j ≤ i.
    gram: Vec<Vec<f64>>,
    /// Windows ended so far (the id of the current one).
    window: u64,
    last_r: Vec<f64>,
    last_xt: Vec<f64>,
    r: Vec<f64>,
    /// Work space of the factorisation (kept between calls to save the allocations).
    coef: Vec<f64>,
    acc: Vec<f64>,
    pivot: Vec<f64>,
    gcol: Vec<f64>,
    /// Serial number of the next column.
    next_id: u64,
    /// The filtered factorisation of the last call, while no column has been added since.
    factor: Option<Factor>,
}

#[derive(Debug, Clone)]
struct Column {
    v: Vec<f64>,
    w: Vec<f64>,
    window: u64,
    /// Serial number: the columns held have consecutive ones, oldest first.
    id: u64,
}

/// The columns the filter kept, in the order of the factorisation (newest first), and column a
/// of R for each. The factorisation of a list of candidates begins with that of every prefix of
/// it (a candidate's coefficients and its filter decision depend on the newer kept ones only),
/// so when the oldest columns are dropped and none is added, which happens between the last
/// iteration of a window and the first of the next, the factorisation is this one without the
/// dropped columns: the same numbers, bit for bit, without the O(m³) work.
#[derive(Debug, Clone)]
struct Factor {
    ids: Vec<u64>,
    rt: Vec<Vec<f64>>,
    /// The settings it was computed with.
    filter: f64,
    max_columns: usize,
}

impl IqnIls {
    /// IQN-ILS with the given initial relaxation and number of reused windows (filter 1e-3,
    /// at most 100 columns).
    pub fn new(initial: f64, reuse: usize) -> IqnIls {
        IqnIls {
            initial,
            reuse,
            filter: 1e-3,
            max_columns: 100,
            cols: Vec::new(),
            gram: Vec::new(),
            window: 0,
            last_r: Vec::new(),
            last_xt: Vec::new(),
            r: Vec::new(),
            coef: Vec::new(),
            acc: Vec::new(),
            pivot: Vec::new(),
            gcol: Vec::new(),
            next_id: 0,
            factor: None,
        }
    }

    /// Secant columns held (current and reused windows).
    pub fn columns(&self) -> usize {
        self.cols.len()
    }

    /// The Cholesky factor of the Gram matrix of the candidates `order` with the QR2 filter:
    /// the kept columns (indices into `cols`) and column a of R for each.
    fn factorise(&mut self, order: &[usize]) -> (Vec<usize>, Vec<Vec<f64>>) {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx") {
            // SAFETY: the CPU has AVX.
            return unsafe { self.factorise_avx(order) };
        }
        self.factorise_any(order)
    }

    /// [`IqnIls::factorise`] in AVX lanes: the same operations in the same order (no fused
    /// multiply–add), so the same bits, four sums at a time instead of two.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    fn factorise_avx(&mut self, order: &[usize]) -> (Vec<usize>, Vec<Vec<f64>>) {
        self.factorise_any(order)
    }

    #[inline(always)]
    fn factorise_any(&mut self, order: &[usize]) -> (Vec<usize>, Vec<Vec<f64>>) {
        let gram = &self.gram;
        let g = |i: usize, j: usize| {
            if j <= i { gram[i][j] } else { gram[j][i] }
        };
        // Cholesky of the Gram matrix in that order with QR2 filtering: rt[a] is column a of R
        // (coefficients on the kept columns before it, then its diagonal). Right-looking: once
        // a column is kept, its coefficient in every later candidate is computed at once, so
        // the sums of different candidates (independent, each in the order of the kept
        // columns, as a left-looking factorisation forms them) run side by side instead of one
        // chain of additions after another; so do the sums of squares of each candidate's
        // coefficients, `pivot`, the part of its squared norm in the kept columns.
        // `coef[a·m + u]`: candidate u's coefficient on kept column a.
        let mut kept: Vec<usize> = Vec::new();
        let mut rt: Vec<Vec<f64>> = Vec::new();
        let mc = order.len();
        let (coef, acc, pivot, gcol) = (
            &mut self.coef,
            &mut self.acc,
            &mut self.pivot,
            &mut self.gcol,
        );
        coef.clear();
        coef.resize(mc * mc, 0.0);
        acc.clear();
        acc.resize(mc, 0.0);
        pivot.clear();
        pivot.resize(mc, -0.0);
        gcol.clear();
        gcol.resize(mc, 0.0);
        for t in 0..mc {
            let i = order[t];
            let norm2 = g(i, i);
            if norm2.is_nan() || norm2 <= 0.0 {
                continue;
            }
            let nk = kept.len();
            let d = norm2 - pivot[t];
            if d.is_nan() || d < self.filter * self.filter * norm2 {
                continue;
            }
            let diag = d.sqrt();
            // Σ_l R[l][nk]·c_u[l] for every later candidate u, summed over l in order from
            // −0.0 as `Iterator::sum` does, then its coefficient on the new kept column.
            let acc = &mut acc[t + 1..];
            acc.fill(-0.0);
            for l in 0..nk {
                let r = coef[l * mc + t];
                let row = &coef[l * mc + t + 1..(l + 1) * mc];
                for (a, &c) in acc.iter_mut().zip(row) {
                    *a += r * c;
                }
            }
            let gcol = &mut gcol[t + 1..];
            for (gv, &u) in gcol.iter_mut().zip(&order[t + 1..]) {
                *gv = g(u, i);
            }
            let out = &mut coef[nk * mc + t + 1..(nk + 1) * mc];
            for ((o, &sum), &gv) in out.iter_mut().zip(acc.iter()).zip(gcol.iter()) {
                *o = (gv - sum) / diag;
            }
            for (p, &c) in pivot[t + 1..].iter_mut().zip(out.iter()) {
                *p += c * c;
            }
            let mut col: Vec<f64> = (0..nk).map(|a| coef[a * mc + t]).collect();
            col.push(diag);
            rt.push(col);
            kept.push(i);
        }
        (kept, rt)
    }

    /// The factorisation `f` of an earlier call without the columns older than the oldest
    /// candidate now, `oldest` (an index into `cols`; the dropped columns are among them, at
    /// the end of `f`): what [`IqnIls::factorise`] would compute, as [`Factor`] explains.
    fn reduced(&self, mut f: Factor, oldest: Option<usize>) -> (Vec<usize>, Vec<Vec<f64>>) {
        let (Some(first), Some(oldest)) = (self.cols.first(), oldest.map(|i| self.cols[i].id))
        else {
            return (Vec::new(), Vec::new());
        };
        while f.ids.last().is_some_and(|&id| id < oldest) {
            f.ids.pop();
            f.rt.pop();
        }
        let kept = f.ids.iter().map(|&id| (id - first.id) as usize).collect();
        (kept, f.rt)
    }

    /// Drops every column of windows before `first` (they are the oldest, at the front).
    fn drop_before(&mut self, first: u64) {
        let n = self.cols.iter().take_while(|c| c.window < first).count();
        if n > 0 {
            self.cols.drain(..n);
            self.gram.drain(..n);
            for row in &mut self.gram {
                row.drain(..n);
            }
        }
    }
}

impl Acceleration for IqnIls {
    fn name(&self) -> &'static str {
        "iqn-ils"
    }
    fn next(&mut self, k: usize, x: &mut [f64], xt: &[f64]) {
        let n = x.len();
        self.r.clear();
        self.r.extend(xt.iter().zip(x.iter()).map(|(t, xi)| t - xi));
        if self.cols.first().is_some_and(|c| c.v.len() != n) {
            self.cols.clear();
            self.gram.clear();
            self.factor = None;
        }
        if k > 0 && self.last_r.len() == n {
            let v: Vec<f64> = self
                .r
                .iter()
                .zip(&self.last_r)
                .map(|(a, b)| a - b)
                .collect();
            let w: Vec<f64> = xt.iter().zip(&self.last_xt).map(|(a, b)| a - b).collect();
            let mut row: Vec<f64> = self.cols.iter().map(|c| dot(&c.v, &v)).collect();
            row.push(dot(&v, &v));
            self.gram.push(row);
            self.cols.push(Column {
                v,
                w,
                window: self.window,
                id: self.next_id,
            });
            self.next_id += 1;
            self.factor = None;
        }
        self.last_r.clear();
        self.last_r.extend_from_slice(&self.r);
        self.last_xt.clear();
        self.last_xt.extend_from_slice(xt);
        // Newest columns first, so the filter drops old information before new.
        let m = self.cols.len();
        let order: Vec<usize> = (0..m).rev().take(self.max_columns).collect();
        let (kept, rt) = match self.factor.take() {
            Some(f) if f.filter == self.filter && f.max_columns == self.max_columns => {
                self.reduced(f, order.last().copied())
            }
            _ => self.factorise(&order),
        };
        let ids = kept.iter().map(|&i| self.cols[i].id).collect();
        self.factor = Some(Factor {
            ids,
            rt,
            filter: self.filter,
            max_columns: self.max_columns,
        });
        let rt = &self.factor.as_ref().expect("just set").rt;
        if kept.is_empty() {
            for (xi, ri) in x.iter_mut().zip(&self.r) {
                *xi += self.initial * ri;
            }
            return;
        }
        // Rᵀ y = −Vᵀ r (forward), R α = y (back); column a of R is rt[a].
        let nk = kept.len();
        let solve = |b: &[f64]| {
            let mut y = vec![0.0; nk];
            for a in 0..nk {
                let s: f64 = (0..a).map(|l| rt[a][l] * y[l]).sum();
                y[a] = (b[a] - s) / rt[a][a];
            }
            let mut alpha = vec![0.0; nk];
            for a in (0..nk).rev() {
                let s: f64 = (a + 1..nk).map(|c| rt[c][a] * alpha[c]).sum();
                alpha[a] = (y[a] - s) / rt[a][a];
            }
            alpha
        };
        let b: Vec<f64> = kept
            .iter()
            .map(|&i| -dot(&self.cols[i].v, &self.r))
            .collect();
        let alpha = solve(&b);
        x.copy_from_slice(xt);
        for (al, &i) in alpha.iter().zip(&kept) {
            for (xi, wi) in x.iter_mut().zip(&self.cols[i].w) {
                *xi += al * wi;
            }
        }
    }
    fn end_window(&mut self) {
        // Windows without columns do not count towards `reuse`.
        let has_current = self.cols.last().is_some_and(|c| c.window == self.window);
        if has_current {
            let mut windows: Vec<u64> = self.cols.iter().map(|c| c.window).collect();
            windows.dedup();
            // Keep the current window and the `reuse − 1` before it: `reuse` windows in all
            // once this one is past.
            let keep = self.reuse;
            if windows.len() > keep {
                let first = if keep == 0 {
                    u64::MAX
                } else {
                    windows[windows.len() - keep]
                };
                self.drop_before(first);
            }
            self.window += 1;
        }
        self.last_r.clear();
        self.last_xt.clear();
    }
}

/// Block scaling around another method (preCICE's "value" preconditioner, frozen after the
/// first iteration of a window): each block of the stacked vector is divided by the norm of its
/// first x̃ (of x if that is zero; unscaled if both are), so that a least-squares method weighs
/// every block by its relative residual, the measure the convergence limit uses, whatever the
/// units of its entries (N against m differ by 10⁷ between forces and displacements).
pub struct BlockScaled {
    inner: Box<dyn Acceleration>,
    blocks: Vec<Vec<usize>>,
    scale: Vec<f64>,
    sx: Vec<f64>,
    sxt: Vec<f64>,
}

impl BlockScaled {
    /// Scales `inner` per block; `blocks` list indices into the stacked vector (disjoint; an
    /// index in no block is left unscaled).
    pub fn new(inner: Box<dyn Acceleration>, blocks: Vec<Vec<usize>>) -> BlockScaled {
        BlockScaled {
            inner,
            blocks,
            scale: Vec::new(),
            sx: Vec::new(),
            sxt: Vec::new(),
        }
    }
}

impl Acceleration for BlockScaled {
    fn name(&self) -> &'static str {
        self.inner.name()
    }
    fn next(&mut self, k: usize, x: &mut [f64], xt: &[f64]) {
        let n = x.len();
        if k == 0 || self.scale.len() != n {
            self.scale = vec![1.0; n];
            for b in &self.blocks {
                let norm = |v: &[f64]| b.iter().map(|&i| v[i] * v[i]).sum::<f64>().sqrt();
                let s = [norm(xt), norm(x)]
                    .into_iter()
                    .find(|s| *s > 0.0 && s.is_finite())
                    .unwrap_or(1.0);
                for &i in b {
                    self.scale[i] = s;
                }
            }
        }
        self.sx.clear();
        self.sx
            .extend(x.iter().zip(&self.scale).map(|(v, s)| v / s));
        self.sxt.clear();
        self.sxt
            .extend(xt.iter().zip(&self.scale).map(|(v, s)| v / s));
        self.inner.next(k, &mut self.sx, &self.sxt);
        for ((xi, v), s) in x.iter_mut().zip(&self.sx).zip(&self.scale) {
            *xi = v * s;
        }
    }
    fn end_window(&mut self) {
        self.inner.end_window();
    }
}

/// a·b with eight partial sums (vectorised; a single running sum is bound by the latency of
/// its additions).
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut s = [0.0f64; 8];
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let tail: f64 = ca
        .remainder()
        .iter()
        .zip(cb.remainder())
        .map(|(x, y)| x * y)
        .sum();
    for (x, y) in ca.zip(cb) {
        for i in 0..8 {
            s[i] += x[i] * y[i];
        }
    }
    ((s[0] + s[4]) + (s[1] + s[5])) + ((s[2] + s[6]) + (s[3] + s[7])) + tail
}

#[cfg(test)]
mod tests {
    use super::*;

    /// H(x) = A x + b with a contraction-free A (spectral radius > 1): plain iteration
    /// diverges, the accelerated ones must converge to the fixed point (I − A)⁻¹ b.
    fn h(x: &[f64]) -> Vec<f64> {
        vec![
            -1.5 * x[0] + 0.3 * x[1] + 1.0,
            0.2 * x[0] - 1.2 * x[1] + 2.0,
        ]
    }

    fn solve(acc: &mut dyn Acceleration, max: usize) -> (Vec<f64>, usize) {
        let mut x = vec![0.0, 0.0];
        for k in 0..max {
            let xt = h(&x);
            let r: f64 = xt
                .iter()
                .zip(&x)
                .map(|(a, b)| (a - b).powi(2))
                .sum::<f64>()
                .sqrt();
            if r < 1e-12 {
                acc.end_window();
                return (x, k + 1);
            }
            acc.next(k, &mut x, &xt);
        }
        acc.end_window();
        (x, max)
    }

    fn exact() -> [f64; 2] {
        // (I − A) x = b with I − A = [[2.5, −0.3], [−0.2, 2.2]].
        let det = 2.5 * 2.2 - 0.3 * 0.2;
        [(1.0 * 2.2 + 0.3 * 2.0) / det, (2.5 * 2.0 + 0.2 * 1.0) / det]
    }

    #[test]
    fn iqn_ils_solves_a_linear_map_in_n_plus_one_iterations() {
        let mut acc = IqnIls::new(0.1, 0);
        let (x, its) = solve(&mut acc, 50);
        let e = exact();
        assert!(
            (x[0] - e[0]).abs() < 1e-10 && (x[1] - e[1]).abs() < 1e-10,
            "{x:?} vs {e:?}"
        );
        // Quasi-Newton on an affine map of dimension 2 is exact after 2 secant pairs.
        assert!(its <= 4, "iterations {its}");
    }

    #[test]
    fn iqn_ils_reuse_converges_at_once_in_the_next_window() {
        let mut acc = IqnIls::new(0.1, 4);
        solve(&mut acc, 50);
        let (x, its) = solve(&mut acc, 50);
        let e = exact();
        assert!((x[0] - e[0]).abs() < 1e-10, "{x:?}");
        assert!(
            its <= 2,
            "with reused columns the same affine map needs one update: {its}"
        );
    }

    /// H(x) in other units: block 1 (entries 0, 1) multiplied by s, so the fixed point is
    /// (e₀ s, e₁ s, …) for the fixed point e of `h` extended by a second, decoupled copy.
    fn h_scaled(x: &[f64], s: f64) -> Vec<f64> {
        let a = h(&[x[0] / s, x[1] / s]);
        let b = h(&[x[2], x[3]]);
        vec![a[0] * s, a[1] * s, b[0] + 0.1 * x[0] / s, b[1]]
    }

    #[test]
    fn block_scaling_makes_iqn_ils_independent_of_units() {
        // The same problem in two unit systems (block 1 scaled by 10⁷, as N against m): the
        // scaled method must produce the same iterates up to that factor, and solve the affine
        // map of dimension 4 in the plain first step and at most 4 secant updates.
        let blocks = vec![vec![0, 1], vec![2, 3]];
        let mut iterates = Vec::new();
        for s in [1.0, 1e7] {
            let mut inner = IqnIls::new(1.0, 0);
            // With preCICE's usual 10⁻³ one nearly dependent column is dropped here and one
            // more iteration is needed; 10⁻⁶ keeps the Krylov bound.
            inner.filter = 1e-6;
            let mut acc = BlockScaled::new(Box::new(inner), blocks.clone());
            let mut x = vec![0.0; 4];
            let mut path = Vec::new();
            for k in 0..10 {
                let xt = h_scaled(&x, s);
                path.push([x[0] / s, x[1] / s, x[2], x[3]]);
                acc.next(k, &mut x, &xt);
            }
            iterates.push(path);
        }
        for (k, (a, b)) in iterates[0].iter().zip(&iterates[1]).enumerate() {
            for (p, q) in a.iter().zip(b) {
                assert!(
                    (p - q).abs() <= 1e-9 * p.abs().max(1.0),
                    "iterate {k}: {a:?} vs {b:?}"
                );
            }
        }
        let e = exact();
        // Second block: (I − A) y = b + (0.1 e₀, 0).
        let det = 2.5 * 2.2 - 0.3 * 0.2;
        let (b0, b1) = (1.0 + 0.1 * e[0], 2.0);
        let y = [(b0 * 2.2 + 0.3 * b1) / det, (2.5 * b1 + 0.2 * b0) / det];
        // x⁵: the plain first step and 4 secant updates (GMRES is exact after 4 steps).
        let last = iterates[1][5];
        for (got, want) in last.iter().zip([e[0], e[1], y[0], y[1]]) {
            assert!((got - want).abs() < 1e-12, "{last:?}");
        }
    }

    /// The IQN-ILS update by modified Gram–Schmidt on V (newest column first, QR2 filter)
    /// redone from scratch at every iteration: what `IqnIls` computed before it kept the Gram
    /// matrix, as the oracle for it (first factor 0.5 without columns).
    struct Reference {
        reuse: usize,
        filter: f64,
        past: Vec<Vec<(Vec<f64>, Vec<f64>)>>,
        current: Vec<(Vec<f64>, Vec<f64>)>,
        last: Option<(Vec<f64>, Vec<f64>)>,
    }

    impl Acceleration for Reference {
        fn name(&self) -> &'static str {
            "reference"
        }
        fn next(&mut self, _k: usize, x: &mut [f64], xt: &[f64]) {
            let r: Vec<f64> = xt.iter().zip(x.iter()).map(|(t, xi)| t - xi).collect();
            if let Some((lr, lx)) = &self.last {
                let v = r.iter().zip(lr).map(|(a, b)| a - b).collect();
                let w = xt.iter().zip(lx).map(|(a, b)| a - b).collect();
                self.current.push((v, w));
            }
            self.last = Some((r.clone(), xt.to_vec()));
            let cols: Vec<&(Vec<f64>, Vec<f64>)> = self
                .current
                .iter()
                .rev()
                .chain(self.past.iter().flat_map(|w| w.iter().rev()))
                .collect();
            let mut q: Vec<Vec<f64>> = Vec::new();
            let mut rm: Vec<Vec<f64>> = Vec::new();
            let mut kept = Vec::new();
            for (ci, (v, _)) in cols.iter().enumerate() {
                let n0 = v.iter().map(|a| a * a).sum::<f64>().sqrt();
                let mut u = v.clone();
                let mut c = Vec::new();
                for qj in &q {
                    let d: f64 = qj.iter().zip(&u).map(|(a, b)| a * b).sum();
                    u.iter_mut().zip(qj).for_each(|(a, b)| *a -= d * b);
                    c.push(d);
                }
                let nr = u.iter().map(|a| a * a).sum::<f64>().sqrt();
                if n0 == 0.0 || nr < self.filter * n0 {
                    continue;
                }
                u.iter_mut().for_each(|a| *a /= nr);
                c.push(nr);
                q.push(u);
                rm.push(c);
                kept.push(ci);
            }
            let m = q.len();
            if m == 0 {
                x.iter_mut().zip(&r).for_each(|(xi, ri)| *xi += 0.5 * ri);
                return;
            }
            let b: Vec<f64> = q
                .iter()
                .map(|qj| -qj.iter().zip(&r).map(|(a, b)| a * b).sum::<f64>())
                .collect();
            let mut al = vec![0.0; m];
            for i in (0..m).rev() {
                let s: f64 = (i + 1..m).map(|j| rm[j][i] * al[j]).sum();
                al[i] = (b[i] - s) / rm[i][i];
            }
            x.copy_from_slice(xt);
            for (a, &ci) in al.iter().zip(&kept) {
                x.iter_mut()
                    .zip(&cols[ci].1)
                    .for_each(|(xi, wi)| *xi += a * wi);
            }
        }
        fn end_window(&mut self) {
            let cur = std::mem::take(&mut self.current);
            if self.reuse > 0 && !cur.is_empty() {
                self.past.insert(0, cur);
                self.past.truncate(self.reuse);
            }
            self.last = None;
        }
    }

    /// A nonlinear map of dimension 40 that drifts with t (a time-stepping coupling in
    /// miniature).
    fn drifting(n: usize) -> impl Fn(&[f64], f64) -> Vec<f64> {
        let a: Vec<Vec<f64>> = (0..n)
            .map(|i| {
                (0..n)
                    .map(|j| 0.9 * ((i * 7 + j * 3) as f64).sin() / (n as f64).sqrt())
                    .collect()
            })
            .collect();
        move |x: &[f64], t: f64| -> Vec<f64> {
            (0..n)
                .map(|i| {
                    let ax: f64 = a[i].iter().zip(x).map(|(p, q)| p * q).sum();
                    -1.3 * ax + 0.2 * x[i].sin() + (t + i as f64).cos()
                })
                .collect()
        }
    }

    /// Iterates `h` to 1e-10 in each of `windows` windows; returns the iterations per window.
    fn windows(
        h: &dyn Fn(&[f64], f64) -> Vec<f64>,
        n: usize,
        windows: usize,
        acc: &mut dyn Acceleration,
    ) -> Vec<usize> {
        let mut x = vec![0.0; n];
        let mut counts = Vec::new();
        for win in 0..windows {
            let t = 0.05 * win as f64;
            let mut k = 0;
            loop {
                let xt = h(&x, t);
                let res: f64 = xt.iter().zip(&x).map(|(p, q)| (p - q).powi(2)).sum();
                if res.sqrt() < 1e-10 || k == 60 {
                    break;
                }
                acc.next(k, &mut x, &xt);
                k += 1;
            }
            acc.end_window();
            counts.push(k);
        }
        counts
    }

    fn reference(reuse: usize) -> Reference {
        Reference {
            reuse,
            filter: 1e-3,
            past: vec![],
            current: vec![],
            last: None,
        }
    }

    #[test]
    fn a_reused_factorisation_gives_the_bits_of_a_new_one() {
        // The same drifting map through two IqnIls in lockstep, one made to factorise at every
        // call: every iterate must be equal bit for bit, with windows dropped (reuse 2 or 3),
        // kept columns among the dropped ones, and the column limit cutting (6 of up to 12).
        let n = 8;
        let h = |x: &[f64], t: f64| -> Vec<f64> {
            (0..n)
                .map(|i| {
                    let s = x[(i + 1) % n] + 0.5 * x[(i + 3) % n] - 0.3 * x[i];
                    0.4 * s.sin() + 0.3 * (t * (i as f64 + 1.0)).cos()
                })
                .collect()
        };
        for (reuse, max_columns) in [(3, 6), (2, 100)] {
            let mut a = IqnIls::new(0.5, reuse);
            a.max_columns = max_columns;
            let mut b = a.clone();
            let (mut xa, mut xb) = (vec![0.0; n], vec![0.0; n]);
            let (mut reused, mut kept_dropped, mut calls) = (0, 0, 0);
            for win in 0..60 {
                let t = 0.05 * win as f64;
                for k in 0..12 {
                    let xt = h(&xa, t);
                    let res: f64 = xt.iter().zip(&xa).map(|(p, q)| (p - q).powi(2)).sum();
                    if res.sqrt() < 1e-10 {
                        break;
                    }
                    if k == 0
                        && let Some(f) = &a.factor
                    {
                        reused += 1;
                        let first = a.cols.first().map_or(u64::MAX, |c| c.id);
                        kept_dropped += usize::from(f.ids.iter().any(|&id| id < first));
                    }
                    b.factor = None;
                    a.next(k, &mut xa, &xt);
                    b.next(k, &mut xb, &xt);
                    calls += 1;
                    let same = xa.iter().zip(&xb).all(|(p, q)| p.to_bits() == q.to_bits());
                    assert!(same, "window {win}, iteration {k}: {xa:?} vs {xb:?}");
                    let ids = |f: &IqnIls| f.factor.as_ref().map(|f| f.ids.clone());
                    assert_eq!(ids(&a), ids(&b));
                }
                a.end_window();
                b.end_window();
            }
            eprintln!(
                "reuse {reuse}, columns {max_columns}: {reused} of {calls} updates reused the \
                 factorisation, {kept_dropped} after dropping kept columns"
            );
            assert!(reused > 40, "{reused}");
            assert!(max_columns < 100 || kept_dropped > 10, "{kept_dropped}");
        }
    }

    #[test]
    fn iqn_ils_through_the_gram_matrix_equals_the_refactorised_update() {
        // One window of the drifting map: the Gram-matrix update and the QR2 update
        // recomputed by modified Gram–Schmidt give the same iterates to rounding, all the way
        // to convergence.
        let n = 40;
        let h = drifting(n);
        let (mut new, mut old) = (IqnIls::new(0.5, 0), reference(0));
        let (mut xn, mut xo) = (vec![0.0; n], vec![0.0; n]);
        let mut worst = 0.0f64;
        for k in 0..13 {
            let (tn, to) = (h(&xn, 0.0), h(&xo, 0.0));
            new.next(k, &mut xn, &tn);
            old.next(k, &mut xo, &to);
            let scale = xo.iter().fold(1.0f64, |m, v| m.max(v.abs()));
            let d = xn
                .iter()
                .zip(&xo)
                .fold(0.0f64, |m, (p, q)| m.max((p - q).abs()));
            worst = worst.max(d / scale);
        }
        let xt = h(&xn, 0.0);
        let res = xt
            .iter()
            .zip(&xn)
            .map(|(p, q)| (p - q).powi(2))
            .sum::<f64>();
        eprintln!(
            "one window: residual {:.2e}, largest difference {worst:.2e}",
            res.sqrt()
        );
        assert!(res.sqrt() < 1e-8);
        assert!(worst < 1e-12, "{worst}");
        // Over 30 drifting windows with 4 reused: columns left by the converged end of a window
        // are rounding noise, and the least squares on them are so ill-conditioned that any two
        // implementations part after the first reuse (measured: 5e-6 of x there, 1e-3 later);
        // both must still converge, as fast, and faster once columns are reused.
        let (mut new, mut old) = (IqnIls::new(0.5, 4), reference(4));
        let cn = windows(&h, n, 30, &mut new);
        let co = windows(&h, n, 30, &mut old);
        let (sn, so) = (cn.iter().sum::<usize>(), co.iter().sum::<usize>());
        eprintln!("iterations per window, Gram {cn:?} ({sn}), Gram–Schmidt {co:?} ({so})");
        assert!(cn.iter().all(|&k| k < 60) && co.iter().all(|&k| k < 60));
        assert!((sn as f64 / so as f64 - 1.0).abs() < 0.1, "{sn} vs {so}");
        assert!(cn[20..].iter().sum::<usize>() < cn[..10].iter().sum::<usize>());
    }

    /// Windows of the parallel (Jacobi) map of two coupled units, x = J x + b with J block
    /// off-diagonal (eigenvalues ±0.5) and a force-like entry 10³ times the
    /// position-like one, b drifting from window to window as in time stepping; returns the
    /// windows that did not reach 1e-12 relative in 100 iterations.
    fn jacobi_windows(acc: &mut dyn Acceleration) -> usize {
        let j = [[0.0, 250.0], [0.001, 0.0]];
        let mut failed = 0;
        let mut x = vec![0.0, 0.0];
        for w in 0..200 {
            let b = [
                20.0 * (w as f64 * 0.05).cos(),
                0.01 * (w as f64 * 0.03).sin(),
            ];
            let g = |x: &[f64]| vec![j[0][1] * x[1] + b[0], j[1][0] * x[0] + b[1]];
            let mut ok = false;
            for k in 0..100 {
                let xt = g(&x);
                let r = ((xt[0] - x[0]).powi(2) + (xt[1] - x[1]).powi(2)).sqrt();
                let n = (xt[0].powi(2) + xt[1].powi(2)).sqrt();
                if r <= 1e-12 * n {
                    ok = true;
                    break;
                }
                acc.next(k, &mut x, &xt);
            }
            acc.end_window();
            if !ok || !x.iter().all(|v| v.is_finite()) {
                failed += 1;
                x = vec![0.0, 0.0];
            }
        }
        failed
    }

    #[test]
    fn bounded_aitken_converges_on_a_parallel_iteration() {
        assert_eq!(jacobi_windows(&mut NoAcceleration), 0);
        assert_eq!(jacobi_windows(&mut Aitken::bounded(0.5)), 0);
        // Unbounded, the secant factor fails some windows (3 of 200) where plain iteration
        // converges.
        assert!(jacobi_windows(&mut Aitken::new(0.5)) > 0);
    }

    #[test]
    fn aitken_converges_where_plain_iteration_diverges() {
        let (_, its_none) = solve(&mut NoAcceleration, 60);
        assert_eq!(
            its_none, 60,
            "plain iteration must not converge (spectral radius > 1)"
        );
        let (x, its) = solve(&mut Aitken::new(0.3), 200);
        let e = exact();
        assert!((x[0] - e[0]).abs() < 1e-10, "{x:?} vs {e:?} after {its}");
        assert!(its < 60);
    }

    #[test]
    fn constant_relaxation_with_small_omega_converges_slowly() {
        // Eigenvalues of A are about −1.57 and −1.13: 1 − ω(1 − λ) has modulus < 1 for ω = 0.35.
        let (x, its) = solve(&mut Constant { omega: 0.35 }, 500);
        let e = exact();
        assert!((x[0] - e[0]).abs() < 1e-10, "{x:?}");
        let (_, its_iqn) = solve(&mut IqnIls::new(0.35, 0), 500);
        assert!(its_iqn < its, "IQN-ILS {its_iqn} vs constant {its}");
    }
}
