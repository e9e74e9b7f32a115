//! Time integration (Zhai's explicit two-step method with internal sub-steps), static
//! equilibrium and linearisation of the car.

use crate::car::{CAR, Car, Inputs, NDOF, WheelOut, axlebox, bogie, ws};
use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

/// The car together with its state and integrator memory (this is the FMU state).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Sim {
    /// The car model.
    pub car: Car,
    /// Displacements of the 50 DOFs from the nominal position (m, rad).
    pub q: Vec<f64>,
    /// Velocities of the 50 DOFs relative to the moving frame (m/s, rad/s).
    pub v: Vec<f64>,
    /// Accelerations of the previous sub-step (Zhai's A_{n−1}).
    pub a_prev: Vec<f64>,
    /// Whether A_{n−1} exists (the first step uses ψ = φ = 0).
    pub started: bool,
    /// Largest sub-step (s) allowed by the stiffest and most damped modes.
    pub dt_max: f64,
    /// Wheel results at the last output point.
    pub wheels: [[WheelOut; 2]; 4],
    /// Accelerations of the 50 DOFs at the last output point (m/s², rad/s²).
    pub acc: Vec<f64>,
    /// Wheel loads (N) at static equilibrium.
    pub static_p: [[f64; 2]; 4],
}

/// Zhai's parameters ψ = φ = ½ (paper Eq. 11).
const ZHAI: f64 = 0.5;

impl Sim {
    /// A car at its nominal position, at rest relative to the moving frame.
    pub fn new(car: Car) -> Sim {
        Sim {
            car,
            q: vec![0.0; NDOF],
            v: vec![0.0; NDOF],
            a_prev: vec![0.0; NDOF],
            started: false,
            dt_max: 1e-4,
            wheels: Default::default(),
            acc: vec![0.0; NDOF],
            static_p: [[0.0; 2]; 4],
        }
    }

    /// DOFs whose displacement is solved for in the static equilibrium: all but the car-body x
    /// (the whole car may roll freely along the track) and the wheelset spin angles (free
    /// rotations, whose steady *rates* are solved for instead).
    pub fn static_dofs() -> Vec<usize> {
        (0..NDOF)
            .filter(|&j| j != 6 * CAR && !(0..4).any(|k| j == 6 * ws(k) + 4))
            .collect()
    }

    /// The static part of `inp`: the rail geometry (z, y, roll) and the loads, with the rail
    /// rates set to zero. A static equilibrium is one on the rail geometry of the instant; the
    /// rates only enter the creepages of the dynamics that follow.
    pub fn static_inputs(inp: &Inputs) -> Inputs {
        let mut st = inp.clone();
        for r in st.rail.iter_mut().flatten() {
            r.vz = 0.0;
            r.vy = 0.0;
            r.vroll = 0.0;
        }
        st
    }

    /// Initial guess for the equilibrium on the rail geometry of `inp` (m, rad): every
    /// wheelset sits on its two rails (height = mean rail height minus the Hertz compression
    /// under the nominal wheel load, roll = cross level / 2b₀, lateral = mean alignment), each
    /// frame follows its two wheelsets and the car body its two frames as rigid bodies (heave,
    /// pitch, sway, yaw, roll about rail level); the axle boxes pitch with their frame. Linear
    /// in the rail geometry, and a common rail shift Δz (Δy) shifts every body by Δz (Δy).
    fn rail_guess(&self, inp: &Inputs) -> Vec<f64> {
        let car = &self.car;
        let pw = car.nominal_wheel_load();
        let comp = car.p.hertz_g * pw.powf(2.0 / 3.0);
        let b0 = car.table.b0;
        let mut q = vec![0.0; NDOF];
        // (y, z, roll) of each body's reference point
        let mut w3 = [[0.0; 3]; 4];
        for k in 0..4 {
            let [l, r] = inp.rail[k];
            w3[k] = [
                0.5 * (l.y + r.y),
                0.5 * (l.z + r.z) - comp,
                (l.z - r.z) / (2.0 * b0),
            ];
        }
        let set = |q: &mut Vec<f64>, body: usize, yzr: [f64; 3], pitch: f64, yaw: f64| {
            q[6 * body + 1] = yzr[0];
            q[6 * body + 2] = yzr[1];
            q[6 * body + 3] = yzr[2];
            q[6 * body + 4] = pitch;
            q[6 * body + 5] = yaw;
        };
        for k in 0..4 {
            set(&mut q, ws(k), w3[k], 0.0, 0.0);
        }
        // a rigid pair of lower bodies at ±l carries an upper body dh above their centres
        let follow = |a: [f64; 3], b: [f64; 3], l: f64, dh: f64| {
            let roll = 0.5 * (a[2] + b[2]);
            let yzr = [0.5 * (a[0] + b[0]) - roll * dh, 0.5 * (a[1] + b[1]), roll];
            (yzr, -(a[1] - b[1]) / (2.0 * l), (a[0] - b[0]) / (2.0 * l))
        };
        let p = &car.p;
        let mut f3 = [[0.0; 3]; 2];
        for b in 0..2 {
            let (yzr, pitch, yaw) = follow(w3[2 * b], w3[2 * b + 1], p.lw, p.h_f - p.r0);
            set(&mut q, bogie(b), yzr, pitch, yaw);
            f3[b] = yzr;
            for i in 4 * b..4 * b + 4 {
                q[axlebox(i)] = pitch;
            }
        }
        let (yzr, pitch, yaw) = follow(f3[0], f3[1], p.lc, p.h_c - p.h_f);
        set(&mut q, CAR, yzr, pitch, yaw);
        q
    }

    /// Solves the steady rolling equilibrium F(q, 0) = 0 on the rail geometry of `inp` (its
    /// rail rates are ignored, see [`Sim::static_inputs`]) by Newton's method (numerical
    /// Jacobian, backtracking line search); velocities are zero except the wheelsets' steady
    /// spin-rate corrections. Newton starts from [`Sim::rail_guess`]. Where it does not
    /// converge from there (large side forces on a soft car, bump stops engaged, large rail
    /// differences) the inputs are applied by continuation from their common part (mean rail
    /// height and alignment, which the guess translates exactly) in adaptive increments, each
    /// started from the previous solution plus the change of the guess. Returns the largest
    /// remaining residual force (N or N·m) on the solved DOFs.
    pub fn equilibrium(&mut self, inp: &Inputs) -> Result<f64, String> {
        let st = Self::static_inputs(inp);
        self.q = self.rail_guess(&st);
        self.v.fill(0.0);
        let res = match self.newton(&st) {
            Ok(r) => r,
            Err(_) => match self.continuation(&st) {
                Ok(r) => r,
                Err(e) => self
                    .relax(&st)
                    .map_err(|r| format!("{e}; dynamic relaxation: {r}"))?,
            },
        };
        // Steady rolling: every velocity is zero but the wheelsets' spin-rate corrections.
        self.started = false;
        self.update_outputs(&st);
        for k in 0..4 {
            for s in 0..2 {
                self.static_p[k][s] = self.wheels[k][s].p;
            }
        }
        // The wheelsets start with the rails' heave, sway and roll rates, so that the contact
        // is not struck at t = 0 (rolling over an irregularity, the rail under a wheel moves at
        // V dz/dx); the sprung bodies start at rest. The outputs at t = 0 are those of this
        // state under the actual inputs.
        let b0 = self.car.table.b0;
        for k in 0..4 {
            let [l, r] = inp.rail[k];
            let i0 = 6 * ws(k);
            self.v[i0 + 1] = 0.5 * (l.vy + r.vy);
            self.v[i0 + 2] = 0.5 * (l.vz + r.vz);
            self.v[i0 + 3] = (l.vz - r.vz) / (2.0 * b0);
        }
        self.update_outputs(inp);
        Ok(res)
    }

    /// Dynamic relaxation of [`Sim::equilibrium`], the last resort where Newton stalls (the
    /// contact table's C¹ interpolation has kinks in its second derivative every 0.1 mm of
    /// shift, and with the flanges near contact under a large side force Newton can cycle
    /// between them, stuck at tens of newtons): from the current state, the car's own dynamics
    /// under the static inputs with kinetic damping (all velocities but the wheelsets' spin
    /// corrections are zeroed whenever the kinetic energy passes a maximum, so the motion
    /// settles into the nearest stable equilibrium), the car body's x held; then Newton again
    /// from where it settled. Up to 10 s of pseudo-time.
    fn relax(&mut self, st: &Inputs) -> Result<f64, String> {
        let dt = self.dt_max;
        let x_body = self.q[6 * CAR];
        let spin: Vec<bool> = (0..NDOF)
            .map(|j| (0..4).any(|k| j == 6 * ws(k) + 4))
            .collect();
        let pw = self.car.nominal_wheel_load();
        let statics = Self::static_dofs();
        let mut f = vec![0.0; NDOF];
        let mut ke_prev = 0.0;
        self.started = false;
        let steps = (10.0 / dt) as usize;
        for n in 0..steps {
            self.substep(dt, st);
            self.q[6 * CAR] = x_body;
            self.v[6 * CAR] = 0.0;
            let ke: f64 = (0..NDOF)
                .filter(|&j| !spin[j])
                .map(|j| self.car.mass[j] * self.v[j] * self.v[j])
                .sum();
            if !ke.is_finite() {
                return Err("the relaxation diverged".into());
            }
            if ke < ke_prev {
                for j in (0..NDOF).filter(|&j| !spin[j]) {
                    self.v[j] = 0.0;
                }
                self.started = false;
                ke_prev = 0.0;
            } else {
                ke_prev = ke;
            }
            if n % 500 == 499 {
                self.car.forces(&self.q, &self.v, st, &mut f, None);
                let res = statics.iter().map(|&j| f[j].abs()).fold(0.0, f64::max);
                if res < 1e-3 * pw {
                    break;
                }
            }
        }
        self.started = false;
        for j in (0..NDOF).filter(|&j| !spin[j]) {
            self.v[j] = 0.0;
        }
        self.newton(st)
    }

    /// Continuation of [`Sim::equilibrium`] from the common part of the rail geometry to `st`.
    fn continuation(&mut self, st: &Inputs) -> Result<f64, String> {
        let n = 8.0;
        let (zm, ym) = st
            .rail
            .iter()
            .flatten()
            .fold((0.0, 0.0), |(z, y), r| (z + r.z / n, y + r.y / n));
        let at = |f: f64| {
            let mut part = st.clone();
            for r in part.rail.iter_mut().flatten() {
                r.z = zm + f * (r.z - zm);
                r.y = ym + f * (r.y - ym);
                r.roll *= f;
            }
            part.aero.iter_mut().for_each(|a| *a *= f);
            if let Some(x) = part.extra.as_mut() {
                x.iter_mut().for_each(|v| *v *= f);
            }
            part
        };
        let mut f = 0.0;
        let mut part = at(f);
        self.q = self.rail_guess(&part);
        self.v.fill(0.0);
        let mut res = self.newton(&part)?;
        let mut df: f64 = 1.0 / 8.0;
        while f < 1.0 {
            let f1 = (f + df).min(1.0);
            let next = at(f1);
            let (q0, v0) = (self.q.clone(), self.v.clone());
            let (g0, g1) = (self.rail_guess(&part), self.rail_guess(&next));
            for j in 0..NDOF {
                self.q[j] += g1[j] - g0[j];
            }
            match self.newton(&next) {
                Ok(r) => {
                    res = r;
                    f = f1;
                    part = next;
                    df = (2.0 * df).min(0.25);
                }
                Err(e) => {
                    self.q = q0;
                    self.v = v0;
                    df *= 0.5;
                    if df < 1.0 / 1024.0 {
                        return Err(format!("{e} (continuation stalled at {f:.4})"));
                    }
                }
            }
        }
        Ok(res)
    }

    /// Newton iterations from the current `q` and `v` (see [`Sim::equilibrium`]). Unknowns:
    /// the displacements of [`Sim::static_dofs`] and the spin rates of the four wheelsets
    /// (steady rolling: each wheelset spins so that its spin torque vanishes, which matters
    /// when its two rolling radii differ); the residuals are the forces on the same DOFs.
    /// Each step is limited to 5 mm (the scale of the Hertz compression and of real rail
    /// irregularities) and halved until the sum of squared residuals decreases.
    fn newton(&mut self, inp: &Inputs) -> Result<f64, String> {
        // (is a velocity, DOF index)
        let mut unknowns: Vec<(bool, usize)> = Self::static_dofs()
            .into_iter()
            .map(|j| (false, j))
            .collect();
        unknowns.extend((0..4).map(|k| (true, 6 * ws(k) + 4)));
        let dofs: Vec<usize> = unknowns.iter().map(|u| u.1).collect();
        let n = dofs.len();
        let pw = self.car.nominal_wheel_load();
        let mut f = vec![0.0; NDOF];
        let mut res = f64::INFINITY;
        // unknowns without stiffness of their own at the current iterate (a free wheelset's x
        // in a test configuration, the spin of a lifted wheelset)
        let mut free = vec![false; n];
        let merit = |f: &[f64], free: &[bool]| -> f64 {
            dofs.iter()
                .zip(free)
                .filter(|(_, fr)| !**fr)
                .map(|(&j, _)| f[j] * f[j])
                .sum::<f64>()
        };
        self.car.forces(&self.q, &self.v, inp, &mut f, None);
        for _ in 0..80 {
            res = dofs
                .iter()
                .zip(&free)
                .filter(|(_, fr)| !**fr)
                .map(|(&j, _)| f[j].abs())
                .fold(0.0, f64::max);
            if res < 1e-7 * pw {
                break;
            }
            let mut jac = DMatrix::<f64>::zeros(n, n);
            let mut fp = vec![0.0; NDOF];
            let mut fm = vec![0.0; NDOF];
            for (c, &(is_v, j)) in unknowns.iter().enumerate() {
                let h = 1e-8;
                let (mut qp, mut vp) = (self.q.clone(), self.v.clone());
                let x = if is_v { &mut vp } else { &mut qp };
                x[j] += h;
                self.car.forces(&qp, &vp, inp, &mut fp, None);
                let x = if is_v { &mut vp } else { &mut qp };
                x[j] -= 2.0 * h;
                self.car.forces(&qp, &vp, inp, &mut fm, None);
                for (r, &i) in dofs.iter().enumerate() {
                    jac[(r, c)] = (fp[i] - fm[i]) / (2.0 * h);
                }
            }
            // DOFs without any stiffness of their own are left where they are: they would
            // make the Jacobian singular.
            let dmax = (0..n).map(|i| jac[(i, i)].abs()).fold(0.0, f64::max);
            let mut rhs = DVector::from_iterator(n, dofs.iter().map(|&j| -f[j]));
            for c in 0..n {
                free[c] = jac[(c, c)].abs() < 1e-9 * dmax;
                if free[c] {
                    for r in 0..n {
                        jac[(r, c)] = 0.0;
                        jac[(c, r)] = 0.0;
                    }
                    jac[(c, c)] = 1.0;
                    rhs[c] = 0.0;
                }
            }
            let dq = jac
                .lu()
                .solve(&rhs)
                .ok_or("static equilibrium: singular Jacobian")?;
            let big = dq.iter().map(|x| x.abs()).fold(0.0, f64::max);
            let mut scale = if big > 5e-3 { 5e-3 / big } else { 1.0 };
            let m0 = merit(&f, &free);
            let (q0, v0) = (self.q.clone(), self.v.clone());
            for _ in 0..30 {
                for (c, &(is_v, j)) in unknowns.iter().enumerate() {
                    if is_v {
                        self.v[j] = v0[j] + scale * dq[c];
                    } else {
                        self.q[j] = q0[j] + scale * dq[c];
                    }
                }
                self.car.forces(&self.q, &self.v, inp, &mut f, None);
                let m1 = merit(&f, &free);
                if m1 < m0 {
                    break;
                }
                scale *= 0.5;
            }
        }
        if res.is_nan() || res >= 1e-5 * pw {
            return Err(format!("static equilibrium not found (residual {res:.3e})"));
        }
        Ok(res)
    }

    /// Tangent stiffness K = −∂F/∂q and damping C = −∂F/∂q̇ at the current state (central
    /// differences).
    pub fn linearise(&self, inp: &Inputs) -> (DMatrix<f64>, DMatrix<f64>) {
        let mut k = DMatrix::<f64>::zeros(NDOF, NDOF);
        let mut c = DMatrix::<f64>::zeros(NDOF, NDOF);
        let mut fp = vec![0.0; NDOF];
        let mut fm = vec![0.0; NDOF];
        let h = 1e-8;
        for j in 0..NDOF {
            let mut q = self.q.clone();
            q[j] += h;
            self.car.forces(&q, &self.v, inp, &mut fp, None);
            q[j] -= 2.0 * h;
            self.car.forces(&q, &self.v, inp, &mut fm, None);
            for i in 0..NDOF {
                k[(i, j)] = -(fp[i] - fm[i]) / (2.0 * h);
            }
            let mut v = self.v.clone();
            v[j] += h;
            self.car.forces(&self.q, &v, inp, &mut fp, None);
            v[j] -= 2.0 * h;
            self.car.forces(&self.q, &v, inp, &mut fm, None);
            for i in 0..NDOF {
                c[(i, j)] = -(fp[i] - fm[i]) / (2.0 * h);
            }
        }
        (k, c)
    }

    /// Sizes the sub-step from the spectrum of the model linearised at the current state:
    /// Zhai's method (ψ = φ = ½) needs ω Δt < 2 for the oscillatory modes (undamped) and
    /// λ Δt < 1 for the real, creep-damped ones (its velocity update is the second-order
    /// Adams–Bashforth formula); Δt = ½ / max|λ| keeps a margin of 2 on the tighter of the two.
    /// `cap` bounds the result (s).
    pub fn size_substep(&mut self, inp: &Inputs, cap: f64) -> f64 {
        let (k, c) = self.linearise(inp);
        let n = NDOF;
        let mut a = DMatrix::<f64>::zeros(2 * n, 2 * n);
        for i in 0..n {
            a[(i, n + i)] = 1.0;
            for j in 0..n {
                a[(n + i, j)] = -k[(i, j)] / self.car.mass[i];
                a[(n + i, n + j)] = -c[(i, j)] / self.car.mass[i];
            }
        }
        // Gershgorin bound as the fallback when the QR iteration does not converge.
        let gersh = (0..2 * n)
            .map(|i| (0..2 * n).map(|j| a[(i, j)].abs()).sum::<f64>())
            .fold(0.0, f64::max);
        let rho = nalgebra::linalg::Schur::try_new(a, 1e-12, 20_000)
            .map(|s| {
                s.complex_eigenvalues()
                    .iter()
                    .map(|e| e.norm())
                    .fold(0.0, f64::max)
            })
            .unwrap_or(gersh);
        self.dt_max = cap.min(0.5 / rho);
        self.dt_max
    }

    /// One Zhai sub-step of length `dt` (s) with inputs `inp`.
    pub fn substep(&mut self, dt: f64, inp: &Inputs) {
        let mut a = vec![0.0; NDOF];
        self.car.accel(&self.q, &self.v, inp, &mut a);
        let (psi, phi) = if self.started {
            (ZHAI, ZHAI)
        } else {
            (0.0, 0.0)
        };
        let dt2 = dt * dt;
        for j in 0..NDOF {
            self.q[j] += self.v[j] * dt + (0.5 + psi) * a[j] * dt2 - psi * self.a_prev[j] * dt2;
            self.v[j] += (1.0 + phi) * a[j] * dt - phi * self.a_prev[j] * dt;
        }
        self.a_prev = a;
        self.started = true;
    }

    /// Advances by `h` (s) in equal sub-steps no longer than `dt_max`; `inputs(τ)` gives the
    /// inputs at time τ after the start of the step. Updates the outputs at the end.
    pub fn step(&mut self, h: f64, inputs: &dyn Fn(f64) -> Inputs) -> usize {
        let n = (h / self.dt_max * (1.0 - 1e-12)).ceil().max(1.0) as usize;
        let dt = h / n as f64;
        for i in 0..n {
            self.substep(dt, &inputs(i as f64 * dt));
        }
        self.update_outputs(&inputs(h));
        n
    }

    /// `None` while every rigid body (car body, frames, wheelsets) stays within a physical
    /// range of its nominal running position — translations below 1 m, roll and yaw below
    /// 0.5 rad, pitch of the car body and frames below 0.5 rad (a wheelset's pitch is its spin
    /// angle, which drifts freely) — else a description of the first body beyond it. Beyond
    /// it the car has left the track (derailment, overturning) or the run has gone unstable,
    /// and no result is meaningful.
    pub fn implausible(&self) -> Option<String> {
        const NAMES: [&str; 7] = [
            "car body",
            "bogie frame 1",
            "bogie frame 2",
            "wheelset 1",
            "wheelset 2",
            "wheelset 3",
            "wheelset 4",
        ];
        for (b, name) in NAMES.iter().enumerate() {
            let d = &self.q[6 * b..6 * b + 6];
            let pitch_free = b >= 3;
            let far = d[..3].iter().any(|x| x.abs() > 1.0)
                || [3, 4, 5]
                    .iter()
                    .any(|&j| !(pitch_free && j == 4) && d[j].abs() > 0.5);
            if far {
                return Some(format!(
                    "{name} displaced by x {:.3} m, y {:.3} m, z {:.3} m, roll {:.3} rad, yaw {:.3} rad \
                     from its running position",
                    d[0], d[1], d[2], d[3], d[5]
                ));
            }
        }
        None
    }

    /// Recomputes wheel results and accelerations at the current state.
    pub fn update_outputs(&mut self, inp: &Inputs) {
        let mut f = vec![0.0; NDOF];
        self.car
            .forces(&self.q, &self.v, inp, &mut f, Some(&mut self.wheels));
        for j in 0..NDOF {
            self.acc[j] = f[j] / self.car.mass[j];
        }
    }
}
