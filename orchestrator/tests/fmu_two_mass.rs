//! End-to-end tests over the packaged oscillator FMU (`cargo xtask package` writes it to
//! target/fmus; env FMU_DIR overrides): import, instantiation, the two-mass benchmark against the
//! closed-form solution, error handling and the results files.

use std::path::Path;

use cosim::system::{Overrides, System, parse};
use cosim::testing::{TwoMass, oscillator_fmu};

fn two_mass_json(master: &str, output: &Path) -> String {
    TwoMass::default().system_json(
        &oscillator_fmu(),
        master,
        Some(&format!(
            r#"{{"path": "{}", "variables": ["A.x", "B.x"]}}"#,
            output.display()
        )),
    )
}

/// Runs the two-mass system with the given master settings; returns (max error over the grid
/// in m, mean iterations, rows).
fn two_mass(master: &str) -> (f64, f64, u64) {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("r.csv");
    let file = dir.path().join("sys.json");
    std::fs::write(&file, two_mass_json(master, &csv)).unwrap();
    let sys = System::load(&file, &Overrides::default()).unwrap();
    let report = cosim::run::run(&sys, false).unwrap();
    let text = std::fs::read_to_string(&csv).unwrap();
    let exact = TwoMass::default();
    let mut err = 0.0f64;
    for line in text.lines().skip(1) {
        let v: Vec<f64> = line.split(',').map(|s| s.parse().unwrap()).collect();
        let e = exact.exact(v[0]);
        err = err.max((v[1] - e[0]).abs()).max((v[2] - e[2]).abs());
    }
    (err, report.statistics.iterations_mean, report.rows)
}

fn master(alg: &str, inputs: &str, h: f64, extra: &str) -> String {
    format!(
        r#"{{"algorithm": "{alg}", "step": {h}, "stop": 2.0, "inputs": "{inputs}", "threads": 1{extra}}}"#
    )
}

#[test]
fn two_mass_errors_and_orders_against_the_closed_form() {
    let iter = r#", "iteration": {"max": 100, "tolerance": 1e-13, "relative_tolerance": 1e-11, "acceleration": "iqn-ils"}"#;
    println!("| algorithm | inputs | h = 4e-3 | h = 2e-3 | h = 1e-3 | order |");
    println!("|---|---|---|---|---|---|");
    for (alg, inputs, expect) in [
        ("jacobi", "constant", 1.0),
        ("gauss-seidel", "constant", 1.0),
        ("iterative", "constant", 1.0),
        ("jacobi", "linear", 0.0),
        ("gauss-seidel", "linear", 0.0),
        ("iterative", "linear", 2.0),
    ] {
        let errs: Vec<f64> = [4e-3, 2e-3, 1e-3]
            .iter()
            .map(|&h| two_mass(&master(alg, inputs, h, iter)).0)
            .collect();
        let p = (errs[1] / errs[2]).log2();
        println!(
            "| {alg} | {inputs} | {:.3e} | {:.3e} | {:.3e} | {p:.2} |",
            errs[0], errs[1], errs[2]
        );
        if expect > 0.0 {
            assert!(
                (p - expect).abs() < 0.15,
                "{alg} {inputs}: order {p}, errors {errs:?}"
            );
        }
        if alg == "iterative" && inputs == "linear" {
            // Amplitudes are ≈ 1 m: the absolute error is the relative one.
            assert!(errs[2] < 1e-4, "error {} at h = 1e-3", errs[2]);
        }
    }
}

#[test]
fn two_mass_iteration_counts_per_acceleration() {
    println!("| sweep | acceleration | mean iterations per step (h = 1e-2) | max error |");
    println!("|---|---|---|---|");
    let mut table = Vec::new();
    for scheme in ["parallel", "serial"] {
        for acc in ["none", "constant", "aitken", "iqn-ils"] {
            let extra = format!(
                r#", "iteration": {{"max": 100, "tolerance": 1e-13, "relative_tolerance": 1e-11, "acceleration": "{acc}", "relaxation": 0.5, "scheme": "{scheme}"}}"#
            );
            let (e, it, _) = two_mass(&master("iterative", "linear", 1e-2, &extra));
            println!("| {scheme} | {acc} | {it:.2} | {e:.3e} |");
            table.push((scheme, acc, it, e));
        }
    }
    let get = |s: &str, a: &str| table.iter().find(|r| r.0 == s && r.1 == a).unwrap();
    for s in ["parallel", "serial"] {
        assert!(get(s, "iqn-ils").2 < get(s, "constant").2 / 4.0);
        // Every variant converges to the same coupled solution.
        assert!((get(s, "aitken").3 - get(s, "iqn-ils").3).abs() < 1e-8);
    }
    assert!(get("serial", "aitken").2 < get("serial", "constant").2);
}

#[test]
fn a_diverging_fmu_stops_cleanly_and_keeps_the_rows() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("r.csv");
    let file = dir.path().join("sys.json");
    // A coupling spring far too stiff for an explicit (Jacobi) exchange at this step: k_c h²/m
    // = 1000 ≫ 4, so the exchanged positions grow by about that factor per step and overflow to
    // ±inf after some hundred steps (each FMU alone is exact and stable; the FMUs' ranges refuse
    // the negative damping this test used before); the master must stop at the first
    // non-finite output.
    let text = two_mass_json(&master("jacobi", "constant", 1e-3, ""), &csv)
        .replace("\"k_c\": 20,", "\"k_c\": 1000000000,");
    assert!(
        text.contains("1000000000"),
        "the fixture must set the stiff spring"
    );
    std::fs::write(&file, text).unwrap();
    let sys = System::load(&file, &Overrides::default()).unwrap();
    let err = format!("{:#}", cosim::run::run(&sys, false).unwrap_err());
    assert!(
        err.contains("inf at t =") || err.contains("NaN at t ="),
        "{err}"
    );
    assert!(
        err.contains("A: output") || err.contains("B: output"),
        "{err}"
    );
    let rows = std::fs::read_to_string(&csv).unwrap();
    let n = rows.lines().count();
    assert!(n > 100, "rows up to the failure are kept: {n}");
    let side: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("r.csv.json")).unwrap())
            .unwrap();
    assert!(side["error"].as_str().unwrap().contains("output"));
    assert_eq!(side["rows"].as_u64().unwrap() as usize, n - 1);
}

#[test]
fn an_fmu_error_names_the_call_and_carries_the_fmu_log() {
    let fmu =
        cosim::fmu::Fmu::open(&oscillator_fmu(), &cosim::fmu::OpenOptions::default()).unwrap();
    let mut inst = fmu.instantiate("lonely").unwrap();
    // fmi2DoStep before initialization is illegal in FMI 2.0: the FMU must refuse and say why.
    let err = inst.do_step(0.0, 0.1).unwrap_err();
    let msg = format!("{err:#}");
    assert!(
        msg.starts_with("lonely: fmi2DoStep returned fmi2Error at t = 0 s"),
        "{msg}"
    );
    assert!(
        msg.contains("FMU log:"),
        "the FMU's own message is included: {msg}"
    );
    assert!(!inst.log(5).is_empty());
    println!("{msg}");
}

#[test]
fn system_errors_name_the_file_and_path() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("r.csv");
    let file = dir.path().join("sys.json");
    let good = two_mass_json(&master("jacobi", "constant", 1e-3, ""), &csv);
    let cases = [
        (
            good.replace("\"to\": \"B.F\"", "\"to\": \"B.G\""),
            "connections[0].to: B has no variable matching \"G\"",
        ),
        (
            good.replace("\"from\": \"B.x\"", "\"from\": \"B.F\""),
            "connections[1].from: B.F has causality input, not output",
        ),
        (
            good.replace("\"to\": \"A.x_other\"", "\"to\": \"A.x\""),
            "connections[1].to: A.x has causality output, not input",
        ),
        (
            good.replace("\"k_c\": 0,", "\"kk\": 0,"),
            "fmus.B.parameters.kk: ",
        ),
        (
            good.replace("\"m\": 2", "\"m\": true"),
            "fmus.B.parameters.m: m is of type Real",
        ),
        (
            good.replace("\"from\": \"A.F_c\"", "\"from\": \"C.F_c\""),
            "connections[0].from: no instance \"C\"",
        ),
        (
            good.replace("oscillator.fmu", "missing.fmu"),
            "fmus.A.path: cannot open",
        ),
        (
            good.replace("\"to\": \"A.v_other\"", "\"to\": \"A.x_other\""),
            "connections[2].to: A.x_other is already the target of connections[1]",
        ),
        (
            good.replace(
                "\"algorithm\": \"jacobi\"",
                "\"algorithm\": \"jacobi\", \"speed\": 1",
            ),
            "master.speed: unknown field",
        ),
    ];
    for (text, expect) in cases {
        std::fs::write(&file, text).unwrap();
        let e = format!(
            "{:#}",
            System::load(&file, &Overrides::default()).unwrap_err()
        );
        assert!(e.starts_with(&format!("{}: ", file.display())), "{e}");
        assert!(e.contains(expect), "expected {expect:?} in {e}");
    }
    // Unequal pattern index sets are an error.
    let spec = parse(
        &file,
        &good.replace(
            "\"from\": \"B.x\", \"to\": \"A.x_other\"",
            "\"from\": \"B.x[*]\", \"to\": \"A.x_other[*]\"",
        ),
    )
    .unwrap();
    let e = format!(
        "{:#}",
        System::from_spec(&file, spec, &Overrides::default()).unwrap_err()
    );
    assert!(
        e.contains("connections[1].from: B has no variable matching"),
        "{e}"
    );
}

#[test]
fn cli_run_check_inspect() {
    let exe = env!("CARGO_BIN_EXE_cosim");
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("r.csv");
    let file = dir.path().join("sys.json");
    std::fs::write(
        &file,
        two_mass_json(&master("gauss-seidel", "constant", 1e-2, ""), &csv),
    )
    .unwrap();
    let out = std::process::Command::new(exe)
        .args(["check"])
        .arg(&file)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stdout).contains("OK: 2 instances, 3 connections"));
    let other = dir.path().join("o.csv");
    let out = std::process::Command::new(exe)
        .args(["run", "-q", "--stop", "0.5"])
        .arg(&file)
        .arg("--output")
        .arg(&other)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(&other).unwrap();
    assert_eq!(text.lines().next().unwrap(), "time,A.x,B.x");
    assert_eq!(text.lines().count(), 52, "header + t = 0..0.5 by 0.01");
    let out = std::process::Command::new(exe)
        .args(["inspect", "--json"])
        .arg(oscillator_fmu())
        .output()
        .unwrap();
    let md: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(md["coSimulation"]["canGetAndSetFMUstate"], true);
    let out = std::process::Command::new(exe)
        .args(["run", "/nonexistent.json"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.starts_with("error: cannot read /nonexistent.json"),
        "{err}"
    );
}

#[test]
fn initialization_resolves_the_coupling_and_units_are_checked() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("r.csv");
    let file = dir.path().join("sys.json");
    // B starts at x₂ = 0.5 m: A's F_c at t₀ must already see it, F_c = k_c (x₁ − x₂) = 20 · 0.5.
    let text = two_mass_json(&master("jacobi", "constant", 1e-3, ""), &csv)
        .replace("\"x0\": 0,", "\"x0\": 0.5,")
        .replace(
            "\"variables\": [\"A.x\", \"B.x\"]",
            "\"variables\": [\"A.F_c\", \"A.x_other\", \"B.F\"]",
        );
    assert!(text.contains("\"x0\": 0.5"), "{text}");
    std::fs::write(&file, &text).unwrap();
    let mut sys = System::load(&file, &Overrides::default()).unwrap();
    assert!(sys.warnings.is_empty(), "{:?}", sys.warnings);
    sys.settings.stop = 1e-3;
    cosim::run::run(&sys, false).unwrap();
    let rows = std::fs::read_to_string(&csv).unwrap();
    let first: Vec<f64> = rows
        .lines()
        .nth(1)
        .unwrap()
        .split(',')
        .map(|s| s.parse().unwrap())
        .collect();
    assert_eq!(first, vec![0.0, 10.0, 0.5, 10.0]);
    let side: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("r.csv.json")).unwrap())
            .unwrap();
    // Round 1 reads F_c with x_other still at its start value 0, round 2 sees x₂ = 0.5, round 3
    // confirms nothing changes.
    assert_eq!(side["statistics"]["init_rounds"], 3);
    assert_eq!(side["statistics"]["units"][0]["name"], "A");
    // A position fed into a force input is legal FMI but suspicious: a warning names both units.
    let odd = text.replace(
        "{\"from\": \"B.v\", \"to\": \"A.v_other\"}",
        "{\"from\": \"B.v\", \"to\": \"A.v_other\"}, {\"from\": \"B.x\", \"to\": \"A.F\"}",
    );
    std::fs::write(&file, odd).unwrap();
    let sys = System::load(&file, &Overrides::default()).unwrap();
    assert!(
        sys.warnings
            .iter()
            .any(|w| w.contains("unit mismatch: B.x is in m, A.F in N")),
        "{:?}",
        sys.warnings
    );
}

/// A stop time the step does not divide: the run takes ⌈(stop − t₀)/h⌉ steps and ends just past
/// stop, so the FMUs are told that end time — ours reject a step past the stop time they were
/// given (FMI 2.0 §4.2.4), and stop = 0.0105 s at h = 1 ms used to fail on its 11th step.
#[test]
fn a_stop_time_the_step_does_not_divide_runs_to_the_next_step() {
    let m = r#"{"algorithm": "gauss-seidel", "step": 0.001, "stop": 0.0105}"#;
    let (_, _, rows) = two_mass(m);
    assert_eq!(rows, 12, "t = 0 and 11 steps to 0.011 s");
}
