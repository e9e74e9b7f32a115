//! Integer and Boolean connections and records: a counter's step count (Integer) and its parity
//! (Boolean) feed a receiver whose output depends on them directly, next to a Real connection
//! with linear inputs. Under every algorithm the receiver sees exact integers and booleans —
//! never an interpolated, extrapolated or accelerated blend — one step late under Jacobi, the
//! same step under Gauss–Seidel and the iterative scheme (whose IQN-ILS would otherwise mix
//! them into the secant update).

use cosim::inprocess::InProcess;
use cosim::master::{
    AccelerationKind, Algorithm, Connection, InitializationSettings, InputMode, IterationSettings,
    Kind, Master, Predictor, Settings, Slave,
};
use fmi2::{Causality, Context, Initial, Model, ModelInfo, Value, Values, VarType, Variability};
use fmi2::{Variable, VariableTable};
use serde::{Deserialize, Serialize};
use std::path::Path;

fn discrete(name: &str, ty: VarType, causality: Causality, start: Option<Value>) -> Variable {
    Variable {
        name: name.into(),
        vr: 0,
        var_type: ty,
        causality,
        variability: Variability::Discrete,
        initial: (causality == Causality::Output).then_some(Initial::Calculated),
        start,
        unit: None,
        description: String::new(),
        depends_on: (causality == Causality::Output).then(Vec::new),
        initial_depends_on: (causality == Causality::Output).then(Vec::new),
        range: Default::default(),
    }
}

/// n = steps taken (Integer), odd = n is odd (Boolean), t = end of the last step (Real).
#[derive(Clone, Serialize, Deserialize)]
struct Counter {
    n: i32,
}

const N: u32 = 0;
const ODD: u32 = 1;
const T: u32 = 2;

impl Counter {
    fn out(&self, v: &mut Values, t: f64) {
        v.set_int(N, self.n);
        v.set_boolean(ODD, self.n % 2 == 1);
        v.set_real(T, t);
    }
}

impl Model for Counter {
    fn info() -> ModelInfo {
        ModelInfo {
            name: "counter",
            identifier: "counter",
            description: "counts its steps",
            can_interpolate_inputs: false,
            variable_step: true,
            default_experiment: None,
        }
    }
    fn variables(_: Option<&Path>) -> Result<VariableTable, String> {
        let mut t = VariableTable::new();
        t.add(discrete("n", VarType::Integer, Causality::Output, None));
        t.add(discrete("odd", VarType::Boolean, Causality::Output, None));
        t.output("t", "s", "end of the last step", &[]);
        Ok(t)
    }
    fn instantiate(_: &mut Context) -> Result<Self, String> {
        Ok(Counter { n: 0 })
    }
    fn calculate_initial(&mut self, v: &mut Values, c: &mut Context) -> Result<(), String> {
        self.out(v, c.start_time);
        Ok(())
    }
    fn exit_initialization(&mut self, v: &mut Values, c: &mut Context) -> Result<(), String> {
        self.out(v, c.start_time);
        Ok(())
    }
    fn do_step(&mut self, v: &mut Values, t: f64, h: f64, _: &mut Context) -> Result<(), String> {
        self.n += 1;
        self.out(v, t + h);
        Ok(())
    }
}

/// z = m + ½ b (direct feedthrough), r_end = its Real input r at the end of the step.
#[derive(Clone, Serialize, Deserialize)]
struct Receiver;

const M: u32 = 0;
const B: u32 = 1;
const R: u32 = 2;
const Z: u32 = 3;
const R_END: u32 = 4;

impl Receiver {
    fn out(v: &mut Values, tau: f64) {
        let z = v.int(M) as f64 + if v.boolean(B) { 0.5 } else { 0.0 };
        v.set_real(Z, z);
        v.set_real(R_END, v.real_at(R, tau));
    }
}

impl Model for Receiver {
    fn info() -> ModelInfo {
        ModelInfo {
            name: "receiver",
            identifier: "receiver",
            description: "adds its discrete inputs",
            can_interpolate_inputs: true,
            variable_step: true,
            default_experiment: None,
        }
    }
    fn variables(_: Option<&Path>) -> Result<VariableTable, String> {
        let mut t = VariableTable::new();
        let m = t.add(discrete(
            "m",
            VarType::Integer,
            Causality::Input,
            Some(Value::Integer(0)),
        ));
        let b = t.add(discrete(
            "b",
            VarType::Boolean,
            Causality::Input,
            Some(Value::Boolean(false)),
        ));
        let r = t.input("r", 0.0, "s", "a Real input");
        t.output("z", "1", "m + b/2", &[m, b]);
        t.output("r_end", "s", "r at the end of the step", &[r]);
        Ok(t)
    }
    fn instantiate(_: &mut Context) -> Result<Self, String> {
        Ok(Receiver)
    }
    fn calculate_initial(&mut self, v: &mut Values, _: &mut Context) -> Result<(), String> {
        Self::out(v, 0.0);
        Ok(())
    }
    fn exit_initialization(&mut self, v: &mut Values, _: &mut Context) -> Result<(), String> {
        Self::out(v, 0.0);
        Ok(())
    }
    fn do_step(&mut self, v: &mut Values, _: f64, h: f64, _: &mut Context) -> Result<(), String> {
        Self::out(v, h);
        Ok(())
    }
}

fn settings(algorithm: Algorithm, acceleration: AccelerationKind) -> Settings {
    Settings {
        algorithm,
        start: 0.0,
        stop: 1.0,
        step: 0.1,
        inputs: InputMode::Linear,
        order: None,
        iteration: IterationSettings {
            max: 20,
            tolerance: Some(1e-12),
            relative_tolerance: Some(1e-12),
            acceleration,
            relaxation: 0.5,
            reuse: 0,
            fail_on_divergence: true,
            serial: false,
            ..IterationSettings::default()
        },
        initialization: InitializationSettings::default(),
        threads: Some(1),
        on_discard: cosim::master::OnDiscard::Error,
    }
}

/// Recorded (n, odd, z, r_end) after each step.
fn run(s: Settings) -> Vec<[f64; 4]> {
    let slaves: Vec<Box<dyn Slave>> = vec![
        Box::new(InProcess::<Counter>::new("c", None).unwrap()),
        Box::new(InProcess::<Receiver>::new("r", None).unwrap()),
    ];
    let conn = |from: (u32, &str), to: (u32, &str), kind| Connection {
        from: (0, from.0, from.1.into()),
        to: (1, to.0, to.1.into()),
        kind,
    };
    let connections = vec![
        conn((N, "n"), (M, "m"), Kind::Integer),
        conn((ODD, "odd"), (B, "b"), Kind::Boolean),
        conn((T, "t"), (R, "r"), Kind::Real),
    ];
    let record = vec![
        (0, N, "c.n".into(), Kind::Integer),
        (0, ODD, "c.odd".into(), Kind::Boolean),
        (1, Z, "r.z".into(), Kind::Real),
        (1, R_END, "r.r_end".into(), Kind::Real),
    ];
    let mut m = Master::new(slaves, connections, record, s).unwrap();
    let mut rows = Vec::new();
    m.run(|_, _, v| {
        rows.push([v[0], v[1], v[2], v[3]]);
        Ok(())
    })
    .unwrap();
    rows
}

#[test]
fn integer_and_boolean_connections_carry_exact_values() {
    // The linear predictor extrapolates Real connections only: the discrete ones start every
    // step at their accepted values.
    for (alg, acc, lag, predictor) in [
        (
            Algorithm::Jacobi,
            AccelerationKind::None,
            1,
            Predictor::Constant,
        ),
        (
            Algorithm::GaussSeidel,
            AccelerationKind::None,
            0,
            Predictor::Constant,
        ),
        (
            Algorithm::Iterative,
            AccelerationKind::IqnIls,
            0,
            Predictor::Constant,
        ),
        (
            Algorithm::Iterative,
            AccelerationKind::Aitken,
            0,
            Predictor::Constant,
        ),
        (
            Algorithm::Iterative,
            AccelerationKind::IqnIls,
            0,
            Predictor::Linear,
        ),
        (
            Algorithm::Iterative,
            AccelerationKind::None,
            0,
            Predictor::Linear,
        ),
    ] {
        let mut s = settings(alg, acc);
        s.iteration.predictor = predictor;
        let rows = run(s);
        assert_eq!(rows.len(), 11, "{alg:?}: t = 0 and ten steps");
        for (k, r) in rows.iter().enumerate() {
            let n = k as i32;
            // The records are exact integers and 0/1.
            assert_eq!(r[0], n as f64, "{alg:?} step {k}: n");
            assert_eq!(r[1], (n % 2) as f64, "{alg:?} step {k}: odd");
            // The receiver saw n (or n − 1 one step late) and its parity, exactly.
            let seen = (n - if k > 0 { lag } else { 0 }).max(0);
            let z = seen as f64 + if seen % 2 == 1 { 0.5 } else { 0.0 };
            assert_eq!(
                r[2].to_bits(),
                z.to_bits(),
                "{alg:?} step {k}: z = {}",
                r[2]
            );
            // The Real connection next to them is still interpolated: r at the end of the step
            // is the counter's time then (Gauss–Seidel, iterative) or extrapolated to it from
            // the last two values (Jacobi, exact for the linear t once there are two; the
            // first step has only t = 0).
            let r_end = if lag == 1 && k == 1 {
                0.0
            } else {
                0.1 * k as f64
            };
            assert!(
                (r[3] - r_end).abs() < 1e-12,
                "{alg:?} step {k}: r_end {}",
                r[3]
            );
        }
    }
}
