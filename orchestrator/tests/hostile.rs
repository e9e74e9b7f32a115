//! FMUs that misbehave towards their host: a logger call whose printf format lacks its
//! arguments or writes through them (`%n`), floods of messages, huge messages; and (with
//! `master.isolation = "process"`) FMUs that segfault, abort or hang in fmi2DoStep. The FMU is
//! tests/c/gain.c, compiled here.

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

use cosim::fmu::{Fmu, OpenOptions};
use cosim::master::Slave;

const XML: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="gain" guid="{gain-1}" generationTool="hand">
  <CoSimulation modelIdentifier="gain" canGetAndSetFMUstate="false"/>
  <ModelVariables>
    <ScalarVariable name="k" valueReference="0" causality="parameter" variability="fixed"><Real start="2"/></ScalarVariable>
    <ScalarVariable name="u" valueReference="1" causality="input"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="y" valueReference="2" causality="output"><Real/></ScalarVariable>
    <ScalarVariable name="z" valueReference="3" causality="output"><Real/></ScalarVariable>
    <ScalarVariable name="log_hostile" valueReference="10" causality="parameter" variability="fixed"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="crash_at" valueReference="11" causality="parameter" variability="fixed"><Real start="1e300"/></ScalarVariable>
    <ScalarVariable name="crash_mode" valueReference="12" causality="parameter" variability="fixed"><Real start="0"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure><Outputs><Unknown index="3" dependencies="2"/><Unknown index="4" dependencies=""/></Outputs></ModelStructure>
</fmiModelDescription>"#;

/// tests/c/gain.c packaged as `dir/gain.fmu`.
fn gain_fmu(dir: &Path) -> PathBuf {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/c/gain.c");
    let so = dir.join("gain.so");
    let status = Command::new("cc")
        .args(["-shared", "-fPIC", "-O1", "-o"])
        .arg(&so)
        .arg(&src)
        .status()
        .expect("a C compiler (cc) is needed for this test");
    assert!(status.success());
    let path = dir.join("gain.fmu");
    let mut w = zip::ZipWriter::new(std::fs::File::create(&path).unwrap());
    let o = zip::write::SimpleFileOptions::default();
    w.start_file("modelDescription.xml", o).unwrap();
    w.write_all(XML.as_bytes()).unwrap();
    w.start_file("binaries/linux64/gain.so", o).unwrap();
    w.write_all(&std::fs::read(&so).unwrap()).unwrap();
    w.finish().unwrap();
    path
}

/// A system of one gain instance `g` in `dir/sys.json` with `parameters` and `master` extras,
/// 0.1 s steps to `stop`, recording g.z into `dir/r.csv`.
fn system(dir: &Path, parameters: &str, master: &str, stop: f64) -> PathBuf {
    let sys = dir.join("sys.json");
    std::fs::write(
        &sys,
        format!(
            r#"{{"fmus": {{"g": {{"path": "gain.fmu", "parameters": {{{parameters}}}}}}},
                "connections": [],
                "master": {{"algorithm": "jacobi", "step": 0.1, "stop": {stop}{master}}},
                "output": {{"path": "r.csv", "variables": ["g.z"]}}}}"#
        ),
    )
    .unwrap();
    sys
}

/// Runs `cosim run -q` with TMPDIR `tmp`; (exit code, stderr). A run still going after 60 s
/// is killed and fails the test: the faults here hang forever when a protection is missing.
fn cosim(args: &[&Path], tmp: &Path) -> (Option<i32>, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_cosim"))
        .arg("run")
        .arg("-q")
        .args(args)
        .env("TMPDIR", tmp)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut stderr = child.stderr.take().unwrap();
    let reader = std::thread::spawn(move || {
        let mut s = String::new();
        std::io::Read::read_to_string(&mut stderr, &mut s).unwrap();
        s
    });
    let t = std::time::Instant::now();
    let status = loop {
        if let Some(st) = child.try_wait().unwrap() {
            break st;
        }
        if t.elapsed().as_secs() > 60 {
            child.kill().unwrap();
            child.wait().unwrap();
            panic!("cosim run {args:?} did not end within 60 s");
        }
        std::thread::sleep(std::time::Duration::from_millis(10));
    };
    (status.code(), reader.join().unwrap())
}

fn sidecar(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("r.csv.json")).unwrap()).unwrap()
}

#[test]
fn hostile_log_formats_are_shown_raw_and_long_messages_cut() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = Fmu::open(&gain_fmu(dir.path()), &OpenOptions::default()).unwrap();
    let mut g = fmu.instantiate("g").unwrap();
    g.setup(0.0, None).unwrap();
    Slave::set_real(&mut g, &[10], &[1.0]).unwrap();
    g.exit_initialization().unwrap();
    Slave::do_step(&mut g, 0.0, 0.5).unwrap();
    let log: Vec<String> = g.log(5).into_iter().map(|l| l.message).collect();
    assert_eq!(
        log[0],
        "%s%s%n [format not expanded: it has a conversion such as %n]"
    );
    assert_eq!(
        log[1],
        "count: %n [format not expanded: it has a conversion such as %n]"
    );
    // Whatever the eight missing strings' registers and stack slots held: read without
    // faulting, each at most 4 KiB, the message cut at its bound.
    assert!(log[2].starts_with("missing "), "{}", log[2]);
    assert!(
        log[2].len() <= cosim::fmi::MESSAGE_MAX + 20,
        "{}",
        log[2].len()
    );
    assert_eq!(log[3], format!("big {} [truncated]", "x".repeat(4092)));
    assert_eq!(log[4], "step to t = 0.5 (plain)");
    let counts = Slave::log_counts(&g).unwrap();
    assert_eq!(
        (counts.messages, counts.truncated, counts.unformatted),
        (6, 1, 2)
    );
}

#[test]
fn a_flood_of_messages_is_echoed_up_to_the_limit_and_counted_in_full() {
    // In process and isolated: the host process counts, limits and echoes the same.
    for master in ["", ISOLATED] {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        gain_fmu(d);
        let sys = system(d, r#""log_hostile": 1"#, master, 5.0);
        let (code, err) = cosim(&[&sys], d);
        assert_eq!(code, Some(0), "{err}");
        let fmu_lines: Vec<&str> = err.lines().filter(|l| l.starts_with("[g] ")).collect();
        assert_eq!(
            fmu_lines.len(),
            cosim::fmi::ECHO_LIMIT as usize + 1,
            "{err}"
        );
        assert_eq!(
            fmu_lines[100],
            "[g] further messages suppressed (100 shown; all are counted in the sidecar)"
        );
        assert!(
            fmu_lines[0].starts_with("[g] fmi2Warning logAll: %s%s%n [format not expanded"),
            "{err}"
        );
        let side = sidecar(d);
        // 50 steps of 5 warnings, and the instantiation's fmi2OK message (counted, not echoed).
        let log = &side["statistics"]["units"][0]["log"];
        assert_eq!(
            (&log["messages"], &log["echoed"], &log["suppressed"]),
            (
                &serde_json::json!(251),
                &serde_json::json!(100),
                &serde_json::json!(150)
            ),
            "{log}"
        );
        // The missing strings may or may not add up to more than 4 KiB.
        let truncated = log["truncated"].as_u64().unwrap();
        assert!((50..=100).contains(&truncated), "{log}");
        assert_eq!(log["unformatted"], 100, "{log}");
        assert_eq!(side["rows"], 51);
    }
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

/// Runs the gain FMU isolated with `crash_mode` from the step ending at 0.5 s; checks that the
/// run ends with exit status 1 and `expect` in its error, the five rows before the crash kept,
/// the sidecar written and nothing left in TMPDIR.
fn crash_is_reported(crash_mode: u32, master: &str, expect: &str) {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let tmp = d.join("tmp");
    std::fs::create_dir(&tmp).unwrap();
    gain_fmu(d);
    let sys = system(
        d,
        &format!(r#""crash_at": 0.5, "crash_mode": {crash_mode}, "u": 1"#),
        master,
        1.0,
    );
    let t = std::time::Instant::now();
    let (code, err) = cosim(&[&sys], &tmp);
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains(expect), "{err}");
    assert!(err.contains("5 rows kept in"), "{err}");
    let text = std::fs::read_to_string(d.join("r.csv")).unwrap();
    // z = ∫u dt with u = 1: the rows at 0, 0.1, …, 0.4 s.
    let z: Vec<f64> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(1).unwrap().parse().unwrap())
        .collect();
    assert_eq!(z.len(), 5, "{text}");
    for (n, z) in z.iter().enumerate() {
        assert!((z - n as f64 * 0.1).abs() < 1e-12, "{text}");
    }
    let side = sidecar(d);
    assert!(side["error"].as_str().unwrap().contains(expect), "{side}");
    assert_eq!(side["rows"], 5);
    assert_eq!(
        listing(d),
        [
            "gain.fmu",
            "gain.so",
            "r.csv",
            "r.csv.json",
            "sys.json",
            "tmp"
        ]
    );
    assert!(listing(&tmp).is_empty(), "{:?}", listing(&tmp));
    assert!(t.elapsed().as_secs_f64() < 20.0);
}

const ISOLATED: &str = r#", "isolation": "process""#;

#[test]
fn an_isolated_fmu_that_segfaults_is_an_error_with_the_rows_kept() {
    crash_is_reported(
        1,
        ISOLATED,
        "FMU 'g' crashed (signal 11, SIGSEGV) in fmi2DoStep at t = 0.4 s",
    );
}

#[test]
fn an_isolated_fmu_that_aborts_is_an_error_with_the_rows_kept() {
    crash_is_reported(
        2,
        ISOLATED,
        "FMU 'g' crashed (signal 6, SIGABRT) in fmi2DoStep at t = 0.4 s",
    );
}

#[test]
fn an_isolated_fmu_that_hangs_is_killed_after_the_call_timeout() {
    let t = std::time::Instant::now();
    crash_is_reported(
        3,
        r#", "isolation": "process", "call_timeout": 1.5"#,
        "FMU 'g' did not return from fmi2DoStep within the call timeout of 1.5 s at t = 0.4 s \
         (its host process was killed)",
    );
    assert!(t.elapsed().as_secs_f64() >= 1.5);
}

/// Without isolation the hanging call cannot be abandoned, but the run still ends after the
/// timeout with its rows, its sidecar and nothing left behind ([`cosim::watchdog`]).
#[test]
fn an_in_process_fmu_that_hangs_ends_the_run_after_the_call_timeout() {
    let t = std::time::Instant::now();
    crash_is_reported(
        3,
        r#", "call_timeout": 1.5"#,
        "FMU 'g' did not return from fmi2DoStep within the call timeout of 1.5 s at t = 0.4 s \
         (the FMU runs in the master's process, so the call could not be abandoned",
    );
    assert!(t.elapsed().as_secs_f64() >= 1.5);
}

#[test]
fn a_call_timeout_must_be_a_positive_number_of_seconds() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    gain_fmu(d);
    for (bad, shown) in [("0", "0"), ("-1", "-1"), ("-0.0", "-0")] {
        for isolation in ["", ISOLATED] {
            let sys = system(
                d,
                "",
                &format!(r#"{isolation}, "call_timeout": {bad}"#),
                1.0,
            );
            let (code, err) = cosim(&[&sys], d);
            assert_eq!(code, Some(1), "{err}");
            assert!(
                err.contains(&format!(
                    "master.call_timeout: must be a positive number of seconds, got {shown}"
                )),
                "{err}"
            );
        }
    }
}

/// A run that dies without cleaning up (here an in-process FMU that segfaults) leaves its
/// temporary CSV and sidecar and its unpacked FMU; the next run on the same output removes
/// them and says so.
#[test]
fn what_a_killed_run_leaves_is_removed_by_the_next_run() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let tmp = d.join("tmp");
    std::fs::create_dir(&tmp).unwrap();
    gain_fmu(d);
    let sys = system(d, r#""crash_at": 0.5, "crash_mode": 1, "u": 1"#, "", 1.0);
    let (code, _) = cosim(&[&sys], &tmp);
    assert_eq!(
        code, None,
        "the in-process segfault ends the master by its signal"
    );
    let left = listing(d);
    assert!(
        left.iter()
            .any(|f| f.starts_with(".r.csv.") && f.ends_with(".part")),
        "{left:?}"
    );
    assert!(
        !listing(&tmp).is_empty(),
        "the unpacked FMU is left in TMPDIR"
    );
    let sys = system(d, r#""u": 1"#, "", 1.0);
    let (code, err) = cosim(&[&sys], &tmp);
    assert_eq!(code, Some(0), "{err}");
    assert!(
        err.contains("left by an earlier run on this output that was killed"),
        "{err}"
    );
    assert!(
        err.contains("temporary folder(s) left by cosim processes that were killed"),
        "{err}"
    );
    assert_eq!(
        listing(d),
        [
            "gain.fmu",
            "gain.so",
            "r.csv",
            "r.csv.json",
            "sys.json",
            "tmp"
        ]
    );
    assert!(listing(&tmp).is_empty(), "{:?}", listing(&tmp));
}

/// In a sweep, `master.isolation = "process"` makes a crashing case a failed case: the sweep
/// goes on and records the others.
#[test]
fn an_isolated_sweep_case_that_crashes_is_a_failed_case() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    gain_fmu(d);
    system(d, r#""crash_at": 0.5, "u": 1"#, ISOLATED, 1.0);
    std::fs::write(
        d.join("sweep.json"),
        r#"{"system": "sys.json",
            "axes": [{"name": "mode", "targets": ["g.crash_mode"], "values": [0, 1, 0]}],
            "outputs": [{"variable": "g.z", "statistics": ["end"]}]}"#,
    )
    .unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_cosim"))
        .args(["sweep", "--quiet", "--jobs", "1", "-o"])
        .arg(d.join("out"))
        .arg(d.join("sweep.json"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("3 cases: 3 done, 0 reused, 1 failed"), "{err}");
    let grid = std::fs::read_to_string(d.join("out/grid.csv")).unwrap();
    let rows: Vec<&str> = grid.lines().skip(1).collect();
    assert_eq!(rows.len(), 3, "{grid}");
    assert!(
        rows[1].contains("crashed (signal 11, SIGSEGV) in fmi2DoStep"),
        "{grid}"
    );
    // z = ∫1 dt over 1 s, summed step by step as the FMU does.
    let z = (0..10).fold(0.0_f64, |z, _| z + 0.1);
    for r in [rows[0], rows[2]] {
        let f: Vec<&str> = r.split(',').collect();
        assert_eq!(f[3..], [format!("{z:?}").as_str(), "ok", ""], "{grid}");
    }
}

/// Isolation changes no bit of the results: the two-mass system under every scheme (the
/// iterative one saves and restores the FMU states through the pipe), in process and isolated.
#[test]
fn isolated_results_are_bit_identical_to_in_process_ones() {
    use cosim::testing::{TwoMass, oscillator_fmu};
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::copy(oscillator_fmu(), d.join("osc.fmu")).unwrap();
    for master in [
        r#"{"algorithm": "jacobi", "step": 1e-3, "stop": 1, "inputs": "linear""#,
        r#"{"algorithm": "gauss-seidel", "step": 1e-3, "stop": 1, "order": ["B", "A"]"#,
        r#"{"algorithm": "iterative", "step": 1e-3, "stop": 1, "inputs": "linear",
            "iteration": {"max": 20, "tolerance": 1e-10, "acceleration": "iqn-ils"}"#,
    ] {
        let mut csv = Vec::new();
        for extra in ["}", r#", "isolation": "process"}"#] {
            let text = TwoMass::default().system_json(
                Path::new("osc.fmu"),
                &format!("{master}{extra}"),
                Some(r#"{"path": "r.csv", "variables": ["A.x", "A.v", "B.x", "B.v"]}"#),
            );
            let sys = d.join("sys.json");
            std::fs::write(&sys, text).unwrap();
            let (code, err) = cosim(&[&sys], d);
            assert_eq!(code, Some(0), "{master}{extra}: {err}");
            csv.push(std::fs::read(d.join("r.csv")).unwrap());
        }
        assert!(csv[0].len() > 1000 * 20, "{master}");
        assert!(csv[0] == csv[1], "{master}: isolated results differ");
    }
}

/// SIGTERM stops an isolated run at a step boundary as it stops an in-process one: the hosts
/// are in their own process group (the signal reaches the master only), and are ended, their
/// TMPDIR removed, when the master stops.
#[test]
fn a_signal_stops_an_isolated_run_and_ends_its_hosts() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let tmp = d.join("tmp");
    std::fs::create_dir(&tmp).unwrap();
    gain_fmu(d);
    let sys = d.join("long.json");
    std::fs::write(
        &sys,
        r#"{"fmus": {"g": {"path": "gain.fmu", "parameters": {"u": 1}}},
            "master": {"algorithm": "jacobi", "step": 1e-4, "stop": 1e4, "isolation": "process"},
            "output": {"path": "r.csv", "variables": ["g.z"]}}"#,
    )
    .unwrap();
    let child = Command::new(env!("CARGO_BIN_EXE_cosim"))
        .args(["run", "-q"])
        .arg(&sys)
        .env("TMPDIR", &tmp)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let t = std::time::Instant::now();
    // The host's folder (with its unpacked FMU) and rows on disk: the run is stepping.
    while !(listing(&tmp).iter().any(|n| n.starts_with("cosim-host-"))
        && listing(d).iter().any(|n| {
            n.ends_with(".part")
                && std::fs::read_to_string(d.join(n)).is_ok_and(|t| t.lines().count() > 100)
        }))
    {
        assert!(t.elapsed().as_secs() < 60, "the run did not start");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    // SAFETY: kill(2) on the pid of a child this test owns.
    assert_eq!(unsafe { libc::kill(child.id() as i32, libc::SIGTERM) }, 0);
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(143), "{err}");
    assert!(err.contains("interrupted by signal 15 at t = "), "{err}");
    let text = std::fs::read_to_string(d.join("r.csv")).unwrap();
    assert!(text.ends_with('\n'));
    // z = t with u = 1 on every row: the host stepped to the end, no row lost or torn.
    for line in text.lines().skip(1) {
        let v: Vec<f64> = line.split(',').map(|x| x.parse().unwrap()).collect();
        assert!((v[0] - v[1]).abs() < 1e-9 * v[0].max(1.0), "{line}");
    }
    assert!(sidecar(d)["error"].as_str().unwrap().contains("signal 15"));
    assert!(listing(&tmp).is_empty(), "{:?}", listing(&tmp));
}
