//! What a model implements. The export layer (see [`crate::export_fmu`]) owns everything else:
//! the state machine, argument checks, logging, panics, FMU state and the XML.

use crate::declare::{Ref, Scalar, Var};
use crate::variables::{Value, VarType, VariableTable, Vr};
use serde::{Deserialize, Serialize, de::DeserializeOwned};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The current values of every variable, indexed by value reference. Parameters and inputs are
/// written here by the layer when the host sets them; the model writes its outputs here.
/// It is part of the FMU state, so a rolled-back FMU also rolls back its inputs.
///
/// The Integer, Boolean and String values are shared between copies until one is set (in a
/// co-simulation they are parameters or rarely set inputs), so saving and restoring a state —
/// once per iteration of an iterative master — copies the Reals only, into the buffers already
/// there ([`Clone::clone_from`]).
#[derive(Debug, Serialize, Deserialize)]
pub struct Values {
    real: Vec<f64>,
    int: Arc<Vec<i32>>,
    boolean: Arc<Vec<bool>>,
    string: Arc<Vec<String>>,
    /// First time derivative of each Real input set by `fmi2SetRealInputDerivatives` for the
    /// coming step (zero unless the host set one; cleared after every step).
    der: Vec<f64>,
}

impl Values {
    /// Values holding each variable's start value (zero / false / empty where it has none).
    pub fn from_table(table: &VariableTable) -> Self {
        let n = table.len();
        let mut real = vec![0.0; n];
        let mut int = vec![0; n];
        let mut boolean = vec![false; n];
        let mut string = vec![String::new(); n];
        for var in table.variables() {
            let i = var.vr as usize;
            match &var.start {
                Some(Value::Real(x)) => real[i] = *x,
                Some(Value::Integer(x)) => int[i] = *x,
                Some(Value::Boolean(x)) => boolean[i] = *x,
                Some(Value::String(x)) => string[i] = x.clone(),
                None => {}
            }
        }
        Values {
            real,
            int: Arc::new(int),
            boolean: Arc::new(boolean),
            string: Arc::new(string),
            der: vec![0.0; n],
        }
    }

    /// Real value of `vr`.
    #[inline]
    pub fn real(&self, vr: impl Ref<f64>) -> f64 {
        self.real[vr.vr() as usize]
    }
    /// Sets the Real value of `vr` (the model sets its outputs this way).
    #[inline]
    pub fn set_real(&mut self, vr: impl Ref<f64>, x: f64) {
        self.real[vr.vr() as usize] = x;
    }
    /// Time derivative of Real input `vr` over the coming step (0 when none was given).
    #[inline]
    pub fn der(&self, vr: impl Ref<f64>) -> f64 {
        self.der[vr.vr() as usize]
    }
    /// Value of input `vr` at time `tau` after the start of the step, using its derivative.
    #[inline]
    pub fn real_at(&self, vr: impl Ref<f64>, tau: f64) -> f64 {
        let i = vr.vr() as usize;
        self.real[i] + self.der[i] * tau
    }
    /// Sets the time derivative of Real input `vr` for the coming step, as
    /// `fmi2SetRealInputDerivatives` does (public for hosts that drive a model in-process,
    /// e.g. `cosim::inprocess`).
    #[inline]
    pub fn set_der(&mut self, vr: Vr, d: f64) {
        self.der[vr as usize] = d;
    }
    /// Clears every input derivative, as the layer does after each successful step (public for
    /// in-process hosts).
    pub fn clear_derivatives(&mut self) {
        self.der.iter_mut().for_each(|d| *d = 0.0);
    }
    /// Integer value of `vr`.
    pub fn int(&self, vr: impl Ref<i32>) -> i32 {
        self.int[vr.vr() as usize]
    }
    /// Sets the Integer value of `vr`.
    pub fn set_int(&mut self, vr: impl Ref<i32>, x: i32) {
        Arc::make_mut(&mut self.int)[vr.vr() as usize] = x;
    }
    /// Boolean value of `vr`.
    pub fn boolean(&self, vr: impl Ref<bool>) -> bool {
        self.boolean[vr.vr() as usize]
    }
    /// Sets the Boolean value of `vr`.
    pub fn set_boolean(&mut self, vr: impl Ref<bool>, x: bool) {
        Arc::make_mut(&mut self.boolean)[vr.vr() as usize] = x;
    }
    /// String value of `vr`.
    pub fn string(&self, vr: impl Ref<String>) -> &str {
        &self.string[vr.vr() as usize]
    }
    /// Sets the String value of `vr`.
    pub fn set_string(&mut self, vr: impl Ref<String>, x: &str) {
        Arc::make_mut(&mut self.string)[vr.vr() as usize] = x.to_string();
    }
    /// The value of a typed handle.
    #[inline]
    pub fn get<T: Scalar>(&self, h: Var<T>) -> T {
        T::get(self, h.vr())
    }
    /// Sets the value of a typed handle.
    #[inline]
    pub fn set<T: Scalar>(&mut self, h: Var<T>, x: T) {
        T::set(self, h.vr(), x)
    }
    /// Writes Real values whose references the caller checked.
    #[inline]
    pub(crate) fn set_reals(&mut self, vr: &[Vr], x: &[f64]) {
        for (&r, &v) in vr.iter().zip(x) {
            self.real[r as usize] = v;
        }
    }
    pub(crate) fn set_any(&mut self, vr: Vr, t: VarType, x: Value) {
        let i = vr as usize;
        match (t, x) {
            (VarType::Real, Value::Real(x)) => self.real[i] = x,
            // An unchanged value keeps the shared copy shared.
            (VarType::Integer, Value::Integer(x)) if self.int[i] != x => {
                Arc::make_mut(&mut self.int)[i] = x
            }
            (VarType::Boolean, Value::Boolean(x)) if self.boolean[i] != x => {
                Arc::make_mut(&mut self.boolean)[i] = x
            }
            (VarType::String, Value::String(x)) if self.string[i] != x => {
                Arc::make_mut(&mut self.string)[i] = x
            }
            (VarType::Integer | VarType::Boolean | VarType::String, _) => {}
            _ => unreachable!("type checked by the caller"),
        }
    }
    /// Whether these values have a slot for every value reference of `table` (values read
    /// from a serialized FMU state are untrusted bytes).
    pub(crate) fn fits(&self, table: &VariableTable) -> bool {
        let n = table.len();
        [
            self.real.len(),
            self.int.len(),
            self.boolean.len(),
            self.string.len(),
            self.der.len(),
        ]
        .iter()
        .all(|&len| len == n)
    }
}

impl Clone for Values {
    fn clone(&self) -> Self {
        Values {
            real: self.real.clone(),
            int: self.int.clone(),
            boolean: self.boolean.clone(),
            string: self.string.clone(),
            der: self.der.clone(),
        }
    }
    fn clone_from(&mut self, source: &Self) {
        let Values {
            real,
            int,
            boolean,
            string,
            der,
        } = self;
        real.clone_from(&source.real);
        int.clone_from(&source.int);
        boolean.clone_from(&source.boolean);
        string.clone_from(&source.string);
        der.clone_from(&source.der);
    }
}

/// Severity of a model's log message; mapped onto the FMI status and category.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Level {
    /// `fmi2OK`, category `logEvents`: what the model did (modes found, sizes chosen).
    Info,
    /// `fmi2Warning`, category `logStatusWarning`.
    Warning,
    /// `fmi2Error`, category `logStatusError`.
    Error,
}

/// What the layer gives a model besides its values.
pub struct Context<'a> {
    /// The instance name given to `fmi2Instantiate`.
    pub instance_name: &'a str,
    /// The FMU's `resources/` folder, decoded from `fmuResourceLocation`.
    pub resources: Option<&'a Path>,
    /// `startTime` from `fmi2SetupExperiment` (0 before it).
    pub start_time: f64,
    /// `stopTime` when the host defined one: size what spans the run from it.
    pub stop_time: Option<f64>,
    /// `tolerance` when the host defined one.
    pub tolerance: Option<f64>,
    /// The variable table of this instance.
    pub table: &'a VariableTable,
    pub(crate) sink: &'a mut dyn FnMut(Level, &str),
}

impl<'a> Context<'a> {
    /// A context for driving a model in-process, without the C ABI (e.g. `cosim::inprocess`);
    /// `sink` receives every message the model logs (no filtering).
    pub fn new(
        instance_name: &'a str,
        resources: Option<&'a Path>,
        start_time: f64,
        stop_time: Option<f64>,
        tolerance: Option<f64>,
        table: &'a VariableTable,
        sink: &'a mut dyn FnMut(Level, &str),
    ) -> Self {
        Context {
            instance_name,
            resources,
            start_time,
            stop_time,
            tolerance,
            table,
            sink,
        }
    }

    /// Sends a message to the host's logger (subject to `fmi2SetDebugLogging`).
    pub fn log(&mut self, level: Level, msg: &str) {
        (self.sink)(level, msg)
    }
    /// Shorthand for an informative message.
    pub fn info(&mut self, msg: &str) {
        self.log(Level::Info, msg)
    }
    /// Shorthand for a warning.
    pub fn warn(&mut self, msg: &str) {
        self.log(Level::Warning, msg)
    }
    /// The value reference of `name`, or an error naming it (for models that look up their
    /// ports by name).
    pub fn vr(&self, name: &str) -> Result<Vr, String> {
        self.table
            .vr(name)
            .ok_or_else(|| format!("no variable named {name}"))
    }
}

/// What the packager and the binary need to know about a model besides its variables.
#[derive(Clone, Debug)]
pub struct ModelInfo {
    /// `modelName` (free text).
    pub name: &'static str,
    /// `modelIdentifier`: the shared library's file stem, `lib` prefix removed by the packager.
    pub identifier: &'static str,
    /// One-line description for the XML.
    pub description: &'static str,
    /// `canInterpolateInputs`: the model uses [`Values::der`] within a step.
    pub can_interpolate_inputs: bool,
    /// `canHandleVariableCommunicationStepSize`.
    pub variable_step: bool,
    /// `<DefaultExperiment>`: start, stop, step size.
    pub default_experiment: Option<(f64, f64, f64)>,
}

/// A model behind an FMI 2.0 Co-Simulation interface.
///
/// The whole model (`Self`) plus its [`Values`] is the FMU state: `Clone` gives
/// `fmi2GetFMUstate`, serde gives serialization. Keep large read-only data (wind fields,
/// mode shapes) behind an `Arc` so that saving a state for rollback stays cheap.
pub trait Model: Clone + Send + Serialize + DeserializeOwned + 'static {
    /// Static facts about the model.
    fn info() -> ModelInfo;

    /// Declares the variables. `resources` is the FMU's resources folder (it holds
    /// `layout.json` where the model has one); the packager calls this with the folder it is
    /// about to zip, the binary at instantiation with the unpacked one.
    fn variables(resources: Option<&Path>) -> Result<VariableTable, String>;

    /// Creates the model at `fmi2Instantiate` (and again at `fmi2Reset`). Parameters are not
    /// set yet: do only what does not depend on them.
    fn instantiate(ctx: &mut Context) -> Result<Self, String>;

    /// Computes outputs and calculated parameters from the current parameters and inputs while
    /// in initialization mode (called before `fmi2Get*` when something was set since the last
    /// call). The default does nothing.
    fn calculate_initial(
        &mut self,
        _values: &mut Values,
        _ctx: &mut Context,
    ) -> Result<(), String> {
        Ok(())
    }

    /// `fmi2ExitInitializationMode`: build what depends on parameters (modes, fields,
    /// equilibrium), then write every output for the start time. The default is
    /// [`Model::calculate_initial`], which suits a model whose initial outputs already are its
    /// start state.
    fn exit_initialization(
        &mut self,
        values: &mut Values,
        ctx: &mut Context,
    ) -> Result<(), String> {
        self.calculate_initial(values, ctx)
    }

    /// Advances from `t` to `t + h` with the inputs in `values` (and their derivatives where
    /// the host set them), then writes the outputs at `t + h`.
    fn do_step(
        &mut self,
        values: &mut Values,
        t: f64,
        h: f64,
        ctx: &mut Context,
    ) -> Result<(), String>;
}

/// Decodes an `fmuResourceLocation` URI into a folder. Hosts pass `file:/p`, `file:///p` and
/// `file:////p` for the same absolute path (FMI 2.0 §2.1.9 asks for RFC 3986, but FMPy and
/// others differ); percent-escapes are decoded.
pub fn resource_path(uri: &str) -> Option<PathBuf> {
    let rest = uri.strip_prefix("file:")?;
    let rest = rest.strip_prefix("//localhost").unwrap_or(rest);
    let trimmed = rest.trim_start_matches('/');
    let mut bytes = Vec::with_capacity(trimmed.len() + 1);
    bytes.push(b'/');
    let raw = trimmed.as_bytes();
    let mut i = 0;
    while i < raw.len() {
        if raw[i] == b'%' && i + 2 < raw.len() {
            let hex = std::str::from_utf8(&raw[i + 1..i + 3]).ok()?;
            bytes.push(u8::from_str_radix(hex, 16).ok()?);
            i += 3;
        } else {
            bytes.push(raw[i]);
            i += 1;
        }
    }
    use std::os::unix::ffi::OsStringExt;
    Some(PathBuf::from(std::ffi::OsString::from_vec(bytes)))
}
