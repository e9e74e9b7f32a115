//! Typed `modelDescription.xml` (FMI 2.0) parsed with quick-xml, and the checks the master relies
//! on: version 2.0, a `<CoSimulation>` element, legal causality/variability/initial
//! combinations, ModelStructure indices in range.
//!
//! The parser is event-based and refuses a document type declaration, so entity definitions
//! (the "billion laughs" expansion) can never be read; the file size is bounded before parsing.

use std::collections::HashMap;
use std::path::Path;

use anyhow::{Context, Result, anyhow, bail};
use quick_xml::events::{BytesStart, Event};
use serde::Serialize;

/// Largest `modelDescription.xml` accepted, bytes (ours for the full viaduct are a few MiB).
pub const MAX_XML_BYTES: u64 = 256 << 20;

/// `causality` of a scalar variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "camelCase")]
#[allow(missing_docs)]
pub enum Causality {
    Parameter,
    CalculatedParameter,
    Input,
    Output,
    Local,
    Independent,
}

/// `variability` of a scalar variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "camelCase")]
#[allow(missing_docs)]
pub enum Variability {
    Constant,
    Fixed,
    Tunable,
    Discrete,
    Continuous,
}

/// `initial` of a scalar variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "camelCase")]
#[allow(missing_docs)]
pub enum Initial {
    Exact,
    Approx,
    Calculated,
}

/// The name a value has in its serialized form: for the model description's enumerations the
/// spelling of modelDescription.xml (`parameter`, `calculatedParameter`, `Real`), for the
/// system description's the JSON's (`gauss-seidel`). For messages and listings, where Rust's
/// `Debug` form would show the type's internals instead.
pub fn json_name<T: Serialize>(v: &T) -> String {
    match serde_json::to_value(v) {
        Ok(serde_json::Value::String(s)) => s,
        Ok(other) => other.to_string(),
        Err(_) => "?".into(),
    }
}

/// Base type of a scalar variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[allow(missing_docs)]
pub enum BaseType {
    Real,
    Integer,
    Boolean,
    String,
    Enumeration,
}

/// A start value as written in the XML.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
#[allow(missing_docs)]
pub enum Start {
    Real(f64),
    Integer(i64),
    Boolean(bool),
    String(String),
}

/// One `<ScalarVariable>`.
#[derive(Debug, Clone, Serialize)]
#[serde(rename_all = "camelCase")]
pub struct ScalarVariable {
    /// Name (unique in the FMU).
    pub name: String,
    /// Value reference (unique per base type except for aliases).
    pub value_reference: u32,
    /// Description text.
    pub description: Option<String>,
    /// Causality (default local).
    pub causality: Causality,
    /// Variability (default continuous).
    pub variability: Variability,
    /// Initial (None when absent).
    pub initial: Option<Initial>,
    /// Base type.
    pub base_type: BaseType,
    /// `declaredType` reference into TypeDefinitions.
    pub declared_type: Option<String>,
    /// Unit: the variable's own or, if absent, its declared type's.
    pub unit: Option<String>,
    /// Start value.
    pub start: Option<Start>,
    /// For a Real that is the derivative of another: that variable's 1-based index.
    pub derivative: Option<usize>,
}

/// `<Unknown>` of the ModelStructure.
#[derive(Debug, Clone, Serialize)]
pub struct Unknown {
    /// 1-based index into ModelVariables.
    pub index: usize,
    /// 1-based indices it depends on; `None` means "may depend on every input and state".
    pub dependencies: Option<Vec<usize>>,
}

/// `<ModelStructure>`.
#[derive(Debug, Clone, Default, Serialize)]
pub struct ModelStructure {
    /// Outputs in order.
    pub outputs: Vec<Unknown>,
    /// Derivatives.
    pub derivatives: Vec<Unknown>,
    /// Initial unknowns.
    pub initial_unknowns: Vec<Unknown>,
}

/// `<CoSimulation>` attributes.
#[derive(Debug, Clone, Default, Serialize)]
#[serde(rename_all = "camelCase")]
#[allow(missing_docs)]
pub struct CoSimulation {
    pub model_identifier: String,
    pub needs_execution_tool: bool,
    pub can_handle_variable_communication_step_size: bool,
    pub can_interpolate_inputs: bool,
    pub max_output_derivative_order: u32,
    pub can_run_asynchronuously: bool,
    pub can_be_instantiated_only_once_per_process: bool,
    pub can_not_use_memory_management_functions: bool,
    #[serde(rename = "canGetAndSetFMUstate")]
    pub can_get_and_set_fmu_state: bool,
    #[serde(rename = "canSerializeFMUstate")]
    pub can_serialize_fmu_state: bool,
    pub provides_directional_derivative: bool,
}

/// `<DefaultExperiment>` (seconds).
#[derive(Debug, Clone, Default, Serialize)]
#[serde(rename_all = "camelCase")]
#[allow(missing_docs)]
pub struct DefaultExperiment {
    pub start_time: Option<f64>,
    pub stop_time: Option<f64>,
    pub tolerance: Option<f64>,
    pub step_size: Option<f64>,
}

/// A `<SimpleType>` of TypeDefinitions.
#[derive(Debug, Clone, Serialize)]
pub struct SimpleType {
    /// Type name.
    pub name: String,
    /// Base type.
    pub base_type: BaseType,
    /// Unit, for Real types.
    pub unit: Option<String>,
}

/// A parsed and checked model description.
#[derive(Debug, Clone, Serialize)]
#[serde(rename_all = "camelCase")]
pub struct ModelDescription {
    /// `fmiVersion` (always "2.0" after checking).
    pub fmi_version: String,
    /// `modelName`.
    pub model_name: String,
    /// `guid`, passed to fmi2Instantiate.
    pub guid: String,
    /// `description`.
    pub description: Option<String>,
    /// `generationTool`.
    pub generation_tool: Option<String>,
    /// The co-simulation capabilities.
    pub co_simulation: CoSimulation,
    /// Unit names of UnitDefinitions.
    pub units: Vec<String>,
    /// Type definitions.
    pub types: Vec<SimpleType>,
    /// DefaultExperiment, if given.
    pub default_experiment: Option<DefaultExperiment>,
    /// ModelVariables in document order (index i is the XML's index i + 1).
    pub variables: Vec<ScalarVariable>,
    /// ModelStructure.
    pub model_structure: ModelStructure,
    #[serde(skip)]
    by_name: HashMap<String, usize>,
}

impl ModelDescription {
    /// The variable named `name`.
    pub fn variable(&self, name: &str) -> Option<&ScalarVariable> {
        self.by_name.get(name).map(|&i| &self.variables[i])
    }

    /// 0-based index of the variable named `name`.
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.by_name.get(name).copied()
    }

    /// Reads and parses the file at `path`.
    pub fn from_file(path: &Path) -> Result<ModelDescription> {
        let len = std::fs::metadata(path)
            .with_context(|| format!("no modelDescription.xml at {}", path.display()))?
            .len();
        if len > MAX_XML_BYTES {
            bail!(
                "{}: {len} bytes, more than the limit of {MAX_XML_BYTES}",
                path.display()
            );
        }
        let text =
            std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
        let text = std::str::from_utf8(&text)
            .map_err(|e| anyhow!("{}: not UTF-8: {e}", path.display()))?;
        parse(text).with_context(|| format!("{}", path.display()))
    }

    /// Whether output `output` (0-based variable index) may depend directly on input `input`
    /// (0-based), per ModelStructure; without a dependency list the answer is yes.
    pub fn output_depends_on(&self, output: usize, input: usize) -> bool {
        match self
            .model_structure
            .outputs
            .iter()
            .find(|u| u.index == output + 1)
        {
            Some(u) => match &u.dependencies {
                Some(deps) => deps.contains(&(input + 1)),
                None => true,
            },
            None => true,
        }
    }
}

fn attrs(e: &BytesStart<'_>) -> Result<HashMap<String, String>> {
    let mut out = HashMap::new();
    for a in e.attributes() {
        let a = a.map_err(|err| anyhow!("malformed attribute: {err}"))?;
        let key = a.key.as_ref().to_string();
        let value = a
            .normalized_value(quick_xml::XmlVersion::Implicit1_0)
            .map_err(|err| anyhow!("attribute {key}: {err}"))?
            .into_owned();
        out.insert(key, value);
    }
    Ok(out)
}

fn parse_bool(v: &str, what: &str) -> Result<bool> {
    match v {
        "true" | "1" => Ok(true),
        "false" | "0" => Ok(false),
        _ => bail!("{what}=\"{v}\" is not a boolean"),
    }
}

fn flag(a: &HashMap<String, String>, key: &str) -> Result<bool> {
    a.get(key)
        .map(|v| parse_bool(v, key))
        .transpose()
        .map(|v| v.unwrap_or(false))
}

fn num<T: std::str::FromStr>(a: &HashMap<String, String>, key: &str) -> Result<Option<T>>
where
    T::Err: std::fmt::Display,
{
    a.get(key)
        .map(|v| {
            v.trim()
                .parse::<T>()
                .map_err(|e| anyhow!("{key}=\"{v}\": {e}"))
        })
        .transpose()
}

fn base_type(tag: &[u8]) -> Option<BaseType> {
    match tag {
        b"Real" => Some(BaseType::Real),
        b"Integer" => Some(BaseType::Integer),
        b"Boolean" => Some(BaseType::Boolean),
        b"String" => Some(BaseType::String),
        b"Enumeration" => Some(BaseType::Enumeration),
        _ => None,
    }
}

fn unknown(a: &HashMap<String, String>) -> Result<Unknown> {
    let index = num::<usize>(a, "index")?.ok_or_else(|| anyhow!("<Unknown> without index"))?;
    let dependencies = match a.get("dependencies") {
        None => None,
        Some(d) => Some(
            d.split_whitespace()
                .map(|s| {
                    s.parse::<usize>()
                        .map_err(|e| anyhow!("dependencies=\"{d}\": {e}"))
                })
                .collect::<Result<Vec<_>>>()?,
        ),
    };
    Ok(Unknown {
        index,
        dependencies,
    })
}

struct PendingVar {
    attrs: HashMap<String, String>,
    line: Line,
}

/// A byte position whose line number is counted only when an error message needs it: counting
/// from the start of the file for every element made parsing quadratic in the file size
/// (40 000 variables took 49 s).
#[derive(Clone, Copy)]
struct Line(usize);

impl Line {
    /// The position of the first non-blank byte at or after `pos` (the reader's position is
    /// just past the previous event, before the whitespace that trim_text drops).
    fn at(text: &str, pos: u64) -> Line {
        let pos = (pos as usize).min(text.len());
        let blank = text.as_bytes()[pos..]
            .iter()
            .take_while(|b| b.is_ascii_whitespace())
            .count();
        Line(pos + blank)
    }

    /// 1-based line number in `text`.
    fn number(self, text: &str) -> usize {
        let end = self.0.min(text.len());
        text.as_bytes()[..end]
            .iter()
            .filter(|&&b| b == b'\n')
            .count()
            + 1
    }
}

/// Parses and checks a model description from its text.
pub fn parse(text: &str) -> Result<ModelDescription> {
    let mut reader = quick_xml::Reader::from_str(text);
    reader.config_mut().trim_text(true);
    let mut stack: Vec<Vec<u8>> = Vec::new();
    let mut root: Option<HashMap<String, String>> = None;
    let mut cs: Option<CoSimulation> = None;
    let mut units = Vec::new();
    let mut types: Vec<SimpleType> = Vec::new();
    let mut type_units: HashMap<String, Option<String>> = HashMap::new();
    let mut pending_type: Option<String> = None;
    let mut default_experiment = None;
    let mut variables: Vec<ScalarVariable> = Vec::new();
    let mut pending_var: Option<PendingVar> = None;
    let mut structure = ModelStructure::default();
    loop {
        let here = Line::at(text, reader.buffer_position());
        let line = || here.number(text);
        let event = reader
            .read_event()
            .map_err(|e| anyhow!("not well-formed XML near line {}: {e}", line()))?;
        let (e, empty) = match event {
            Event::Eof => break,
            Event::DocType(_) => bail!(
                "line {}: a document type declaration (DTD / entity definitions) is not allowed in modelDescription.xml",
                line()
            ),
            Event::GeneralRef(r) => {
                let name = r.as_ref().to_string();
                if !matches!(name.as_str(), "lt" | "gt" | "amp" | "apos" | "quot")
                    && !name.starts_with('#')
                {
                    bail!("line {}: undefined entity &{name};", line());
                }
                continue;
            }
            Event::End(end) => {
                let name = end.name().as_ref().as_bytes().to_vec();
                if name == b"ScalarVariable"
                    && let Some(p) = pending_var.take()
                {
                    bail!(
                        "line {}: ScalarVariable {:?} has no type element (Real, Integer, ...)",
                        p.line.number(text),
                        p.attrs.get("name").cloned().unwrap_or_default()
                    );
                }
                if name == b"SimpleType" {
                    pending_type = None;
                }
                stack.pop();
                continue;
            }
            Event::Start(e) => (e, false),
            Event::Empty(e) => (e, true),
            _ => continue,
        };
        let tag = e.name().as_ref().as_bytes().to_vec();
        let parent = stack.last().map(|v| v.as_slice());
        let a = attrs(&e).with_context(|| format!("line {}", line()))?;
        match (parent, tag.as_slice()) {
            (None, b"fmiModelDescription") => root = Some(a),
            (None, other) => bail!(
                "the root element is <{}>, not <fmiModelDescription>",
                String::from_utf8_lossy(other)
            ),
            (Some(b"fmiModelDescription"), b"CoSimulation") => {
                cs = Some(CoSimulation {
                    model_identifier: a
                        .get("modelIdentifier")
                        .cloned()
                        .ok_or_else(|| anyhow!("<CoSimulation> without modelIdentifier"))?,
                    needs_execution_tool: flag(&a, "needsExecutionTool")?,
                    can_handle_variable_communication_step_size: flag(
                        &a,
                        "canHandleVariableCommunicationStepSize",
                    )?,
                    can_interpolate_inputs: flag(&a, "canInterpolateInputs")?,
                    max_output_derivative_order: num(&a, "maxOutputDerivativeOrder")?.unwrap_or(0),
                    can_run_asynchronuously: flag(&a, "canRunAsynchronuously")?,
                    can_be_instantiated_only_once_per_process: flag(
                        &a,
                        "canBeInstantiatedOnlyOncePerProcess",
                    )?,
                    can_not_use_memory_management_functions: flag(
                        &a,
                        "canNotUseMemoryManagementFunctions",
                    )?,
                    can_get_and_set_fmu_state: flag(&a, "canGetAndSetFMUstate")?,
                    can_serialize_fmu_state: flag(&a, "canSerializeFMUstate")?,
                    provides_directional_derivative: flag(&a, "providesDirectionalDerivative")?,
                })
            }
            (Some(b"UnitDefinitions"), b"Unit") => {
                units.push(a.get("name").cloned().unwrap_or_default());
            }
            (Some(b"TypeDefinitions"), b"SimpleType") => {
                pending_type = a.get("name").cloned();
            }
            (Some(b"SimpleType"), t) if base_type(t).is_some() => {
                if let Some(name) = pending_type.clone() {
                    let unit = a.get("unit").cloned();
                    // The first definition of a name wins, as the linear search did before.
                    type_units
                        .entry(name.clone())
                        .or_insert_with(|| unit.clone());
                    types.push(SimpleType {
                        name,
                        base_type: base_type(t).unwrap_or(BaseType::Real),
                        unit,
                    });
                }
            }
            (Some(b"fmiModelDescription"), b"DefaultExperiment") => {
                default_experiment = Some(DefaultExperiment {
                    start_time: num(&a, "startTime")?,
                    stop_time: num(&a, "stopTime")?,
                    tolerance: num(&a, "tolerance")?,
                    step_size: num(&a, "stepSize")?,
                });
            }
            (Some(b"ModelVariables"), b"ScalarVariable") => {
                if empty {
                    bail!(
                        "line {}: ScalarVariable {:?} has no type element",
                        line(),
                        a.get("name").cloned().unwrap_or_default()
                    );
                }
                pending_var = Some(PendingVar {
                    attrs: a,
                    line: here,
                });
            }
            (Some(b"ScalarVariable"), t) if base_type(t).is_some() => {
                let p = pending_var.take().ok_or_else(|| {
                    anyhow!("line {}: two type elements in one ScalarVariable", line())
                })?;
                let bt = base_type(t).unwrap_or(BaseType::Real);
                variables.push(
                    scalar_variable(p.attrs, bt, &a, &type_units)
                        .with_context(|| format!("line {}", p.line.number(text)))?,
                );
            }
            (Some(b"Outputs"), b"Unknown") => structure.outputs.push(unknown(&a)?),
            (Some(b"Derivatives"), b"Unknown") => structure.derivatives.push(unknown(&a)?),
            (Some(b"InitialUnknowns"), b"Unknown") => structure.initial_unknowns.push(unknown(&a)?),
            _ => {}
        }
        if !empty {
            stack.push(tag);
        }
    }
    let root = root.ok_or_else(|| anyhow!("no <fmiModelDescription> element"))?;
    let fmi_version = root.get("fmiVersion").cloned().unwrap_or_default();
    if fmi_version != "2.0" {
        bail!("fmiVersion is {fmi_version:?}; only FMI 2.0 is supported");
    }
    let co_simulation = cs.ok_or_else(|| {
        anyhow!("no <CoSimulation> element: this FMU does not support co-simulation")
    })?;
    let mut md = ModelDescription {
        fmi_version,
        model_name: root.get("modelName").cloned().unwrap_or_default(),
        guid: root
            .get("guid")
            .cloned()
            .ok_or_else(|| anyhow!("<fmiModelDescription> without guid"))?,
        description: root.get("description").cloned(),
        generation_tool: root.get("generationTool").cloned(),
        co_simulation,
        units,
        types,
        default_experiment,
        variables,
        model_structure: structure,
        by_name: HashMap::new(),
    };
    check(&mut md)?;
    Ok(md)
}

fn scalar_variable(
    sv: HashMap<String, String>,
    base_type: BaseType,
    t: &HashMap<String, String>,
    type_units: &HashMap<String, Option<String>>,
) -> Result<ScalarVariable> {
    let name = sv
        .get("name")
        .cloned()
        .ok_or_else(|| anyhow!("ScalarVariable without name"))?;
    let ctx = |e: anyhow::Error| anyhow!("variable {name:?}: {e}");
    let value_reference = num::<u32>(&sv, "valueReference")
        .map_err(ctx)?
        .ok_or_else(|| anyhow!("variable {name:?} has no valueReference"))?;
    let causality = match sv.get("causality").map(String::as_str).unwrap_or("local") {
        "parameter" => Causality::Parameter,
        "calculatedParameter" => Causality::CalculatedParameter,
        "input" => Causality::Input,
        "output" => Causality::Output,
        "local" => Causality::Local,
        "independent" => Causality::Independent,
        other => bail!("variable {name:?}: causality {other:?} is not FMI 2.0"),
    };
    let variability = match sv
        .get("variability")
        .map(String::as_str)
        .unwrap_or("continuous")
    {
        "constant" => Variability::Constant,
        "fixed" => Variability::Fixed,
        "tunable" => Variability::Tunable,
        "discrete" => Variability::Discrete,
        "continuous" => Variability::Continuous,
        other => bail!("variable {name:?}: variability {other:?} is not FMI 2.0"),
    };
    let initial = match sv.get("initial").map(String::as_str) {
        None => None,
        Some("exact") => Some(Initial::Exact),
        Some("approx") => Some(Initial::Approx),
        Some("calculated") => Some(Initial::Calculated),
        Some(other) => bail!("variable {name:?}: initial {other:?} is not FMI 2.0"),
    };
    let declared_type = t.get("declaredType").cloned();
    let unit = t.get("unit").cloned().or_else(|| {
        declared_type
            .as_ref()
            .and_then(|d| type_units.get(d))
            .and_then(|u| u.clone())
    });
    let start = match t.get("start") {
        None => None,
        Some(s) => Some(match base_type {
            BaseType::Real => Start::Real(
                s.trim()
                    .parse()
                    .map_err(|e| anyhow!("variable {name:?}: start=\"{s}\": {e}"))?,
            ),
            BaseType::Integer | BaseType::Enumeration => Start::Integer(
                s.trim()
                    .parse()
                    .map_err(|e| anyhow!("variable {name:?}: start=\"{s}\": {e}"))?,
            ),
            BaseType::Boolean => Start::Boolean(parse_bool(s.trim(), "start").map_err(ctx)?),
            BaseType::String => Start::String(s.clone()),
        }),
    };
    Ok(ScalarVariable {
        description: sv.get("description").cloned(),
        derivative: num(t, "derivative").map_err(ctx)?,
        name,
        value_reference,
        causality,
        variability,
        initial,
        base_type,
        declared_type,
        unit,
        start,
    })
}

/// The FMI 2.0 checks (§2.2.7 table of legal causality × variability, initial and start rules).
fn check(md: &mut ModelDescription) -> Result<()> {
    use Causality as C;
    use Variability as V;
    let id = &md.co_simulation.model_identifier;
    // FMI 2.0 §2.2.1: a C identifier (it prefixes the function names and names the binary);
    // anything else, such as "../x", could point the loader outside the FMU.
    if id.is_empty()
        || id.starts_with(|c: char| c.is_ascii_digit())
        || !id.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
    {
        bail!("modelIdentifier {id:?} is not a C identifier");
    }
    let n = md.variables.len();
    for (i, v) in md.variables.iter().enumerate() {
        if md.by_name.insert(v.name.clone(), i).is_some() {
            bail!("variable name {:?} appears twice", v.name);
        }
        let legal = match v.causality {
            C::Parameter | C::CalculatedParameter => matches!(v.variability, V::Fixed | V::Tunable),
            C::Input => matches!(v.variability, V::Discrete | V::Continuous),
            C::Output => matches!(v.variability, V::Constant | V::Discrete | V::Continuous),
            C::Local => true,
            C::Independent => v.variability == V::Continuous,
        };
        if !legal {
            bail!(
                "variable {:?}: causality {} with variability {} is not allowed by FMI 2.0",
                v.name,
                json_name(&v.causality),
                json_name(&v.variability)
            );
        }
        if v.variability == V::Continuous && v.base_type != BaseType::Real {
            bail!(
                "variable {:?}: only Real variables can be continuous",
                v.name
            );
        }
        let needs_start = matches!(v.causality, C::Parameter | C::Input)
            || v.variability == V::Constant
            || v.initial == Some(Initial::Exact)
            || v.initial == Some(Initial::Approx);
        if needs_start && v.start.is_none() {
            bail!("variable {:?}: a start value is required", v.name);
        }
        if v.causality == C::Parameter
            && matches!(v.initial, Some(Initial::Calculated | Initial::Approx))
        {
            bail!(
                "variable {:?}: a parameter must have initial=\"exact\"",
                v.name
            );
        }
        if matches!(v.causality, C::Input | C::Independent) && v.initial.is_some() {
            bail!(
                "variable {:?}: initial is not allowed for an {:?}",
                v.name,
                v.causality
            );
        }
        if let Some(d) = v.derivative
            && (d == 0 || d > n)
        {
            bail!("variable {:?}: derivative=\"{d}\" is out of range", v.name);
        }
    }
    let structure = &md.model_structure;
    for (what, list) in [
        ("Outputs", &structure.outputs),
        ("Derivatives", &structure.derivatives),
        ("InitialUnknowns", &structure.initial_unknowns),
    ] {
        for u in list {
            if u.index == 0 || u.index > n {
                bail!(
                    "ModelStructure/{what}: index {} is out of range 1..={n}",
                    u.index
                );
            }
            for &d in u.dependencies.iter().flatten() {
                if d == 0 || d > n {
                    bail!(
                        "ModelStructure/{what}: dependency {d} of index {} is out of range",
                        u.index
                    );
                }
            }
        }
    }
    for u in &structure.outputs {
        if md.variables[u.index - 1].causality != C::Output {
            bail!(
                "ModelStructure/Outputs lists {:?}, which is not an output",
                md.variables[u.index - 1].name
            );
        }
    }
    Ok(())
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A minimal valid description of a gain y = k u.
    pub(crate) const GAIN: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="gain" guid="{123}" generationTool="hand">
  <CoSimulation modelIdentifier="gain" canGetAndSetFMUstate="true" canInterpolateInputs="false"/>
  <UnitDefinitions><Unit name="N"><BaseUnit kg="1" m="1" s="-2"/></Unit></UnitDefinitions>
  <TypeDefinitions><SimpleType name="Force"><Real quantity="Force" unit="N"/></SimpleType></TypeDefinitions>
  <DefaultExperiment startTime="0" stopTime="2.5" stepSize="0.01"/>
  <ModelVariables>
    <ScalarVariable name="k" valueReference="0" causality="parameter" variability="fixed"><Real start="2"/></ScalarVariable>
    <ScalarVariable name="u" valueReference="1" causality="input"><Real declaredType="Force" start="0"/></ScalarVariable>
    <ScalarVariable name="y" valueReference="2" causality="output"><Real unit="N"/></ScalarVariable>
    <ScalarVariable name="s[1].z" valueReference="3" causality="output"><Real/></ScalarVariable>
    <ScalarVariable name="n" valueReference="0" causality="parameter" variability="fixed"><Integer start="3"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs><Unknown index="3" dependencies="2"/><Unknown index="4" dependencies=""/></Outputs>
  </ModelStructure>
</fmiModelDescription>"#;

    #[test]
    fn parses_a_valid_description() {
        let md = parse(GAIN).unwrap();
        assert_eq!(md.guid, "{123}");
        assert_eq!(md.co_simulation.model_identifier, "gain");
        assert!(md.co_simulation.can_get_and_set_fmu_state);
        assert_eq!(md.variables.len(), 5);
        let u = md.variable("u").unwrap();
        assert_eq!(u.causality, Causality::Input);
        assert_eq!(u.unit.as_deref(), Some("N"), "unit from the declared type");
        assert_eq!(md.variable("k").unwrap().start, Some(Start::Real(2.0)));
        assert_eq!(md.variable("n").unwrap().base_type, BaseType::Integer);
        assert_eq!(md.default_experiment.as_ref().unwrap().stop_time, Some(2.5));
        let y = md.index_of("y").unwrap();
        let s = md.index_of("s[1].z").unwrap();
        assert!(md.output_depends_on(y, md.index_of("u").unwrap()));
        assert!(!md.output_depends_on(s, md.index_of("u").unwrap()));
    }

    fn err(text: &str) -> String {
        format!("{:#}", parse(text).unwrap_err())
    }

    #[test]
    fn rejects_hostile_and_broken_documents() {
        let laughs = r#"<?xml version="1.0"?>
<!DOCTYPE lolz [<!ENTITY lol "lol"><!ENTITY lol2 "&lol;&lol;&lol;&lol;">]>
<fmiModelDescription fmiVersion="2.0" modelName="&lol2;" guid="x"><CoSimulation modelIdentifier="a"/></fmiModelDescription>"#;
        assert!(
            err(laughs).contains("document type declaration"),
            "{}",
            err(laughs)
        );
        assert!(err("garbage <<<>").contains("XML") || err("garbage <<<>").contains("root"));
        assert!(
            err("<a><b></a>").contains("not well-formed") || err("<a><b></a>").contains("root")
        );
        let v3 = GAIN.replace("fmiVersion=\"2.0\"", "fmiVersion=\"3.0\"");
        assert!(err(&v3).contains("only FMI 2.0"));
        let me = GAIN.replace(
            r#"<CoSimulation modelIdentifier="gain" canGetAndSetFMUstate="true" canInterpolateInputs="false"/>"#,
            r#"<ModelExchange modelIdentifier="gain"/>"#,
        );
        assert!(err(&me).contains("no <CoSimulation>"));
        let bad_causality = GAIN.replace(
            r#"causality="parameter" variability="fixed"><Real start="2"/>"#,
            r#"causality="parameter" variability="continuous"><Real start="2"/>"#,
        );
        assert!(
            err(&bad_causality).contains("not allowed"),
            "{}",
            err(&bad_causality)
        );
        let no_start = GAIN.replace(r#"<Real declaredType="Force" start="0"/>"#, r#"<Real/>"#);
        assert!(err(&no_start).contains("start value is required"));
        let bad_index = GAIN.replace(
            r#"<Unknown index="3" dependencies="2"/>"#,
            r#"<Unknown index="9"/>"#,
        );
        assert!(err(&bad_index).contains("out of range"));
        let climbing = GAIN.replace(
            "modelIdentifier=\"gain\"",
            "modelIdentifier=\"../../tmp/x\"",
        );
        assert!(
            err(&climbing).contains("not a C identifier"),
            "{}",
            err(&climbing)
        );
        let undefined = GAIN.replace("modelName=\"gain\"", "modelName=\"&foo;\"");
        assert!(!err(&undefined).is_empty());
    }

    #[test]
    fn error_lines_are_the_lines_of_the_elements() {
        let broken = GAIN.replace(r#"<Real start="2"/>"#, r#"<Real start="two"/>"#);
        let line = GAIN.lines().position(|l| l.contains("name=\"k\"")).unwrap() + 1;
        assert!(
            err(&broken).starts_with(&format!("line {line}: ")),
            "{}",
            err(&broken)
        );
        let untyped = GAIN.replace(
            r#"<ScalarVariable name="y" valueReference="2" causality="output"><Real unit="N"/></ScalarVariable>"#,
            "\n\n<ScalarVariable name=\"y\" valueReference=\"2\" causality=\"output\"/>",
        );
        let line = untyped
            .lines()
            .position(|l| l.contains("name=\"y\""))
            .unwrap()
            + 1;
        assert!(
            err(&untyped).starts_with(&format!("line {line}: ScalarVariable \"y\"")),
            "{}",
            err(&untyped)
        );
    }

    /// The parse time of the fastest of three runs.
    /// This thread's CPU time, s: unlike wall time it does not grow while other processes or
    /// the other tests of this binary hold the cores.
    fn thread_cpu_time() -> f64 {
        let mut ts = libc::timespec {
            tv_sec: 0,
            tv_nsec: 0,
        };
        // SAFETY: `ts` is a valid, writable timespec.
        let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
        assert_eq!(rc, 0, "clock_gettime(CLOCK_THREAD_CPUTIME_ID)");
        ts.tv_sec as f64 + 1e-9 * ts.tv_nsec as f64
    }

    fn parse_time(text: &str) -> f64 {
        (0..5)
            .map(|_| {
                let t0 = thread_cpu_time();
                let md = parse(text).unwrap();
                let dt = thread_cpu_time() - t0;
                assert!(!md.variables.is_empty());
                dt
            })
            .fold(f64::INFINITY, f64::min)
    }

    /// Linear, not quadratic, in the number of variables and in the blank lines between them
    /// (each element's line number used to be counted from the start of the file: 5k/40k
    /// variables took 1.0/49 s). The time of 8× the input must stay below 24× the time of 1×
    /// (linear: 8×; quadratic: 64×) — a ratio of the fastest of five runs each in this
    /// thread's CPU time, so a busy machine cannot fake or hide it — and 40 000 variables must
    /// parse in under 2 s of CPU (measured ≈ 0.1 s, docs/bench-import.md). Absolute speed is the
    /// benchmark's business
    /// (benches/import.rs); this is the guard against the quadratic coming back.
    #[test]
    fn parse_time_is_linear_in_the_size() {
        let small = crate::testing::model_description_xml(5_000, 0);
        let big = crate::testing::model_description_xml(40_000, 0);
        assert_eq!(parse(&big).unwrap().variables.len(), 40_000);
        let (t1, t8) = (parse_time(&small), parse_time(&big));
        assert!(t8 / t1 < 24.0, "5k: {t1:.4} s, 40k: {t8:.4} s");
        assert!(t8 < 2.0, "40 000 variables took {t8:.3} s");
        // 300 variables with 1.2 MB / 9.8 MB of newlines between them (248 MiB hung past 60 s).
        let small = crate::testing::model_description_xml(300, 1 << 20 >> 8);
        let big = crate::testing::model_description_xml(300, 1 << 23 >> 8);
        let (t1, t8) = (parse_time(&small), parse_time(&big));
        assert!(t8 / t1 < 24.0, "1 MiB: {t1:.4} s, 8 MiB: {t8:.4} s");
    }
}
