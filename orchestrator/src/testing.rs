//! In-process reference units for tests and benchmarks of the master algorithms (no shared
//! library needed), and the closed-form solution of the two-mass benchmark.
//!
//! [`Oscillator`] is the same model as the oscillator FMU's (fmus/oscillator):
//! m ẍ + c ẋ + k x = F − F_c with F_c = k_c (x − x_other) + c_c (v − v_other) the force its
//! coupling spring puts on the other body; inputs F, x_other, v_other; outputs x, v, a, F_c.
//! SI units.

pub mod slurm;

use anyhow::{Result, bail};
use std::path::{Path, PathBuf};

use crate::master::Slave;

/// The packaged oscillator FMU for tests: `$FMU_DIR/oscillator.fmu`, else the workspace's
/// target/fmus. Panics, naming the fix, when it is missing.
pub fn oscillator_fmu() -> PathBuf {
    let dir = std::env::var_os("FMU_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../target/fmus"));
    let fmu = dir.join("oscillator.fmu");
    assert!(
        fmu.is_file(),
        "{} is missing: run `cargo xtask package` first (or set FMU_DIR)",
        fmu.display()
    );
    fmu
}

/// The system of the master-overhead benchmark (docs/bench-cosim.md): `steps` macro steps of
/// 1 ms of the oscillator FMU `osc` with `algorithm` on one thread, alone (`x` recorded) or as
/// the coupled two-mass pair (nothing recorded).
pub fn overhead_system(osc: &Path, algorithm: &str, pair: bool, steps: u64) -> String {
    let h = 1e-3;
    let stop = steps as f64 * h;
    if pair {
        format!(
            r#"{{"fmus": {{"A": {{"path": "{p}", "parameters": {{"k_c": 20, "c_c": 0.2}}}},
                        "B": {{"path": "{p}", "parameters": {{"m": 2, "k": 40, "x0": 0}}}}}},
                "connections": [{{"from": "A.F_c", "to": "B.F"}}, {{"from": "B.x", "to": "A.x_other"}},
                                {{"from": "B.v", "to": "A.v_other"}}],
                "master": {{"algorithm": "{algorithm}", "step": {h}, "stop": {stop}, "threads": 1}},
                "output": {{"variables": []}}}}"#,
            p = osc.display()
        )
    } else {
        format!(
            r#"{{"fmus": {{"A": {{"path": "{p}"}}}},
                "master": {{"algorithm": "{algorithm}", "step": {h}, "stop": {stop}, "threads": 1}},
                "output": {{"variables": ["A.x"]}}}}"#,
            p = osc.display()
        )
    }
}

/// Seconds per FMU per macro step of the master loop on [`overhead_system`] (CSV writing
/// excluded: the observer discards rows), including the oscillator's own work.
pub fn master_overhead(osc: &Path, algorithm: &str, pair: bool, steps: u64) -> Result<f64> {
    use crate::system::{Overrides, System, parse};
    let file = std::env::temp_dir().join("cosim-bench.json");
    let text = overhead_system(osc, algorithm, pair, steps);
    let spec = parse(&file, &text)?;
    let sys = System::from_spec(&file, spec, &Overrides::default())?;
    let mut master = sys.instantiate()?;
    master.initialize()?;
    let mut sink = 0.0;
    let t0 = std::time::Instant::now();
    while master.steps_taken() < steps {
        master.step()?;
        sink += master.recorded().first().copied().unwrap_or(0.0);
    }
    let dt = t0.elapsed().as_secs_f64();
    std::hint::black_box(sink);
    Ok(dt / (steps as f64 * sys.instances.len() as f64))
}

/// Value references of [`Oscillator`] (the same as the oscillator FMU's).
pub mod vr {
    /// Input: external force, N.
    pub const F: u32 = 7;
    /// Input: other body's position, m.
    pub const X_OTHER: u32 = 8;
    /// Input: other body's velocity, m/s.
    pub const V_OTHER: u32 = 9;
    /// Output: position, m.
    pub const X: u32 = 10;
    /// Output: velocity, m/s.
    pub const V: u32 = 11;
    /// Output: acceleration, m/s².
    pub const A: u32 = 12;
    /// Output: coupling force on the other body, N.
    pub const FC: u32 = 13;
}

/// Parameters of one oscillator (kg, N/m, N·s/m, m, m/s).
#[derive(Debug, Clone, Copy)]
#[allow(missing_docs)]
pub struct OscillatorParams {
    pub m: f64,
    pub k: f64,
    pub c: f64,
    pub x0: f64,
    pub v0: f64,
    pub k_c: f64,
    pub c_c: f64,
}

/// A mass–spring–damper unit integrated with RK4 (`substeps` per macro step), honouring
/// first-order input derivatives.
#[derive(Debug, Clone)]
pub struct Oscillator {
    name: String,
    p: OscillatorParams,
    x: f64,
    v: f64,
    u: [f64; 3],
    du: [f64; 3],
    saved: Option<(f64, f64)>,
    /// RK4 substeps per macro step.
    pub substeps: usize,
    /// If set, do_step fails at or after this time (to test error handling).
    pub fail_at: Option<f64>,
    /// If set, outputs become NaN at or after this time.
    pub nan_at: Option<f64>,
    time: f64,
    calls: u64,
}

impl Oscillator {
    /// A unit called `name` with parameters `p` at its initial state.
    pub fn new(name: &str, p: OscillatorParams) -> Oscillator {
        Oscillator {
            name: name.to_string(),
            p,
            x: p.x0,
            v: p.v0,
            u: [0.0; 3],
            du: [0.0; 3],
            saved: None,
            substeps: 20,
            fail_at: None,
            nan_at: None,
            time: 0.0,
            calls: 0,
        }
    }

    fn accel(&self, x: f64, v: f64, u: [f64; 3]) -> f64 {
        let p = &self.p;
        let fc = p.k_c * (x - u[1]) + p.c_c * (v - u[2]);
        (u[0] - fc - p.k * x - p.c * v) / p.m
    }
}

impl Slave for Oscillator {
    fn name(&self) -> &str {
        &self.name
    }
    fn can_get_set_state(&self) -> bool {
        true
    }
    fn can_interpolate_inputs(&self) -> bool {
        true
    }
    fn setup(&mut self, start: f64, _stop: Option<f64>) -> Result<()> {
        self.time = start;
        Ok(())
    }
    fn exit_initialization(&mut self) -> Result<()> {
        Ok(())
    }
    fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Result<()> {
        self.calls += 1;
        for (&r, &v) in vrs.iter().zip(values) {
            match r {
                vr::F..=vr::V_OTHER => {
                    self.u[(r - vr::F) as usize] = v;
                    // A new value without a derivative restarts the hold (as the FMI layer does).
                    self.du[(r - vr::F) as usize] = 0.0;
                }
                _ => bail!("{}: vr {r} is not an input", self.name),
            }
        }
        Ok(())
    }
    fn get_real(&mut self, vrs: &[u32], values: &mut [f64]) -> Result<()> {
        self.calls += 1;
        let nan = self.nan_at.is_some_and(|t| self.time >= t);
        for (&r, out) in vrs.iter().zip(values.iter_mut()) {
            let p = &self.p;
            *out = match r {
                vr::X => self.x,
                vr::V => self.v,
                vr::A => self.accel(self.x, self.v, self.u),
                vr::FC => p.k_c * (self.x - self.u[1]) + p.c_c * (self.v - self.u[2]),
                vr::F..=vr::V_OTHER => self.u[(r - vr::F) as usize],
                _ => bail!("{}: unknown vr {r}", self.name),
            };
            if nan {
                *out = f64::NAN;
            }
        }
        Ok(())
    }
    fn set_real_input_derivatives(&mut self, vrs: &[u32], der: &[f64]) -> Result<()> {
        self.calls += 1;
        for (&r, &d) in vrs.iter().zip(der) {
            match r {
                vr::F..=vr::V_OTHER => self.du[(r - vr::F) as usize] = d,
                _ => bail!("{}: vr {r} is not an input", self.name),
            }
        }
        Ok(())
    }
    fn do_step(&mut self, t: f64, h: f64) -> Result<()> {
        self.calls += 1;
        if self.fail_at.is_some_and(|tf| t >= tf) {
            bail!("{}: fmi2DoStep returned fmi2Error at t = {t} s", self.name);
        }
        let n = self.substeps.max(1);
        let dt = h / n as f64;
        let u_at = |s: f64| -> [f64; 3] {
            [
                self.u[0] + self.du[0] * s,
                self.u[1] + self.du[1] * s,
                self.u[2] + self.du[2] * s,
            ]
        };
        let (mut x, mut v) = (self.x, self.v);
        for i in 0..n {
            let s = i as f64 * dt;
            let (u0, um, u1) = (u_at(s), u_at(s + 0.5 * dt), u_at(s + dt));
            let k1x = v;
            let k1v = self.accel(x, v, u0);
            let k2x = v + 0.5 * dt * k1v;
            let k2v = self.accel(x + 0.5 * dt * k1x, v + 0.5 * dt * k1v, um);
            let k3x = v + 0.5 * dt * k2v;
            let k3v = self.accel(x + 0.5 * dt * k2x, v + 0.5 * dt * k2v, um);
            let k4x = v + dt * k3v;
            let k4v = self.accel(x + dt * k3x, v + dt * k3v, u1);
            x += dt / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x);
            v += dt / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
        }
        self.x = x;
        self.v = v;
        // Outputs after the step use the inputs at the step's end, as an interpolating FMU does.
        self.u = u_at(h);
        self.time = t + h;
        Ok(())
    }
    fn save_state(&mut self) -> Result<()> {
        self.calls += 1;
        self.saved = Some((self.x, self.v));
        Ok(())
    }
    fn restore_state(&mut self) -> Result<()> {
        self.calls += 1;
        let Some((x, v)) = self.saved else {
            bail!("{}: nothing saved", self.name)
        };
        self.x = x;
        self.v = v;
        Ok(())
    }
    fn calls(&self) -> u64 {
        self.calls
    }
}

/// A static (algebraic) unit with direct feed-through: outputs y = M u + c of its inputs u,
/// evaluated whenever they are read, in initialization mode as after it; `do_step` changes
/// nothing. Input i has value reference i, output j has [`LinearMap::OUTPUT_VR`] + j. Units are
/// those of M and c.
#[derive(Debug, Clone)]
pub struct LinearMap {
    name: String,
    m: Vec<Vec<f64>>,
    c: Vec<f64>,
    u: Vec<f64>,
    calls: u64,
}

impl LinearMap {
    /// Value reference of output 0.
    pub const OUTPUT_VR: u32 = 1000;

    /// A unit called `name` with outputs y = M u + c (M has one row per output, inputs start at
    /// 0).
    pub fn new(name: &str, m: Vec<Vec<f64>>, c: Vec<f64>) -> LinearMap {
        let n_in = m.first().map_or(0, |r| r.len());
        assert_eq!(m.len(), c.len(), "one offset per output");
        assert!(m.iter().all(|r| r.len() == n_in), "rows of equal length");
        LinearMap {
            name: name.to_string(),
            m,
            c,
            u: vec![0.0; n_in],
            calls: 0,
        }
    }
}

impl Slave for LinearMap {
    fn name(&self) -> &str {
        &self.name
    }
    fn can_get_set_state(&self) -> bool {
        true
    }
    fn can_interpolate_inputs(&self) -> bool {
        false
    }
    fn setup(&mut self, _start: f64, _stop: Option<f64>) -> Result<()> {
        Ok(())
    }
    fn exit_initialization(&mut self) -> Result<()> {
        Ok(())
    }
    fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Result<()> {
        self.calls += 1;
        for (&r, &v) in vrs.iter().zip(values) {
            match self.u.get_mut(r as usize) {
                Some(u) => *u = v,
                None => bail!("{}: vr {r} is not an input", self.name),
            }
        }
        Ok(())
    }
    fn get_real(&mut self, vrs: &[u32], values: &mut [f64]) -> Result<()> {
        self.calls += 1;
        for (&r, out) in vrs.iter().zip(values.iter_mut()) {
            let j = r.checked_sub(Self::OUTPUT_VR).map(|j| j as usize);
            *out = match j.filter(|&j| j < self.c.len()) {
                Some(j) => {
                    self.c[j]
                        + self.m[j]
                            .iter()
                            .zip(&self.u)
                            .map(|(a, b)| a * b)
                            .sum::<f64>()
                }
                None => match self.u.get(r as usize) {
                    Some(&u) => u,
                    None => bail!("{}: unknown vr {r}", self.name),
                },
            };
        }
        Ok(())
    }
    fn set_real_input_derivatives(&mut self, _vrs: &[u32], _der: &[f64]) -> Result<()> {
        bail!("{}: cannot interpolate inputs", self.name)
    }
    fn do_step(&mut self, _t: f64, _h: f64) -> Result<()> {
        self.calls += 1;
        Ok(())
    }
    fn save_state(&mut self) -> Result<()> {
        Ok(())
    }
    fn restore_state(&mut self) -> Result<()> {
        Ok(())
    }
    fn calls(&self) -> u64 {
        self.calls
    }
}

/// The two-mass benchmark: A (m₁, k₁, c₁, coupling k_c, c_c) and B (m₂, k₂, c₂).
#[derive(Debug, Clone, Copy)]
pub struct TwoMass {
    /// Body A (carries the coupling spring).
    pub a: OscillatorParams,
    /// Body B (its k_c, c_c are ignored: zero).
    pub b: OscillatorParams,
}

impl Default for TwoMass {
    /// The benchmark of examples/two_mass: m₁ = 1 kg, k₁ = 10 N/m, c₁ = 0.1 N·s/m, k_c = 20 N/m,
    /// c_c = 0.2 N·s/m, x₁(0) = 1 m; m₂ = 2 kg, k₂ = 40 N/m, c₂ = 0.2 N·s/m, x₂(0) = 0 (values
    /// chosen for the test, not physical data: natural frequencies of order 1 Hz).
    fn default() -> Self {
        TwoMass {
            a: OscillatorParams {
                m: 1.0,
                k: 10.0,
                c: 0.1,
                x0: 1.0,
                v0: 0.0,
                k_c: 20.0,
                c_c: 0.2,
            },
            b: OscillatorParams {
                m: 2.0,
                k: 40.0,
                c: 0.2,
                x0: 0.0,
                v0: 0.0,
                k_c: 0.0,
                c_c: 0.0,
            },
        }
    }
}

impl TwoMass {
    /// The benchmark as a cosim system description over the oscillator FMU at `fmu`: instances
    /// A and B with these parameters (B's coupling zero), A's coupling force into B's input F,
    /// B's position and velocity into A. `master` is the JSON of the `master` object; `output`,
    /// if given, that of the `output` object.
    pub fn system_json(&self, fmu: &Path, master: &str, output: Option<&str>) -> String {
        let (a, b) = (&self.a, &self.b);
        let output = output
            .map(|o| format!(",\n  \"output\": {o}"))
            .unwrap_or_default();
        format!(
            r#"{{
  "fmus": {{
    "A": {{"path": "{fmu}", "parameters": {{"m": {}, "k": {}, "c": {}, "x0": {}, "v0": {}, "k_c": {}, "c_c": {}}}}},
    "B": {{"path": "{fmu}", "parameters": {{"m": {}, "k": {}, "c": {}, "x0": {}, "v0": {}, "k_c": 0, "c_c": 0}}}}
  }},
  "connections": [
    {{"from": "A.F_c", "to": "B.F"}},
    {{"from": "B.x", "to": "A.x_other"}},
    {{"from": "B.v", "to": "A.v_other"}}
  ],
  "master": {master}{output}
}}"#,
            a.m,
            a.k,
            a.c,
            a.x0,
            a.v0,
            a.k_c,
            a.c_c,
            b.m,
            b.k,
            b.c,
            b.x0,
            b.v0,
            fmu = fmu.display()
        )
    }

    /// System matrix of the monolithic 2-DOF system, state [x₁, v₁, x₂, v₂].
    pub fn matrix(&self) -> [[f64; 4]; 4] {
        let (a, b) = (&self.a, &self.b);
        [
            [0.0, 1.0, 0.0, 0.0],
            [
                -(a.k + a.k_c) / a.m,
                -(a.c + a.c_c) / a.m,
                a.k_c / a.m,
                a.c_c / a.m,
            ],
            [0.0, 0.0, 0.0, 1.0],
            [
                a.k_c / b.m,
                a.c_c / b.m,
                -(b.k + a.k_c) / b.m,
                -(b.c + a.c_c) / b.m,
            ],
        ]
    }

    /// Exact state [x₁, v₁, x₂, v₂] at time t (s) from the matrix exponential.
    pub fn exact(&self, t: f64) -> [f64; 4] {
        let e = expm(self.matrix(), t);
        let y0 = [self.a.x0, self.a.v0, self.b.x0, self.b.v0];
        let mut y = [0.0; 4];
        for i in 0..4 {
            for j in 0..4 {
                y[i] += e[i][j] * y0[j];
            }
        }
        y
    }
}

fn matmul(a: &[[f64; 4]; 4], b: &[[f64; 4]; 4]) -> [[f64; 4]; 4] {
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

/// exp(A t) by scaling and squaring with a 24-term Taylor series (accurate to rounding for
/// ‖A t‖ up to a few hundred).
pub fn expm(a: [[f64; 4]; 4], t: f64) -> [[f64; 4]; 4] {
    let norm = a
        .iter()
        .map(|r| r.iter().map(|v| v.abs()).sum::<f64>())
        .fold(0.0, f64::max)
        * t.abs();
    let mut s = 0;
    while norm / 2f64.powi(s) > 0.5 {
        s += 1;
    }
    let scale = t / 2f64.powi(s);
    let mut m = a;
    for row in m.iter_mut() {
        for v in row.iter_mut() {
            *v *= scale;
        }
    }
    let mut result = [[0.0; 4]; 4];
    let mut term = [[0.0; 4]; 4];
    for i in 0..4 {
        result[i][i] = 1.0;
        term[i][i] = 1.0;
    }
    for k in 1..=24 {
        term = matmul(&term, &m);
        for row in term.iter_mut() {
            for v in row.iter_mut() {
                *v /= k as f64;
            }
        }
        for i in 0..4 {
            for j in 0..4 {
                result[i][j] += term[i][j];
            }
        }
    }
    for _ in 0..s {
        result = matmul(&result, &result);
    }
    result
}

/// A valid FMI 2.0 CS `modelDescription.xml` with `n` Real variables (a parameter, then inputs
/// and outputs alternating, each output listed in ModelStructure) and `blank` extra newlines
/// after every variable: the fixture of the parser's scaling test and benchmark.
pub fn model_description_xml(n: usize, blank: usize) -> String {
    use std::fmt::Write;
    let gap = "\n".repeat(blank);
    let mut s = String::with_capacity(n * (140 + blank) + 1000);
    s.push_str(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<fmiModelDescription fmiVersion=\"2.0\" \
         modelName=\"big\" guid=\"{big}\">\n  <CoSimulation modelIdentifier=\"big\"/>\n  \
         <TypeDefinitions><SimpleType name=\"Force\"><Real unit=\"N\"/></SimpleType></TypeDefinitions>\n  \
         <ModelVariables>\n",
    );
    let mut outputs = Vec::new();
    for i in 0..n {
        let (causality, body) = match i % 3 {
            0 => (
                "causality=\"parameter\" variability=\"fixed\"",
                "<Real start=\"1.5\"/>",
            ),
            1 => (
                "causality=\"input\"",
                "<Real declaredType=\"Force\" start=\"0\"/>",
            ),
            _ => {
                outputs.push(i + 1);
                ("causality=\"output\"", "<Real unit=\"m\"/>")
            }
        };
        let _ = writeln!(
            s,
            "    <ScalarVariable name=\"v[{i}]\" valueReference=\"{i}\" {causality}>{body}</ScalarVariable>{gap}"
        );
    }
    s.push_str("  </ModelVariables>\n  <ModelStructure>\n    <Outputs>\n");
    for o in outputs {
        let _ = writeln!(
            s,
            "      <Unknown index=\"{o}\" dependencies=\"{}\"/>",
            o - 1
        );
    }
    s.push_str("    </Outputs>\n  </ModelStructure>\n</fmiModelDescription>\n");
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn expm_matches_a_harmonic_oscillator() {
        // x'' = −ω² x: exp(A t) = [[cos ωt, sin ωt / ω], [−ω sin ωt, cos ωt]] on the first block.
        let w: f64 = 3.0;
        let mut a = [[0.0; 4]; 4];
        a[0][1] = 1.0;
        a[1][0] = -w * w;
        let t = 7.3;
        let e = expm(a, t);
        assert!((e[0][0] - (w * t).cos()).abs() < 1e-12);
        assert!((e[0][1] - (w * t).sin() / w).abs() < 1e-12);
        assert!((e[1][0] + w * (w * t).sin()).abs() < 1e-11);
        assert!((e[2][2] - 1.0).abs() < 1e-15);
    }

    #[test]
    fn single_oscillator_matches_its_free_vibration() {
        // Undamped, uncoupled: x(t) = x0 cos ωt.
        let p = OscillatorParams {
            m: 2.0,
            k: 8.0,
            c: 0.0,
            x0: 0.5,
            v0: 0.0,
            k_c: 0.0,
            c_c: 0.0,
        };
        let mut o = Oscillator::new("o", p);
        let h = 0.01;
        for n in 0..100 {
            o.do_step(n as f64 * h, h).unwrap();
        }
        let mut x = [0.0];
        o.get_real(&[vr::X], &mut x).unwrap();
        assert!(
            (x[0] - 0.5 * (2.0f64 * 1.0).cos()).abs() < 1e-10,
            "{}",
            x[0]
        );
    }
}
