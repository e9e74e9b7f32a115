//! # fmi2 — the FMI 2.0 Co-Simulation C ABI, written once
//!
//! A model implements [`Model`] (its variable table, instantiate, initialization, a step) and
//! declares each variable once, as a field of [`variables!`] (shared groups of ports with
//! [`record!`]): value references, the table, the XML and typed handles follow from it. One
//! [`export_fmu!`] invocation in a `cdylib` crate emits all 34 common and co-simulation
//! functions of FMI 2.0 plus `fmi2rsModelDescription`, which the packager calls to generate
//! `modelDescription.xml` from the very binary it ships.
//!
//! The layer owns the state machine, argument checks, panics (→ `fmi2Fatal`), the logger,
//! FMU state get/set/serialize and the XML; see [`abi`] for the rules. The C types are
//! [`ffi`]'s (crate `fmi2-ffi`). `fmus/oscillator` is the worked example.

#![warn(missing_docs)]

pub mod abi;
/// The FMI 2.0 C types, shared with importers.
pub use fmi2_ffi as ffi;
pub mod declare;
pub mod machine;
pub mod model;
pub mod units;
pub mod variables;
pub mod xml;

pub use declare::{Deps, Indices, Kind, Ref, Scalar, Shape, Var, vrs_of};
pub use model::{Context, Level, Model, ModelInfo, Values, resource_path};
pub use variables::{
    Bound, Causality, Initial, Phase, Range, Value, VarType, Variability, Variable, VariableTable,
    Vr,
};

/// Implements `Clone` for a struct field by field, with a `clone_from` that clones every field
/// into the one already there (`Vec`s keep their buffers): `fmi2::clone_by_fields!(Model { a,
/// b, c });` lists every field (a missing one does not compile). The layer saves and restores a
/// model with `clone_from` (`fmi2GetFMUstate` into the same slot, `fmi2SetFMUstate`), which an
/// iterative master does once per iteration; a derived `Clone` allocates every buffer anew.
#[macro_export]
macro_rules! clone_by_fields {
    ($t:ident { $($f:ident),* $(,)? }) => {
        impl Clone for $t {
            fn clone(&self) -> Self {
                $t { $($f: self.$f.clone()),* }
            }
            fn clone_from(&mut self, source: &Self) {
                let $t { $($f),* } = self;
                $($f.clone_from(&source.$f);)*
            }
        }
    };
}

/// Exports the FMI 2.0 Co-Simulation API for one model type. Use once, in a `cdylib` crate:
/// `fmi2::export_fmu!(my_model::MyModel);`. Keep it out of a crate that other binaries link
/// with further models (their `fmi2*` symbols would clash): the FMUs here put it in a one-line
/// crate beside the model's (`fmus/<name>/fmu`).
#[macro_export]
macro_rules! export_fmu {
    ($model:ty) => {
        #[allow(non_snake_case, clippy::missing_safety_doc)]
        mod __fmi2_exports {
            use super::*;
            use std::ffi::{c_char, c_int, c_void};
            use $crate::abi::{self, *};
            type M = $model;

            #[unsafe(no_mangle)]
            pub extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
                c"default".as_ptr()
            }
            #[unsafe(no_mangle)]
            pub extern "C" fn fmi2GetVersion() -> *const c_char {
                c"2.0".as_ptr()
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SetDebugLogging(
                c: Fmi2Component,
                on: Fmi2Boolean,
                n: usize,
                cats: *const Fmi2String,
            ) -> Fmi2Status {
                unsafe { abi::set_debug_logging::<M>(c, on, n, cats) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2Instantiate(
                name: Fmi2String,
                ty: c_int,
                guid: Fmi2String,
                res: Fmi2String,
                f: *const Fmi2CallbackFunctions,
                visible: Fmi2Boolean,
                logging: Fmi2Boolean,
            ) -> Fmi2Component {
                unsafe { abi::instantiate::<M>(name, ty, guid, res, f, visible, logging) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2FreeInstance(c: Fmi2Component) {
                unsafe { abi::free_instance::<M>(c) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SetupExperiment(
                c: Fmi2Component,
                tol_defined: Fmi2Boolean,
                tol: Fmi2Real,
                start: Fmi2Real,
                stop_defined: Fmi2Boolean,
                stop: Fmi2Real,
            ) -> Fmi2Status {
                unsafe {
                    abi::setup_experiment::<M>(c, tol_defined, tol, start, stop_defined, stop)
                }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2EnterInitializationMode(c: Fmi2Component) -> Fmi2Status {
                unsafe { abi::enter_initialization_mode::<M>(c) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2ExitInitializationMode(c: Fmi2Component) -> Fmi2Status {
                unsafe { abi::exit_initialization_mode::<M>(c) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2Terminate(c: Fmi2Component) -> Fmi2Status {
                unsafe { abi::terminate::<M>(c) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2Reset(c: Fmi2Component) -> Fmi2Status {
                unsafe { abi::reset::<M>(c) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetReal(
                c: Fmi2Component,
                vr: *const Fmi2ValueReference,
                n: usize,
                v: *mut Fmi2Real,
            ) -> Fmi2Status {
                unsafe {
                    abi::get::<M, _>(
                        c,
                        "fmi2GetReal",
                        vr,
                        n,
                        v,
                        $crate::VarType::Real,
                        abi::read_real,
                    )
                }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetInteger(
                c: Fmi2Component,
                vr: *const Fmi2ValueReference,
                n: usize,
                v: *mut Fmi2Integer,
            ) -> Fmi2Status {
                unsafe {
                    abi::get::<M, _>(
                        c,
                        "fmi2GetInteger",
                        vr,
                        n,
                        v,
                        $crate::VarType::Integer,
                        abi::read_int,
                    )
                }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetBoolean(
                c: Fmi2Component,
                vr: *const Fmi2ValueReference,
                n: usize,
                v: *mut Fmi2Boolean,
            ) -> Fmi2Status {
                unsafe {
                    abi::get::<M, _>(
                        c,
                        "fmi2GetBoolean",
                        vr,
                        n,
                        v,
                        $crate::VarType::Boolean,
                        abi::read_bool,
                    )
                }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetString(
                c: Fmi2Component,
                vr: *const Fmi2ValueReference,
                n: usize,
                v: *mut Fmi2String,
            ) -> Fmi2Status {
                unsafe {
                    abi::get::<M, _>(
                        c,
                        "fmi2GetString",
                        vr,
                        n,
                        v,
                        $crate::VarType::String,
                        abi::read_string,
                    )
                }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SetReal(
                c: Fmi2Component,
                vr: *const Fmi2ValueReference,
                n: usize,
                v: *const Fmi2Real,
            ) -> Fmi2Status {
                unsafe { abi::set_real::<M>(c, vr, n, v) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SetInteger(
                c: Fmi2Component,
                vr: *const Fmi2ValueReference,
                n: usize,
                v: *const Fmi2Integer,
            ) -> Fmi2Status {
                unsafe {
                    abi::set::<M, _>(
                        c,
                        "fmi2SetInteger",
                        vr,
                        n,
                        v,
                        $crate::VarType::Integer,
                        |x| Some($crate::Value::Integer(x)),
                    )
                }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SetBoolean(
                c: Fmi2Component,
                vr: *const Fmi2ValueReference,
                n: usize,
                v: *const Fmi2Boolean,
            ) -> Fmi2Status {
                unsafe {
                    abi::set::<M, _>(
                        c,
                        "fmi2SetBoolean",
                        vr,
                        n,
                        v,
                        $crate::VarType::Boolean,
                        |x| Some($crate::Value::Boolean(x != 0)),
                    )
                }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SetString(
                c: Fmi2Component,
                vr: *const Fmi2ValueReference,
                n: usize,
                v: *const Fmi2String,
            ) -> Fmi2Status {
                unsafe {
                    abi::set::<M, _>(
                        c,
                        "fmi2SetString",
                        vr,
                        n,
                        v,
                        $crate::VarType::String,
                        |p| unsafe { abi::string_value(p) },
                    )
                }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetFMUstate(
                c: Fmi2Component,
                s: *mut Fmi2FmuState,
            ) -> Fmi2Status {
                unsafe { abi::get_fmu_state::<M>(c, s) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SetFMUstate(
                c: Fmi2Component,
                s: Fmi2FmuState,
            ) -> Fmi2Status {
                unsafe { abi::set_fmu_state::<M>(c, s) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2FreeFMUstate(
                c: Fmi2Component,
                s: *mut Fmi2FmuState,
            ) -> Fmi2Status {
                unsafe { abi::free_fmu_state::<M>(c, s) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SerializedFMUstateSize(
                c: Fmi2Component,
                s: Fmi2FmuState,
                size: *mut usize,
            ) -> Fmi2Status {
                unsafe { abi::serialized_fmu_state_size::<M>(c, s, size) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SerializeFMUstate(
                c: Fmi2Component,
                s: Fmi2FmuState,
                out: *mut Fmi2Byte,
                size: usize,
            ) -> Fmi2Status {
                unsafe { abi::serialize_fmu_state::<M>(c, s, out, size) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2DeSerializeFMUstate(
                c: Fmi2Component,
                bytes: *const Fmi2Byte,
                size: usize,
                s: *mut Fmi2FmuState,
            ) -> Fmi2Status {
                unsafe { abi::deserialize_fmu_state::<M>(c, bytes, size, s) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetDirectionalDerivative(
                c: Fmi2Component,
                _unknown: *const Fmi2ValueReference,
                _n_unknown: usize,
                _known: *const Fmi2ValueReference,
                _n_known: usize,
                _dv_known: *const Fmi2Real,
                _dv_unknown: *mut Fmi2Real,
            ) -> Fmi2Status {
                unsafe { abi::get_directional_derivative::<M>(c) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SetRealInputDerivatives(
                c: Fmi2Component,
                vr: *const Fmi2ValueReference,
                n: usize,
                order: *const Fmi2Integer,
                v: *const Fmi2Real,
            ) -> Fmi2Status {
                unsafe { abi::set_real_input_derivatives::<M>(c, vr, n, order, v) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetRealOutputDerivatives(
                c: Fmi2Component,
                _vr: *const Fmi2ValueReference,
                _n: usize,
                _order: *const Fmi2Integer,
                _v: *mut Fmi2Real,
            ) -> Fmi2Status {
                unsafe { abi::get_real_output_derivatives::<M>(c) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2DoStep(
                c: Fmi2Component,
                t: Fmi2Real,
                h: Fmi2Real,
                no_prior: Fmi2Boolean,
            ) -> Fmi2Status {
                unsafe { abi::do_step::<M>(c, t, h, no_prior) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2CancelStep(c: Fmi2Component) -> Fmi2Status {
                unsafe { abi::cancel_step::<M>(c) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetStatus(
                c: Fmi2Component,
                k: c_int,
                v: *mut Fmi2Status,
            ) -> Fmi2Status {
                unsafe { abi::get_status::<M>(c, k, v) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetRealStatus(
                c: Fmi2Component,
                k: c_int,
                v: *mut Fmi2Real,
            ) -> Fmi2Status {
                unsafe { abi::get_real_status::<M>(c, k, v) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetIntegerStatus(
                c: Fmi2Component,
                k: c_int,
                v: *mut Fmi2Integer,
            ) -> Fmi2Status {
                unsafe { abi::get_integer_status::<M>(c, k, v) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetBooleanStatus(
                c: Fmi2Component,
                k: c_int,
                v: *mut Fmi2Boolean,
            ) -> Fmi2Status {
                unsafe { abi::get_boolean_status::<M>(c, k, v) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetStringStatus(
                c: Fmi2Component,
                k: c_int,
                v: *mut Fmi2String,
            ) -> Fmi2Status {
                unsafe { abi::get_string_status::<M>(c, k, v) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2rsModelDescription(
                resources: *const c_char,
            ) -> *mut c_char {
                unsafe { abi::export_model_description::<M>(resources) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2rsFreeString(p: *mut c_char) {
                unsafe { abi::free_string(p) }
            }
            #[allow(dead_code)]
            fn _unused(_: *mut c_void) {}

            // Every exported function has the type `fmi2FunctionTypes.h` declares (the same
            // types the importer calls through): a wrong signature does not compile.
            const _: () = {
                use $crate::ffi::types as T;
                let _: T::GetTypesPlatform = fmi2GetTypesPlatform;
                let _: T::GetVersion = fmi2GetVersion;
                let _: T::SetDebugLogging = fmi2SetDebugLogging;
                let _: T::Instantiate = fmi2Instantiate;
                let _: T::FreeInstance = fmi2FreeInstance;
                let _: T::SetupExperiment = fmi2SetupExperiment;
                let _: T::EnterInitializationMode = fmi2EnterInitializationMode;
                let _: T::ExitInitializationMode = fmi2ExitInitializationMode;
                let _: T::Terminate = fmi2Terminate;
                let _: T::Reset = fmi2Reset;
                let _: T::GetReal = fmi2GetReal;
                let _: T::GetInteger = fmi2GetInteger;
                let _: T::GetBoolean = fmi2GetBoolean;
                let _: T::GetString = fmi2GetString;
                let _: T::SetReal = fmi2SetReal;
                let _: T::SetInteger = fmi2SetInteger;
                let _: T::SetBoolean = fmi2SetBoolean;
                let _: T::SetString = fmi2SetString;
                let _: T::GetFmuState = fmi2GetFMUstate;
                let _: T::SetFmuState = fmi2SetFMUstate;
                let _: T::FreeFmuState = fmi2FreeFMUstate;
                let _: T::SerializedFmuStateSize = fmi2SerializedFMUstateSize;
                let _: T::SerializeFmuState = fmi2SerializeFMUstate;
                let _: T::DeSerializeFmuState = fmi2DeSerializeFMUstate;
                let _: T::GetDirectionalDerivative = fmi2GetDirectionalDerivative;
                let _: T::SetRealInputDerivatives = fmi2SetRealInputDerivatives;
                let _: T::GetRealOutputDerivatives = fmi2GetRealOutputDerivatives;
                let _: T::DoStep = fmi2DoStep;
                let _: T::CancelStep = fmi2CancelStep;
                let _: T::GetStatus = fmi2GetStatus;
                let _: T::GetRealStatus = fmi2GetRealStatus;
                let _: T::GetIntegerStatus = fmi2GetIntegerStatus;
                let _: T::GetBooleanStatus = fmi2GetBooleanStatus;
                let _: T::GetStringStatus = fmi2GetStringStatus;
            };
        }
    };
}
