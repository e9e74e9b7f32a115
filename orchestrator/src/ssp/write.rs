//! A JSON system to an `.ssp` archive: `SystemStructure.ssd` and the FMUs under `resources/`.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow, bail};

use super::{ANNOTATION_TYPE, FMU_TYPE, NS_COSIM, NS_SSC, NS_SSD, NS_SSV, esc};
use crate::model_description::{BaseType, Causality, ScalarVariable};
use crate::system::{Overrides, ParamValue, System, split_name};

/// What [`export`] wrote.
#[derive(Debug)]
pub struct Exported {
    /// Components written.
    pub components: usize,
    /// Connections written.
    pub connections: usize,
    /// FMU files under `resources/`.
    pub fmus: Vec<String>,
}

/// Loads and checks the JSON system `json` and writes it as the SSP archive `out` (written
/// to a temporary file next to it first, so a failed export leaves no partial archive).
pub fn export(json: &Path, out: &Path) -> Result<Exported> {
    let sys = System::load(json, &Overrides::default())?;
    for (name, f) in &sys.spec.fmus {
        if !f.preload.is_empty() {
            bail!(
                "{}: fmus.{name}.preload: SSP cannot carry preloaded libraries; remove them and give --preload to cosim run",
                json.display()
            );
        }
    }
    let (ssd, resources) = ssd(&sys, json)?;
    let dir = out
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let tmp = tempfile::Builder::new()
        .prefix(".cosim-ssp-")
        .tempfile_in(dir)
        .with_context(|| format!("cannot create a temporary file in {}", dir.display()))?;
    {
        let mut z = zip::ZipWriter::new(tmp.as_file());
        let deflated = zip::write::SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Deflated)
            .unix_permissions(0o644);
        // An FMU is a zip already: compressing it again gains nothing.
        let stored = deflated.compression_method(zip::CompressionMethod::Stored);
        z.start_file("SystemStructure.ssd", deflated)?;
        z.write_all(ssd.as_bytes())?;
        for (name, path) in &resources {
            let data =
                std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
            z.start_file(name.as_str(), stored)?;
            z.write_all(&data)?;
        }
        z.finish()?;
    }
    tmp.persist(out)
        .map_err(|e| anyhow!("cannot write {}: {}", out.display(), e.error))?;
    Ok(Exported {
        components: sys.instances.len(),
        connections: sys.connections.len(),
        fmus: resources.into_iter().map(|(n, _)| n).collect(),
    })
}

/// An f64 as xs:double: the shortest text that reads back to the same value (Rust's `{:?}`
/// of a finite f64 is `1.0`, `1e-13`, valid xs:double lexical forms).
fn double(x: f64) -> Result<String> {
    if !x.is_finite() {
        bail!("{x} cannot be written as a parameter value");
    }
    Ok(format!("{x:?}"))
}

fn type_element(prefix: &str, v: &ScalarVariable, value: Option<&ParamValue>) -> Result<String> {
    let kind = match v.base_type {
        BaseType::Real => "Real",
        // SSP 1.0 enumeration values are item names; ours are the integers FMI sets.
        BaseType::Integer | BaseType::Enumeration => "Integer",
        BaseType::Boolean => "Boolean",
        BaseType::String => "String",
    };
    let Some(value) = value else {
        return Ok(format!("<{prefix}:{kind}/>"));
    };
    let text = match (v.base_type, value) {
        (BaseType::Real, ParamValue::Number(x)) => double(*x)?,
        (BaseType::Integer | BaseType::Enumeration, ParamValue::Number(x)) => {
            format!("{}", *x as i64)
        }
        (BaseType::Boolean, ParamValue::Bool(b)) => b.to_string(),
        (BaseType::String, ParamValue::String(s)) => esc(s),
        (t, value) => bail!("{}: a {t:?} variable cannot take {value:?}", v.name),
    };
    Ok(format!("<{prefix}:{kind} value=\"{text}\"/>"))
}

/// The SSD text and the archive entries (name, file) of the FMUs.
fn ssd(sys: &System, json: &Path) -> Result<(String, Vec<(String, PathBuf)>)> {
    // One entry per FMU file, named after it; another file of the same name gets a suffix.
    let mut entry_of: BTreeMap<PathBuf, String> = BTreeMap::new();
    let mut taken: BTreeSet<String> = BTreeSet::new();
    let mut resources = Vec::new();
    for f in &sys.fmus {
        let key = f.path.canonicalize().unwrap_or_else(|_| f.path.clone());
        if entry_of.contains_key(&key) {
            continue;
        }
        let stem = f
            .path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "fmu".into());
        let mut name = format!("resources/{stem}.fmu");
        let mut n = 2;
        while taken.contains(&name) {
            name = format!("resources/{stem}-{n}.fmu");
            n += 1;
        }
        taken.insert(name.clone());
        entry_of.insert(key, name.clone());
        resources.push((name, f.path.clone()));
    }
    let sys_name = json
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "system".into());
    let mut x = String::new();
    // Writing to a String cannot fail.
    macro_rules! w {
        ($($arg:tt)*) => {{ let _ = writeln!(x, $($arg)*); }};
    }
    w!(r#"<?xml version="1.0" encoding="UTF-8"?>"#);
    w!(
        r#"<ssd:SystemStructureDescription xmlns:ssd="{NS_SSD}" xmlns:ssc="{NS_SSC}" xmlns:ssv="{NS_SSV}" version="1.0" name="{}" generationTool="cosim {}">"#,
        esc(&sys_name),
        env!("CARGO_PKG_VERSION")
    );
    w!(r#"  <ssd:System name="{}">"#, esc(&sys_name));
    w!("    <ssd:Elements>");
    for (i, name) in sys.instances.iter().enumerate() {
        let f = &sys.fmus[i];
        let key = f.path.canonicalize().unwrap_or_else(|_| f.path.clone());
        let params = &sys.spec.fmus[name].parameters;
        w!(
            r#"      <ssd:Component name="{}" type="{FMU_TYPE}" source="{}" implementation="CoSimulation">"#,
            esc(name),
            esc(&entry_of[&key])
        );
        w!("        <ssd:Connectors>");
        for v in &f.md.variables {
            let kind = match v.causality {
                Causality::Input => "input",
                Causality::Output => "output",
                Causality::Parameter if params.contains_key(&v.name) => "parameter",
                _ => continue,
            };
            w!(
                r#"          <ssd:Connector name="{}" kind="{kind}">{}</ssd:Connector>"#,
                esc(&v.name),
                type_element("ssc", v, None)?
            );
        }
        // Parameters set on variables of other causalities (an input's start value).
        for p in params.keys() {
            let v =
                f.md.variable(p)
                    .ok_or_else(|| anyhow!("{name}: no variable {p}"))?;
            if !matches!(
                v.causality,
                Causality::Input | Causality::Output | Causality::Parameter
            ) {
                w!(
                    r#"          <ssd:Connector name="{}" kind="parameter">{}</ssd:Connector>"#,
                    esc(&v.name),
                    type_element("ssc", v, None)?
                );
            }
        }
        w!("        </ssd:Connectors>");
        if !params.is_empty() {
            w!("        <ssd:ParameterBindings>");
            w!("          <ssd:ParameterBinding>");
            w!("            <ssd:ParameterValues>");
            // One name for every component's set: ecos applies only the set named at its
            // initialization, merging the components' sets of that name.
            w!(
                r#"              <ssv:ParameterSet version="1.0" name="{}">"#,
                esc(&sys_name)
            );
            w!("                <ssv:Parameters>");
            for (p, value) in params {
                let v = f.md.variable(p).expect("checked above");
                w!(
                    r#"                  <ssv:Parameter name="{}">{}</ssv:Parameter>"#,
                    esc(p),
                    type_element("ssv", v, Some(value))?
                );
            }
            w!("                </ssv:Parameters>");
            w!("              </ssv:ParameterSet>");
            w!("            </ssd:ParameterValues>");
            w!("          </ssd:ParameterBinding>");
            w!("        </ssd:ParameterBindings>");
        }
        w!("      </ssd:Component>");
    }
    w!("    </ssd:Elements>");
    let conns = sys.connection_names();
    if !conns.is_empty() {
        w!("    <ssd:Connections>");
        for c in &conns {
            let (fe, fc) = split_name(&c.from).expect("a resolved name");
            let (te, tc) = split_name(&c.to).expect("a resolved name");
            w!(
                r#"      <ssd:Connection startElement="{}" startConnector="{}" endElement="{}" endConnector="{}"/>"#,
                esc(fe),
                esc(fc),
                esc(te),
                esc(tc)
            );
        }
        w!("    </ssd:Connections>");
    }
    w!("  </ssd:System>");
    let m = &sys.spec.master;
    let mut master = m.clone();
    let start = master.start.take().unwrap_or(0.0);
    let stop = master.stop.take();
    let stop_attr = match stop {
        Some(s) => format!(r#" stopTime="{}""#, double(s)?),
        None => String::new(),
    };
    let settings = serde_json::json!({ "master": master, "output": sys.spec.output });
    // In CDATA the JSON needs no escaping but must not contain "]]>", which only a JSON string
    // can: there ">" may be written "\u003e".
    let settings = serde_json::to_string(&settings)?.replace("]]>", "]]\\u003e");
    w!(
        r#"  <ssd:DefaultExperiment startTime="{}"{stop_attr}>"#,
        double(start)?
    );
    w!("    <ssd:Annotations>");
    w!(r#"      <ssc:Annotation type="{ANNOTATION_TYPE}">"#);
    w!(
        r#"        <cosim:Settings xmlns:cosim="{NS_COSIM}"><![CDATA[{settings}]]></cosim:Settings>"#
    );
    w!("      </ssc:Annotation>");
    w!("    </ssd:Annotations>");
    w!("  </ssd:DefaultExperiment>");
    w!("</ssd:SystemStructureDescription>");
    Ok((x, resources))
}
