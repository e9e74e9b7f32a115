//! docs/system.schema.json describes exactly the fields the parser accepts, and every example
//! system in examples/two_mass parses.

use std::collections::BTreeSet;
use std::path::Path;

use serde_json::Value;

fn root() -> &'static Path {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
}

fn keys(v: &Value) -> BTreeSet<String> {
    v.as_object().unwrap().keys().cloned().collect()
}

#[test]
fn schema_fields_match_the_parser() {
    let schema: Value = serde_json::from_str(
        &std::fs::read_to_string(root().join("docs/system.schema.json")).unwrap(),
    )
    .unwrap();
    // A description with every optional field present, serialized back by serde: its keys are
    // the fields the parser knows.
    let full = cosim::system::parse(
        Path::new("full.json"),
        r#"{"fmus": {"a": {"path": "x.fmu", "parameters": {"p": 1}, "preload": []}},
            "connections": [{"from": "a.y", "to": "a.u"}],
            "master": {"algorithm": "iterative", "step": 0.1, "start": 0, "stop": 1,
                       "inputs": "linear", "order": ["a"], "threads": 1,
                       "iteration": {"max": 3, "tolerance": 0, "relative_tolerance": 0,
                                     "acceleration": "aitken", "relaxation": 0.5, "reuse": 1,
                                     "columns": 10, "filter": 1e-3, "predictor": "linear",
                                     "accelerate": ["a"], "scheme": "serial", "on_divergence": "error"},
                       "initialization": {"acceleration": "none", "relaxation": 1, "max": 3,
                                          "tolerance": 0, "relative_tolerance": 0,
                                          "filter": 1e-6, "on_divergence": "warn"}},
            "output": {"path": "r.csv", "variables": ["a.y"], "every": 2}}"#,
    )
    .unwrap();
    let full = serde_json::to_value(&full).unwrap();
    let p = &schema["properties"];
    assert_eq!(keys(p), keys(&full));
    assert_eq!(
        keys(&p["fmus"]["additionalProperties"]["properties"]),
        keys(&full["fmus"]["a"])
    );
    assert_eq!(keys(&p["master"]["properties"]), keys(&full["master"]));
    assert_eq!(
        keys(&p["master"]["properties"]["iteration"]["properties"]),
        keys(&full["master"]["iteration"])
    );
    assert_eq!(
        keys(&p["master"]["properties"]["initialization"]["properties"]),
        keys(&full["master"]["initialization"])
    );
    assert_eq!(keys(&p["output"]["properties"]), keys(&full["output"]));
    // Every enum value of the schema is accepted by the parser.
    for alg in p["master"]["properties"]["algorithm"]["enum"]
        .as_array()
        .unwrap()
    {
        let text = format!(r#"{{"fmus": {{}}, "master": {{"algorithm": {alg}, "step": 1}}}}"#);
        cosim::system::parse(Path::new("e.json"), &text).unwrap();
    }
    for acc in p["master"]["properties"]["iteration"]["properties"]["acceleration"]["enum"]
        .as_array()
        .unwrap()
    {
        let text = format!(
            r#"{{"fmus": {{}}, "master": {{"algorithm": "iterative", "step": 1, "iteration": {{"acceleration": {acc}}}}}}}"#
        );
        cosim::system::parse(Path::new("e.json"), &text).unwrap();
    }
}

#[test]
fn example_systems_parse() {
    let dir = root().join("examples/two_mass");
    let mut n = 0;
    for e in std::fs::read_dir(&dir).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "json") {
            let text = std::fs::read_to_string(&p).unwrap();
            // sweep.json is a sweep of these systems (docs/sweeps.md), not a system.
            if p.file_name().is_some_and(|f| f == "sweep.json") {
                cosim::sweep::spec::parse(&p, &text).unwrap();
                continue;
            }
            cosim::system::parse(&p, &text).unwrap();
            n += 1;
        }
    }
    assert!(n >= 3, "examples/two_mass has {n} systems");
}
