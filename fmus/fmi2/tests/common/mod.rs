//! The test model shared by the ABI and the state-machine tests.

#![allow(dead_code)]

use fmi2::{Context, Model, ModelInfo, Value, Values, VarType, VariableTable};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// A test model: ẋ = u·gain (Euler-exact for constant u), with a counter, a string, and a
/// Boolean that makes the step panic.
#[derive(Clone, Serialize, Deserialize)]
pub struct Probe {
    pub x: f64,
    pub steps: i32,
}

pub const GAIN: u32 = 0;
pub const TUNE: u32 = 1;
pub const U: u32 = 2;
pub const BOOM: u32 = 3;
pub const LABEL: u32 = 4;
pub const X: u32 = 5;
pub const STEPS: u32 = 6;
pub const Y: u32 = 7;

impl Model for Probe {
    fn info() -> ModelInfo {
        ModelInfo {
            name: "probe",
            identifier: "probe",
            description: "test model",
            can_interpolate_inputs: true,
            variable_step: true,
            default_experiment: None,
        }
    }
    fn variables(resources: Option<&Path>) -> Result<VariableTable, String> {
        let mut t = VariableTable::new();
        t.parameter("gain", 2.0, "1", "gain");
        t.tunable("tune", 0.0, "1", "a tunable offset");
        t.input("u", 1.0, "m/s", "rate");
        t.add(fmi2::Variable {
            name: "boom".into(),
            vr: 0,
            var_type: VarType::Boolean,
            causality: fmi2::Causality::Input,
            variability: fmi2::Variability::Discrete,
            initial: None,
            start: Some(Value::Boolean(false)),
            unit: None,
            description: "panic in the next step".into(),
            depends_on: None,
            initial_depends_on: None,
            range: Default::default(),
        });
        t.parameter_value("label", Value::String("hello".into()), "", "a string");
        t.output("x", "m", "state", &[]);
        t.add(fmi2::Variable {
            name: "steps".into(),
            vr: 0,
            var_type: VarType::Integer,
            causality: fmi2::Causality::Output,
            variability: fmi2::Variability::Discrete,
            initial: Some(fmi2::Initial::Calculated),
            start: None,
            unit: None,
            description: "steps taken".into(),
            depends_on: Some(vec![]),
            initial_depends_on: Some(vec![]),
            range: Default::default(),
        });
        t.output("y", "m", "x + tune + u (feedthrough)", &[U, TUNE]);
        if resources.is_some_and(|r| r.join("extra").exists()) {
            t.parameter("extra", 0.0, "", "only with a resource file");
        }
        Ok(t)
    }
    fn instantiate(_ctx: &mut Context) -> Result<Self, String> {
        Ok(Probe { x: 0.0, steps: 0 })
    }
    fn calculate_initial(&mut self, v: &mut Values, _ctx: &mut Context) -> Result<(), String> {
        self.out(v);
        Ok(())
    }
    fn exit_initialization(&mut self, v: &mut Values, ctx: &mut Context) -> Result<(), String> {
        ctx.info("initialized");
        self.out(v);
        Ok(())
    }
    fn do_step(&mut self, v: &mut Values, _t: f64, h: f64, _c: &mut Context) -> Result<(), String> {
        if v.boolean(BOOM) {
            panic!("boom requested");
        }
        // Exact for u varying linearly: ∫ (u + u' τ) dτ.
        self.x += v.real(GAIN) * (v.real(U) * h + 0.5 * v.der(U) * h * h);
        self.steps += 1;
        v.set_real(U, v.real_at(U, h));
        self.out(v);
        Ok(())
    }
}

impl Probe {
    fn out(&self, v: &mut Values) {
        v.set_real(X, self.x);
        v.set_int(STEPS, self.steps);
        v.set_real(Y, self.x + v.real(TUNE) + v.real(U));
    }
}
