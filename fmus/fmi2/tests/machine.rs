//! The state machine driven directly, without the C boundary (as `cosim::inprocess` drives
//! it): refusals leave the state as it was, a set is all or nothing, a panic makes the instance
//! fatal, and a snapshot restores model and inputs exactly.

mod common;
use common::*;

use fmi2::machine::{Machine, State};
use fmi2::{Level, Value, VarType};

fn quiet() -> impl FnMut(Level, &str) {
    |_, _| {}
}

fn probe() -> Machine<Probe> {
    Machine::instantiate("p", None, None, &mut quiet()).unwrap()
}

#[test]
fn refusals_keep_the_state_and_sets_are_all_or_nothing() {
    let mut m = probe();
    let mut sink = quiet();
    // Stepping or reading before initialization is refused; the state stays Instantiated.
    assert!(m.do_step(0.0, 0.1, &mut sink).is_err());
    assert!(m.prepare_get(&[X], VarType::Real, &mut sink).is_err());
    assert_eq!(m.state(), State::Instantiated);
    // A wrong GUID is refused at instantiation.
    let e = Machine::<Probe>::instantiate("p", None, Some("{x}"), &mut quiet())
        .err()
        .unwrap();
    assert!(e.contains("GUID"), "{e}");
    m.setup_experiment(None, 0.0, Some(1.0)).unwrap();
    m.enter_initialization().unwrap();
    // One bad element (an output) refuses the whole set: gain keeps its start value.
    let r = m.set(&[GAIN, X], VarType::Real, |i| {
        Some(Value::Real([5.0, 1.0][i]))
    });
    assert!(r.unwrap_err().message.contains("cannot be set"));
    // The same through the Real setter fmi2SetReal uses, and arrays of different lengths.
    let r = m.set_real(&[GAIN, X], &[5.0, 1.0]);
    assert!(r.unwrap_err().message.contains("cannot be set"));
    let r = m.set_real(&[GAIN], &[5.0, 1.0]);
    assert_eq!(r.unwrap_err().message, "1 value references but 2 values");
    m.prepare_get(&[GAIN], VarType::Real, &mut sink).unwrap();
    assert_eq!(m.values().real(GAIN), 2.0);
    // A wrong type and an unknown reference are refused.
    assert!(
        m.set(&[STEPS], VarType::Real, |_| Some(Value::Real(1.0)))
            .is_err()
    );
    assert!(m.check_refs(&[99], VarType::Real).is_err());
    m.exit_initialization(&mut sink).unwrap();
    assert_eq!(m.state(), State::StepComplete);
    // A fixed parameter cannot be set while stepping, a tunable one can.
    assert!(
        m.set(&[GAIN], VarType::Real, |_| Some(Value::Real(3.0)))
            .is_err()
    );
    m.set(&[TUNE], VarType::Real, |_| Some(Value::Real(0.5)))
        .unwrap();
    // Communication points must follow on; the stop time holds.
    assert!(m.do_step(0.05, 0.1, &mut sink).is_err());
    assert!(m.do_step(0.0, 1.5, &mut sink).is_err());
    m.do_step(0.0, 0.1, &mut sink).unwrap();
    assert_eq!(m.time(), 0.1);
    assert_eq!(m.state(), State::StepComplete);
}

#[test]
fn snapshots_restore_model_and_inputs_and_a_panic_is_fatal() {
    let mut m = probe();
    let mut sink = quiet();
    m.setup_experiment(None, 0.0, None).unwrap();
    m.enter_initialization().unwrap();
    m.exit_initialization(&mut sink).unwrap();
    m.do_step(0.0, 0.1, &mut sink).unwrap();
    let snap = m.snapshot().unwrap();
    m.do_step(0.1, 0.1, &mut sink).unwrap();
    let first = m.model().x;
    m.restore(&snap).unwrap();
    m.set(&[U], VarType::Real, |_| Some(Value::Real(-3.0)))
        .unwrap();
    m.do_step(0.1, 0.1, &mut sink).unwrap();
    assert_ne!(m.model().x, first);
    m.restore(&snap).unwrap();
    m.do_step(0.1, 0.1, &mut sink).unwrap();
    assert_eq!(
        m.model().x.to_bits(),
        first.to_bits(),
        "the input is part of the state"
    );
    // gain 2, u 1: x = 2 · 0.2 after two steps of 0.1 (Euler-exact for constant u).
    assert!((first - 0.4).abs() < 1e-15);
    // A panic in the model: refused as fatal, and every later call too.
    m.set(&[BOOM], VarType::Boolean, |_| Some(Value::Boolean(true)))
        .unwrap();
    let r = m.do_step(0.2, 0.1, &mut sink).unwrap_err();
    assert!(r.fatal && r.message.contains("boom requested"), "{r:?}");
    assert_eq!(m.state(), State::Fatal);
    assert!(m.snapshot().is_err());
    assert!(m.reset(&mut sink).is_err());
}
