//! Wheel–rail contact geometry of a wheelset on a track, tabulated against the wheelset's
//! lateral shift y relative to the track (docs/vehicle.md).
//!
//! For each y, the rigid-contact problem in the wheelset's vertical cross-section is solved by
//! a minimum-vertical-distance search: the wheelset roll φ₀ and centre height z₀ are found
//! such that both wheels touch their rails. The table then holds, for each wheel, the
//! contact point's lateral position on the wheelset, rolling radius, contact angle, offset
//! from the rail centreline and the lateral curvatures of both surfaces, from which the Hertz
//! ellipse and Kalker's coefficients per unit load are precomputed. Flange contact arises from
//! the same search (one contact point per wheel: where the tread and flange compete, the one
//! with the smaller gap wins, so the rigid contact point jumps). Because the real contact is
//! an elastic patch several millimetres wide, every tabulated quantity is then smoothed in y
//! over a short window ([`PATCH_WINDOW`]) and interpolated C¹, so that the contact forces are
//! a C¹ function of the shift (the coupled and the explicit integration need that).
//!
//! Yaw is tabulated in slices of |ψ| (the trace-line method): a yawed wheel touches a rail
//! that is straight along x not under its axle but where its surface normal is perpendicular
//! to the rail, ahead of or behind the axle by x_c = −(s + r r′) sin ψ (s the axial position
//! of the wheel cross-section, r′ = dr/ds its slope). The rail then sees the cross-section
//! (s cos ψ − r r′ tan ψ sin ψ, −r cos θ) with sin θ = −r′ tan ψ: the vertical-plane problem
//! is solved with that traced profile. Its changes of the geometry are even in ψ and of
//! second order (≈ 0.1 mm at 10 mrad on the flange, comparable with the Hertz compression
//! there), the lead x_c is odd and first order: on the flange (r′ ≈ −tan 60°) it turns the
//! yaw's lateral creepage from ψ cos δ into the classical ψ / cos δ.
//!
//! Frames: track axes (docs/ports.md), y to the left. Wheel L and rail L are at +y. Contact
//! angle δ of wheel L is positive where the contact normal (rail → wheel) leans towards −y
//! (the track centre), of wheel R where it leans towards +y: both positive on a normal tread
//! and large in flange contact.

use crate::hertz::{hertz_ellipse, kalker_c};
use crate::profiles::{RailProfile, WheelProfile};
use serde::{Deserialize, Serialize};

/// Definition of a wheel/rail pair on a track.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct PairSpec {
    /// Wheel profile (both wheels, mirrored).
    pub wheel: WheelProfile,
    /// Rail head profile (both rails, mirrored).
    pub rail: RailProfile,
    /// Rail inclination (rad, towards the track centre), 1/40 on Chinese metros.
    pub cant: f64,
    /// Track gauge (m) measured 14 mm below the rail top.
    pub gauge: f64,
    /// Young's modulus of wheel and rail steel, Pa.
    pub e: f64,
    /// Poisson ratio of wheel and rail steel.
    pub nu: f64,
}

/// Contact data of one wheel at one lateral shift.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize)]
pub struct WheelContact {
    /// Lateral position of the contact point relative to the wheelset centre, track axes, m.
    pub a: f64,
    /// Rolling radius, m.
    pub r: f64,
    /// Contact angle, rad (sign convention in the module doc).
    pub delta: f64,
    /// Lateral offset of the contact point from the rail centreline (+y), m.
    pub e: f64,
    /// Lead arm: the contact point lies x_c = `lead` · sin ψ ahead of the wheelset centre
    /// (track axes, m), ψ the wheelset yaw (trace line; −a on a cone of zero slope, where it
    /// is only the yaw's rotation of the contact point about the centre).
    pub lead: f64,
    /// Relative curvature A in the rolling direction, 1/m.
    pub ax: f64,
    /// Relative curvature B in the lateral direction (clamped ≥ 0.05), 1/m.
    pub ay: f64,
    /// Creep coefficients per unit load (Kalker, G a b C_ij with a, b ∝ N^{1/3}):
    /// f11 = c11·N^{2/3} (N), N in newtons.
    pub c11: f64,
    /// f22 = c22·N^{2/3} (N).
    pub c22: f64,
    /// f23 = c23·N (N·m).
    pub c23: f64,
    /// f33 = c33·N^{4/3} (N·m²).
    pub c33: f64,
}

impl WheelContact {
    /// x of the contact point from the wheelset centre (track axes, m) at wheelset yaw `psi`
    /// (rad): the trace line's lead.
    pub fn lead_x(&self, psi: f64) -> f64 {
        self.lead * psi.sin()
    }
}

/// One row of the table.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize)]
pub struct ContactRow {
    /// Lateral shift of the wheelset relative to the track, m.
    pub y: f64,
    /// Rigid-contact centre height relative to the centred wheelset, m.
    pub z0: f64,
    /// Rigid-contact roll angle, rad.
    pub phi0: f64,
    /// Wheel L and wheel R.
    pub w: [WheelContact; 2],
}

/// The contact geometry table of a pair: slices at the yaw angles |ψ| = `yaw[j]`, each with
/// rows against the lateral shift.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ContactTable {
    /// Yaw angles |ψ| of the slices, rad, ascending from 0.
    pub yaw: Vec<f64>,
    /// `slices[j][i]`: the row at y = y_min + i·dy and |ψ| = yaw[j].
    pub slices: Vec<Vec<ContactRow>>,
    /// First tabulated lateral shift, m.
    pub y_min: f64,
    /// Spacing of the rows, m.
    pub dy: f64,
    /// Half the lateral distance between the contact points of the centred wheelset, m.
    pub b0: f64,
    /// Mean rolling radius of the centred wheelset, m.
    pub r0: f64,
}

/// The rail surface of the left rail in track axes, as a sampled function Z(Y).
struct RailSurface {
    y0: f64,
    step: f64,
    z: Vec<f64>,
    /// `max[j][i]` = max of z[i .. i + 2^j] (a sparse table: the highest point of the rail
    /// over any range of samples in two lookups, for the bounds of [`WheelSamples`]).
    max: Vec<Vec<f64>>,
}

impl RailSurface {
    fn new(y0: f64, step: f64, z: Vec<f64>) -> RailSurface {
        let mut max = vec![z.clone()];
        let mut w = 1;
        while 2 * w <= z.len() {
            let prev = max.last().expect("level 0");
            let next: Vec<f64> = (0..=z.len() - 2 * w)
                .map(|i| prev[i].max(prev[i + w]))
                .collect();
            max.push(next);
            w *= 2;
        }
        RailSurface { y0, step, z, max }
    }

    /// An upper bound of [`RailSurface::at`] over lateral positions in [lo, hi] (m): the
    /// interpolation never exceeds the samples it blends, and outside the head `at` is −1.
    fn max_over(&self, lo: f64, hi: f64) -> f64 {
        let last = self.z.len() - 1;
        let (tl, th) = ((lo - self.y0) / self.step, (hi - self.y0) / self.step);
        let outside = if tl <= 0.0 || th >= last as f64 {
            -1.0
        } else {
            f64::MIN
        };
        if th <= 0.0 || tl >= last as f64 || tl.is_nan() || th.is_nan() {
            return -1.0;
        }
        let a = tl.max(0.0) as usize;
        let b = (th.ceil() as usize).min(last);
        let j = (usize::BITS - 1 - (b - a + 1).leading_zeros()) as usize;
        let m = self.max[j][a].max(self.max[j][b + 1 - (1 << j)]);
        m.max(outside)
    }

    fn at(&self, y: f64) -> f64 {
        let t = (y - self.y0) / self.step;
        if t <= 0.0 || t >= (self.z.len() - 1) as f64 {
            return -1.0; // far below: no contact outside the head
        }
        // t > 0 here, so truncation is floor (without a libm call: this runs for every wheel
        // sample of every gap evaluation while the contact tables are built).
        let i = t as usize;
        let w = t - i as f64;
        self.z[i] * (1.0 - w) + self.z[i + 1] * w
    }
}

fn deriv(f: &dyn Fn(f64) -> f64, x: f64, h: f64) -> (f64, f64) {
    let (fm, f0, fp) = (f(x - h), f(x), f(x + h));
    ((fp - fm) / (2.0 * h), (fp - 2.0 * f0 + fm) / (h * h))
}

impl PairSpec {
    /// The exact-check pair: a cone of conicity `gamma` (radius 0.42 m at its tape circle
    /// 0.7465 m from the centre) on a rail crowned with a 20 mm radius, no cant, 1435 mm gauge,
    /// steel — the geometry of the closed-form tests (Wickens' Δr, Klingel, yaw creepage).
    pub fn cone_on_crown(gamma: f64) -> PairSpec {
        PairSpec {
            wheel: WheelProfile::Cone {
                r0: 0.42,
                tape: 0.7465,
                gamma,
            },
            rail: RailProfile::Crown { crown: 0.02 },
            cant: 0.0,
            gauge: 1.435,
            e: 2.059e11,
            nu: 0.3,
        }
    }

    /// Places the left rail: rotates the head by the cant about its crown and finds the
    /// lateral position of its centreline from the gauge. Returns (centre y, surface).
    fn left_rail(&self) -> (f64, RailSurface) {
        let (s, c) = self.cant.sin_cos();
        let rot = |zeta: f64| {
            let z = self.rail.height(zeta);
            (zeta * c - z * s, zeta * s + z * c)
        };
        // Inner gauge face point: 14 mm below the top, on the gauge side (ζ < 0).
        let top = (-200..=200)
            .map(|i| rot(i as f64 * 1e-4).1)
            .fold(f64::MIN, f64::max);
        let mut zeta = 0.0;
        while rot(zeta).1 > top - 0.014 && zeta > -0.0379 {
            zeta -= 1e-6;
        }
        let inner = rot(zeta).0;
        let centre = self.gauge / 2.0 - inner;
        let step = 2e-5;
        let (ya, yb) = (-0.037, 0.037);
        let n = ((yb - ya) / step) as usize;
        // Sample the rotated curve densely and resample to a uniform Y grid.
        let dense: Vec<(f64, f64)> = (0..=8 * n)
            .map(|i| rot(-0.0379 + 0.0758 * i as f64 / (8 * n) as f64))
            .collect();
        let mut z = Vec::with_capacity(n + 1);
        let mut j = 0;
        for i in 0..=n {
            let y = ya + i as f64 * step;
            while j + 2 < dense.len() && dense[j + 1].0 < y {
                j += 1;
            }
            let (p, q) = (dense[j], dense[j + 1]);
            let w = ((y - p.0) / (q.0 - p.0)).clamp(0.0, 1.0);
            z.push(p.1 + w * (q.1 - p.1));
        }
        (centre, RailSurface::new(centre + ya, step, z))
    }

    /// Builds the table for shifts |y| ≤ `y_max` (m) at spacing `dy` (m) and the yaw angles
    /// |ψ| = `yaw` (rad, ascending from 0), smoothed in y over the contact-patch window
    /// ±[`PATCH_WINDOW`] (see [`ContactTable::smoothed`]).
    pub fn table(&self, y_max: f64, dy: f64, yaw: &[f64]) -> ContactTable {
        self.raw_table(y_max, dy, yaw).smoothed(PATCH_WINDOW)
    }

    /// The unsmoothed rigid single-point table (|y| ≤ `y_max`, spacing `dy`, m; slices at
    /// |ψ| = `yaw`, rad): where tread and flange compete its contact point jumps within one
    /// row interval. The slices are solved in parallel.
    pub fn raw_table(&self, y_max: f64, dy: f64, yaw: &[f64]) -> ContactTable {
        assert!(
            !yaw.is_empty() && yaw[0] == 0.0 && yaw.windows(2).all(|w| w[1] > w[0]),
            "yaw slices must ascend from 0"
        );
        let (yc, rail) = self.left_rail();
        let n = (2.0 * y_max / dy).round() as usize;
        let slice = |psi: f64| -> Vec<ContactRow> {
            let orig = self.wheel.samples(SAMPLE_STEP);
            let wheel = WheelSamples::new(self.traced_samples(&orig, psi));
            let mut rows = Vec::with_capacity(n + 1);
            let mut phi = 0.0;
            for i in 0..=n {
                let y = -y_max + i as f64 * dy;
                let row = self.solve(y, psi, phi, yc, &rail, (&orig, &wheel));
                phi = row.phi0;
                rows.push(row);
            }
            rows
        };
        let mut slices: Vec<Vec<ContactRow>> = std::thread::scope(|sc| {
            let jobs: Vec<_> = yaw
                .iter()
                .map(|&psi| sc.spawn(move || slice(psi)))
                .collect();
            jobs.into_iter()
                .map(|j| j.join().expect("contact slice"))
                .collect()
        });
        // Heights relative to the centred, unyawed wheelset (the yawed one sits higher).
        let mid = slices[0][n / 2];
        for r in slices.iter_mut().flatten() {
            r.z0 -= mid.z0;
        }
        ContactTable {
            yaw: yaw.to_vec(),
            slices,
            y_min: -y_max,
            dy,
            b0: 0.5 * (mid.w[0].a - mid.w[1].a),
            r0: 0.5 * (mid.w[0].r + mid.w[1].r),
        }
    }

    /// Radius (m) of the left wheel at η (m from the wheelset centre) and its slope dr/dη.
    fn radius(&self, eta: f64) -> (f64, f64) {
        let tape = self.wheel.tape();
        let f = |e: f64| self.wheel.radius_at_s(e - tape);
        let h = 1e-6;
        (f(eta), (f(eta + h) - f(eta - h)) / (2.0 * h))
    }

    /// The left wheel's cross-section at η as the rail sees it when the wheelset is yawed by
    /// ψ (trace line, module doc): (lateral position along the unyawed axle, depth below the
    /// axle), m.
    fn traced(&self, eta: f64, psi: f64) -> (f64, f64) {
        if psi == 0.0 {
            return (eta, self.radius(eta).0);
        }
        let (r, r1) = self.radius(eta);
        let sin_t = (-r1 * psi.tan()).clamp(-0.9, 0.9);
        (
            eta * psi.cos() + r * sin_t * psi.sin(),
            r * (1.0 - sin_t * sin_t).sqrt(),
        )
    }

    /// The samples `orig` (η, r) of the left wheel, traced for yaw ψ (same indices).
    fn traced_samples(&self, orig: &[(f64, f64)], psi: f64) -> Vec<(f64, f64)> {
        orig.iter().map(|&(eta, _)| self.traced(eta, psi)).collect()
    }

    /// Minimum vertical gap of wheel `side` (0 = L, 1 = R) for axle centre at height 0, shift
    /// y and roll φ; returns (gap, sample index, refined offset in samples).
    ///
    /// The sample is the first one of smallest gap, as a scan of all samples would find it,
    /// but most samples are never evaluated: the group of blocks with the smallest bound is
    /// searched first, then every group and within it every block whose bound is not above
    /// the best gap so far (a skipped block has every gap above the minimum, so it cannot
    /// hold the first sample of smallest gap). On S1002/60E1 that evaluates about 350 of the
    /// 2 600 samples per call and builds the tables 2.5 times faster.
    fn min_gap(
        &self,
        side: usize,
        y: f64,
        phi: f64,
        rail: &RailSurface,
        wheel: &WheelSamples,
    ) -> (f64, usize, f64) {
        let (s, c) = phi.sin_cos();
        let sg = if side == 0 { 1.0 } else { -1.0 };
        let pts = &wheel.pts;
        let gap = |k: usize| {
            let (eta, r) = pts[k];
            let eta = sg * eta;
            let yy = y + eta * c + r * s;
            let zz = eta * s - r * c;
            // the right rail is the mirror image of the left one
            zz - rail.at(sg * yy)
        };
        // The gap of a sample is zz − Z(sg·yy), with sg·yy = sg·y + η c + sg·r s and
        // zz = sg·η s − r c, each linear in η and r: over a box of (η, r) both take their
        // extremes at its corners, and Z is at most the rail's highest sample in reach.
        let ss = sg * s;
        let bound = |b: &[f64; 4]| {
            let [e0, e1, r0, r1] = *b;
            let u0 = sg * y + (e0 * c).min(e1 * c) + (r0 * ss).min(r1 * ss);
            let u1 = sg * y + (e0 * c).max(e1 * c) + (r0 * ss).max(r1 * ss);
            (e0 * ss).min(e1 * ss) - r1 * c - rail.max_over(u0, u1)
        };
        // Ties go to the lower index, as in a scan in order.
        let scan_block = |blk: usize, best: &mut (f64, usize)| {
            for k in blk * BLOCK..((blk + 1) * BLOCK).min(pts.len()) {
                let g = gap(k);
                if g < best.0 || (g == best.0 && k < best.1) {
                    *best = (g, k);
                }
            }
        };
        // NaN bounds (never expected) are scanned rather than trusted.
        let needed = |b: f64, best: &(f64, usize)| b - BOUND_SLACK <= best.0 || b.is_nan();
        let scan_group = |grp: usize, best: &mut (f64, usize)| {
            let blocks = grp * GROUP..((grp + 1) * GROUP).min(wheel.blocks.len());
            let bounds: Vec<f64> = wheel.blocks[blocks.clone()].iter().map(bound).collect();
            for (blk, &b) in blocks.zip(&bounds) {
                if needed(b, best) {
                    scan_block(blk, best);
                }
            }
        };
        let bounds: Vec<f64> = wheel.groups.iter().map(bound).collect();
        let first = (0..bounds.len())
            .min_by(|&a, &b| bounds[a].total_cmp(&bounds[b]))
            .unwrap_or(0);
        let mut best = (f64::MAX, 0usize);
        scan_group(first, &mut best);
        for (grp, &b) in bounds.iter().enumerate() {
            if grp != first && needed(b, &best) {
                scan_group(grp, &mut best);
            }
        }
        let k = best.1.clamp(1, pts.len() - 2);
        let (gm, g0, gp) = (gap(k - 1), gap(k), gap(k + 1));
        let den = gm - 2.0 * g0 + gp;
        let t = if den > 0.0 {
            (0.5 * (gm - gp) / den).clamp(-0.5, 0.5)
        } else {
            0.0
        };
        (g0 - 0.25 * (gm - gp) * t, k, t)
    }

    /// The roll at which both wheels touch: the root of gap_L − gap_R (increasing in φ),
    /// bracketed around `guess` (rad) and refined by the Illinois false-position method
    /// (a handful of gap evaluations instead of a fixed bisection over the whole range).
    fn contact_roll(&self, y: f64, guess: f64, rail: &RailSurface, wheel: &WheelSamples) -> f64 {
        let f = |phi: f64| {
            self.min_gap(0, y, phi, rail, wheel).0 - self.min_gap(1, y, phi, rail, wheel).0
        };
        let (mut lo, mut hi) = (guess - 1e-3, guess + 1e-3);
        let (mut flo, mut fhi) = (f(lo), f(hi));
        let mut width = 1e-3;
        while (flo > 0.0 || fhi < 0.0) && width < 0.05 {
            width *= 4.0;
            if flo > 0.0 {
                (hi, fhi) = (lo, flo);
                lo = guess - width;
                flo = f(lo);
            } else {
                (lo, flo) = (hi, fhi);
                hi = guess + width;
                fhi = f(hi);
            }
        }
        let mut side = 0;
        for _ in 0..100 {
            if hi - lo < 1e-15 || flo == 0.0 || fhi == 0.0 {
                break;
            }
            let mut m = (lo * fhi - hi * flo) / (fhi - flo);
            if !(m > lo && m < hi) {
                m = 0.5 * (lo + hi);
            }
            let fm = f(m);
            if fm < 0.0 {
                (lo, flo) = (m, fm);
                if side == -1 {
                    fhi *= 0.5;
                }
                side = -1;
            } else {
                (hi, fhi) = (m, fm);
                if side == 1 {
                    flo *= 0.5;
                }
                side = 1;
            }
        }
        if flo == 0.0 {
            lo
        } else if fhi == 0.0 {
            hi
        } else {
            0.5 * (lo + hi)
        }
    }

    fn solve(
        &self,
        y: f64,
        psi: f64,
        guess: f64,
        yc: f64,
        rail: &RailSurface,
        (orig, wheel): (Samples, &WheelSamples),
    ) -> ContactRow {
        let e_star = self.e / (2.0 * (1.0 - self.nu * self.nu));
        let g_s = self.e / (2.0 * (1.0 + self.nu));
        let phi = self.contact_roll(y, guess, rail, wheel);
        let (gl, _, _) = self.min_gap(0, y, phi, rail, wheel);
        let mut row = ContactRow {
            y,
            z0: -gl,
            phi0: phi,
            w: [WheelContact::default(); 2],
        };
        let (sp, cp) = phi.sin_cos();
        let h = orig[1].0 - orig[0].0;
        for side in 0..2 {
            let sg = if side == 0 { 1.0 } else { -1.0 };
            let (_, k, t) = self.min_gap(side, y, phi, rail, wheel);
            // η of the contact point on the left-wheel profile (mirror for R), before tracing.
            let eta_l = orig[k].0 + t * h;
            // Slope and curvature of the traced section r_t(η_t), parametric in η.
            let d = 2e-5;
            let (xm, ym) = self.traced(eta_l - d, psi);
            let (x0, y0) = self.traced(eta_l, psi);
            let (xp, yp) = self.traced(eta_l + d, psi);
            let (x1, y1) = ((xp - xm) / (2.0 * d), (yp - ym) / (2.0 * d));
            let (x2, y2) = (
                (xp - 2.0 * x0 + xm) / (d * d),
                (yp - 2.0 * y0 + ym) / (d * d),
            );
            let r1 = y1 / x1;
            let r2 = (x1 * y2 - y1 * x2) / (x1 * x1 * x1);
            let r = y0;
            let eta = sg * x0;
            let a = eta * cp + r * sp;
            // Wheel surface slope dZ/dY in track axes: local slope ∓r′ rotated by the roll.
            let local = if side == 0 { -r1 } else { r1 };
            let slope_angle = phi + local.atan();
            let delta = if side == 0 { slope_angle } else { -slope_angle };
            // Contact point on the rail in rail coordinates (undo mirror, shift, rotation).
            let yy = y + a;
            let zz = eta * sp - r * cp;
            let yl = sg * yy - yc;
            let zl = zz + row.z0; // height relative to rail top
            let (s, c) = self.cant.sin_cos();
            let zeta = yl * c + zl * s;
            let (z1, z2) = deriv(&|x| self.rail.height(x), zeta, 2e-5);
            let kr = -z2 / (1.0 + z1 * z1).powf(1.5);
            let kw = -r2 / (1.0 + r1 * r1).powf(1.5);
            let ax = 0.5 * delta.cos() / r;
            let ay = (0.5 * (kr + kw)).max(0.05);
            // Ellipse at unit load, scaled by N^{1/3} at run time.
            let (ea, eb) = hertz_ellipse(ax, ay, 1.0, e_star);
            let cc = kalker_c(ea, eb, self.nu);
            let ab = ea * eb;
            // x_c = −(s + r dr/ds) sin ψ with s = ±η on the L/R wheel (module doc).
            let (rt, rp) = self.radius(eta_l);
            row.w[side] = WheelContact {
                a,
                r,
                delta,
                e: sg * yl,
                lead: -sg * (eta_l + rt * rp),
                ax,
                ay,
                c11: g_s * ab * cc[0],
                c22: g_s * ab * cc[1],
                c23: g_s * ab.powf(1.5) * cc[2],
                c33: g_s * ab * ab * cc[3],
            };
        }
        row
    }
}

/// Wheel profile samples (η, r), m.
type Samples<'a> = &'a [(f64, f64)];

/// Samples per block of [`WheelSamples`], and blocks per group.
const BLOCK: usize = 16;
const GROUP: usize = 16;

/// The (traced) samples (η, r) of the left wheel with the range of η and r over each block of
/// [`BLOCK`] consecutive samples and over each group of [`GROUP`] blocks: from these the
/// smallest possible gap of a group or a block is bounded without evaluating its samples, so
/// the minimum-gap search skips those far from the contact (most of them) and still finds the
/// same sample as a scan of all.
struct WheelSamples {
    pts: Vec<(f64, f64)>,
    /// Per block: (η min, η max, r min, r max).
    blocks: Vec<[f64; 4]>,
    /// The same per group of blocks.
    groups: Vec<[f64; 4]>,
}

/// The box of (η, r) over `items`' boxes.
fn hull(items: &[[f64; 4]]) -> [f64; 4] {
    items.iter().fold(
        [f64::MAX, f64::MIN, f64::MAX, f64::MIN],
        |[e0, e1, r0, r1], b| [e0.min(b[0]), e1.max(b[1]), r0.min(b[2]), r1.max(b[3])],
    )
}

impl WheelSamples {
    fn new(pts: Vec<(f64, f64)>) -> WheelSamples {
        let blocks: Vec<[f64; 4]> = pts
            .chunks(BLOCK)
            .map(|c| hull(&c.iter().map(|&(e, r)| [e, e, r, r]).collect::<Vec<_>>()))
            .collect();
        let groups = blocks.chunks(GROUP).map(hull).collect();
        WheelSamples {
            pts,
            blocks,
            groups,
        }
    }
}

/// Slack (m) of a block's gap bound against rounding: far above the rounding of gaps of
/// order 0.5 m (1e-16), far below any difference between samples that matters.
const BOUND_SLACK: f64 = 1e-12;

/// Spacing (m) at which the wheel profile is sampled for the contact search.
const SAMPLE_STEP: f64 = 5e-5;

/// Half-width (m) of the lateral window over which the table is smoothed: the rigid
/// single-point contact jumps where tread and flange compete (S1002/60E1: at |y| ≈ 0.25 mm
/// between two tread points, near 6–7 mm to the flange), but the real contact is an elastic
/// patch whose lateral semi-axis is several millimetres (b ≈ 4–6 mm on the tread at the
/// nominal load, from the table's own Hertz ellipse), so the load moves over a shift of a
/// fraction of a millimetre, not at a point. 0.2 mm is a conservative lower bound of that
/// transfer width; it leaves λe(1–4 mm) within 1 % (docs/vehicle.md).
pub const PATCH_WINDOW: f64 = 2e-4;

/// Number of table quantities packed by [`pack`].
const NQ: usize = 24;

fn pack(r: &ContactRow) -> [f64; NQ] {
    let mut o = [0.0; NQ];
    o[0] = r.z0;
    o[1] = r.phi0;
    for s in 0..2 {
        let c = &r.w[s];
        o[2 + 11 * s..13 + 11 * s].copy_from_slice(&[
            c.a, c.r, c.delta, c.e, c.lead, c.ax, c.ay, c.c11, c.c22, c.c23, c.c33,
        ]);
    }
    o
}

fn unpack(y: f64, o: &[f64; NQ]) -> ContactRow {
    let wc = |s: usize| {
        let f = &o[2 + 11 * s..13 + 11 * s];
        WheelContact {
            a: f[0],
            r: f[1],
            delta: f[2],
            e: f[3],
            lead: f[4],
            ax: f[5],
            ay: f[6],
            c11: f[7],
            c22: f[8],
            c23: f[9],
            c33: f[10],
        }
    };
    ContactRow {
        y,
        z0: o[0],
        phi0: o[1],
        w: [wc(0), wc(1)],
    }
}

impl ContactTable {
    /// Row at lateral shift `y` (m) and wheelset yaw `psi` (rad), clamped to the table
    /// range; the flag says whether it was clamped (the wheelset is beyond the tabulated
    /// shift or yaw: derailment). In y, cubic Hermite interpolation with central-difference
    /// slopes (Catmull–Rom: C¹, exact for quadratics); in ψ, linear in ψ² between slices
    /// (the geometry is even in ψ and, to leading order, quadratic).
    pub fn at(&self, y: f64, psi: f64) -> (ContactRow, bool) {
        let (o, clamped) = self.packed(y, psi.abs());
        (unpack(y, &o), clamped)
    }

    fn packed(&self, y: f64, psi: f64) -> ([f64; NQ], bool) {
        let last = *self.yaw.last().expect("at least one slice");
        let yaw_clamped = psi > last * (1.0 + 1e-12);
        let psi = psi.min(last);
        let j = self.yaw.partition_point(|&p| p <= psi).saturating_sub(1);
        let (o, clamped) = self.slice_at(j, y);
        if j + 1 >= self.yaw.len() {
            return (o, clamped || yaw_clamped);
        }
        let (u0, u1) = (self.yaw[j].powi(2), self.yaw[j + 1].powi(2));
        let w = (psi * psi - u0) / (u1 - u0);
        if w <= 0.0 {
            return (o, clamped);
        }
        let (p, _) = self.slice_at(j + 1, y);
        (std::array::from_fn(|i| o[i] + w * (p[i] - o[i])), clamped)
    }

    /// Catmull–Rom row of slice `j` at shift `y`.
    fn slice_at(&self, j: usize, y: f64) -> ([f64; NQ], bool) {
        let rows = &self.slices[j];
        let t = (y - self.y_min) / self.dy;
        let n = rows.len();
        let last = (n - 1) as f64;
        let clamped = !(0.0..=last).contains(&t);
        let t = t.clamp(0.0, last - 1e-9);
        // t ≥ 0 (or NaN, which either way gives 0): truncation is floor, without the call.
        let i = t as usize;
        let w = t - i as f64;
        let p1 = pack(&rows[i]);
        let p2 = pack(&rows[i + 1]);
        // One-sided slopes at the table ends (linear extrapolation of the missing row).
        let p0 = if i > 0 {
            pack(&rows[i - 1])
        } else {
            std::array::from_fn(|j| 2.0 * p1[j] - p2[j])
        };
        let p3 = if i + 2 < n {
            pack(&rows[i + 2])
        } else {
            std::array::from_fn(|j| 2.0 * p2[j] - p1[j])
        };
        let (w2, w3) = (w * w, w * w * w);
        let h00 = 2.0 * w3 - 3.0 * w2 + 1.0;
        let h10 = w3 - 2.0 * w2 + w;
        let h01 = -2.0 * w3 + 3.0 * w2;
        let h11 = w3 - w2;
        let o: [f64; NQ] = std::array::from_fn(|j| {
            let m1 = 0.5 * (p2[j] - p0[j]);
            let m2 = 0.5 * (p3[j] - p1[j]);
            h00 * p1[j] + h10 * m1 + h01 * p2[j] + h11 * m2
        });
        (o, clamped)
    }

    /// Piecewise-linear row of `rows` at `y` (m), clamped to the table range.
    fn at_linear(&self, rows: &[ContactRow], y: f64) -> [f64; NQ] {
        let last = (rows.len() - 1) as f64;
        let t = ((y - self.y_min) / self.dy).clamp(0.0, last - 1e-9);
        let i = t as usize;
        let w = t - i as f64;
        let (p, q) = (pack(&rows[i]), pack(&rows[i + 1]));
        std::array::from_fn(|j| p[j] + w * (q[j] - p[j]))
    }

    /// The table with every quantity (rigid height and roll, contact position, radius,
    /// angle, lead, curvatures, creep coefficients) of every yaw slice convolved in y with the
    /// biweight kernel K(u) ∝ (1 − (u/h)²)², |u| ≤ `half_width` = h (m), applied to the
    /// piecewise-linear table: where the rigid contact point jumps, the quantities blend
    /// smoothly over ±h, the way the load moves across a patch of finite width. The kernel
    /// is symmetric and normalised, so linear variations pass unchanged and a quadratic one
    /// shifts by h²/14 times its second derivative. Heights are re-referenced to the
    /// smoothed centre row of the unyawed slice, whose b₀ and r₀ the table reports.
    pub fn smoothed(&self, half_width: f64) -> ContactTable {
        if half_width <= 0.0 {
            return self.clone();
        }
        // Midpoint nodes, ≥ 20 per row interval so the kink of the linear table is resolved.
        let m = ((2.0 * half_width / self.dy * 20.0).ceil() as usize).max(40);
        let du = 2.0 * half_width / m as f64;
        let nodes: Vec<(f64, f64)> = (0..m)
            .map(|j| {
                let u = -half_width + (j as f64 + 0.5) * du;
                let s = 1.0 - (u / half_width).powi(2);
                (u, s * s)
            })
            .collect();
        let wsum: f64 = nodes.iter().map(|n| n.1).sum();
        let mut slices: Vec<Vec<ContactRow>> = self
            .slices
            .iter()
            .map(|rows| {
                rows.iter()
                    .map(|r| {
                        let mut acc = [0.0; NQ];
                        for &(u, k) in &nodes {
                            let v = self.at_linear(rows, r.y + u);
                            for j in 0..NQ {
                                acc[j] += k * v[j];
                            }
                        }
                        for a in acc.iter_mut() {
                            *a /= wsum;
                        }
                        unpack(r.y, &acc)
                    })
                    .collect()
            })
            .collect();
        let mid = slices[0][slices[0].len() / 2];
        for r in slices.iter_mut().flatten() {
            r.z0 -= mid.z0;
        }
        ContactTable {
            b0: 0.5 * (mid.w[0].a - mid.w[1].a),
            r0: 0.5 * (mid.w[0].r + mid.w[1].r),
            yaw: self.yaw.clone(),
            slices,
            y_min: self.y_min,
            dy: self.dy,
        }
    }

    /// Rolling-radius difference r_L − r_R at shift y, m.
    pub fn delta_r(&self, y: f64) -> f64 {
        let (row, _) = self.at(y, 0.0);
        row.w[0].r - row.w[1].r
    }

    /// Equivalent conicity at amplitude `amp` (m) in the sense of EN 15302: the conicity of
    /// the cone whose Klingel wavelength equals the wavelength of the kinematic (purely
    /// geometric) oscillation y″ = −Δr(y)/(2 b₀ r₀) of amplitude `amp`, integrated over
    /// distance with the table's Δr.
    pub fn equivalent_conicity(&self, amp: f64) -> f64 {
        let wl = self.kinematic_wavelength(amp);
        (2.0 * std::f64::consts::PI).powi(2) * self.r0 * self.b0 / (wl * wl)
    }

    /// Wavelength (m) of the kinematic oscillation of amplitude `amp` (m): RK4 over distance.
    pub fn kinematic_wavelength(&self, amp: f64) -> f64 {
        let k = 1.0 / (2.0 * self.b0 * self.r0);
        let acc = |y: f64| -(self.delta_r(y) - self.delta_r(0.0)) * k;
        let (mut y, mut v, mut s) = (amp, 0.0f64, 0.0f64);
        let h = 0.005;
        let mut crossings = Vec::new();
        while crossings.len() < 5 && s < 2000.0 {
            let (k1y, k1v) = (v, acc(y));
            let (k2y, k2v) = (v + 0.5 * h * k1v, acc(y + 0.5 * h * k1y));
            let (k3y, k3v) = (v + 0.5 * h * k2v, acc(y + 0.5 * h * k2y));
            let (k4y, k4v) = (v + h * k3v, acc(y + h * k3y));
            let yn = y + h / 6.0 * (k1y + 2.0 * k2y + 2.0 * k3y + k4y);
            v += h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
            if (y > 0.0) != (yn > 0.0) {
                crossings.push(s + h * y / (y - yn));
            }
            y = yn;
            s += h;
        }
        if crossings.len() < 5 {
            return f64::INFINITY;
        }
        0.5 * (crossings[4] - crossings[0])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cone_gives_exact_rolling_radius_difference_and_conicity() {
        let gamma = 0.05;
        let t = PairSpec::cone_on_crown(gamma).table(0.008, 2e-4, &[0.0]);
        // Exact for a cone on a crown of radius R: the roll φ = Δr/2b moves the contact by
        // (r₀ + R)φ across the wheel, so Δr = 2y γ/(1 − γ(r₀ + R)/b) (Wickens).
        let gamma = gamma / (1.0 - gamma * (t.r0 + 0.02) / t.b0);
        for y in [0.001, 0.003, 0.006] {
            let dr = t.delta_r(y);
            assert!(
                ((dr / (2.0 * y)) - gamma).abs() / gamma < 2e-3,
                "Δr/2y = {} at y = {y}",
                dr / (2.0 * y)
            );
        }
        let lam = t.equivalent_conicity(0.003);
        assert!((lam - gamma).abs() / gamma < 2e-3, "λe = {lam}");
        // Contact angle of a cone equals atan(γ) on both wheels when centred.
        let (row, _) = t.at(0.0, 0.0);
        for w in row.w {
            assert!((w.delta - 0.05f64.atan()).abs() < 2e-4, "δ = {}", w.delta);
        }
        // Symmetry: roll is odd and height even in y.
        let (p, _) = t.at(0.004, 0.0);
        let (m, _) = t.at(-0.004, 0.0);
        assert!((p.phi0 + m.phi0).abs() < 1e-7 && (p.z0 - m.z0).abs() < 1e-8);
    }

    #[test]
    fn s1002_on_60e1_has_plausible_geometry() {
        let pair = s1002_pair();
        let t = pair.table(0.012, 1e-4, &[0.0]);
        let (row, _) = t.at(0.0, 0.0);
        assert!((t.b0 - 0.7465).abs() < 0.02, "b0 = {}", t.b0);
        assert!((t.r0 - 0.42).abs() < 0.002, "r0 = {}", t.r0);
        // Tread contact: small contact angles; flange contact near the clearance limit
        // (contact angle above 60°).
        assert!(row.w[0].delta.abs() < 0.1);
        let (fl, _) = t.at(0.0075, 0.0);
        assert!(fl.w[0].delta > 0.8, "flange δ = {}", fl.w[0].delta);
        // New S1002 on 60E1 1:40 at 1435/1360 mm is known for λe(3 mm) in the 0.15–0.2 band;
        // this pair gives 0.177.
        let lam = t.equivalent_conicity(0.003);
        assert!(lam > 0.12 && lam < 0.25, "λe(3 mm) = {lam}");
    }

    fn s1002_pair() -> PairSpec {
        PairSpec {
            wheel: WheelProfile::S1002 {
                r0: 0.42,
                tape: 1.360 / 2.0 + 0.07,
            },
            rail: RailProfile::R60E1,
            cant: 1.0f64 / 40.0,
            gauge: 1.435,
            e: 2.059e11,
            nu: 0.3,
        }
    }

    /// Minimises f over [a, b] by golden section (f unimodal there); returns (x, f(x)).
    fn golden(f: &dyn Fn(f64) -> f64, mut a: f64, mut b: f64, iters: usize) -> (f64, f64) {
        let g = 0.5 * (5f64.sqrt() - 1.0);
        let (mut c, mut d) = (b - g * (b - a), a + g * (b - a));
        let (mut fc, mut fd) = (f(c), f(d));
        for _ in 0..iters {
            if fc < fd {
                (b, d, fd) = (d, c, fc);
                c = b - g * (b - a);
                fc = f(c);
            } else {
                (a, c, fc) = (c, d, fd);
                d = a + g * (b - a);
                fd = f(d);
            }
        }
        if fc < fd { (c, fc) } else { (d, fd) }
    }

    /// The rigid contact of a wheelset at shift y and yaw ψ found without the trace line: the
    /// wheel surfaces of revolution rotated by R = Rx(φ) Rz(ψ) in full 3D, each searched over
    /// its axial position and its angle about the axle for the smallest vertical gap to the
    /// prismatic rail; the roll at which both wheels touch by bisection. Returns (centre
    /// height, roll, contact x of wheel L and R), m, rad.
    fn brute_force_contact(pair: &PairSpec, y: f64, psi: f64) -> (f64, f64, [f64; 2]) {
        let (_, rail) = pair.left_rail();
        let samples = pair.wheel.samples(5e-5);
        let h = samples[1].0 - samples[0].0;
        let (sy, cy) = psi.sin_cos();
        // Vertical gap and x of the point of wheel `sg` at axial η, angle θ, roll φ.
        let point = |sg: f64, eta: f64, th: f64, phi: f64| {
            let r = pair.radius(eta).0;
            let (bx, by, bz) = (r * th.sin(), sg * eta, -r * th.cos());
            let (x1, y1) = (bx * cy - by * sy, bx * sy + by * cy);
            let (sp, cp) = phi.sin_cos();
            let (y2, z2) = (y1 * cp - bz * sp, y1 * sp + bz * cp);
            (z2 - rail.at(sg * (y + y2)), x1)
        };
        let best_theta =
            |sg: f64, eta: f64, phi: f64| golden(&|th| point(sg, eta, th, phi).0, -0.12, 0.12, 60);
        let wheel_gap = |sg: f64, phi: f64| -> (f64, f64) {
            let mut best = (f64::MAX, 0.0);
            for &(eta, _) in &samples {
                let (_, g) = best_theta(sg, eta, phi);
                if g < best.0 {
                    best = (g, eta);
                }
            }
            let (eta, g) = golden(&|e| best_theta(sg, e, phi).1, best.1 - h, best.1 + h, 40);
            let (th, _) = best_theta(sg, eta, phi);
            (g, point(sg, eta, th, phi).1)
        };
        let (mut lo, mut hi) = (-0.05, 0.05);
        for _ in 0..40 {
            let m = 0.5 * (lo + hi);
            if wheel_gap(1.0, m).0 < wheel_gap(-1.0, m).0 {
                lo = m
            } else {
                hi = m
            }
        }
        let phi = 0.5 * (lo + hi);
        let (gl, xl) = wheel_gap(1.0, phi);
        let (_, xr) = wheel_gap(-1.0, phi);
        (-gl, phi, [xl, xr])
    }

    /// The traced (yawed) table against the full 3D search on S1002/60E1, on the tread and on
    /// the flange, at 10 and 20 mrad: heights within 0.2 µm, roll within 0.2 µrad, contact x
    /// (lead · sin ψ) within 0.05 mm — while the yaw itself changes the flange height by 20
    /// and 72 µm and moves the contact by millimetres, so a table without yaw fails.
    /// Measured: heights within 4e-8 m, roll 5e-8 rad, contact x 23 µm (flange, 20 mrad).
    #[test]
    fn yawed_contact_matches_a_brute_force_3d_search() {
        let pair = s1002_pair();
        let yaw = [0.0, 0.01, 0.02];
        let t = pair.raw_table(0.008, 1e-4, &yaw);
        let (z_ref, _, _) = brute_force_contact(&pair, 0.0, 0.0);
        let mut yaw_effect = 0.0f64;
        for y in [0.003f64, 0.007] {
            let i = ((y + 0.008) / 1e-4).round() as usize;
            for (j, &psi) in yaw.iter().enumerate().skip(1) {
                let row = t.slices[j][i];
                let (z, phi, xc) = brute_force_contact(&pair, y, psi);
                let dz = row.z0 - (z - z_ref);
                let lead = [row.w[0].lead * psi.sin(), row.w[1].lead * psi.sin()];
                println!(
                    "y {y} ψ {psi}: z0 − z0(ψ = 0) {:.3e} m, off by {dz:.1e}; φ0 off by {:.1e}; \
                     x_c L {:.3e} off by {:.1e}, R {:.3e} off by {:.1e} m",
                    row.z0 - t.slices[0][i].z0,
                    row.phi0 - phi,
                    lead[0],
                    lead[0] - xc[0],
                    lead[1],
                    lead[1] - xc[1]
                );
                assert!(dz.abs() < 2e-7, "z0 off by {dz:e} m");
                assert!((row.phi0 - phi).abs() < 2e-7, "φ0 {} vs {phi}", row.phi0);
                for s in 0..2 {
                    assert!(
                        (lead[s] - xc[s]).abs() < 5e-5,
                        "x_c {} vs {}",
                        lead[s],
                        xc[s]
                    );
                }
                yaw_effect = yaw_effect.max((row.z0 - t.slices[0][i].z0).abs());
            }
        }
        assert!(
            yaw_effect > 1e-5,
            "the yaw changed the height by only {yaw_effect:e} m"
        );
    }

    /// The same minimum-gap search by a scan of every sample (the search before the bounds).
    fn min_gap_by_scan(
        side: usize,
        y: f64,
        phi: f64,
        rail: &RailSurface,
        wheel: &[(f64, f64)],
    ) -> (f64, usize, f64) {
        let (s, c) = phi.sin_cos();
        let sg = if side == 0 { 1.0 } else { -1.0 };
        let gap = |k: usize| {
            let (eta, r) = wheel[k];
            let eta = sg * eta;
            zz_minus_rail(eta * s - r * c, rail, sg * (y + eta * c + r * s))
        };
        let mut best = (f64::MAX, 0usize);
        for k in 0..wheel.len() {
            let g = gap(k);
            if g < best.0 {
                best = (g, k);
            }
        }
        let k = best.1.clamp(1, wheel.len() - 2);
        let (gm, g0, gp) = (gap(k - 1), gap(k), gap(k + 1));
        let den = gm - 2.0 * g0 + gp;
        let t = if den > 0.0 {
            (0.5 * (gm - gp) / den).clamp(-0.5, 0.5)
        } else {
            0.0
        };
        (g0 - 0.25 * (gm - gp) * t, k, t)
    }

    fn zz_minus_rail(zz: f64, rail: &RailSurface, u: f64) -> f64 {
        zz - rail.at(u)
    }

    /// The bounded search returns the very gap, sample and offset of a scan of all samples
    /// (bit for bit) over shifts beyond the table's, rolls beyond any contact's and every yaw
    /// slice, on both wheels: skipping a block is only allowed where none of its samples can
    /// be the first of smallest gap.
    #[test]
    fn bounded_minimum_gap_search_equals_a_scan_of_all_samples() {
        let pair = s1002_pair();
        let (_, rail) = pair.left_rail();
        let orig = pair.wheel.samples(SAMPLE_STEP);
        let mut checked = 0;
        for &psi in &crate::TABLE_YAW {
            let wheel = WheelSamples::new(pair.traced_samples(&orig, psi));
            for i in 0..=60 {
                let y = -0.03 + 0.001 * i as f64;
                for j in 0..=40 {
                    let phi = -0.06 + 0.003 * j as f64 + 1e-5 * i as f64;
                    for side in 0..2 {
                        let a = pair.min_gap(side, y, phi, &rail, &wheel);
                        let b = min_gap_by_scan(side, y, phi, &rail, &wheel.pts);
                        assert_eq!(
                            (a.0.to_bits(), a.1, a.2.to_bits()),
                            (b.0.to_bits(), b.1, b.2.to_bits()),
                            "side {side}, y {y}, φ {phi}, ψ {psi}: {a:?} vs {b:?}"
                        );
                        checked += 1;
                    }
                }
            }
        }
        assert_eq!(checked, 7 * 61 * 41 * 2);
        // The rail's range maximum against a plain maximum over the same samples.
        for (lo, hi) in [
            (-0.01, 0.004),
            (0.0, 1e-5),
            (-1.0, 1.0),
            (0.03, 0.05),
            (5.0, 6.0),
        ] {
            let (lo, hi) = (rail.y0 + 0.037 + lo, rail.y0 + 0.037 + hi);
            let plain = (0..2_000_000)
                .map(|k| rail.at(lo + (hi - lo) * k as f64 / 1_999_999.0))
                .fold(f64::MIN, f64::max);
            assert!(rail.max_over(lo, hi) >= plain, "[{lo}, {hi}]");
        }
    }
}
