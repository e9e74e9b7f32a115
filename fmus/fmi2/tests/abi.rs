//! The export layer driven through its C entry points, as a host would: state machine,
//! argument checks, logging, panics, FMU state round trips and the generated XML.

use fmi2::abi::{self, *};
use fmi2::{Model, Value, VarType, VariableTable, xml};
use std::ffi::{CStr, CString, c_char, c_void};
use std::path::Path;
use std::sync::Mutex;

mod common;
use common::*;

static LOG: Mutex<Vec<(String, i32, String, String)>> = Mutex::new(Vec::new());

// The logger is variadic in C. Stable Rust cannot define a variadic function, but on the
// System V x86-64 ABI a call through a variadic pointer with only pointer/integer arguments
// lands in the same registers as this fixed-arity function, which reads the one "%s" argument.
unsafe extern "C" fn logger(
    _env: *mut c_void,
    name: *const c_char,
    status: i32,
    cat: *const c_char,
    fmt: *const c_char,
    arg: *const c_char,
) {
    let s = |p: *const c_char| unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned();
    assert_eq!(s(fmt), "%s");
    LOG.lock().unwrap().push((s(name), status, s(cat), s(arg)));
}

fn callbacks() -> Fmi2CallbackFunctions {
    Fmi2CallbackFunctions {
        logger: Some(unsafe {
            std::mem::transmute::<
                unsafe extern "C" fn(
                    *mut c_void,
                    *const c_char,
                    i32,
                    *const c_char,
                    *const c_char,
                    *const c_char,
                ),
                unsafe extern "C" fn(
                    *mut c_void,
                    *const c_char,
                    i32,
                    *const c_char,
                    *const c_char,
                    ...
                ),
            >(logger)
        }),
        allocate_memory: None,
        free_memory: None,
        step_finished: None,
        component_environment: std::ptr::null_mut(),
    }
}

fn guid() -> CString {
    let t = Probe::variables(None).unwrap();
    CString::new(xml::guid(&Probe::info(), &t)).unwrap()
}

fn messages(instance: &str) -> Vec<(i32, String, String)> {
    LOG.lock()
        .unwrap()
        .iter()
        .filter(|m| m.0 == instance)
        .map(|m| (m.1, m.2.clone(), m.3.clone()))
        .collect()
}

fn new(name: &str, logging: bool) -> Fmi2Component {
    let n = CString::new(name).unwrap();
    let cb = callbacks();
    let c = unsafe {
        abi::instantiate::<Probe>(
            n.as_ptr(),
            1,
            guid().as_ptr(),
            std::ptr::null(),
            &cb,
            0,
            logging as i32,
        )
    };
    assert!(!c.is_null());
    c
}

fn ready(name: &str) -> Fmi2Component {
    let c = new(name, false);
    unsafe {
        assert_eq!(abi::setup_experiment::<Probe>(c, 0, 0.0, 0.0, 0, 0.0), OK);
        assert_eq!(abi::enter_initialization_mode::<Probe>(c), OK);
        assert_eq!(abi::exit_initialization_mode::<Probe>(c), OK);
    }
    c
}

fn get_real(c: Fmi2Component, vr: u32) -> (i32, f64) {
    let mut x = f64::NAN;
    let s = unsafe {
        abi::get::<Probe, _>(
            c,
            "fmi2GetReal",
            &vr,
            1,
            &mut x,
            VarType::Real,
            abi::read_real,
        )
    };
    (s, x)
}

/// As the exported fmi2SetReal does.
fn set_real(c: Fmi2Component, vr: u32, x: f64) -> i32 {
    unsafe { abi::set_real::<Probe>(c, &vr, 1, &x) }
}

fn step(c: Fmi2Component, t: f64, h: f64) -> i32 {
    unsafe { abi::do_step::<Probe>(c, t, h, 1) }
}

fn last_error(name: &str) -> String {
    messages(name)
        .last()
        .map(|m| m.2.clone())
        .unwrap_or_default()
}

#[test]
fn wrong_guid_and_model_exchange_are_refused_with_a_message() {
    let cb = callbacks();
    let n = CString::new("badguid").unwrap();
    let g = CString::new("{00000000-0000-0000-0000-000000000000}").unwrap();
    let c = unsafe {
        abi::instantiate::<Probe>(n.as_ptr(), 1, g.as_ptr(), std::ptr::null(), &cb, 0, 0)
    };
    assert!(c.is_null());
    assert!(
        last_error("badguid").contains("GUID"),
        "{:?}",
        messages("badguid")
    );
    let n = CString::new("me").unwrap();
    let c = unsafe {
        abi::instantiate::<Probe>(n.as_ptr(), 0, guid().as_ptr(), std::ptr::null(), &cb, 0, 0)
    };
    assert!(c.is_null());
    assert!(last_error("me").contains("Co-Simulation"));
}

#[test]
fn do_step_only_between_initialization_and_terminate() {
    let c = new("seq", false);
    assert_eq!(step(c, 0.0, 0.1), ERROR);
    assert!(last_error("seq").contains("not allowed in state Instantiated"));
    unsafe {
        assert_eq!(abi::exit_initialization_mode::<Probe>(c), ERROR);
        assert_eq!(abi::enter_initialization_mode::<Probe>(c), OK);
        assert_eq!(step(c, 0.0, 0.1), ERROR);
        assert_eq!(
            abi::setup_experiment::<Probe>(c, 0, 0.0, 0.0, 0, 0.0),
            ERROR
        );
        assert_eq!(abi::exit_initialization_mode::<Probe>(c), OK);
        assert_eq!(step(c, 0.0, 0.1), OK);
        assert_eq!(abi::terminate::<Probe>(c), OK);
        assert_eq!(step(c, 0.1, 0.1), ERROR);
        // Values stay readable after terminate; a reset returns to Instantiated.
        assert_eq!(get_real(c, X), (OK, 0.2));
        assert_eq!(abi::reset::<Probe>(c), OK);
        assert_eq!(get_real(c, X).0, ERROR);
        abi::free_instance::<Probe>(c);
    }
}

#[test]
fn communication_points_must_be_contiguous() {
    let c = ready("gap");
    assert_eq!(step(c, 0.0, 0.1), OK);
    assert_eq!(step(c, 0.3, 0.1), ERROR);
    assert!(last_error("gap").contains("differs from the end of the previous step"));
    // Rounding of t0 + n·h against an accumulated t + h is tolerated.
    assert_eq!(step(c, 0.1 + 1e-15, 0.1), OK);
    assert_eq!(step(c, 0.0, -0.1), ERROR);
    unsafe { abi::free_instance::<Probe>(c) };
}

#[test]
fn stop_time_is_enforced() {
    let c = new("stop", false);
    unsafe {
        assert_eq!(abi::setup_experiment::<Probe>(c, 0, 0.0, 0.0, 1, 0.25), OK);
        abi::enter_initialization_mode::<Probe>(c);
        abi::exit_initialization_mode::<Probe>(c);
    }
    assert_eq!(step(c, 0.0, 0.125), OK);
    assert_eq!(step(c, 0.125, 0.125), OK);
    assert_eq!(step(c, 0.25, 0.125), ERROR);
    unsafe { abi::free_instance::<Probe>(c) };
}

#[test]
fn set_rules_follow_causality_and_variability() {
    let c = new("set", false);
    assert_eq!(
        set_real(c, GAIN, 3.0),
        OK,
        "parameter before initialization"
    );
    assert_eq!(set_real(c, X, 1.0), ERROR, "an output is never set");
    unsafe { abi::enter_initialization_mode::<Probe>(c) };
    assert_eq!(
        set_real(c, GAIN, 4.0),
        OK,
        "exact parameter in initialization"
    );
    assert_eq!(
        get_real(c, Y),
        (OK, 1.0),
        "outputs computed in initialization mode"
    );
    unsafe { abi::exit_initialization_mode::<Probe>(c) };
    assert_eq!(
        set_real(c, GAIN, 5.0),
        ERROR,
        "fixed parameter after initialization"
    );
    assert!(last_error("set").contains("cannot be set"));
    assert_eq!(set_real(c, TUNE, 1.0), OK, "tunable parameter");
    assert_eq!(set_real(c, U, 2.0), OK, "input");
    assert_eq!(set_real(c, 999, 2.0), ERROR, "unknown value reference");
    assert!(last_error("set").contains("unknown value reference 999"));
    assert_eq!(set_real(c, BOOM, 1.0), ERROR, "Boolean set as Real");
    assert_eq!(get_real(c, 999).0, ERROR);
    // Null arrays with n > 0.
    let s = unsafe {
        abi::get::<Probe, f64>(
            c,
            "fmi2GetReal",
            std::ptr::null(),
            1,
            std::ptr::null_mut(),
            VarType::Real,
            abi::read_real,
        )
    };
    assert_eq!(s, ERROR);
    // A rejected element rejects the whole call.
    let vrs = [U, X];
    let vals = [7.0, 7.0];
    let s = unsafe { abi::set_real::<Probe>(c, vrs.as_ptr(), 2, vals.as_ptr()) };
    assert_eq!(s, ERROR);
    assert_eq!(step(c, 0.0, 0.5), OK);
    assert_eq!(
        get_real(c, X),
        (OK, 4.0 * 2.0 * 0.5),
        "gain 4 and u 2 took effect, u 7 did not"
    );
    unsafe { abi::free_instance::<Probe>(c) };
}

#[test]
fn strings_integers_and_null_component() {
    let c = ready("types");
    let mut p: Fmi2String = std::ptr::null();
    let s = unsafe {
        abi::get::<Probe, _>(
            c,
            "fmi2GetString",
            &LABEL,
            1,
            &mut p,
            VarType::String,
            abi::read_string,
        )
    };
    assert_eq!(s, OK);
    assert_eq!(unsafe { CStr::from_ptr(p) }.to_str().unwrap(), "hello");
    step(c, 0.0, 0.1);
    let mut n = -1;
    let s = unsafe {
        abi::get::<Probe, _>(
            c,
            "fmi2GetInteger",
            &STEPS,
            1,
            &mut n,
            VarType::Integer,
            abi::read_int,
        )
    };
    assert_eq!((s, n), (OK, 1));
    assert_eq!(
        unsafe { abi::do_step::<Probe>(std::ptr::null_mut(), 0.0, 0.1, 0) },
        ERROR
    );
    unsafe { abi::free_instance::<Probe>(c) };
}

#[test]
fn input_derivatives_apply_to_the_next_step_only() {
    let c = ready("der");
    let order = 1;
    let d = 4.0;
    let s = unsafe { abi::set_real_input_derivatives::<Probe>(c, &U, 1, &order, &d) };
    assert_eq!(s, OK);
    assert_eq!(step(c, 0.0, 0.5), OK);
    // x = 2 ∫₀^½ (1 + 4τ) dτ = 2 (0.5 + 0.5) = 2; u(0.5) = 3.
    assert_eq!(get_real(c, X), (OK, 2.0));
    assert_eq!(step(c, 0.5, 0.5), OK);
    assert_eq!(
        get_real(c, X),
        (OK, 2.0 + 2.0 * 3.0 * 0.5),
        "no stale slope"
    );
    let order2 = 2;
    assert_eq!(
        unsafe { abi::set_real_input_derivatives::<Probe>(c, &U, 1, &order2, &d) },
        ERROR
    );
    assert_eq!(
        unsafe { abi::set_real_input_derivatives::<Probe>(c, &X, 1, &order, &d) },
        ERROR
    );
    unsafe { abi::free_instance::<Probe>(c) };
}

#[test]
fn a_panic_becomes_fatal_and_the_host_lives_on() {
    let c = ready("panic");
    let on = 1;
    let s = unsafe {
        abi::set::<Probe, i32>(c, "fmi2SetBoolean", &BOOM, 1, &on, VarType::Boolean, |x| {
            Some(Value::Boolean(x != 0))
        })
    };
    assert_eq!(s, OK);
    assert_eq!(step(c, 0.0, 0.1), FATAL);
    let m = messages("panic");
    let last = m.last().unwrap();
    assert_eq!(last.0, FATAL);
    assert!(last.2.contains("boom requested"), "{last:?}");
    assert_eq!(step(c, 0.0, 0.1), ERROR, "nothing runs after fatal");
    unsafe { abi::free_instance::<Probe>(c) };
}

#[test]
fn fmu_state_round_trip_and_serialization_into_another_instance() {
    let a = ready("stateA");
    for i in 0..5 {
        set_real(a, U, i as f64);
        step(a, i as f64 * 0.1, 0.1);
    }
    let mut st: Fmi2FmuState = std::ptr::null_mut();
    assert_eq!(unsafe { abi::get_fmu_state::<Probe>(a, &mut st) }, OK);
    let run = |c: Fmi2Component, t0: f64| -> Vec<f64> {
        (0..5)
            .map(|i| {
                set_real(c, U, 0.3 * i as f64);
                assert_eq!(step(c, t0 + i as f64 * 0.1, 0.1), OK);
                get_real(c, X).1
            })
            .collect()
    };
    let first = run(a, 0.5);
    assert_eq!(unsafe { abi::set_fmu_state::<Probe>(a, st) }, OK);
    let again = run(a, 0.5);
    assert_eq!(first, again, "bit-identical after restore");

    let mut size = 0usize;
    assert_eq!(
        unsafe { abi::serialized_fmu_state_size::<Probe>(a, st, &mut size) },
        OK
    );
    let mut buf = vec![0 as c_char; size];
    assert_eq!(
        unsafe { abi::serialize_fmu_state::<Probe>(a, st, buf.as_mut_ptr(), size) },
        OK
    );
    assert_eq!(
        unsafe { abi::serialize_fmu_state::<Probe>(a, st, buf.as_mut_ptr(), size - 1) },
        ERROR
    );
    let b = new("stateB", false);
    let mut st_b: Fmi2FmuState = std::ptr::null_mut();
    assert_eq!(
        unsafe { abi::deserialize_fmu_state::<Probe>(b, buf.as_ptr(), size, &mut st_b) },
        OK
    );
    assert_eq!(unsafe { abi::set_fmu_state::<Probe>(b, st_b) }, OK);
    assert_eq!(
        run(b, 0.5),
        first,
        "a deserialized state continues identically elsewhere"
    );
    // Garbage bytes are refused.
    let junk = [1 as c_char; 16];
    let mut st_j: Fmi2FmuState = std::ptr::null_mut();
    assert_eq!(
        unsafe { abi::deserialize_fmu_state::<Probe>(b, junk.as_ptr(), 16, &mut st_j) },
        ERROR
    );
    unsafe {
        assert_eq!(abi::free_fmu_state::<Probe>(a, &mut st), OK);
        assert!(st.is_null());
        abi::free_fmu_state::<Probe>(b, &mut st_b);
        abi::free_instance::<Probe>(a);
        abi::free_instance::<Probe>(b);
    }
}

#[test]
fn instances_are_independent() {
    let a = ready("indA");
    let b = ready("indB");
    set_real(b, U, 10.0);
    step(a, 0.0, 1.0);
    step(b, 0.0, 1.0);
    assert_eq!(get_real(a, X).1, 2.0);
    assert_eq!(get_real(b, X).1, 20.0);
    unsafe {
        abi::free_instance::<Probe>(a);
        abi::free_instance::<Probe>(b);
    }
}

#[test]
fn debug_logging_filters_categories_but_never_errors() {
    let c = new("log", false);
    unsafe {
        abi::enter_initialization_mode::<Probe>(c);
        abi::exit_initialization_mode::<Probe>(c);
    }
    assert!(
        messages("log").is_empty(),
        "info is silent with logging off"
    );
    step(c, 5.0, 0.1);
    assert_eq!(messages("log").len(), 1, "errors always reach the host");
    let cat = CString::new("logEvents").unwrap();
    let cats = [cat.as_ptr()];
    assert_eq!(
        unsafe { abi::set_debug_logging::<Probe>(c, 1, 1, cats.as_ptr()) },
        OK
    );
    let bad = CString::new("logNothing").unwrap();
    let bads = [bad.as_ptr()];
    assert_eq!(
        unsafe { abi::set_debug_logging::<Probe>(c, 1, 1, bads.as_ptr()) },
        ERROR
    );
    unsafe { abi::free_instance::<Probe>(c) };

    let d = new("log2", true);
    unsafe {
        abi::enter_initialization_mode::<Probe>(d);
        abi::exit_initialization_mode::<Probe>(d);
    }
    assert!(
        messages("log2")
            .iter()
            .any(|m| m.2 == "initialized" && m.1 == "logEvents")
    );
    unsafe { abi::free_instance::<Probe>(d) };
}

#[test]
fn resource_locations_in_all_host_spellings() {
    for uri in [
        "file:/tmp/a%20b/res",
        "file:///tmp/a%20b/res",
        "file:////tmp/a%20b/res",
        "file://localhost/tmp/a%20b/res",
    ] {
        assert_eq!(
            fmi2::resource_path(uri).unwrap(),
            Path::new("/tmp/a b/res"),
            "{uri}"
        );
    }
    assert!(fmi2::resource_path("http://x/y").is_none());
}

#[test]
fn the_table_may_depend_on_resources_and_the_guid_follows() {
    let dir = std::env::temp_dir().join(format!("fmi2-res-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("extra"), "").unwrap();
    let with = Probe::variables(Some(&dir)).unwrap();
    let without = Probe::variables(None).unwrap();
    assert_eq!(with.len(), without.len() + 1);
    assert_ne!(
        xml::guid(&Probe::info(), &with),
        xml::guid(&Probe::info(), &without)
    );
    // Instantiating with the resources but the GUID of the plain table fails: the XML and
    // the binary would disagree.
    let uri = CString::new(format!("file://{}", dir.display())).unwrap();
    let n = CString::new("resguid").unwrap();
    let cb = callbacks();
    let c = unsafe {
        abi::instantiate::<Probe>(n.as_ptr(), 1, guid().as_ptr(), uri.as_ptr(), &cb, 0, 0)
    };
    assert!(c.is_null());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn generated_xml_is_consistent_with_the_table() {
    let t = Probe::variables(None).unwrap();
    let x = xml::model_description(&Probe::info(), &t).unwrap();
    assert!(x.contains(r#"fmiVersion="2.0""#));
    assert!(x.contains(&format!(r#"guid="{}""#, xml::guid(&Probe::info(), &t))));
    assert!(x.contains(r#"variableNamingConvention="structured""#));
    assert!(x.contains(r#"canInterpolateInputs="true""#));
    assert!(x.contains(r#"<ScalarVariable name="u" valueReference="2" description="rate" causality="input" variability="continuous">"#));
    // Outputs: x (index 6) depends on nothing, y (index 8) on u (3) and tune (2).
    assert!(
        x.contains(r#"<Unknown index="6" dependencies="" dependenciesKind=""/>"#),
        "{x}"
    );
    assert!(
        x.contains(
            r#"<Unknown index="8" dependencies="2 3" dependenciesKind="dependent dependent"/>"#
        ),
        "{x}"
    );
    assert!(x.contains(r#"<Unit name="m/s">"#));
    // A changed start value changes the GUID.
    let mut t2 = VariableTable::new();
    t2.parameter("gain", 3.0, "1", "gain");
    assert_ne!(
        xml::guid(&Probe::info(), &t2),
        xml::guid(&Probe::info(), &t)
    );
}

#[test]
fn invalid_tables_are_rejected() {
    let mut t = VariableTable::new();
    t.add(fmi2::Variable {
        name: "bad".into(),
        vr: 0,
        var_type: VarType::Real,
        causality: fmi2::Causality::Input,
        variability: fmi2::Variability::Continuous,
        initial: Some(fmi2::Initial::Exact),
        start: Some(Value::Real(0.0)),
        unit: None,
        description: String::new(),
        depends_on: None,
        initial_depends_on: None,
        range: Default::default(),
    });
    assert!(t.validate().unwrap_err().contains("input has no initial"));
}

#[test]
fn real_formatting_round_trips() {
    for x in [
        0.0,
        1.0,
        0.1,
        1e-7,
        1.2345678901234567e300,
        -2.5e-12,
        123456.789,
    ] {
        assert_eq!(xml::fmt_real(x).parse::<f64>().unwrap(), x);
    }
}

#[test]
fn status_getters() {
    let c = new("status", false);
    let mut t = 0.0;
    assert_eq!(
        unsafe { abi::get_real_status::<Probe>(c, 2, &mut t) },
        ERROR,
        "not before stepping"
    );
    unsafe {
        abi::enter_initialization_mode::<Probe>(c);
        abi::exit_initialization_mode::<Probe>(c);
    }
    step(c, 0.0, 0.25);
    assert_eq!(unsafe { abi::get_real_status::<Probe>(c, 2, &mut t) }, OK);
    assert_eq!(t, 0.25, "fmi2LastSuccessfulTime");
    let mut b = 7;
    assert_eq!(
        unsafe { abi::get_boolean_status::<Probe>(c, 3, &mut b) },
        OK
    );
    assert_eq!(b, 0, "fmi2Terminated is false");
    let mut s = 0;
    assert_eq!(unsafe { abi::get_status::<Probe>(c, 0, &mut s) }, DISCARD);
    assert_eq!(
        unsafe { abi::get_real_status::<Probe>(c, 2, std::ptr::null_mut()) },
        ERROR
    );
    unsafe { abi::free_instance::<Probe>(c) };
}
