//! Declared parameter ranges: written into `modelDescription.xml` as `min`/`max`, checked by the
//! layer at `fmi2ExitInitializationMode` (before the model runs) and at each set of a tunable
//! parameter while stepping, with a message that names the parameter, its value and its range.

use fmi2::machine::{Machine, State};
use fmi2::{Context, Level, Model, ModelInfo, Value, Values, VarType, VariableTable};
use serde::{Deserialize, Serialize};
use std::path::Path;

fmi2::variables! {
    /// Handles.
    #[allow(dead_code)]
    pub struct Vars(t) {
        /// A length: strictly positive.
        #[fmi(parameter, "length", "m", min > 0.0)]
        pub length: f64 = 2.0,
        /// A ratio in [0, 1].
        #[fmi(parameter, "ratio", "1", min = 0.0, max = 1.0)]
        pub ratio: f64 = 0.5,
        /// Below 10, exclusive, and any finite value below.
        #[fmi(parameter, "upper", "s", max < 10.0)]
        pub upper: f64 = -3.0,
        /// Unbounded but finite.
        #[fmi(parameter, "free", "1")]
        pub free: f64 = 1.0,
        /// Anything, ∞ and NaN included.
        #[fmi(parameter, "any", "1", nonfinite = true)]
        pub any: f64 = f64::INFINITY,
        /// An integer choice 1..=3.
        #[fmi(parameter, "axis", "", min = 1, max = 3)]
        pub axis: i32 = 2,
        /// Tunable while stepping, in [0, 5].
        #[fmi(tunable, "gain", "1", min = 0.0, max = 5.0)]
        pub gain: f64 = 1.0,
        /// An output (never range-checked).
        #[fmi(output, "y", "1")]
        pub y: f64,
    }
}

/// Counts the initializations that reached the model, to show a refusal comes first.
#[derive(Clone, Serialize, Deserialize)]
struct Ranged {
    initialized: u32,
}

impl Model for Ranged {
    fn info() -> ModelInfo {
        ModelInfo {
            name: "ranged",
            identifier: "ranged",
            description: "declared ranges",
            can_interpolate_inputs: false,
            variable_step: true,
            default_experiment: None,
        }
    }
    fn variables(_: Option<&Path>) -> Result<VariableTable, String> {
        Ok(Vars::table().0)
    }
    fn instantiate(_: &mut Context) -> Result<Self, String> {
        Ok(Ranged { initialized: 0 })
    }
    fn exit_initialization(&mut self, _: &mut Values, _: &mut Context) -> Result<(), String> {
        self.initialized += 1;
        Ok(())
    }
    fn do_step(&mut self, _: &mut Values, _: f64, _: f64, _: &mut Context) -> Result<(), String> {
        Ok(())
    }
}

const LENGTH: u32 = 0;
const RATIO: u32 = 1;
const UPPER: u32 = 2;
const FREE: u32 = 3;
const ANY: u32 = 4;
const AXIS: u32 = 5;
const GAIN: u32 = 6;

fn quiet() -> impl FnMut(Level, &str) {
    |_, _| {}
}

/// An instance in initialization mode with `vr` set to `x` (Real or, for `AXIS`, Integer).
fn with(vr: u32, x: f64) -> Machine<Ranged> {
    let mut m = Machine::<Ranged>::instantiate("r", None, None, &mut quiet()).unwrap();
    m.setup_experiment(None, 0.0, None).unwrap();
    m.enter_initialization().unwrap();
    if vr == AXIS {
        m.set(&[vr], VarType::Integer, |_| Some(Value::Integer(x as i32)))
            .unwrap();
    } else {
        m.set(&[vr], VarType::Real, |_| Some(Value::Real(x)))
            .unwrap();
    }
    m
}

/// The refusal of `fmi2ExitInitializationMode`, or `None` when it was accepted.
fn exit(vr: u32, x: f64) -> Option<String> {
    let mut m = with(vr, x);
    match m.exit_initialization(&mut quiet()) {
        Ok(()) => {
            assert_eq!(m.model().initialized, 1);
            None
        }
        Err(e) => {
            assert_eq!(m.state(), State::Error);
            assert_eq!(
                m.model().initialized,
                0,
                "the model ran with a refused value"
            );
            Some(e.message)
        }
    }
}

#[test]
fn bounds_are_inclusive_or_exclusive_as_declared_and_non_finite_values_are_refused() {
    let nan = f64::NAN;
    let inf = f64::INFINITY;
    // length > 0: the smallest positive double passes, 0 does not.
    assert_eq!(exit(LENGTH, 5e-324), None);
    assert_eq!(exit(LENGTH, 1e300), None);
    for x in [0.0, -0.0, -1.0, nan, inf, -inf] {
        assert!(exit(LENGTH, x).is_some(), "length = {x} accepted");
    }
    // ratio in [0, 1]: both ends pass, just outside them not.
    assert_eq!(exit(RATIO, 0.0), None);
    assert_eq!(exit(RATIO, 1.0), None);
    for x in [-1e-12, 1.0 + 1e-12, nan] {
        assert!(exit(RATIO, x).is_some(), "ratio = {x} accepted");
    }
    // upper < 10.
    assert_eq!(exit(UPPER, 10f64.next_down()), None);
    assert_eq!(exit(UPPER, -1e300), None);
    for x in [10.0, -inf, nan] {
        assert!(exit(UPPER, x).is_some(), "upper = {x} accepted");
    }
    // No bound: any finite value, no non-finite one.
    assert_eq!(exit(FREE, -1e308), None);
    for x in [nan, inf, -inf] {
        assert!(exit(FREE, x).is_some(), "free = {x} accepted");
    }
    // nonfinite = true: everything.
    for x in [nan, inf, -inf, 0.0] {
        assert_eq!(exit(ANY, x), None, "any = {x}");
    }
    // Integer 1..=3.
    assert_eq!(exit(AXIS, 1.0), None);
    assert_eq!(exit(AXIS, 3.0), None);
    for x in [0.0, 4.0, -1.0, i32::MAX as f64] {
        assert!(exit(AXIS, x).is_some(), "axis = {x} accepted");
    }
}

#[test]
fn the_refusal_names_the_parameter_its_value_and_its_range() {
    assert_eq!(
        exit(LENGTH, -2.0).unwrap(),
        "parameter length = -2 is outside its range (0, inf) m"
    );
    assert_eq!(
        exit(RATIO, f64::NAN).unwrap(),
        "parameter ratio = NaN is outside its range [0, 1]"
    );
    assert_eq!(
        exit(UPPER, 10.0).unwrap(),
        "parameter upper = 10 is outside its range (-inf, 10) s"
    );
    assert_eq!(
        exit(FREE, f64::INFINITY).unwrap(),
        "parameter free = inf is outside its range finite values"
    );
    assert_eq!(
        exit(AXIS, 7.0).unwrap(),
        "parameter axis = 7 is outside its range [1, 3]"
    );
    // Several refused parameters: all of them, in declaration order.
    let mut m = with(LENGTH, 0.0);
    m.set(&[RATIO], VarType::Real, |_| Some(Value::Real(2.0)))
        .unwrap();
    let e = m.exit_initialization(&mut quiet()).unwrap_err().message;
    assert_eq!(
        e,
        "parameter length = 0 is outside its range (0, inf) m; \
         parameter ratio = 2 is outside its range [0, 1]"
    );
}

#[test]
fn a_get_in_initialization_mode_does_not_compute_from_a_refused_value() {
    let mut m = with(RATIO, 3.0);
    let e = m
        .prepare_get(&[RATIO], VarType::Real, &mut quiet())
        .unwrap_err();
    assert!(e.message.contains("ratio = 3"), "{}", e.message);
    // Only the get is refused: the value can be corrected and initialization goes on.
    assert_eq!(m.state(), State::Initialization);
    m.set(&[RATIO], VarType::Real, |_| Some(Value::Real(0.25)))
        .unwrap();
    m.prepare_get(&[RATIO], VarType::Real, &mut quiet())
        .unwrap();
    m.exit_initialization(&mut quiet()).unwrap();
}

#[test]
fn a_tunable_parameter_is_checked_at_each_set_while_stepping() {
    // Through the generic setter and through `set_real` (what fmi2SetReal calls): the same.
    for real_path in [false, true] {
        let set = |m: &mut Machine<Ranged>, x: f64| {
            if real_path {
                m.set_real(&[GAIN], &[x])
            } else {
                m.set(&[GAIN], VarType::Real, |_| Some(Value::Real(x)))
            }
        };
        let mut m = with(GAIN, 2.0);
        m.exit_initialization(&mut quiet()).unwrap();
        set(&mut m, 5.0).unwrap();
        assert_eq!(m.values().real(GAIN), 5.0);
        // Refused: the whole set, so the value stays as it was, and the state too.
        let e = set(&mut m, 5.5).unwrap_err();
        assert_eq!(
            e.message,
            "parameter gain = 5.5 is outside its range [0, 5]"
        );
        assert!(set(&mut m, f64::NAN).is_err());
        assert_eq!(m.values().real(GAIN), 5.0);
        assert_eq!(m.state(), State::StepComplete);
        m.do_step(0.0, 0.1, &mut quiet()).unwrap();
    }
}

#[test]
fn the_xml_gives_the_accepted_interval_and_a_start_outside_it_is_a_declaration_error() {
    let (table, _) = Vars::table();
    let xml = fmi2::xml::model_description(&Ranged::info(), &table).unwrap();
    let attrs = |name: &str| {
        let at = xml.find(&format!("name=\"{name}\"")).unwrap();
        let end = at + xml[at..].find("/>").unwrap();
        xml[at..end].to_string()
    };
    // An exclusive bound is written as the nearest double inside it (FMI's min/max are
    // inclusive): 5e-324 is the smallest positive double.
    assert!(attrs("length").contains("unit=\"m\" min=\"5e-324\" start=\"2\""));
    assert!(attrs("ratio").contains("min=\"0\" max=\"1\" start=\"0.5\""));
    assert!(attrs("upper").contains("max=\"9.999999999999998\""));
    assert!(!attrs("upper").contains("min="));
    assert!(attrs("axis").contains("min=\"1\" max=\"3\" start=\"2\""));
    for name in ["free", "any", "y"] {
        assert!(!attrs(name).contains("min=") && !attrs(name).contains("max="));
    }
    // The XML bounds read back to the declared limits' accepted extremes.
    assert_eq!(
        "9.999999999999998".parse::<f64>().unwrap(),
        10f64.next_down()
    );
    assert_eq!("5e-324".parse::<f64>().unwrap(), 0f64.next_up());

    let mut bad = VariableTable::new();
    let vr = bad.parameter("h", -1.0, "m", "a height");
    bad.set_range(
        vr,
        fmi2::Range {
            min: Some(fmi2::declare::bound(0.0, true)),
            ..Default::default()
        },
    );
    let e = bad.validate().unwrap_err();
    assert!(e.contains("variable h") && e.contains("h = -1"), "{e}");
}

#[test]
fn a_table_without_ranges_keeps_its_serialized_form() {
    // The GUID hashes the serialized table: a variable without a declared range must serialize
    // as before ranges existed, so FMUs without ranges keep their GUIDs.
    let mut t = VariableTable::new();
    t.parameter("g", 1.0, "1", "gain");
    let text = serde_json::to_string(&t).unwrap();
    assert!(!text.contains("range"), "{text}");
}
