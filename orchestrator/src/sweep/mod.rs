//! Parameter sweeps of any system: a grid (and seeds) of FMU parameters, each case run to its
//! stop time with the statistics of chosen outputs computed in memory, one JSON file per case,
//! resumable by fingerprint, in parallel on one machine or as a Slurm array job.
//!
//! - [`spec`]: the sweep file and its axes;
//! - [`stats`]: the per-output statistics;
//! - [`slurm`]: the batch scripts of an array job and its merge;
//! - [`engine`]: what any sweep built on this crate reuses (hashes, the results folder of
//!   atomically written files, the plan file, the job pool and progress bar).
//!
//! docs/sweeps.md describes the format and the files.

pub mod engine;
pub mod slurm;
pub mod spec;
pub mod stats;

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, anyhow};
use serde::{Deserialize, Serialize};

use crate::model_description::Causality;
use crate::system::{OutputSpec, Overrides, ParamValue, System, SystemFile, split_name};
use engine::Fnv1a;
use engine::{remove_stale_parts, write_atomic};
use spec::{Axis, Output, SweepSpec, field_err};
use stats::Accumulator;

/// A loaded, checked sweep.
#[derive(Debug)]
pub struct Sweep {
    /// The sweep file.
    pub file: PathBuf,
    /// Its content.
    pub spec: SweepSpec,
    /// The system file, resolved.
    pub system_file: PathBuf,
    /// The system as parsed; every case starts from it.
    pub base: SystemFile,
    axes: Vec<Axis>,
    /// The outputs and their statistics.
    pub outputs: Vec<Output>,
    /// Hash of everything a case result depends on besides its parameters ([`fingerprint`]).
    pub fingerprint: String,
    /// The cases, in plan order.
    pub cases: Vec<Case>,
    /// FMUs that allow one instance per process force one case at a time.
    single_instance: bool,
}

/// One case of the plan.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Case {
    /// Position in the plan (the Slurm array index).
    pub index: usize,
    /// Stable name: a hash of the parameters, so that a grown grid keeps its finished cases.
    pub case: String,
    /// The value of each axis (the sample number for seeds), in axis order.
    pub axes: Vec<(String, f64)>,
    /// Every parameter set, `<instance>.<variable>` and value.
    pub parameters: Vec<(String, f64)>,
    /// The master seed of each seeded axis.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub master_seeds: Vec<(String, u64)>,
    /// What a finished case must have been computed with to be reused.
    pub fingerprint: String,
}

/// How a case ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Status {
    /// Ran to its stop time, every step converged.
    Ok,
    /// Ran to its stop time, but steps or the initial coupling did not converge: statistics
    /// kept, counted as failed.
    NotConverged,
    /// Stopped by an error (FMU error, divergence, bad parameter): no statistics.
    Failed,
}

impl Status {
    /// The status as grid.csv writes it.
    pub fn name(self) -> &'static str {
        match self {
            Status::Ok => "ok",
            Status::NotConverged => "not-converged",
            Status::Failed => "failed",
        }
    }
}

/// The result file of one case, DIR/cases/<case>.json.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CaseRecord {
    /// The case as planned.
    #[serde(flatten)]
    pub case: Case,
    /// How it ended.
    pub status: Status,
    /// Why it failed or did not converge.
    pub error: Option<String>,
    /// `<variable>.<stat>` and value (None: no sample in the window, or the case failed).
    pub statistics: Vec<(String, Option<f64>)>,
    /// Macro steps taken.
    pub steps: u64,
    /// Steps that did not converge.
    pub not_converged: u64,
    /// Wall time of the case, s (for the time limit of a Slurm job).
    pub wall_time: f64,
    /// The program that ran it.
    pub cosim: String,
}

/// What a local run or a merge found.
#[derive(Debug, Default)]
pub struct Summary {
    /// Cases in the plan.
    pub total: usize,
    /// Cases run now.
    pub done: usize,
    /// Finished cases reused.
    pub reused: usize,
    /// Cases with a result of this fingerprint (after the run).
    pub finished: usize,
    /// Failed or not converged: (index, case, error).
    pub failed: Vec<(usize, String, String)>,
    /// Not finished with this fingerprint: (index, case, why).
    pub missing: Vec<(usize, String, String)>,
}

impl Summary {
    /// The report of a run: counts, then one line per failed or missing case.
    pub fn run_report(&self) -> String {
        format!(
            "{} cases: {} done, {} reused, {} failed{}",
            self.total,
            self.done,
            self.reused,
            self.failed.len(),
            self.details()
        )
    }

    /// The report of a merge.
    pub fn merge_report(&self) -> String {
        format!(
            "{} cases: {} finished ({} failed), {} missing{}",
            self.total,
            self.finished,
            self.failed.len(),
            self.missing.len(),
            self.details()
        )
    }

    fn details(&self) -> String {
        use std::fmt::Write as _;
        let mut f = String::new();
        for (i, c, e) in &self.failed {
            let _ = write!(f, "\n  failed  case {i} ({c}): {e}");
        }
        for (i, c, e) in &self.missing {
            let _ = write!(f, "\n  missing case {i} ({c}): {e}");
        }
        f
    }
}

/// FNV-1a of the system as parsed, the sweep's run settings and outputs, the running program
/// (the master is compiled into it) and the bytes of every FMU: a finished case is reused only
/// if all of them are unchanged, so rebuilding an FMU or the program, or editing the system,
/// reruns the cases instead of mixing results of two builds.
fn fingerprint(
    base: &SystemFile,
    spec: &SweepSpec,
    outputs: &[Output],
    sys: &System,
) -> Result<String> {
    let mut h = Fnv1a::new();
    h.eat(serde_json::to_string(base)?.as_bytes());
    h.eat(serde_json::to_string(&(&spec.stop, &spec.step, outputs))?.as_bytes());
    let exe = std::env::current_exe().context("cannot find the running program")?;
    h.eat(&std::fs::read(&exe).with_context(|| format!("cannot read {}", exe.display()))?);
    for (name, f) in sys.instances.iter().zip(&sys.fmus) {
        let bytes = std::fs::read(&f.path)
            .with_context(|| format!("instance {name}: cannot read {}", f.path.display()))?;
        h.eat(&bytes);
    }
    Ok(h.hex())
}

impl Sweep {
    /// Reads and checks a sweep file, its system and the FMUs' variables, and plans the cases.
    pub fn load(file: &Path) -> Result<Sweep> {
        let text = std::fs::read_to_string(file)
            .map_err(|e| anyhow!("cannot read {}: {e}", file.display()))?;
        let spec = spec::parse(file, &text)?;
        let outputs = spec.resolved_outputs(file)?;
        let axes = spec.resolved_axes(file)?;
        let system_file = spec.system_path(file);
        let sys_text = std::fs::read_to_string(&system_file).map_err(|e| {
            field_err(
                file,
                "system",
                format!("cannot read {}: {e}", system_file.display()),
            )
        })?;
        let base = crate::system::parse(&system_file, &sys_text)?;
        for (i, a) in axes.iter().enumerate() {
            for (j, t) in a.targets.iter().enumerate() {
                if !t.contains('.') {
                    if !base.parameters.contains_key(t) {
                        return Err(field_err(
                            file,
                            &format!("axes[{i}].targets[{j}]"),
                            format!("no system parameter {t:?} in {}", system_file.display()),
                        ));
                    }
                    continue;
                }
                let (inst, _) = split_name(t).unwrap_or_default();
                if !base.fmus.contains_key(inst) {
                    return Err(field_err(
                        file,
                        &format!("axes[{i}].targets[{j}]"),
                        format!("no instance {inst:?} in {}", system_file.display()),
                    ));
                }
            }
        }
        let sys = System::from_spec(
            &system_file,
            with_outputs(&base, &outputs),
            &overrides(&spec),
        )
        .with_context(|| format!("{}: system", file.display()))?;
        for (i, a) in axes.iter().enumerate() {
            for (j, t) in a.targets.iter().enumerate() {
                check_target(&sys, t, a.seeded)
                    .map_err(|e| field_err(file, &format!("axes[{i}].targets[{j}]"), e))?;
            }
        }
        let single_instance = sys
            .fmus
            .iter()
            .any(|f| f.md.co_simulation.can_be_instantiated_only_once_per_process);
        let fingerprint = fingerprint(&base, &spec, &outputs, &sys)?;
        let cases = plan(&axes, &fingerprint);
        Ok(Sweep {
            file: file.to_path_buf(),
            spec,
            system_file,
            base,
            axes,
            outputs,
            fingerprint,
            cases,
            single_instance,
        })
    }

    /// The grid.csv column names.
    pub fn columns(&self) -> Vec<String> {
        let mut cols = vec!["index".to_string(), "case".to_string()];
        for a in &self.axes {
            cols.push(a.name.clone());
            if a.seeded {
                cols.extend(a.targets.iter().cloned());
            }
        }
        cols.extend(stats::columns(&self.outputs));
        cols.extend(["status".to_string(), "error".to_string()]);
        cols
    }

    /// Writes DIR/plan.jsonl: one line per case with its parameters and fingerprint.
    pub fn write_plan(&self, dir: &Path) -> Result<PathBuf> {
        let mut text = String::new();
        for c in &self.cases {
            text.push_str(&serde_json::to_string(c)?);
            text.push('\n');
        }
        let path = dir.join("plan.jsonl");
        write_atomic(&path, text.as_bytes())?;
        Ok(path)
    }

    /// The finished result of `case` in `dir`, if one with its fingerprint is there; otherwise
    /// why not.
    pub fn finished(&self, dir: &Path, case: &Case) -> std::result::Result<CaseRecord, String> {
        let path = case_path(dir, case);
        let text = match std::fs::read_to_string(&path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Err("not run".into()),
            Err(e) => return Err(format!("cannot read {}: {e}", path.display())),
        };
        let r: CaseRecord = serde_json::from_str(&text)
            .map_err(|e| format!("{} is not a case result: {e}", path.display()))?;
        if r.case.fingerprint != case.fingerprint || r.case.parameters != case.parameters {
            return Err(format!(
                "{} was computed with another system, FMU or program (fingerprint {}, now {})",
                path.display(),
                r.case.fingerprint,
                case.fingerprint
            ));
        }
        Ok(r)
    }

    /// Runs one case (any error is recorded in the result, not returned).
    pub fn run_case(&self, case: &Case) -> CaseRecord {
        let started = Instant::now();
        let mut accs: Vec<Accumulator> = self
            .outputs
            .iter()
            .map(|o| Accumulator::new(o.window))
            .collect();
        let outcome = self.simulate(case, &mut accs);
        let (status, error, steps, not_converged) = match outcome {
            Ok(s) if s.not_converged > 0 => (
                Status::NotConverged,
                Some(format!(
                    "{} of {} steps did not converge: worst residual {:e}, first at t = {} s",
                    s.not_converged,
                    s.steps,
                    s.worst_residual,
                    s.first_not_converged.unwrap_or(f64::NAN)
                )),
                s.steps,
                s.not_converged,
            ),
            Ok(s) if !s.init_converged => (
                Status::NotConverged,
                Some(format!(
                    "the initial coupling did not converge (residual {:e})",
                    s.init_residual
                )),
                s.steps,
                0,
            ),
            Ok(s) => (Status::Ok, None, s.steps, 0),
            Err((e, steps)) => (Status::Failed, Some(one_line(&e)), steps, 0),
        };
        let statistics = self
            .outputs
            .iter()
            .zip(&accs)
            .flat_map(|(o, acc)| {
                o.statistics.iter().map(move |&s| {
                    let v = if status == Status::Failed {
                        None
                    } else {
                        acc.get(s)
                    };
                    (format!("{}.{}", o.variable, s.name()), v)
                })
            })
            .collect();
        CaseRecord {
            case: case.clone(),
            status,
            error,
            statistics,
            steps,
            not_converged,
            wall_time: started.elapsed().as_secs_f64(),
            cosim: env!("CARGO_PKG_VERSION").to_string(),
        }
    }

    /// Loads the case's system, runs it and feeds the accumulators; on error also the steps
    /// taken.
    fn simulate(
        &self,
        case: &Case,
        accs: &mut [Accumulator],
    ) -> std::result::Result<crate::master::Statistics, (anyhow::Error, u64)> {
        let mut spec = with_outputs(&self.base, &self.outputs);
        for (t, v) in &case.parameters {
            if let Some(p) = spec.parameters.get_mut(t) {
                p.value = ParamValue::Number(*v);
                continue;
            }
            let (inst, var) = split_name(t).unwrap_or_default();
            if let Some(f) = spec.fmus.get_mut(inst) {
                f.parameters.insert(var.to_string(), ParamValue::Number(*v));
            }
        }
        let sys = System::from_spec(&self.system_file, spec, &overrides(&self.spec))
            .map_err(|e| (e, 0))?;
        let index: Vec<usize> = self
            .outputs
            .iter()
            .map(|o| {
                sys.record
                    .iter()
                    .position(|r| r.2 == o.variable)
                    .ok_or_else(|| (anyhow!("{} is not recorded", o.variable), 0))
            })
            .collect::<std::result::Result<_, _>>()?;
        let mut master = crate::host::instantiate(&sys).map_err(|e| (e, 0))?;
        let result = master
            .run(|_, t, values| {
                for (acc, &i) in accs.iter_mut().zip(&index) {
                    acc.push(t, values[i]);
                }
                Ok(())
            })
            .and_then(|()| master.terminate());
        let stats = master.statistics();
        match result {
            Ok(()) => Ok(stats),
            Err(e) => Err((
                e.context(format!("stopped at t = {} s", master.time())),
                stats.steps,
            )),
        }
    }

    /// Runs case `index` unless it finished with this fingerprint; writes its result file.
    /// Returns the record and whether it was reused.
    pub fn run_one(
        &self,
        dir: &Path,
        index: usize,
        retry_failed: bool,
    ) -> Result<(CaseRecord, bool)> {
        let case = self.cases.get(index).ok_or_else(|| {
            anyhow!(
                "--case {index}: the plan has {} cases (0 to {})",
                self.cases.len(),
                self.cases.len().saturating_sub(1)
            )
        })?;
        if let Ok(r) = self.finished(dir, case)
            && (r.status == Status::Ok || !retry_failed)
        {
            return Ok((r, true));
        }
        remove_stale_parts(&dir.join("cases"));
        let r = self.run_case(case);
        write_record(dir, &r)?;
        Ok((r, false))
    }

    /// Runs every case not finished with this fingerprint, `jobs` at a time, then writes
    /// DIR/grid.csv. Failed cases are recorded and do not stop the others.
    pub fn run_all(
        &self,
        dir: &Path,
        jobs: usize,
        progress: bool,
        retry_failed: bool,
    ) -> Result<Summary> {
        std::fs::create_dir_all(dir.join("cases"))
            .with_context(|| format!("cannot create {}", dir.join("cases").display()))?;
        remove_stale_parts(dir);
        remove_stale_parts(&dir.join("cases"));
        let todo: Vec<&Case> = self
            .cases
            .iter()
            .filter(|c| match self.finished(dir, c) {
                Ok(r) => retry_failed && r.status != Status::Ok,
                Err(_) => true,
            })
            .collect();
        let jobs = if self.single_instance { 1 } else { jobs.max(1) };
        let bar = engine::progress_bar(todo.len() as u64, progress, "cases");
        let written: Vec<Result<()>> = engine::run_parallel(jobs, &todo, &bar, |c| {
            let r = self.run_case(c);
            if r.status != Status::Ok {
                bar.println(format!(
                    "case {} ({}): {}: {}",
                    c.index,
                    c.case,
                    r.status.name(),
                    r.error.as_deref().unwrap_or("")
                ));
            }
            write_record(dir, &r)
        })?;
        bar.finish_and_clear();
        for w in written {
            w?;
        }
        let mut summary = self.merge(dir)?;
        summary.done = todo.len();
        summary.reused = summary.finished.saturating_sub(summary.done);
        Ok(summary)
    }

    /// Collects DIR/cases/ into DIR/grid.csv (a missing case gets a row with status `missing`)
    /// and reports the failed and missing cases.
    pub fn merge(&self, dir: &Path) -> Result<Summary> {
        let mut summary = Summary {
            total: self.cases.len(),
            ..Summary::default()
        };
        let mut w = csv::Writer::from_writer(Vec::new());
        w.write_record(self.columns())?;
        let stat_cols = stats::columns(&self.outputs);
        let n_stats = stat_cols.len();
        for c in &self.cases {
            let mut row = vec![c.index.to_string(), c.case.clone()];
            for (a, (_, shown)) in self.axes.iter().zip(&c.axes) {
                if a.seeded {
                    row.push(format!("{}", *shown as u64));
                    for t in &a.targets {
                        let v = c.parameters.iter().find(|p| &p.0 == t).map_or(0.0, |p| p.1);
                        row.push(format!("{}", v as i64));
                    }
                } else {
                    row.push(format!("{shown:?}"));
                }
            }
            match self.finished(dir, c) {
                Ok(r) => {
                    summary.finished += 1;
                    // By name: the file's order is not the columns' contract.
                    row.extend(stat_cols.iter().map(|name| {
                        r.statistics
                            .iter()
                            .find(|(n, _)| n == name)
                            .and_then(|(_, v)| *v)
                            .map(|v| format!("{v:?}"))
                            .unwrap_or_default()
                    }));
                    row.push(r.status.name().to_string());
                    row.push(r.error.clone().unwrap_or_default());
                    if r.status != Status::Ok {
                        summary
                            .failed
                            .push((c.index, c.case.clone(), r.error.unwrap_or_default()));
                    }
                }
                Err(why) => {
                    row.extend(std::iter::repeat_n(String::new(), n_stats));
                    row.push("missing".into());
                    row.push(why.clone());
                    summary.missing.push((c.index, c.case.clone(), why));
                }
            }
            w.write_record(&row)?;
        }
        let bytes = w.into_inner().map_err(|e| anyhow!("{e}"))?;
        write_atomic(&dir.join("grid.csv"), &bytes)?;
        Ok(summary)
    }

    /// The longest wall time of a finished case in `dir` (any fingerprint: a rebuilt program
    /// runs about as long), s.
    pub fn measured_case_time(&self, dir: &Path) -> Option<f64> {
        let entries = std::fs::read_dir(dir.join("cases")).ok()?;
        entries
            .filter_map(|e| e.ok())
            .filter(|e| e.path().extension().is_some_and(|x| x == "json"))
            .filter_map(|e| std::fs::read_to_string(e.path()).ok())
            .filter_map(|t| serde_json::from_str::<CaseRecord>(&t).ok())
            .map(|r| r.wall_time)
            .reduce(f64::max)
    }
}

/// The system with the sweep's outputs as its recorded variables (nothing else is recorded, no
/// CSV is written).
fn with_outputs(base: &SystemFile, outputs: &[Output]) -> SystemFile {
    let mut spec = base.clone();
    spec.output = Some(OutputSpec {
        path: None,
        variables: Some(outputs.iter().map(|o| o.variable.clone()).collect()),
        every: Some(1),
    });
    spec
}

fn overrides(spec: &SweepSpec) -> Overrides {
    Overrides {
        stop: spec.stop,
        step: spec.step,
        // The FMUs' messages of a failing case end up in its error; echoing those of many
        // parallel cases would interleave them on the terminal.
        quiet_fmu_log: true,
        ..Overrides::default()
    }
}

/// Checks that `target` is a parameter (an Integer one for a seed) of its instance.
fn check_target(sys: &System, target: &str, seed: bool) -> std::result::Result<(), String> {
    if let Some(p) = sys.spec.parameters.get(target) {
        // A system parameter: the system's resolution checked each of its targets already.
        return p
            .targets
            .iter()
            .filter(|t| !t.contains("[*]"))
            .try_for_each(|t| check_target(sys, t, seed));
    }
    let (inst, var) = split_name(target).unwrap_or_default();
    let k = sys
        .instances
        .iter()
        .position(|n| n == inst)
        .ok_or_else(|| format!("no instance {inst:?}"))?;
    let v = sys.fmus[k]
        .md
        .variables
        .iter()
        .find(|v| v.name == var)
        .ok_or_else(|| format!("{inst} has no variable {var:?}"))?;
    if v.causality != Causality::Parameter {
        return Err(format!(
            "{target} is not a parameter (causality {})",
            crate::model_description::json_name(&v.causality)
        ));
    }
    use crate::model_description::BaseType;
    match v.base_type {
        BaseType::Integer if seed => Ok(()),
        _ if seed => Err(format!(
            "{target}: a seed needs an Integer parameter, not {}",
            crate::model_description::json_name(&v.base_type)
        )),
        BaseType::Real | BaseType::Integer | BaseType::Enumeration => Ok(()),
        b => Err(format!(
            "{target}: a {} parameter cannot be swept over numbers",
            crate::model_description::json_name(&b)
        )),
    }
}

/// The product of the axes, the last varying fastest.
fn plan(axes: &[Axis], fingerprint: &str) -> Vec<Case> {
    let total: usize = axes.iter().map(|a| a.points.len()).product();
    (0..total)
        .map(|index| {
            let mut rest = index;
            let mut pick = vec![0; axes.len()];
            for (k, a) in axes.iter().enumerate().rev() {
                pick[k] = rest % a.points.len();
                rest /= a.points.len();
            }
            let mut axis_values = Vec::new();
            let mut parameters = Vec::new();
            let mut master_seeds = Vec::new();
            for (a, &p) in axes.iter().zip(&pick) {
                let point = &a.points[p];
                axis_values.push((a.name.clone(), point.shown));
                parameters.extend(point.sets.iter().cloned());
                if a.seeded {
                    master_seeds.push((a.name.clone(), a.master_seed));
                }
            }
            let mut id = Fnv1a::new();
            id.eat(
                serde_json::to_string(&parameters)
                    .unwrap_or_default()
                    .as_bytes(),
            );
            let mut fp = Fnv1a::new();
            fp.eat(fingerprint.as_bytes());
            fp.eat(id.hex().as_bytes());
            Case {
                index,
                case: id.hex(),
                axes: axis_values,
                parameters,
                master_seeds,
                fingerprint: fp.hex(),
            }
        })
        .collect()
}

fn case_path(dir: &Path, case: &Case) -> PathBuf {
    dir.join("cases").join(format!("{}.json", case.case))
}

fn write_record(dir: &Path, r: &CaseRecord) -> Result<()> {
    let text = serde_json::to_string_pretty(r)?;
    write_atomic(&case_path(dir, &r.case), text.as_bytes())
}

/// The error chain on one line (for grid.csv and the summary).
fn one_line(e: &anyhow::Error) -> String {
    format!("{e:#}")
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect::<Vec<_>>()
        .join(" | ")
}
