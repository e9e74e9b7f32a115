//! `modelDescription.xml` from the variable table, and the GUID derived from it.

use crate::model::ModelInfo;
use crate::units;
use crate::variables::{Causality, Initial, Value, VarType, Variability, VariableTable};
use quick_xml::Writer;
use quick_xml::events::{BytesDecl, BytesEnd, BytesStart, Event};
use std::collections::BTreeSet;

/// Log categories the layer declares and honours in `fmi2SetDebugLogging`.
pub const LOG_CATEGORIES: [(&str, &str); 6] = [
    (
        "logEvents",
        "What the model did: sizes chosen, modes found, fields generated",
    ),
    ("logStatusWarning", "Calls that returned fmi2Warning"),
    ("logStatusDiscard", "Calls that returned fmi2Discard"),
    (
        "logStatusError",
        "Calls that returned fmi2Error, with the reason",
    ),
    (
        "logStatusFatal",
        "Calls that returned fmi2Fatal, with the reason",
    ),
    ("logAll", "Every message"),
];

/// GUID of an interface: a 128-bit FNV-1a hash of the model identifier and the serialized
/// table, so it changes whenever a variable, a reference, a causality or a start value does,
/// and is the same on every build and platform (std's hasher is not stable across releases).
pub fn guid(info: &ModelInfo, table: &VariableTable) -> String {
    let text = serde_json::to_string(table).expect("a variable table always serializes");
    let mut h: u128 = 0x6c62272e07bb014262b821756295c58d;
    const PRIME: u128 = 0x0000000001000000000000000000013B;
    for b in info
        .identifier
        .bytes()
        .chain([0u8])
        .chain(text.bytes())
        .chain([info.can_interpolate_inputs as u8, info.variable_step as u8])
    {
        h ^= b as u128;
        h = h.wrapping_mul(PRIME);
    }
    let s = format!("{h:032x}");
    format!(
        "{{{}-{}-{}-{}-{}}}",
        &s[0..8],
        &s[8..12],
        &s[12..16],
        &s[16..20],
        &s[20..32]
    )
}

/// A Real in the shortest form that reads back to the same bits.
pub fn fmt_real(x: f64) -> String {
    let a = x.abs();
    if x == 0.0 || (1e-5..1e15).contains(&a) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

fn causality(c: Causality) -> &'static str {
    match c {
        Causality::Parameter => "parameter",
        Causality::CalculatedParameter => "calculatedParameter",
        Causality::Input => "input",
        Causality::Output => "output",
        Causality::Local => "local",
        Causality::Independent => "independent",
    }
}

fn variability(v: Variability) -> &'static str {
    match v {
        Variability::Constant => "constant",
        Variability::Fixed => "fixed",
        Variability::Tunable => "tunable",
        Variability::Discrete => "discrete",
        Variability::Continuous => "continuous",
    }
}

fn initial(i: Initial) -> &'static str {
    match i {
        Initial::Exact => "exact",
        Initial::Approx => "approx",
        Initial::Calculated => "calculated",
    }
}

/// The complete `modelDescription.xml` for a model with this table. Fails if the table breaks
/// a rule of the standard (see [`VariableTable::validate`]).
pub fn model_description(info: &ModelInfo, table: &VariableTable) -> Result<String, String> {
    table.validate()?;
    let mut w = Writer::new_with_indent(Vec::new(), b' ', 2);
    let io = |e: std::io::Error| e.to_string();
    w.write_event(Event::Decl(BytesDecl::new("1.0", Some("UTF-8"), None)))
        .map_err(io)?;

    let guid = guid(info, table);
    let mut root = BytesStart::new("fmiModelDescription");
    root.push_attribute(("fmiVersion", "2.0"));
    root.push_attribute(("modelName", info.name));
    root.push_attribute(("guid", guid.as_str()));
    root.push_attribute(("description", info.description));
    root.push_attribute((
        "generationTool",
        concat!("fmi2-rs ", env!("CARGO_PKG_VERSION")),
    ));
    root.push_attribute(("variableNamingConvention", "structured"));
    root.push_attribute(("numberOfEventIndicators", "0"));
    w.write_event(Event::Start(root)).map_err(io)?;

    let flag = |b: bool| if b { "true" } else { "false" };
    let mut cs = BytesStart::new("CoSimulation");
    cs.push_attribute(("modelIdentifier", info.identifier));
    cs.push_attribute(("needsExecutionTool", "false"));
    cs.push_attribute((
        "canHandleVariableCommunicationStepSize",
        flag(info.variable_step),
    ));
    cs.push_attribute(("canInterpolateInputs", flag(info.can_interpolate_inputs)));
    cs.push_attribute(("maxOutputDerivativeOrder", "0"));
    cs.push_attribute(("canRunAsynchronuously", "false"));
    cs.push_attribute(("canBeInstantiatedOnlyOncePerProcess", "false"));
    cs.push_attribute(("canNotUseMemoryManagementFunctions", "true"));
    cs.push_attribute(("canGetAndSetFMUstate", "true"));
    cs.push_attribute(("canSerializeFMUstate", "true"));
    cs.push_attribute(("providesDirectionalDerivative", "false"));
    w.write_event(Event::Empty(cs)).map_err(io)?;

    let used: BTreeSet<&str> = table
        .variables()
        .iter()
        .filter_map(|v| v.unit.as_deref())
        .collect();
    if !used.is_empty() {
        w.write_event(Event::Start(BytesStart::new("UnitDefinitions")))
            .map_err(io)?;
        for u in used {
            let mut unit = BytesStart::new("Unit");
            unit.push_attribute(("name", u));
            match units::base_exponents(u) {
                Some(e) => {
                    w.write_event(Event::Start(unit)).map_err(io)?;
                    let mut base = BytesStart::new("BaseUnit");
                    for (name, k) in units::BASE_NAMES.iter().zip(e) {
                        if k != 0 {
                            base.push_attribute((*name, k.to_string().as_str()));
                        }
                    }
                    w.write_event(Event::Empty(base)).map_err(io)?;
                    w.write_event(Event::End(BytesEnd::new("Unit")))
                        .map_err(io)?;
                }
                None => w.write_event(Event::Empty(unit)).map_err(io)?,
            }
        }
        w.write_event(Event::End(BytesEnd::new("UnitDefinitions")))
            .map_err(io)?;
    }

    w.write_event(Event::Start(BytesStart::new("LogCategories")))
        .map_err(io)?;
    for (name, desc) in LOG_CATEGORIES {
        let mut c = BytesStart::new("Category");
        c.push_attribute(("name", name));
        c.push_attribute(("description", desc));
        w.write_event(Event::Empty(c)).map_err(io)?;
    }
    w.write_event(Event::End(BytesEnd::new("LogCategories")))
        .map_err(io)?;

    if let Some((start, stop, step)) = info.default_experiment {
        let mut d = BytesStart::new("DefaultExperiment");
        d.push_attribute(("startTime", fmt_real(start).as_str()));
        d.push_attribute(("stopTime", fmt_real(stop).as_str()));
        d.push_attribute(("stepSize", fmt_real(step).as_str()));
        w.write_event(Event::Empty(d)).map_err(io)?;
    }

    w.write_event(Event::Start(BytesStart::new("ModelVariables")))
        .map_err(io)?;
    for v in table.variables() {
        let mut sv = BytesStart::new("ScalarVariable");
        sv.push_attribute(("name", v.name.as_str()));
        sv.push_attribute(("valueReference", v.vr.to_string().as_str()));
        if !v.description.is_empty() {
            sv.push_attribute(("description", v.description.as_str()));
        }
        sv.push_attribute(("causality", causality(v.causality)));
        sv.push_attribute(("variability", variability(v.variability)));
        if let Some(i) = v.initial {
            sv.push_attribute(("initial", initial(i)));
        }
        w.write_event(Event::Start(sv)).map_err(io)?;
        let tag = match v.var_type {
            VarType::Real => "Real",
            VarType::Integer => "Integer",
            VarType::Boolean => "Boolean",
            VarType::String => "String",
        };
        let mut t = BytesStart::new(tag);
        if let Some(u) = &v.unit {
            t.push_attribute(("unit", u.as_str()));
        }
        let limit = |x: f64| match v.var_type {
            // Integer bounds were declared as i32 and converted exactly.
            VarType::Integer => format!("{}", x as i64),
            _ => fmt_real(x),
        };
        if let Some(x) = v.range.xml_min() {
            t.push_attribute(("min", limit(x).as_str()));
        }
        if let Some(x) = v.range.xml_max() {
            t.push_attribute(("max", limit(x).as_str()));
        }
        if let Some(s) = &v.start {
            let text = match s {
                Value::Real(x) => fmt_real(*x),
                Value::Integer(x) => x.to_string(),
                Value::Boolean(x) => x.to_string(),
                Value::String(x) => x.clone(),
            };
            t.push_attribute(("start", text.as_str()));
        }
        w.write_event(Event::Empty(t)).map_err(io)?;
        w.write_event(Event::End(BytesEnd::new("ScalarVariable")))
            .map_err(io)?;
    }
    w.write_event(Event::End(BytesEnd::new("ModelVariables")))
        .map_err(io)?;

    // ModelStructure indices are 1-based positions in ModelVariables, which is vr + 1 here.
    let index = |vr: u32| (vr + 1).to_string();
    let deps = |list: &[u32]| {
        let mut l = list.to_vec();
        l.sort_unstable();
        l.dedup();
        let idx: Vec<String> = l.iter().map(|d| index(*d)).collect();
        let kinds: Vec<&str> = l.iter().map(|_| "dependent").collect();
        (idx.join(" "), kinds.join(" "))
    };
    w.write_event(Event::Start(BytesStart::new("ModelStructure")))
        .map_err(io)?;
    let outputs: Vec<_> = table
        .variables()
        .iter()
        .filter(|v| v.causality == Causality::Output)
        .collect();
    if !outputs.is_empty() {
        w.write_event(Event::Start(BytesStart::new("Outputs")))
            .map_err(io)?;
        for v in &outputs {
            let mut u = BytesStart::new("Unknown");
            u.push_attribute(("index", index(v.vr).as_str()));
            let list = if v.variability == Variability::Constant {
                Some(Vec::new())
            } else {
                v.depends_on.clone()
            };
            if let Some(list) = list {
                let (i, k) = deps(&list);
                u.push_attribute(("dependencies", i.as_str()));
                u.push_attribute(("dependenciesKind", k.as_str()));
            }
            w.write_event(Event::Empty(u)).map_err(io)?;
        }
        w.write_event(Event::End(BytesEnd::new("Outputs")))
            .map_err(io)?;
    }
    let initial_unknowns: Vec<_> = table
        .variables()
        .iter()
        .filter(|v| {
            (v.causality == Causality::Output
                && matches!(v.initial, Some(Initial::Approx | Initial::Calculated)))
                || v.causality == Causality::CalculatedParameter
        })
        .collect();
    if !initial_unknowns.is_empty() {
        w.write_event(Event::Start(BytesStart::new("InitialUnknowns")))
            .map_err(io)?;
        for v in initial_unknowns {
            let mut u = BytesStart::new("Unknown");
            u.push_attribute(("index", index(v.vr).as_str()));
            if let Some(list) = &v.initial_depends_on {
                let (i, k) = deps(list);
                u.push_attribute(("dependencies", i.as_str()));
                u.push_attribute(("dependenciesKind", k.as_str()));
            }
            w.write_event(Event::Empty(u)).map_err(io)?;
        }
        w.write_event(Event::End(BytesEnd::new("InitialUnknowns")))
            .map_err(io)?;
    }
    w.write_event(Event::End(BytesEnd::new("ModelStructure")))
        .map_err(io)?;
    w.write_event(Event::End(BytesEnd::new("fmiModelDescription")))
        .map_err(io)?;
    let mut out = String::from_utf8(w.into_inner()).map_err(|e| e.to_string())?;
    out.push('\n');
    Ok(out)
}
