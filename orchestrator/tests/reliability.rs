//! Issue 15 for `cosim run`: no lost input, no interleaved output, no silent wrong result.
//! Each test builds its fixtures in a tempdir: the packaged oscillator FMU (`cargo xtask
//! package`, copied in so that a broken protection can only destroy the copy) and the C gain FMU
//! of tests/c/gain.c.

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use cosim::system::{Overrides, System};
use cosim::testing::{TwoMass, oscillator_fmu};

/// Runs the cosim binary; returns (exit code, stdout, stderr).
fn cosim(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_cosim"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// The two-mass system in `dir` (FMU copied to `dir/osc.fmu`) with `master` settings and
/// output `output` (a JSON string), written to `dir/name`.
fn two_mass(dir: &Path, name: &str, master: &str, output: &str) -> PathBuf {
    let fmu = dir.join("osc.fmu");
    if !fmu.exists() {
        std::fs::copy(oscillator_fmu(), &fmu).unwrap();
    }
    let file = dir.join(name);
    let text = TwoMass::default().system_json(
        Path::new("osc.fmu"),
        master,
        Some(&format!(
            r#"{{"path": {output}, "variables": ["A.x", "B.x"]}}"#
        )),
    );
    std::fs::write(&file, text).unwrap();
    file
}

const JACOBI: &str = r#"{"algorithm": "jacobi", "step": 1e-3, "stop": 0.1}"#;

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// The files in `dir`, sorted.
fn listing(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// Runs `cosim run` expecting the refusal of an output that is an input: exit 1, one `error:`
/// line containing `expect`, and no file in `dir` added or changed.
fn assert_refused(dir: &Path, args: &[&str], expect: &str) {
    let before: Vec<(String, Vec<u8>)> = listing(dir)
        .into_iter()
        .map(|n| {
            let b = std::fs::read(dir.join(&n)).unwrap_or_default();
            (n, b)
        })
        .collect();
    let mut all = vec!["run", "-q"];
    all.extend_from_slice(args);
    let (code, _, err) = cosim(&all);
    assert_eq!(code, 1, "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.starts_with("error: ") && err.contains(expect), "{err}");
    let after: Vec<(String, Vec<u8>)> = listing(dir)
        .into_iter()
        .map(|n| {
            let b = std::fs::read(dir.join(&n)).unwrap_or_default();
            (n, b)
        })
        .collect();
    assert!(before == after, "files changed: {:?}", listing(dir));
}

#[test]
fn an_output_that_is_an_input_is_refused_with_nothing_written() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // output.path = the system file itself.
    let sys = two_mass(d, "sys.json", JACOBI, r#""sys.json""#);
    assert_refused(d, &[s(&sys)], "the results CSV ".to_string().as_str());
    let (_, _, err) = cosim(&["run", "-q", s(&sys)]);
    assert!(
        err.contains("would overwrite the system description"),
        "{err}"
    );
    // output.path = the FMU.
    let sys = two_mass(d, "sys.json", JACOBI, r#""osc.fmu""#);
    assert_refused(d, &[s(&sys)], "would overwrite the FMU of instance A");
    // The sidecar of r.csv is the system r.csv.json.
    std::fs::remove_file(&sys).unwrap();
    let sys = two_mass(d, "r.csv.json", JACOBI, r#""r.csv""#);
    assert_refused(d, &[s(&sys)], "the sidecar JSON");
    std::fs::remove_file(&sys).unwrap();
    // -o onto the FMU, through a folder that does not exist yet and `..`.
    let sys = two_mass(d, "sys.json", JACOBI, r#""r.csv""#);
    let sneaky = d.join("new/../osc.fmu");
    assert_refused(d, &[s(&sys), "-o", s(&sneaky)], "--output");
    assert!(!d.join("new").exists());
    // A symbolic link to the system file.
    std::os::unix::fs::symlink(&sys, d.join("link.csv")).unwrap();
    assert_refused(
        d,
        &[s(&sys), "-o", s(&d.join("link.csv"))],
        "the system description",
    );
    std::fs::remove_file(d.join("link.csv")).unwrap();
    // A hard link to the FMU.
    std::fs::hard_link(d.join("osc.fmu"), d.join("hard.csv")).unwrap();
    assert_refused(
        d,
        &[s(&sys), "-o", s(&d.join("hard.csv"))],
        "the FMU of instance A",
    );
    std::fs::remove_file(d.join("hard.csv")).unwrap();
    // A preloaded library (a real one: it is loaded before the outputs are checked).
    std::fs::write(
        d.join("empty.c"),
        "int cosim_test_empty(void) { return 0; }\n",
    )
    .unwrap();
    let lib = d.join("empty.so");
    let status = Command::new("cc")
        .args(["-shared", "-fPIC", "-o"])
        .arg(&lib)
        .arg(d.join("empty.c"))
        .status()
        .expect("a C compiler (cc) is needed for this test");
    assert!(status.success());
    assert_refused(
        d,
        &[s(&sys), "--preload", s(&lib), "-o", s(&lib)],
        "would overwrite the preloaded library",
    );
    // An output that is a folder, refused before the run rather than at its final rename.
    std::fs::create_dir(d.join("out")).unwrap();
    assert_refused(d, &[s(&sys), "-o", s(&d.join("out"))], "is a folder");
    std::fs::remove_dir(d.join("out")).unwrap();
    // `cosim check` reports it too, and an ordinary output still runs.
    let sys2 = two_mass(d, "sys2.json", JACOBI, r#""sys2.json""#);
    let (code, _, err) = cosim(&["check", s(&sys2)]);
    assert_eq!(code, 1, "{err}");
    std::fs::remove_file(&sys2).unwrap();
    let (code, _, err) = cosim(&["run", "-q", s(&sys)]);
    assert_eq!(code, 0, "{err}");
    assert!(d.join("r.csv").is_file() && d.join("r.csv.json").is_file());
    assert!(!d.join("r.csv.lock").exists());
}

/// A long run (about a minute) writing `out`, started as a child process.
fn long_run(dir: &Path, out: &Path) -> std::process::Child {
    let sys = two_mass(
        dir,
        "long.json",
        r#"{"algorithm": "jacobi", "step": 1e-5, "stop": 400, "threads": 1}"#,
        r#""unused.csv""#,
    );
    Command::new(env!("CARGO_BIN_EXE_cosim"))
        .args(["run", "-q", s(&sys), "-o", s(out)])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap()
}

fn wait_for(what: &str, mut cond: impl FnMut() -> bool) {
    let t = Instant::now();
    while !cond() {
        assert!(
            t.elapsed() < Duration::from_secs(60),
            "timed out waiting: {what}"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn a_second_run_on_the_same_output_is_refused_and_files_appear_only_at_the_end() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let out = d.join("r.csv");
    std::fs::write(&out, "old results\n").unwrap();
    std::fs::write(d.join("r.csv.json"), "stale sidecar").unwrap();
    let mut child = long_run(d, &out);
    let pid = child.id();
    let lock = d.join("r.csv.lock");
    wait_for("the first run's lock and temporary CSV", || {
        std::fs::read_to_string(&lock).is_ok_and(|s| s.trim() == pid.to_string())
            && listing(d)
                .iter()
                .any(|n| n.starts_with(".r.csv.") && n.ends_with(".part"))
    });
    // The stale sidecar went before the run started; the old CSV stays until the new one is
    // complete.
    assert!(!d.join("r.csv.json").exists());
    assert_eq!(std::fs::read_to_string(&out).unwrap(), "old results\n");
    let short = two_mass(d, "short.json", JACOBI, r#""unused.csv""#);
    let (code, _, err) = cosim(&["run", "-q", s(&short), "-o", s(&out)]);
    assert_eq!(code, 1, "{err}");
    assert!(
        err.starts_with("error: ")
            && err.contains("is being written by another cosim run")
            && err.contains(&format!("(pid {pid})")),
        "{err}"
    );
    assert_eq!(std::fs::read_to_string(&out).unwrap(), "old results\n");
    child.kill().unwrap();
    child.wait().unwrap();
    // A killed run leaves its lock file, which the kernel no longer holds: the next run takes it.
    assert!(lock.exists());
    let (code, _, err) = cosim(&["run", "-q", s(&short), "-o", s(&out)]);
    assert_eq!(code, 0, "{err}");
    let text = std::fs::read_to_string(&out).unwrap();
    assert!(
        text.starts_with("time,A.x,B.x\n") && text.lines().count() == 102,
        "{text}"
    );
    assert!(d.join("r.csv.json").is_file() && !lock.exists());
}

#[test]
fn concurrent_runs_never_interleave_rows() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let out = d.join("r.csv");
    let sys = two_mass(
        d,
        "sys.json",
        r#"{"algorithm": "jacobi", "step": 1e-5, "stop": 2, "threads": 1}"#,
        r#""r.csv""#,
    );
    let runs: Vec<_> = (0..2)
        .map(|_| {
            Command::new(env!("CARGO_BIN_EXE_cosim"))
                .args(["run", "-q", s(&sys)])
                .stderr(Stdio::piped())
                .spawn()
                .unwrap()
        })
        .collect();
    let codes: Vec<i32> = runs
        .into_iter()
        .map(|c| c.wait_with_output().unwrap().status.code().unwrap())
        .collect();
    // Either both ran one after the other or one was refused; never two writers at once.
    assert!(codes.contains(&0), "{codes:?}");
    let text = std::fs::read_to_string(&out).unwrap();
    assert_eq!(text.lines().count(), 200_002);
    for line in text.lines().skip(1) {
        assert_eq!(line.split(',').count(), 3, "{line}");
        for v in line.split(',') {
            v.parse::<f64>().unwrap();
        }
    }
}

fn gain_so(dir: &Path) -> PathBuf {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/c/gain.c");
    let out = dir.join("gain.so");
    let status = Command::new("cc")
        .args(["-shared", "-fPIC", "-O1", "-o"])
        .arg(&out)
        .arg(&src)
        .status()
        .expect("a C compiler (cc) is needed for this test");
    assert!(status.success());
    out
}

/// A gain FMU (tests/c/gain.c) with `extra` variables added to its model description.
fn gain_fmu(dir: &Path, extra: &str) -> PathBuf {
    let xml = format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="gain" guid="{{gain-1}}" generationTool="hand">
  <CoSimulation modelIdentifier="gain" canGetAndSetFMUstate="false"/>
  <ModelVariables>
    <ScalarVariable name="k" valueReference="0" causality="parameter" variability="fixed"><Real start="2"/></ScalarVariable>
    <ScalarVariable name="u" valueReference="1" causality="input"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="y" valueReference="2" causality="output"><Real/></ScalarVariable>
    <ScalarVariable name="z" valueReference="3" causality="output"><Real/></ScalarVariable>
    <ScalarVariable name="fail_get_at" valueReference="4" causality="parameter" variability="fixed"><Real start="1e300"/></ScalarVariable>
    {extra}
  </ModelVariables>
  <ModelStructure><Outputs><Unknown index="3" dependencies="2"/><Unknown index="4" dependencies=""/></Outputs></ModelStructure>
</fmiModelDescription>"#
    );
    let so = std::fs::read(gain_so(dir)).unwrap();
    let path = dir.join("gain.fmu");
    let mut w = zip::ZipWriter::new(std::fs::File::create(&path).unwrap());
    let o = zip::write::SimpleFileOptions::default();
    w.start_file("modelDescription.xml", o).unwrap();
    w.write_all(xml.as_bytes()).unwrap();
    w.start_file("binaries/linux64/gain.so", o).unwrap();
    w.write_all(&so).unwrap();
    w.finish().unwrap();
    path
}

fn load(dir: &Path, json: &str) -> anyhow::Result<System> {
    let file = dir.join("sys.json");
    std::fs::write(&file, json).unwrap();
    System::load(&file, &Overrides::default())
}

#[test]
fn a_failed_run_keeps_its_rows_under_the_final_name_and_says_why() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    gain_fmu(d, "");
    std::fs::write(d.join("r.csv.json"), "stale").unwrap();
    let sys = d.join("sys.json");
    std::fs::write(
        &sys,
        r#"{"fmus": {"g": {"path": "gain.fmu", "parameters": {"fail_get_at": 0.5}}},
            "master": {"algorithm": "jacobi", "step": 0.1, "stop": 1},
            "output": {"path": "r.csv", "variables": ["g.z"]}}"#,
    )
    .unwrap();
    let (code, _, err) = cosim(&["run", "-q", s(&sys)]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("rows kept in"), "{err}");
    let text = std::fs::read_to_string(d.join("r.csv")).unwrap();
    // t = 0 … 0.4 s: five rows and the header.
    assert_eq!(text.lines().count(), 6, "{text}");
    let side: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("r.csv.json")).unwrap()).unwrap();
    assert!(
        side["error"].as_str().unwrap().contains("fmi2GetReal"),
        "{side}"
    );
    assert_eq!(side["rows"], 5);
    assert_eq!(
        listing(d),
        ["gain.fmu", "gain.so", "r.csv", "r.csv.json", "sys.json"]
    );
}

#[test]
fn inputs_sharing_a_value_reference_are_refused_naming_both() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let w = r#"<ScalarVariable name="w" valueReference="1" causality="input"><Real start="0"/></ScalarVariable>"#;
    gain_fmu(d, w);
    let master = r#""master": {"algorithm": "jacobi", "step": 0.1, "stop": 1}"#;
    // Both set.
    let e = format!(
        "{:#}",
        load(
            d,
            &format!(r#"{{"fmus": {{"g": {{"path": "gain.fmu", "parameters": {{"u": 1, "w": 2}}}}}}, {master}}}"#)
        )
        .unwrap_err()
    );
    assert!(e.contains("w and u share valueReference 1"), "{e}");
    // One connected, one set.
    let e = format!(
        "{:#}",
        load(
            d,
            &format!(
                r#"{{"fmus": {{"g": {{"path": "gain.fmu", "parameters": {{"w": 2}}}}, "h": {{"path": "gain.fmu"}}}},
                    "connections": [{{"from": "h.y", "to": "g.u"}}], {master}}}"#
            )
        )
        .unwrap_err()
    );
    assert!(
        e.contains("connections[0].to") && e.contains("u and w share valueReference 1"),
        "{e}"
    );
    // Both connected.
    let e = format!(
        "{:#}",
        load(
            d,
            &format!(
                r#"{{"fmus": {{"g": {{"path": "gain.fmu"}}, "h": {{"path": "gain.fmu"}}}},
                    "connections": [{{"from": "h.y", "to": "g.u"}}, {{"from": "h.z", "to": "g.w"}}], {master}}}"#
            )
        )
        .unwrap_err()
    );
    assert!(e.contains("w and u share valueReference 1"), "{e}");
    // Sharing is harmless when the system sets only one of them.
    load(
        d,
        &format!(
            r#"{{"fmus": {{"g": {{"path": "gain.fmu", "parameters": {{"w": 2}}}}}}, {master}}}"#
        ),
    )
    .unwrap();
}

#[test]
fn every_numeric_master_setting_is_validated() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    gain_fmu(d, "");
    let sys = |master: &str| {
        format!(r#"{{"fmus": {{"g": {{"path": "gain.fmu"}}}}, "master": {master}}}"#)
    };
    let refused = |master: &str, field: &str, what: &str| {
        let e = format!("{:#}", load(d, &sys(master)).unwrap_err());
        assert!(
            e.contains(&format!(": {field}: ")) && e.contains(what),
            "{master}: {e}"
        );
    };
    let it =
        |extra: &str| format!(r#"{{"algorithm": "iterative", "step": 0.1, "stop": 1, {extra}}}"#);
    refused(
        &it(r#""iteration": {"tolerance": -1}"#),
        "master.iteration.tolerance",
        "at least 0",
    );
    refused(
        &it(r#""iteration": {"relative_tolerance": -1e-9}"#),
        "master.iteration.relative_tolerance",
        "at least 0",
    );
    refused(
        &it(r#""initialization": {"tolerance": -1}"#),
        "master.initialization.tolerance",
        "at least 0",
    );
    refused(
        &it(r#""initialization": {"relative_tolerance": -1}"#),
        "master.initialization.relative_tolerance",
        "at least 0",
    );
    refused(
        &it(r#""iteration": {"relaxation": 0}"#),
        "master.iteration.relaxation",
        "positive",
    );
    refused(
        &it(r#""initialization": {"relaxation": -0.5}"#),
        "master.initialization.relaxation",
        "positive",
    );
    refused(
        &it(r#""initialization": {"filter": 1.5}"#),
        "master.initialization.filter",
        "below 1",
    );
    refused(
        &it(r#""iteration": {"filter": -0.1}"#),
        "master.iteration.filter",
        "at least 0",
    );
    refused(
        &it(r#""iteration": {"columns": 0}"#),
        "master.iteration.columns",
        "at least 1",
    );
    refused(
        r#"{"algorithm": "jacobi", "step": 0, "stop": 1}"#,
        "master.step",
        "positive",
    );
    refused(
        r#"{"algorithm": "jacobi", "step": 0.1, "stop": 1e300}"#,
        "master.step",
        "1e301 steps of 0.1 s from 0 s to 1e300 s is more than the limit of 1e9 steps; use a step of at least 1",
    );
    refused(
        r#"{"algorithm": "jacobi", "step": 1e-300, "stop": 1}"#,
        "master.step",
        "more than the limit of 1e9 steps",
    );
    refused(
        r#"{"algorithm": "jacobi", "step": 1e-3, "start": 1e20, "stop": 1.000000000000001e20}"#,
        "master.step",
        "too coarse",
    );
    refused(
        r#"{"algorithm": "jacobi", "step": 0.1, "start": 2, "stop": 1}"#,
        "master.stop",
        "before start",
    );
    // The limit itself is allowed, one step past it is not.
    load(
        d,
        &sys(r#"{"algorithm": "jacobi", "step": 1e-9, "stop": 1}"#),
    )
    .unwrap();
    refused(
        r#"{"algorithm": "jacobi", "step": 1e-9, "stop": 1.000001}"#,
        "master.step",
        "limit",
    );
    // Overrides are named as such; `--stop inf` is refused at once.
    let file = d.join("sys.json");
    std::fs::write(
        &file,
        sys(r#"{"algorithm": "jacobi", "step": 0.1, "stop": 1}"#),
    )
    .unwrap();
    let (code, _, err) = cosim(&["run", "-q", s(&file), "--stop", "inf"]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains(": --stop: must be finite, got inf"), "{err}");
    let (code, _, err) = cosim(&["run", "-q", s(&file), "--step=-1"]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains(": --step: must be positive"), "{err}");
    assert!(!d.join("sys.csv").exists());
}

#[test]
fn the_accelerated_instances_are_known_listed_once_and_not_none() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    gain_fmu(d, "");
    let sys = |accelerate: &str| {
        format!(
            r#"{{"fmus": {{"g": {{"path": "gain.fmu"}}, "h": {{"path": "gain.fmu"}}}},
                "master": {{"algorithm": "jacobi", "step": 0.1, "stop": 1,
                           "iteration": {{"accelerate": {accelerate}}}}}}}"#
        )
    };
    let refused = |accelerate: &str, field: &str, what: &str| {
        let e = format!("{:#}", load(d, &sys(accelerate)).unwrap_err());
        assert!(
            e.contains(&format!(": {field}: ")) && e.contains(what),
            "{accelerate}: {e}"
        );
    };
    refused(
        r#"["g", "wind"]"#,
        "master.iteration.accelerate[1]",
        r#"no instance "wind""#,
    );
    refused(
        r#"["h", "g", "h"]"#,
        "master.iteration.accelerate[2]",
        "h is listed twice",
    );
    refused(
        "[]",
        "master.iteration.accelerate",
        r#"lists no instance; to accelerate nothing use "acceleration": "none""#,
    );
    let s = load(d, &sys(r#"["h"]"#)).unwrap();
    assert_eq!(s.settings.iteration.accelerate, Some(vec![1]));
}

fn iterative(extra: &str) -> String {
    format!(
        r#"{{"algorithm": "iterative", "step": 1e-3, "stop": 2, "inputs": "linear", "threads": 1,
            "iteration": {{{extra}}}}}"#
    )
}

#[test]
fn non_converged_steps_end_with_exit_status_3_and_a_count() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let sys = two_mass(
        d,
        "sys.json",
        &iterative(r#""max": 2, "relative_tolerance": 1e-6, "acceleration": "none""#)
            .replace("\"stop\": 2", "\"stop\": 0.1"),
        r#""r.csv""#,
    );
    let (code, _, err) = cosim(&["run", "-q", s(&sys)]);
    assert_eq!(code, 3, "{err}");
    assert!(
        err.contains("warning: 100 of 100 steps did not converge: worst residual ")
            && err.contains("first at t = 0 s (exit status 3)"),
        "{err}"
    );
    let side: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("r.csv.json")).unwrap()).unwrap();
    assert_eq!(side["statistics"]["not_converged"], 100);
    assert_eq!(side["statistics"]["first_not_converged"], 0.0);
    assert!(side["error"].is_null());
    assert_eq!(
        std::fs::read_to_string(d.join("r.csv"))
            .unwrap()
            .lines()
            .count(),
        102
    );
}

#[test]
fn a_diverging_iteration_stops_the_run() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // Over-relaxation by 2.5 amplifies the negative eigenvalue of the parallel iteration.
    let sys = two_mass(
        d,
        "sys.json",
        &iterative(
            r#""max": 50, "relative_tolerance": 1e-11, "acceleration": "constant", "relaxation": 2.5"#,
        ),
        r#""r.csv""#,
    );
    let (code, _, err) = cosim(&["run", "-q", s(&sys)]);
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("step at t = 0 s diverged: residual")
            && err.contains("more than 1e6 times its limit"),
        "{err}"
    );
    let side: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("r.csv.json")).unwrap()).unwrap();
    assert!(
        side["error"].as_str().unwrap().contains("diverged"),
        "{side}"
    );
    // The row at t₀ is kept.
    assert_eq!(
        std::fs::read_to_string(d.join("r.csv"))
            .unwrap()
            .lines()
            .count(),
        2
    );
}

#[test]
fn aitken_converges_in_the_parallel_scheme() {
    // The issue's case: Aitken, parallel, a = 1e-12. Unbounded, ω cycled through negative
    // values and past 2 and the run went to 1.5e35 with 925 of 2000 steps not converged.
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let sys = two_mass(
        d,
        "sys.json",
        &iterative(r#""max": 50, "tolerance": 1e-12, "acceleration": "aitken", "relaxation": 0.5"#),
        r#""r.csv""#,
    );
    let system = System::load(&sys, &Overrides::default()).unwrap();
    let report = cosim::run::run(&system, false).unwrap();
    let st = &report.statistics;
    assert_eq!((st.steps, st.not_converged), (2000, 0), "{st:?}");
    assert!(st.iterations_mean < 12.0, "{}", st.iterations_mean);
    let exact = TwoMass::default();
    let text = std::fs::read_to_string(d.join("r.csv")).unwrap();
    let mut err = 0.0f64;
    for line in text.lines().skip(1) {
        let v: Vec<f64> = line.split(',').map(|x| x.parse().unwrap()).collect();
        let e = exact.exact(v[0]);
        err = err.max((v[1] - e[0]).abs()).max((v[2] - e[2]).abs());
    }
    // As IQN-ILS at this step (3.853e-6, docs/cosim.md §7).
    assert!(err < 1e-5, "{err}");
    let (code, _, e) = cosim(&["run", "-q", s(&sys)]);
    assert_eq!(code, 0, "{e}");
}

/// SIGTERM and SIGINT stop a run at a step boundary: exit status 128 + N, every row recorded so
/// far complete under the final name, the sidecar naming the signal and the time, and nothing
/// left behind (no `.part`, no lock, no unpacked FMU in the run's TMPDIR).
#[test]
fn a_signal_stops_the_run_at_a_step_boundary_with_its_rows_kept() {
    for (sig, code) in [(libc::SIGTERM, 143), (libc::SIGINT, 130)] {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let tmp = d.join("tmp");
        std::fs::create_dir(&tmp).unwrap();
        let out = d.join("r.csv");
        let sys = two_mass(
            d,
            "long.json",
            r#"{"algorithm": "jacobi", "step": 1e-5, "stop": 400, "threads": 1}"#,
            r#""unused.csv""#,
        );
        let child = Command::new(env!("CARGO_BIN_EXE_cosim"))
            .args(["run", "-q", s(&sys), "-o", s(&out)])
            .env("TMPDIR", &tmp)
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        // Rows on disk (the CSV is flushed once a second) prove that the run is stepping.
        wait_for("rows in the temporary CSV", || {
            listing(d).iter().any(|n| {
                n.ends_with(".part")
                    && std::fs::read_to_string(d.join(n)).is_ok_and(|t| t.lines().count() > 100)
            })
        });
        assert!(!listing(&tmp).is_empty(), "the FMU is unpacked in TMPDIR");
        // SAFETY: kill(2) on the pid of a child this test owns.
        assert_eq!(unsafe { libc::kill(child.id() as i32, sig) }, 0);
        let o = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(code), "{err}");
        assert!(
            err.contains(&format!("interrupted by signal {sig} at t = ")),
            "{err}"
        );
        let text = std::fs::read_to_string(&out).unwrap();
        assert!(text.ends_with('\n'), "the last row is complete");
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[0], "time,A.x,B.x");
        let mut last = -1.0;
        for line in &lines[1..] {
            let v: Vec<f64> = line.split(',').map(|x| x.parse().unwrap()).collect();
            assert_eq!(v.len(), 3, "{line}");
            assert!(v[0] > last, "{line}");
            last = v[0];
        }
        let side: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(d.join("r.csv.json")).unwrap()).unwrap();
        let error = side["error"].as_str().unwrap();
        // The sidecar's time is the last row's.
        assert!(
            error.contains(&format!(
                "interrupted by signal {sig} at t = {} s",
                cosim::fmu::time_label(last)
            )),
            "{error} (last row at {last})"
        );
        assert_eq!(side["rows"], lines.len() as u64 - 1);
        assert_eq!(
            listing(d),
            ["long.json", "osc.fmu", "r.csv", "r.csv.json", "tmp"]
        );
        assert!(listing(&tmp).is_empty(), "{:?}", listing(&tmp));
    }
}
