//! `variables!` and `record!` build exactly the table the builder calls would, in field order,
//! with families, dependencies, descriptions and typed handles.

use fmi2::{Causality, Kind, Value, Values, Var, VarType, Variability, VariableTable, vrs_of};

fmi2::record! {
    /// A test record.
    pub struct Load {
        /// Vertical force
        fz = "Fz": "N",
        /// Moment
        mx = "Mx": "N.m",
    }
}

fmi2::variables! {
    /// Handles.
    pub struct ParamVars(t, n: usize);
    /// Values.
    #[derive(Clone, Debug, PartialEq)]
    pub struct Params {
        /// Gain
        #[fmi(parameter, "gain", "1")]
        pub gain: f64 = 2.0,
        /// Rust-only words { with braces }.
        #[fmi(parameter, "h[{i}]", "m", for i in n, desc = "height of pier {i}")]
        pub h: Vec<f64> = 10.0 * i as f64,
        /// Grid point k, side s
        #[fmi(tunable, "g[{k}].{s}", "s", for k in 2, for s in ["L", "R"])]
        pub g: Vec<Vec<f64>> = k as f64 + if s == "L" { 0.5 } else { 0.25 },
        /// Count
        #[fmi(parameter, "count", "m")]
        pub count: i32 = 3,
        /// Flag
        #[fmi(parameter, "flag", "")]
        pub flag: bool = true,
        /// A name
        #[fmi(parameter, "label", "", text = format!("label, {} chars at most", 8))]
        pub label: String = "abc".into(),
    }
}

fmi2::variables! {
    /// Ports.
    pub struct Ports(t, p: &ParamVars) {
        /// Input u,
        /// wrapped over two lines
        #[fmi(input, "u", "m/s")]
        pub u: f64 = 1.5,
        /// Output y
        #[fmi(output, "y", "m", depends = [u], initial = [p.gain, u])]
        pub y: f64,
        /// State-only output
        #[fmi(output, "z", "m")]
        pub z: f64,
        /// Calculated
        #[fmi(calculated, "c", "Hz", initial = [p.h])]
        pub c: f64,
        /// Calculated integer
        #[fmi(calculated, "nc", "")]
        pub nc: i32,
        /// Position {i}
        #[fmi(constant, "x[{i}]", "m", for i in 2)]
        pub x: Vec<f64> = 0.5 * i as f64,
        /// A record of inputs, then one of outputs depending on it.
        #[fmi(group)]
        pub load: Load<Var<f64>> = Load::inputs(t, "load", &Load::docs()),
        #[fmi(group)]
        pub echo: Load<Var<f64>> = Load::declare(
            t,
            "echo",
            Load { fz: Kind::Output(vrs_of(&load)), mx: Kind::Output(vec![]) },
            &Load { fz: "echo of Fz", mx: "echo of Mx" },
        ),
    }
}

/// The same table through the builder calls, variable by variable.
fn by_hand() -> VariableTable {
    let mut t = VariableTable::new();
    t.parameter("gain", 2.0, "1", "Gain");
    for i in 1..=3 {
        t.parameter(
            &format!("h[{i}]"),
            10.0 * i as f64,
            "m",
            &format!("height of pier {i}"),
        );
    }
    for k in 1..=2 {
        for (s, x) in [("L", 0.5), ("R", 0.25)] {
            t.tunable(
                &format!("g[{k}].{s}"),
                k as f64 + x,
                "s",
                "Grid point k, side s",
            );
        }
    }
    t.parameter_value("count", Value::Integer(3), "m", "Count");
    t.parameter_value("flag", Value::Boolean(true), "", "Flag");
    t.parameter_value(
        "label",
        Value::String("abc".into()),
        "",
        "label, 8 chars at most",
    );
    let u = t.input("u", 1.5, "m/s", "Input u, wrapped over two lines");
    let y = t.output("y", "m", "Output y", &[u]);
    t.set_initial_dependencies(y, &[0, u]);
    t.output("z", "m", "State-only output", &[]);
    let c = t.calculated("c", "Hz", "Calculated");
    t.set_initial_dependencies(c, &[1, 2, 3]);
    t.add(fmi2::Variable {
        name: "nc".into(),
        vr: 0,
        var_type: VarType::Integer,
        causality: Causality::CalculatedParameter,
        variability: Variability::Fixed,
        initial: Some(fmi2::Initial::Calculated),
        start: None,
        unit: None,
        description: "Calculated integer".into(),
        depends_on: None,
        initial_depends_on: None,
        range: Default::default(),
    });
    for i in 1..=2 {
        t.constant(
            &format!("x[{i}]"),
            0.5 * i as f64,
            "m",
            &format!("Position {i}"),
        );
    }
    let fz = t.input("load.Fz", 0.0, "N", "Vertical force");
    let mx = t.input("load.Mx", 0.0, "N.m", "Moment");
    t.output("echo.Fz", "N", "echo of Fz", &[fz, mx]);
    t.output("echo.Mx", "N.m", "echo of Mx", &[]);
    t
}

#[test]
fn declarations_give_the_builders_table_in_field_order() {
    let mut t = VariableTable::new();
    let p = ParamVars::declare(&mut t, 3);
    let io = Ports::declare(&mut t, &p);
    let hand = by_hand();
    for (a, b) in t.variables().iter().zip(hand.variables()) {
        assert_eq!(a, b);
    }
    assert_eq!(t, hand);
    t.validate().unwrap();
    // Handles are the value references of their names.
    assert_eq!(Some(p.h[2].vr()), t.vr("h[3]"));
    assert_eq!(Some(p.g[1][0].vr()), t.vr("g[2].L"));
    assert_eq!(Some(io.echo.mx.vr()), t.vr("echo.Mx"));
    assert_eq!(vrs_of(&p), (0..=10).collect::<Vec<_>>());
    // The same GUID as the builder's table: the declaration changes nothing a host sees.
    let info = fmi2::ModelInfo {
        name: "t",
        identifier: "t",
        description: "",
        can_interpolate_inputs: false,
        variable_step: true,
        default_experiment: None,
    };
    assert_eq!(fmi2::xml::guid(&info, &t), fmi2::xml::guid(&info, &hand));
}

#[test]
fn values_are_read_and_written_by_field() {
    let (t, p) = ParamVars::table(3);
    let mut v = Values::from_table(&t);
    assert_eq!(p.read(&v), Params::start_values(3));
    assert_eq!(Params::start_values(3).h, vec![10.0, 20.0, 30.0]);
    assert_eq!(
        Params::start_values(1).g,
        vec![vec![1.5, 1.25], vec![2.5, 2.25]]
    );
    v.set(p.count, 7);
    v.set(p.flag, false);
    v.set(p.label, "x".to_string());
    v.set(p.h[1], -1.0);
    let r = p.read(&v);
    assert_eq!(
        (r.count, r.flag, r.label.as_str(), r.h[1]),
        (7, false, "x", -1.0)
    );
    assert_eq!(v.get(p.count), 7);

    let mut t = VariableTable::new();
    let p = ParamVars::declare(&mut t, 1);
    let io = Ports::declare(&mut t, &p);
    let mut v = Values::from_table(&t);
    io.load.write(&mut v, &Load { fz: 3.0, mx: -4.0 });
    v.set_der(io.load.fz.vr(), 2.0);
    assert_eq!(io.load.read(&v), Load { fz: 3.0, mx: -4.0 });
    assert_eq!(io.load.read_at(&v, 0.5), Load { fz: 4.0, mx: -4.0 });
    assert_eq!(io.load.der(&v).into_array(), [2.0, 0.0]);
    assert_eq!(Load::NAMES.into_array(), ["Fz", "Mx"]);
    assert_eq!(Load::UNITS.into_array(), ["N", "N.m"]);
    assert_eq!(Load::<()>::LEN, 2);
}
