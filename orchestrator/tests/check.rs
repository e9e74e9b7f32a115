//! `cosim check --instantiate` refuses what `cosim run` would refuse at initialization: the
//! oscillator's mass is declared `min > 0`, so m = −1 passes the plain check (the description
//! is well formed) and fails at fmi2ExitInitializationMode with the parameter named.

use std::path::Path;
use std::process::Command;

use cosim::testing::oscillator_fmu;

fn check(file: &Path, instantiate: bool) -> (bool, String) {
    let mut c = Command::new(env!("CARGO_BIN_EXE_cosim"));
    c.arg("check");
    if instantiate {
        c.arg("--instantiate");
    }
    let out = c.arg(file).output().unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr),
    )
}

#[test]
fn check_instantiate_initializes_and_refuses_a_parameter_out_of_range() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(oscillator_fmu(), dir.path().join("osc.fmu")).unwrap();
    let system = |m: f64| {
        format!(
            r#"{{"fmus": {{"A": {{"path": "osc.fmu", "parameters": {{"m": {m:?}}}}}}},
               "master": {{"algorithm": "jacobi", "step": 1e-3, "stop": 0.01}}}}"#
        )
    };
    let good = dir.path().join("good.json");
    std::fs::write(&good, system(2.0)).unwrap();
    let bad = dir.path().join("bad.json");
    std::fs::write(&bad, system(-1.0)).unwrap();
    for inst in [false, true] {
        let (ok, out) = check(&good, inst);
        assert!(ok, "--instantiate {inst}: {out}");
        assert!(out.contains("OK: 1 instances"), "{out}");
    }
    // The plain check reads the description only: the range is the FMU's to check.
    let (ok, out) = check(&bad, false);
    assert!(ok, "{out}");
    let (ok, out) = check(&bad, true);
    assert!(
        !ok,
        "an out-of-range mass passed check --instantiate: {out}"
    );
    assert!(out.contains("error:") && out.contains("m = -1"), "{out}");
    // And no run artefact is left behind by check.
    assert!(!dir.path().join("bad.csv").exists() && !dir.path().join("good.csv").exists());
}
