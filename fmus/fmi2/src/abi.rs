//! The generic implementation behind every exported `fmi2*` function. [`crate::export_fmu!`]
//! instantiates these for one model; nothing here knows about any model.
//!
//! What happens in each call is [`crate::machine::Machine`]'s (the state machine, in safe
//! Rust, shared with in-process hosts); this layer adds what only the C boundary needs:
//! - null and foreign pointers are `fmi2Error`, a panic anywhere becomes `fmi2Fatal` with the
//!   panic message logged;
//! - a refused call returns `fmi2Error` (`fmi2Fatal` after a panic in the model) and logs why;
//! - messages of status Error/Fatal are always passed to the logger; others only when
//!   `loggingOn` and their category is enabled;
//! - FMU states are boxed behind checked pointers, and can be serialized to bytes.

#![allow(clippy::missing_safety_doc)]

use crate::machine::{
    ALL_BUT_FATAL, GETTABLE, Machine, Outcome, Refusal, STATE_OPS, STATUS_STATES, Snapshot, State,
    panic_message,
};
use crate::model::{Level, Model, resource_path};
use crate::variables::{Value, VarType, Vr};
use crate::xml;
use serde::{Deserialize, Serialize};
use std::ffi::{CStr, CString, c_char, c_int};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::PathBuf;

// The C types are declared once, in `fmi2-ffi`, for this layer and for importers alike.
pub use fmi2_ffi::{
    Fmi2Boolean, Fmi2Byte, Fmi2CallbackFunctions, Fmi2CallbackLogger, Fmi2Component,
    Fmi2ComponentEnvironment, Fmi2FmuState, Fmi2Integer, Fmi2Real, Fmi2Status, Fmi2String,
    Fmi2ValueReference,
};

/// `fmi2OK`: the call succeeded.
pub const OK: Fmi2Status = fmi2_ffi::FMI2_OK;
/// `fmi2Warning`: the call succeeded, with a logged warning.
pub const WARNING: Fmi2Status = fmi2_ffi::FMI2_WARNING;
/// `fmi2Discard`: the step was not taken (never returned by these models).
pub const DISCARD: Fmi2Status = fmi2_ffi::FMI2_DISCARD;
/// `fmi2Error`: the call failed; the instance may go on after a rollback or be freed.
pub const ERROR: Fmi2Status = fmi2_ffi::FMI2_ERROR;
/// `fmi2Fatal`: the instance is unusable and may only be freed.
pub const FATAL: Fmi2Status = fmi2_ffi::FMI2_FATAL;

/// `fmi2Type`: only Co-Simulation is provided.
pub const FMI2_COSIMULATION: c_int = fmi2_ffi::FMI2_COSIMULATION;

const MAGIC: u64 = 0x464d_4932_5253_4d44; // "FMI2RSMD"
const STATE_MAGIC: u64 = 0x464d_4932_5253_5354;

/// Where messages go and which ones pass.
pub struct Logger {
    callback: Option<Fmi2CallbackLogger>,
    env: Fmi2ComponentEnvironment,
    name: CString,
    on: bool,
    categories: [bool; xml::LOG_CATEGORIES.len()],
}

impl Logger {
    fn category_index(name: &str) -> Option<usize> {
        xml::LOG_CATEGORIES.iter().position(|(n, _)| *n == name)
    }

    /// Sends `msg` if it passes the filter (Error and Fatal always pass).
    pub fn log(&self, status: Fmi2Status, category: &str, msg: &str) {
        let Some(cb) = self.callback else { return };
        let enabled = match Self::category_index(category) {
            Some(i) => self.categories[i] || self.categories[xml::LOG_CATEGORIES.len() - 1],
            None => true,
        };
        if !(status >= ERROR || (self.on && enabled)) {
            return;
        }
        let cat = CString::new(category).unwrap_or_default();
        let text = CString::new(msg.replace('\0', " ")).unwrap_or_default();
        // SAFETY: the host supplied a logger with the standard signature; "%s" consumes exactly
        // the one string argument passed.
        unsafe {
            cb(
                self.env,
                self.name.as_ptr(),
                status,
                cat.as_ptr(),
                c"%s".as_ptr(),
                text.as_ptr(),
            )
        }
    }

    fn model_sink(&self) -> impl FnMut(Level, &str) + '_ {
        move |level, msg| match level {
            Level::Info => self.log(OK, "logEvents", msg),
            Level::Warning => self.log(WARNING, "logStatusWarning", msg),
            Level::Error => self.log(ERROR, "logStatusError", msg),
        }
    }
}

/// One FMU instance.
pub struct Instance<M: Model> {
    magic: u64,
    log: Logger,
    machine: Machine<M>,
    /// Strings handed out by `fmi2GetString`, valid until the next call (FMI 2.0 §2.1.7).
    string_buffer: Vec<CString>,
}

/// A saved FMU state, as `fmi2GetFMUstate` hands it out.
struct SavedState<M: Model> {
    magic: u64,
    guid: String,
    snapshot: Snapshot<M>,
}

#[derive(Serialize, Deserialize)]
#[serde(bound = "M: Model")]
struct SerializedState<M: Model> {
    format: u32,
    guid: String,
    core: Snapshot<M>,
}

impl<M: Model> Instance<M> {
    fn error(&self, func: &str, msg: &str) -> Fmi2Status {
        self.log
            .log(ERROR, "logStatusError", &format!("{func}: {msg}"));
        ERROR
    }

    /// Logs a refusal of `func` and returns its status.
    fn refused(&self, func: &str, r: Refusal) -> Fmi2Status {
        if r.fatal {
            self.log
                .log(FATAL, "logStatusFatal", &format!("{func}: {}", r.message));
            FATAL
        } else {
            self.error(func, &r.message)
        }
    }

    /// The status of an outcome of `func`, logged when refused.
    fn status(&self, func: &str, r: Outcome) -> Fmi2Status {
        match r {
            Ok(()) => OK,
            Err(e) => self.refused(func, e),
        }
    }

    /// Runs a machine call that may run the model, with the model's messages going to the
    /// host's logger.
    fn drive(
        &mut self,
        func: &str,
        f: impl FnOnce(&mut Machine<M>, Sink) -> Outcome,
    ) -> Fmi2Status {
        let Instance { log, machine, .. } = self;
        let mut sink = log.model_sink();
        let r = f(machine, &mut sink);
        drop(sink);
        self.status(func, r)
    }
}

type Sink<'a> = crate::machine::Sink<'a>;

/// Guards an entry point: null and foreign pointers are errors, panics become `fmi2Fatal`.
unsafe fn guard<M: Model>(
    c: Fmi2Component,
    func: &str,
    f: impl FnOnce(&mut Instance<M>) -> Fmi2Status,
) -> Fmi2Status {
    if c.is_null() {
        return ERROR;
    }
    let p = c as *mut Instance<M>;
    // SAFETY: a non-null component was returned by our fmi2Instantiate; the magic number
    // catches most foreign or freed pointers before they are used further.
    if unsafe { (*p).magic } != MAGIC {
        return ERROR;
    }
    match catch_unwind(AssertUnwindSafe(|| f(unsafe { &mut *p }))) {
        Ok(s) => s,
        Err(payload) => {
            let inst = unsafe { &mut *p };
            inst.machine.make_fatal();
            let why = panic_message(&payload);
            inst.log.log(
                FATAL,
                "logStatusFatal",
                &format!("{func}: internal error (panic): {why}"),
            );
            FATAL
        }
    }
}

unsafe fn cstr<'a>(p: Fmi2String) -> Option<&'a str> {
    if p.is_null() {
        None
    } else {
        unsafe { CStr::from_ptr(p) }.to_str().ok()
    }
}

/// `fmi2Instantiate`.
pub unsafe fn instantiate<M: Model>(
    instance_name: Fmi2String,
    fmu_type: c_int,
    guid: Fmi2String,
    resource_location: Fmi2String,
    functions: *const Fmi2CallbackFunctions,
    _visible: Fmi2Boolean,
    logging_on: Fmi2Boolean,
) -> Fmi2Component {
    let r = catch_unwind(AssertUnwindSafe(|| unsafe {
        instantiate_inner::<M>(
            instance_name,
            fmu_type,
            guid,
            resource_location,
            functions,
            logging_on,
        )
    }));
    r.unwrap_or(std::ptr::null_mut())
}

unsafe fn instantiate_inner<M: Model>(
    instance_name: Fmi2String,
    fmu_type: c_int,
    guid: Fmi2String,
    resource_location: Fmi2String,
    functions: *const Fmi2CallbackFunctions,
    logging_on: Fmi2Boolean,
) -> Fmi2Component {
    // Copy the callbacks: FMI 2.0 does not promise the struct outlives this call.
    let (callback, env) = if functions.is_null() {
        (None, std::ptr::null_mut())
    } else {
        let f = unsafe { &*functions };
        (f.logger, f.component_environment)
    };
    let name = unsafe { cstr(instance_name) }.unwrap_or("");
    let log = Logger {
        callback,
        env,
        name: CString::new(name).unwrap_or_default(),
        on: logging_on != 0,
        categories: [true; xml::LOG_CATEGORIES.len()],
    };
    let fail = |msg: String| {
        log.log(ERROR, "logStatusError", &format!("fmi2Instantiate: {msg}"));
        std::ptr::null_mut()
    };
    if instance_name.is_null() || name.is_empty() {
        return fail("instanceName must be a non-empty string".into());
    }
    if fmu_type != FMI2_COSIMULATION {
        return fail(format!(
            "fmuType {fmu_type} requested, but this FMU supports only Co-Simulation (fmi2CoSimulation = 1)"
        ));
    }
    let Some(guid) = (unsafe { cstr(guid) }) else {
        return fail("fmuGUID is NULL".into());
    };
    let resources = unsafe { cstr(resource_location) }.and_then(resource_path);
    let mut sink = log.model_sink();
    let machine = Machine::<M>::instantiate(name, resources.as_deref(), Some(guid), &mut sink);
    drop(sink);
    match machine {
        Ok(machine) => Box::into_raw(Box::new(Instance {
            magic: MAGIC,
            log,
            machine,
            string_buffer: Vec::new(),
        })) as Fmi2Component,
        Err(e) => fail(e),
    }
}

/// `fmi2FreeInstance`.
pub unsafe fn free_instance<M: Model>(c: Fmi2Component) {
    if c.is_null() {
        return;
    }
    let p = c as *mut Instance<M>;
    if unsafe { (*p).magic } != MAGIC {
        return;
    }
    let _ = catch_unwind(AssertUnwindSafe(|| unsafe {
        (*p).magic = 0;
        drop(Box::from_raw(p));
    }));
}

/// `fmi2SetDebugLogging`.
pub unsafe fn set_debug_logging<M: Model>(
    c: Fmi2Component,
    logging_on: Fmi2Boolean,
    n: usize,
    categories: *const Fmi2String,
) -> Fmi2Status {
    const F: &str = "fmi2SetDebugLogging";
    unsafe {
        guard::<M>(c, F, |inst| {
            if let Err(r) = inst.machine.allowed(ALL_BUT_FATAL) {
                return inst.refused(F, r);
            }
            inst.log.on = logging_on != 0;
            if n == 0 {
                inst.log.categories = [inst.log.on; xml::LOG_CATEGORIES.len()];
                return OK;
            }
            if categories.is_null() {
                return inst.error(F, "categories is NULL");
            }
            let list = std::slice::from_raw_parts(categories, n);
            let mut idx = Vec::with_capacity(n);
            for &p in list {
                match cstr(p).and_then(Logger::category_index) {
                    Some(i) => idx.push(i),
                    None => {
                        let name = cstr(p).unwrap_or("<NULL>").to_string();
                        return inst.error(F, &format!("unknown log category {name}"));
                    }
                }
            }
            for i in idx {
                inst.log.categories[i] = logging_on != 0;
            }
            OK
        })
    }
}

/// `fmi2SetupExperiment`.
pub unsafe fn setup_experiment<M: Model>(
    c: Fmi2Component,
    tolerance_defined: Fmi2Boolean,
    tolerance: Fmi2Real,
    start_time: Fmi2Real,
    stop_time_defined: Fmi2Boolean,
    stop_time: Fmi2Real,
) -> Fmi2Status {
    const F: &str = "fmi2SetupExperiment";
    unsafe {
        guard::<M>(c, F, |inst| {
            let r = inst.machine.setup_experiment(
                (tolerance_defined != 0).then_some(tolerance),
                start_time,
                (stop_time_defined != 0).then_some(stop_time),
            );
            inst.status(F, r)
        })
    }
}

/// `fmi2EnterInitializationMode`.
pub unsafe fn enter_initialization_mode<M: Model>(c: Fmi2Component) -> Fmi2Status {
    const F: &str = "fmi2EnterInitializationMode";
    unsafe {
        guard::<M>(c, F, |inst| {
            let r = inst.machine.enter_initialization();
            inst.status(F, r)
        })
    }
}

/// `fmi2ExitInitializationMode`.
pub unsafe fn exit_initialization_mode<M: Model>(c: Fmi2Component) -> Fmi2Status {
    const F: &str = "fmi2ExitInitializationMode";
    unsafe {
        guard::<M>(c, F, |inst| {
            inst.drive(F, |m, sink| m.exit_initialization(sink))
        })
    }
}

/// `fmi2Terminate`.
pub unsafe fn terminate<M: Model>(c: Fmi2Component) -> Fmi2Status {
    const F: &str = "fmi2Terminate";
    unsafe {
        guard::<M>(c, F, |inst| {
            let r = inst.machine.terminate();
            inst.status(F, r)
        })
    }
}

/// `fmi2Reset`: back to the state right after `fmi2Instantiate`, start values restored.
pub unsafe fn reset<M: Model>(c: Fmi2Component) -> Fmi2Status {
    const F: &str = "fmi2Reset";
    unsafe { guard::<M>(c, F, |inst| inst.drive(F, |m, sink| m.reset(sink))) }
}

/// The value references of a get/set: the array checked for NULL (`values_null`: the value
/// array is NULL).
unsafe fn refs<'a, M: Model>(
    inst: &Instance<M>,
    func: &str,
    vr: *const Fmi2ValueReference,
    n: usize,
    values_null: bool,
) -> Result<&'a [Fmi2ValueReference], Fmi2Status> {
    if n == 0 {
        return Ok(&[]);
    }
    if vr.is_null() || values_null {
        return Err(inst.error(func, "vr or value array is NULL"));
    }
    Ok(unsafe { std::slice::from_raw_parts(vr, n) })
}

/// The common part of the four getters.
pub unsafe fn get<M: Model, T>(
    c: Fmi2Component,
    func: &str,
    vr: *const Fmi2ValueReference,
    n: usize,
    out: *mut T,
    ty: VarType,
    read: impl Fn(&mut Instance<M>, Vr) -> T,
) -> Fmi2Status {
    unsafe {
        guard::<M>(c, func, |inst| {
            if let Err(r) = inst.machine.allowed(GETTABLE) {
                return inst.refused(func, r);
            }
            let list = match refs(inst, func, vr, n, out.is_null()) {
                Ok(l) => l,
                Err(s) => return s,
            };
            let s = inst.drive(func, |m, sink| m.prepare_get(list, ty, sink));
            if s != OK {
                return s;
            }
            if ty == VarType::String {
                inst.string_buffer.clear();
            }
            for (i, &r) in list.iter().enumerate() {
                *out.add(i) = read(inst, r);
            }
            OK
        })
    }
}

/// The common part of the four setters.
pub unsafe fn set<M: Model, T: Copy>(
    c: Fmi2Component,
    func: &str,
    vr: *const Fmi2ValueReference,
    n: usize,
    input: *const T,
    ty: VarType,
    convert: impl Fn(T) -> Option<Value>,
) -> Fmi2Status {
    unsafe {
        set_with::<M, T>(c, func, vr, n, input, |m, list| {
            m.set(list, ty, |i| convert(*input.add(i)))
        })
    }
}

/// `fmi2SetReal`: as [`set`], with the values read as one slice ([`Machine::set_real`]).
pub unsafe fn set_real<M: Model>(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    n: usize,
    input: *const Fmi2Real,
) -> Fmi2Status {
    unsafe {
        set_with::<M, f64>(c, "fmi2SetReal", vr, n, input, |m, list| {
            let x: &[f64] = if list.is_empty() {
                &[]
            } else {
                std::slice::from_raw_parts(input, list.len())
            };
            m.set_real(list, x)
        })
    }
}

/// The state check and the references of a setter, then `write` with the machine and them.
unsafe fn set_with<M: Model, T>(
    c: Fmi2Component,
    func: &str,
    vr: *const Fmi2ValueReference,
    n: usize,
    input: *const T,
    write: impl FnOnce(&mut Machine<M>, &[Vr]) -> Outcome,
) -> Fmi2Status {
    unsafe {
        guard::<M>(c, func, |inst| {
            if let Err(r) = inst.machine.allowed(SETTABLE) {
                return inst.refused(func, r);
            }
            let list = match refs(inst, func, vr, n, input.is_null()) {
                Ok(l) => l,
                Err(s) => return s,
            };
            let r = write(&mut inst.machine, list);
            inst.status(func, r)
        })
    }
}

/// States in which some variable can be set.
const SETTABLE: &[State] = &[
    State::Instantiated,
    State::Initialization,
    State::StepComplete,
];

/// `fmi2GetString` helper: the returned pointer stays valid until the next `fmi2GetString`.
pub fn read_string<M: Model>(inst: &mut Instance<M>, vr: Vr) -> Fmi2String {
    let s = CString::new(inst.machine.values().string(vr).replace('\0', " ")).unwrap_or_default();
    inst.string_buffer.push(s);
    inst.string_buffer.last().expect("just pushed").as_ptr()
}

/// `fmi2GetReal` helper.
pub fn read_real<M: Model>(inst: &mut Instance<M>, vr: Vr) -> f64 {
    inst.machine.values().real(vr)
}
/// `fmi2GetInteger` helper.
pub fn read_int<M: Model>(inst: &mut Instance<M>, vr: Vr) -> c_int {
    inst.machine.values().int(vr)
}
/// `fmi2GetBoolean` helper.
pub fn read_bool<M: Model>(inst: &mut Instance<M>, vr: Vr) -> c_int {
    inst.machine.values().boolean(vr) as c_int
}

/// `fmi2SetString` converter (NULL is rejected).
///
/// # Safety
/// `p` is NULL or a NUL-terminated string.
pub unsafe fn string_value(p: Fmi2String) -> Option<Value> {
    unsafe { cstr(p) }.map(|s| Value::String(s.to_string()))
}

/// `fmi2SetRealInputDerivatives`: first-order derivatives of Real inputs for the next step.
pub unsafe fn set_real_input_derivatives<M: Model>(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    n: usize,
    order: *const Fmi2Integer,
    value: *const Fmi2Real,
) -> Fmi2Status {
    const F: &str = "fmi2SetRealInputDerivatives";
    unsafe {
        guard::<M>(c, F, |inst| {
            if let Err(r) = inst.machine.allowed(SETTABLE) {
                return inst.refused(F, r);
            }
            if !M::info().can_interpolate_inputs {
                return inst.error(
                    F,
                    "this FMU does not interpolate inputs (canInterpolateInputs=false)",
                );
            }
            let list = match refs(inst, F, vr, n, value.is_null() || order.is_null()) {
                Ok(l) => l,
                Err(s) => return s,
            };
            let r =
                inst.machine
                    .set_real_input_derivatives(list, |i| *order.add(i), |i| *value.add(i));
            inst.status(F, r)
        })
    }
}

/// `fmi2GetRealOutputDerivatives`: not provided (maxOutputDerivativeOrder = 0).
pub unsafe fn get_real_output_derivatives<M: Model>(c: Fmi2Component) -> Fmi2Status {
    unsafe {
        guard::<M>(c, "fmi2GetRealOutputDerivatives", |inst| {
            inst.error(
                "fmi2GetRealOutputDerivatives",
                "not provided by this FMU (maxOutputDerivativeOrder=0)",
            )
        })
    }
}

/// `fmi2GetDirectionalDerivative`: not provided (providesDirectionalDerivative = false).
pub unsafe fn get_directional_derivative<M: Model>(c: Fmi2Component) -> Fmi2Status {
    unsafe {
        guard::<M>(c, "fmi2GetDirectionalDerivative", |inst| {
            inst.error(
                "fmi2GetDirectionalDerivative",
                "not provided by this FMU (providesDirectionalDerivative=false)",
            )
        })
    }
}

/// `fmi2DoStep`.
pub unsafe fn do_step<M: Model>(
    c: Fmi2Component,
    t: Fmi2Real,
    h: Fmi2Real,
    _no_set_prior: Fmi2Boolean,
) -> Fmi2Status {
    const F: &str = "fmi2DoStep";
    unsafe { guard::<M>(c, F, |inst| inst.drive(F, |m, sink| m.do_step(t, h, sink))) }
}

/// `fmi2CancelStep`: steps are synchronous, so no step can be in progress.
pub unsafe fn cancel_step<M: Model>(c: Fmi2Component) -> Fmi2Status {
    unsafe {
        guard::<M>(c, "fmi2CancelStep", |inst| {
            inst.error(
                "fmi2CancelStep",
                "no step in progress (canRunAsynchronuously=false; fmi2DoStep never returns fmi2Pending)",
            )
        })
    }
}

/// The common part of the five status getters: `read` gives the value, or `None` for a status
/// this FMU does not have (then `fmi2Discard`, as the standard prescribes).
unsafe fn status<M: Model, T>(
    c: Fmi2Component,
    func: &str,
    value: *mut T,
    read: impl FnOnce(&Instance<M>) -> Option<T>,
) -> Fmi2Status {
    unsafe {
        guard::<M>(c, func, |inst| {
            if let Err(r) = inst.machine.allowed(STATUS_STATES) {
                return inst.refused(func, r);
            }
            if value.is_null() {
                return inst.error(func, "value is NULL");
            }
            match read(inst) {
                Some(v) => {
                    *value = v;
                    OK
                }
                None => DISCARD,
            }
        })
    }
}

/// `fmi2GetStatus`: fmi2DoStepStatus only exists for asynchronous steps, so always Discard.
pub unsafe fn get_status<M: Model>(
    c: Fmi2Component,
    _kind: c_int,
    value: *mut Fmi2Status,
) -> Fmi2Status {
    unsafe { status::<M, _>(c, "fmi2GetStatus", value, |_| None) }
}

/// `fmi2GetRealStatus`: `fmi2LastSuccessfulTime` (kind 2).
pub unsafe fn get_real_status<M: Model>(
    c: Fmi2Component,
    kind: c_int,
    value: *mut Fmi2Real,
) -> Fmi2Status {
    unsafe {
        status::<M, _>(c, "fmi2GetRealStatus", value, |inst| {
            (kind == 2).then_some(inst.machine.time())
        })
    }
}

/// `fmi2GetIntegerStatus`: no integer status is defined for Co-Simulation.
pub unsafe fn get_integer_status<M: Model>(
    c: Fmi2Component,
    _kind: c_int,
    value: *mut Fmi2Integer,
) -> Fmi2Status {
    unsafe { status::<M, _>(c, "fmi2GetIntegerStatus", value, |_| None) }
}

/// `fmi2GetBooleanStatus`: `fmi2Terminated` (kind 3); the models never ask to stop early.
pub unsafe fn get_boolean_status<M: Model>(
    c: Fmi2Component,
    kind: c_int,
    value: *mut Fmi2Boolean,
) -> Fmi2Status {
    unsafe {
        status::<M, _>(c, "fmi2GetBooleanStatus", value, |_| {
            (kind == 3).then_some(0)
        })
    }
}

/// `fmi2GetStringStatus`: `fmi2PendingStatus` only exists for asynchronous steps.
pub unsafe fn get_string_status<M: Model>(
    c: Fmi2Component,
    _kind: c_int,
    value: *mut Fmi2String,
) -> Fmi2Status {
    unsafe { status::<M, _>(c, "fmi2GetStringStatus", value, |_| None) }
}

unsafe fn saved<'a, M: Model>(
    inst: &Instance<M>,
    func: &str,
    s: Fmi2FmuState,
) -> Result<&'a mut SavedState<M>, Fmi2Status> {
    if s.is_null() {
        return Err(inst.error(func, "FMUstate is NULL"));
    }
    let p = s as *mut SavedState<M>;
    if unsafe { (*p).magic } != STATE_MAGIC {
        return Err(inst.error(func, "FMUstate was not created by this FMU"));
    }
    let st = unsafe { &mut *p };
    if st.guid != inst.machine.guid() {
        return Err(inst.error(
            func,
            "FMUstate belongs to an FMU with another interface (GUID)",
        ));
    }
    Ok(st)
}

/// Refused (logged) unless the FMU-state calls are allowed now.
fn state_ops<M: Model>(inst: &Instance<M>, func: &str) -> Result<(), Fmi2Status> {
    inst.machine
        .allowed(STATE_OPS)
        .map_err(|r| inst.refused(func, r))
}

/// `fmi2GetFMUstate`: a copy of the model, its values and the state machine; an existing
/// state passed in `*state` is overwritten in place.
pub unsafe fn get_fmu_state<M: Model>(c: Fmi2Component, state: *mut Fmi2FmuState) -> Fmi2Status {
    const F: &str = "fmi2GetFMUstate";
    unsafe {
        guard::<M>(c, F, |inst| {
            if let Err(s) = state_ops(inst, F) {
                return s;
            }
            if state.is_null() {
                return inst.error(F, "FMUstate pointer is NULL");
            }
            if !(*state).is_null() {
                return match saved::<M>(inst, F, *state) {
                    Ok(st) => {
                        let r = inst.machine.snapshot_into(&mut st.snapshot);
                        inst.status(F, r)
                    }
                    Err(s) => s,
                };
            }
            match inst.machine.snapshot() {
                Ok(snapshot) => {
                    let b = Box::new(SavedState {
                        magic: STATE_MAGIC,
                        guid: inst.machine.guid().to_string(),
                        snapshot,
                    });
                    *state = Box::into_raw(b) as Fmi2FmuState;
                    OK
                }
                Err(r) => inst.refused(F, r),
            }
        })
    }
}

/// `fmi2SetFMUstate`: restores everything; the next step may start at the restored time.
pub unsafe fn set_fmu_state<M: Model>(c: Fmi2Component, state: Fmi2FmuState) -> Fmi2Status {
    const F: &str = "fmi2SetFMUstate";
    unsafe {
        guard::<M>(c, F, |inst| {
            if let Err(s) = state_ops(inst, F) {
                return s;
            }
            match saved::<M>(inst, F, state) {
                Ok(st) => {
                    let r = inst.machine.restore(&st.snapshot);
                    inst.status(F, r)
                }
                Err(s) => s,
            }
        })
    }
}

/// `fmi2FreeFMUstate`: frees and sets `*state` to NULL.
pub unsafe fn free_fmu_state<M: Model>(c: Fmi2Component, state: *mut Fmi2FmuState) -> Fmi2Status {
    const F: &str = "fmi2FreeFMUstate";
    unsafe {
        guard::<M>(c, F, |inst| {
            if let Err(s) = state_ops(inst, F) {
                return s;
            }
            if state.is_null() {
                return inst.error(F, "FMUstate pointer is NULL");
            }
            if (*state).is_null() {
                return OK;
            }
            if let Err(s) = saved::<M>(inst, F, *state) {
                return s;
            }
            let p = *state as *mut SavedState<M>;
            (*p).magic = 0;
            drop(Box::from_raw(p));
            *state = std::ptr::null_mut();
            OK
        })
    }
}

const SERIAL_FORMAT: u32 = 1;

fn serialize_snapshot<M: Model>(guid: &str, core: &Snapshot<M>) -> Result<Vec<u8>, String> {
    #[derive(Serialize)]
    #[serde(bound = "M: Model")]
    struct Ref<'a, M: Model> {
        format: u32,
        guid: &'a str,
        core: &'a Snapshot<M>,
    }
    let bytes = serde_json::to_vec(&Ref {
        format: SERIAL_FORMAT,
        guid,
        core,
    })
    .map_err(|e| format!("cannot serialize the FMU state: {e}"))?;
    // JSON has no NaN or infinity (serde_json writes null), so such a state would serialize to
    // bytes that fmi2DeSerializeFMUstate refuses: refuse it here instead (found by fuzzing).
    if serde_json::from_slice::<SerializedState<M>>(&bytes).is_err() {
        return Err(
            "cannot serialize the FMU state: it holds a NaN or an infinite number, which its \
             serialized form (JSON) cannot carry"
                .into(),
        );
    }
    Ok(bytes)
}

/// The bytes of a saved state (checked to be one of this FMU's), or the error status.
unsafe fn serialized<M: Model>(
    inst: &Instance<M>,
    func: &str,
    state: Fmi2FmuState,
) -> Result<Vec<u8>, Fmi2Status> {
    let st = unsafe { saved::<M>(inst, func, state) }?;
    serialize_snapshot(&st.guid, &st.snapshot).map_err(|e| inst.error(func, &e))
}

/// `fmi2SerializedFMUstateSize`.
pub unsafe fn serialized_fmu_state_size<M: Model>(
    c: Fmi2Component,
    state: Fmi2FmuState,
    size: *mut usize,
) -> Fmi2Status {
    const F: &str = "fmi2SerializedFMUstateSize";
    unsafe {
        guard::<M>(c, F, |inst| {
            if let Err(s) = state_ops(inst, F) {
                return s;
            }
            if size.is_null() {
                return inst.error(F, "size is NULL");
            }
            match serialized::<M>(inst, F, state) {
                Ok(b) => {
                    *size = b.len();
                    OK
                }
                Err(s) => s,
            }
        })
    }
}

/// `fmi2SerializeFMUstate`: a self-describing byte string (JSON with the GUID), readable by any
/// instance of the same FMU, in this process or another.
pub unsafe fn serialize_fmu_state<M: Model>(
    c: Fmi2Component,
    state: Fmi2FmuState,
    out: *mut Fmi2Byte,
    size: usize,
) -> Fmi2Status {
    const F: &str = "fmi2SerializeFMUstate";
    unsafe {
        guard::<M>(c, F, |inst| {
            if let Err(s) = state_ops(inst, F) {
                return s;
            }
            if out.is_null() {
                return inst.error(F, "serializedState is NULL");
            }
            match serialized::<M>(inst, F, state) {
                Ok(b) if b.len() <= size => {
                    std::ptr::copy_nonoverlapping(b.as_ptr() as *const Fmi2Byte, out, b.len());
                    OK
                }
                Ok(b) => inst.error(F, &format!("buffer of {size} bytes, {} needed", b.len())),
                Err(s) => s,
            }
        })
    }
}

/// `fmi2DeSerializeFMUstate`: a new FMU state from bytes of `fmi2SerializeFMUstate`.
pub unsafe fn deserialize_fmu_state<M: Model>(
    c: Fmi2Component,
    bytes: *const Fmi2Byte,
    size: usize,
    state: *mut Fmi2FmuState,
) -> Fmi2Status {
    const F: &str = "fmi2DeSerializeFMUstate";
    unsafe {
        guard::<M>(c, F, |inst| {
            if let Err(s) = state_ops(inst, F) {
                return s;
            }
            if bytes.is_null() || state.is_null() {
                return inst.error(F, "serializedState or FMUstate is NULL");
            }
            let data = std::slice::from_raw_parts(bytes as *const u8, size);
            let n = inst.machine.variable_count();
            let parsed: SerializedState<M> =
                match crate::declare::with_vr_limit(n, || serde_json::from_slice(data)) {
                    Ok(p) => p,
                    Err(e) => return inst.error(F, &format!("not a state of this FMU: {e}")),
                };
            if parsed.format != SERIAL_FORMAT {
                return inst.error(F, &format!("state format {} not supported", parsed.format));
            }
            if parsed.guid != inst.machine.guid() {
                return inst.error(F, "state belongs to an FMU with another interface (GUID)");
            }
            if let Err(r) = inst.machine.check_snapshot(&parsed.core) {
                return inst.error(F, &format!("not a state of this FMU: {}", r.message));
            }
            if !(*state).is_null() {
                match saved::<M>(inst, F, *state) {
                    Ok(st) => {
                        st.snapshot = parsed.core;
                        return OK;
                    }
                    Err(s) => return s,
                }
            }
            let b = Box::new(SavedState {
                magic: STATE_MAGIC,
                guid: parsed.guid,
                snapshot: parsed.core,
            });
            *state = Box::into_raw(b) as Fmi2FmuState;
            OK
        })
    }
}

/// The model description for the given resources folder (used by the packager through the
/// exported `fmi2rsModelDescription`, so the XML comes from the shipped binary itself).
pub fn model_description_for<M: Model>(
    resources: Option<&std::path::Path>,
) -> Result<String, String> {
    let table = M::variables(resources)?;
    xml::model_description(&M::info(), &table)
}

/// `fmi2rsModelDescription(resourcesDir)`: a malloc-free C string the caller releases with
/// `fmi2rsFreeString`; NULL on failure, with the reason in the same form prefixed "error: ".
pub unsafe fn export_model_description<M: Model>(resources_dir: *const c_char) -> *mut c_char {
    let r = catch_unwind(|| {
        let dir = unsafe { cstr(resources_dir) }.map(PathBuf::from);
        match model_description_for::<M>(dir.as_deref()) {
            Ok(x) => x,
            Err(e) => format!("error: {e}"),
        }
    })
    .unwrap_or_else(|p| format!("error: panic: {}", panic_message(&p)));
    CString::new(r).unwrap_or_default().into_raw()
}

/// Releases a string from `fmi2rsModelDescription`.
pub unsafe fn free_string(p: *mut c_char) {
    if !p.is_null() {
        drop(unsafe { CString::from_raw(p) });
    }
}
