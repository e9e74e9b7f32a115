//! The JSON system description (docs/cosim.md, docs/system.schema.json) and building a master
//! from it. Unknown fields are rejected; every error names the file, the JSON path and what is
//! wrong.
//!
//! - `spec`: the JSON types and [`parse`];
//! - `names`: `<instance>.<variable>` names and `[*]` patterns;
//! - `resolve`: the steps of [`System::from_spec`], one per part of the description.

mod names;
mod resolve;
mod spec;

use std::path::{Path, PathBuf};

use anyhow::{Result, anyhow, bail};
use serde::Serialize;

pub use names::{Side, match_pattern, pair_variables, split_name};
use resolve::{Resolver, SetVrs};
pub use spec::{
    ConnectionSpec, FmuSpec, InitializationSpec, IterationSpec, MasterSpec, OnDivergence,
    OutputSpec, ParamValue, Sweep, SystemFile, SystemParameter, parse,
};

use crate::fmu::{Fmu, Instance};
use crate::master::{Connection, Master, Record, Settings, Slave};
use crate::model_description::{BaseType, ScalarVariable};

/// Command-line overrides.
#[derive(Debug, Clone, Default)]
pub struct Overrides {
    /// Stop time, s.
    pub stop: Option<f64>,
    /// Macro step, s.
    pub step: Option<f64>,
    /// CSV path.
    pub output: Option<PathBuf>,
    /// Extra libraries to preload globally.
    pub preload: Vec<PathBuf>,
    /// Do not echo the FMUs' log messages to stderr (they are still kept for error reports and
    /// the sidecar); for callers that report a run's end themselves, such as sweeps.
    pub quiet_fmu_log: bool,
}

/// A resolved connection with names for reports.
#[derive(Debug, Clone, Serialize)]
pub struct ResolvedConnection {
    /// `<instance>.<variable>`.
    pub from: String,
    /// `<instance>.<variable>`.
    pub to: String,
}

/// A loaded, checked system, ready to instantiate.
#[derive(Debug)]
pub struct System {
    /// The JSON file.
    pub file: PathBuf,
    /// Its parsed content.
    pub spec: SystemFile,
    /// Instance names in order (units are indexed by this order).
    pub instances: Vec<String>,
    /// The FMU of each instance.
    pub fmus: Vec<Fmu>,
    /// Connections (patterns expanded).
    pub connections: Vec<Connection>,
    /// Recorded variables (unit, vr, full name, base type).
    pub record: Vec<Record>,
    /// Master settings after overrides, checked by [`System::from_spec`];
    /// [`System::instantiate`] does not check them again, so a change must keep them valid
    /// ([`Settings::validate`]).
    pub settings: Settings,
    /// CSV path.
    pub output: PathBuf,
    /// Write every n-th step.
    pub every: u64,
    /// Warnings found while checking (units).
    pub warnings: Vec<String>,
    /// What the run reads, each with a label for messages: the description, the FMUs, the
    /// preloaded libraries. No output may be one of them.
    pub inputs: Vec<(String, PathBuf)>,
}

fn err_at(file: &Path, path: &str, what: impl std::fmt::Display) -> anyhow::Error {
    anyhow!("{}: {path}: {what}", file.display())
}

impl System {
    /// Reads `file`, opens every FMU and checks parameters, connections and settings.
    pub fn load(file: &Path, overrides: &Overrides) -> Result<System> {
        let text = std::fs::read_to_string(file)
            .map_err(|e| anyhow!("cannot read {}: {e}", file.display()))?;
        let spec = parse(file, &text)?;
        System::from_spec(file, spec, overrides)
    }

    /// As [`System::load`] from an already parsed description.
    pub fn from_spec(file: &Path, spec: SystemFile, overrides: &Overrides) -> Result<System> {
        let cx = Resolver::new(file, overrides);
        // The variables set on each instance by (type, value reference), by parameters and
        // connections alike: two names sharing one would make the later value silently
        // overwrite the earlier one.
        let mut set_vrs = SetVrs::new();
        let mut spec = spec;
        let inst = cx.instances(&spec, &mut set_vrs)?;
        cx.system_parameters(&mut spec, &inst, &mut set_vrs)?;
        let mut warnings = Vec::new();
        let connections = cx.connections(&spec.connections, &inst, &mut set_vrs, &mut warnings)?;
        let settings = cx.settings(&spec.master, &inst)?;
        let out = spec.output.clone().unwrap_or_default();
        let (output, every) = cx.output_file(&out, &inst.inputs)?;
        let record = cx.record(&out, &inst)?;
        Ok(System {
            file: file.to_path_buf(),
            spec,
            instances: inst.names,
            fmus: inst.fmus,
            connections,
            record,
            settings,
            output,
            every,
            warnings,
            inputs: inst.inputs,
        })
    }

    /// Instantiates every FMU, sets the parameters and builds the master (not yet initialized).
    pub fn instantiate(&self) -> Result<Master> {
        self.instantiate_with(|_, _, _| Ok(None))
    }

    /// The parameters of instance `unit` as [`System::instantiate`] sets them: one per entry of
    /// the JSON's `parameters` (sorted by name), converted to the type its variable has in the
    /// FMU's model description.
    pub fn parameters(&self, unit: usize) -> Result<Vec<ParameterSetting>> {
        let name = &self.instances[unit];
        let fmu = &self.fmus[unit];
        self.spec.fmus[name]
            .parameters
            .iter()
            .map(|(pname, value)| {
                let v = fmu
                    .md
                    .variable(pname)
                    .ok_or_else(|| anyhow!("{name}: no variable {pname}"))?;
                Ok(ParameterSetting {
                    name: pname.clone(),
                    value_reference: v.value_reference,
                    value: convert(v, value)?,
                })
            })
            .collect()
    }

    /// As [`System::instantiate`], with some instances replaced: `replace(name, fmu,
    /// parameters)` is asked for each instance in order and may return its own [`Slave`] (e.g.
    /// a [`crate::inprocess::InProcess`] twin of the FMU) with `parameters` already applied;
    /// `None` instantiates the FMU as usual. Connections, recorded variables, order and
    /// settings are the system's, so a replacement must have the FMU's value references.
    pub fn instantiate_with(
        &self,
        mut replace: impl FnMut(&str, &Fmu, &[ParameterSetting]) -> Result<Option<Box<dyn Slave>>>,
    ) -> Result<Master> {
        let mut slaves: Vec<Box<dyn Slave>> = Vec::new();
        for (i, name) in self.instances.iter().enumerate() {
            let fmu = &self.fmus[i];
            let parameters = self.parameters(i)?;
            if let Some(slave) = replace(name, fmu, &parameters)? {
                if slave.name() != name {
                    bail!(
                        "the replacement of instance {name} is called {}",
                        slave.name()
                    );
                }
                crate::master::check_capabilities(&self.settings, slave.as_ref())?;
                slaves.push(slave);
                continue;
            }
            slaves.push(Box::new(instantiate_in_process(fmu, name, &parameters)?));
        }
        // from_spec has checked the connections, the order and the settings against the FMUs;
        // only a replacement can lack what the scheme needs.
        Master::assemble(
            slaves,
            self.connections.clone(),
            self.record.clone(),
            self.settings.clone(),
        )
    }

    /// Connections with full names, for reports.
    pub fn connection_names(&self) -> Vec<ResolvedConnection> {
        self.connections
            .iter()
            .map(|c| ResolvedConnection {
                from: format!("{}.{}", self.instances[c.from.0], c.from.2),
                to: format!("{}.{}", self.instances[c.to.0], c.to.2),
            })
            .collect()
    }
}

/// A parameter value converted to the type of its variable in the model description.
#[derive(Debug, Clone, PartialEq)]
pub enum TypedValue {
    /// Real.
    Real(f64),
    /// Integer or Enumeration.
    Integer(i32),
    /// Boolean.
    Boolean(bool),
    /// String.
    String(String),
}

/// One parameter as [`System::instantiate`] sets it, after `fmi2Instantiate` and before
/// `fmi2SetupExperiment`, one set call per parameter.
#[derive(Debug, Clone, PartialEq)]
pub struct ParameterSetting {
    /// Variable name.
    pub name: String,
    /// Its value reference in the FMU.
    pub value_reference: u32,
    /// The value (units of the variable).
    pub value: TypedValue,
}

fn convert(v: &ScalarVariable, value: &ParamValue) -> Result<TypedValue> {
    Ok(match (v.base_type, value) {
        (BaseType::Real, ParamValue::Number(x)) => TypedValue::Real(*x),
        (BaseType::Integer | BaseType::Enumeration, ParamValue::Number(x)) => {
            if x.fract() != 0.0 || x.abs() > i32::MAX as f64 {
                bail!("{} is an Integer; {x} is not a 32-bit integer", v.name);
            }
            TypedValue::Integer(*x as i32)
        }
        (BaseType::Boolean, ParamValue::Bool(b)) => TypedValue::Boolean(*b),
        (BaseType::String, ParamValue::String(s)) => TypedValue::String(s.clone()),
        (t, other) => bail!(
            "{} is of type {t:?}; the value {other:?} does not fit",
            v.name
        ),
    })
}

/// An instance of `fmu` in the master's process named `name`, with `parameters` set: what
/// [`System::instantiate`] makes of each instance.
pub fn instantiate_in_process(
    fmu: &Fmu,
    name: &str,
    parameters: &[ParameterSetting],
) -> Result<Instance> {
    let mut inst = fmu.instantiate(name)?;
    for p in parameters {
        let vr = [p.value_reference];
        match &p.value {
            TypedValue::Real(x) => inst.set_real(&vr, &[*x])?,
            TypedValue::Integer(x) => inst.set_integer(&vr, &[*x])?,
            TypedValue::Boolean(x) => inst.set_boolean(&vr, &[*x])?,
            TypedValue::String(x) => inst.set_string(&vr, &[x.as_str()])?,
        }
    }
    Ok(inst)
}

#[cfg(test)]
mod tests {
    use super::resolve::initialization_settings;
    use super::*;
    use crate::master::{AccelerationKind, InputMode};
    use crate::model_description::ModelDescription;

    #[test]
    fn unknown_fields_and_wrong_types_name_the_path() {
        let f = Path::new("sys.json");
        let e = parse(
            f,
            r#"{"fmus": {}, "master": {"algorithm": "jacobi", "step": 0.1, "stepp": 1}}"#,
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.starts_with("sys.json: master.stepp: unknown field `stepp`"),
            "{e}"
        );
        let e = parse(
            f,
            r#"{"fmus": {"a": {"path": 3}}, "master": {"algorithm": "jacobi", "step": 0.1}}"#,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("fmus.a.path"), "{e}");
        let e = parse(
            f,
            r#"{"fmus": {}, "master": {"algorithm": "newton", "step": 0.1}}"#,
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("master.algorithm") && e.contains("newton"),
            "{e}"
        );
        let e = parse(f, r#"{"fmus": {}, "master": {"algorithm": "iterative", "step": 0.1, "iteration": {"acceleration": "iqn-ils", "omega": 1}}}"#)
            .unwrap_err()
            .to_string();
        assert!(e.contains("master.iteration") && e.contains("omega"), "{e}");
        let e = parse(f, r#"{"fmus": {"a": {"path": "x"}, "a": {"path": "y"}}, "master": {"algorithm": "jacobi", "step": 0.1}}"#)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("fmus") && e.contains("\"a\" is given twice"),
            "{e}"
        );
        let e = parse(f, r#"{"fmus": {"a": {"path": "x", "parameters": {"k": 1, "k": 2}}}, "master": {"algorithm": "jacobi", "step": 0.1}}"#)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("fmus.a.parameters") && e.contains("\"k\" is given twice"),
            "{e}"
        );
    }

    #[test]
    fn the_initialization_block_overrides_its_defaults_only() {
        let it = IterationSpec {
            max: Some(20),
            on_divergence: Some(OnDivergence::Error),
            ..IterationSpec::default()
        };
        let plain = initialization_settings(&it, None, Some(1e-8), &InitializationSpec::default());
        assert_eq!(plain.acceleration, AccelerationKind::IqnIls);
        assert_eq!((plain.max, plain.relative_tolerance), (20, Some(1e-8)));
        assert!(plain.fail_on_divergence && plain.relaxation == 1.0 && plain.filter == 1e-6);
        let s = parse(
            Path::new("x.json"),
            r#"{"fmus": {}, "master": {"algorithm": "jacobi", "step": 0.1,
                "initialization": {"acceleration": "aitken", "relaxation": 0.4, "max": 7,
                                   "relative_tolerance": 1e-12, "on_divergence": "warn"}}}"#,
        )
        .unwrap();
        let init = s.master.initialization.unwrap();
        let set = initialization_settings(&it, None, Some(1e-8), &init);
        assert_eq!(set.acceleration, AccelerationKind::Aitken);
        assert_eq!((set.relaxation, set.max), (0.4, 7));
        assert_eq!(set.relative_tolerance, Some(1e-12));
        assert!(!set.fail_on_divergence);
        let e = parse(
            Path::new("x.json"),
            r#"{"fmus": {}, "master": {"algorithm": "jacobi", "step": 0.1,
                "initialization": {"rounds": 3}}}"#,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("rounds"), "{e}");
    }

    #[test]
    fn parses_a_full_description() {
        let s = parse(
            Path::new("x.json"),
            r#"{"fmus": {"A": {"path": "o.fmu", "parameters": {"m": 1.5, "on": true, "name": "x"}}},
                "connections": [{"from": "A.y[*].z", "to": "B.u[*].z"}],
                "master": {"algorithm": "iterative", "step": 1e-3, "stop": 1, "inputs": "linear",
                           "iteration": {"max": 20, "tolerance": 1e-9, "relative_tolerance": 1e-8,
                                         "acceleration": "aitken", "relaxation": 0.3}},
                "output": {"path": "r.csv", "variables": ["A.x"], "every": 10}}"#,
        )
        .unwrap();
        assert_eq!(s.fmus["A"].parameters["m"], ParamValue::Number(1.5));
        assert_eq!(s.fmus["A"].parameters["on"], ParamValue::Bool(true));
        assert_eq!(s.master.inputs, Some(InputMode::Linear));
        assert_eq!(
            s.master.iteration.unwrap().acceleration,
            Some(AccelerationKind::Aitken)
        );
    }

    fn md_with(names: &[&str], causality: &str) -> ModelDescription {
        let mut vars = String::new();
        for (i, n) in names.iter().enumerate() {
            let start = if causality == "input" {
                " start=\"0\""
            } else {
                ""
            };
            vars.push_str(&format!(
                r#"<ScalarVariable name="{n}" valueReference="{i}" causality="{causality}"><Real{start}/></ScalarVariable>"#
            ));
        }
        crate::model_description::parse(&format!(
            r#"<fmiModelDescription fmiVersion="2.0" modelName="m" guid="g"><CoSimulation modelIdentifier="m"/><ModelVariables>{vars}</ModelVariables></fmiModelDescription>"#
        ))
        .unwrap()
    }

    #[test]
    fn pattern_connections_pair_by_index_and_reject_unequal_sets() {
        let track = md_with(
            &[
                "fastener[1].Fz",
                "fastener[2].Fz",
                "fastener[10].Fz",
                "fastener[2].Fy",
            ],
            "output",
        );
        let bridge = md_with(
            &["fastener[10].Fz", "fastener[1].Fz", "fastener[2].Fz"],
            "input",
        );
        let pairs = pair_variables(&track, "fastener[*].Fz", &bridge, "fastener[*].Fz").unwrap();
        let names: Vec<(&str, &str)> = pairs
            .iter()
            .map(|(a, b)| (a.name.as_str(), b.name.as_str()))
            .collect();
        assert_eq!(
            names,
            vec![
                ("fastener[1].Fz", "fastener[1].Fz"),
                ("fastener[2].Fz", "fastener[2].Fz"),
                ("fastener[10].Fz", "fastener[10].Fz")
            ]
        );
        let short = md_with(&["fastener[1].Fz", "fastener[2].Fz"], "input");
        let (side, e) =
            pair_variables(&track, "fastener[*].Fz", &short, "fastener[*].Fz").unwrap_err();
        assert_eq!(side, Side::Both);
        assert!(
            e.contains("1 indices only on the from side, 0 only on the to side"),
            "{e}"
        );
        let (side, _) =
            pair_variables(&track, "fastener[*].Fz", &short, "fastener[1].Fz").unwrap_err();
        assert_eq!(side, Side::Both);
        let (side, e) =
            pair_variables(&track, "fastener[*].Mx", &short, "fastener[*].Fz").unwrap_err();
        assert_eq!(side, Side::From);
        assert!(e.contains("has no variable matching"), "{e}");
        assert_eq!(
            pair_variables(&track, "fastener[2].Fy", &short, "fastener[2].Fz")
                .unwrap()
                .len(),
            1
        );
    }

    #[test]
    fn names_and_patterns() {
        assert_eq!(
            split_name("track.fastener[3].Fz"),
            Some(("track", "fastener[3].Fz"))
        );
        assert_eq!(split_name("nodot"), None);
        assert_eq!(
            match_pattern("fastener[*].Fz", "fastener[12].Fz"),
            Some(vec![12])
        );
        assert_eq!(match_pattern("fastener[*].Fz", "fastener[12].Fy"), None);
        assert_eq!(match_pattern("fastener[*].Fz", "fastener[].Fz"), None);
        assert_eq!(
            match_pattern("pier[*].node[*].Fy", "pier[2].node[10].Fy"),
            Some(vec![2, 10])
        );
        assert_eq!(match_pattern("x", "x"), Some(vec![]));
    }
}
