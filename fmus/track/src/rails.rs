//! The mechanical track: left and right rails as Euler–Bernoulli beams in vertical and
//! lateral bending and as Saint-Venant bars in torsion (reference paper Eqs. 1–5), simply
//! supported at the ends of the modelled length, on discrete spring–damper fasteners
//! (Eqs. 9–10) to the deck or to rigid ground, integrated by Zhai's explicit method (Eq. 11).
//!
//! Axes (docs/ports.md): x along the track, z up, y to the left; roll φ right-handed about x.
//! A rail section is described at its torsion centre: vertical deflection z_r, lateral y_r,
//! roll φ_r. A point of the section at (Δy, Δz) from the torsion centre moves by
//! (y_r − Δz·φ_r, z_r + Δy·φ_r). Hence:
//! - wheel contact at (e, +h_r): z = z_r + e·φ_r, y = y_r − h_r·φ_r; the wheel's normal load P
//!   (pressing down) and lateral force Q (+y) act on the rail as (Q, −P) there, i.e. with the
//!   moment M_W = −(P·e + Q·h_r) about x (Eq. 4 up to the sign convention of φ);
//! - rail-foot pads at (±b_r, −a_r): the vertical fastener (k_v, c_v) is split into two halves
//!   at ±b_r, the lateral one (k_h, c_h) acts at the foot, z_off = −a_r, so its moment on the
//!   rail is +a_r·F_y (Eq. 4: M_F = (F_V2 − F_V1)·b_r − F_L·a_r with F = −force on the rail);
//! - the deck reference point of fastener i is the track centreline at rail-seat level (the
//!   `deck[i]` ports); the seat of rail L (R) sits at Y = +d (−d) from it; a seat point at
//!   lateral offset Y moves vertically by u_z + Y·r_x and laterally by u_y (Eqs. 9–10 with the
//!   deck ports already at the surface, i.e. the bridge applies its own H_b).
//!
//! Modes: φ_k(x) = √(2/(μL)) sin(kπ(x − x₀)/L), mass-normalised with μ = m_r (bending) or
//! ρI₀ (torsion), ω_k² = EI (kπ/L)⁴/m_r or GK (kπ/L)²/ρI₀. The fasteners sit at
//! x_j = x₀ + (j − ½)s, so synthesis and projection at the fasteners are DST-III / DST-II
//! ([`crate::dst`]); modes beyond the N_f-th alias onto the N_f bins.

use crate::dst::{Dst, DstScratch, alias};
use crate::propagator::Propagator;
pub use crate::propagator::Unresolved;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;
use std::sync::{Arc, OnceLock};

fmi2::variables! {
    /// Handles of the rail parameters `rail.*` (the fields of [`RailProps`]).
    pub struct RailVars(t);
    /// Rail section properties. Defaults: CHN60 rail (docs/references.md: Zhai 2020; Adv. Civ.
    /// Eng. 2021, Table 2).
    #[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
    pub struct RailProps {
        /// Young's modulus, Pa. 2.059e11 (Zhai et al. 2004; Hindawi Adv. Civ. Eng. 2021, 8847633,
        /// Table 2).
        #[fmi(parameter, "rail.E", "Pa", desc = "Rail Young's modulus (CHN60: Adv. Civ. Eng. 2021, 8847633, Tab. 2)", min = 1e9, max = 1e13)]
        pub e: f64 = 2.059e11,
        /// Second moment of area for vertical bending (about the horizontal axis), m⁴. 3.217e-5
        /// (Adv. Civ. Eng. 2021, 8847633, Table 2).
        #[fmi(parameter, "rail.Iy", "m4", desc = "Rail second moment for vertical bending (CHN60)", min = 1e-7, max = 1.0)]
        pub i_vert: f64 = 3.217e-5,
        /// Second moment of area for lateral bending, m⁴. 5.24e-6 (same table).
        #[fmi(parameter, "rail.Iz", "m4", desc = "Rail second moment for lateral bending (CHN60)", min = 1e-7, max = 1.0)]
        pub i_lat: f64 = 5.24e-6,
        /// Mass per metre, kg/m. 60.64 (same table; GB/T 2585 CHN60).
        #[fmi(parameter, "rail.m", "kg/m", desc = "Rail mass per metre (CHN60)", min = 1.0, max = 1000.0)]
        pub mass: f64 = 60.64,
        /// Torsional stiffness G·K, N·m²/rad. 1.9587e5 (Hindawi Shock Vib. 2019, 2015465, Table 2).
        #[fmi(parameter, "rail.GK", "N.m2/rad", desc = "Rail torsional stiffness GK (Shock Vib. 2019, 2015465, Tab. 2)", min = 1.0, max = 1e9)]
        pub gk: f64 = 1.9587e5,
        /// Torsional mass moment ρ·I₀, kg·m²/m. 7850 kg/m³ × 3.741e-5 m⁴ = 0.2937 (ρ: Shock Vib.
        /// 2021, 5562152, Table 3; I₀: Adv. Civ. Eng. 2021, 8847633, Table 2).
        #[fmi(parameter, "rail.rhoI0", "kg.m2/m", desc = "Rail torsional mass moment per metre, rho*I0", min = 1e-3, max = 100.0)]
        pub rho_i0: f64 = 7850.0 * 3.741e-5,
        /// Modal damping ratio of the bare rail. 0.005 = loss factor 0.01 / 2 (Shock Vib. 2021,
        /// 5562152).
        #[fmi(parameter, "rail.zeta", "1", desc = "Modal damping ratio of the bare rail (loss factor 0.01 / 2)", min = 0.0, max < 1.0)]
        pub zeta: f64 = 0.005,
        /// Height of the torsion centre above the rail foot, m. 0.082 (Zhai's CHN60 model,
        /// docs/references.md).
        #[fmi(parameter, "rail.a", "m", desc = "Height of the rail torsion centre above the rail foot", min > 0.0, max = 1.0)]
        pub a: f64 = 0.082,
        /// Half width of the rail foot (lever of the two pad halves), m. 0.075 (same).
        #[fmi(parameter, "rail.b", "m", desc = "Half width of the rail foot (lever of the pad halves)", min > 0.0, max = 1.0)]
        pub b: f64 = 0.075,
        /// Height of the rail-head contact above the torsion centre, m. 0.09453 (same).
        #[fmi(parameter, "rail.h", "m", desc = "Height of the wheel-rail contact above the torsion centre", min > 0.0, max = 1.0)]
        pub h: f64 = 0.09453,
    }
}

impl Default for RailProps {
    fn default() -> Self {
        RailProps::start_values()
    }
}

fmi2::variables! {
    /// Handles of the fastener parameters `fastener.*` (the fields of [`FastenerProps`]).
    pub struct FastenerVars(t);
    /// Fastener (pad + clip) properties per rail seat. Defaults: Zhai's standard fastener,
    /// K_v = 60 MN/m, K_h = 30 MN/m, C_v = C_h = 50 kN·s/m (Zhai, *Vehicle–Track Coupled
    /// Dynamics*, 2020, Appendix, see docs/references.md); inside the ranges published
    /// for metro ballastless track on viaducts.
    #[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
    pub struct FastenerProps {
        /// Vertical stiffness, N/m.
        #[fmi(parameter, "fastener.kv", "N/m", desc = "Fastener vertical stiffness per rail seat (Zhai 2020)", min > 0.0, max = 1e11)]
        pub kv: f64 = 60e6,
        /// Vertical damping, N·s/m.
        #[fmi(parameter, "fastener.cv", "N.s/m", desc = "Fastener vertical damping per rail seat (Zhai 2020)", min = 0.0, max = 1e9)]
        pub cv: f64 = 50e3,
        /// Lateral stiffness, N/m.
        #[fmi(parameter, "fastener.kh", "N/m", desc = "Fastener lateral stiffness per rail seat (Zhai 2020)", min > 0.0, max = 1e11)]
        pub kh: f64 = 30e6,
        /// Lateral damping, N·s/m.
        #[fmi(parameter, "fastener.ch", "N.s/m", desc = "Fastener lateral damping per rail seat (Zhai 2020)", min = 0.0, max = 1e9)]
        pub ch: f64 = 50e3,
    }
}

impl Default for FastenerProps {
    fn default() -> Self {
        FastenerProps::start_values()
    }
}

/// Whether n has no prime factor above 7.
fn smooth(mut n: usize) -> bool {
    if n == 0 {
        return false;
    }
    for p in [2, 3, 5, 7] {
        while n.is_multiple_of(p) {
            n /= p;
        }
    }
    n == 1
}

/// What fixes the model's size: the fastener grid and the number of modes.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrackConfig {
    /// Fastener spacing s, m.
    pub spacing: f64,
    /// Fasteners on the bridge (the `fastener[i]` ports), at x = (i − ½)s.
    pub n_bridge: usize,
    /// Fasteners on rigid ground before the bridge and again after it.
    pub n_approach: usize,
    /// Lateral offset of each rail's seat from the track centreline, m (L at +d, R at −d).
    /// 0.7175 m = half the 1435 mm gauge, as the paper's Eq. 9 uses it.
    pub rail_offset: f64,
    /// Sine modes per direction (≥ number of fasteners, so that the shortest half-wavelength
    /// L/N_m is at most s).
    pub modes: usize,
    pub rail: RailProps,
    pub fastener: FastenerProps,
}

impl TrackConfig {
    /// The grid of a layout: bridge fasteners of the layout and, on either side, the
    /// approach length in whole fastener spacings (rounded, then lengthened by the fewest
    /// spacings that make the fastener count 7-smooth, i.e. a fast FFT size: a count with a
    /// large prime factor makes every transform about three times slower); `modes` = 0
    /// selects one mode per fastener.
    pub fn from_layout(l: &layout::Layout, modes: usize) -> Self {
        let n_bridge = l.fasteners();
        let mut n_approach = (l.approach_length / l.fastener_spacing).round() as usize;
        while !smooth(n_bridge + 2 * n_approach) {
            n_approach += 1;
        }
        let nf = n_bridge + 2 * n_approach;
        TrackConfig {
            spacing: l.fastener_spacing,
            n_bridge,
            n_approach,
            rail_offset: 0.7175,
            modes: if modes == 0 { nf } else { modes },
            rail: RailProps::default(),
            fastener: FastenerProps::default(),
        }
    }

    /// All fasteners of one rail.
    pub fn n_fasteners(&self) -> usize {
        self.n_bridge + 2 * self.n_approach
    }
    /// x of the rail's first end, m.
    pub fn x_start(&self) -> f64 {
        -(self.n_approach as f64) * self.spacing
    }
    /// Modelled rail length, m.
    pub fn length(&self) -> f64 {
        self.n_fasteners() as f64 * self.spacing
    }
    /// x of fastener j (0-based over the whole rail), m.
    pub fn fastener_x(&self, j: usize) -> f64 {
        self.x_start() + (j as f64 + 0.5) * self.spacing
    }

    /// Rejects configurations the model cannot represent.
    pub fn check(&self) -> Result<(), String> {
        let r = &self.rail;
        let f = &self.fastener;
        let pos = [
            ("rail.E", r.e),
            ("rail.Iy", r.i_vert),
            ("rail.Iz", r.i_lat),
            ("rail.m", r.mass),
            ("rail.GK", r.gk),
            ("rail.rhoI0", r.rho_i0),
            ("fastener spacing", self.spacing),
        ];
        for (n, v) in pos {
            if !(v > 0.0 && v.is_finite()) {
                return Err(format!("{n} must be positive, is {v}"));
            }
        }
        let nonneg = [
            ("rail.zeta", r.zeta),
            ("rail.a", r.a),
            ("rail.b", r.b),
            ("rail.h", r.h),
            ("fastener.kv", f.kv),
            ("fastener.cv", f.cv),
            ("fastener.kh", f.kh),
            ("fastener.ch", f.ch),
            ("rail_offset", self.rail_offset),
        ];
        for (n, v) in nonneg {
            if !(v >= 0.0 && v.is_finite()) {
                return Err(format!("{n} must be non-negative, is {v}"));
            }
        }
        if self.n_fasteners() == 0 {
            return Err("the track has no fastener".into());
        }
        if self.modes < self.n_fasteners() {
            return Err(format!(
                "modes = {} is fewer than the {} fasteners per rail: the shortest modal \
                 half-wavelength {:.3} m would exceed the fastener spacing {} m",
                self.modes,
                self.n_fasteners(),
                self.length() / self.modes as f64,
                self.spacing
            ));
        }
        Ok(())
    }
}

/// Deck motion at the bridge fasteners, track centreline at rail-seat level (`deck[i]` ports):
/// displacements m, m, rad and velocities m/s, m/s, rad/s; one entry per bridge fastener.
#[derive(Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct DeckMotion {
    pub uz: Vec<f64>,
    pub uy: Vec<f64>,
    pub rx: Vec<f64>,
    pub vz: Vec<f64>,
    pub vy: Vec<f64>,
    pub wx: Vec<f64>,
}

fmi2::clone_by_fields!(DeckMotion {
    uz,
    uy,
    rx,
    vz,
    vy,
    wx
});

impl DeckMotion {
    /// A deck at rest for `n` fasteners.
    pub fn zero(n: usize) -> Self {
        let z = vec![0.0; n];
        DeckMotion {
            uz: z.clone(),
            uy: z.clone(),
            rx: z.clone(),
            vz: z.clone(),
            vy: z.clone(),
            wx: z,
        }
    }
}

/// Forces of one wheelset on the two rails (index 0 = L, 1 = R): normal load P (N, positive
/// pressing the rail down), lateral force Q on the rail (N, +y), lateral offset e of the
/// contact point from the rail centreline (m, +y); at x (m).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct WheelLoad {
    pub x: f64,
    pub p: [f64; 2],
    pub q: [f64; 2],
    pub e: [f64; 2],
}

/// Everything that loads the rails at one instant.
#[derive(Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Loads {
    pub deck: DeckMotion,
    pub wheels: Vec<WheelLoad>,
}

fmi2::clone_by_fields!(Loads { deck, wheels });

/// Resultant of both rails' fasteners on the deck at each bridge fastener, at the track
/// centreline and rail-seat level: forces N (z up, y left), moment N·m about +x.
#[derive(Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct DeckForces {
    pub fz: Vec<f64>,
    pub fy: Vec<f64>,
    pub mx: Vec<f64>,
}

fmi2::clone_by_fields!(DeckForces { fz, fy, mx });

/// Motion of one rail head at a wheel (irregularity not included): z, y (m), roll (rad) and
/// their rates.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct HeadMotion {
    pub z: f64,
    pub y: f64,
    pub roll: f64,
    pub vz: f64,
    pub vy: f64,
    pub vroll: f64,
}

/// Largest change of the highest mode's phase at a wheel over one interval of
/// [`Track::advance_exact`], rad: the quadratic through three samples of sin(kθ(τ)) is then
/// within about 1e-5 of it (the error of quadratic interpolation over an interval of phase
/// change Θ is about Θ³/72).
pub const PHASE_PER_INTERVAL: f64 = 0.1;

/// Read-only data of a configuration, shared by every copy of a state.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Basis {
    pub cfg: TrackConfig,
    pub(crate) nf: usize,
    pub(crate) nm: usize,
    /// √(2/(μL)) per direction (z, y, φ).
    pub(crate) norm: [f64; 3],
    /// ω_k² per direction, rad²/s².
    pub(crate) omega2: [Vec<f64>; 3],
    /// 2ζω_k per direction, 1/s.
    pub(crate) damp: [Vec<f64>; 3],
    /// Bin and sign of each mode on the fastener grid.
    pub(crate) bins: Vec<Option<(usize, f64)>>,
    /// Jacobi preconditioner of the static stiffness.
    diag: [Vec<f64>; 3],
    dst: Dst,
    /// Undamped bound on the highest circular frequency, rad/s.
    pub omega_max: f64,
    /// Zhai-method stability limit of the sub-step, s.
    pub dt_critical: f64,
    /// [`Basis::one_mode_per_bin`], found on first use (so also after deserialization).
    #[serde(skip)]
    straight: OnceLock<bool>,
}

/// Spectral radius of one Zhai step (ψ = φ = ½) of ẍ + c ẋ + ω² x = 0 at step dt.
pub fn zhai_spectral_radius(omega: f64, c: f64, dt: f64) -> f64 {
    // One step maps (x_n, v_n, a_{n−1}) linearly to (x_{n+1}, v_{n+1}, a_n), with
    // a_n = −ω² x_n − c v_n; its spectral radius by Gelfand's formula below.
    let (psi, phi) = (0.5, 0.5);
    let w2 = omega * omega;
    let an = [-w2, -c, 0.0];
    let ap = [0.0, 0.0, 1.0];
    let x = [1.0, 0.0, 0.0];
    let v = [0.0, 1.0, 0.0];
    let mut m = [[0.0; 3]; 3];
    for j in 0..3 {
        m[0][j] = x[j] + v[j] * dt + (0.5 + psi) * an[j] * dt * dt - psi * ap[j] * dt * dt;
        m[1][j] = v[j] + (1.0 + phi) * an[j] * dt - phi * ap[j] * dt;
        m[2][j] = an[j];
    }
    // Spectral radius from the norm growth of repeated squaring (Gelfand): ρ = lim ‖Mⁿ‖^{1/n}.
    let mul = |a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]| {
        let mut r = [[0.0; 3]; 3];
        for i in 0..3 {
            for j in 0..3 {
                r[i][j] = (0..3).map(|k| a[i][k] * b[k][j]).sum();
            }
        }
        r
    };
    let norm = |a: &[[f64; 3]; 3]| a.iter().flatten().fold(0.0f64, |s, v| s.max(v.abs()));
    let mut p = m;
    let mut log_scale = 0.0;
    let squarings = 40;
    for _ in 0..squarings {
        p = mul(&p, &p);
        let n = norm(&p);
        if n == 0.0 {
            return 0.0;
        }
        log_scale = 2.0 * log_scale + n.ln();
        for row in p.iter_mut() {
            for v in row.iter_mut() {
                *v /= n;
            }
        }
    }
    // ‖M^(2^s)‖ = exp(log_scale) after the loop's renormalisations; ρ = that^(1/2^s).
    (log_scale / 2f64.powi(squarings)).exp()
}

impl Basis {
    /// Modes, transforms and the stability limit of `cfg` (checked first).
    pub fn new(cfg: TrackConfig) -> Result<Self, String> {
        cfg.check()?;
        let nf = cfg.n_fasteners();
        let nm = cfg.modes;
        let l = cfg.length();
        let r = &cfg.rail;
        let f = &cfg.fastener;
        let mu = [r.mass, r.mass, r.rho_i0];
        let norm = mu.map(|m| (2.0 / (m * l)).sqrt());
        let beta = |k: usize| k as f64 * PI / l;
        let omega2 = [
            (1..=nm)
                .map(|k| r.e * r.i_vert * beta(k).powi(4) / r.mass)
                .collect::<Vec<_>>(),
            (1..=nm)
                .map(|k| r.e * r.i_lat * beta(k).powi(4) / r.mass)
                .collect(),
            (1..=nm)
                .map(|k| r.gk * beta(k).powi(2) / r.rho_i0)
                .collect(),
        ];
        let damp = omega2
            .clone()
            .map(|w| w.iter().map(|w2| 2.0 * r.zeta * w2.sqrt()).collect());
        let bins: Vec<_> = (1..=nm).map(|k| alias(k, nf)).collect();
        // Σ_j sin² over the grid: N/2 for every bin but the last (alternating signs), N there.
        let grid_weight = |b: usize| {
            if b == nf - 1 {
                nf as f64
            } else {
                nf as f64 / 2.0
            }
        };
        let kdir = [f.kv, f.kh, f.kv * r.b * r.b + f.kh * r.a * r.a];
        let diag = [0, 1, 2].map(|d| {
            (0..nm)
                .map(|k| {
                    omega2[d][k]
                        + bins[k].map_or(0.0, |(b, _)| norm[d] * norm[d] * kdir[d] * grid_weight(b))
                })
                .collect::<Vec<_>>()
        });
        // Highest frequency: Ω² + SᵀS ⊗ K with λ_max(SᵀS) = max over bins of (modes in bin) ×
        // grid weight; for y–φ the 2×2 fastener matrix in mass-normalised coordinates.
        let mut count = vec![0usize; nf];
        for (b, _) in bins.iter().flatten() {
            count[*b] += 1;
        }
        let lam_s = (0..nf)
            .map(|b| count[b] as f64 * grid_weight(b))
            .fold(0.0, f64::max);
        let lam_2x2 = |k11: f64, k12: f64, k22: f64| {
            let (t, dd) = (0.5 * (k11 + k22), 0.5 * (k11 - k22));
            t + (dd * dd + k12 * k12).sqrt()
        };
        let (ny, np) = (norm[1], norm[2]);
        let kz = norm[0] * norm[0] * f.kv;
        let kyp = lam_2x2(ny * ny * f.kh, ny * np * f.kh * r.a, np * np * kdir[2]);
        let cz = norm[0] * norm[0] * f.cv;
        let cyp = lam_2x2(
            ny * ny * f.ch,
            ny * np * f.ch * r.a,
            np * np * (f.cv * r.b * r.b + f.ch * r.a * r.a),
        );
        let top = |d: usize| omega2[d][nm - 1];
        // Two groups that the fasteners do not couple: vertical, and lateral with torsion.
        // Each gets its own bound on ω and on the modal damping rate c; the scalar test
        // equation ẍ + c ẋ + ω² x = 0 with both bounds limits the sub-step of the group.
        let w_z = (top(0) + lam_s * kz).sqrt();
        let w_yp = (top(1).max(top(2)) + lam_s * kyp).sqrt();
        let omega_max = w_z.max(w_yp);
        let limit = |w: f64, c: f64| {
            let (mut lo, mut hi) = (0.0, 2.0 / w);
            for _ in 0..60 {
                let mid = 0.5 * (lo + hi);
                if zhai_spectral_radius(w, c, mid) <= 1.0 + 1e-9 {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            lo
        };
        let dt_z = limit(w_z, lam_s * cz + 2.0 * r.zeta * w_z);
        let dt_yp = limit(w_yp, lam_s * cyp + 2.0 * r.zeta * w_yp);
        let lo = dt_z.min(dt_yp);
        Ok(Basis {
            cfg,
            nf,
            nm,
            norm,
            omega2,
            damp,
            bins,
            diag,
            dst: Dst::new(nf),
            omega_max,
            dt_critical: lo,
            straight: OnceLock::new(),
        })
    }

    /// Whether mode k lands on bin k with sign +1 for every k (N_m = N_f): the folds between
    /// modes and bins are then element by element, and the general fold's `0.0 + 1.0·x` and
    /// `norm·1.0` can be written `0.0 + x` and `norm` for the same bits.
    fn one_mode_per_bin(&self) -> bool {
        *self.straight.get_or_init(|| {
            self.nm == self.nf && (self.bins.iter().enumerate()).all(|(k, b)| *b == Some((k, 1.0)))
        })
    }

    /// Fasteners per rail.
    pub fn n_fasteners(&self) -> usize {
        self.nf
    }
    /// Modes per direction.
    pub fn n_modes(&self) -> usize {
        self.nm
    }
    /// Squared natural circular frequencies ω_k² of the bare rail's modes of direction d
    /// (0 vertical, 1 lateral, 2 torsion), rad²/s².
    pub fn omega2(&self, d: usize) -> &[f64] {
        &self.omega2[d]
    }
}

/// Reusable buffers of one force evaluation (not part of the state: a clone starts empty, so
/// copying a state for a rollback does not copy them).
#[derive(Default)]
pub struct Work {
    cq: Vec<f64>,
    cv: Vec<f64>,
    w: Vec<Vec<f64>>,
    wd: Vec<Vec<f64>>,
    f: Vec<Vec<f64>>,
    x: Vec<Vec<f64>>,
    sines: Vec<f64>,
    cosines: Vec<f64>,
    wheel_modes: WheelModes,
    dst: DstScratch,
    /// Modal forces at the three samples of an interval of the exact propagation.
    forcing: [Vec<f64>; 3],
    /// The loads at the start of the last exact step and their modal forces: the start of a
    /// step is the same in every iteration of an iterative master (inputs at the
    /// communication point), so its forces are computed once per step.
    start: Option<(Loads, Vec<f64>)>,
    /// One block's state during the exact propagation.
    block: Vec<f64>,
    /// The loads at the end of an exact step (a buffer).
    end: Loads,
    /// When set, the direct O(N²) sums replace the FFTs (reference and benchmark).
    pub direct: bool,
}

impl Clone for Work {
    fn clone(&self) -> Self {
        Work {
            direct: self.direct,
            ..Work::default()
        }
    }
    /// Keeps this copy's buffers (every use overwrites them).
    fn clone_from(&mut self, source: &Self) {
        self.direct = source.direct;
    }
}

impl Work {
    fn ensure(&mut self, nf: usize, nm: usize) {
        if self.w.len() != 6 || self.w[0].len() != nf || self.sines.len() != nm {
            self.cq = vec![0.0; nf];
            self.cv = vec![0.0; nf];
            self.w = vec![vec![0.0; nf]; 6];
            self.wd = vec![vec![0.0; nf]; 6];
            self.f = vec![vec![0.0; nf]; 6];
            self.x = vec![vec![0.0; nf]; 6];
            self.sines = vec![0.0; nm];
            self.cosines = vec![0.0; nm];
            self.wheel_modes = WheelModes::default();
        }
    }
}

/// Angles advanced together by [`mode_values`].
const LANES: usize = 4;

/// sin(kθ) and cos(kθ) for k = 1..n and each θ of `theta`, into rows of n of `sin` and `cos`:
/// by complex rotation, re-anchored every 32 terms so the rounding error stays at a few ulps
/// whatever n. Each recurrence is a chain of dependent multiplications and additions, bound
/// by their latency: [`LANES`] angles run side by side (and in vector registers), each lane
/// doing exactly the operations of a recurrence of its own, so the values are the same bits.
fn mode_values(theta: &[f64], n: usize, sin: &mut [f64], cos: &mut [f64]) {
    let mut done = 0;
    while theta.len() - done >= LANES {
        lanes::<LANES>(&theta[done..done + LANES], n, sin, cos, done);
        done += LANES;
    }
    for i in done..theta.len() {
        lanes::<1>(&theta[i..i + 1], n, sin, cos, i);
    }
}

/// [`mode_values`] for the L angles `theta`, into rows `first..first + L`.
fn lanes<const L: usize>(theta: &[f64], n: usize, sin: &mut [f64], cos: &mut [f64], first: usize) {
    let t: [f64; L] = std::array::from_fn(|l| theta[l]);
    let (mut s1, mut c1) = ([0.0; L], [0.0; L]);
    for l in 0..L {
        (s1[l], c1[l]) = t[l].sin_cos();
    }
    let (mut s, mut c) = ([0.0; L], [1.0; L]);
    let (sin, cos) = (&mut sin[first * n..], &mut cos[first * n..]);
    for i in 0..n {
        let k = i + 1;
        if k % 32 == 0 {
            for l in 0..L {
                (s[l], c[l]) = (k as f64 * t[l]).sin_cos();
            }
        } else {
            for l in 0..L {
                (s[l], c[l]) = (s[l] * c1[l] + c[l] * s1[l], c[l] * c1[l] - s[l] * s1[l]);
            }
        }
        for l in 0..L {
            sin[l * n + i] = s[l];
            cos[l * n + i] = c[l];
        }
    }
}

/// The mode values at the wheels of the last wheel-force evaluation: the end of a step's
/// wheel positions are where the FMU then reads the rail heads, and the values are a function
/// of θ alone.
#[derive(Default)]
struct WheelModes {
    /// Modes per row.
    n: usize,
    theta: Vec<f64>,
    sin: Vec<f64>,
    cos: Vec<f64>,
}

impl WheelModes {
    /// The rows of `self.theta`.
    fn fill(&mut self, n: usize) {
        let len = self.theta.len() * n;
        self.n = n;
        self.sin.resize(len, 0.0);
        self.cos.resize(len, 0.0);
        mode_values(&self.theta, n, &mut self.sin, &mut self.cos);
    }

    /// Row of θ (the same bits), if the last evaluation had it.
    fn find(&self, theta: f64, n: usize) -> Option<usize> {
        if self.n != n {
            return None;
        }
        self.theta
            .iter()
            .position(|t| t.to_bits() == theta.to_bits())
    }
}

/// The 18 sums of [`Track::heads_at`] (both rails × z, y, φ × displacement, velocity, slope)
/// with the mode values `sines`, `cosines` at the wheel, as `[(rail·3 + direction)][Σ sin·q,
/// Σ sin·v, Σ (k + 1) cos·q]`. One pass over the modes: each sum is still taken in mode order
/// from 0.0, so the results are the same bits as one sum after the other, but 18 chains of
/// additions are in flight instead of 3 (each sum of 250 terms is bound by the latency of its
/// additions).
#[cfg(not(target_arch = "x86_64"))]
fn head_sums(sines: &[f64], cosines: &[f64], q: &[f64], v: &[f64], nm: usize) -> [[f64; 3]; 6] {
    let (q, v) = (&q[..6 * nm], &v[..6 * nm]);
    let mut acc = [[0.0f64; 3]; 6];
    for (k, (s, c)) in sines.iter().zip(cosines).take(nm).enumerate() {
        let ck = c * (k + 1) as f64;
        for (j, a) in acc.iter_mut().enumerate() {
            let (qk, vk) = (q[j * nm + k], v[j * nm + k]);
            a[0] += s * qk;
            a[1] += s * vk;
            a[2] += ck * qk;
        }
    }
    acc
}

/// [`head_sums`] two sums to a vector register (SSE2, always there on x86-64): (Σ sin·q,
/// Σ sin·v) of each row and the slope sums of two rows side by side. Each lane does the
/// scalar operations in the scalar order, so the bits are the same; 18 scalar sums would
/// need more registers than there are and spill.
#[cfg(target_arch = "x86_64")]
fn head_sums(sines: &[f64], cosines: &[f64], q: &[f64], v: &[f64], nm: usize) -> [[f64; 3]; 6] {
    // SAFETY: SSE2 is part of every x86-64 target.
    unsafe { head_sums_sse2(sines, cosines, q, v, nm) }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "sse2")]
fn head_sums_sse2(
    sines: &[f64],
    cosines: &[f64],
    q: &[f64],
    v: &[f64],
    nm: usize,
) -> [[f64; 3]; 6] {
    use std::arch::x86_64::*;
    let (sines, cosines) = (&sines[..nm], &cosines[..nm]);
    let qr: [&[f64]; 6] = std::array::from_fn(|j| &q[j * nm..(j + 1) * nm]);
    let vr: [&[f64]; 6] = std::array::from_fn(|j| &v[j * nm..(j + 1) * nm]);
    let mut qv = [_mm_setzero_pd(); 6];
    let mut sl = [_mm_setzero_pd(); 3];
    for k in 0..nm {
        let s = _mm_set1_pd(sines[k]);
        let ck = _mm_set1_pd(cosines[k] * (k + 1) as f64);
        let qk: [f64; 6] = std::array::from_fn(|j| qr[j][k]);
        for j in 0..6 {
            qv[j] = _mm_add_pd(qv[j], _mm_mul_pd(s, _mm_set_pd(vr[j][k], qk[j])));
        }
        for (i, a) in sl.iter_mut().enumerate() {
            *a = _mm_add_pd(*a, _mm_mul_pd(ck, _mm_set_pd(qk[2 * i + 1], qk[2 * i])));
        }
    }
    let lanes = |x: __m128d| {
        let mut o = [0.0; 2];
        // SAFETY: `o` holds two f64, and the store is the unaligned one.
        unsafe { _mm_storeu_pd(o.as_mut_ptr(), x) };
        o
    };
    std::array::from_fn(|j| {
        let [sq, sv] = lanes(qv[j]);
        [sq, sv, lanes(sl[j / 2])[j % 2]]
    })
}

/// Rail motion at every fastener from the modal state: displacements into `ws.w`, velocities
/// into `ws.wd`, per (rail, direction).
fn synthesize(b: &Basis, ws: &mut Work, q: &[f64], v: &[f64]) {
    let nm = b.nm;
    let straight = b.one_mode_per_bin();
    for r in 0..2 {
        for d in 0..3 {
            let i = r * 3 + d;
            if straight {
                let norm = b.norm[d];
                let (qi, vi) = (&q[i * nm..][..nm], &v[i * nm..][..nm]);
                for (c, x) in ws.cq.iter_mut().zip(qi) {
                    *c = (0.0 + x) * norm;
                }
                for (c, x) in ws.cv.iter_mut().zip(vi) {
                    *c = (0.0 + x) * norm;
                }
            } else {
                ws.cq.fill(0.0);
                ws.cv.fill(0.0);
                for k in 0..nm {
                    if let Some((bin, sg)) = b.bins[k] {
                        ws.cq[bin] += sg * q[i * nm + k];
                        ws.cv[bin] += sg * v[i * nm + k];
                    }
                }
                for c in ws.cq.iter_mut().chain(ws.cv.iter_mut()) {
                    *c *= b.norm[d];
                }
            }
            if ws.direct {
                b.dst.synth_direct(&ws.cq, &mut ws.w[i]);
                b.dst.synth_direct(&ws.cv, &mut ws.wd[i]);
            } else {
                b.dst
                    .synth_pair(&ws.cq, &ws.cv, &mut ws.w[i], &mut ws.wd[i], &mut ws.dst);
            }
        }
    }
}

/// The fastener forces on the rails for the rail motion in `ws.w`, `ws.wd` and the deck under
/// them, into `ws.f` per (rail, direction); their resultant on the deck into `deck` when given.
fn fastener_forces(b: &Basis, ws: &mut Work, loads: &Loads, mut deck: Option<&mut DeckForces>) {
    let cfg = &b.cfg;
    let fp = &cfg.fastener;
    let (ar, br) = (cfg.rail.a, cfg.rail.b);
    let kt = fp.kv * br * br;
    let ct = fp.cv * br * br;
    if let Some(dk) = deck.as_deref_mut() {
        dk.fz.clear();
        dk.fz.resize(cfg.n_bridge, 0.0);
        dk.fy.clear();
        dk.fy.resize(cfg.n_bridge, 0.0);
        dk.mx.clear();
        dk.mx.resize(cfg.n_bridge, 0.0);
    }
    let (na, nb, nf) = (cfg.n_approach, cfg.n_bridge, b.nf);
    let dm = &loads.deck;
    let full = [&dm.uz, &dm.uy, &dm.rx, &dm.vz, &dm.vy, &dm.wx]
        .iter()
        .fold(nb, |m, v| m.min(v.len()));
    let [f0, f1, f2, f3, f4, f5] = &mut ws.f[..] else {
        unreachable!("six (rail, direction) rows")
    };
    let mut rows = [[f0, f1, f2], [f3, f4, f5]];
    let k = Pads {
        kv: fp.kv,
        cv: fp.cv,
        kh: fp.kh,
        ch: fp.ch,
        kt,
        ct,
        ar,
    };
    // Rail by rail: each deck resultant still takes rail L's share first, then rail R's.
    for (r, f) in rows.iter_mut().enumerate() {
        let yr = if r == 0 {
            cfg.rail_offset
        } else {
            -cfg.rail_offset
        };
        let w: [&[f64]; 3] = std::array::from_fn(|d| &ws.w[r * 3 + d][..nf]);
        let wd: [&[f64]; 3] = std::array::from_fn(|d| &ws.wd[r * 3 + d][..nf]);
        let [fz, fy, fm] = f.each_mut().map(|v| &mut v[..nf]);
        let rail = |j: usize| [w[0][j], w[1][j], w[2][j], wd[0][j], wd[1][j], wd[2][j]];
        for j in (0..na).chain(na + nb..nf) {
            let (z, y, m) = k.forces(rail(j), [0.0; 6], yr);
            fz[j] = z;
            fy[j] = y;
            fm[j] = m + ar * y;
        }
        for ib in 0..nb {
            let j = na + ib;
            let seat = if ib < full {
                [
                    dm.uz[ib], dm.uy[ib], dm.rx[ib], dm.vz[ib], dm.vy[ib], dm.wx[ib],
                ]
            } else {
                let at = |v: &Vec<f64>| v.get(ib).copied().unwrap_or(0.0);
                [&dm.uz, &dm.uy, &dm.rx, &dm.vz, &dm.vy, &dm.wx].map(at)
            };
            let (z, y, m_pads) = k.forces(rail(j), seat, yr);
            fz[j] = z;
            fy[j] = y;
            fm[j] = m_pads + ar * y;
            if let Some(dk) = deck.as_deref_mut() {
                dk.fz[ib] -= z;
                dk.fy[ib] -= y;
                dk.mx[ib] += -yr * z - m_pads;
            }
        }
    }
}

/// The fastener constants of [`fastener_forces`].
struct Pads {
    kv: f64,
    cv: f64,
    kh: f64,
    ch: f64,
    kt: f64,
    ct: f64,
    ar: f64,
}

impl Pads {
    /// (F_z, F_y, M_pads) on a rail at (z, y, φ, ż, ẏ, φ̇) over a seat at
    /// (u_z, u_y, r_x, v_z, v_y, ω_x), the rail's seat at Y = `yr`.
    #[inline(always)]
    fn forces(&self, rail: [f64; 6], seat: [f64; 6], yr: f64) -> (f64, f64, f64) {
        let [z, y, p, zd, yd, pd] = rail;
        let [uz, uy, rx, vz, vy, wx] = seat;
        let fz = -self.kv * (z - uz - yr * rx) - self.cv * (zd - vz - yr * wx);
        let fy = -self.kh * (y + self.ar * p - uy) - self.ch * (yd + self.ar * pd - vy);
        let m_pads = -self.kt * (p - rx) - self.ct * (pd - wx);
        (fz, fy, m_pads)
    }
}

/// Adds the wheels' generalised forces to `out`: (Q, −P) at the contact point and the moment
/// −(P e + Q h) about the torsion centre, on every mode.
fn add_wheel_forces(b: &Basis, ws: &mut Work, loads: &Loads, out: &mut [f64]) {
    let cfg = &b.cfg;
    let nm = b.nm;
    let (x0, l) = (cfg.x_start(), cfg.length());
    let on_rail = |w: &WheelLoad| {
        let u = (w.x - x0) / l;
        (u > 0.0 && u < 1.0).then_some(PI * u)
    };
    let wm = &mut ws.wheel_modes;
    wm.theta.clear();
    wm.theta.extend(loads.wheels.iter().filter_map(on_rail));
    wm.fill(nm);
    for (row, w) in loads
        .wheels
        .iter()
        .filter(|w| on_rail(w).is_some())
        .enumerate()
    {
        let sines = &wm.sin[row * nm..][..nm];
        for r in 0..2 {
            let load = [-w.p[r], w.q[r], -(w.p[r] * w.e[r] + w.q[r] * cfg.rail.h)];
            for d in 0..3 {
                let g = load[d] * b.norm[d];
                if g == 0.0 {
                    continue;
                }
                let o = &mut out[(r * 3 + d) * nm..][..nm];
                for (ok, s) in o.iter_mut().zip(sines) {
                    *ok += g * s;
                }
            }
        }
    }
}

/// The modal forces of everything outside the rails' own stiffness and damping: the deck's
/// motion under the fasteners (through the pads) and the wheels. Uses
/// DST-II·DST-III = diag(bin weights): the pads' reaction to the rails' own motion is part of
/// the blocks of [`Propagator`].
fn external_forces(b: &Basis, ws: &mut Work, loads: &Loads, out: &mut [f64]) {
    let cfg = &b.cfg;
    let (nf, nm) = (b.nf, b.nm);
    let fp = &cfg.fastener;
    let (ar, br) = (cfg.rail.a, cfg.rail.b);
    // Seat terms on the full grid (rigid ground under the approaches): A = k_v u_z + c_v v_z,
    // B = k_v r_x + c_v ω_x, C = k_h u_y + c_h v_y; rail L's vertical seat force is A + d·B,
    // rail R's A − d·B, the lateral one C, the pads' moment b_r²·B + a_r·C.
    // f[3] stays zero: the partner of C in the second paired transform.
    let dm = &loads.deck;
    let (na, nb) = (cfg.n_approach, cfg.n_bridge);
    // The bridge fasteners' seats that have all six inputs, element by element; a shorter
    // deck input leaves the rest at rest.
    let full = [&dm.uz, &dm.vz, &dm.rx, &dm.wx, &dm.uy, &dm.vy]
        .iter()
        .fold(nb, |m, v| m.min(v.len()));
    for v in ws.f[..3].iter_mut() {
        v[..na].fill(0.0);
        v[na + full..].fill(0.0);
    }
    ws.f[3].fill(0.0);
    let seat = |f: &mut Vec<f64>, k: f64, c: f64, u: &[f64], v: &[f64]| {
        let f = &mut f[na..na + full];
        for ((f, u), v) in f.iter_mut().zip(&u[..full]).zip(&v[..full]) {
            *f = k * u + c * v;
        }
    };
    seat(&mut ws.f[0], fp.kv, fp.cv, &dm.uz, &dm.vz);
    seat(&mut ws.f[1], fp.kv, fp.cv, &dm.rx, &dm.wx);
    seat(&mut ws.f[2], fp.kh, fp.ch, &dm.uy, &dm.vy);
    for ib in full..nb {
        let j = na + ib;
        let at = |v: &Vec<f64>| v.get(ib).copied().unwrap_or(0.0);
        ws.f[0][j] = fp.kv * at(&dm.uz) + fp.cv * at(&dm.vz);
        ws.f[1][j] = fp.kv * at(&dm.rx) + fp.cv * at(&dm.wx);
        ws.f[2][j] = fp.kh * at(&dm.uy) + fp.ch * at(&dm.vy);
    }
    {
        let (f, x) = (&ws.f, &mut ws.x);
        let (x0, rest) = x.split_at_mut(1);
        let (x1, rest) = rest.split_at_mut(1);
        if ws.direct {
            b.dst.analyse_direct(&f[0], &mut x0[0]);
            b.dst.analyse_direct(&f[1], &mut x1[0]);
            b.dst.analyse_direct(&f[2], &mut rest[0]);
        } else {
            b.dst
                .analyse_pair(&f[0], &f[1], &mut x0[0], &mut x1[0], &mut ws.dst);
            let (x2, x3) = rest.split_at_mut(1);
            b.dst
                .analyse_pair(&f[2], &f[3][..nf], &mut x2[0], &mut x3[0], &mut ws.dst);
        }
    }
    let d = cfg.rail_offset;
    let straight = b.one_mode_per_bin();
    for r in 0..2 {
        let y = if r == 0 { d } else { -d };
        if straight {
            let (xa, xb, xc) = (&ws.x[0][..nm], &ws.x[1][..nm], &ws.x[2][..nm]);
            let (oz, rest) = out[r * 3 * nm..][..3 * nm].split_at_mut(nm);
            let (oy, op) = rest.split_at_mut(nm);
            let (nz, ny, np) = (b.norm[0], b.norm[1], b.norm[2]);
            let bb = br * br;
            for k in 0..nm {
                oz[k] = nz * (xa[k] + y * xb[k]);
                oy[k] = ny * xc[k];
                op[k] = np * (bb * xb[k] + ar * xc[k]);
            }
            continue;
        }
        for k in 0..nm {
            let (fz, fy, fp) = match b.bins[k] {
                Some((bin, sg)) => {
                    let (xa, xb, xc) = (ws.x[0][bin], ws.x[1][bin], ws.x[2][bin]);
                    (
                        b.norm[0] * sg * (xa + y * xb),
                        b.norm[1] * sg * xc,
                        b.norm[2] * sg * (br * br * xb + ar * xc),
                    )
                }
                None => (0.0, 0.0, 0.0),
            };
            out[(r * 3) * nm + k] = fz;
            out[(r * 3 + 1) * nm + k] = fy;
            out[(r * 3 + 2) * nm + k] = fp;
        }
    }
    add_wheel_forces(b, ws, loads, out);
}

/// The state of both rails: modal displacements, velocities and accelerations, laid out as
/// `[(rail·3 + direction)·N_m + k]` (rail 0 = L, 1 = R; direction 0 = z, 1 = y, 2 = φ).
#[derive(Serialize, Deserialize)]
pub struct Track {
    pub basis: Arc<Basis>,
    pub q: Vec<f64>,
    pub v: Vec<f64>,
    a: Vec<f64>,
    a_prev: Vec<f64>,
    /// Sub-step of the previous step (Zhai's two-step formula restarts when it changes).
    last_dt: f64,
    #[serde(skip)]
    work: Work,
    /// The exact propagator of the last interval length used.
    #[serde(skip)]
    propagator: Option<Arc<Propagator>>,
    /// Damping ratio [`Track::advance_exact`] adds to the modes above the Nyquist frequency
    /// π/h of its macro step h (0, the default here: the plain exact propagation).
    #[serde(default)]
    pub unresolved_zeta: f64,
}

fmi2::clone_by_fields!(Track {
    basis,
    q,
    v,
    a,
    a_prev,
    last_dt,
    work,
    propagator,
    unresolved_zeta
});

impl Track {
    /// Rails at rest, undeformed.
    pub fn new(basis: Arc<Basis>) -> Self {
        let n = 6 * basis.nm;
        Track {
            basis,
            q: vec![0.0; n],
            v: vec![0.0; n],
            a: vec![0.0; n],
            a_prev: vec![0.0; n],
            last_dt: 0.0,
            work: Work::default(),
            propagator: None,
            unresolved_zeta: 0.0,
        }
    }

    /// Uses the direct O(N²) sums instead of the FFTs from now on (`true`), or the FFTs.
    pub fn set_direct(&mut self, direct: bool) {
        self.work.direct = direct;
        self.work.start = None;
    }

    fn idx(r: usize, d: usize) -> usize {
        r * 3 + d
    }

    /// Generalised modal forces on both rails (fasteners + wheels) for modal state (q, v)
    /// under `loads`, into `out` (same layout as the state); the fasteners' resultants on the
    /// deck into `deck` when given.
    pub fn modal_forces(
        &mut self,
        q: &[f64],
        v: &[f64],
        loads: &Loads,
        out: &mut [f64],
        deck: Option<&mut DeckForces>,
    ) {
        let b = &*self.basis;
        let (nf, nm) = (b.nf, b.nm);
        let ws = &mut self.work;
        ws.ensure(nf, nm);
        // 1. Rail motion at the fasteners.
        synthesize(b, ws, q, v);
        // 2. Fastener forces on the rails, and their resultant on the deck.
        fastener_forces(b, ws, loads, deck);
        // 3. Projection onto the modes.
        for d in 0..3 {
            let (i0, i1) = (Self::idx(0, d), Self::idx(1, d));
            if ws.direct {
                b.dst.analyse_direct(&ws.f[i0], &mut ws.x[i0]);
                b.dst.analyse_direct(&ws.f[i1], &mut ws.x[i1]);
            } else {
                let (lo, hi) = ws.x.split_at_mut(i1);
                b.dst
                    .analyse_pair(&ws.f[i0], &ws.f[i1], &mut lo[i0], &mut hi[0], &mut ws.dst);
            }
        }
        for r in 0..2 {
            for d in 0..3 {
                let i = Self::idx(r, d);
                for k in 0..nm {
                    out[i * nm + k] =
                        b.bins[k].map_or(0.0, |(bin, sg)| b.norm[d] * sg * ws.x[i][bin]);
                }
            }
        }
        // 4. Wheels: (Q, −P) at the contact point, moment −(P e + Q h).
        add_wheel_forces(b, ws, loads, out);
    }

    /// Modal accelerations for (q, v) under `loads`.
    fn accelerations(
        &mut self,
        q: &[f64],
        v: &[f64],
        loads: &Loads,
        out: &mut [f64],
        deck: Option<&mut DeckForces>,
    ) {
        self.modal_forces(q, v, loads, out, deck);
        let b = self.basis.clone();
        let nm = b.nm;
        for r in 0..2 {
            for d in 0..3 {
                let i = Self::idx(r, d) * nm;
                for k in 0..nm {
                    out[i + k] -= b.omega2[d][k] * q[i + k] + b.damp[d][k] * v[i + k];
                }
            }
        }
    }

    /// The static stiffness (bare rail + fasteners to a fixed deck) applied to p.
    fn apply_stiffness(&mut self, p: &[f64], out: &mut [f64]) {
        let zero = vec![0.0; p.len()];
        let n = self.basis.cfg.n_bridge;
        let loads = Loads {
            deck: DeckMotion::zero(n),
            wheels: vec![],
        };
        self.modal_forces(p, &zero, &loads, out, None);
        let b = self.basis.clone();
        let nm = b.nm;
        for i in 0..6 {
            for k in 0..nm {
                out[i * nm + k] = b.omega2[i % 3][k] * p[i * nm + k] - out[i * nm + k];
            }
        }
    }

    /// Static equilibrium under `loads` (velocities ignored): solves (Ω² + K_f) q = F by
    /// preconditioned conjugate gradients to a relative residual of 1e-13, sets the state to
    /// it at rest, and returns the iterations used.
    pub fn solve_static(&mut self, loads: &Loads) -> Result<usize, String> {
        let n = self.q.len();
        let nm = self.basis.nm;
        let zero = vec![0.0; n];
        let mut rhs = vec![0.0; n];
        let mut still = loads.clone();
        for v in [&mut still.deck.vz, &mut still.deck.vy, &mut still.deck.wx] {
            v.iter_mut().for_each(|x| *x = 0.0);
        }
        self.modal_forces(&zero, &zero, &still, &mut rhs, None);
        let dinv: Vec<f64> = (0..n)
            .map(|i| 1.0 / self.basis.diag[(i / nm) % 3][i % nm])
            .collect();
        let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
        let bnorm = dot(&rhs, &rhs).sqrt();
        let mut x = vec![0.0; n];
        let mut r = rhs.clone();
        let mut z: Vec<f64> = r.iter().zip(&dinv).map(|(a, b)| a * b).collect();
        let mut p = z.clone();
        let mut ap = vec![0.0; n];
        let mut rz = dot(&r, &z);
        let mut it = 0;
        if bnorm > 0.0 {
            loop {
                if dot(&r, &r).sqrt() <= 1e-13 * bnorm {
                    break;
                }
                if it >= 20 * n.max(100) {
                    return Err(format!("static solve did not converge in {it} iterations"));
                }
                it += 1;
                self.apply_stiffness(&p, &mut ap);
                let alpha = rz / dot(&p, &ap);
                for i in 0..n {
                    x[i] += alpha * p[i];
                    r[i] -= alpha * ap[i];
                }
                for i in 0..n {
                    z[i] = r[i] * dinv[i];
                }
                let rz_new = dot(&r, &z);
                let beta = rz_new / rz;
                rz = rz_new;
                for i in 0..n {
                    p[i] = z[i] + beta * p[i];
                }
            }
        }
        self.q = x;
        self.v.fill(0.0);
        self.a.fill(0.0);
        self.a_prev.fill(0.0);
        self.last_dt = 0.0;
        Ok(it)
    }

    /// Total mechanical energy of the rails on fixed fasteners, J: ½ vᵀv + ½ qᵀ(Ω² + K_f)q in
    /// mass-normalised coordinates.
    pub fn energy(&mut self) -> f64 {
        let mut kq = vec![0.0; self.q.len()];
        let q = self.q.clone();
        self.apply_stiffness(&q, &mut kq);
        0.5 * self.v.iter().map(|v| v * v).sum::<f64>()
            + 0.5 * q.iter().zip(&kq).map(|(a, b)| a * b).sum::<f64>()
    }

    /// Advances the rails by `h` seconds with Zhai's explicit method (ψ = φ = ½; the first
    /// step after a start or a change of sub-step uses ψ = φ = 0) in equal sub-steps no longer
    /// than `max_substep` (or 0.9 × the stability limit when `None`). `loads_at(τ, loads)`
    /// writes the loads at time τ ∈ [0, h] after the start of the step. Returns the sub-steps
    /// used and leaves the fastener resultants on the deck at τ = h in `deck`.
    ///
    /// A `max_substep` above the stability limit of the modes kept is an error (nothing is
    /// integrated).
    pub fn advance(
        &mut self,
        h: f64,
        max_substep: Option<f64>,
        loads_at: &mut dyn FnMut(f64, &mut Loads),
        loads: &mut Loads,
        deck: &mut DeckForces,
    ) -> Result<usize, String> {
        let crit = self.basis.dt_critical;
        let dt_max = match max_substep {
            Some(dt) if dt > crit => {
                return Err(format!(
                    "sub-step {dt:.3e} s exceeds the stability limit {crit:.3e} s of the {} modes \
                     per direction (highest circular frequency {:.4e} rad/s); use a smaller \
                     sub-step or 0 for automatic sub-stepping",
                    self.basis.nm, self.basis.omega_max
                ));
            }
            Some(dt) if dt > 0.0 => dt,
            _ => 0.9 * crit,
        };
        if !(h > 0.0 && h.is_finite()) {
            return Err(format!("step size {h} must be positive"));
        }
        let n = ((h / dt_max) * (1.0 - 1e-12)).ceil().max(1.0) as usize;
        self.advance_unchecked(h, n, loads_at, loads, deck);
        Ok(n)
    }

    /// [`Track::advance`] with exactly `n` sub-steps and no stability check (tests use it to
    /// show that the limit is real).
    pub fn advance_unchecked(
        &mut self,
        h: f64,
        n: usize,
        loads_at: &mut dyn FnMut(f64, &mut Loads),
        loads: &mut Loads,
        deck: &mut DeckForces,
    ) {
        let dt = h / n as f64;
        let mut q = std::mem::take(&mut self.q);
        let mut v = std::mem::take(&mut self.v);
        let mut a = std::mem::take(&mut self.a);
        let mut ap = std::mem::take(&mut self.a_prev);
        loads_at(0.0, loads);
        // Inputs may have changed at the communication point: re-evaluate a_n with them.
        self.accelerations(&q, &v, loads, &mut a, None);
        let restart = (dt - self.last_dt).abs() > 1e-12 * dt;
        for s in 0..n {
            let (psi, phi) = if restart && s == 0 {
                (0.0, 0.0)
            } else {
                (0.5, 0.5)
            };
            for i in 0..q.len() {
                q[i] += v[i] * dt + ((0.5 + psi) * a[i] - psi * ap[i]) * dt * dt;
                v[i] += ((1.0 + phi) * a[i] - phi * ap[i]) * dt;
            }
            std::mem::swap(&mut a, &mut ap);
            loads_at((s + 1) as f64 * dt, loads);
            let last = s + 1 == n;
            self.accelerations(&q, &v, loads, &mut a, if last { Some(deck) } else { None });
        }
        self.q = q;
        self.v = v;
        self.a = a;
        self.a_prev = ap;
        self.last_dt = dt;
    }

    /// Advances the rails by `h` seconds exactly for inputs quadratic in time over each of
    /// `n` equal intervals ([`Propagator`]): `loads_at(τ, loads)` is sampled at the start,
    /// middle and end of each. `n` is the fewest intervals over which no wheel turns the phase
    /// of the highest mode, kπ(x − x₀)/L, by more than [`PHASE_PER_INTERVAL`] (one interval for
    /// the paper's layout at 80 km/h and h = 1 ms). Returns `n` and leaves the fastener
    /// resultants on the deck at τ = h in `deck`.
    pub fn advance_exact(
        &mut self,
        h: f64,
        loads_at: &mut dyn FnMut(f64, &mut Loads),
        loads: &mut Loads,
        deck: &mut DeckForces,
    ) -> Result<usize, String> {
        if !(h > 0.0 && h.is_finite()) {
            return Err(format!("step size {h} must be positive"));
        }
        let b = self.basis.clone();
        let (nf, nm) = (b.nf, b.nm);
        let l = b.cfg.length();
        loads_at(h, loads);
        let mut end = std::mem::take(&mut self.work.end);
        end.clone_from(loads);
        loads_at(0.0, loads);
        let travel = loads
            .wheels
            .iter()
            .zip(&end.wheels)
            .fold(0.0f64, |m, (a, b)| m.max((a.x - b.x).abs()));
        let phase = PI * nm as f64 * travel / l;
        let n = ((phase / PHASE_PER_INTERVAL) * (1.0 - 1e-12))
            .ceil()
            .max(1.0) as usize;
        let dt = h / n as f64;
        // The cutoff is the macro step's, not the interval's: what the coupling resolves is set
        // by its communication points.
        let unresolved = Unresolved {
            zeta: self.unresolved_zeta,
            omega: PI / h,
        };
        let prop = match &self.propagator {
            Some(p) if p.dt == dt && p.unresolved == unresolved => p.clone(),
            _ => {
                let p = Arc::new(Propagator::new(&b, dt, unresolved));
                self.propagator = Some(p.clone());
                p
            }
        };
        let ws = &mut self.work;
        ws.ensure(nf, nm);
        // Every entry is written before it is read (external_forces sets all of `out`).
        for f in ws.forcing.iter_mut() {
            f.resize(6 * nm, 0.0);
        }
        let mut forcing = std::mem::take(&mut ws.forcing);
        let mut block = std::mem::take(&mut ws.block);
        match &ws.start {
            Some((l0, f0)) if l0 == loads => forcing[0].copy_from_slice(f0),
            _ => {
                external_forces(&b, ws, loads, &mut forcing[0]);
                match &mut ws.start {
                    Some((l0, f0)) => {
                        l0.clone_from(loads);
                        f0.clone_from(&forcing[0]);
                    }
                    start => *start = Some((loads.clone(), forcing[0].clone())),
                }
            }
        }
        for s in 0..n {
            let t0 = s as f64 * dt;
            loads_at(t0 + 0.5 * dt, loads);
            external_forces(&b, ws, loads, &mut forcing[1]);
            // Over several intervals the last end is sampled again at t0 + dt, as before.
            if n == 1 {
                std::mem::swap(loads, &mut end);
            } else {
                loads_at(t0 + dt, loads);
            }
            external_forces(&b, ws, loads, &mut forcing[2]);
            prop.apply(
                nm,
                &mut self.q,
                &mut self.v,
                [&forcing[0], &forcing[1], &forcing[2]],
                &mut block,
            );
            forcing.swap(0, 2);
        }
        // loads now hold τ = h.
        synthesize(&b, ws, &self.q, &self.v);
        fastener_forces(&b, ws, loads, Some(deck));
        ws.forcing = forcing;
        ws.block = block;
        ws.end = end;
        // Zhai's two-step formula restarts if it is used next.
        self.last_dt = 0.0;
        Ok(n)
    }

    /// Fastener resultants on the deck for the current state under `loads`.
    pub fn deck_forces(&mut self, loads: &Loads, deck: &mut DeckForces) {
        let (q, v) = (self.q.clone(), self.v.clone());
        let mut out = vec![0.0; q.len()];
        self.modal_forces(&q, &v, loads, &mut out, Some(deck));
    }

    /// Rail motion (from the modes) at x for rail r (0 = L, 1 = R) at the torsion centre:
    /// (z, y, φ) in m, m, rad and their material rates ∂/∂t.
    pub fn rail_at(&mut self, x: f64, r: usize) -> ([f64; 3], [f64; 3]) {
        let (d, v, _) = self.rail_with_slope(x, r);
        (d, v)
    }

    /// [`Track::rail_at`] plus the slopes ∂/∂x of (z, y, φ) (1, 1, rad/m).
    pub fn rail_with_slope(&mut self, x: f64, r: usize) -> ([f64; 3], [f64; 3], [f64; 3]) {
        let b = &*self.basis;
        let (x0, l) = (b.cfg.x_start(), b.cfg.length());
        let u = (x - x0) / l;
        if !(u > 0.0 && u < 1.0) {
            return ([0.0; 3], [0.0; 3], [0.0; 3]);
        }
        let nm = b.nm;
        self.work.ensure(b.nf, nm);
        let ws = &mut self.work;
        mode_values(&[PI * u], nm, &mut ws.sines, &mut ws.cosines);
        let mut disp = [0.0; 3];
        let mut vel = [0.0; 3];
        let mut slope = [0.0; 3];
        let dk = PI / l;
        for d in 0..3 {
            let i = Self::idx(r, d) * nm;
            let (mut s0, mut s1, mut s2) = (0.0, 0.0, 0.0);
            for (k, (s, c)) in self.work.sines.iter().zip(&self.work.cosines).enumerate() {
                s0 += s * self.q[i + k];
                s1 += s * self.v[i + k];
                s2 += c * (k + 1) as f64 * self.q[i + k];
            }
            disp[d] = b.norm[d] * s0;
            vel[d] = b.norm[d] * s1;
            slope[d] = b.norm[d] * dk * s2;
        }
        (disp, vel, slope)
    }

    /// Rail-head motion at the contact point of a wheel at x moving at `speed` (m/s) with
    /// lateral offset e on rail r: z = z_r + e φ, y = y_r − h_r φ, roll = φ, and their rates
    /// along the wheel's path, d/dt = ∂/∂t + speed·∂/∂x (e held constant), so that each rate
    /// is the time derivative of its position as the wheel sees it — the same rule as for the
    /// irregularity.
    pub fn head_at(&mut self, x: f64, r: usize, e: f64, speed: f64) -> HeadMotion {
        let h = self.basis.cfg.rail.h;
        let (d, v, s) = self.rail_with_slope(x, r);
        let rate = |i: usize| v[i] + speed * s[i];
        HeadMotion {
            z: d[0] + e * d[2],
            y: d[1] - h * d[2],
            roll: d[2],
            vz: rate(0) + e * rate(2),
            vy: rate(1) - h * rate(2),
            vroll: rate(2),
        }
    }

    /// [`Track::head_at`] for both rails under one wheel at x (offsets `e` on L and R): the
    /// mode values at x are computed once for both.
    pub fn heads_at(&mut self, x: f64, e: [f64; 2], speed: f64) -> [HeadMotion; 2] {
        let b = &*self.basis;
        let (x0, l) = (b.cfg.x_start(), b.cfg.length());
        let u = (x - x0) / l;
        let hr = b.cfg.rail.h;
        let mut out = [HeadMotion::default(); 2];
        if !(u > 0.0 && u < 1.0) {
            return out;
        }
        let nm = b.nm;
        self.work.ensure(b.nf, nm);
        let ws = &mut self.work;
        let theta = PI * u;
        let (sines, cosines) = match ws.wheel_modes.find(theta, nm) {
            Some(row) => (
                &ws.wheel_modes.sin[row * nm..][..nm],
                &ws.wheel_modes.cos[row * nm..][..nm],
            ),
            None => {
                mode_values(&[theta], nm, &mut ws.sines, &mut ws.cosines);
                (&ws.sines[..], &ws.cosines[..])
            }
        };
        let dk = PI / l;
        let acc = head_sums(sines, cosines, &self.q, &self.v, nm);
        for (r, o) in out.iter_mut().enumerate() {
            let (mut disp, mut vel, mut slope) = ([0.0; 3], [0.0; 3], [0.0; 3]);
            for d in 0..3 {
                let [s0, s1, s2] = acc[Self::idx(r, d)];
                disp[d] = b.norm[d] * s0;
                vel[d] = b.norm[d] * s1;
                slope[d] = b.norm[d] * dk * s2;
            }
            let rate = |i: usize| vel[i] + speed * slope[i];
            *o = HeadMotion {
                z: disp[0] + e[r] * disp[2],
                y: disp[1] - hr * disp[2],
                roll: disp[2],
                vz: rate(0) + e[r] * rate(2),
                vy: rate(1) - hr * rate(2),
                vroll: rate(2),
            };
        }
        out
    }

    /// Rail displacement of direction d (0 z, 1 y, 2 φ) at every fastener of rail r, from the
    /// current state (the same synthesis as the force evaluation).
    pub fn at_fasteners(&mut self, r: usize, d: usize) -> Vec<f64> {
        let (q, v) = (self.q.clone(), self.v.clone());
        let mut out = vec![0.0; q.len()];
        let n = self.basis.cfg.n_bridge;
        self.modal_forces(
            &q,
            &v,
            &Loads {
                deck: DeckMotion::zero(n),
                wheels: vec![],
            },
            &mut out,
            None,
        );
        self.work.w[Self::idx(r, d)].clone()
    }
}
