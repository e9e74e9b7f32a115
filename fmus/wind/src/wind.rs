//! The wind over one viaduct: where the field is simulated (girder load points, pier load
//! points, points along the car's path), the field itself, and the loads it gives at time t.
//! Independent of FMI; the FMU in `lib.rs` wraps it.
//!
//! Heights: the pier base is the ground (z = 0 there). The girder axis over pier p is at
//! z = h_p + bearing height + height of the girder's centroid above its soffit; between two
//! piers the deck elevation is interpolated linearly in x. The car's path runs along the
//! track at the car-body mass-centre height: deck top (h + bearing + girder depth) + rail
//! height + h_cg.

use crate::field::{Field, FieldConfig, Point, simulate};
use crate::loads::{Car, CarLoad, GirderLoad, Structure};
use crate::profile::{Davenport, Profile, davenport_k_from_z0};
use layout::Layout;
use serde::{Deserialize, Serialize};

/// Largest piece of car length the car-load quadrature uses, m (0.25 m: 80 pieces over the
/// 20 m car, far below the path-point spacing, so the quadrature adds no error of its own).
pub const CAR_DX: f64 = 0.25;

/// Every parameter of the wind model (SI units; names and defaults in `lib.rs`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Params {
    /// Mean-speed profile.
    pub profile: Profile,
    /// Davenport K; 0 or less: K = [0.4 / ln(10/z0)]².
    pub k: f64,
    /// Coherence decay along the track (horizontal, across the wind).
    pub cx: f64,
    /// Coherence decay, vertical.
    pub cz: f64,
    /// Whether to simulate the fluctuation (false: the mean wind only).
    pub turbulence: bool,
    /// Phase seed.
    pub seed: u64,
    /// Time step of the stored field, s.
    pub dt: f64,
    /// Highest simulated frequency, Hz.
    pub f_cut: f64,
    /// Spacing of the points along the car's path, m.
    pub path_spacing: f64,
    /// Wind-zone start along x, m.
    pub zone_start: f64,
    /// Wind-zone end along x, m.
    pub zone_end: f64,
    /// Pier heights p = 1..P, m.
    pub pier_heights: Vec<f64>,
    /// Pier top to girder soffit (bearing and plinth), m.
    pub bearing_height: f64,
    /// Girder depth, m.
    pub girder_depth: f64,
    /// Girder centroid (the girder axis) above the soffit, m.
    pub girder_axis: f64,
    /// Rail top above the deck top, m.
    pub rail_height: f64,
    /// Section coefficients of the structure.
    pub structure: Structure,
    /// Car-body data.
    pub car: Car,
}

/// The simulated wind over the viaduct.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Wind {
    /// The parameters it was built from.
    pub params: Params,
    /// Layout (port counts and positions).
    pub layout: Layout,
    /// All points: girder points, then pier points (pier-major), then path points.
    pub points: Vec<Point>,
    /// Number of path points.
    pub n_path: usize,
    /// Spacing of the path points, m.
    pub path_dx: f64,
    /// Davenport K used.
    pub k: f64,
    /// Target σ_u of the full Davenport spectrum, m/s.
    pub sigma_u: f64,
    /// The fluctuations.
    pub field: Field,
}

impl Params {
    /// Deck elevation (pier-top level of the piers around x, linear in between), m.
    pub fn pier_top_at(&self, layout: &Layout, x: f64) -> f64 {
        let h = &self.pier_heights;
        let s = (x / layout.span_length).clamp(0.0, (h.len() - 1) as f64);
        let i = (s.floor() as usize).min(h.len() - 2);
        let w = s - i as f64;
        h[i] + w * (h[i + 1] - h[i])
    }
    /// Height of the girder axis at x, m.
    pub fn girder_z(&self, layout: &Layout, x: f64) -> f64 {
        self.pier_top_at(layout, x) + self.bearing_height + self.girder_axis
    }
    /// Height of the car-body mass centre at x, m.
    pub fn car_z(&self, layout: &Layout, x: f64) -> f64 {
        self.pier_top_at(layout, x)
            + self.bearing_height
            + self.girder_depth
            + self.rail_height
            + self.car.h_cg
    }

    fn check(&self, layout: &Layout) -> Result<(), String> {
        self.profile.check()?;
        if self.pier_heights.len() != layout.piers() {
            return Err(format!(
                "{} pier heights for {} piers",
                self.pier_heights.len(),
                layout.piers()
            ));
        }
        for (p, h) in self.pier_heights.iter().enumerate() {
            if !(h.is_finite() && *h > 0.0) {
                return Err(format!("pier[{}].height = {h} must be > 0", p + 1));
            }
        }
        if !(self.path_spacing.is_finite() && self.path_spacing > 0.0) {
            return Err(format!("path.spacing = {} must be > 0", self.path_spacing));
        }
        if let Some(why) = self.car.invalid() {
            return Err(why);
        }
        for (name, c) in [("C_x", self.cx), ("C_z", self.cz)] {
            if !(c.is_finite() && c >= 0.0) {
                return Err(format!("{name} = {c}: a coherence decay must be >= 0"));
            }
        }
        // Equal ends are the empty zone (no wind on the car); reversed ones are a mistake.
        if self
            .zone_end
            .partial_cmp(&self.zone_start)
            .is_none_or(|o| o == std::cmp::Ordering::Less)
        {
            return Err(format!(
                "zone.end = {} must be >= zone.start = {} (equal: no wind zone)",
                self.zone_end, self.zone_start
            ));
        }
        let path = (self.zone_end - self.zone_start) / self.path_spacing;
        if path > MAX_PATH_POINTS as f64 {
            return Err(format!(
                "zone.start = {}, zone.end = {} and path.spacing = {} give {path:.0} points on \
                 the car's path, more than {MAX_PATH_POINTS}",
                self.zone_start, self.zone_end, self.path_spacing
            ));
        }
        Ok(())
    }
}

/// Most points on the car's path: the field's cost grows with the square of its points.
pub const MAX_PATH_POINTS: usize = 2000;

impl Wind {
    /// Builds the points and simulates the field over [0, duration] s.
    pub fn new(layout: &Layout, params: &Params, duration: f64) -> Result<Wind, String> {
        params.check(layout)?;
        let prof = params.profile;
        let mut points = Vec::new();
        let at = |x: f64, z: f64| Point {
            x,
            z,
            mean: prof.mean(z),
        };
        for n in 1..=layout.girder_points() {
            let x = layout.girder_x(n);
            points.push(at(x, params.girder_z(layout, x)));
        }
        for p in 1..=layout.piers() {
            for j in 1..=layout.pier_load_points {
                let z = layout.pier_point_z(j, params.pier_heights[p - 1]);
                points.push(at(layout.pier_x(p), z));
            }
        }
        let (zs, ze) = (params.zone_start, params.zone_end);
        let (n_path, path_dx) = if ze > zs {
            let k = ((ze - zs) / params.path_spacing).ceil().max(1.0) as usize;
            (k + 1, (ze - zs) / k as f64)
        } else {
            (0, 0.0)
        };
        for i in 0..n_path {
            let x = zs + i as f64 * path_dx;
            points.push(at(x, params.car_z(layout, x)));
        }
        let k = if params.k > 0.0 {
            params.k
        } else {
            davenport_k_from_z0(prof.z0)
        };
        let spectrum = Davenport {
            u10: prof.mean(10.0),
            k,
        };
        let cfg = FieldConfig {
            dt: params.dt,
            duration,
            f_cut: params.f_cut,
            seed: params.seed,
            cx: params.cx,
            cz: params.cz,
            spectrum,
        };
        let field = if params.turbulence && spectrum.u10 > 0.0 {
            simulate(&points, &cfg).map_err(|e| {
                format!(
                    "{e} (duration = {duration} s, dt = {} s, f_cut = {} Hz, path.spacing = {} m)",
                    params.dt, params.f_cut, params.path_spacing
                )
            })?
        } else {
            cfg.grid()?;
            Field::zero(points.len(), params.dt)
        };
        Ok(Wind {
            params: params.clone(),
            layout: layout.clone(),
            points,
            n_path,
            path_dx,
            k,
            sigma_u: spectrum.variance().sqrt(),
            field,
        })
    }

    /// Index of the first pier point.
    fn pier0(&self) -> usize {
        self.layout.girder_points()
    }
    /// Index of the first path point.
    fn path0(&self) -> usize {
        self.pier0() + self.layout.piers() * self.layout.pier_load_points
    }

    /// Whether time t (s, from the field's origin) lies beyond the simulated span.
    pub fn beyond_span(&self, t: f64) -> bool {
        self.params.turbulence && t > self.field.span()
    }

    /// Wind speed (mean + fluctuation) at point index j and time t, m/s.
    pub fn speed(&self, j: usize, t: f64) -> f64 {
        self.points[j].mean + self.field.at(j, self.field.locate(t))
    }

    /// Wind speed at girder load point n (1-based), m/s.
    pub fn girder_speed(&self, n: usize, t: f64) -> f64 {
        self.speed(n - 1, t)
    }

    /// Wind speed at load point j (1-based) of pier p (1-based), m/s.
    pub fn pier_speed(&self, p: usize, j: usize, t: f64) -> f64 {
        self.speed(
            self.pier0() + (p - 1) * self.layout.pier_load_points + j - 1,
            t,
        )
    }

    /// Length of girder segment n (1-based) inside the wind zone, m.
    pub fn girder_exposed(&self, n: usize) -> f64 {
        let (x, h) = (self.layout.girder_x(n), 0.5 * self.layout.girder_segment());
        ((x + h).min(self.params.zone_end) - (x - h).max(self.params.zone_start)).max(0.0)
    }

    /// Whether pier p (1-based) stands in the wind zone (its axis inside [start, end]).
    pub fn pier_exposed(&self, p: usize) -> bool {
        let x = self.layout.pier_x(p);
        x >= self.params.zone_start && x <= self.params.zone_end
    }

    /// Nodal loads of girder point n (1-based): Eq. 19 per unit length × the part of its
    /// segment inside the wind zone.
    pub fn girder_load(&self, n: usize, t: f64) -> GirderLoad {
        let g = self
            .params
            .structure
            .girder_per_length(self.girder_speed(n, t));
        let s = self.girder_exposed(n);
        GirderLoad {
            fy: g.fy * s,
            fz: g.fz * s,
            mx: g.mx * s,
        }
    }

    /// Lateral nodal force at load point j of pier p (1-based): Eq. 18 per unit height × the
    /// segment height h_p / pier_load_points, N; 0 for a pier outside the wind zone.
    pub fn pier_load(&self, p: usize, j: usize, t: f64) -> f64 {
        if !self.pier_exposed(p) {
            return 0.0;
        }
        let seg = self.params.pier_heights[p - 1] / self.layout.pier_load_points as f64;
        self.params
            .structure
            .pier_per_height(self.pier_speed(p, j, t))
            * seg
    }

    /// Wind speed at car height at track position x (linear between path points, clamped to
    /// the path's ends), m/s; 0 when the zone is empty.
    pub fn path_speed(&self, x: f64, loc: (usize, f64)) -> f64 {
        if self.n_path == 0 {
            return 0.0;
        }
        let p0 = self.path0();
        if self.n_path == 1 {
            return self.points[p0].mean + self.field.at(p0, loc);
        }
        let s = ((x - self.params.zone_start) / self.path_dx).clamp(0.0, (self.n_path - 1) as f64);
        let i = (s.floor() as usize).min(self.n_path - 2);
        let w = s - i as f64;
        let u = |k: usize| self.points[p0 + k].mean + self.field.at(p0 + k, loc);
        (1.0 - w) * u(i) + w * u(i + 1)
    }

    /// Loads on the car body whose mass centre is at x (m) moving at v (m/s), at time t.
    /// U_ref = 0 is the paper's no-wind case and gives no load: the fits' intercepts
    /// (C_F(0) = −0.106, C_M(0) = −0.334) would otherwise put a side force of about 2.4 kN on
    /// a car running at 80 km/h through still air, which symmetry forbids.
    pub fn car_load(&self, t: f64, x: f64, v: f64) -> CarLoad {
        let loc = self.field.locate(t);
        let c = self.params.car.loads(
            x,
            v,
            self.params.zone_start,
            self.params.zone_end,
            CAR_DX,
            |xs| self.path_speed(xs, loc),
        );
        if self.params.profile.u_ref == 0.0 {
            return CarLoad {
                immersed: c.immersed,
                ..CarLoad::default()
            };
        }
        c
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::declare;

    /// The FMU's default parameters, read through its own variable table.
    fn default_params(layout: &Layout) -> Params {
        let (t, vr) = declare(layout);
        vr.params(&fmi2::Values::from_table(&t)).unwrap()
    }

    #[test]
    fn mean_wind_loads_are_the_quasi_static_formulas() {
        let layout = Layout::default();
        let mut p = default_params(&layout);
        p.turbulence = false;
        let w = Wind::new(&layout, &p, 10.0).unwrap();
        let u = |z: f64| 8.0 * (z / 20.0f64).powf(0.3);
        let q = |z: f64| 0.5 * 1.225 * u(z) * u(z);
        // Girder axis at 50 + 0.3 + 1.144 m; segment 3 m.
        let zg: f64 = 51.444;
        for n in [1, 17, 30] {
            let g = w.girder_load(n, 3.3);
            let fy = q(zg) * 1.51 * 2.8 * 3.0;
            assert!((g.fy / fy - 1.0).abs() < 1e-12, "{} vs {fy}", g.fy);
            assert!((g.fz / (q(zg) * 0.9 * 9.3 * 3.0) - 1.0).abs() < 1e-12);
            let mx = (q(zg) * -0.225 * 9.3 * 9.3 - 0.256 * q(zg) * 1.51 * 2.8) * 3.0;
            assert!((g.mx / mx - 1.0).abs() < 1e-12);
        }
        // Pier nodes at 5, 15, ..., 45 m; each carries 10 m of pier. 5 m is in the log layer.
        for j in 1..=5 {
            let z = 10.0 * j as f64 - 5.0;
            let uz = if z >= 20.0 {
                u(z)
            } else {
                8.0 * z.ln() / 20f64.ln()
            };
            let f = 0.5 * 1.225 * uz * uz * 1.70 * 2.0 * 10.0;
            assert!((w.pier_load(2, j, 1.0) / f - 1.0).abs() < 1e-12);
        }
        // Car fully inside, at 80 km/h: Eq. 25 with U at 50 + 0.3 + 1.8 + 0.5 + 1.929 m.
        let uc = u(54.529);
        let v = 80.0 / 3.6;
        let c = w.car_load(2.0, 45.0, v);
        let beta = (uc / v).atan();
        // Default convention: A_ref = 10 m², C_M a yaw moment on A_ref·l_ref = 10 m² · 3 m,
        // the side force at the mass centre (no roll moment about it).
        let q0 = 0.5 * 1.225 * 10.0 * (uc * uc + v * v);
        let f0 = q0 * crate::loads::cf(beta);
        assert!((c.fy / f0 - 1.0).abs() < 1e-12);
        let mz0 = q0 * 3.0 * crate::loads::cm(beta);
        assert!((c.mz / mz0 - 1.0).abs() < 1e-12, "{} vs {mz0}", c.mz);
        assert!(c.mx.abs() < 1e-9 * f0);
        // No wind, no load (also on the structure).
        p.profile.u_ref = 0.0;
        let calm = Wind::new(&layout, &p, 10.0).unwrap();
        let c0 = calm.car_load(2.0, 45.0, v);
        assert_eq!((c0.fy, c0.fz, c0.mx, c0.mz), (0.0, 0.0, 0.0, 0.0));
        assert!((c0.immersed - 20.02).abs() < 1e-12);
        assert_eq!(calm.girder_load(5, 1.0).fy, 0.0);
    }

    #[test]
    fn deck_elevation_follows_the_piers() {
        let layout = Layout::default();
        let mut p = default_params(&layout);
        p.pier_heights = vec![50.0, 5.0, 50.0, 5.0];
        p.turbulence = false;
        let w = Wind::new(&layout, &p, 1.0).unwrap();
        // Girder point 1 at x = 1.5 m, 1/20 of span 1 from pier 1 (50 m) to pier 2 (5 m).
        let h = 50.0 - 45.0 * 1.5 / 30.0;
        assert!((w.points[0].z - (h + 0.3 + 1.144)).abs() < 1e-12);
        assert_eq!(w.points.len(), 30 + 20 + 46);
    }

    #[test]
    fn turbulent_field_statistics_at_the_viaduct_points() {
        let layout = Layout::default();
        let mut p = default_params(&layout);
        // A long record with a coarser step keeps the test fast; the statistics do not
        // depend on dt below the cut-off.
        p.dt = 0.2;
        p.f_cut = 1.0;
        let w = Wind::new(&layout, &p, 3000.0).unwrap();
        let again = Wind::new(&layout, &p, 3000.0).unwrap();
        assert!(
            w.field
                .u
                .iter()
                .zip(&again.field.u)
                .all(|(a, b)| a.to_bits() == b.to_bits())
        );
        let g = FieldConfig {
            dt: p.dt,
            duration: 3000.0,
            f_cut: p.f_cut,
            seed: 0,
            cx: 0.0,
            cz: 0.0,
            spectrum: Davenport { u10: 0.0, k: 0.0 },
        }
        .grid()
        .unwrap();
        let spec = Davenport {
            u10: p.profile.mean(10.0),
            k: w.k,
        };
        let sigma = spec.band_variance(0.0, g.bins as f64 * g.df).sqrt();
        for j in [0, 15, 29, 30, 34, 49, 50, 95] {
            let series: Vec<f64> = (0..w.field.n_t)
                .map(|i| w.speed(j, i as f64 * p.dt))
                .collect();
            let (m, s) = crate::stats::mean_std(&series);
            let target = p.profile.mean(w.points[j].z);
            assert!(
                (m - target).abs() < 0.15 * w.sigma_u,
                "point {j}: mean {m} vs U(z) {target}"
            );
            assert!(
                (s / sigma - 1.0).abs() < 0.06,
                "point {j}: std {s} vs {sigma}"
            );
        }
        // The car samples the path: at a path point it sees that point's wind exactly.
        let path0 = w.path0();
        let x = p.zone_start + 7.0 * w.path_dx;
        let loc = w.field.locate(12.34);
        assert!((w.path_speed(x, loc) - w.speed(path0 + 7, 12.34)).abs() < 1e-12);
    }

    #[test]
    fn wind_zone_bounds_the_structural_loads() {
        let layout = Layout::default();
        let mut p = default_params(&layout);
        p.turbulence = false;
        p.zone_start = 31.0;
        p.zone_end = 60.0;
        let w = Wind::new(&layout, &p, 1.0).unwrap();
        let full = p.structure.girder_per_length(w.girder_speed(11, 0.0)).fy * 3.0;
        // Segment 11 is [30, 33] m: 2 m of it inside; 10 is outside; 12 fully inside.
        assert!((w.girder_load(11, 0.0).fy / full - 2.0 / 3.0).abs() < 1e-12);
        assert_eq!(w.girder_load(10, 0.0).fy, 0.0);
        assert!((w.girder_load(12, 0.0).fy / full - 1.0).abs() < 1e-12);
        // Pier 2 (x = 30) is outside, pier 3 (x = 60) on the zone's end counts as inside.
        assert_eq!(w.pier_load(2, 3, 0.0), 0.0);
        assert!(w.pier_load(3, 3, 0.0) > 0.0);
        // The path spans the zone only.
        assert_eq!(w.n_path, 16);
    }
}
