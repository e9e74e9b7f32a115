//! The Co-Simulation state machine of one instance, in safe Rust: what every `fmi2*` call checks
//! and does, independent of how it is called. The C entry points of [`crate::abi`] drive it
//! through pointers; an in-process host (`cosim::inprocess`) drives it directly, so that a model
//! run without its shared library behaves exactly as its FMU does — there is one state machine,
//! not two copies that could drift apart.
//!
//! Rules (FMI 2.0.4 §2.1, §4.2.4):
//! - each call is accepted only in the states of the Co-Simulation state table; otherwise it
//!   is refused and the state stays as it was;
//! - a panic inside the model makes the instance fatal ([`Refusal::fatal`]);
//! - unknown value references, wrong types and forbidden sets are refused, and a set writes all
//!   its values or none;
//! - input derivatives hold for the next [`Machine::do_step`] only, so a host that stops
//!   sending them never integrates with stale slopes;
//! - in initialization mode a get first runs [`Model::calculate_initial`] when something was
//!   set since the last one.
//!
//! Messages of the model go to the `sink` each call takes; refusals come back as values, and
//! the caller reports them (the ABI logs them and returns `fmi2Error`/`fmi2Fatal`).

use crate::model::{Context, Level, Model, Values};
use crate::variables::{Causality, Phase, Value, VarType, VariableTable, Vr};
use crate::xml;
use serde::{Deserialize, Serialize};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// States of the Co-Simulation state machine (stepInProgress and stepCanceled never occur:
/// `fmi2DoStep` is synchronous).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum State {
    /// After `fmi2Instantiate` or `fmi2Reset`.
    Instantiated,
    /// Between `fmi2EnterInitializationMode` and `fmi2ExitInitializationMode`.
    Initialization,
    /// Ready for the next `fmi2DoStep`.
    StepComplete,
    /// A step was discarded (never entered by these models; listed for the state table).
    StepFailed,
    /// After `fmi2Terminate`.
    Terminated,
    /// A call failed; only gets, state calls, reset and free remain.
    Error,
    /// The model panicked; only free remains.
    Fatal,
}

use State as S;

/// Every state but fatal: `fmi2SetDebugLogging`, `fmi2Reset`.
pub const ALL_BUT_FATAL: &[State] = &[
    S::Instantiated,
    S::Initialization,
    S::StepComplete,
    S::StepFailed,
    S::Terminated,
    S::Error,
];
/// Where `fmi2Get*` is accepted.
pub const GETTABLE: &[State] = &[
    S::Initialization,
    S::StepComplete,
    S::StepFailed,
    S::Terminated,
    S::Error,
];
/// Where the FMU-state calls are accepted.
pub const STATE_OPS: &[State] = ALL_BUT_FATAL;
/// Where the status getters are accepted.
pub const STATUS_STATES: &[State] = &[S::StepComplete, S::StepFailed, S::Terminated];

/// Relative gap accepted between `currentCommunicationPoint` and the end of the previous step:
/// a host computing t₀ + n·h and one summing t + h disagree by a few ulps, never by more.
pub const TIME_TOLERANCE: f64 = 1e-9;

/// Why a call was refused or failed: the message (without the function's name) and whether
/// the instance is now fatal (a panic) rather than merely in error.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Refusal {
    /// What went wrong.
    pub message: String,
    /// The model panicked: the instance is in the fatal state.
    pub fatal: bool,
}

impl Refusal {
    fn new(message: impl Into<String>) -> Self {
        Refusal {
            message: message.into(),
            fatal: false,
        }
    }
}

/// The result of a call.
pub type Outcome<T = ()> = Result<T, Refusal>;

/// Where the model's messages go during a call.
pub type Sink<'a> = &'a mut dyn FnMut(Level, &str);

/// Everything that an FMU state captures.
#[derive(Serialize, Deserialize)]
#[serde(bound = "M: Model")]
struct Core<M: Model> {
    state: State,
    model: M,
    values: Values,
    /// End of the last step: the next `currentCommunicationPoint` must equal it.
    time: f64,
    start_time: f64,
    stop_time: Option<f64>,
    tolerance: Option<f64>,
    /// Inputs or parameters changed in initialization mode since outputs were computed.
    dirty: bool,
    /// A state was just restored: the next step may start at any time.
    restored: bool,
}

// By hand for `clone_from`: saving into an existing snapshot and restoring from one reuse the
// buffers already there (a rollback per iteration of an iterative master).
impl<M: Model> Clone for Core<M> {
    fn clone(&self) -> Self {
        Core {
            state: self.state,
            model: self.model.clone(),
            values: self.values.clone(),
            time: self.time,
            start_time: self.start_time,
            stop_time: self.stop_time,
            tolerance: self.tolerance,
            dirty: self.dirty,
            restored: self.restored,
        }
    }
    fn clone_from(&mut self, source: &Self) {
        let Core {
            state,
            model,
            values,
            time,
            start_time,
            stop_time,
            tolerance,
            dirty,
            restored,
        } = self;
        *state = source.state;
        model.clone_from(&source.model);
        values.clone_from(&source.values);
        *time = source.time;
        *start_time = source.start_time;
        *stop_time = source.stop_time;
        *tolerance = source.tolerance;
        *dirty = source.dirty;
        *restored = source.restored;
    }
}

/// A saved FMU state (`fmi2GetFMUstate`): the model (`Clone`, large data shared behind
/// `Arc`), its values, the time and the state machine.
#[derive(Clone, Serialize, Deserialize)]
#[serde(bound = "M: Model", transparent)]
pub struct Snapshot<M: Model> {
    core: Core<M>,
}

/// The message of a caught panic (`&str` or `String` payloads; anything else is "unknown").
pub fn panic_message(payload: &Box<dyn std::any::Any + Send>) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        s.to_string()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "unknown panic".to_string()
    }
}

/// One instance of model `M` with its Co-Simulation state machine.
pub struct Machine<M: Model> {
    name: String,
    guid: String,
    resources: Option<PathBuf>,
    table: Arc<VariableTable>,
    /// Per value reference, what the checks of every get and set need (None: no variable).
    access: Arc<Vec<Option<Access>>>,
    core: Core<M>,
}

/// The type and the settability of one variable, read off the table once: a co-simulation host
/// gets and sets hundreds of values per call, several calls per iteration.
#[derive(Clone, Copy)]
struct Access {
    ty: VarType,
    /// Settable in the phases Instantiated, Initialization, Stepping.
    settable: [bool; 3],
    input: bool,
    /// A Real or Integer parameter: its values are checked against its range.
    ranged: bool,
}

/// A Real or Integer value as the `f64` a [`crate::Range`] compares.
fn as_number(v: &Value) -> Option<f64> {
    match v {
        Value::Real(x) => Some(*x),
        Value::Integer(i) => Some(f64::from(*i)),
        _ => None,
    }
}

fn access_table(table: &VariableTable) -> Vec<Option<Access>> {
    let n = table
        .variables()
        .iter()
        .map(|v| v.vr as usize + 1)
        .max()
        .unwrap_or(0);
    let mut out = vec![None; n];
    for v in table.variables() {
        out[v.vr as usize] = Some(Access {
            ty: v.var_type,
            settable: [Phase::Instantiated, Phase::Initialization, Phase::Stepping]
                .map(|p| v.settable_in(p)),
            input: v.causality == Causality::Input,
            ranged: v.range_checked(),
        });
    }
    out
}

fn phase_index(p: Phase) -> usize {
    match p {
        Phase::Instantiated => 0,
        Phase::Initialization => 1,
        Phase::Stepping => 2,
    }
}

impl<M: Model> Machine<M> {
    /// `fmi2Instantiate`: the variable table for `resources` (the folder holding `layout.json`
    /// where the model reads one), the GUID checked against `expected_guid` when given, start
    /// values, and [`Model::instantiate`]. Panics are the caller's to catch (there is no
    /// instance yet to make fatal).
    pub fn instantiate(
        name: &str,
        resources: Option<&Path>,
        expected_guid: Option<&str>,
        sink: Sink,
    ) -> Result<Self, String> {
        if name.is_empty() {
            return Err("instanceName must be a non-empty string".into());
        }
        let table =
            M::variables(resources).map_err(|e| format!("cannot build the variable table: {e}"))?;
        let guid = xml::guid(&M::info(), &table);
        if let Some(g) = expected_guid
            && g != guid
        {
            return Err(format!(
                "GUID {g} does not match this binary's {guid} (a modelDescription.xml from \
                 another build or layout?)"
            ));
        }
        let table = Arc::new(table);
        let values = Values::from_table(&table);
        let mut ctx = Context::new(name, resources, 0.0, None, None, &table, sink);
        let model = M::instantiate(&mut ctx)?;
        Ok(Machine {
            name: name.to_string(),
            guid,
            resources: resources.map(Path::to_path_buf),
            access: Arc::new(access_table(&table)),
            table,
            core: Core {
                state: S::Instantiated,
                model,
                values,
                time: 0.0,
                start_time: 0.0,
                stop_time: None,
                tolerance: None,
                dirty: true,
                restored: false,
            },
        })
    }

    /// The instance name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The GUID of this model's interface (variables, value references, capabilities).
    pub fn guid(&self) -> &str {
        &self.guid
    }

    /// The variable table.
    pub fn table(&self) -> &VariableTable {
        &self.table
    }

    /// The model.
    pub fn model(&self) -> &M {
        &self.core.model
    }

    /// Current values of every variable, indexed by value reference. Read them after
    /// [`Machine::prepare_get`] to see what `fmi2Get*` returns.
    pub fn values(&self) -> &Values {
        &self.core.values
    }

    /// The current state.
    pub fn state(&self) -> State {
        self.core.state
    }

    /// End of the last step (`fmi2LastSuccessfulTime`), s.
    pub fn time(&self) -> f64 {
        self.core.time
    }

    /// Puts the instance in the fatal state (the ABI, after a panic outside the model).
    pub(crate) fn make_fatal(&mut self) {
        self.core.state = S::Fatal;
    }

    /// Refused unless the machine is in one of `states`.
    pub fn allowed(&self, states: &[State]) -> Outcome {
        if states.contains(&self.core.state) {
            Ok(())
        } else {
            Err(Refusal::new(format!(
                "not allowed in state {:?}",
                self.core.state
            )))
        }
    }

    /// Runs `f` with the model, its values and a context; a panic makes the instance fatal.
    fn run<R>(
        &mut self,
        sink: Sink,
        f: impl FnOnce(&mut M, &mut Values, &mut Context) -> Result<R, String>,
    ) -> Outcome<Result<R, String>> {
        let core = &mut self.core;
        let mut ctx = Context::new(
            &self.name,
            self.resources.as_deref(),
            core.start_time,
            core.stop_time,
            core.tolerance,
            &self.table,
            sink,
        );
        match catch_unwind(AssertUnwindSafe(|| {
            f(&mut core.model, &mut core.values, &mut ctx)
        })) {
            Ok(r) => Ok(r),
            Err(p) => {
                core.state = S::Fatal;
                Err(Refusal {
                    message: format!("internal error (panic): {}", panic_message(&p)),
                    fatal: true,
                })
            }
        }
    }

    fn phase(&self) -> Option<Phase> {
        match self.core.state {
            S::Instantiated => Some(Phase::Instantiated),
            S::Initialization => Some(Phase::Initialization),
            S::StepComplete => Some(Phase::Stepping),
            _ => None,
        }
    }

    /// `fmi2SetupExperiment`: tolerance, start and stop time (s).
    pub fn setup_experiment(
        &mut self,
        tolerance: Option<f64>,
        start: f64,
        stop: Option<f64>,
    ) -> Outcome {
        self.allowed(&[S::Instantiated])?;
        if !start.is_finite() {
            return Err(Refusal::new("startTime is not finite"));
        }
        if let Some(stop) = stop
            && (stop.is_nan() || stop < start)
        {
            return Err(Refusal::new(format!(
                "stopTime {stop} is before startTime {start}"
            )));
        }
        self.core.start_time = start;
        self.core.time = start;
        self.core.stop_time = stop;
        self.core.tolerance = tolerance;
        Ok(())
    }

    /// `fmi2EnterInitializationMode`.
    pub fn enter_initialization(&mut self) -> Outcome {
        self.allowed(&[S::Instantiated])?;
        self.core.state = S::Initialization;
        self.core.dirty = true;
        Ok(())
    }

    /// Every Real and Integer parameter against its declared range, all refusals in one
    /// message. Run before the model sees the values, so that it never computes with a value
    /// its declaration refuses, and a refusal costs nothing (the wind builds its field after).
    pub fn check_ranges(&self) -> Outcome {
        let refused: Vec<String> = self
            .table
            .variables()
            .iter()
            .filter(|v| v.range_checked())
            .filter_map(|v| {
                let x = match v.var_type {
                    VarType::Integer => f64::from(self.core.values.int(v.vr)),
                    _ => self.core.values.real(v.vr),
                };
                v.out_of_range(x)
            })
            .collect();
        if refused.is_empty() {
            Ok(())
        } else {
            Err(Refusal::new(refused.join("; ")))
        }
    }

    /// `fmi2ExitInitializationMode`: the parameters against their ranges
    /// ([`Machine::check_ranges`]), then [`Model::exit_initialization`]; a failure of either
    /// puts the instance in the error state.
    pub fn exit_initialization(&mut self, sink: Sink) -> Outcome {
        self.allowed(&[S::Initialization])?;
        if let Err(e) = self.check_ranges() {
            self.core.state = S::Error;
            return Err(e);
        }
        match self.run(sink, |m, v, ctx| m.exit_initialization(v, ctx))? {
            Ok(()) => {
                self.core.state = S::StepComplete;
                self.core.dirty = false;
                self.core.time = self.core.start_time;
                Ok(())
            }
            Err(e) => {
                self.core.state = S::Error;
                Err(Refusal::new(e))
            }
        }
    }

    /// `fmi2Terminate`.
    pub fn terminate(&mut self) -> Outcome {
        self.allowed(&[S::StepComplete, S::StepFailed])?;
        self.core.state = S::Terminated;
        Ok(())
    }

    /// `fmi2Reset`: back to the state right after instantiation, start values restored.
    pub fn reset(&mut self, sink: Sink) -> Outcome {
        self.allowed(ALL_BUT_FATAL)?;
        self.core.values = Values::from_table(&self.table);
        self.core.start_time = 0.0;
        self.core.time = 0.0;
        self.core.stop_time = None;
        self.core.tolerance = None;
        self.core.restored = false;
        self.core.dirty = true;
        match self.run(sink, |_, _, ctx| M::instantiate(ctx))? {
            Ok(m) => {
                self.core.model = m;
                self.core.state = S::Instantiated;
                Ok(())
            }
            Err(e) => {
                self.core.state = S::Error;
                Err(Refusal::new(e))
            }
        }
    }

    /// Refused unless every value reference in `vr` is known and of type `ty`.
    pub fn check_refs(&self, vr: &[Vr], ty: VarType) -> Outcome {
        let ok = |r: &Vr| {
            self.access
                .get(*r as usize)
                .copied()
                .flatten()
                .is_some_and(|a| a.ty == ty)
        };
        if vr.iter().all(ok) {
            return Ok(());
        }
        for &r in vr {
            match self.table.get(r) {
                None => return Err(Refusal::new(format!("unknown value reference {r}"))),
                Some(v) if v.var_type != ty => {
                    return Err(Refusal::new(format!(
                        "{} (value reference {r}) is {:?}, not {ty:?}",
                        v.name, v.var_type
                    )));
                }
                _ => {}
            }
        }
        Ok(())
    }

    /// The checks and the work of `fmi2Get*` before the values are read from
    /// [`Machine::values`]: the state, the references, and in initialization mode the outputs
    /// brought up to date with [`Model::calculate_initial`] when something was set since.
    pub fn prepare_get(&mut self, vr: &[Vr], ty: VarType, sink: Sink) -> Outcome {
        self.allowed(GETTABLE)?;
        self.check_refs(vr, ty)?;
        if self.core.state == S::Initialization && self.core.dirty {
            // The outputs are computed from the parameters: not from refused ones.
            self.check_ranges()?;
            if let Err(e) = self.run(sink, |m, v, ctx| m.calculate_initial(v, ctx))? {
                return Err(Refusal::new(e));
            }
            self.core.dirty = false;
        }
        Ok(())
    }

    /// The common case of a set, one test per reference: `r` is a variable of type `ty`
    /// settable in phase `pi` ([`phase_index`]), and while `stepping` its value (as a number,
    /// `number`; None for a Boolean or String) is in its range where that is checked then (a
    /// tunable parameter). The phase comes in decoded: this runs once per value set.
    #[inline]
    fn settable_now(
        &self,
        r: Vr,
        ty: VarType,
        (pi, stepping): (usize, bool),
        number: Option<f64>,
    ) -> bool {
        matches!(self.access.get(r as usize), Some(Some(a))
            if a.ty == ty
                && a.settable[pi]
                && (!stepping
                    || !a.ranged
                    || number.is_none_or(|x| self.table.get(r).is_some_and(|v| v.range.contains(x)))))
    }

    /// `fmi2Set*`: the value of element i is `value(i)` (`None`: not a valid value, e.g. a
    /// NULL string). All values are written or none, and the outputs are marked stale.
    pub fn set(
        &mut self,
        vr: &[Vr],
        ty: VarType,
        value: impl Fn(usize) -> Option<Value>,
    ) -> Outcome {
        let Some(phase) = self.phase() else {
            return Err(Refusal::new(format!(
                "not allowed in state {:?}",
                self.core.state
            )));
        };
        // The common case in one pass (a master sets thousands of inputs per step): every
        // reference a settable variable of this type whose value is valid and, while stepping,
        // in its range. Anything else takes the checks below, one by one, for the message.
        let now = (phase_index(phase), phase == Phase::Stepping);
        let fine = vr
            .iter()
            .enumerate()
            .all(|(i, &r)| value(i).is_some_and(|v| self.settable_now(r, ty, now, as_number(&v))));
        if fine {
            for (i, &r) in vr.iter().enumerate() {
                if let Some(v) = value(i) {
                    self.core.values.set_any(r, ty, v);
                }
            }
            self.core.dirty = true;
            return Ok(());
        }
        self.check_refs(vr, ty)?;
        // Something is refused: the checks one by one, for the message.
        let mut new = Vec::with_capacity(vr.len());
        for (i, &r) in vr.iter().enumerate() {
            let var = self.table.get(r).expect("checked by check_refs");
            if !var.settable_in(phase) {
                return Err(Refusal::new(format!(
                    "{} ({:?}, {:?}) cannot be set in state {:?}",
                    var.name, var.causality, var.variability, self.core.state
                )));
            }
            match value(i) {
                Some(v) => {
                    if phase == Phase::Stepping
                        && var.range_checked()
                        && let Some(why) = as_number(&v).and_then(|x| var.out_of_range(x))
                    {
                        return Err(Refusal::new(why));
                    }
                    new.push((r, v))
                }
                None => return Err(Refusal::new(format!("invalid value for {}", var.name))),
            }
        }
        for (r, v) in new {
            self.core.values.set_any(r, ty, v);
        }
        self.core.dirty = true;
        Ok(())
    }

    /// `fmi2SetReal`: [`Machine::set`] for Reals, with the common case (every reference a
    /// Real settable now, and while stepping no parameter out of its range) checked and written
    /// straight from the host's array: an iterating master sets thousands of inputs per
    /// iteration. Anything else takes [`Machine::set`], for the same result and message.
    pub fn set_real(&mut self, vr: &[Vr], x: &[f64]) -> Outcome {
        if vr.len() != x.len() {
            return Err(Refusal::new(format!(
                "{} value references but {} values",
                vr.len(),
                x.len()
            )));
        }
        if let Some(phase) = self.phase() {
            let now = (phase_index(phase), phase == Phase::Stepping);
            let fine = vr
                .iter()
                .zip(x)
                .all(|(&r, &v)| self.settable_now(r, VarType::Real, now, Some(v)));
            if fine {
                self.core.values.set_reals(vr, x);
                self.core.dirty = true;
                return Ok(());
            }
        }
        self.set(vr, VarType::Real, |i| Some(Value::Real(x[i])))
    }

    /// `fmi2SetRealInputDerivatives`: element i has derivative order `order(i)` (only 1 is
    /// supported) and value `der(i)` (the input's unit per second), for the next step only.
    pub fn set_real_input_derivatives(
        &mut self,
        vr: &[Vr],
        order: impl Fn(usize) -> i32,
        der: impl Fn(usize) -> f64,
    ) -> Outcome {
        self.allowed(&[S::Instantiated, S::Initialization, S::StepComplete])?;
        if !M::info().can_interpolate_inputs {
            return Err(Refusal::new(
                "this FMU does not interpolate inputs (canInterpolateInputs=false)",
            ));
        }
        // One pass for the common case (every reference a Real input, order 1); the checks
        // one by one only for the message.
        let fine = vr.iter().enumerate().all(|(i, &r)| {
            self.access
                .get(r as usize)
                .copied()
                .flatten()
                .is_some_and(|a| a.ty == VarType::Real && a.input)
                && order(i) == 1
        });
        if !fine {
            self.check_refs(vr, VarType::Real)?;
        }
        for (i, &r) in vr.iter().enumerate().filter(|_| !fine) {
            let var = self.table.get(r).expect("checked by check_refs");
            if var.causality != Causality::Input {
                return Err(Refusal::new(format!("{} is not an input", var.name)));
            }
            if order(i) != 1 {
                return Err(Refusal::new(format!(
                    "derivative order {} of {}: only order 1 is supported",
                    order(i),
                    var.name
                )));
            }
        }
        for (i, &r) in vr.iter().enumerate() {
            self.core.values.set_der(r, der(i));
        }
        Ok(())
    }

    /// `fmi2DoStep` from `t` over `h` (s): the step size, the communication point against the
    /// end of the last step (unless a state was just restored) and the stop time are checked
    /// with [`TIME_TOLERANCE`], then [`Model::do_step`] runs; a failed step puts the instance
    /// in the error state, a successful one clears the input derivatives.
    pub fn do_step(&mut self, t: f64, h: f64, sink: Sink) -> Outcome {
        self.allowed(&[S::StepComplete])?;
        if h <= 0.0 || !h.is_finite() || !t.is_finite() {
            return Err(Refusal::new(format!(
                "communicationStepSize {h} must be positive and finite"
            )));
        }
        let scale = t.abs().max(h).max(1.0);
        if !self.core.restored && (t - self.core.time).abs() > TIME_TOLERANCE * scale {
            return Err(Refusal::new(format!(
                "currentCommunicationPoint {t} differs from the end of the previous step {}",
                self.core.time
            )));
        }
        if let Some(stop) = self.core.stop_time
            && t + h > stop + TIME_TOLERANCE * scale
        {
            return Err(Refusal::new(format!(
                "step to {} passes stopTime {stop}",
                t + h
            )));
        }
        match self.run(sink, |m, v, ctx| m.do_step(v, t, h, ctx))? {
            Ok(()) => {
                self.core.time = t + h;
                self.core.restored = false;
                self.core.values.clear_derivatives();
                Ok(())
            }
            Err(e) => {
                self.core.state = S::Error;
                Err(Refusal::new(format!("at t = {t}: {e}")))
            }
        }
    }

    /// `fmi2GetFMUstate` into a new snapshot.
    pub fn snapshot(&self) -> Outcome<Snapshot<M>> {
        self.allowed(STATE_OPS)?;
        Ok(Snapshot {
            core: self.core.clone(),
        })
    }

    /// `fmi2GetFMUstate` into an existing snapshot (overwritten in place).
    pub fn snapshot_into(&self, s: &mut Snapshot<M>) -> Outcome {
        self.allowed(STATE_OPS)?;
        s.core.clone_from(&self.core);
        Ok(())
    }

    /// Number of variables of this instance's table (value references 0 to n − 1).
    pub fn variable_count(&self) -> usize {
        self.table.len()
    }

    /// Refused unless `s` could have come from an instance of this model: values for every
    /// variable of the table and a state an instance can be saved in (not fatal). A
    /// deserialized state is untrusted bytes; one that does not fit made the next get panic
    /// (found by fuzzing).
    pub fn check_snapshot(&self, s: &Snapshot<M>) -> Outcome {
        if !s.core.values.fits(&self.table) {
            return Err(Refusal::new("its values do not match this FMU's variables"));
        }
        if s.core.state == S::Fatal {
            return Err(Refusal::new("it was saved in the fatal state"));
        }
        Ok(())
    }

    /// `fmi2SetFMUstate`: everything restored; the next step may start at the restored time.
    pub fn restore(&mut self, s: &Snapshot<M>) -> Outcome {
        self.allowed(STATE_OPS)?;
        self.core.clone_from(&s.core);
        self.core.restored = true;
        Ok(())
    }
}
