//! # oscillator — the worked example of an FMU written with `fmi2`
//!
//! A mass on a spring and damper, with a coupling spring–damper to another body:
//!
//! m ẍ + c ẋ + k x = F − F_c,  F_c = k_c (x − x_other) + c_c (v − v_other),
//!
//! where F_c is the force this body's coupling spring puts on the other body (and −F_c on this
//! one). Two instances make the two-mass benchmark of the orchestrator: A with the coupling spring,
//! B with k_c = 0 and A's F_c as its input F.
//!
//! The step is exact (to rounding) for inputs held constant or, when the host sets input
//! derivatives, varying linearly over the step: the affine ODE is integrated with the matrix
//! exponential of an augmented 4 × 4 system (see [`Propagator`]).
//!
//! Units: SI (m, s, kg, N).

use fmi2::{Context, Model, ModelInfo, Values, VariableTable};
use serde::{Deserialize, Serialize};
use std::path::Path;

fmi2::variables! {
    /// Handles of the parameters.
    pub struct ParamVars(t);
    /// The parameters.
    #[derive(Clone, Copy, PartialEq, Debug)]
    pub struct Params {
        /// Mass
        #[fmi(parameter, "m", "kg", min > 0.0)]
        pub m: f64 = 1.0,
        /// Stiffness of the spring to ground
        #[fmi(parameter, "k", "N/m", min = 0.0, max = 1e12)]
        pub k: f64 = 1.0,
        /// Damping to ground
        #[fmi(parameter, "c", "N.s/m", min = 0.0, max = 1e12)]
        pub c: f64 = 0.1,
        /// Initial position
        #[fmi(parameter, "x0", "m")]
        pub x0: f64 = 1.0,
        /// Initial velocity
        #[fmi(parameter, "v0", "m/s")]
        pub v0: f64 = 0.0,
        /// Stiffness of the coupling spring to the other body
        #[fmi(parameter, "k_c", "N/m", min = 0.0, max = 1e12)]
        pub kc: f64 = 0.0,
        /// Damping of the coupling to the other body
        #[fmi(parameter, "c_c", "N.s/m", min = 0.0, max = 1e12)]
        pub cc: f64 = 0.0,
    }
}

fmi2::variables! {
    /// Handles of the inputs and outputs; `p` the parameters they depend on at initialization.
    pub struct Ports(t, p: &ParamVars) {
        /// External force on this body
        #[fmi(input, "F", "N")]
        pub f: f64 = 0.0,
        /// Position of the other body
        #[fmi(input, "x_other", "m")]
        pub x_other: f64 = 0.0,
        /// Velocity of the other body
        #[fmi(input, "v_other", "m/s")]
        pub v_other: f64 = 0.0,
        /// Position
        #[fmi(output, "x", "m", initial = [p.x0])]
        pub x: f64,
        /// Velocity
        #[fmi(output, "v", "m/s", initial = [p.v0])]
        pub v: f64,
        /// Acceleration
        #[fmi(output, "a", "m/s2", depends = [f, x_other, v_other], initial = [p, f, x_other, v_other])]
        pub a: f64,
        /// Force of the coupling spring on the other body
        #[fmi(output, "F_c", "N", depends = [x_other, v_other], initial = [p.x0, p.v0, p.kc, p.cc, x_other, v_other])]
        pub fc: f64,
    }
}

/// Every variable of the oscillator, in declaration order.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Vars {
    /// Parameters.
    pub p: ParamVars,
    /// Inputs and outputs.
    pub io: Ports,
}

impl Vars {
    /// Declares the table and returns it with the handles.
    pub fn declare() -> (VariableTable, Vars) {
        let mut t = VariableTable::new();
        let p = ParamVars::declare(&mut t);
        let io = Ports::declare(&mut t, &p);
        (t, Vars { p, io })
    }
}

/// The oscillator's state: position, velocity, and the cached step propagator.
#[derive(Clone, Serialize, Deserialize)]
pub struct Oscillator {
    vars: Vars,
    x: f64,
    v: f64,
    #[serde(skip)]
    cache: Option<Propagator>,
}

impl Model for Oscillator {
    fn info() -> ModelInfo {
        ModelInfo {
            name: "oscillator",
            identifier: "oscillator",
            description: "Mass-spring-damper with a coupling spring-damper to another body",
            can_interpolate_inputs: true,
            variable_step: true,
            default_experiment: Some((0.0, 10.0, 1e-3)),
        }
    }

    fn variables(_resources: Option<&Path>) -> Result<VariableTable, String> {
        Ok(Vars::declare().0)
    }

    fn instantiate(_ctx: &mut Context) -> Result<Self, String> {
        Ok(Oscillator {
            vars: Vars::declare().1,
            x: 0.0,
            v: 0.0,
            cache: None,
        })
    }

    fn calculate_initial(&mut self, values: &mut Values, _ctx: &mut Context) -> Result<(), String> {
        self.x = values.get(self.vars.p.x0);
        self.v = values.get(self.vars.p.v0);
        self.write_outputs(values, 0.0)
    }

    fn do_step(
        &mut self,
        values: &mut Values,
        _t: f64,
        h: f64,
        _ctx: &mut Context,
    ) -> Result<(), String> {
        let p = self.params(values);
        let prop = match &self.cache {
            Some(c) if c.h == h && c.p == p => c,
            _ => self.cache.insert(Propagator::new(&p, h)?),
        };
        // Effective forcing g(τ) = g0 + g1 τ on m ẍ + (c + c_c) ẋ + (k + k_c) x.
        let io = &self.vars.io;
        let g0 =
            values.real(io.f) + p.kc * values.real(io.x_other) + p.cc * values.real(io.v_other);
        let g1 = values.der(io.f) + p.kc * values.der(io.x_other) + p.cc * values.der(io.v_other);
        let (x, v) = prop.apply(self.x, self.v, g0, g1);
        self.x = x;
        self.v = v;
        self.write_outputs(values, h)
    }
}

impl Oscillator {
    /// The parameters: m > 0, k, c, k_c, c_c in [0, 1e12], x0 and v0 finite, by their declared
    /// ranges (the layer refuses other values before initialization).
    fn params(&self, v: &Values) -> Params {
        self.vars.p.read(v)
    }

    /// Writes x, v, a and F_c with the inputs evaluated `tau` after the start of the step.
    fn write_outputs(&self, values: &mut Values, tau: f64) -> Result<(), String> {
        let p = self.params(values);
        let io = &self.vars.io;
        let f = values.real_at(io.f, tau);
        let fc = p.kc * (self.x - values.real_at(io.x_other, tau))
            + p.cc * (self.v - values.real_at(io.v_other, tau));
        values.set(io.x, self.x);
        values.set(io.v, self.v);
        values.set(io.a, (f - fc - p.c * self.v - p.k * self.x) / p.m);
        values.set(io.fc, fc);
        Ok(())
    }
}

/// exp(A h) of the augmented system w = (x, v, u, τ) with u̇ = 0, τ̇ = u and
/// m v̇ = −K x − C v + u + τ (K = k + k_c, C = c + c_c). Started from (0, 0, 0, 1), τ stays 1
/// and the forcing is the constant 1: columns 3 give the response to unit constant forcing.
/// Started from (0, 0, 1, 0), τ(t) = t and the forcing is 1 + t: column 2 minus column 3 gives
/// the response to unit ramp forcing. By linearity the step for g(τ) = g0 + g1 τ is exact.
#[derive(Clone, Debug)]
pub struct Propagator {
    h: f64,
    p: Params,
    e: [[f64; 4]; 4],
}

impl Propagator {
    fn new(p: &Params, h: f64) -> Result<Self, String> {
        let (kk, cc) = (p.k + p.kc, p.c + p.cc);
        let mut a = [[0.0; 4]; 4];
        a[0][1] = 1.0;
        a[1][0] = -kk / p.m;
        a[1][1] = -cc / p.m;
        a[1][2] = 1.0 / p.m;
        a[1][3] = 1.0 / p.m;
        a[3][2] = 1.0;
        Ok(Propagator {
            h,
            p: *p,
            e: expm(a, h).ok_or_else(|| {
                format!(
                    "the step matrix is not finite (m = {}, k + k_c = {kk}, c + c_c = {cc}, h = {h})",
                    p.m
                )
            })?,
        })
    }

    /// State after the step from (x, v) under forcing g0 + g1 τ, N.
    fn apply(&self, x: f64, v: f64, g0: f64, g1: f64) -> (f64, f64) {
        let e = &self.e;
        let xn = e[0][0] * x + e[0][1] * v + g0 * e[0][3] + g1 * (e[0][2] - e[0][3]);
        let vn = e[1][0] * x + e[1][1] * v + g0 * e[1][3] + g1 * (e[1][2] - e[1][3]);
        (xn, vn)
    }
}

/// Matrix exponential of A·h by scaling and squaring with a Taylor series: for ‖A h‖ / 2^s ≤
/// 1/2, 20 terms leave a truncation error below 1e-25, i.e. exact in double precision.
/// `None` when A·h is not finite (a tiny mass overflows k/m): its norm would ask for 2³¹
/// squarings, a step that never ends (both found by fuzzing).
fn expm(a: [[f64; 4]; 4], h: f64) -> Option<[[f64; 4]; 4]> {
    let norm: f64 = a
        .iter()
        .map(|r| r.iter().map(|x| (x * h).abs()).sum::<f64>())
        .fold(0.0, f64::max);
    if !norm.is_finite() {
        return None;
    }
    // For a norm above f64::MAX / 2 (a step of 1e305 s) norm / 0.5 overflows to ∞ and asked
    // for 2³¹ squarings too: then log2(norm) + 1 (at most 1025). Below, the formula is the
    // one every result so far was computed with.
    let s = if norm > 0.5 {
        let q = norm / 0.5;
        if q.is_finite() {
            q.log2().ceil() as i32
        } else {
            (norm.log2() + 1.0).ceil() as i32
        }
    } else {
        0
    };
    let scale = h / 2f64.powi(s);
    let mut b = [[0.0; 4]; 4];
    for i in 0..4 {
        for j in 0..4 {
            b[i][j] = a[i][j] * scale;
        }
    }
    let mut result = ident();
    let mut term = ident();
    for n in 1..=20 {
        term = mul(&term, &b);
        for row in term.iter_mut() {
            for x in row.iter_mut() {
                *x /= n as f64;
            }
        }
        for i in 0..4 {
            for j in 0..4 {
                result[i][j] += term[i][j];
            }
        }
    }
    for _ in 0..s {
        result = mul(&result, &result);
    }
    Some(result)
}

fn ident() -> [[f64; 4]; 4] {
    let mut m = [[0.0; 4]; 4];
    for (i, row) in m.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    m
}

fn mul(a: &[[f64; 4]; 4], b: &[[f64; 4]; 4]) -> [[f64; 4]; 4] {
    let mut c = [[0.0; 4]; 4];
    for i in 0..4 {
        for k in 0..4 {
            for j in 0..4 {
                c[i][j] += a[i][k] * b[k][j];
            }
        }
    }
    c
}
