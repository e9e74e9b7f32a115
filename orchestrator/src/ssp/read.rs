//! An SSD (from an `.ssp` archive or an unpacked `.ssd` file) to a [`SystemFile`].

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow, bail};
use serde::Deserialize;

use super::{ANNOTATION_TYPE, FMU_TYPE, NS_COSIM, NS_SSC, NS_SSD, NS_SSV, Node, parse_xml};
use crate::archive::{self, Extracted, Limits};
use crate::master::Algorithm;
use crate::system::{
    ConnectionSpec, FmuSpec, MasterSpec, OutputSpec, Overrides, ParamValue, System, SystemFile,
};

/// The unpacked archive behind a system read from an `.ssp`: the FMU paths point into it, so
/// it must live as long as the system runs; it is removed when dropped.
#[derive(Debug)]
pub struct Unpacked(#[allow(dead_code)] Option<Extracted>);

/// What our annotation holds.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Annotation {
    master: MasterSpec,
    #[serde(default)]
    output: Option<OutputSpec>,
}

/// Reads an `.ssp` or `.ssd`, translates it and checks it with [`System::from_spec`] (errors of
/// that step name the SSP file and the JSON path of the translated description).
pub fn load(path: &Path, overrides: &Overrides) -> Result<(System, Unpacked)> {
    let (spec, unpacked) = translate(path, overrides.step)?;
    let sys =
        System::from_spec(path, spec, overrides).context("the translated system is refused")?;
    Ok((sys, unpacked))
}

/// Where the SSD's files are.
struct Base {
    dir: PathBuf,
    /// In an unpacked archive: every file the SSD names must stay inside `dir`.
    confined: bool,
}

impl Base {
    /// The file a `source` URI reference names: relative to the SSD (the archive's root).
    fn resolve(&self, source: &str, what: &str) -> Result<PathBuf> {
        let s = source.strip_prefix("./").unwrap_or(source);
        if s.contains("://") || s.starts_with("file:") {
            bail!("{what}: source {source:?}: only relative references are supported");
        }
        let s = percent_decode(s).with_context(|| format!("{what}: source {source:?}"))?;
        if self.confined {
            let rel = archive::safe_relative(&s)
                .with_context(|| format!("{what}: source {source:?} leaves the archive"))?;
            Ok(self.dir.join(rel))
        } else {
            let p = Path::new(&s);
            Ok(if p.is_absolute() {
                p.to_path_buf()
            } else {
                self.dir.join(p)
            })
        }
    }
}

/// `%XX` escapes of a URI reference decoded (a space in a file name is `%20`).
fn percent_decode(s: &str) -> Result<String> {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' {
            let hex = s
                .get(i + 1..i + 3)
                .and_then(|h| u8::from_str_radix(h, 16).ok())
                .ok_or_else(|| anyhow!("bad %-escape at byte {i}"))?;
            out.push(hex);
            i += 3;
        } else {
            out.push(b[i]);
            i += 1;
        }
    }
    String::from_utf8(out).map_err(|_| anyhow!("%-escapes that are not UTF-8"))
}

/// Translates the SSP system at `path` into a [`SystemFile`] with absolute FMU paths. `step`
/// (the command line's `--step`) stands in for a missing annotation's step.
pub fn translate(path: &Path, step: Option<f64>) -> Result<(SystemFile, Unpacked)> {
    let is_archive = path
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("ssp"));
    let (ssd, base, unpacked) = if is_archive {
        let dir = archive::extract(path, Limits::default())
            .with_context(|| format!("cannot unpack {}", path.display()))?;
        let ssd = dir.root().join("SystemStructure.ssd");
        if !ssd.is_file() {
            bail!(
                "{}: no SystemStructure.ssd at the root of the archive",
                path.display()
            );
        }
        let base = Base {
            dir: dir.root().to_path_buf(),
            confined: true,
        };
        (ssd, base, Unpacked(Some(dir)))
    } else {
        // Absolute, so that `from_spec` does not resolve the FMU paths a second time.
        let dir = std::path::absolute(
            path.parent()
                .filter(|p| !p.as_os_str().is_empty())
                .unwrap_or(Path::new(".")),
        )
        .with_context(|| format!("cannot resolve the folder of {}", path.display()))?;
        let base = Base {
            dir,
            confined: false,
        };
        (path.to_path_buf(), base, Unpacked(None))
    };
    let text =
        std::fs::read_to_string(&ssd).with_context(|| format!("cannot read {}", ssd.display()))?;
    let spec = from_ssd(&text, &base, step).with_context(|| format!("{}", path.display()))?;
    Ok((spec, unpacked))
}

/// One component as read.
struct Component {
    source: PathBuf,
    /// Connector name → kind.
    connectors: HashMap<String, String>,
    parameters: BTreeMap<String, ParamValue>,
}

fn from_ssd(text: &str, base: &Base, step: Option<f64>) -> Result<SystemFile> {
    let root = parse_xml(text).context("SystemStructure.ssd")?;
    if !root.is(NS_SSD, "SystemStructureDescription") {
        bail!(
            "the root element is <{}> in namespace {:?}, not <SystemStructureDescription> in {NS_SSD}",
            root.name,
            root.ns
        );
    }
    match root.attr("version") {
        Some(v) if v == "1.0" || v.starts_with("1.0.") => {}
        Some(v) => bail!("SSD version {v:?}: only SSP 1.0 is supported"),
        None => bail!("<SystemStructureDescription> has no version attribute"),
    }
    let system = root
        .one(NS_SSD, "System")?
        .ok_or_else(|| anyhow!("<SystemStructureDescription> has no <System>"))?;
    let mut components: BTreeMap<String, Component> = BTreeMap::new();
    if let Some(elements) = system.one(NS_SSD, "Elements")? {
        for e in &elements.children {
            if e.is(NS_SSD, "Component") {
                let (name, c) = component(e, base)?;
                if components.insert(name.clone(), c).is_some() {
                    bail!("line {}: a second component named {name:?}", e.line);
                }
            } else {
                bail!(
                    "line {}: <{}> in <Elements>: only components (FMUs) are supported, not nested systems or signal dictionaries",
                    e.line,
                    e.name
                );
            }
        }
    }
    if components.is_empty() {
        bail!("the system has no components");
    }
    // System-level bindings name `<component>.<connector>`.
    if let Some(pb) = system.one(NS_SSD, "ParameterBindings")? {
        for (name, value, line) in bindings(pb, base)? {
            let (comp, var) = name.split_once('.').ok_or_else(|| {
                anyhow!(
                    "line {line}: system parameter {name:?} is not of the form <component>.<connector>"
                )
            })?;
            let c = components
                .get_mut(comp)
                .ok_or_else(|| anyhow!("line {line}: parameter {name:?}: no component {comp:?}"))?;
            if c.parameters.insert(var.to_string(), value).is_some() {
                bail!("line {line}: parameter {name:?} is given twice");
            }
        }
    }
    let connections = match system.one(NS_SSD, "Connections")? {
        Some(c) => connections(c, system, &components)?,
        None => Vec::new(),
    };
    let (mut master, output) = experiment(&root, step)?;
    // Our own annotation's master may carry a default experiment of its own; the SSD's wins.
    if let Some(de) = root.one(NS_SSD, "DefaultExperiment")? {
        if let Some(t) = de.attr("startTime") {
            master.start = Some(number(t, "DefaultExperiment startTime", de.line)?);
        }
        if let Some(t) = de.attr("stopTime") {
            master.stop = Some(number(t, "DefaultExperiment stopTime", de.line)?);
        }
    }
    let fmus = components
        .into_iter()
        .map(|(name, c)| {
            (
                name,
                FmuSpec {
                    path: c.source.to_string_lossy().into_owned(),
                    parameters: c.parameters,
                    preload: Vec::new(),
                },
            )
        })
        .collect();
    Ok(SystemFile {
        fmus,
        parameters: BTreeMap::new(),
        connections,
        master,
        output,
    })
}

fn number(s: &str, what: &str, line: usize) -> Result<f64> {
    s.trim()
        .parse::<f64>()
        .map_err(|_| anyhow!("line {line}: {what} {s:?} is not a number"))
}

fn component(e: &Node, base: &Base) -> Result<(String, Component)> {
    let name = e
        .attr("name")
        .ok_or_else(|| anyhow!("line {}: <Component> without a name", e.line))?
        .to_string();
    let what = format!("line {}: component {name:?}", e.line);
    if name.is_empty() || name.contains('.') {
        bail!("{what}: a component name must be non-empty and contain no dot");
    }
    let kind = e.attr("type").unwrap_or(FMU_TYPE);
    if kind != FMU_TYPE {
        bail!("{what}: type {kind:?}: only FMUs ({FMU_TYPE}) are supported");
    }
    if let Some(i) = e.attr("implementation")
        && i != "CoSimulation"
        && i != "any"
    {
        bail!("{what}: implementation {i:?}: only co-simulation FMUs are supported");
    }
    let source = e
        .attr("source")
        .ok_or_else(|| anyhow!("{what}: no source attribute (the FMU file)"))?;
    let source = base.resolve(source, &what)?;
    let mut connectors = HashMap::new();
    if let Some(cs) = e.one(NS_SSD, "Connectors")? {
        for c in cs.all(NS_SSD, "Connector") {
            let cname = c
                .attr("name")
                .ok_or_else(|| anyhow!("line {}: <Connector> without a name", c.line))?;
            let kind = c
                .attr("kind")
                .ok_or_else(|| anyhow!("line {}: connector {cname:?} without a kind", c.line))?;
            if !matches!(
                kind,
                "input" | "output" | "parameter" | "calculatedParameter" | "inout" | "unknown"
            ) {
                bail!(
                    "line {}: connector {cname:?}: unknown kind {kind:?}",
                    c.line
                );
            }
            if connectors
                .insert(cname.to_string(), kind.to_string())
                .is_some()
            {
                bail!(
                    "line {}: {what}: connector {cname:?} declared twice",
                    c.line
                );
            }
        }
    }
    let mut parameters = BTreeMap::new();
    if let Some(pb) = e.one(NS_SSD, "ParameterBindings")? {
        for (pname, value, line) in bindings(pb, base)? {
            if parameters.insert(pname.clone(), value).is_some() {
                bail!("line {line}: {what}: parameter {pname:?} is given twice");
            }
        }
    }
    Ok((
        name,
        Component {
            source,
            connectors,
            parameters,
        },
    ))
}

/// The (name, value, line) of every parameter of a `<ParameterBindings>`, inline or from
/// `.ssv` files.
fn bindings(pb: &Node, base: &Base) -> Result<Vec<(String, ParamValue, usize)>> {
    let mut out = Vec::new();
    for b in pb.all(NS_SSD, "ParameterBinding") {
        let at = format!("line {}: <ParameterBinding>", b.line);
        if let Some(t) = b.attr("type")
            && t != "application/x-ssp-parameter-set"
        {
            bail!("{at}: type {t:?}: only SSP parameter sets are supported");
        }
        if b.attr("prefix").is_some_and(|p| !p.is_empty()) {
            bail!("{at}: a prefix is not supported: name the connectors in full");
        }
        if b.one(NS_SSD, "ParameterMapping")?.is_some() {
            bail!("{at}: a <ParameterMapping> is not supported");
        }
        let inline = b.one(NS_SSD, "ParameterValues")?;
        let set = match (b.attr("source"), inline) {
            (Some(_), Some(_)) => bail!("{at}: both a source and inline <ParameterValues>"),
            (None, None) => bail!("{at}: neither a source nor inline <ParameterValues>"),
            (None, Some(v)) => v
                .one(NS_SSV, "ParameterSet")?
                .ok_or_else(|| anyhow!("{at}: <ParameterValues> without an <ssv:ParameterSet>"))?
                .clone(),
            (Some(src), None) => {
                let file = base.resolve(src, &at)?;
                let text = std::fs::read_to_string(&file)
                    .with_context(|| format!("{at}: cannot read {src:?}"))?;
                let root = parse_xml(&text).with_context(|| format!("{at}: {src}"))?;
                if !root.is(NS_SSV, "ParameterSet") {
                    bail!("{at}: {src}: the root element is not <ssv:ParameterSet> in {NS_SSV}");
                }
                root
            }
        };
        out.extend(parameter_set(&set).with_context(|| at.clone())?);
    }
    Ok(out)
}

fn parameter_set(set: &Node) -> Result<Vec<(String, ParamValue, usize)>> {
    let mut out = Vec::new();
    let Some(ps) = set.one(NS_SSV, "Parameters")? else {
        return Ok(out);
    };
    for p in ps.all(NS_SSV, "Parameter") {
        let name = p
            .attr("name")
            .ok_or_else(|| anyhow!("line {}: <ssv:Parameter> without a name", p.line))?;
        let at = format!("line {}: parameter {name:?}", p.line);
        let typed: Vec<&Node> = p.children.iter().filter(|c| c.ns == NS_SSV).collect();
        let [t] = typed.as_slice() else {
            bail!("{at}: needs exactly one value element (ssv:Real, ssv:Integer, ...)");
        };
        let v = t
            .attr("value")
            .ok_or_else(|| anyhow!("{at}: <ssv:{}> without a value", t.name))?;
        let value = match t.name.as_str() {
            "Real" => ParamValue::Number(number(v, &at, t.line)?),
            "Integer" => ParamValue::Number(
                v.trim()
                    .parse::<i64>()
                    .map_err(|_| anyhow!("{at}: {v:?} is not an integer"))? as f64,
            ),
            "Boolean" => ParamValue::Bool(match v.trim() {
                "true" | "1" => true,
                "false" | "0" => false,
                _ => bail!("{at}: {v:?} is not a boolean"),
            }),
            "String" => ParamValue::String(v.to_string()),
            other => bail!("{at}: ssv:{other} values are not supported"),
        };
        out.push((name.to_string(), value, p.line));
    }
    Ok(out)
}

/// The SSD's connections, those through the system's own connectors collapsed: a system
/// connector fed by one component connector and read by others only passes the value on.
fn connections(
    cs: &Node,
    system: &Node,
    components: &BTreeMap<String, Component>,
) -> Result<Vec<ConnectionSpec>> {
    let own: HashMap<&str, &str> = system
        .one(NS_SSD, "Connectors")?
        .map(|c| {
            c.all(NS_SSD, "Connector")
                .filter_map(|c| Some((c.attr("name")?, c.attr("kind").unwrap_or(""))))
                .collect()
        })
        .unwrap_or_default();
    let mut direct = Vec::new();
    // System connector → the component connectors that feed it and that it feeds.
    let mut into: BTreeMap<String, Vec<(String, usize)>> = BTreeMap::new();
    let mut out_of: BTreeMap<String, Vec<(String, usize)>> = BTreeMap::new();
    for c in cs.all(NS_SSD, "Connection") {
        let at = format!("line {}: <Connection>", c.line);
        for t in [
            "LinearTransformation",
            "BooleanMappingTransformation",
            "IntegerMappingTransformation",
            "EnumerationMappingTransformation",
        ] {
            if c.one(NS_SSC, t)?.is_some() {
                bail!("{at}: a <{t}> is not supported");
            }
        }
        let end = |el: &str, co: &str| -> Result<Option<String>> {
            let Some(e) = c.attr(el) else {
                return Ok(None);
            };
            let conn = c
                .attr(co)
                .ok_or_else(|| anyhow!("{at}: no {co} attribute"))?;
            let comp = components
                .get(e)
                .ok_or_else(|| anyhow!("{at}: {el} {e:?} is not a component of the system"))?;
            if !comp.connectors.contains_key(conn) {
                bail!(
                    "{at}: component {e:?} has no connector {conn:?} (declare it in its <Connectors>)"
                );
            }
            Ok(Some(format!("{e}.{conn}")))
        };
        let from = end("startElement", "startConnector")?;
        let to = end("endElement", "endConnector")?;
        let sys_end = |co: &str| -> Result<String> {
            let n = c
                .attr(co)
                .ok_or_else(|| anyhow!("{at}: no {co} attribute"))?;
            if !own.contains_key(n) {
                bail!("{at}: the system has no connector {n:?}");
            }
            Ok(n.to_string())
        };
        match (from, to) {
            (Some(from), Some(to)) => direct.push(ConnectionSpec { from, to }),
            (Some(from), None) => into
                .entry(sys_end("endConnector")?)
                .or_default()
                .push((from, c.line)),
            (None, Some(to)) => out_of
                .entry(sys_end("startConnector")?)
                .or_default()
                .push((to, c.line)),
            (None, None) => bail!("{at}: connects two connectors of the system itself"),
        }
    }
    for (name, sinks) in &out_of {
        let sources = into.get(name).map(Vec::as_slice).unwrap_or(&[]);
        match sources {
            [(from, _)] => {
                for (to, _) in sinks {
                    direct.push(ConnectionSpec {
                        from: from.clone(),
                        to: to.clone(),
                    });
                }
            }
            [] => bail!(
                "line {}: system connector {name:?} feeds {} but nothing inside the system feeds it: \
                 cosim runs closed systems only (no values from outside)",
                sinks[0].1,
                sinks[0].0
            ),
            many => bail!(
                "line {}: system connector {name:?} is fed by {} connections",
                many[1].1,
                many.len()
            ),
        }
    }
    Ok(direct)
}

/// The master settings: our annotation's, else Jacobi with constant inputs and the command
/// line's step (SSP has no step size or algorithm of its own).
fn experiment(root: &Node, step: Option<f64>) -> Result<(MasterSpec, Option<OutputSpec>)> {
    let mut found = None;
    if let Some(de) = root.one(NS_SSD, "DefaultExperiment")?
        // The schema's element is ssd:Annotations; ssc:Annotations, a common slip, is read too.
        && let Some(anns) = de
            .one(NS_SSD, "Annotations")?
            .or(de.one(NS_SSC, "Annotations")?)
    {
        for a in anns.all(NS_SSC, "Annotation") {
            if a.attr("type") != Some(ANNOTATION_TYPE) {
                continue;
            }
            if found.is_some() {
                bail!("line {}: a second {ANNOTATION_TYPE} annotation", a.line);
            }
            let body = a.one(NS_COSIM, "Settings")?.ok_or_else(|| {
                anyhow!(
                    "line {}: the {ANNOTATION_TYPE} annotation has no <Settings> element in {NS_COSIM}",
                    a.line
                )
            })?;
            let de = &mut serde_json::Deserializer::from_str(&body.text);
            let ann: Annotation = serde_path_to_error::deserialize(de).map_err(|e| {
                anyhow!(
                    "line {}: the {ANNOTATION_TYPE} annotation: {}: {}",
                    body.line,
                    e.path(),
                    e.inner()
                )
            })?;
            found = Some(ann);
        }
    }
    Ok(match found {
        Some(a) => (a.master, a.output),
        None => {
            let step = step.ok_or_else(|| {
                anyhow!(
                    "no step size: SSP has none; give --step or an {ANNOTATION_TYPE} annotation (cosim export-ssp writes one)"
                )
            })?;
            let master = MasterSpec {
                algorithm: Algorithm::Jacobi,
                step,
                start: None,
                stop: None,
                inputs: None,
                order: None,
                iteration: None,
                initialization: None,
                threads: None,
                isolation: None,
                call_timeout: None,
                on_discard: None,
            };
            (master, None)
        }
    })
}
