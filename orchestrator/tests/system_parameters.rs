//! System-level parameters (`parameters` in the system JSON, docs/cosim.md §2): one value set
//! into several FMU variables. A system using them must run exactly as the same system with the
//! values written into each instance, and every way of getting them wrong must be refused with
//! the JSON path of the culprit.

use std::path::{Path, PathBuf};

use cosim::system::{Overrides, System};
use cosim::testing::oscillator_fmu;

/// Two oscillators coupled A → B as in examples/two_mass/jacobi.json, with the masses and
/// stiffnesses given either per instance or through `system` (a JSON object, or "" for none).
fn system(dir: &Path, name: &str, a: &str, b: &str, system: &str) -> PathBuf {
    let fmu = dir.join("osc.fmu");
    if !fmu.exists() {
        std::fs::copy(oscillator_fmu(), &fmu).unwrap();
    }
    let params = if system.is_empty() {
        String::new()
    } else {
        format!(r#""parameters": {system},"#)
    };
    let text = format!(
        r#"{{
  "fmus": {{
    "A": {{"path": "osc.fmu", "parameters": {{"x0": 1.0, "k_c": 20.0, "c_c": 0.2 {a}}}}},
    "B": {{"path": "osc.fmu", "parameters": {{"x0": 0.0 {b}}}}}
  }},
  {params}
  "connections": [
    {{"from": "A.F_c", "to": "B.F"}},
    {{"from": "B.x", "to": "A.x_other"}},
    {{"from": "B.v", "to": "A.v_other"}}
  ],
  "master": {{"algorithm": "jacobi", "step": 1e-3, "stop": 0.5}},
  "output": {{"path": "{name}.csv", "variables": ["A.x", "B.x", "B.v"]}}
}}"#
    );
    let file = dir.join(format!("{name}.json"));
    std::fs::write(&file, text).unwrap();
    file
}

fn load(file: &Path) -> anyhow::Result<System> {
    System::load(file, &Overrides::default())
}

#[test]
fn a_system_parameter_equals_setting_each_target() {
    let dir = tempfile::tempdir().unwrap();
    let each = system(
        dir.path(),
        "each",
        r#", "m": 2.5, "k": 30.0"#,
        r#", "m": 2.5, "k": 30.0, "c": 0.3"#,
        "",
    );
    let shared = system(
        dir.path(),
        "shared",
        "",
        r#", "c": 0.3"#,
        r#"{"mass": {"value": 2.5, "unit": "kg", "targets": ["A.m", "B.m"],
             "description": "both masses"},
            "stiffness": {"value": 30.0, "targets": ["A.k", "B.k"]}}"#,
    );
    for f in [&each, &shared] {
        cosim::run::run(&load(f).unwrap(), false).unwrap();
    }
    let a = std::fs::read(dir.path().join("each.csv")).unwrap();
    let b = std::fs::read(dir.path().join("shared.csv")).unwrap();
    assert!(a.len() > 1000);
    assert_eq!(a, b, "the CSVs must be byte-identical");
    // And the value did reach the FMUs: with another mass the rows differ.
    let other = system(
        dir.path(),
        "other",
        "",
        r#", "c": 0.3"#,
        r#"{"mass": {"value": 3.0, "targets": ["A.m", "B.m"]},
            "stiffness": {"value": 30.0, "targets": ["A.k", "B.k"]}}"#,
    );
    cosim::run::run(&load(&other).unwrap(), false).unwrap();
    assert_ne!(a, std::fs::read(dir.path().join("other.csv")).unwrap());
}

#[test]
fn wrong_system_parameters_are_refused_naming_the_culprit() {
    let dir = tempfile::tempdir().unwrap();
    let cases = [
        (
            r#"{"m": {"value": 2.0, "targets": ["C.m"]}}"#,
            "",
            "parameters.m.targets[0]",
            "no instance \"C\"",
        ),
        (
            r#"{"m": {"value": 2.0, "targets": ["A.mass"]}}"#,
            "",
            "parameters.m.targets[0]",
            "no variable matching \"mass\"",
        ),
        (
            r#"{"m": {"value": 2.0, "targets": ["Am"]}}"#,
            "",
            "parameters.m.targets[0]",
            "not of the form <instance>.<variable>",
        ),
        (
            r#"{"m": {"value": 2.0, "unit": "g", "targets": ["A.m", "B.m"]}}"#,
            "",
            "parameters.m.targets[0] (A.m)",
            "the parameter is in \"g\" but A.m is in \"kg\"",
        ),
        (
            r#"{"m": {"value": 2.0, "targets": ["A.m", "B.m"]}}"#,
            r#", "m": 2.0"#,
            "parameters.m.targets[1] (B.m)",
            "also set by fmus.B.parameters.m",
        ),
        (
            r#"{"m": {"value": 2.0, "targets": ["A.m"]}, "n": {"value": 3.0, "targets": ["A.m"]}}"#,
            "",
            "parameters.n.targets[0] (A.m)",
            "also a target of parameters.m",
        ),
        (
            r#"{"m": {"value": true, "targets": ["A.m"]}}"#,
            "",
            "parameters.m.targets[0] (A.m)",
            "",
        ),
        (
            r#"{"m": {"value": 1.0, "targets": ["A.x"]}}"#,
            "",
            "parameters.m.targets[0] (A.x)",
            "",
        ),
        (
            r#"{"m": {"value": 1.0, "targets": []}}"#,
            "",
            "parameters.m.targets",
            "no targets",
        ),
        (
            r#"{"a.b": {"value": 1.0, "targets": ["A.m"]}}"#,
            "",
            "parameters.a.b",
            "no dot",
        ),
    ];
    for (i, (params, b, at, what)) in cases.iter().enumerate() {
        let f = system(dir.path(), &format!("bad{i}"), "", b, params);
        let e = format!(
            "{:#}",
            load(&f)
                .err()
                .unwrap_or_else(|| panic!("case {i} accepted"))
        );
        assert!(e.contains(at), "case {i}: {e}");
        assert!(e.contains(what), "case {i}: {e}");
    }
    // An unknown field of an entry is a parse error naming it.
    let f = system(
        dir.path(),
        "typo",
        "",
        "",
        r#"{"m": {"value": 2.0, "target": ["A.m"]}}"#,
    );
    let e = format!("{:#}", load(&f).err().unwrap());
    assert!(e.contains("parameters.m") && e.contains("target"), "{e}");
}
