//! SSP 1.0 in and out over the packaged oscillator FMU (`cargo xtask package`, or env
//! FMU_DIR): `cosim export-ssp` then `cosim run` of the archive gives the same CSV, byte for
//! byte, as running the JSON; a hand-written SSD of the two-mass system runs like its JSON;
//! broken SSPs are refused with messages that say what is wrong; and every SSD we write is
//! checked against the structure of the SSP 1.0 schema (no XSD files are available offline,
//! so the rules are spelled out in `check_ssd`).

use std::collections::{HashMap, HashSet};
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

use cosim::testing::oscillator_fmu;

const NS_SSD: &str = "http://ssp-standard.org/SSP1/SystemStructureDescription";
const NS_SSC: &str = "http://ssp-standard.org/SSP1/SystemStructureCommon";
const NS_SSV: &str = "http://ssp-standard.org/SSP1/SystemStructureParameterValues";

fn cosim(args: &[&std::ffi::OsStr]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_cosim"))
        .args(args)
        .output()
        .unwrap()
}

fn ok(out: &std::process::Output) {
    assert!(
        out.status.success(),
        "status {:?}: {}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
}

fn run(system: &Path, csv: &Path, extra: &[&str]) {
    let mut args: Vec<&std::ffi::OsStr> = vec!["run".as_ref(), "-q".as_ref(), system.as_ref()];
    args.extend([std::ffi::OsStr::new("-o"), csv.as_os_str()]);
    args.extend(extra.iter().map(std::ffi::OsStr::new));
    ok(&cosim(&args));
}

/// examples/two_mass/<name>.json with its FMU paths made absolute (so that it runs from a
/// temporary folder), `edit` applied, written into `dir`.
fn example(name: &str, dir: &Path, edit: impl Fn(&mut serde_json::Value)) -> PathBuf {
    let src =
        Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../examples/two_mass/{name}.json"));
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(src).unwrap()).unwrap();
    for (_, f) in v["fmus"].as_object_mut().unwrap() {
        f["path"] = oscillator_fmu().display().to_string().into();
    }
    edit(&mut v);
    let file = dir.join(format!("{name}.json"));
    std::fs::write(&file, serde_json::to_string_pretty(&v).unwrap()).unwrap();
    file
}

fn read_ssd(ssp: &Path) -> String {
    let mut z = zip::ZipArchive::new(std::fs::File::open(ssp).unwrap()).unwrap();
    let mut f = z.by_name("SystemStructure.ssd").unwrap();
    let mut s = String::new();
    std::io::Read::read_to_string(&mut f, &mut s).unwrap();
    s
}

#[test]
fn export_then_run_gives_the_json_csv_byte_for_byte() {
    let dir = tempfile::tempdir().unwrap();
    for name in ["jacobi", "gauss_seidel", "iterative"] {
        let json = example(name, dir.path(), |_| {});
        let ssp = dir.path().join(format!("{name}.ssp"));
        ok(&cosim(&[
            "export-ssp".as_ref(),
            json.as_ref(),
            "-o".as_ref(),
            ssp.as_ref(),
        ]));
        let (a, b) = (
            dir.path().join(format!("{name}.json.csv")),
            dir.path().join(format!("{name}.ssp.csv")),
        );
        run(&json, &a, &[]);
        run(&ssp, &b, &[]);
        let (a, b) = (std::fs::read(a).unwrap(), std::fs::read(b).unwrap());
        // 2000 steps plus the header and t = 0.
        assert_eq!(a.iter().filter(|&&c| c == b'\n').count(), 2002, "{name}");
        assert!(
            a == b,
            "{name}: the CSV of the .ssp differs from the JSON's"
        );
        let ssd = read_ssd(&ssp);
        check_ssd(&ssd).unwrap_or_else(|e| panic!("{name}: {e}\n{ssd}"));
        // One FMU file for both instances.
        let z = zip::ZipArchive::new(std::fs::File::open(&ssp).unwrap()).unwrap();
        let names: Vec<String> = z.file_names().map(|n| n.unwrap().into_owned()).collect();
        assert_eq!(names, ["SystemStructure.ssd", "resources/oscillator.fmu"]);
    }
}

#[test]
fn export_expands_system_parameters_and_keeps_the_results() {
    let dir = tempfile::tempdir().unwrap();
    // k_c of A as a system parameter, and the same value set per instance: same CSV.
    let json = example("jacobi", dir.path(), |v| {
        v["fmus"]["A"]["parameters"]
            .as_object_mut()
            .unwrap()
            .remove("k_c");
        v["parameters"] = serde_json::json!({"coupling": {"value": 20.0, "targets": ["A.k_c"]}});
    });
    let ssp = dir.path().join("p.ssp");
    ok(&cosim(&[
        "export-ssp".as_ref(),
        json.as_ref(),
        "-o".as_ref(),
        ssp.as_ref(),
    ]));
    let ssd = read_ssd(&ssp);
    check_ssd(&ssd).unwrap_or_else(|e| panic!("{e}\n{ssd}"));
    assert!(
        ssd.contains(r#"<ssv:Parameter name="k_c"><ssv:Real value="20.0"/></ssv:Parameter>"#),
        "{ssd}"
    );
    let plain = example("jacobi", &dir.path().join("."), |_| {});
    let (a, b) = (dir.path().join("a.csv"), dir.path().join("b.csv"));
    run(&plain, &a, &["--stop", "0.5"]);
    run(&ssp, &b, &["--stop", "0.5"]);
    assert!(std::fs::read(a).unwrap() == std::fs::read(b).unwrap());
}

/// The two-mass system written by hand after the SSP 1.0 schema: A's parameters from an
/// `.ssv` file, B's inline, A.F_c reaching B.F through a connector of the system itself, no
/// cosim annotation (so Jacobi with constant inputs and the command line's step).
const HAND_SSD: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription
    xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"
    xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"
    version="1.0" name="two_mass">
  <ssd:System name="two_mass">
    <ssd:Connectors>
      <ssd:Connector name="force" kind="output"><ssc:Real/></ssd:Connector>
    </ssd:Connectors>
    <ssd:Elements>
      <ssd:Component name="A" type="application/x-fmu-sharedlibrary" SOURCE_A>
        <ssd:Connectors>
          <ssd:Connector name="x_other" kind="input"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="v_other" kind="input"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="F_c" kind="output"><ssc:Real/></ssd:Connector>
        </ssd:Connectors>
        <ssd:ParameterBindings>
          <ssd:ParameterBinding source="resources/A.ssv"/>
        </ssd:ParameterBindings>
      </ssd:Component>
      <ssd:Component name="B" type="application/x-fmu-sharedlibrary" source="resources/oscillator.fmu">
        <ssd:Connectors>
          <ssd:Connector name="F" kind="input"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="x" kind="output"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="v" kind="output"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="m" kind="parameter"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="k" kind="parameter"><ssc:Real/></ssd:Connector>
        </ssd:Connectors>
        <ssd:ParameterBindings>
          <ssd:ParameterBinding>
            <ssd:ParameterValues>
              <ssv:ParameterSet version="1.0" name="B">
                <ssv:Parameters>
                  <ssv:Parameter name="m"><ssv:Real value="2"/></ssv:Parameter>
                  <ssv:Parameter name="k"><ssv:Real value="4.0E1"/></ssv:Parameter>
                  <ssv:Parameter name="c"><ssv:Real value="0.2"/></ssv:Parameter>
                  <ssv:Parameter name="x0"><ssv:Real value="0"/></ssv:Parameter>
                  <ssv:Parameter name="v0"><ssv:Real value="0"/></ssv:Parameter>
                  <ssv:Parameter name="k_c"><ssv:Real value="0"/></ssv:Parameter>
                  <ssv:Parameter name="PARAM_B"><ssv:Real value="0"/></ssv:Parameter>
                </ssv:Parameters>
              </ssv:ParameterSet>
            </ssd:ParameterValues>
          </ssd:ParameterBinding>
        </ssd:ParameterBindings>
      </ssd:Component>
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startElement="A" startConnector="F_c" endConnector="force"/>
      <ssd:Connection startConnector="force" endElement="B" endConnector="F"/>
      <ssd:Connection startElement="B" startConnector="x" endElement="A" endConnector="X_OTHER"/>
      <ssd:Connection startElement="B" startConnector="v" endElement="A" endConnector="v_other"/>
    </ssd:Connections>
  </ssd:System>
  <ssd:DefaultExperiment startTime="0" stopTime="2"/>
</ssd:SystemStructureDescription>
"#;

const HAND_SSV: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"
    version="1.0" name="A">
  <ssv:Parameters>
    <ssv:Parameter name="m"><ssv:Real value="1"/></ssv:Parameter>
    <ssv:Parameter name="k"><ssv:Real value="10"/></ssv:Parameter>
    <ssv:Parameter name="c"><ssv:Real value="0.1"/></ssv:Parameter>
    <ssv:Parameter name="x0"><ssv:Real value="1"/></ssv:Parameter>
    <ssv:Parameter name="v0"><ssv:Real value="0"/></ssv:Parameter>
    <ssv:Parameter name="k_c"><ssv:Real value="20"/></ssv:Parameter>
    <ssv:Parameter name="c_c"><ssv:Real value="0.2"/></ssv:Parameter>
  </ssv:Parameters>
</ssv:ParameterSet>
"#;

/// The hand-written SSD with the placeholders filled (`edit` may break it), unpacked in
/// `dir` next to resources/oscillator.fmu and resources/A.ssv.
fn hand_ssd(dir: &Path, edit: impl Fn(String) -> String) -> PathBuf {
    let res = dir.join("resources");
    std::fs::create_dir_all(&res).unwrap();
    std::fs::copy(oscillator_fmu(), res.join("oscillator.fmu")).unwrap();
    std::fs::write(res.join("A.ssv"), HAND_SSV).unwrap();
    let text = HAND_SSD
        .replace("SOURCE_A", r#"source="resources/oscillator.fmu""#)
        .replace("X_OTHER", "x_other")
        .replace("PARAM_B", "c_c");
    let file = dir.join("two_mass.ssd");
    std::fs::write(&file, edit(text)).unwrap();
    file
}

#[test]
fn a_hand_written_ssd_runs_like_its_json() {
    let dir = tempfile::tempdir().unwrap();
    let ssd = hand_ssd(dir.path(), |s| s);
    check_ssd(&std::fs::read_to_string(&ssd).unwrap()).unwrap();
    // Its JSON twin: Jacobi with constant inputs, every output recorded.
    let json = example("jacobi", dir.path(), |v| {
        v["master"]["inputs"] = "constant".into();
        v.as_object_mut().unwrap().remove("output");
    });
    let (a, b) = (dir.path().join("a.csv"), dir.path().join("b.csv"));
    run(&json, &a, &[]);
    run(&ssd, &b, &["--step", "0.001"]);
    let (a, b) = (
        std::fs::read_to_string(a).unwrap(),
        std::fs::read_to_string(b).unwrap(),
    );
    assert_eq!(a.lines().count(), 2002);
    assert!(a.lines().next().unwrap().contains("B.F_c"), "{}", &a[..200]);
    assert!(a == b, "the hand-written SSD's CSV differs from the JSON's");

    // The same system packed as an .ssp archive: same CSV again.
    let ssp = dir.path().join("hand.ssp");
    {
        let mut z = zip::ZipWriter::new(std::fs::File::create(&ssp).unwrap());
        let o = zip::write::SimpleFileOptions::default();
        for (name, path) in [
            ("SystemStructure.ssd", ssd.clone()),
            (
                "resources/oscillator.fmu",
                dir.path().join("resources/oscillator.fmu"),
            ),
            ("resources/A.ssv", dir.path().join("resources/A.ssv")),
        ] {
            z.start_file(name, o).unwrap();
            z.write_all(&std::fs::read(path).unwrap()).unwrap();
        }
        z.finish().unwrap();
    }
    let c = dir.path().join("c.csv");
    run(&ssp, &c, &["--step", "0.001"]);
    assert!(std::fs::read_to_string(c).unwrap() == a);
}

/// `cosim check` of a broken variant of the hand-written SSD: its error line.
fn refused(edit: impl Fn(String) -> String, extra: &[&str]) -> String {
    let dir = tempfile::tempdir().unwrap();
    let ssd = hand_ssd(dir.path(), edit);
    let mut args: Vec<&std::ffi::OsStr> = vec!["check".as_ref(), ssd.as_ref()];
    args.extend(extra.iter().map(std::ffi::OsStr::new));
    let out = cosim(&args);
    assert_eq!(out.status.code(), Some(1), "accepted: {out:?}");
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[test]
fn broken_ssps_are_refused_with_what_is_wrong() {
    let step = ["--step", "0.001"];
    // The unbroken one passes, so each refusal below is the edit's doing.
    let dir = tempfile::tempdir().unwrap();
    let ssd = hand_ssd(dir.path(), |s| s);
    ok(&cosim(&[
        "check".as_ref(),
        ssd.as_ref(),
        "--step".as_ref(),
        "0.001".as_ref(),
    ]));

    // A relative path from the SSD's own folder works too (FMU paths resolved once).
    let out = Command::new(env!("CARGO_BIN_EXE_cosim"))
        .args(["check", "two_mass.ssd", "--step", "0.001"])
        .current_dir(dir.path())
        .output()
        .unwrap();
    ok(&out);
    assert!(
        String::from_utf8_lossy(&out.stdout).contains("OK: 2 instances, 3 connections"),
        "{out:?}"
    );

    let e = refused(
        |s| s.replacen(r#" source="resources/oscillator.fmu">"#, ">", 1),
        &step,
    );
    assert!(e.contains(r#"component "A": no source attribute"#), "{e}");

    let e = refused(
        |s| s.replace(r#"endConnector="x_other""#, r#"endConnector="y_other""#),
        &step,
    );
    assert!(
        e.contains(r#"component "A" has no connector "y_other""#),
        "{e}"
    );

    let e = refused(
        |s| {
            s.replace(
                r#"name="c_c"><ssv:Real value="0"/>"#,
                r#"name="cc"><ssv:Real value="0"/>"#,
            )
        },
        &step,
    );
    assert!(e.contains("fmus.B.parameters.cc"), "{e}");
    assert!(e.contains("the translated system is refused"), "{e}");

    let e = refused(
        |s| {
            s.replace(
                r#"startElement="A" startConnector="F_c" endConnector="force""#,
                r#"startElement="A" startConnector="F_c" endElement="B" endConnector="v""#,
            )
        },
        &step,
    );
    assert!(
        e.contains(r#"system connector "force" feeds B.F but nothing inside the system feeds it"#),
        "{e}"
    );

    let e = refused(
        |s| s.replace(r#"endConnector="force""#, r#"endConnector="torque""#),
        &step,
    );
    assert!(e.contains(r#"the system has no connector "torque""#), "{e}");

    let e = refused(
        |s| {
            s.replace(
                r#"version="1.0" name="two_mass""#,
                r#"version="2.0" name="two_mass""#,
            )
        },
        &step,
    );
    assert!(
        e.contains(r#"SSD version "2.0": only SSP 1.0 is supported"#),
        "{e}"
    );

    let e = refused(
        |s| s.replace("resources/A.ssv", "resources/missing.ssv"),
        &step,
    );
    assert!(e.contains(r#"cannot read "resources/missing.ssv""#), "{e}");

    let e = refused(|s| s, &[]);
    assert!(e.contains("no step size: SSP has none; give --step"), "{e}");

    // In an archive every file named must stay inside it.
    let ssp = dir.path().join("slip.ssp");
    {
        let mut z = zip::ZipWriter::new(std::fs::File::create(&ssp).unwrap());
        let o = zip::write::SimpleFileOptions::default();
        let text = std::fs::read_to_string(&ssd)
            .unwrap()
            .replace("resources/A.ssv", "../A.ssv");
        z.start_file("SystemStructure.ssd", o).unwrap();
        z.write_all(text.as_bytes()).unwrap();
        z.start_file("resources/oscillator.fmu", o).unwrap();
        z.write_all(&std::fs::read(oscillator_fmu()).unwrap())
            .unwrap();
        z.finish().unwrap();
    }
    let out = cosim(&[
        "check".as_ref(),
        ssp.as_ref(),
        "--step".as_ref(),
        "0.001".as_ref(),
    ]);
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(e.contains(r#"source "../A.ssv" leaves the archive"#), "{e}");

    let empty = dir.path().join("empty.ssp");
    {
        let mut z = zip::ZipWriter::new(std::fs::File::create(&empty).unwrap());
        z.start_file("readme.txt", zip::write::SimpleFileOptions::default())
            .unwrap();
        z.finish().unwrap();
    }
    let out = cosim(&[
        "check".as_ref(),
        empty.as_ref(),
        "--step".as_ref(),
        "0.001".as_ref(),
    ]);
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(
        e.contains("no SystemStructure.ssd at the root of the archive"),
        "{e}"
    );
}

#[test]
fn the_structure_check_finds_what_it_checks() {
    // The checker below must be able to fail: a few schema violations it has to see.
    let dir = tempfile::tempdir().unwrap();
    let good = std::fs::read_to_string(hand_ssd(dir.path(), |s| s)).unwrap();
    check_ssd(&good).unwrap();
    for (what, bad) in [
        (
            "version",
            good.replace(r#"version="1.0" name="two_mass">"#, r#"name="two_mass">"#),
        ),
        (
            "order",
            good.replace(
                "<ssd:DefaultExperiment startTime=\"0\" stopTime=\"2\"/>\n",
                "",
            )
            .replace(
                "<ssd:System name",
                "<ssd:DefaultExperiment/><ssd:System name",
            ),
        ),
        (
            "annotations namespace",
            good.replace(
                r#"<ssd:DefaultExperiment startTime="0" stopTime="2"/>"#,
                r#"<ssd:DefaultExperiment startTime="0" stopTime="2"><ssc:Annotations><ssc:Annotation type="t"/></ssc:Annotations></ssd:DefaultExperiment>"#,
            ),
        ),
        (
            "kind",
            good.replace(r#"kind="parameter""#, r#"kind="param""#),
        ),
        (
            "namespace",
            good.replace("SSP1/SystemStructureCommon", "SSP2/SystemStructureCommon"),
        ),
        (
            "elements",
            good.replace("<ssd:Connections>", "<ssd:Connections2>")
                .replace("</ssd:Connections>", "</ssd:Connections2>"),
        ),
        (
            "connector",
            good.replace(
                r#"startConnector="v" endElement"#,
                r#"startConnector="w" endElement"#,
            ),
        ),
    ] {
        assert!(check_ssd(&bad).is_err(), "{what} not found");
    }
}

// ---- the SSP 1.0 structure, after the standard's XSDs (SystemStructureDescription.xsd,
// SystemStructureCommon.xsd, SystemStructureParameterValues.xsd) ----

#[derive(Debug)]
struct El {
    ns: String,
    name: String,
    attrs: HashMap<String, String>,
    children: Vec<El>,
}

impl El {
    fn q(&self) -> String {
        let p = match self.ns.as_str() {
            NS_SSD => "ssd",
            NS_SSC => "ssc",
            NS_SSV => "ssv",
            _ => "?",
        };
        format!("{p}:{}", self.name)
    }
    fn kids(&self, q: &str) -> impl Iterator<Item = &El> {
        self.children.iter().filter(move |c| c.q() == q)
    }
}

fn parse(text: &str) -> Result<El, String> {
    use quick_xml::events::Event;
    let mut r = quick_xml::Reader::from_str(text);
    let mut stack: Vec<(El, HashMap<String, String>)> = Vec::new();
    let mut root = None;
    loop {
        let ev = r.read_event().map_err(|e| e.to_string())?;
        let (e, empty) = match ev {
            Event::Eof => break,
            Event::Start(e) => (e, false),
            Event::Empty(e) => (e, true),
            Event::End(_) => {
                let (el, _) = stack.pop().unwrap();
                match stack.last_mut() {
                    Some(p) => p.0.children.push(el),
                    None => root = Some(el),
                }
                continue;
            }
            _ => continue,
        };
        let mut scope = stack.last().map(|s| s.1.clone()).unwrap_or_default();
        let mut attrs = HashMap::new();
        for a in e.attributes() {
            let a = a.map_err(|e| e.to_string())?;
            let k = a.key.as_ref().to_string();
            let v = a
                .normalized_value(quick_xml::XmlVersion::Implicit1_0)
                .map_err(|e| e.to_string())?
                .into_owned();
            match k.strip_prefix("xmlns:") {
                Some(p) => {
                    scope.insert(p.to_string(), v);
                }
                None => {
                    attrs.insert(k, v);
                }
            }
        }
        let qn = e.name().as_ref().to_string();
        let (p, local) = qn.split_once(':').ok_or(format!("unprefixed <{qn}>"))?;
        let ns = scope
            .get(p)
            .cloned()
            .ok_or(format!("undeclared prefix of <{qn}>"))?;
        let el = El {
            ns,
            name: local.to_string(),
            attrs,
            children: Vec::new(),
        };
        if empty {
            match stack.last_mut() {
                Some(p) => p.0.children.push(el),
                None => root = Some(el),
            }
        } else {
            stack.push((el, scope));
        }
    }
    root.ok_or("no root".into())
}

/// The children of `e` appear in the schema's sequence `order` (each at most once unless
/// listed in `many`), nothing else is inside, and only `allowed` attributes are present, with
/// `required` among them.
fn shape(
    e: &El,
    order: &[&str],
    many: &[&str],
    allowed: &[&str],
    required: &[&str],
) -> Result<(), String> {
    let mut at = 0;
    let mut seen = HashSet::new();
    for c in &e.children {
        let q = c.q();
        let i = order
            .iter()
            .position(|o| *o == q)
            .ok_or(format!("<{q}> is not allowed in <{}>", e.q()))?;
        if i < at {
            return Err(format!("<{q}> comes too late in <{}>", e.q()));
        }
        if !seen.insert(q.clone()) && !many.contains(&q.as_str()) {
            return Err(format!("<{q}> twice in <{}>", e.q()));
        }
        at = i;
    }
    for k in e.attrs.keys() {
        if !allowed.contains(&k.as_str()) {
            return Err(format!("attribute {k} not allowed on <{}>", e.q()));
        }
    }
    for k in required {
        if !e.attrs.contains_key(*k) {
            return Err(format!("<{}> lacks its required {k}", e.q()));
        }
    }
    Ok(())
}

const BASE: [&str; 2] = ["id", "description"];
const TYPES: [&str; 6] = [
    "Real",
    "Integer",
    "Boolean",
    "String",
    "Enumeration",
    "Binary",
];

fn with_base(a: &[&'static str]) -> Vec<&'static str> {
    a.iter().chain(BASE.iter()).copied().collect()
}

fn check_ssd(text: &str) -> Result<(), String> {
    if text.contains("xmlns:ssd") {
        for (p, ns) in [("ssd", NS_SSD), ("ssc", NS_SSC), ("ssv", NS_SSV)] {
            if text.contains(&format!("xmlns:{p}="))
                && !text.contains(&format!("xmlns:{p}=\"{ns}\""))
            {
                return Err(format!("prefix {p} is not bound to {ns}"));
            }
        }
    }
    let root = parse(text)?;
    if root.q() != "ssd:SystemStructureDescription" {
        return Err(format!("root <{}> in {}", root.q(), root.ns));
    }
    shape(
        &root,
        &[
            "ssd:System",
            "ssc:Enumerations",
            "ssc:Units",
            "ssd:DefaultExperiment",
            "ssd:Annotations",
        ],
        &[],
        &with_base(&[
            "version",
            "name",
            "generationTool",
            "generationDateAndTime",
            "author",
            "fileversion",
            "copyright",
            "license",
        ]),
        &["version", "name"],
    )?;
    if root.attrs["version"] != "1.0" {
        return Err("version is not 1.0".into());
    }
    if root.attrs["name"].is_empty() {
        return Err("empty name".into());
    }
    let system = root.kids("ssd:System").next().ok_or("no <ssd:System>")?;
    if root.children[0].q() != "ssd:System" {
        return Err("<ssd:System> is not first".into());
    }
    shape(
        system,
        &[
            "ssd:Connectors",
            "ssd:ElementGeometry",
            "ssd:ParameterBindings",
            "ssd:Elements",
            "ssd:Connections",
            "ssd:SignalDictionaries",
            "ssd:SystemGeometry",
            "ssd:GraphicalElements",
            "ssd:Annotations",
        ],
        &[],
        &with_base(&["name"]),
        &["name"],
    )?;
    let mut connectors: HashMap<(String, String), String> = HashMap::new();
    let check_connectors =
        |el: &El, owner: &str, out: &mut HashMap<(String, String), String>| -> Result<(), String> {
            for cs in el.kids("ssd:Connectors") {
                shape(cs, &["ssd:Connector"], &["ssd:Connector"], &[], &[])?;
                for c in &cs.children {
                    let types: Vec<String> = TYPES.iter().map(|t| format!("ssc:{t}")).collect();
                    let mut order: Vec<&str> = types.iter().map(String::as_str).collect();
                    order.extend(["ssd:ConnectorGeometry", "ssd:Annotations"]);
                    shape(
                        c,
                        &order,
                        &[],
                        &with_base(&["name", "kind"]),
                        &["name", "kind"],
                    )?;
                    let n = c.children.iter().filter(|t| types.contains(&t.q())).count();
                    if n > 1 {
                        return Err(format!("connector {} has {n} types", c.attrs["name"]));
                    }
                    let kind = &c.attrs["kind"];
                    if ![
                        "input",
                        "output",
                        "parameter",
                        "calculatedParameter",
                        "inout",
                        "unknown",
                    ]
                    .contains(&kind.as_str())
                    {
                        return Err(format!("connector kind {kind:?}"));
                    }
                    out.insert((owner.to_string(), c.attrs["name"].clone()), kind.clone());
                }
            }
            Ok(())
        };
    check_connectors(system, "", &mut connectors)?;
    for pb in system.kids("ssd:ParameterBindings") {
        check_bindings(pb)?;
    }
    if let Some(els) = system.kids("ssd:Elements").next() {
        shape(els, &["ssd:Component"], &["ssd:Component"], &[], &[])?;
        for c in &els.children {
            shape(
                c,
                &[
                    "ssd:Connectors",
                    "ssd:ElementGeometry",
                    "ssd:ParameterBindings",
                    "ssd:Annotations",
                ],
                &[],
                &with_base(&["name", "type", "source", "implementation"]),
                &["name", "source"],
            )?;
            if let Some(t) = c.attrs.get("type")
                && t != "application/x-fmu-sharedlibrary"
            {
                return Err(format!("component type {t}"));
            }
            if let Some(i) = c.attrs.get("implementation")
                && !["any", "ModelExchange", "CoSimulation"].contains(&i.as_str())
            {
                return Err(format!("implementation {i}"));
            }
            check_connectors(c, &c.attrs["name"], &mut connectors)?;
            for pb in c.kids("ssd:ParameterBindings") {
                check_bindings(pb)?;
            }
        }
    }
    if let Some(cs) = system.kids("ssd:Connections").next() {
        shape(cs, &["ssd:Connection"], &["ssd:Connection"], &[], &[])?;
        for c in &cs.children {
            shape(
                c,
                &[
                    "ssc:LinearTransformation",
                    "ssc:BooleanMappingTransformation",
                    "ssc:IntegerMappingTransformation",
                    "ssc:EnumerationMappingTransformation",
                    "ssd:ConnectionGeometry",
                    "ssd:Annotations",
                ],
                &[],
                &with_base(&[
                    "startElement",
                    "startConnector",
                    "endElement",
                    "endConnector",
                    "suppressUnitConversion",
                ]),
                &["startConnector", "endConnector"],
            )?;
            for (el, co) in [
                ("startElement", "startConnector"),
                ("endElement", "endConnector"),
            ] {
                let owner = c.attrs.get(el).cloned().unwrap_or_default();
                let key = (owner, c.attrs[co].clone());
                if !connectors.contains_key(&key) {
                    return Err(format!("connection to the undeclared connector {key:?}"));
                }
            }
        }
    }
    if let Some(de) = root.kids("ssd:DefaultExperiment").next() {
        shape(
            de,
            &["ssd:Annotations"],
            &[],
            &["startTime", "stopTime"],
            &[],
        )?;
        let t = |k: &str| {
            de.attrs
                .get(k)
                .map(|v| v.parse::<f64>().map_err(|e| format!("{k}: {e}")))
        };
        if let (Some(a), Some(b)) = (t("startTime"), t("stopTime"))
            && a? >= b?
        {
            return Err("startTime >= stopTime".into());
        }
        for anns in de.kids("ssd:Annotations") {
            shape(anns, &["ssc:Annotation"], &["ssc:Annotation"], &[], &[])?;
            for a in &anns.children {
                if !a.attrs.contains_key("type") {
                    return Err("<ssc:Annotation> without type".into());
                }
            }
        }
    }
    Ok(())
}

fn check_bindings(pb: &El) -> Result<(), String> {
    shape(
        pb,
        &["ssd:ParameterBinding"],
        &["ssd:ParameterBinding"],
        &[],
        &[],
    )?;
    for b in &pb.children {
        shape(
            b,
            &[
                "ssd:ParameterValues",
                "ssd:ParameterMapping",
                "ssd:Annotations",
            ],
            &[],
            &with_base(&["type", "source", "prefix"]),
            &[],
        )?;
        for v in b.kids("ssd:ParameterValues") {
            shape(v, &["ssv:ParameterSet"], &[], &[], &[])?;
            for set in &v.children {
                shape(
                    set,
                    &["ssv:Parameters", "ssv:Annotations"],
                    &[],
                    &with_base(&["version", "name"]),
                    &["version", "name"],
                )?;
                if set.attrs["version"] != "1.0" {
                    return Err("ParameterSet version".into());
                }
                for ps in set.kids("ssv:Parameters") {
                    shape(ps, &["ssv:Parameter"], &["ssv:Parameter"], &[], &[])?;
                    for p in &ps.children {
                        let types: Vec<String> = TYPES.iter().map(|t| format!("ssv:{t}")).collect();
                        let mut order: Vec<&str> = types.iter().map(String::as_str).collect();
                        order.push("ssv:Annotations");
                        shape(p, &order, &[], &with_base(&["name"]), &["name"])?;
                        let vals: Vec<&El> = p
                            .children
                            .iter()
                            .filter(|t| types.contains(&t.q()))
                            .collect();
                        let [val] = vals.as_slice() else {
                            return Err(format!("parameter {} needs one value", p.attrs["name"]));
                        };
                        let allowed: &[&str] = if val.name == "Real" {
                            &["value", "unit"]
                        } else {
                            &["value"]
                        };
                        shape(val, &[], &[], allowed, &["value"])?;
                        if val.name == "Real" {
                            val.attrs["value"]
                                .parse::<f64>()
                                .map_err(|e| format!("Real value: {e}"))?;
                        }
                    }
                }
            }
        }
    }
    Ok(())
}
