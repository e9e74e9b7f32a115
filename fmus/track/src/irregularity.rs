//! Track irregularities: vertical profile, alignment, cross level and gauge, sampled from the
//! German low- or high-interference spectrum (docs/track.md, Irregularity) or read from a measured file,
//! and turned into left and right rail positions along x.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha20Rng;
use rustfft::{FftPlanner, num_complex::Complex64};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Half the base that turns the cross-level angle into a height difference, m: the German
/// spectrum writes cross level as an angle with S_c = (A_v / b²)…, b = 0.75 m (docs/track.md;
/// Zhai, *Vehicle–Track Coupled Dynamics*, 2020, §3 of the irregularity chapter).
pub const CROSS_LEVEL_HALF_BASE: f64 = 0.75;

/// The four irregularity components, in this order everywhere in the crate.
pub const COMPONENTS: [&str; 4] = ["vertical", "alignment", "cross_level", "gauge"];

/// Parameters of the German track-irregularity spectra (docs/track.md, after Zhai et al.
/// 2011 as cited by the reference paper §4.2): S in m²/(rad/m) (cross level in rad²/(rad/m)),
/// wavenumbers Ω in rad/m, one-sided.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct GermanSpectrum {
    /// Roughness coefficient of the vertical profile and of cross level, m·rad.
    pub a_v: f64,
    /// Roughness coefficient of the alignment, m·rad.
    pub a_a: f64,
    /// Roughness coefficient of the gauge, m·rad.
    pub a_g: f64,
    /// Cut-off wavenumbers Ω_c, Ω_r, Ω_s, rad/m.
    pub omega_c: f64,
    pub omega_r: f64,
    pub omega_s: f64,
    /// Half base of the cross-level angle, m.
    pub b: f64,
}

impl GermanSpectrum {
    /// The low-interference spectrum (the paper's choice, §4.2).
    pub fn low() -> Self {
        GermanSpectrum {
            a_v: 4.032e-7,
            a_a: 2.119e-7,
            a_g: 5.32e-8,
            omega_c: 0.8246,
            omega_r: 0.0206,
            omega_s: 0.4380,
            b: CROSS_LEVEL_HALF_BASE,
        }
    }

    /// The high-interference spectrum.
    pub fn high() -> Self {
        GermanSpectrum {
            a_v: 1.080e-6,
            a_a: 6.125e-7,
            a_g: 1.032e-7,
            ..Self::low()
        }
    }

    /// One-sided PSD of component `c` (0 vertical, 1 alignment, 2 cross level, 3 gauge) at
    /// wavenumber `o` (rad/m): m²/(rad/m), cross level rad²/(rad/m).
    pub fn psd(&self, c: usize, o: f64) -> f64 {
        let o2 = o * o;
        let base = self.omega_c * self.omega_c
            / ((o2 + self.omega_r.powi(2)) * (o2 + self.omega_c.powi(2)));
        let hp = o2 / (o2 + self.omega_s.powi(2));
        match c {
            0 => self.a_v * base,
            1 => self.a_a * base,
            2 => self.a_v / (self.b * self.b) * base * hp,
            3 => self.a_g * base * hp,
            _ => panic!("irregularity component {c} does not exist"),
        }
    }

    /// ∫ S dΩ of component `c` over wavenumbers [o1, o2] (composite Simpson on a logarithmic
    /// grid, relative error far below 1e-9): the variance a sample over that band must have.
    pub fn band_variance(&self, c: usize, o1: f64, o2: f64) -> f64 {
        if o2 <= o1 {
            return 0.0;
        }
        let n = 2000; // even
        let (l1, l2) = (o1.ln(), o2.ln());
        let h = (l2 - l1) / n as f64;
        let f = |i: usize| {
            let o = (l1 + i as f64 * h).exp();
            self.psd(c, o) * o
        };
        let mut s = f(0) + f(n);
        for i in 1..n {
            s += if i % 2 == 1 { 4.0 } else { 2.0 } * f(i);
        }
        s * h / 3.0
    }
}

/// Irregularity components on a uniform grid, with their slopes d/dx, evaluated between grid
/// points by cubic Hermite interpolation.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Irregularity {
    /// x of the first grid point, m.
    pub x0: f64,
    /// Grid spacing, m (0 for the empty irregularity).
    pub dx: f64,
    /// Values of the four components (m, m, rad, m).
    pub value: [Vec<f64>; 4],
    /// Their slopes d/dx (1, 1, rad/m, 1).
    pub slope: [Vec<f64>; 4],
}

/// Irregularity of the two rail heads at one x, in the axes of docs/ports.md.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RailIrregularity {
    /// Vertical position of the left and right rail head, m (up).
    pub z: [f64; 2],
    /// Lateral position of the left and right rail head, m (+y, to the left).
    pub y: [f64; 2],
    /// Roll of both rails from the cross level, rad (right-handed about x).
    pub roll: f64,
    /// Their rates of change for a wheel moving at speed v, per second.
    pub vz: [f64; 2],
    pub vy: [f64; 2],
    pub vroll: f64,
}

impl Irregularity {
    /// A perfectly straight track.
    pub fn none() -> Self {
        Self::default()
    }

    /// Samples the four components of `spectrum` over wavelengths [lambda_min, lambda_max]
    /// (m) for x in [x_from, x_to] (m), times `scale`, from `seed`.
    ///
    /// Spectral representation with random phases (uniform, ChaCha20 from `seed`): line n at
    /// Ω_n = n·ΔΩ has amplitude √(2 ∫_cell S dΩ) over its cell [Ω_n ± ΔΩ/2] ∩ window, so the
    /// variance of a full period equals the band variance exactly. One inverse FFT per
    /// component gives the values and one more the slopes. The period is at least 4 λ_max and
    /// the track length; the grid spacing λ_min/20.
    pub fn german(
        spectrum: &GermanSpectrum,
        lambda_min: f64,
        lambda_max: f64,
        scale: f64,
        seed: u64,
        x_from: f64,
        x_to: f64,
    ) -> Result<Self, String> {
        if !(lambda_min > 0.0 && lambda_max > lambda_min) {
            return Err(format!(
                "irregularity.lambda_min = {lambda_min} m must be > 0 and below \
                 irregularity.lambda_max = {lambda_max} m"
            ));
        }
        let dx = lambda_min / 20.0;
        let span = (x_to - x_from).max(4.0 * lambda_max);
        // The sample's FFT grid, before it is allocated: 2^26 points (0.5 GB) at most.
        if span / dx > (1u64 << 26) as f64 {
            return Err(format!(
                "irregularity.lambda_min = {lambda_min} m and irregularity.lambda_max = \
                 {lambda_max} m need {:.3e} grid points over {span} m, more than 2^26",
                span / dx
            ));
        }
        let m = ((span / dx).ceil() as usize + 1).next_power_of_two();
        let period = m as f64 * dx;
        let d_om = 2.0 * PI / period;
        let (o_lo, o_hi) = (2.0 * PI / lambda_max, 2.0 * PI / lambda_min);
        let mut rng = ChaCha20Rng::seed_from_u64(seed);
        let ifft = FftPlanner::new().plan_fft_inverse(m);
        let npts = ((x_to - x_from) / dx).ceil() as usize + 2;
        let mut value: [Vec<f64>; 4] = Default::default();
        let mut slope: [Vec<f64>; 4] = Default::default();
        for c in 0..4 {
            let mut a = vec![Complex64::default(); m];
            let mut d = vec![Complex64::default(); m];
            for (n, (an, dn)) in a
                .iter_mut()
                .zip(d.iter_mut())
                .enumerate()
                .take(m / 2)
                .skip(1)
            {
                let o = n as f64 * d_om;
                let lo = (o - 0.5 * d_om).max(o_lo);
                let hi = (o + 0.5 * d_om).min(o_hi);
                // Draw the phase of every line so that a seed fixes the field whatever the window.
                let theta = 2.0 * PI * rng.random::<f64>();
                if hi <= lo {
                    continue;
                }
                let amp = scale * (2.0 * spectrum.band_variance(c, lo, hi)).sqrt();
                *an = Complex64::from_polar(amp, theta);
                *dn = *an * Complex64::new(0.0, o);
            }
            ifft.process(&mut a);
            ifft.process(&mut d);
            value[c] = a[..npts].iter().map(|z| z.re).collect();
            slope[c] = d[..npts].iter().map(|z| z.re).collect();
        }
        Ok(Irregularity {
            x0: x_from,
            dx,
            value,
            slope,
        })
    }

    /// Reads a measured irregularity: CSV with columns x (m), vertical (m), alignment (m),
    /// cross level (rad), gauge (m); lines that do not start with a number (headers,
    /// comments) are skipped. Resampled linearly onto a uniform grid of the mean spacing,
    /// slopes by central differences, all values times `scale`.
    pub fn from_csv(path: &std::path::Path, scale: f64) -> Result<Self, String> {
        let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
        let mut rows: Vec<[f64; 5]> = Vec::new();
        for (ln, line) in text.lines().enumerate() {
            let t = line.trim();
            if t.is_empty() || !t.starts_with(|ch: char| ch.is_ascii_digit() || "+-.".contains(ch))
            {
                continue;
            }
            let f: Result<Vec<f64>, _> = t
                .split([',', ';', '\t', ' '])
                .filter(|s| !s.is_empty())
                .map(str::parse)
                .collect();
            let f = f.map_err(|e| format!("{} line {}: {e}", path.display(), ln + 1))?;
            if f.len() != 5 {
                return Err(format!(
                    "{} line {}: expected 5 columns (x, vertical, alignment, cross_level, gauge), found {}",
                    path.display(),
                    ln + 1,
                    f.len()
                ));
            }
            if let Some(last) = rows.last()
                && f[0] <= last[0]
            {
                return Err(format!(
                    "{} line {}: x must increase",
                    path.display(),
                    ln + 1
                ));
            }
            rows.push([f[0], f[1], f[2], f[3], f[4]]);
        }
        if rows.len() < 2 {
            return Err(format!("{}: needs at least two rows", path.display()));
        }
        let (xa, xb) = (rows[0][0], rows[rows.len() - 1][0]);
        let n = rows.len();
        let dx = (xb - xa) / (n - 1) as f64;
        let mut value: [Vec<f64>; 4] = Default::default();
        let mut seg = 0;
        for i in 0..n {
            let x = xa + i as f64 * dx;
            while seg + 2 < n && rows[seg + 1][0] < x {
                seg += 1;
            }
            let (r0, r1) = (rows[seg], rows[seg + 1]);
            let w = ((x - r0[0]) / (r1[0] - r0[0])).clamp(0.0, 1.0);
            for c in 0..4 {
                value[c].push(scale * (r0[c + 1] + w * (r1[c + 1] - r0[c + 1])));
            }
        }
        let slope = value.clone().map(|v| {
            (0..n)
                .map(|i| {
                    let (a, b) = (i.saturating_sub(1), (i + 1).min(n - 1));
                    (v[b] - v[a]) / ((b - a) as f64 * dx)
                })
                .collect()
        });
        Ok(Irregularity {
            x0: xa,
            dx,
            value,
            slope,
        })
    }

    /// Values and slopes of the four components at x; zero outside the sampled range.
    pub fn at(&self, x: f64) -> ([f64; 4], [f64; 4]) {
        let n = self.value[0].len();
        if self.dx <= 0.0 || n < 2 {
            return ([0.0; 4], [0.0; 4]);
        }
        let u = (x - self.x0) / self.dx;
        if !(u >= 0.0 && u <= (n - 1) as f64) {
            return ([0.0; 4], [0.0; 4]);
        }
        let i = (u.floor() as usize).min(n - 2);
        let t = u - i as f64;
        let (h00, h10, h01, h11) = (
            (1.0 + 2.0 * t) * (1.0 - t) * (1.0 - t),
            t * (1.0 - t) * (1.0 - t),
            t * t * (3.0 - 2.0 * t),
            t * t * (t - 1.0),
        );
        let (d00, d10, d01, d11) = (
            6.0 * t * t - 6.0 * t,
            3.0 * t * t - 4.0 * t + 1.0,
            6.0 * t - 6.0 * t * t,
            3.0 * t * t - 2.0 * t,
        );
        let mut v = [0.0; 4];
        let mut s = [0.0; 4];
        for c in 0..4 {
            let (p0, p1) = (self.value[c][i], self.value[c][i + 1]);
            let (m0, m1) = (self.slope[c][i] * self.dx, self.slope[c][i + 1] * self.dx);
            v[c] = h00 * p0 + h10 * m0 + h01 * p1 + h11 * m1;
            s[c] = (d00 * p0 + d10 * m0 + d01 * p1 + d11 * m1) / self.dx;
        }
        (v, s)
    }

    /// Rail-head irregularity at x for a wheel moving at `speed` (m/s):
    /// z_L,R = z_v ± b·c, y_L,R = y_a ± g/2, roll = c (b = [`CROSS_LEVEL_HALF_BASE`]; a
    /// positive cross level raises the left rail, a positive gauge widens the track), and
    /// their rates v·d/dx.
    pub fn rails(&self, x: f64, speed: f64) -> RailIrregularity {
        let (v, s) = self.at(x);
        let b = CROSS_LEVEL_HALF_BASE;
        RailIrregularity {
            z: [v[0] + b * v[2], v[0] - b * v[2]],
            y: [v[1] + 0.5 * v[3], v[1] - 0.5 * v[3]],
            roll: v[2],
            vz: [speed * (s[0] + b * s[2]), speed * (s[0] - b * s[2])],
            vy: [speed * (s[1] + 0.5 * s[3]), speed * (s[1] - 0.5 * s[3])],
            vroll: speed * s[2],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const BAND: (f64, f64) = (2.0 * PI / 120.0, 2.0 * PI);

    #[test]
    fn band_rms_matches_physics_md() {
        // docs/track.md (Irregularity): 2.57 mm, 1.86 mm, 1.21e-3 rad, 0.33 mm over 1–120 m (rounded values).
        let s = GermanSpectrum::low();
        let want = [2.57e-3, 1.86e-3, 1.21e-3, 0.33e-3];
        for c in 0..4 {
            let rms = s.band_variance(c, BAND.0, BAND.1).sqrt();
            assert!(
                (rms / want[c] - 1.0).abs() < 0.01,
                "{}: {rms}",
                COMPONENTS[c]
            );
        }
    }

    fn stats(irr: &Irregularity, c: usize) -> (f64, f64) {
        let v = &irr.value[c];
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / v.len() as f64;
        (mean, var.sqrt())
    }

    #[test]
    fn long_samples_have_the_target_rms() {
        // Ten 2 km samples (each far longer than λ_max): their mean RMS within 5 % of √∫S dΩ.
        let s = GermanSpectrum::low();
        let mut acc = [0.0; 4];
        let seeds = 10;
        for seed in 0..seeds {
            let irr = Irregularity::german(&s, 1.0, 120.0, 1.0, seed, 0.0, 2000.0).unwrap();
            for (c, a) in acc.iter_mut().enumerate() {
                *a += stats(&irr, c).1 / seeds as f64;
            }
        }
        for c in 0..4 {
            let want = s.band_variance(c, BAND.0, BAND.1).sqrt();
            let err = acc[c] / want - 1.0;
            eprintln!(
                "rms {}: sample {:.4e} target {want:.4e} ({err:+.4})",
                COMPONENTS[c], acc[c]
            );
            assert!(
                err.abs() < 0.05,
                "{}: rms {} vs {want} ({err:+.3})",
                COMPONENTS[c],
                acc[c]
            );
        }
    }

    #[test]
    fn seed_reproduces_and_changes_the_field() {
        let s = GermanSpectrum::high();
        let a = Irregularity::german(&s, 1.0, 120.0, 1.0, 7, -30.0, 120.0).unwrap();
        let b = Irregularity::german(&s, 1.0, 120.0, 1.0, 7, -30.0, 120.0).unwrap();
        let c = Irregularity::german(&s, 1.0, 120.0, 1.0, 8, -30.0, 120.0).unwrap();
        assert_eq!(a.value, b.value);
        assert!(
            a.value[0]
                .iter()
                .zip(&c.value[0])
                .any(|(p, q)| (p - q).abs() > 1e-4)
        );
        // Scale 0 switches the irregularity off exactly.
        let z = Irregularity::german(&s, 1.0, 120.0, 0.0, 7, -30.0, 120.0).unwrap();
        assert!(z.value.iter().flatten().all(|v| *v == 0.0));
    }

    #[test]
    fn psd_estimate_inside_the_confidence_band() {
        // Welch estimate (Hann, 50 % overlap, segments of 204.8 m) of a 6.5 km vertical
        // profile against the target over 2–100 m. With K ≈ 60 segments the estimate of a
        // Gaussian process scatters as χ²_{2K}/2K·(overlap correction): a ±35 % band holds
        // well over 99 % of bins; require ≥ 95 % of bins inside and a mean ratio within 5 %.
        let s = GermanSpectrum::low();
        let irr = Irregularity::german(&s, 1.0, 120.0, 1.0, 42, 0.0, 6500.0).unwrap();
        let v = &irr.value[0];
        let dx = irr.dx;
        let nseg = 4096usize; // 204.8 m at dx = 0.05
        let win: Vec<f64> = (0..nseg)
            .map(|i| (PI * i as f64 / nseg as f64).sin().powi(2))
            .collect();
        let u: f64 = win.iter().map(|w| w * w).sum::<f64>();
        let fft = FftPlanner::new().plan_fft_forward(nseg);
        let mut psd = vec![0.0; nseg / 2];
        let mut k = 0;
        let mut start = 0;
        while start + nseg <= v.len() {
            let mut buf: Vec<Complex64> = (0..nseg)
                .map(|i| Complex64::new(v[start + i] * win[i], 0.0))
                .collect();
            fft.process(&mut buf);
            for (p, z) in psd.iter_mut().zip(&buf) {
                *p += z.norm_sqr();
            }
            k += 1;
            start += nseg / 2;
        }
        assert!(k >= 50, "only {k} segments");
        // One-sided PSD in wavenumber: 2·|X|²·dx/(2π·Σw²).
        let norm = 2.0 * dx / (2.0 * PI * u * k as f64);
        let d_om = 2.0 * PI / (nseg as f64 * dx);
        let (mut inside, mut total, mut sum_ratio) = (0, 0, 0.0);
        for (n, p) in psd.iter().enumerate().skip(1) {
            let o = n as f64 * d_om;
            if !(2.0 * PI / 100.0..=2.0 * PI / 2.0).contains(&o) {
                continue;
            }
            let ratio = p * norm / s.psd(0, o);
            total += 1;
            sum_ratio += ratio;
            if (ratio - 1.0).abs() < 0.35 {
                inside += 1;
            }
        }
        let mean = sum_ratio / total as f64;
        eprintln!("PSD: mean ratio {mean:.4}, {inside} of {total} bins within ±35 %, K = {k}");
        assert!((mean - 1.0).abs() < 0.05, "mean PSD ratio {mean}");
        assert!(
            inside as f64 >= 0.95 * total as f64,
            "{inside} of {total} bins inside"
        );
    }

    #[test]
    fn hermite_interpolation_and_rail_positions() {
        let s = GermanSpectrum::low();
        let irr = Irregularity::german(&s, 1.0, 120.0, 1.0, 3, 0.0, 200.0).unwrap();
        // At grid points the interpolant returns the samples; the slope is the derivative of
        // the value (central difference of the interpolant, h = 1 mm).
        let x = 37.0 * irr.dx;
        assert!((irr.at(x).0[1] - irr.value[1][37]).abs() < 1e-15);
        let xm = 51.337;
        let h = 1e-3;
        for c in 0..4 {
            let fd = (irr.at(xm + h).0[c] - irr.at(xm - h).0[c]) / (2.0 * h);
            let sl = irr.at(xm).1[c];
            assert!(
                (fd - sl).abs() <= 1e-4 * irr.slope[c].iter().fold(0.0f64, |m, v| m.max(v.abs()))
            );
        }
        let r = irr.rails(xm, 20.0);
        let (v, sl) = irr.at(xm);
        assert!(((r.z[0] - r.z[1]) / (2.0 * CROSS_LEVEL_HALF_BASE) - v[2]).abs() < 1e-15);
        assert!((r.y[0] - r.y[1] - v[3]).abs() < 1e-15);
        assert!((0.5 * (r.vz[0] + r.vz[1]) - 20.0 * sl[0]).abs() < 1e-12);
    }

    #[test]
    fn csv_round_trip() {
        let dir = std::env::temp_dir().join(format!("track-irr-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("irr.csv");
        let mut text = String::from("x,vertical,alignment,cross_level,gauge\n");
        for i in 0..=100 {
            let x = i as f64 * 0.5;
            text += &format!(
                "{x},{},{},{},{}\n",
                1e-3 * (0.3 * x).sin(),
                2e-3,
                1e-4 * x,
                0.0
            );
        }
        std::fs::write(&p, text).unwrap();
        let irr = Irregularity::from_csv(&p, 2.0).unwrap();
        let (v, s) = irr.at(10.25);
        assert!((v[0] - 2e-3 * (0.3f64 * 10.25).sin()).abs() < 2e-6);
        assert!((v[1] - 4e-3).abs() < 1e-15);
        assert!((s[2] - 2e-4).abs() < 1e-12);
        std::fs::remove_dir_all(&dir).ok();
        assert!(Irregularity::from_csv(&dir.join("missing.csv"), 1.0).is_err());
    }
}
