//! A model of the `fmi2` export layer run in this process: [`InProcess`] implements [`Slave`] by
//! calling the [`fmi2::Model`] trait directly, with no shared library, no `dlopen` and no C ABI
//! in between.
//!
//! Why it exists:
//! - **The ABI adds nothing.** An FMU built with `fmi2::export_fmu!` and the same model driven
//!   in-process must give the same numbers, bit for bit, under the same master algorithm
//!   (safety/tests/inprocess.rs runs wind, vehicle, track and bridge both ways). A difference
//!   would mean that the C boundary, the packaging (resources, GUID, layout) or the state
//!   handling changes the physics.
//! - **Debugging a model without `dlopen`.** A debugger, a profiler, `dbg!` or a panic
//!   backtrace see the model's own frames; [`InProcess::model`] and [`InProcess::values`] show
//!   its state and every variable between steps.
//!
//! To be comparable it drives the model through the same state machine the exported FMU runs,
//! [`fmi2::machine::Machine`] (the C entry points of `fmus/fmi2/src/abi.rs` are a thin layer
//! of pointer handling around it), so every check and every transition is the FMU's own:
//! - `new` is `fmi2Instantiate`: [`fmi2::Model::variables`] with the resources folder,
//!   [`fmi2::Values::from_table`] (start values), [`fmi2::Model::instantiate`]; parameters are
//!   then written into the values with the checks of `fmi2Set*` ([`fmi2::Variable::settable_in`]
//!   the phase, the type, all-or-nothing), each set marking the outputs stale;
//! - `setup` is `fmi2SetupExperiment` (tolerance undefined, as [`crate::fmu::Instance`] calls
//!   it) and `fmi2EnterInitializationMode`; a get in initialization mode first runs
//!   [`fmi2::Model::calculate_initial`] when something was set since the last one;
//!   `exit_initialization` runs [`fmi2::Model::exit_initialization`];
//! - input derivatives hold for the next step only and are cleared after a successful one;
//! - `do_step` checks the step size, the communication point against the end of the last step
//!   (unless a state was just restored) and the stop time with the ABI's tolerance, then calls
//!   [`fmi2::Model::do_step`]; a failed step puts the unit in the error state;
//! - `save_state` / `restore_state` take the same [`fmi2::machine::Snapshot`] that
//!   `fmi2GetFMUstate` / `fmi2SetFMUstate` take: the model (`Clone`, large data shared behind
//!   `Arc`), its values, the time and the state machine, so a rollback of the iterative scheme
//!   restores exactly what the FMU restores;
//! - a panic in the model becomes a fatal error of this unit, as it becomes `fmi2Fatal`.
//!
//! Limits: it runs the model as compiled into *this* binary, so it equals a packaged FMU only
//! when both were built from the same sources (the GUID check of [`InProcess::for_fmu`] catches
//! a changed interface, not changed numerics: re-run `cargo xtask package` after editing a
//! model); models share the process with the host (statics, caches, a crash); only the
//! Co-Simulation calls the master uses exist (no `fmi2Reset`, no serialized states, no
//! directional derivatives); log messages other than errors are dropped unless
//! [`InProcess::set_logging`] is on, as an FMU instantiated with `loggingOn = false` drops them.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::Path;
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::{Result, anyhow, bail};
use fmi2::machine::{Machine, Outcome, Refusal, Snapshot, State, panic_message};
use fmi2::{Level, Model, Value, Values, VarType, VariableTable, Vr};

use crate::fmi::{Fmi2Status, LogLine, LogSink};
use crate::fmu::Fmu;
use crate::master::Slave;
use crate::system::{ParameterSetting, TypedValue};

/// A [`fmi2::Model`] driven in-process with the semantics of its exported FMU (module doc).
pub struct InProcess<M: Model> {
    machine: Machine<M>,
    saved: Option<Snapshot<M>>,
    log: Arc<LogSink>,
    logging: bool,
    terminated: bool,
    calls: u64,
    step_time: Duration,
}

/// Appends the recent log lines to an error message, as [`crate::fmu::FmuError`] does.
fn with_log(msg: String, lines: &[LogLine]) -> String {
    let mut s = msg;
    if !lines.is_empty() {
        s.push_str("\n  model log:");
        for l in lines {
            s.push_str("\n    ");
            s.push_str(&l.to_string());
        }
    }
    s
}

fn push_line(log: &LogSink, logging: bool, instance: &str, level: Level, msg: &str) {
    let (status, category) = match level {
        Level::Info => (Fmi2Status::Ok, "logEvents"),
        Level::Warning => (Fmi2Status::Warning, "logStatusWarning"),
        Level::Error => (Fmi2Status::Error, "logStatusError"),
    };
    // As the ABI's logger with loggingOn = false: errors always pass, the rest only when on.
    if level == Level::Error || logging {
        log.push(LogLine {
            instance: instance.to_string(),
            status,
            category: category.to_string(),
            message: msg.to_string(),
        });
    }
}

impl<M: Model> InProcess<M> {
    /// `fmi2Instantiate`: the variable table for `resources` (the folder holding `layout.json`
    /// where the model reads one), start values, and [`fmi2::Model::instantiate`].
    pub fn new(name: &str, resources: Option<&Path>) -> Result<Self> {
        let log = LogSink::new(Some(Fmi2Status::Warning));
        let mut sink = |level: Level, msg: &str| push_line(&log, false, name, level, msg);
        let machine = catch_unwind(AssertUnwindSafe(|| {
            Machine::<M>::instantiate(name, resources, None, &mut sink)
        }));
        let machine = match machine {
            Ok(Ok(m)) => m,
            Ok(Err(e)) => bail!("{name}: fmi2Instantiate (in-process): {e}"),
            Err(p) => bail!(
                "{name}: fmi2Instantiate (in-process): internal error (panic): {}",
                panic_message(&p)
            ),
        };
        Ok(InProcess {
            machine,
            saved: None,
            log,
            logging: false,
            terminated: false,
            calls: 0,
            step_time: Duration::ZERO,
        })
    }

    /// The in-process twin of `fmu`'s instance `name` as [`crate::system::System::instantiate`]
    /// makes it: instantiated with the FMU's extracted resources folder (decoded from the same
    /// URI the FMU gets), checked to have the FMU's GUID (same variables, value references,
    /// types and capabilities), and with `parameters` set by name in their order.
    pub fn for_fmu(name: &str, fmu: &Fmu, parameters: &[ParameterSetting]) -> Result<Self> {
        let resources = fmi2::resource_path(&fmu.resource_uri()?);
        let mut unit = InProcess::new(name, resources.as_deref())?;
        if unit.guid() != fmu.md.guid {
            bail!(
                "{name}: the in-process model's GUID {} differs from {}'s {}: the FMU was built \
                 from another version of the model (run `cargo xtask package`) or is another model",
                unit.guid(),
                fmu.path.display(),
                fmu.md.guid
            );
        }
        for p in parameters {
            if unit.table().vr(&p.name) != Some(p.value_reference) {
                bail!(
                    "{name}: parameter {} has value reference {} in the FMU but {:?} in the model",
                    p.name,
                    p.value_reference,
                    unit.table().vr(&p.name)
                );
            }
            unit.set_parameter(&p.name, &p.value)?;
        }
        Ok(unit)
    }

    /// The GUID the exported FMU of this model would have for the same resources.
    pub fn guid(&self) -> &str {
        self.machine.guid()
    }

    /// The variable table.
    pub fn table(&self) -> &VariableTable {
        self.machine.table()
    }

    /// The model (for inspection while debugging).
    pub fn model(&self) -> &M {
        self.machine.model()
    }

    /// Current values of every variable, indexed by value reference (for inspection).
    pub fn values(&self) -> &Values {
        self.machine.values()
    }

    /// Keeps the model's informative messages and warnings too (an FMU with `loggingOn`);
    /// they are echoed to stderr from warnings on and show in error reports.
    pub fn set_logging(&mut self, on: bool) {
        self.logging = on;
    }

    fn fail(&self, func: &str, msg: &str) -> anyhow::Error {
        let name = self.machine.name();
        push_line(
            &self.log,
            self.logging,
            name,
            Level::Error,
            &format!("{func}: {msg}"),
        );
        let time = if matches!(
            self.machine.state(),
            State::Instantiated | State::Initialization
        ) {
            String::new()
        } else {
            format!(" at t = {} s", self.machine.time())
        };
        anyhow!(with_log(
            format!("{name}: {func} (in-process) failed{time}: {msg}"),
            &self.log.recent(20),
        ))
    }

    /// A machine call that runs no model code, counted and reported as `func`.
    fn call(&mut self, func: &str, f: impl FnOnce(&mut Machine<M>) -> Outcome) -> Result<()> {
        self.calls += 1;
        f(&mut self.machine).map_err(|r: Refusal| self.fail(func, &r.message))
    }

    /// A machine call that may run the model, its messages kept by this unit's log.
    fn drive(
        &mut self,
        func: &str,
        f: impl FnOnce(&mut Machine<M>, fmi2::machine::Sink) -> Outcome,
    ) -> Result<()> {
        self.calls += 1;
        let InProcess {
            machine,
            log,
            logging,
            ..
        } = self;
        let name = machine.name().to_string();
        let mut sink = |level: Level, msg: &str| push_line(log, *logging, &name, level, msg);
        let r = f(machine, &mut sink);
        r.map_err(|r| self.fail(func, &r.message))
    }

    /// `fmi2SetReal`.
    pub fn set_real(&mut self, vr: &[Vr], values: &[f64]) -> Result<()> {
        const F: &str = "fmi2SetReal";
        if vr.len() != values.len() {
            self.calls += 1;
            return Err(self.fail(F, "vr and value arrays differ in length"));
        }
        // The path fmi2SetReal takes (fmi2::abi::set_real).
        self.call(F, |m| m.set_real(vr, values))
    }

    /// `fmi2SetInteger`.
    pub fn set_integer(&mut self, vr: &[Vr], values: &[i32]) -> Result<()> {
        self.set_any("fmi2SetInteger", vr, VarType::Integer, values, |x| {
            Value::Integer(*x)
        })
    }

    /// `fmi2SetBoolean`.
    pub fn set_boolean(&mut self, vr: &[Vr], values: &[bool]) -> Result<()> {
        self.set_any("fmi2SetBoolean", vr, VarType::Boolean, values, |x| {
            Value::Boolean(*x)
        })
    }

    /// `fmi2SetString`.
    pub fn set_string(&mut self, vr: &[Vr], values: &[&str]) -> Result<()> {
        self.set_any("fmi2SetString", vr, VarType::String, values, |x| {
            Value::String(x.to_string())
        })
    }

    fn set_any<T>(
        &mut self,
        func: &str,
        vr: &[Vr],
        ty: VarType,
        values: &[T],
        value: impl Fn(&T) -> Value,
    ) -> Result<()> {
        if vr.len() != values.len() {
            self.calls += 1;
            return Err(self.fail(func, "vr and value arrays differ in length"));
        }
        self.call(func, |m| m.set(vr, ty, |i| Some(value(&values[i]))))
    }

    /// Sets the variable called `name` (looked up in the model's own table) with the typed
    /// setter its value calls for.
    pub fn set_parameter(&mut self, name: &str, value: &TypedValue) -> Result<()> {
        let vr = [self
            .table()
            .vr(name)
            .ok_or_else(|| anyhow!("{}: no variable named {name}", self.machine.name()))?];
        match value {
            TypedValue::Real(x) => self.set_real(&vr, &[*x]),
            TypedValue::Integer(x) => self.set_integer(&vr, &[*x]),
            TypedValue::Boolean(x) => self.set_boolean(&vr, &[*x]),
            TypedValue::String(x) => self.set_string(&vr, &[x.as_str()]),
        }
    }

    /// `fmi2SetupExperiment` (tolerance undefined) with start and optional stop time, s.
    pub fn setup_experiment(&mut self, start: f64, stop: Option<f64>) -> Result<()> {
        self.call("fmi2SetupExperiment", |m| {
            m.setup_experiment(None, start, stop)
        })
    }

    /// `fmi2EnterInitializationMode`.
    pub fn enter_initialization_mode(&mut self) -> Result<()> {
        self.call("fmi2EnterInitializationMode", |m| m.enter_initialization())
    }

    /// `fmi2ExitInitializationMode`.
    pub fn exit_initialization_mode(&mut self) -> Result<()> {
        self.drive("fmi2ExitInitializationMode", |m, sink| {
            m.exit_initialization(sink)
        })
    }

    /// `fmi2GetReal`: in initialization mode the outputs are first brought up to date with
    /// [`fmi2::Model::calculate_initial`] if anything was set since.
    pub fn get_real(&mut self, vr: &[Vr], values: &mut [f64]) -> Result<()> {
        self.get_any("fmi2GetReal", vr, VarType::Real, values, |v, r| v.real(r))
    }

    /// `fmi2GetInteger` (as [`InProcess::get_real`]).
    pub fn get_integer(&mut self, vr: &[Vr], values: &mut [i32]) -> Result<()> {
        self.get_any("fmi2GetInteger", vr, VarType::Integer, values, |v, r| {
            v.int(r)
        })
    }

    /// `fmi2GetBoolean` (as [`InProcess::get_real`]).
    pub fn get_boolean(&mut self, vr: &[Vr], values: &mut [bool]) -> Result<()> {
        self.get_any("fmi2GetBoolean", vr, VarType::Boolean, values, |v, r| {
            v.boolean(r)
        })
    }

    fn get_any<T>(
        &mut self,
        func: &str,
        vr: &[Vr],
        ty: VarType,
        values: &mut [T],
        read: impl Fn(&Values, Vr) -> T,
    ) -> Result<()> {
        if vr.len() != values.len() {
            self.calls += 1;
            return Err(self.fail(func, "vr and value arrays differ in length"));
        }
        self.drive(func, |m, sink| m.prepare_get(vr, ty, sink))?;
        let v = self.machine.values();
        for (&r, out) in vr.iter().zip(values.iter_mut()) {
            *out = read(v, r);
        }
        Ok(())
    }

    /// `fmi2SetRealInputDerivatives` of order 1 (units of the input per second), for the next
    /// step only.
    pub fn set_real_input_derivatives(&mut self, vr: &[Vr], der: &[f64]) -> Result<()> {
        const F: &str = "fmi2SetRealInputDerivatives";
        if vr.len() != der.len() {
            self.calls += 1;
            return Err(self.fail(F, "vr and value arrays differ in length"));
        }
        self.call(F, |m| m.set_real_input_derivatives(vr, |_| 1, |i| der[i]))
    }

    /// `fmi2DoStep` from `t` over `h` seconds.
    pub fn do_step(&mut self, t: f64, h: f64) -> Result<()> {
        let t0 = Instant::now();
        let r = self.drive("fmi2DoStep", |m, sink| m.do_step(t, h, sink));
        self.step_time += t0.elapsed();
        r
    }

    /// `fmi2GetFMUstate` into the unit's one slot (overwritten, as [`crate::fmu::Instance`]
    /// reuses its slot).
    pub fn save_state(&mut self) -> Result<()> {
        self.calls += 1;
        let r = match &mut self.saved {
            Some(s) => self.machine.snapshot_into(s),
            None => self.machine.snapshot().map(|s| self.saved = Some(s)),
        };
        r.map_err(|r| self.fail("fmi2GetFMUstate", &r.message))
    }

    /// `fmi2SetFMUstate` from the slot; the next step may then start at the restored time.
    pub fn restore_state(&mut self) -> Result<()> {
        let Some(saved) = &self.saved else {
            bail!("{}: no saved FMU state to restore", self.machine.name());
        };
        self.calls += 1;
        self.machine
            .restore(saved)
            .map_err(|r| self.fail("fmi2SetFMUstate", &r.message))
    }

    /// `fmi2Terminate` (once, as [`crate::fmu::Instance`] calls it).
    pub fn terminate(&mut self) -> Result<()> {
        if self.terminated {
            return Ok(());
        }
        self.terminated = true;
        self.call("fmi2Terminate", |m| m.terminate())
    }
}

impl<M: Model> Slave for InProcess<M> {
    fn name(&self) -> &str {
        self.machine.name()
    }
    fn can_get_set_state(&self) -> bool {
        // Every fmi2 FMU declares canGetAndSetFMUstate="true" (fmus/fmi2/src/xml.rs).
        true
    }
    fn can_interpolate_inputs(&self) -> bool {
        M::info().can_interpolate_inputs
    }
    fn setup(&mut self, start: f64, stop: Option<f64>) -> Result<()> {
        self.setup_experiment(start, stop)?;
        self.enter_initialization_mode()
    }
    fn exit_initialization(&mut self) -> Result<()> {
        self.exit_initialization_mode()
    }
    fn set_real(&mut self, vr: &[u32], values: &[f64]) -> Result<()> {
        InProcess::set_real(self, vr, values)
    }
    fn get_real(&mut self, vr: &[u32], values: &mut [f64]) -> Result<()> {
        InProcess::get_real(self, vr, values)
    }
    fn set_real_input_derivatives(&mut self, vr: &[u32], der: &[f64]) -> Result<()> {
        InProcess::set_real_input_derivatives(self, vr, der)
    }
    fn set_integer(&mut self, vr: &[u32], values: &[i32]) -> Result<()> {
        InProcess::set_integer(self, vr, values)
    }
    fn get_integer(&mut self, vr: &[u32], values: &mut [i32]) -> Result<()> {
        InProcess::get_integer(self, vr, values)
    }
    fn set_boolean(&mut self, vr: &[u32], values: &[bool]) -> Result<()> {
        InProcess::set_boolean(self, vr, values)
    }
    fn get_boolean(&mut self, vr: &[u32], values: &mut [bool]) -> Result<()> {
        InProcess::get_boolean(self, vr, values)
    }
    fn do_step(&mut self, t: f64, h: f64) -> Result<()> {
        InProcess::do_step(self, t, h)
    }
    fn save_state(&mut self) -> Result<()> {
        InProcess::save_state(self)
    }
    fn restore_state(&mut self) -> Result<()> {
        InProcess::restore_state(self)
    }
    fn terminate(&mut self) -> Result<()> {
        InProcess::terminate(self)
    }
    fn calls(&self) -> u64 {
        self.calls
    }
    fn step_time(&self) -> Duration {
        self.step_time
    }
    fn recent_log(&self) -> Vec<LogLine> {
        self.log.recent(20)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fmu::OpenOptions;
    use crate::system::{Overrides, System, parse};
    use crate::testing::{TwoMass, oscillator_fmu};
    use oscillator::Oscillator;

    /// The same call sequence, legal and illegal, on the packaged FMU and on its in-process
    /// twin: every call succeeds or fails alike and every value read is bit-identical.
    #[test]
    fn lockstep_with_the_packaged_oscillator() {
        let fmu = Fmu::open(&oscillator_fmu(), &OpenOptions::default()).unwrap();
        let mut a: Box<dyn Slave> = Box::new(fmu.instantiate("osc").unwrap());
        let params = [
            ParameterSetting {
                name: "k".into(),
                value_reference: 1,
                value: TypedValue::Real(10.0),
            },
            ParameterSetting {
                name: "k_c".into(),
                value_reference: 5,
                value: TypedValue::Real(20.0),
            },
            ParameterSetting {
                name: "c_c".into(),
                value_reference: 6,
                value: TypedValue::Real(0.2),
            },
        ];
        a.set_real(&[1, 5, 6], &[10.0, 20.0, 0.2]).unwrap();
        let mut b: Box<dyn Slave> =
            Box::new(InProcess::<Oscillator>::for_fmu("osc", &fmu, &params).unwrap());
        let outs = [10, 11, 12, 13];
        let same = |a: &mut Box<dyn Slave>, b: &mut Box<dyn Slave>, what: &str| {
            let (mut x, mut y) = ([0.0; 4], [0.0; 4]);
            let (ra, rb) = (a.get_real(&outs, &mut x), b.get_real(&outs, &mut y));
            assert_eq!(ra.is_ok(), rb.is_ok(), "{what}: {ra:?} vs {rb:?}");
            for k in 0..4 {
                assert_eq!(
                    x[k].to_bits(),
                    y[k].to_bits(),
                    "{what}: output {k}: {x:?} vs {y:?}"
                );
            }
            x
        };
        let both = |a: &mut Box<dyn Slave>,
                    b: &mut Box<dyn Slave>,
                    f: &dyn Fn(&mut dyn Slave) -> Result<()>| {
            let (ra, rb) = (f(a.as_mut()), f(b.as_mut()));
            assert_eq!(ra.is_ok(), rb.is_ok(), "{ra:?} vs {rb:?}");
            ra.is_ok()
        };
        // Illegal before initialization: reading outputs, stepping.
        same(&mut a, &mut b, "instantiated");
        assert!(!both(&mut a, &mut b, &|s| s.do_step(0.0, 0.1)));
        assert!(both(&mut a, &mut b, &|s| s.setup(0.0, Some(1.0))));
        // Initialization: inputs set, outputs recomputed on the next read.
        assert!(both(&mut a, &mut b, &|s| s.set_real(&[8, 9], &[0.25, -0.5])));
        let x0 = same(&mut a, &mut b, "initialization");
        assert_eq!(x0[0], 1.0, "x(0) = x0 (start value)");
        assert!(both(&mut a, &mut b, &|s| s.exit_initialization()));
        // A fixed parameter cannot be set while stepping; an output never.
        assert!(!both(&mut a, &mut b, &|s| s.set_real(&[1], &[11.0])));
        assert!(!both(&mut a, &mut b, &|s| s.set_real(&[10], &[0.0])));
        let h = 0.1;
        let mut t = 0.0;
        for n in 0..4 {
            assert!(both(&mut a, &mut b, &|s| s
                .set_real(&[7, 8, 9], &[1.0, 0.1 * n as f64, 0.0])));
            assert!(both(&mut a, &mut b, &|s| s
                .set_real_input_derivatives(&[7, 8], &[2.0, -1.0])));
            assert!(both(&mut a, &mut b, &|s| s.do_step(t, h)));
            t += h;
            same(&mut a, &mut b, "step");
        }
        // The derivatives were cleared by the last step: a step without them must agree too.
        assert!(both(&mut a, &mut b, &|s| s.do_step(t, h)));
        t += h;
        same(&mut a, &mut b, "step without derivatives");
        // Rollback: save, step; restore, step with another input; restore, step: the inputs
        // are part of the state, so the last step repeats the first exactly.
        assert!(both(&mut a, &mut b, &|s| s.save_state()));
        assert!(both(&mut a, &mut b, &|s| s.do_step(t, h)));
        let first = same(&mut a, &mut b, "before rollback");
        assert!(both(&mut a, &mut b, &|s| s.restore_state()));
        assert!(both(&mut a, &mut b, &|s| s.set_real(&[7], &[-3.0])));
        assert!(both(&mut a, &mut b, &|s| s.do_step(t, h)));
        let other = same(&mut a, &mut b, "rollback, new input");
        assert_ne!(first, other);
        assert!(both(&mut a, &mut b, &|s| s.restore_state()));
        assert!(both(&mut a, &mut b, &|s| s.do_step(t, h)));
        let again = same(&mut a, &mut b, "after rollback");
        assert_eq!(
            first, again,
            "the rollback restores model and inputs exactly"
        );
        // Wrong communication point, step past the stop time, bad step size.
        assert!(!both(&mut a, &mut b, &|s| s.do_step(t + 0.5 * h, h)));
        assert!(!both(&mut a, &mut b, &|s| s.do_step(t + h, 2.0)));
        assert!(!both(&mut a, &mut b, &|s| s.do_step(t + h, -h)));
        // An unknown value reference.
        let (mut x, mut y) = ([0.0], [0.0]);
        assert_eq!(
            a.get_real(&[99], &mut x).is_ok(),
            b.get_real(&[99], &mut y).is_ok()
        );
        assert!(both(&mut a, &mut b, &|s| s.terminate()));
        same(&mut a, &mut b, "terminated");
    }

    #[test]
    fn refuses_an_fmu_of_another_model_or_parameters_of_another_table() {
        let fmu = Fmu::open(&oscillator_fmu(), &OpenOptions::default()).unwrap();
        let mut other = fmu.clone();
        let mut md = (*fmu.md).clone();
        md.guid = "{00000000-0000-0000-0000-000000000000}".into();
        other.md = Arc::new(md);
        let e = InProcess::<Oscillator>::for_fmu("osc", &other, &[])
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("GUID"), "{e}");
        let wrong = ParameterSetting {
            name: "k".into(),
            value_reference: 2,
            value: TypedValue::Real(1.0),
        };
        let e = InProcess::<Oscillator>::for_fmu("osc", &fmu, &[wrong])
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("value reference 2"), "{e}");
        let e = InProcess::<Oscillator>::new("osc", None)
            .unwrap()
            .set_parameter("k", &TypedValue::Integer(3))
            .unwrap_err()
            .to_string();
        assert!(e.contains("is Real, not Integer"), "{e}");
    }

    /// Runs the two-mass benchmark (iterative, linear inputs) with `replace`; returns the
    /// recorded rows and the iterations.
    fn two_mass(
        replace: impl FnMut(&str, &Fmu, &[ParameterSetting]) -> Result<Option<Box<dyn Slave>>>,
    ) -> (Vec<Vec<f64>>, u64) {
        let text = TwoMass::default().system_json(
            &oscillator_fmu(),
            r#"{"algorithm": "iterative", "step": 0.01, "stop": 1.0, "inputs": "linear", "threads": 1,
                "iteration": {"relative_tolerance": 1e-12, "acceleration": "iqn-ils"}}"#,
            None,
        );
        let file = Path::new("two_mass.json");
        let sys =
            System::from_spec(file, parse(file, &text).unwrap(), &Overrides::default()).unwrap();
        let mut m = sys.instantiate_with(replace).unwrap();
        let mut rows = Vec::new();
        m.run(|_, _, v| {
            rows.push(v.to_vec());
            Ok(())
        })
        .unwrap();
        (rows, m.statistics().iterations_total)
    }

    #[test]
    fn the_two_mass_benchmark_in_process_equals_the_fmu_bit_for_bit() {
        let (fmu, it_fmu) = two_mass(|_, _, _| Ok(None));
        let twin =
            |name: &str, fmu: &Fmu, p: &[ParameterSetting]| -> Result<Option<Box<dyn Slave>>> {
                Ok(Some(Box::new(InProcess::<Oscillator>::for_fmu(
                    name, fmu, p,
                )?)))
            };
        let (inp, it_inp) = two_mass(twin);
        assert_eq!(fmu.len(), 101);
        assert_eq!(it_fmu, it_inp);
        for (r, (a, b)) in fmu.iter().zip(&inp).enumerate() {
            let a: Vec<u64> = a.iter().map(|x| x.to_bits()).collect();
            let b: Vec<u64> = b.iter().map(|x| x.to_bits()).collect();
            assert_eq!(a, b, "row {r}");
        }
        // Not equal by construction: the same run with B's mass changed in-process only
        // departs (the exact two-mass solution moves by 1e-2 m within the second).
        let (heavier, _) = two_mass(|name, fmu, p| {
            let mut unit = InProcess::<Oscillator>::for_fmu(name, fmu, p)?;
            if name == "B" {
                unit.set_parameter("m", &TypedValue::Real(2.1))?;
            }
            Ok(Some(Box::new(unit) as Box<dyn Slave>))
        });
        let d = fmu
            .iter()
            .zip(&heavier)
            .flat_map(|(a, b)| a.iter().zip(b).map(|(x, y)| (x - y).abs()))
            .fold(0.0, f64::max);
        assert!(d > 1e-3, "a changed mass changes the run: {d}");
    }
}
