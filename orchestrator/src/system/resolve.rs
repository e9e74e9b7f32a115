//! The steps of [`System::from_spec`](super::System::from_spec), one per part of the
//! description, each checking its own part once: the instances (FMUs opened, parameters), the
//! connections, the master settings (with the order), the result file and the recorded
//! variables. Checks that [`Settings::validate`] makes are left to it.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use anyhow::{Result, bail};

use super::names::{Side, expand, pair_variables, split_name};
use super::spec::{
    ConnectionSpec, FmuSpec, InitializationSpec, IterationSpec, MasterSpec, OnDivergence,
    OutputSpec, ParamValue, Sweep, SystemFile,
};
use super::{Overrides, convert, err_at};
use crate::fmu::{Fmu, OpenOptions};
use crate::master::{
    Algorithm, Connection, InitializationSettings, InputMode, IterationSettings, Kind, Record,
    Settings,
};
use crate::model_description::{BaseType, Causality, ScalarVariable};

/// Where the steps report and resolve relative paths: the description file and the
/// command-line overrides.
pub(super) struct Resolver<'a> {
    file: &'a Path,
    base: PathBuf,
    overrides: &'a Overrides,
}

/// The opened instances, in the order units are indexed by.
pub(super) struct Instances {
    pub names: Vec<String>,
    pub fmus: Vec<Fmu>,
    /// What the run reads, each with a label for messages.
    pub inputs: Vec<(String, PathBuf)>,
    index: HashMap<String, usize>,
}

impl<'a> Resolver<'a> {
    pub fn new(file: &'a Path, overrides: &'a Overrides) -> Self {
        let base = file.parent().unwrap_or(Path::new(".")).to_path_buf();
        Resolver {
            file,
            base,
            overrides,
        }
    }

    /// A path of the description: relative ones are relative to its folder.
    fn path(&self, p: &str) -> PathBuf {
        let p = Path::new(p);
        if p.is_absolute() {
            p.to_path_buf()
        } else {
            self.base.join(p)
        }
    }

    fn err(&self, jp: &str, what: impl std::fmt::Display) -> anyhow::Error {
        err_at(self.file, jp, what)
    }

    /// Opens the FMU of every instance (once per file) and checks its parameters. Each instance
    /// is opened and checked before the next is opened, so the first broken one is the one
    /// reported.
    pub fn instances(&self, spec: &SystemFile, set_vrs: &mut SetVrs) -> Result<Instances> {
        if spec.fmus.is_empty() {
            return Err(self.err("fmus", "no FMU instances"));
        }
        let mut inst = Instances {
            names: Vec::new(),
            fmus: Vec::new(),
            inputs: vec![(
                "the system description".to_string(),
                self.file.to_path_buf(),
            )],
            index: HashMap::new(),
        };
        for p in &self.overrides.preload {
            inst.inputs
                .push(("the preloaded library".to_string(), p.clone()));
        }
        let mut opened: HashMap<PathBuf, Fmu> = HashMap::new();
        for (name, f) in &spec.fmus {
            let jp = format!("fmus.{name}");
            if name.is_empty() || name.contains('.') {
                return Err(self.err(&jp, "an instance name must be non-empty and contain no dot"));
            }
            let fmu = self.open(name, f, &mut opened, &mut inst.inputs)?;
            self.check_parameters(&jp, f, &fmu, inst.names.len(), set_vrs)?;
            inst.index.insert(name.clone(), inst.names.len());
            inst.names.push(name.clone());
            inst.fmus.push(fmu);
        }
        Ok(inst)
    }

    /// The FMU of instance `name`: opened, or the one already opened from the same file.
    fn open(
        &self,
        name: &str,
        f: &FmuSpec,
        opened: &mut HashMap<PathBuf, Fmu>,
        inputs: &mut Vec<(String, PathBuf)>,
    ) -> Result<Fmu> {
        let jp = format!("fmus.{name}");
        let path = self.path(&f.path);
        inputs.push((format!("the FMU of instance {name}"), path.clone()));
        for p in &f.preload {
            inputs.push((format!("the library preloaded for {name}"), self.path(p)));
        }
        let key = path.canonicalize().unwrap_or(path.clone());
        if let Some(fmu) = opened.get(&key) {
            if fmu
                .md
                .co_simulation
                .can_be_instantiated_only_once_per_process
            {
                return Err(self.err(
                    &jp,
                    format!(
                        "{} may be instantiated only once per process (canBeInstantiatedOnlyOncePerProcess)",
                        f.path
                    ),
                ));
            }
            return Ok(fmu.clone());
        }
        let mut preload: Vec<PathBuf> = f.preload.iter().map(|p| self.path(p)).collect();
        preload.extend(self.overrides.preload.iter().cloned());
        let options = OpenOptions {
            preload,
            no_auto_python: false,
            echo: (!self.overrides.quiet_fmu_log).then_some(crate::fmi::Fmi2Status::Warning),
        };
        let fmu = Fmu::open(&path, &options)
            .map_err(|e| self.err(&format!("{jp}.path"), format!("{e:#}")))?;
        opened.insert(key, fmu.clone());
        Ok(fmu)
    }

    /// Every parameter of instance `unit` names a settable variable of its FMU and fits its
    /// type.
    fn check_parameters(
        &self,
        jp: &str,
        f: &FmuSpec,
        fmu: &Fmu,
        unit: usize,
        set_vrs: &mut SetVrs,
    ) -> Result<()> {
        for (pname, value) in &f.parameters {
            let pp = format!("{jp}.parameters.{pname}");
            let v = fmu
                .md
                .variable(pname)
                .ok_or_else(|| self.err(&pp, format!("{} has no variable {pname:?}", f.path)))?;
            check_settable(v).map_err(|e| self.err(&pp, e))?;
            convert(v, value).map_err(|e| self.err(&pp, e))?;
            note_set(set_vrs, unit, v, &pp).map_err(|e| self.err(&pp, e))?;
        }
        Ok(())
    }

    /// Writes each system-level parameter into its targets' instance `parameters`, after
    /// checking that every target pattern matches a settable variable of a known instance, fits
    /// its type and unit, and is not also set by the instance itself or by another system
    /// parameter: the one value then reaches every target, and a typo is an error.
    pub fn system_parameters(
        &self,
        spec: &mut SystemFile,
        inst: &Instances,
        set_vrs: &mut SetVrs,
    ) -> Result<()> {
        // Which system parameter set each (instance, variable), for the conflict messages.
        let mut by: HashMap<(usize, String), String> = HashMap::new();
        let mut add: Vec<(String, String, ParamValue)> = Vec::new();
        for (pname, p) in &spec.parameters {
            let jp = format!("parameters.{pname}");
            if pname.is_empty() || pname.contains('.') {
                return Err(self.err(
                    &jp,
                    "a system parameter's name must be non-empty and contain no dot",
                ));
            }
            if p.targets.is_empty() {
                return Err(self.err(&format!("{jp}.targets"), "no targets"));
            }
            for (k, target) in p.targets.iter().enumerate() {
                let tp = format!("{jp}.targets[{k}]");
                let (unit, pattern) = self.lookup(inst, &tp, target)?;
                let fmu = &inst.fmus[unit];
                let matched = expand(&fmu.md, &pattern);
                if matched.is_empty() {
                    return Err(self.err(
                        &tp,
                        format!(
                            "{} has no variable matching {pattern:?}",
                            fmu.path.display()
                        ),
                    ));
                }
                let iname = &inst.names[unit];
                for (_, v) in matched {
                    let at = format!("{tp} ({iname}.{})", v.name);
                    check_settable(v).map_err(|e| self.err(&at, e))?;
                    convert(v, &p.value).map_err(|e| self.err(&at, e))?;
                    if let (Some(want), Some(has)) = (&p.unit, &v.unit)
                        && want != has
                    {
                        return Err(self.err(
                            &at,
                            format!(
                                "the parameter is in {want:?} but {iname}.{} is in {has:?}",
                                v.name
                            ),
                        ));
                    }
                    if spec.fmus[iname].parameters.contains_key(&v.name) {
                        return Err(self.err(
                            &at,
                            format!(
                                "{iname}.{} is also set by fmus.{iname}.parameters.{}: set it in one place",
                                v.name, v.name
                            ),
                        ));
                    }
                    if let Some(other) = by.insert((unit, v.name.clone()), pname.clone()) {
                        return Err(self.err(
                            &at,
                            format!("{iname}.{} is also a target of parameters.{other}", v.name),
                        ));
                    }
                    note_set(set_vrs, unit, v, &at).map_err(|e| self.err(&at, e))?;
                    add.push((iname.clone(), v.name.clone(), p.value.clone()));
                }
            }
        }
        for (iname, var, value) in add {
            spec.fmus
                .get_mut(&iname)
                .expect("a looked-up instance")
                .parameters
                .insert(var, value);
        }
        Ok(())
    }

    /// `<instance>.<variable>` at JSON path `jp`: the instance's index and the variable part.
    fn lookup(&self, inst: &Instances, jp: &str, s: &str) -> Result<(usize, String)> {
        let (name, var) = split_name(s).ok_or_else(|| {
            self.err(
                jp,
                format!("{s:?} is not of the form <instance>.<variable>"),
            )
        })?;
        let &i = inst
            .index
            .get(name)
            .ok_or_else(|| self.err(jp, format!("no instance {name:?} in fmus")))?;
        Ok((i, var.to_string()))
    }

    /// The connections with their patterns expanded; unit mismatches go to `warnings`.
    pub fn connections(
        &self,
        specs: &[ConnectionSpec],
        inst: &Instances,
        set_vrs: &mut SetVrs,
        warnings: &mut Vec<String>,
    ) -> Result<Vec<Connection>> {
        let mut connections = Vec::new();
        // Checked here rather than by the master, so the message can name both connections.
        let mut targets: HashMap<(usize, u32), usize> = HashMap::new();
        for (ci, c) in specs.iter().enumerate() {
            let jp = format!("connections[{ci}]");
            let (fi, fvar) = self.lookup(inst, &format!("{jp}.from"), &c.from)?;
            let (ti, tvar) = self.lookup(inst, &format!("{jp}.to"), &c.to)?;
            let pairs = pair_variables(&inst.fmus[fi].md, &fvar, &inst.fmus[ti].md, &tvar)
                .map_err(|(side, what)| {
                    let (path, who) = match side {
                        Side::From => (format!("{jp}.from"), &inst.names[fi]),
                        Side::To => (format!("{jp}.to"), &inst.names[ti]),
                        Side::Both => (jp.clone(), &inst.names[fi]),
                    };
                    let what = if side == Side::Both {
                        what
                    } else {
                        format!("{who} {what}")
                    };
                    self.err(&path, what)
                })?;
            for (fv, tv) in pairs {
                let fname = format!("{}.{}", inst.names[fi], fv.name);
                let tname = format!("{}.{}", inst.names[ti], tv.name);
                let kind = self.connectable(&jp, fv, &fname, tv, &tname)?;
                if let (Some(a), Some(b)) = (&fv.unit, &tv.unit)
                    && a != b
                {
                    warnings.push(format!(
                        "{}: {jp}: unit mismatch: {fname} is in {a}, {tname} in {b}",
                        self.file.display()
                    ));
                }
                note_set(set_vrs, ti, tv, &format!("{jp}.to"))
                    .map_err(|e| self.err(&format!("{jp}.to"), e))?;
                if let Some(prev) = targets.insert((ti, tv.value_reference), ci) {
                    return Err(self.err(
                        &format!("{jp}.to"),
                        format!("{tname} is already the target of connections[{prev}]"),
                    ));
                }
                connections.push(Connection {
                    from: (fi, fv.value_reference, fv.name.clone()),
                    to: (ti, tv.value_reference, tv.name.clone()),
                    kind,
                });
            }
        }
        Ok(connections)
    }

    /// How `fv` → `tv` (connection `jp`) is exchanged, if it can be: causalities and types.
    fn connectable(
        &self,
        jp: &str,
        fv: &ScalarVariable,
        fname: &str,
        tv: &ScalarVariable,
        tname: &str,
    ) -> Result<Kind> {
        if !matches!(
            fv.causality,
            Causality::Output | Causality::CalculatedParameter
        ) {
            return Err(self.err(
                &format!("{jp}.from"),
                format!(
                    "{fname} has causality {}, not output or calculatedParameter",
                    causality_name(fv.causality)
                ),
            ));
        }
        if tv.causality != Causality::Input {
            return Err(self.err(
                &format!("{jp}.to"),
                format!(
                    "{tname} has causality {}, not input",
                    causality_name(tv.causality)
                ),
            ));
        }
        if fv.base_type != tv.base_type {
            return Err(self.err(
                jp,
                format!(
                    "{fname} is {:?} but {tname} is {:?}",
                    fv.base_type, tv.base_type
                ),
            ));
        }
        kind_of(fv.base_type).ok_or_else(|| {
            self.err(
                jp,
                format!(
                    "{fname}: String connections are not supported (Real, Integer, \
                     Enumeration and Boolean are)"
                ),
            )
        })
    }

    /// The master settings: the spec's values over the defaults of [`IterationSettings`] and
    /// [`InitializationSettings`], the command-line overrides over both, checked by
    /// [`Settings::validate`] (its field named as the user gave it) and against what the FMUs
    /// can do.
    pub fn settings(&self, m: &MasterSpec, inst: &Instances) -> Result<Settings> {
        let step = self.overrides.step.unwrap_or(m.step);
        let stop =
            self.overrides.stop.or(m.stop).ok_or_else(|| {
                self.err("master.stop", "no stop time (give master.stop or --stop)")
            })?;
        let order = match &m.order {
            None => None,
            Some(names) => Some(self.order(names, inst)?),
        };
        let it = m.iteration.clone().unwrap_or_default();
        let accelerate = match &it.accelerate {
            None => None,
            Some(names) => Some(self.accelerate(names, inst)?),
        };
        let iteration = iteration_settings(&it, accelerate);
        let settings = Settings {
            algorithm: m.algorithm,
            start: m.start.unwrap_or(0.0),
            stop,
            step,
            inputs: m.inputs.unwrap_or(InputMode::Constant),
            order,
            // The initial coupling shares the limits of the iteration; its acceleration stays
            // IQN-ILS whatever the steps use (plain rounds diverge on stiff static loops) unless
            // `master.initialization` says otherwise.
            initialization: initialization_settings(
                &it,
                iteration.tolerance,
                iteration.relative_tolerance,
                &m.initialization.clone().unwrap_or_default(),
            ),
            iteration,
            threads: m.threads,
            on_discard: m.on_discard.unwrap_or_default(),
        };
        settings.validate().map_err(|(field, what)| {
            let field = match field {
                "master.stop" if self.overrides.stop.is_some() => "--stop",
                "master.step" if self.overrides.step.is_some() => "--step",
                f => f,
            };
            self.err(field, what)
        })?;
        if settings.algorithm == Algorithm::Iterative {
            for (name, f) in inst.names.iter().zip(&inst.fmus) {
                if !f.md.co_simulation.can_get_and_set_fmu_state {
                    return Err(self.err(
                        &format!("fmus.{name}"),
                        "this FMU cannot get and set its state (canGetAndSetFMUstate=false), which master.algorithm \"iterative\" needs",
                    ));
                }
            }
        }
        Ok(settings)
    }

    /// `master.order`: every instance exactly once.
    fn order(&self, names: &[String], inst: &Instances) -> Result<Vec<usize>> {
        let o = self.instance_list("master.order", names, inst)?;
        if o.len() != inst.names.len() {
            return Err(self.err("master.order", "must list every instance exactly once"));
        }
        Ok(o)
    }

    /// `master.iteration.accelerate`: known instances, each once (an empty list is left to
    /// [`Settings::validate`]).
    fn accelerate(&self, names: &[String], inst: &Instances) -> Result<Vec<usize>> {
        self.instance_list("master.iteration.accelerate", names, inst)
    }

    /// The unit indices of a list of instance names at JSON path `field`: each known, each once.
    fn instance_list(&self, field: &str, names: &[String], inst: &Instances) -> Result<Vec<usize>> {
        let mut o = Vec::new();
        for (k, n) in names.iter().enumerate() {
            let jp = format!("{field}[{k}]");
            let &i = inst
                .index
                .get(n.as_str())
                .ok_or_else(|| self.err(&jp, format!("no instance {n:?}")))?;
            if o.contains(&i) {
                return Err(self.err(&jp, format!("{n} is listed twice")));
            }
            o.push(i);
        }
        Ok(o)
    }

    /// The CSV path (refused if the run reads it) and the row interval.
    pub fn output_file(
        &self,
        out: &OutputSpec,
        inputs: &[(String, PathBuf)],
    ) -> Result<(PathBuf, u64)> {
        let output = self
            .overrides
            .output
            .clone()
            .unwrap_or_else(|| match &out.path {
                Some(p) => self.path(p),
                None => self.file.with_extension("csv"),
            });
        let field = if self.overrides.output.is_some() {
            "--output"
        } else {
            "output.path"
        };
        crate::output::check_outputs_are_not_inputs(&output, inputs)
            .map_err(|e| self.err(field, format!("{e:#}")))?;
        let every = out.every.unwrap_or(1);
        if every == 0 {
            return Err(self.err("output.every", "must be at least 1"));
        }
        Ok((output, every))
    }

    /// The recorded variables: `output.variables` expanded, else every output of every FMU
    /// that is not a String.
    pub fn record(&self, out: &OutputSpec, inst: &Instances) -> Result<Vec<Record>> {
        let mut record = Vec::new();
        let Some(vars) = &out.variables else {
            for (i, f) in inst.fmus.iter().enumerate() {
                for v in &f.md.variables {
                    if v.causality == Causality::Output
                        && let Some(kind) = kind_of(v.base_type)
                    {
                        record.push((
                            i,
                            v.value_reference,
                            format!("{}.{}", inst.names[i], v.name),
                            kind,
                        ));
                    }
                }
            }
            return Ok(record);
        };
        for (k, s) in vars.iter().enumerate() {
            let jp = format!("output.variables[{k}]");
            let (i, var) = self.lookup(inst, &jp, s)?;
            let found = expand(&inst.fmus[i].md, &var);
            if found.is_empty() {
                return Err(self.err(
                    &jp,
                    format!("{} has no variable matching {var:?}", inst.names[i]),
                ));
            }
            for (_, v) in found {
                let Some(kind) = kind_of(v.base_type) else {
                    return Err(self.err(
                        &jp,
                        format!(
                            "{}: String variables cannot be recorded (Real, Integer, \
                             Enumeration and Boolean can)",
                            v.name
                        ),
                    ));
                };
                record.push((
                    i,
                    v.value_reference,
                    format!("{}.{}", inst.names[i], v.name),
                    kind,
                ));
            }
        }
        Ok(record)
    }
}

/// The iterative scheme's settings: the spec's values over [`IterationSettings::default`], with
/// `accelerate` resolved to unit indices. The default relative limit holds only when neither
/// limit is given: one given limit alone is the whole criterion.
fn iteration_settings(it: &IterationSpec, accelerate: Option<Vec<usize>>) -> IterationSettings {
    let d = IterationSettings::default();
    let (tolerance, relative_tolerance) = match (it.tolerance, it.relative_tolerance) {
        (None, None) => (d.tolerance, d.relative_tolerance),
        other => other,
    };
    IterationSettings {
        max: it.max.unwrap_or(d.max),
        tolerance,
        relative_tolerance,
        acceleration: it.acceleration.unwrap_or(d.acceleration),
        relaxation: it.relaxation.unwrap_or(d.relaxation),
        reuse: it.reuse.unwrap_or(d.reuse),
        columns: it.columns.unwrap_or(d.columns),
        filter: it.filter.unwrap_or(d.filter),
        predictor: it.predictor.unwrap_or(d.predictor),
        accelerate,
        fail_on_divergence: it.on_divergence == Some(OnDivergence::Error),
        serial: it.scheme == Some(Sweep::Serial),
    }
}

/// The initial coupling's settings from the iteration's (`it`, with its resolved limits
/// `tolerance`, `relative_tolerance`) and the explicit `init` block.
pub(super) fn initialization_settings(
    it: &IterationSpec,
    tolerance: Option<f64>,
    relative_tolerance: Option<f64>,
    init: &InitializationSpec,
) -> InitializationSettings {
    let d = InitializationSettings::default();
    let on_div = init.on_divergence.or(it.on_divergence);
    InitializationSettings {
        acceleration: init.acceleration.unwrap_or(d.acceleration),
        relaxation: init.relaxation.unwrap_or(d.relaxation),
        max: init.max.or(it.max).unwrap_or(d.max),
        tolerance: init.tolerance.or(tolerance),
        relative_tolerance: init.relative_tolerance.or(relative_tolerance),
        filter: init.filter.unwrap_or(d.filter),
        fail_on_divergence: on_div == Some(OnDivergence::Error),
    }
}

/// Per (instance, type class, value reference): the name of the variable the system sets there
/// and the JSON path that sets it.
pub(super) type SetVrs = HashMap<(usize, Option<Kind>, u32), (String, String)>;

/// Records that the system sets `v` on instance `unit` (from JSON path `at`); refuses a second
/// variable with the same value reference and type, which the FMU would take for the first.
fn note_set(set: &mut SetVrs, unit: usize, v: &ScalarVariable, at: &str) -> Result<()> {
    let key = (unit, kind_of(v.base_type), v.value_reference);
    match set.get(&key) {
        Some((name, prev_at)) if *name != v.name => bail!(
            "{} and {name} share valueReference {} ({:?}), so the FMU cannot tell them apart; \
             both are set ({prev_at} and {at}) and one value would land in the other variable",
            v.name,
            v.value_reference,
            v.base_type
        ),
        Some(_) => Ok(()),
        None => {
            set.insert(key, (v.name.clone(), at.to_string()));
            Ok(())
        }
    }
}

/// How the master exchanges a variable of this base type (Enumerations travel as Integers);
/// `None` for String.
fn kind_of(t: BaseType) -> Option<Kind> {
    match t {
        BaseType::Real => Some(Kind::Real),
        BaseType::Integer | BaseType::Enumeration => Some(Kind::Integer),
        BaseType::Boolean => Some(Kind::Boolean),
        BaseType::String => None,
    }
}

/// The FMI spelling of a causality.
fn causality_name(c: Causality) -> &'static str {
    match c {
        Causality::Parameter => "parameter",
        Causality::CalculatedParameter => "calculatedParameter",
        Causality::Input => "input",
        Causality::Output => "output",
        Causality::Local => "local",
        Causality::Independent => "independent",
    }
}

fn check_settable(v: &ScalarVariable) -> Result<()> {
    use crate::model_description::{Initial, Variability};
    let ok = match v.causality {
        Causality::Parameter | Causality::Input => true,
        Causality::CalculatedParameter | Causality::Independent => false,
        _ => {
            v.variability != Variability::Constant
                && matches!(v.initial, Some(Initial::Exact | Initial::Approx))
        }
    };
    if ok {
        Ok(())
    } else {
        bail!(
            "{} ({:?}, {:?}) cannot be set: only parameters, inputs and variables with an exact or approximate start value can",
            v.name,
            v.causality,
            v.variability
        )
    }
}
