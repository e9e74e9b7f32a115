//! `crosswind sweep` as a plan of independent tasks on cosim's sweep engine
//! (`cosim::sweep::engine`), so that it runs on one machine or as a Slurm array job:
//!
//! - every grid case (× Monte-Carlo sample) is one task;
//! - every bisection chain (one point of the other grid axes × index × sample) is one task, its
//!   runs made one after the other inside it (each step depends on the one before, so they never
//!   wait on a queue).
//!
//! A task writes its record to `<output>/tasks/<task>.json` (a grid case also its case files in
//! `<output>/cases/`, as before); the merge reads them back in plan order and writes the same
//! tables and plots as a local run. docs/sweep.md describes the modes, docs/cluster.md a cluster.

use crate::critical::Critical;
use crate::sweep::{Case, CaseResult, CriticalResult, FIRST_INDEX, Sweep, case_id};
use anyhow::{Result, anyhow};
use cosim::sweep::engine::{self, Fnv1a, Store};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// What a task computes.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum Kind {
    /// One grid case (one sample of a grid point).
    Case,
    /// One critical-speed search: its bisection runs in sequence.
    Chain,
}

/// One task of the plan (a line of `plan.jsonl`).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Task {
    /// Position in the plan (the Slurm array index).
    pub index: usize,
    /// Stable name: a hash of the kind, the parameters and the index searched.
    pub task: String,
    /// Case or chain.
    pub kind: Kind,
    /// A case's parameters; for a chain those of every step except the bisected axis.
    pub parameters: Case,
    /// The Monte-Carlo sample (1-based), when the sweep has seeds.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sample: Option<u64>,
    /// A chain's index ([`FIRST_INDEX`]: the first of any kind to exceed).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub key: Option<String>,
    /// What its result must have been computed with to be reused: the sweep's fingerprint,
    /// for a chain also the search's axis, range and tolerance.
    pub fingerprint: String,
}

/// How a task ended.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum TaskStatus {
    /// Has a result (a chain whose search failed has one too: status `Failed` in critical.csv).
    Ok,
    /// A grid case whose run left no usable history.
    Failed,
}

/// The record of a task, `<output>/tasks/<task>.json`.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct TaskRecord {
    /// The task as planned.
    #[serde(flatten)]
    pub task: Task,
    /// How it ended.
    pub status: TaskStatus,
    /// Why it failed.
    #[serde(default)]
    pub error: Option<String>,
    /// Wall time of the task, s (a reused case: that of its run).
    pub wall_time: f64,
    /// A chain's outcome.
    #[serde(default)]
    pub critical: Option<Critical>,
}

/// What the merge found, in plan order.
#[derive(Debug, Default)]
pub struct Collected {
    /// Tasks in the plan.
    pub total: usize,
    /// The finished grid cases.
    pub grid: Vec<CaseResult>,
    /// The finished searches, ordered by point, index and sample.
    pub critical: Vec<CriticalResult>,
    /// Failed tasks: (index, name, error).
    pub failed: Vec<(usize, String, String)>,
    /// Tasks without a result of this fingerprint: (index, name, why).
    pub missing: Vec<(usize, String, String)>,
}

/// The runs of a bisection on [lo, hi] to `tol`, at most: both ends, then one per halving.
pub fn chain_runs(lo: f64, hi: f64, tol: f64) -> usize {
    let (mut a, mut n) = (lo, 2);
    while hi - a > tol && n < 200 {
        a = 0.5 * (a + hi);
        n += 1;
    }
    n
}

impl Task {
    /// The name in reports: a case by its parameters, a chain by its task name and index.
    pub fn label(&self) -> String {
        match self.kind {
            Kind::Case => case_id(&self.parameters),
            Kind::Chain => format!(
                "{} ({}, {})",
                self.task,
                case_id(&self.parameters),
                self.key.as_deref().unwrap_or(FIRST_INDEX)
            ),
        }
    }
}

impl Sweep {
    /// Where the task records go.
    pub fn task_store(&self) -> Store {
        Store::new(self.out.join("tasks"))
    }

    /// The plan: every grid case (each sample), then every bisection chain (point × sample ×
    /// index), in the order a local run takes them. The same spec always gives the same plan.
    pub fn tasks(&self) -> Result<Vec<Task>> {
        let mut tasks = Vec::new();
        let mut push = |kind: Kind, parameters: Case, sample, key: Option<String>, fp: &str| {
            let mut name = Fnv1a::new();
            name.eat(serde_json::to_string(&(kind, &parameters, &key))?.as_bytes());
            let prefix = match kind {
                Kind::Case => "case",
                Kind::Chain => "chain",
            };
            tasks.push(Task {
                index: tasks.len(),
                task: format!("{prefix}-{}", name.hex()),
                kind,
                parameters,
                sample,
                key,
                fingerprint: fp.to_string(),
            });
            anyhow::Ok(())
        };
        for p in self.grid_cases()? {
            for (k, c) in self.samples_of(&p) {
                push(Kind::Case, c, k, None, &self.fingerprint)?;
            }
        }
        let Some(crit) = &self.spec.critical else {
            return Ok(tasks);
        };
        // A chain's result depends on the search as well as on its runs.
        let mut fp = Fnv1a::new();
        fp.eat(self.fingerprint.as_bytes());
        fp.eat(
            serde_json::to_string(&(&crit.axis.targets, crit.lo, crit.hi, crit.tolerance))?
                .as_bytes(),
        );
        let chain_fp = fp.hex();
        let mut points = self.grid_cases()?;
        for p in &mut points {
            for t in &crit.axis.targets {
                p.remove(t);
            }
        }
        points.dedup();
        let keys: Vec<String> = if crit.indices.is_empty() {
            vec![FIRST_INDEX.to_string()]
        } else {
            crit.indices.clone()
        };
        for p in &points {
            for (k, c) in self.samples_of(p) {
                for key in &keys {
                    push(Kind::Chain, c.clone(), k, Some(key.clone()), &chain_fp)?;
                }
            }
        }
        Ok(tasks)
    }

    /// Writes `<output>/plan.jsonl`, one line per task.
    pub fn write_plan(&self, tasks: &[Task]) -> Result<PathBuf> {
        let path = self.out.join("plan.jsonl");
        engine::write_plan(&path, tasks)?;
        Ok(path)
    }

    /// The record of `task` if one computed with its fingerprint is there; otherwise why not.
    pub fn task_result(&self, task: &Task) -> std::result::Result<TaskRecord, String> {
        let store = self.task_store();
        let r: TaskRecord = store.read(&task.task)?;
        if r.task.fingerprint != task.fingerprint
            || r.task.parameters != task.parameters
            || r.task.key != task.key
        {
            return Err(format!(
                "{} was computed with another system, FMU, program or search (fingerprint {}, now {})",
                store.path(&task.task).display(),
                r.task.fingerprint,
                task.fingerprint
            ));
        }
        Ok(r)
    }

    /// Runs `task` (a grid case reuses its finished case files, a chain its finished record)
    /// and writes its record. Returns the record and whether it was reused.
    pub fn run_task(&self, task: &Task) -> Result<(TaskRecord, bool)> {
        let started = std::time::Instant::now();
        let record = |status, error, critical| TaskRecord {
            task: task.clone(),
            status,
            error,
            wall_time: started.elapsed().as_secs_f64(),
            critical,
        };
        let r = match task.kind {
            Kind::Case => {
                if let Some(c) = self.cached(&task.parameters) {
                    if let Ok(r) = self.task_result(task)
                        && r.status == TaskStatus::Ok
                    {
                        return Ok((r, true));
                    }
                    // Run by a chain that needed the same case: its record is written now.
                    let mut r = record(TaskStatus::Ok, None, None);
                    r.wall_time = c.seconds;
                    self.task_store().write(&task.task, &r)?;
                    return Ok((r, true));
                }
                // A failed case runs again: it leaves no case file (as in a local run).
                match self.run_case(&task.parameters) {
                    Ok(_) => record(TaskStatus::Ok, None, None),
                    // Stopped by a signal: no record, the task runs again on resume.
                    Err(e) if crate::sweep::interrupted(&e) => return Err(e),
                    Err(e) => record(
                        TaskStatus::Failed,
                        Some(format!("{}: {e:#}", case_id(&task.parameters))),
                        None,
                    ),
                }
            }
            Kind::Chain => {
                if let Ok(r) = self.task_result(task)
                    && r.critical.is_some()
                {
                    return Ok((r, true));
                }
                let key = task.key.as_deref().filter(|k| *k != FIRST_INDEX);
                let c = self.run_chain(&task.parameters, key)?;
                record(TaskStatus::Ok, None, Some(c))
            }
        };
        self.task_store().write(&task.task, &r)?;
        Ok((r, false))
    }

    /// Task `index` of the plan.
    pub fn task(&self, tasks: &[Task], index: usize) -> Result<Task> {
        tasks.get(index).cloned().ok_or_else(|| {
            anyhow!(
                "--case {index}: the plan of {} has {} tasks (0 to {})",
                self.file.display(),
                tasks.len(),
                tasks.len().saturating_sub(1)
            )
        })
    }

    /// Runs `tasks` in parallel (`jobs` of the spec at a time) with a progress bar; a failed
    /// task is recorded, not fatal to the others. Errors are those of writing a record.
    pub fn run_tasks(&self, tasks: &[Task], progress: bool, what: &str) -> Result<()> {
        let bar = engine::progress_bar(tasks.len() as u64, progress, what);
        let written = engine::run_parallel(self.jobs(), tasks, &bar, |t| self.run_task(t))?;
        bar.finish_and_clear();
        written.into_iter().try_for_each(|r| r.map(|_| ()))
    }

    /// Reads every task's result back, in plan order: the grid cases, the searches, and what
    /// failed or is missing.
    pub fn collect(&self, tasks: &[Task]) -> Collected {
        let mut c = Collected {
            total: tasks.len(),
            ..Collected::default()
        };
        let seed_targets = self.seed_spec().map(|s| s.targets()).unwrap_or_default();
        for t in tasks {
            match t.kind {
                Kind::Case => {
                    if let Some(r) = self.cached(&t.parameters) {
                        c.grid.push(r);
                        continue;
                    }
                    match self.task_result(t) {
                        Ok(r) if r.status == TaskStatus::Failed => {
                            c.failed
                                .push((t.index, t.label(), r.error.unwrap_or_default()));
                        }
                        Ok(_) => c.missing.push((
                            t.index,
                            t.label(),
                            "its case file is gone or was computed with another build".into(),
                        )),
                        Err(why) => c.missing.push((t.index, t.label(), why)),
                    }
                }
                Kind::Chain => match self.task_result(t) {
                    Ok(TaskRecord {
                        critical: Some(critical),
                        ..
                    }) => c.critical.push(CriticalResult {
                        point: self.point_of(&t.parameters),
                        key: t.key.clone().unwrap_or_else(|| FIRST_INDEX.to_string()),
                        sample: t.sample,
                        seeds: seed_targets
                            .iter()
                            .filter_map(|s| t.parameters.get(s).map(|v| (s.clone(), *v as i32)))
                            .collect(),
                        critical,
                    }),
                    Ok(r) => c
                        .failed
                        .push((t.index, t.label(), r.error.unwrap_or_default())),
                    Err(why) => c.missing.push((t.index, t.label(), why)),
                },
            }
        }
        c.critical.sort_by(|a, b| {
            a.point
                .partial_cmp(&b.point)
                .unwrap_or(std::cmp::Ordering::Equal)
                .then(a.key.cmp(&b.key))
                .then(a.sample.cmp(&b.sample))
        });
        c
    }

    /// A task's time limit can be estimated from: the longest case run before in the output
    /// folder (any fingerprint: a rebuilt program runs about as long) times the runs of the
    /// longest task (a full bisection chain, if the sweep has one). Returns seconds and how.
    pub fn measured_task_time(&self) -> Option<(f64, String)> {
        let case = Store::new(self.out.join("cases"))
            .all::<CaseResult>()
            .into_iter()
            .map(|r| r.seconds)
            .reduce(f64::max)?;
        Some(match &self.spec.critical {
            None => (case, format!("the longest case run before ({case:.2} s)")),
            Some(c) => {
                let n = chain_runs(c.lo, c.hi, c.tolerance);
                (
                    case * n as f64,
                    format!(
                        "the longest case run before ({case:.2} s) × {n} runs of a bisection chain"
                    ),
                )
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_chain_makes_both_ends_and_one_run_per_halving() {
        // 40 → 20 → 10 → 5: three halvings until the bracket is within 5.
        assert_eq!(chain_runs(0.0, 40.0, 5.0), 5);
        assert_eq!(chain_runs(0.0, 40.0, 40.0), 2);
        assert_eq!(chain_runs(5.0, 35.0, 0.5), 2 + 6);
        // A search that brackets its speed makes exactly that many runs.
        let r =
            crate::critical::bisect(|u| Ok((u > 19.8).then(|| "q".to_string())), 5.0, 35.0, 0.5)
                .unwrap();
        assert_eq!(r.evaluations, chain_runs(5.0, 35.0, 0.5));
    }
}
