//! FMU import on hand-made archives: a minimal C FMU compiled in the test (tests/c/gain.c, a
//! partial FMI API with printf-style logging) and broken or hostile `.fmu` files.

use std::ffi::OsStr;
use std::io::Write;
use std::path::{Path, PathBuf};

use cosim::fmu::{Fmu, OpenOptions};
use cosim::master::Slave;
use zip::write::SimpleFileOptions;

const GAIN_XML: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="gain" guid="{gain-1}" generationTool="hand">
  <CoSimulation modelIdentifier="gain" canGetAndSetFMUstate="false"/>
  <ModelVariables>
    <ScalarVariable name="k" valueReference="0" causality="parameter" variability="fixed"><Real start="2"/></ScalarVariable>
    <ScalarVariable name="u" valueReference="1" causality="input"><Real start="0" unit="N"/></ScalarVariable>
    <ScalarVariable name="y" valueReference="2" causality="output"><Real unit="N"/></ScalarVariable>
    <ScalarVariable name="z" valueReference="3" causality="output"><Real/></ScalarVariable>
  </ModelVariables>
  <ModelStructure><Outputs><Unknown index="3" dependencies="2"/><Unknown index="4" dependencies=""/></Outputs></ModelStructure>
</fmiModelDescription>"#;

fn gain_so(dir: &Path) -> PathBuf {
    gain_so_with(dir, &[])
}

/// tests/c/gain.c compiled with extra `cc` flags (e.g. -DGAIN_NO_DOSTEP).
fn gain_so_with(dir: &Path, flags: &[&str]) -> PathBuf {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/c/gain.c");
    let out = dir.join(format!(
        "gain{}.so",
        flags.join("").replace(['-', '='], "_")
    ));
    let status = std::process::Command::new("cc")
        .args(["-shared", "-fPIC", "-O1"])
        .args(flags)
        .arg("-o")
        .arg(&out)
        .arg(&src)
        .status()
        .expect("a C compiler (cc) is needed for this test");
    assert!(status.success());
    out
}

fn write_fmu(path: &Path, entries: &[(&str, Vec<u8>)]) {
    write_fmu_with(path, entries, SimpleFileOptions::default());
}

fn write_fmu_with(path: &Path, entries: &[(&str, Vec<u8>)], options: SimpleFileOptions) {
    let mut w = zip::ZipWriter::new(std::fs::File::create(path).unwrap());
    for (name, data) in entries {
        w.start_file(*name, options).unwrap();
        w.write_all(data).unwrap();
    }
    w.finish().unwrap();
}

fn gain_fmu(dir: &Path, xml: &str, with_binary: bool) -> PathBuf {
    let so = std::fs::read(gain_so(dir)).unwrap();
    let path = dir.join("gain.fmu");
    let mut entries = vec![("modelDescription.xml", xml.as_bytes().to_vec())];
    if with_binary {
        entries.push(("binaries/linux64/gain.so", so));
    }
    write_fmu(&path, &entries);
    path
}

#[test]
fn a_partial_c_fmu_runs_and_its_printf_log_is_formatted() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = Fmu::open(
        &gain_fmu(dir.path(), GAIN_XML, true),
        &OpenOptions::default(),
    )
    .unwrap();
    assert!(fmu.missing_functions().contains(&"fmi2GetFMUstate"));
    let mut g = fmu.instantiate("g1").unwrap();
    let log = g.log(10);
    assert_eq!(log[0].message, "instantiated g1 with k = 2.000 (100%)");
    assert_eq!(log[0].category, "logAll");
    // Missing functions are an error only when called.
    let e = format!("{:#}", g.save_state().unwrap_err());
    assert!(e.contains("does not export fmi2GetFMUstate"), "{e}");
    g.setup(0.0, Some(1.0)).unwrap();
    g.exit_initialization().unwrap();
    Slave::set_real(&mut g, &[1], &[3.0]).unwrap();
    let mut y = [0.0; 2];
    for n in 0..10 {
        Slave::do_step(&mut g, n as f64 * 0.1, 0.1).unwrap();
    }
    Slave::get_real(&mut g, &[2, 3], &mut y).unwrap();
    assert_eq!(y[0], 6.0);
    assert!((y[1] - 3.0).abs() < 1e-12, "∫3 dt over 1 s = {}", y[1]);
    // An error status carries the FMU's formatted message.
    let e = format!("{:#}", Slave::set_real(&mut g, &[7], &[1.0]).unwrap_err());
    assert!(
        e.contains("g1: fmi2SetReal returned fmi2Error at t = 1 s")
            && e.contains("value reference 7 is not settable"),
        "{e}"
    );
}

#[test]
fn iterative_coupling_refuses_an_fmu_without_state_handling() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = gain_fmu(dir.path(), GAIN_XML, true);
    let sys = dir.path().join("s.json");
    std::fs::write(
        &sys,
        format!(
            r#"{{"fmus": {{"g": {{"path": "{}"}}, "h": {{"path": "gain.fmu"}}}},
                "connections": [{{"from": "g.y", "to": "h.u"}}],
                "master": {{"algorithm": "iterative", "step": 0.1, "stop": 1}}}}"#,
            fmu.display()
        ),
    )
    .unwrap();
    let e = format!(
        "{:#}",
        cosim::system::System::load(&sys, &Default::default()).unwrap_err()
    );
    assert!(
        e.contains("fmus.g: this FMU cannot get and set its state"),
        "{e}"
    );
    // The same system with Gauss–Seidel runs: h.z = ∫ g.y dt = ∫ k·u dt with u = 0 → 0, and the
    // same .fmu is instantiated twice.
    let text = std::fs::read_to_string(&sys)
        .unwrap()
        .replace("iterative", "gauss-seidel");
    std::fs::write(&sys, text).unwrap();
    let s = cosim::system::System::load(&sys, &Default::default()).unwrap();
    assert_eq!(s.instances, vec!["g", "h"]);
    let report = cosim::run::run(&s, false).unwrap();
    assert_eq!(report.rows, 11);
}

#[test]
fn broken_fmus_are_rejected_with_a_clear_message() {
    let dir = tempfile::tempdir().unwrap();
    let open = |p: &Path| format!("{:#}", Fmu::open(p, &OpenOptions::default()).unwrap_err());
    let not_zip = dir.path().join("junk.fmu");
    std::fs::write(&not_zip, b"PK? no, not a zip").unwrap();
    assert!(open(&not_zip).contains("is not a zip archive"));

    let no_bin = gain_fmu(dir.path(), GAIN_XML, false);
    assert!(
        open(&no_bin).contains("binaries/linux64/gain.so is missing"),
        "{}",
        open(&no_bin)
    );

    let v1 = gain_fmu(
        dir.path(),
        &GAIN_XML.replace("fmiVersion=\"2.0\"", "fmiVersion=\"1.0\""),
        true,
    );
    assert!(open(&v1).contains("only FMI 2.0 is supported"));

    let garbage = dir.path().join("garbage.fmu");
    write_fmu(
        &garbage,
        &[(
            "modelDescription.xml",
            b"<fmiModelDescription fmiVersion=\"2.0\"><<<".to_vec(),
        )],
    );
    assert!(
        open(&garbage).contains("invalid modelDescription.xml"),
        "{}",
        open(&garbage)
    );

    let entities = dir.path().join("lol.fmu");
    let xml = format!(
        "<?xml version=\"1.0\"?><!DOCTYPE x [<!ENTITY a \"{}\">]>{}",
        "a".repeat(1000),
        &GAIN_XML[GAIN_XML.find("<fmiModelDescription").unwrap()..]
    );
    write_fmu(&entities, &[("modelDescription.xml", xml.into_bytes())]);
    assert!(
        open(&entities).contains("document type declaration"),
        "{}",
        open(&entities)
    );

    let no_md = dir.path().join("nomd.fmu");
    write_fmu(&no_md, &[("other.txt", b"x".to_vec())]);
    assert!(
        open(&no_md).contains("no modelDescription.xml"),
        "{}",
        open(&no_md)
    );

    let evil = dir.path().join("evil.fmu");
    write_fmu(&evil, &[("../../evil.txt", b"x".to_vec())]);
    assert!(open(&evil).contains("'..'"), "{}", open(&evil));
}

/// GAIN_XML with the two fault parameters of gain.c.
fn faulty_xml() -> String {
    GAIN_XML.replace(
        "  </ModelVariables>",
        r#"    <ScalarVariable name="fail_get_at" valueReference="4" causality="parameter" variability="fixed"><Real start="1e300"/></ScalarVariable>
    <ScalarVariable name="bad_status_at" valueReference="5" causality="parameter" variability="fixed"><Real start="1e300"/></ScalarVariable>
  </ModelVariables>"#,
    )
}

fn cosim(args: &[&std::ffi::OsStr]) -> (bool, String, String) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_cosim"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn one_gain_system(dir: &Path, fmu: &Path, parameters: &str, step: f64) -> PathBuf {
    let sys = dir.join("one.json");
    std::fs::write(
        &sys,
        format!(
            r#"{{"fmus": {{"g": {{"path": "{}", "parameters": {{{parameters}}}}}}},
                "master": {{"algorithm": "jacobi", "step": {step}, "stop": 1}},
                "output": {{"path": "one.csv", "variables": ["g.z"]}}}}"#,
            fmu.display()
        ),
    )
    .unwrap();
    sys
}

#[test]
fn inspect_loads_the_binary_and_fails_on_a_broken_one_or_a_missing_function() {
    let dir = tempfile::tempdir().unwrap();
    let good = gain_fmu(dir.path(), GAIN_XML, true);
    let (ok, out, err) = cosim(&[OsStr::new("inspect"), good.as_os_str()]);
    assert!(ok, "{err}");
    assert!(out.contains("4 variables"), "{out}");
    assert!(
        out.contains("not exported (an error only if a call needs them): ")
            && out.contains("fmi2GetFMUstate"),
        "{out}"
    );

    let broken = dir.path().join("broken.fmu");
    write_fmu(
        &broken,
        &[
            ("modelDescription.xml", GAIN_XML.as_bytes().to_vec()),
            (
                "binaries/linux64/gain.so",
                b"\x7fELF, or not quite".to_vec(),
            ),
        ],
    );
    let (ok, _, err) = cosim(&[OsStr::new("inspect"), broken.as_os_str()]);
    assert!(!ok);
    assert!(
        err.starts_with("error: ")
            && err.contains("binaries/linux64/gain.so is not a loadable binary"),
        "{err}"
    );

    let so = std::fs::read(gain_so_with(dir.path(), &["-DGAIN_NO_DOSTEP"])).unwrap();
    let no_step = dir.path().join("nostep.fmu");
    write_fmu(
        &no_step,
        &[
            ("modelDescription.xml", GAIN_XML.as_bytes().to_vec()),
            ("binaries/linux64/gain.so", so),
        ],
    );
    for json in [false, true] {
        let mut args = vec![OsStr::new("inspect"), no_step.as_os_str()];
        if json {
            args.insert(1, OsStr::new("--json"));
        }
        let (ok, out, err) = cosim(&args);
        assert!(!ok && out.is_empty(), "{out}");
        assert!(
            err.starts_with("error: ") && err.contains("the binary does not export fmi2DoStep"),
            "{err}"
        );
    }
}

/// An FMU whose resource entry is corrupt (a flipped byte: its CRC fails) shows what is
/// unpacked: `inspect` and `check` never decompress it, `check --instantiate` and `run` do.
/// Its name has a colon, which is no absolute path.
#[test]
fn inspect_and_check_read_only_the_description_and_the_binary() {
    let dir = tempfile::tempdir().unwrap();
    let so = std::fs::read(gain_so(dir.path())).unwrap();
    let marker = b"resource data, 12 o'clock".to_vec();
    let fmu = dir.path().join("gain.fmu");
    let entries = [
        ("modelDescription.xml", GAIN_XML.as_bytes().to_vec()),
        ("binaries/linux64/gain.so", so),
        ("resources/data_12:00.csv", marker.clone()),
    ];
    let stored = SimpleFileOptions::default().compression_method(zip::CompressionMethod::Stored);
    write_fmu_with(&fmu, &entries, stored);
    let sys = one_gain_system(dir.path(), &fmu, "", 0.1);
    let (ok, _, err) = cosim(&[
        OsStr::new("check"),
        OsStr::new("--instantiate"),
        sys.as_os_str(),
    ]);
    assert!(ok, "{err}");

    let mut bytes = std::fs::read(&fmu).unwrap();
    let at = bytes
        .windows(marker.len())
        .position(|w| w == marker)
        .unwrap();
    bytes[at] ^= 1;
    std::fs::write(&fmu, bytes).unwrap();
    let (ok, _, err) = cosim(&[OsStr::new("inspect"), fmu.as_os_str()]);
    assert!(ok, "{err}");
    let (ok, out, err) = cosim(&[OsStr::new("check"), sys.as_os_str()]);
    assert!(ok && out.contains("OK: 1 instances"), "{err}");
    let (ok, _, err) = cosim(&[
        OsStr::new("check"),
        OsStr::new("--instantiate"),
        sys.as_os_str(),
    ]);
    assert!(!ok, "the corrupt resource must be found once unpacked");
    assert!(
        err.starts_with("error: ") && err.contains("\"resources/data_12:00.csv\" is corrupt"),
        "{err}"
    );
}

#[test]
fn a_failing_call_is_labelled_with_the_fmus_time_and_an_invalid_status_as_such() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = gain_fmu(dir.path(), &faulty_xml(), true);
    // h = 1 ms: the step from 0.499 s ends at 0.49999999999999994 s in floating point.
    let sys = one_gain_system(dir.path(), &fmu, r#""fail_get_at": 0.5"#, 1e-3);
    let (ok, _, err) = cosim(&[OsStr::new("run"), OsStr::new("-q"), sys.as_os_str()]);
    assert!(!ok);
    assert!(
        err.contains("g: fmi2GetReal returned fmi2Error at t = 0.5 s")
            && err.contains("failing as asked at t = 0.5"),
        "{err}"
    );
    let sys = one_gain_system(dir.path(), &fmu, r#""bad_status_at": 0.3"#, 0.1);
    let (ok, _, err) = cosim(&[OsStr::new("run"), OsStr::new("-q"), sys.as_os_str()]);
    assert!(!ok);
    assert!(
        err.contains("g: fmi2DoStep returned invalid status 42 at t = 0.2 s")
            && !err.contains("fmi2Fatal"),
        "{err}"
    );
    // In the library: the status itself.
    let f = Fmu::open(&fmu, &OpenOptions::default()).unwrap();
    let mut g = f.instantiate("g").unwrap();
    g.set_real(&[5], &[0.1]).unwrap();
    g.setup(0.0, None).unwrap();
    g.exit_initialization().unwrap();
    let e = Slave::do_step(&mut g, 0.0, 0.1).unwrap_err();
    let e = e.downcast_ref::<cosim::fmu::FmuError>().unwrap();
    assert_eq!(e.status, cosim::fmi::Fmi2Status::Invalid(42));
}

/// `cosim inspect > /dev/full` used to panic in `println!`.
#[test]
fn a_write_error_on_stdout_is_an_error_naming_stdout() {
    if !Path::new("/dev/full").exists() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let fmu = gain_fmu(dir.path(), GAIN_XML, true);
    let full = std::fs::OpenOptions::new()
        .write(true)
        .open("/dev/full")
        .unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_cosim"))
        .arg("inspect")
        .arg(&fmu)
        .stdout(full)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.starts_with("error: cannot write to standard output: "),
        "{err}"
    );
}

/// `binaries/linux64/` is unpacked whole before loading: a binary that loads a library shipped
/// next to it (`$ORIGIN` in its run path) opens, and `check` passes without unpacking the rest.
#[test]
fn a_binary_with_a_library_beside_it_loads() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("dep.c"), "double gain_dep(void) { return 5.0; }\n").unwrap();
    let cc = |args: &[&OsStr]| {
        let ok = std::process::Command::new("cc")
            .args(args)
            .status()
            .unwrap();
        assert!(ok.success(), "{args:?}");
    };
    let dep = d.join("libgaindep.so");
    cc(&[
        OsStr::new("-shared"),
        OsStr::new("-fPIC"),
        OsStr::new("-o"),
        dep.as_os_str(),
        d.join("dep.c").as_os_str(),
    ]);
    let so = d.join("gain_dep.so");
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/c/gain.c");
    let lib_dir = format!("-L{}", d.display());
    cc(&[
        OsStr::new("-shared"),
        OsStr::new("-fPIC"),
        OsStr::new("-DGAIN_DEP"),
        OsStr::new("-o"),
        so.as_os_str(),
        src.as_os_str(),
        OsStr::new(&lib_dir),
        OsStr::new("-lgaindep"),
        OsStr::new("-Wl,-rpath,$ORIGIN"),
    ]);
    let fmu = d.join("dep.fmu");
    write_fmu(
        &fmu,
        &[
            ("modelDescription.xml", GAIN_XML.as_bytes().to_vec()),
            ("binaries/linux64/gain.so", std::fs::read(&so).unwrap()),
            (
                "binaries/linux64/libgaindep.so",
                std::fs::read(&dep).unwrap(),
            ),
        ],
    );
    std::fs::remove_file(&dep).unwrap();
    let (ok, _, err) = cosim(&[OsStr::new("inspect"), fmu.as_os_str()]);
    assert!(ok, "{err}");
    let f = Fmu::open(&fmu, &OpenOptions::default()).unwrap();
    let mut g = f.instantiate("g").unwrap();
    g.setup(0.0, None).unwrap();
    let mut k = [0.0];
    Slave::get_real(&mut g, &[0], &mut k).unwrap();
    assert_eq!(k[0], 5.0, "k from the library beside the binary");
}

/// GAIN_XML with the end-of-run parameters of gain.c.
fn ending_xml() -> String {
    GAIN_XML.replace(
        "  </ModelVariables>",
        r#"    <ScalarVariable name="end_at" valueReference="8" causality="parameter" variability="fixed"><Real start="1e300"/></ScalarVariable>
    <ScalarVariable name="discard_at" valueReference="9" causality="parameter" variability="fixed"><Real start="1e300"/></ScalarVariable>
  </ModelVariables>"#,
    )
}

/// The rows of a CSV of (time, one value).
fn csv_rows(path: &Path) -> Vec<(f64, f64)> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| {
            let (t, v) = l.split_once(',').unwrap();
            (t.parse().unwrap(), v.parse().unwrap())
        })
        .collect()
}

/// FMI 2.0 CS §4.2.3: an FMU that ends the simulation (fmi2Discard from fmi2DoStep with
/// fmi2Terminated true) ends the run cleanly, at the step it reached.
#[test]
fn an_fmu_that_ends_the_simulation_ends_the_run_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = gain_fmu(dir.path(), &ending_xml(), true);
    let csv = dir.path().join("one.csv");
    let sidecar = dir.path().join("one.csv.json");
    let run = |parameters: &str| {
        let sys = one_gain_system(dir.path(), &fmu, parameters, 0.1);
        cosim(&[OsStr::new("run"), OsStr::new("-q"), sys.as_os_str()])
    };
    // z = ∫ u dt = 3 t. Ending at the end of the step to 0.5 s: that step is complete, its row
    // is the last, as FMPy records a run up to the terminate time.
    let (ok, _, err) = run(r#""u": 3, "end_at": 0.5"#);
    assert!(ok, "{err}");
    assert!(
        err.contains("note: g ended the simulation at t = 0.5 s (fmi2Terminated)"),
        "{err}"
    );
    let rows = csv_rows(&csv);
    assert_eq!(rows.len(), 6, "{rows:?}");
    for (n, (t, z)) in rows.iter().enumerate() {
        let want = n as f64 * 0.1;
        assert!(
            (t - want).abs() < 1e-12 && (z - 3.0 * want).abs() < 1e-12,
            "{rows:?}"
        );
    }
    let side: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&sidecar).unwrap()).unwrap();
    assert_eq!(side["error"], serde_json::Value::Null);
    assert_eq!(side["rows"], 6);
    assert_eq!(side["statistics"]["steps"], 5);
    assert_eq!(side["statistics"]["ended_by"]["instance"], "g");
    assert_eq!(side["statistics"]["ended_by"]["time"], 0.5);
    // Every other row: the last one is written all the same.
    let sys = one_gain_system(dir.path(), &fmu, r#""u": 3, "end_at": 0.5"#, 0.1);
    let text = std::fs::read_to_string(&sys).unwrap();
    std::fs::write(&sys, text.replace(r#"["g.z"]"#, r#"["g.z"], "every": 2"#)).unwrap();
    let (ok, _, err) = cosim(&[OsStr::new("run"), OsStr::new("-q"), sys.as_os_str()]);
    assert!(ok, "{err}");
    let times: Vec<f64> = csv_rows(&csv).iter().map(|r| r.0).collect();
    assert_eq!(times, [0.0, 0.2, 0.4, 0.5]);
    // Ending within the step from 0.4 s: the state at 0.45 s is off the step grid, so the run
    // ends at 0.4 s, its last complete step.
    let (ok, _, err) = run(r#""u": 3, "end_at": 0.45"#);
    assert!(ok, "{err}");
    assert!(
        err.contains("note: g ended the simulation at t = 0.45 s (fmi2Terminated)")
            && err.contains("the last row is at t = 0.4 s"),
        "{err}"
    );
    let rows = csv_rows(&csv);
    assert_eq!(rows.len(), 5, "{rows:?}");
    assert!((rows[4].0 - 0.4).abs() < 1e-12 && (rows[4].1 - 1.2).abs() < 1e-12);
    // A Discard that does not end the simulation stays an error.
    let (ok, _, err) = run(r#""u": 3, "discard_at": 0.5"#);
    assert!(!ok);
    assert!(
        err.contains("g: fmi2DoStep returned fmi2Discard at t = 0.4 s"),
        "{err}"
    );
    assert_eq!(csv_rows(&csv).len(), 5);
}

/// The end of the simulation crosses the host process's pipe: isolated, a terminating FMU ends
/// the run as in process (same CSV, same `ended_by`). And `master.on_discard = "end"` takes a
/// Discard without fmi2Terminated as the end, at the step's start, in process and isolated.
#[test]
fn the_end_of_the_run_is_the_same_isolated_and_a_discard_may_end_it() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = gain_fmu(dir.path(), &ending_xml(), true);
    let csv = dir.path().join("one.csv");
    let sidecar = dir.path().join("one.csv.json");
    let run = |parameters: &str, master: &str| {
        let sys = one_gain_system(dir.path(), &fmu, parameters, 0.1);
        let text = std::fs::read_to_string(&sys).unwrap();
        std::fs::write(
            &sys,
            text.replace(r#""stop": 1"#, &format!(r#""stop": 1{master}"#)),
        )
        .unwrap();
        let (ok, _, err) = cosim(&[OsStr::new("run"), OsStr::new("-q"), sys.as_os_str()]);
        let side: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&sidecar).unwrap()).unwrap();
        (ok, err, std::fs::read(&csv).unwrap(), side)
    };
    let isolated = r#", "isolation": "process""#;
    let (ok, err, here, side) = run(r#""u": 3, "end_at": 0.5"#, "");
    assert!(ok, "{err}");
    let (ok, err, there, side_there) = run(r#""u": 3, "end_at": 0.5"#, isolated);
    assert!(ok, "{err}");
    assert!(
        err.contains("note: g ended the simulation at t = 0.5 s (fmi2Terminated)"),
        "{err}"
    );
    assert_eq!(here, there, "the isolated run's CSV differs");
    assert_eq!(
        side["statistics"]["ended_by"],
        side_there["statistics"]["ended_by"]
    );
    assert_eq!(side["statistics"]["ended_by"]["signal"], "fmi2Terminated");

    for master in [
        r#", "on_discard": "end""#,
        r#", "on_discard": "end", "isolation": "process""#,
    ] {
        let (ok, err, rows, side) = run(r#""u": 3, "discard_at": 0.5"#, master);
        assert!(ok, "{master}: {err}");
        assert!(
            err.contains(
                "note: g discarded the step from t = 0.4 s (fmi2Discard from fmi2DoStep), which \
                 master.on_discard = \"end\" takes as the end of the run"
            ),
            "{err}"
        );
        assert_eq!(csv_rows(&csv).len(), 5, "rows up to the step's start");
        assert!(
            String::from_utf8(rows)
                .unwrap()
                .lines()
                .last()
                .unwrap()
                .starts_with("0.4,")
        );
        assert_eq!(side["error"], serde_json::Value::Null);
        assert_eq!(side["statistics"]["ended_by"]["signal"], "fmi2Discard");
        assert_eq!(side["statistics"]["ended_by"]["time"], 0.4);
    }
    // The default stays an error, isolated too; an unknown policy is refused.
    for master in ["", isolated] {
        let (ok, err, _, _) = run(r#""u": 3, "discard_at": 0.5"#, master);
        assert!(
            !ok && err.contains("fmi2DoStep returned fmi2Discard at t = 0.4 s"),
            "{err}"
        );
    }
    let (ok, err, _, _) = run(r#""u": 3, "discard_at": 0.5"#, r#", "on_discard": "stop""#);
    assert!(!ok && err.contains("on_discard"), "{err}");
}

/// Without fmi2GetBooleanStatus an FMU cannot say it ended the simulation: its Discard is an
/// error as before.
#[test]
fn a_discard_without_the_status_functions_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let so = std::fs::read(gain_so_with(dir.path(), &["-DGAIN_NO_STATUS"])).unwrap();
    let fmu = dir.path().join("gain.fmu");
    write_fmu(
        &fmu,
        &[
            ("modelDescription.xml", ending_xml().into_bytes()),
            ("binaries/linux64/gain.so", so),
        ],
    );
    let sys = one_gain_system(dir.path(), &fmu, r#""u": 3, "end_at": 0.5"#, 0.1);
    let (ok, _, err) = cosim(&[OsStr::new("run"), OsStr::new("-q"), sys.as_os_str()]);
    assert!(!ok);
    assert!(
        err.contains("g: fmi2DoStep returned fmi2Discard at t = 0.4 s"),
        "{err}"
    );
}
