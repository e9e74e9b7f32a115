//! The quasi-static reference: wheel loads, ΔP/P̄ and D of a car standing in a steady,
//! uniform crosswind on a smooth, rigid, straight track, from the static equilibrium of its car
//! body and two bogie frames on their suspensions, with the wheelsets held by the rails.
//!
//! It is the hand calculation a reviewing engineer makes ("moment balance with the lean"),
//! written out so that it can be checked against the coupled run: the same suspension layout
//! as the vehicle FMU (air springs at ±b₂ and height h_s, an anti-roll bar, lateral bump stops
//! with a clearance and a cubic law, primary springs at ±b₁ at axle height), gravity at the
//! displaced mass centres and the springs' preloads at their displaced points (the "lean" that
//! makes a real car unload its windward wheels 1.0–1.5 times as much as a rigid one), solved
//! by Newton's method for the 12 unknowns (car body and each frame: y, z, roll, yaw).
//! By default the wheelsets stay centred: their contact points are at ±b₀ from the track
//! centreline at rail level, and each wheelset's loads follow from its own moment balance about
//! that line. Where the wheelsets' positions on the rails are known (measured in a coupled run,
//! [`Wheelsets`]), [`CarData::solve_on`] takes them instead: each wheelset's lateral shift and
//! roll move its axle boxes (and so the primary springs' deflections and lines of action) and
//! its weight, and its contact points sit where the profiles put them. A centred wheelset
//! carries its load at ±b₀; one pressed 5 mm to leeward by the side force carries its share of
//! the car's weight (about 114 kN) 5 mm off the line between its contact points, which is 570
//! N·m per wheelset: 5 % of the aerodynamic rolling moment a wheelset takes at 10 m/s.
//!
//! Axes as everywhere: x along the track, z up, y to the left; the wind blows towards +y, so
//! the left (L, +y) wheels are the leeward ones.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

/// Standard gravity, m/s² (the vehicle FMU's value).
pub const G: f64 = 9.81;

/// The car's data the balance needs (SI; heights above rail top, spacings as half-distances).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CarData {
    /// Car-body mass, kg, and its mass-centre height, m.
    pub m_c: f64,
    /// Car-body mass-centre height, m.
    pub h_c: f64,
    /// Bogie-frame mass, kg, and its mass-centre height, m.
    pub m_f: f64,
    /// Bogie-frame mass-centre height, m.
    pub h_f: f64,
    /// Wheelset mass (with its axle boxes), kg.
    pub m_w: f64,
    /// Axle height (nominal rolling radius), m.
    pub r0: f64,
    /// Half the bogie-centre distance and half the wheelbase, m.
    pub l_c: f64,
    /// Half the wheelbase, m.
    pub l_w: f64,
    /// Air springs: half lateral spacing, height, stiffness per spring (x, y, z), N/m.
    pub b2: f64,
    /// Height of the air springs, m.
    pub h_s: f64,
    /// Air-spring stiffness per spring along x, y, z, N/m.
    pub k_s: [f64; 3],
    /// Anti-roll bar per bogie, N·m/rad.
    pub k_arb: f64,
    /// Lateral bump stops at the bogie centres: free clearance (m), cubic stiffness (N/m³)
    /// beyond it, height (m).
    pub bump_gap: f64,
    /// Bump-stop cubic stiffness beyond the clearance, N/m³.
    pub bump_k: f64,
    /// Bump-stop height, m.
    pub bump_h: f64,
    /// Primary springs per axle box: half lateral spacing, stiffness (x, y, z), N/m.
    pub b1: f64,
    /// Primary stiffness per axle box along x, y, z, N/m.
    pub k_p: [f64; 3],
    /// Half the lateral distance between a wheelset's two contact points, m.
    pub b0: f64,
}

/// Aerodynamic load on the car body about its mass centre (as the wind FMU gives it).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Load {
    /// Side force (+y), N.
    pub fy: f64,
    /// Lift (+z), N.
    pub fz: f64,
    /// Roll moment about +x, N·m.
    pub mx: f64,
    /// Yaw moment about +z, N·m.
    pub mz: f64,
}

/// Where the wheelsets sit on the rails (all zero: centred). Kinematics only; the balance
/// still finds every force.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Wheelsets {
    /// Lateral displacement of each wheelset's centre from the track centreline, m (+y).
    pub y: [f64; 4],
    /// Roll of each wheelset about +x, rad (positive lifts wheel L).
    pub roll: [f64; 4],
    /// Yaw of each wheelset about +z, rad: with the frame's own yaw it decides how a bogie's
    /// side force splits between its leading and trailing wheelsets.
    pub yaw: [f64; 4],
    /// Lateral shift of each contact point from its position on the centred wheelset, m (+y),
    /// [wheelset][L, R]: the contact's movement across the rail head plus the rail's own
    /// lateral displacement.
    pub contact: [[f64; 2]; 4],
}

/// The balance's result.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct QuasiStatic {
    /// Vertical wheel loads on the rails, N, [wheelset 1..4][L, R].
    pub p: [[f64; 2]; 4],
    /// The same with no aerodynamic load (the static reference of ΔP/P̄).
    pub p_static: [[f64; 2]; 4],
    /// Lateral wheelset forces on the rails (sum of both wheels), N, wheelsets 1..4.
    pub q: [f64; 4],
    /// Offload factor ΔP/P̄: the largest (P̄_st − P)/P̄_st over the wheels.
    pub offload: f64,
    /// Overturning factor D per bogie: (P_lee − P_wind)/(P_lee + P_wind) with each side's
    /// two wheel loads summed; the larger of the two bogies.
    pub overturning: f64,
    /// D of the front and the rear bogie.
    pub overturning_bogie: [f64; 2],
    /// Lateral shift (m) and roll (rad) of the car body at its mass centre, relative to the
    /// wheelsets.
    pub body_y: f64,
    /// Roll of the car body, rad (negative: towards +y).
    pub body_roll: f64,
    /// The lean factor: the windward unloading over that of a rigid car, F_y h_c / b₀ for the
    /// whole car's side force at the mass-centre height (NaN without a side force).
    pub lean_factor: f64,
    /// Newton iterations and the final residual (N or N·m).
    pub iterations: usize,
    /// Largest force or moment left in the balance, N or N·m.
    pub residual: f64,
}

// Unknowns: car body y, z, roll, yaw; frame b: y, z, roll, yaw.
const NX: usize = 12;
const CAR: usize = 0;
fn frame(b: usize) -> usize {
    4 + 4 * b
}

/// A body's translation and rotation (x, y, z) from the unknowns, the wheelsets' from their
/// given positions.
fn motion(x: &[f64], body: Body, ws: &Wheelsets) -> ([f64; 3], [f64; 3]) {
    match body {
        Body::Car => ([0.0, x[CAR], x[CAR + 1]], [x[CAR + 2], 0.0, x[CAR + 3]]),
        Body::Frame(b) => {
            let i = frame(b);
            ([0.0, x[i], x[i + 1]], [x[i + 2], 0.0, x[i + 3]])
        }
        Body::Wheelset(k) => ([0.0, ws.y[k], 0.0], [ws.roll[k], 0.0, ws.yaw[k]]),
    }
}

#[derive(Clone, Copy, PartialEq)]
enum Body {
    Car,
    Frame(usize),
    /// A wheelset held by the rails, where [`Wheelsets`] puts it.
    Wheelset(usize),
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// A primary spring's force on its wheelset: (wheelset, force, point of application).
type OnWheelset = (usize, [f64; 3], [f64; 3]);

struct Spring {
    a: Body,
    b: Body,
    /// Nominal point, m.
    p: [f64; 3],
    k: [f64; 3],
    kr: [f64; 3],
    /// Force on `a` at zero deflection, N.
    f0: [f64; 3],
}

impl CarData {
    /// x of wheelset k's centre (1 leading).
    fn x_wheelset(&self, k: usize) -> f64 {
        let xb = if k / 2 == 0 { self.l_c } else { -self.l_c };
        xb + if k.is_multiple_of(2) {
            self.l_w
        } else {
            -self.l_w
        }
    }

    fn centre(&self, body: Body) -> [f64; 3] {
        match body {
            Body::Car => [0.0, 0.0, self.h_c],
            Body::Frame(b) => [if b == 0 { self.l_c } else { -self.l_c }, 0.0, self.h_f],
            Body::Wheelset(k) => [self.x_wheelset(k), 0.0, self.r0],
        }
    }

    fn springs(&self) -> Vec<Spring> {
        let mut v = Vec::new();
        let xs = [self.l_c, -self.l_c];
        for (b, &xb) in xs.iter().enumerate() {
            for sy in [1.0, -1.0] {
                v.push(Spring {
                    a: Body::Car,
                    b: Body::Frame(b),
                    p: [xb, sy * self.b2, self.h_s],
                    k: self.k_s,
                    kr: [0.0; 3],
                    f0: [0.0, 0.0, self.m_c * G / 4.0],
                });
            }
            v.push(Spring {
                a: Body::Car,
                b: Body::Frame(b),
                p: [xb, 0.0, self.h_s],
                k: [0.0; 3],
                kr: [self.k_arb, 0.0, 0.0],
                f0: [0.0; 3],
            });
        }
        let f_pri = (self.m_c / 8.0 + self.m_f / 4.0) * G;
        for k in 0..4 {
            for sy in [1.0, -1.0] {
                v.push(Spring {
                    a: Body::Frame(k / 2),
                    b: Body::Wheelset(k),
                    p: [self.x_wheelset(k), sy * self.b1, self.r0],
                    k: self.k_p,
                    kr: [0.0; 3],
                    f0: [0.0, 0.0, f_pri],
                });
            }
        }
        v
    }

    /// Residual forces on the unknowns' bodies, and the forces each primary spring puts on
    /// its wheelset (force, point of application).
    fn residual(&self, x: &[f64], load: &Load, ws: &Wheelsets) -> (Vec<f64>, Vec<OnWheelset>) {
        let mut r = vec![0.0; NX];
        let mut on_wheelsets = Vec::new();
        // Generalized force of a force f at point `at` plus moment m on a body.
        let add = |r: &mut Vec<f64>, body: Body, f: [f64; 3], at: [f64; 3], m: [f64; 3]| {
            if let Body::Wheelset(_) = body {
                return;
            }
            let (u, _) = motion(x, body, ws);
            let c = self.centre(body);
            let g = [c[0] + u[0], c[1] + u[1], c[2] + u[2]];
            let mm = cross([at[0] - g[0], at[1] - g[1], at[2] - g[2]], f);
            match body {
                Body::Car => {
                    r[CAR] += f[1];
                    r[CAR + 1] += f[2];
                    r[CAR + 2] += mm[0] + m[0];
                    r[CAR + 3] += mm[2] + m[2];
                }
                Body::Frame(b) => {
                    let i = frame(b);
                    r[i] += f[1];
                    r[i + 1] += f[2];
                    r[i + 2] += mm[0] + m[0];
                    r[i + 3] += mm[2] + m[2];
                }
                Body::Wheelset(_) => {}
            }
        };
        let point = |body: Body, p: [f64; 3]| {
            let (u, th) = motion(x, body, ws);
            let c = self.centre(body);
            let d = cross(th, [p[0] - c[0], p[1] - c[1], p[2] - c[2]]);
            [u[0] + d[0], u[1] + d[1], u[2] + d[2]]
        };
        for s in self.springs() {
            let ua = point(s.a, s.p);
            let ub = point(s.b, s.p);
            let (_, ra) = motion(x, s.a, ws);
            let (_, rb) = motion(x, s.b, ws);
            let mut f = s.f0;
            let mut m = [0.0; 3];
            for j in 0..3 {
                f[j] -= s.k[j] * (ua[j] - ub[j]);
                m[j] = -s.kr[j] * (ra[j] - rb[j]);
            }
            let at = [
                s.p[0] + 0.5 * (ua[0] + ub[0]),
                s.p[1] + 0.5 * (ua[1] + ub[1]),
                s.p[2] + 0.5 * (ua[2] + ub[2]),
            ];
            add(&mut r, s.a, f, at, m);
            add(
                &mut r,
                s.b,
                [-f[0], -f[1], -f[2]],
                at,
                [-m[0], -m[1], -m[2]],
            );
            if let Body::Wheelset(k) = s.b {
                on_wheelsets.push((k, [-f[0], -f[1], -f[2]], at));
            }
        }
        // Bump stops: free within the clearance, cubic beyond, at the shared midpoint.
        for b in 0..2 {
            let xb = if b == 0 { self.l_c } else { -self.l_c };
            let pt = [xb, 0.0, self.bump_h];
            let ua = point(Body::Car, pt);
            let ub = point(Body::Frame(b), pt);
            let d = ua[1] - ub[1];
            let over = d.abs() - self.bump_gap;
            if over > 0.0 {
                let fy = -d.signum() * self.bump_k * over * over * over;
                let at = [
                    pt[0] + 0.5 * (ua[0] + ub[0]),
                    pt[1] + 0.5 * (ua[1] + ub[1]),
                    pt[2] + 0.5 * (ua[2] + ub[2]),
                ];
                add(&mut r, Body::Car, [0.0, fy, 0.0], at, [0.0; 3]);
                add(&mut r, Body::Frame(b), [0.0, -fy, 0.0], at, [0.0; 3]);
            }
        }
        // Gravity at the mass centres, the aerodynamic load at the car body's.
        r[CAR + 1] -= self.m_c * G;
        for b in 0..2 {
            r[frame(b) + 1] -= self.m_f * G;
        }
        let (uc, _) = motion(x, Body::Car, ws);
        let gc = [uc[0], uc[1], self.h_c + uc[2]];
        add(
            &mut r,
            Body::Car,
            [0.0, load.fy, load.fz],
            gc,
            [load.mx, 0.0, load.mz],
        );
        (r, on_wheelsets)
    }

    fn solve_x(&self, load: &Load, ws: &Wheelsets) -> Result<(Vec<f64>, usize, f64), String> {
        let mut x = vec![0.0; NX];
        let scale = self.m_c * G;
        for it in 0..100 {
            let (r, _) = self.residual(&x, load, ws);
            let norm = r.iter().fold(0.0f64, |a, v| a.max(v.abs()));
            if norm < 1e-9 * scale {
                return Ok((x, it, norm));
            }
            // Jacobian by central differences (the residual is piecewise smooth: the bump
            // stop's cubic has a continuous slope at the clearance).
            let mut jac = DMatrix::<f64>::zeros(NX, NX);
            for j in 0..NX {
                let h = 1e-7;
                let mut xp = x.clone();
                let mut xm = x.clone();
                xp[j] += h;
                xm[j] -= h;
                let (rp, _) = self.residual(&xp, load, ws);
                let (rm, _) = self.residual(&xm, load, ws);
                for i in 0..NX {
                    jac[(i, j)] = (rp[i] - rm[i]) / (2.0 * h);
                }
            }
            let dx = jac
                .lu()
                .solve(&DVector::from_vec(r.iter().map(|v| -v).collect()))
                .ok_or("the suspension has no static equilibrium (singular stiffness)")?;
            for j in 0..NX {
                x[j] += dx[j];
            }
        }
        Err("the quasi-static balance did not converge in 100 Newton steps".into())
    }

    /// Wheel loads [wheelset][L, R] and lateral forces per wheelset on the rails at state x.
    fn wheel_loads(&self, x: &[f64], load: &Load, ws: &Wheelsets) -> ([[f64; 2]; 4], [f64; 4]) {
        let (_, on) = self.residual(x, load, ws);
        let mut p = [[0.0; 2]; 4];
        let mut q = [0.0; 4];
        for k in 0..4 {
            // The wheelset's balance about the track centreline at rail level, its weight at
            // its displaced centre, its contact points at y_L = b₀ + s_L and y_R = −b₀ + s_R:
            // vertical sum and moment give both wheel loads (the lateral contact forces act
            // at rail level and have no arm).
            let (mut fz, mut mx, mut fy) = (self.m_w * G, -ws.y[k] * self.m_w * G, 0.0);
            for (_, f, at) in on.iter().filter(|(w, _, _)| *w == k) {
                fz -= f[2];
                fy += f[1];
                mx += at[1] * f[2] - at[2] * f[1];
            }
            // P_L + P_R = fz (pressing down); P_L y_L + P_R y_R = −mx.
            let (y_l, y_r) = (self.b0 + ws.contact[k][0], -self.b0 + ws.contact[k][1]);
            let p_l = (-mx - fz * y_r) / (y_l - y_r);
            p[k] = [p_l, fz - p_l];
            q[k] = fy;
        }
        (p, q)
    }

    /// The balance under `load`, every wheelset centred.
    pub fn solve(&self, load: &Load) -> Result<QuasiStatic, String> {
        self.solve_on(load, &Wheelsets::default())
    }

    /// The balance under `load` with the wheelsets where `ws` puts them (the static reference
    /// P̄ of ΔP/P̄ is still that of the centred car with no load).
    pub fn solve_on(&self, load: &Load, ws: &Wheelsets) -> Result<QuasiStatic, String> {
        let centred = Wheelsets::default();
        let (x0, _, _) = self.solve_x(&Load::default(), &centred)?;
        let (p_static, _) = self.wheel_loads(&x0, &Load::default(), &centred);
        let (x, iterations, residual) = self.solve_x(load, ws)?;
        let (p, q) = self.wheel_loads(&x, load, ws);
        let mut offload = f64::NEG_INFINITY;
        for k in 0..4 {
            let mean = 0.5 * (p_static[k][0] + p_static[k][1]);
            for ps in p[k] {
                offload = offload.max((mean - ps) / mean);
            }
        }
        let mut d = [0.0; 2];
        for (b, db) in d.iter_mut().enumerate() {
            let lee = p[2 * b][0] + p[2 * b + 1][0];
            let wind = p[2 * b][1] + p[2 * b + 1][1];
            *db = (lee - wind) / (lee + wind);
        }
        let total_dp: f64 = (0..4).map(|k| p[k][0] - p[k][1]).sum();
        let rigid = load.fy * self.h_c / self.b0;
        Ok(QuasiStatic {
            p,
            p_static,
            q,
            offload,
            overturning: d[0].max(d[1]),
            overturning_bogie: d,
            body_y: x[CAR],
            body_roll: x[CAR + 2],
            lean_factor: if load.fy != 0.0 {
                total_dp / rigid
            } else {
                f64::NAN
            },
            iterations,
            residual,
        })
    }
}

/// The car of a system description: the vehicle instance's parameter set and overrides, as
/// the vehicle FMU applies them (an override replaces the set's value).
pub fn car_of(spec: &cosim::system::SystemFile, vehicle: &str) -> Result<CarData, String> {
    use cosim::system::ParamValue;
    use vehicle::params::{PARAMS, VehicleParams};
    let inst = spec
        .fmus
        .get(vehicle)
        .ok_or_else(|| format!("no instance `{vehicle}` in the system"))?;
    let set = match inst.parameters.get("parameter_set") {
        Some(ParamValue::String(s)) => s.clone(),
        Some(other) => {
            // As written in the system's JSON, not as Rust's debug form (`Number(1.0)`).
            let shown = serde_json::to_string(other).unwrap_or_default();
            return Err(format!("{vehicle}.parameter_set = {shown} is not a string"));
        }
        None => "b-type".into(),
    };
    let mut p = VehicleParams::by_name(&set)?;
    for info in PARAMS {
        if let Some(v) = inst.parameters.get(info.name) {
            let ParamValue::Number(x) = v else {
                return Err(format!("{vehicle}.{} is not a number", info.name));
            };
            *p.get_mut(info.name).expect("a listed parameter") = *x;
        }
    }
    Ok(CarData {
        m_c: p.m_c,
        h_c: p.h_c,
        m_f: p.m_f,
        h_f: p.h_f,
        m_w: p.m_w,
        r0: p.r0,
        l_c: p.lc,
        l_w: p.lw,
        b2: p.b2,
        h_s: p.h_s,
        k_s: [p.ksx, p.ksy, p.ksz],
        k_arb: p.k_arb,
        bump_gap: p.bump_gap,
        bump_k: p.bump_k,
        bump_h: p.bump_h,
        b1: p.b1,
        k_p: [p.kpx, p.kpy, p.kpz],
        // The centred wheelset's contact points: the tape circles, 70 mm outside the wheels'
        // back faces (EN 13715), half the back-to-back distance from the centreline.
        b0: 0.5 * p.back_to_back + 0.070,
    })
}

/// The steady aerodynamic load on the car body fully inside the wind zone, from the system's
/// own wind FMU: the wind instance alone, with its parameters, turbulence off, the car centred
/// in the zone at the vehicle's speed, read at t = 0 after initialization.
pub fn steady_load(
    file: &std::path::Path,
    spec: &cosim::system::SystemFile,
    wind: &str,
    speed: f64,
) -> anyhow::Result<Load> {
    use anyhow::Context;
    use cosim::system::{Overrides, ParamValue, System};
    let mut one = spec.clone();
    one.fmus.retain(|name, _| name == wind);
    let w = one
        .fmus
        .get_mut(wind)
        .ok_or_else(|| anyhow::anyhow!("no instance `{wind}` in {}", file.display()))?;
    let num = |k: &str, default: f64| match w.parameters.get(k) {
        Some(ParamValue::Number(v)) => *v,
        _ => default,
    };
    // The zone's default end is the bridge's end (90 m for the paper's layout).
    let (zs, ze) = (num("zone.start", 0.0), num("zone.end", 90.0));
    w.parameters
        .insert("turbulence".into(), ParamValue::Bool(false));
    w.parameters
        .insert("car.x".into(), ParamValue::Number(0.5 * (zs + ze)));
    w.parameters
        .insert("car.v".into(), ParamValue::Number(speed));
    one.connections.clear();
    one.output = Some(
        serde_json::from_value(serde_json::json!({
            "variables": [format!("{wind}.car.Fy"), format!("{wind}.car.Fz"),
                          format!("{wind}.car.Mx"), format!("{wind}.car.Mz")]
        }))
        .context("output block")?,
    );
    one.master.algorithm = cosim::master::Algorithm::Jacobi;
    one.master.iteration = None;
    one.master.order = None;
    one.master.initialization = None;
    let system = System::from_spec(
        file,
        one,
        &Overrides {
            stop: Some(1e-3),
            step: Some(1e-3),
            output: None,
            preload: vec![],
            quiet_fmu_log: true,
        },
    )?;
    // The first row in memory: no file is written.
    let mut series = cosim::observe::Series::new();
    cosim::run::run_observed(&system, false, &mut [&mut series])?;
    let t = crate::results::Table::from_series(&series);
    let first = |q: &str| -> anyhow::Result<f64> {
        let name = format!("{wind}.car.{q}");
        t.col(&name)
            .and_then(|c| c.first().copied())
            .ok_or_else(|| anyhow::anyhow!("the wind run recorded no {name}"))
    };
    Ok(Load {
        fy: first("Fy")?,
        fz: first("Fz")?,
        mx: first("Mx")?,
        mz: first("Mz")?,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The Hangzhou B-type trailer as the vehicle FMU's `b-type` set has it.
    pub(super) fn b_type() -> CarData {
        CarData {
            m_c: 35800.0,
            h_c: 1.929,
            m_f: 2560.0,
            h_f: 0.6,
            m_w: 1420.0,
            r0: 0.42,
            l_c: 6.3,
            l_w: 1.15,
            b2: 1.0,
            h_s: 0.8275,
            k_s: [0.21e6, 0.16e6, 0.43e6],
            k_arb: 0.94e6,
            bump_gap: 0.025,
            bump_k: 4.0e9,
            bump_h: 0.65,
            b1: 1.0,
            k_p: [6.6e6, 5.2e6, 1.7e6],
            b0: 0.75,
        }
    }

    #[test]
    fn without_wind_every_wheel_carries_an_eighth_of_the_weight() {
        let c = b_type();
        let r = c.solve(&Load::default()).unwrap();
        let w = (c.m_c + 2.0 * c.m_f + 4.0 * c.m_w) * G;
        for k in 0..4 {
            for s in 0..2 {
                assert!((r.p[k][s] / (w / 8.0) - 1.0).abs() < 1e-12, "{:?}", r.p);
            }
        }
        assert!(r.offload.abs() < 1e-12 && r.overturning.abs() < 1e-12);
    }

    /// Wheelsets and contact points all shifted by the same δ with no load: the car on them is
    /// a rigid translation, so the balance must put car body and frames at δ and give the
    /// centred loads exactly.
    #[test]
    fn a_rigid_lateral_translation_changes_no_wheel_load() {
        let c = b_type();
        let d = 4e-3;
        let ws = Wheelsets {
            y: [d; 4],
            roll: [0.0; 4],
            yaw: [0.0; 4],
            contact: [[d; 2]; 4],
        };
        let r = c.solve_on(&Load::default(), &ws).unwrap();
        for k in 0..4 {
            for s in 0..2 {
                assert!(
                    (r.p[k][s] - r.p_static[k][s]).abs() < 1e-6 * r.p_static[k][s],
                    "{k} {s}: {} vs {}",
                    r.p[k][s],
                    r.p_static[k][s]
                );
            }
        }
        assert!((r.body_y - d).abs() < 1e-9, "{}", r.body_y);
    }

    /// With shifted and rolled wheelsets the whole car still balances its moment about the
    /// track centreline at rail level, the contact points where they are:
    /// Σ (P_L y_L + P_R y_R) = F_y (h_c + z_c) − M_x − y_c F_z + g Σ m y (wheelsets included).
    #[test]
    fn shifted_wheelsets_keep_the_whole_car_moment_balance() {
        let c = b_type();
        let load = Load {
            fy: 30e3,
            fz: 5e3,
            mx: 4e3,
            mz: 20e3,
        };
        let ws = Wheelsets {
            y: [2e-3, 6e-3, 1e-3, 5e-3],
            roll: [1e-4, -2e-4, 0.0, 3e-4],
            yaw: [2e-4, -1e-4, 3e-4, 0.0],
            contact: [[1e-3, -2e-3], [-8e-3, 3e-3], [0.0, 1e-3], [-6e-3, 2e-3]],
        };
        let r = c.solve_on(&load, &ws).unwrap();
        let x = c.solve_x(&load, &ws).unwrap().0;
        let (yc, yf) = (x[CAR], [x[frame(0)], x[frame(1)]]);
        let lean = G * (c.m_c * yc + c.m_f * (yf[0] + yf[1]) + c.m_w * ws.y.iter().sum::<f64>());
        let moment: f64 = (0..4)
            .map(|k| r.p[k][0] * (c.b0 + ws.contact[k][0]) + r.p[k][1] * (-c.b0 + ws.contact[k][1]))
            .sum();
        let expect = load.fy * (c.h_c + x[CAR + 1]) - load.mx - yc * load.fz + lean;
        assert!(
            (moment - expect).abs() < 1e-6 * expect,
            "{moment} vs {expect}"
        );
        // And the shifted wheelsets change the loads (else the test above proves nothing).
        let centred = c.solve(&load).unwrap();
        assert!((r.p[1][1] - centred.p[1][1]).abs() > 100.0);
    }

    /// The whole car's moment balance about the track centreline at rail level, which holds
    /// whatever the suspension does: Σ b₀ (P_L − P_R) = F_y h_c + M_x + Σ m g y (the lean), and
    /// ΣP = W − F_z, ΣQ = F_y.
    #[test]
    fn the_whole_car_balances_its_moment_about_the_rail_level_centreline() {
        let c = b_type();
        let load = Load {
            fy: 30e3,
            fz: 5e3,
            mx: 4e3,
            mz: 20e3,
        };
        let r = c.solve(&load).unwrap();
        let w = (c.m_c + 2.0 * c.m_f + 4.0 * c.m_w) * G;
        let sum_p: f64 = r.p.iter().map(|p| p[0] + p[1]).sum();
        assert!((sum_p - (w - load.fz)).abs() < 1e-6 * w, "{sum_p}");
        let sum_q: f64 = r.q.iter().sum();
        assert!((sum_q - load.fy).abs() < 1e-6 * load.fy, "{sum_q}");
        let x = c.solve_x(&load, &Wheelsets::default()).unwrap().0;
        let (yc, yf) = (x[CAR], [x[frame(0)], x[frame(1)]]);
        let lean = c.m_c * G * yc + c.m_f * G * (yf[0] + yf[1]);
        let moment: f64 = r.p.iter().map(|p| c.b0 * (p[0] - p[1])).sum();
        // F_y at the displaced mass centre rolls the car towards +y; a positive M_x (about
        // +x) and the lift at the shifted centre roll it back.
        let expect = load.fy * (c.h_c + x[CAR + 1]) - load.mx - yc * load.fz + lean;
        assert!(
            (moment - expect).abs() < 1e-6 * expect,
            "{moment} vs {expect}"
        );
        // The car leans downwind (+y) and rolls towards it (negative roll about +x).
        assert!(yc > 0.0 && x[CAR + 2] < 0.0);
        // A real car unloads its windward wheels more than a rigid one.
        assert!(
            r.lean_factor > 1.0 && r.lean_factor < 2.0,
            "{}",
            r.lean_factor
        );
        // The yaw moment shifts side force to the front bogie: it overturns more.
        assert!(r.overturning_bogie[0] > r.overturning_bogie[1]);
    }

    /// A rigid suspension gives the rigid car: ΔP = F_y h_c / b₀ shared by the wheelsets.
    #[test]
    fn a_stiff_car_is_the_rigid_body_balance() {
        let mut c = b_type();
        c.k_s = [1e12; 3];
        c.k_p = [1e12; 3];
        c.k_arb = 1e14;
        let fy = 20e3;
        let r = c
            .solve(&Load {
                fy,
                ..Load::default()
            })
            .unwrap();
        assert!((r.lean_factor - 1.0).abs() < 1e-6, "{}", r.lean_factor);
        let w = (c.m_c + 2.0 * c.m_f + 4.0 * c.m_w) * G;
        let d = fy * c.h_c / (c.b0 * w);
        assert!(
            (r.overturning - d).abs() < 1e-6 * d,
            "{} vs {d}",
            r.overturning
        );
    }
}
