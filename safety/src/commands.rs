//! What the `crosswind` subcommands compute and print: the index tables of one or several
//! runs, the summary of a sweep's grid, the lateral-acceleration study, the quasi-static
//! reference and a sweep's run with its report lines. The binary only parses its arguments and
//! calls these with standard output; they write to any `Write`, so a test can read what a user
//! sees.

use crate::indices::{Evaluation, Limits, Options, evaluate};
use crate::plot::{Chart, Series};
use crate::report::{self, shown};
use crate::results::Table;
use crate::sweep::{CaseResult, Sweep};
use crate::tasks::{Collected, Kind, Task, TaskStatus};
use anyhow::{Context, Result, anyhow};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Reference columns: label → index key → value in display units.
pub type Reference = Vec<(String, std::collections::BTreeMap<String, f64>)>;

/// The indices of one run's CSV against the paper's Table 2, its first `skip` seconds ignored.
pub fn evaluation_of(csv: &Path, vehicle: &str, bridge: &str, skip: f64) -> Result<Evaluation> {
    let t = Table::read(csv).map_err(|e| anyhow!(e))?;
    let s = t.signals(vehicle, bridge).map_err(|e| anyhow!(e))?;
    let opt = Options {
        skip,
        ..Options::default()
    };
    Ok(evaluate(&s, &Limits::default(), &opt))
}

/// Reads reference columns (e.g. examples/paper_table4.json):
/// `{"columns": {"label": {"<index key>": value in the table's units}}}`.
pub fn read_reference(path: &Path) -> Result<Reference> {
    #[derive(serde::Deserialize)]
    struct File {
        columns: std::collections::BTreeMap<String, std::collections::BTreeMap<String, f64>>,
    }
    let text = std::fs::read_to_string(path).map_err(|e| anyhow!("{}: {e}", path.display()))?;
    let f: File = serde_json::from_str(&text).map_err(|e| anyhow!("{}: {e}", path.display()))?;
    Ok(f.columns.into_iter().collect())
}

/// Rows: indices; columns: one run each (`*` over its limit), then the reference, then the limit.
pub fn write_index_table(
    out: &mut dyn Write,
    labels: &[String],
    evals: &[Evaluation],
    reference: &Reference,
) -> Result<()> {
    let Some(first) = evals.first() else {
        return Ok(());
    };
    write!(out, "{:<40} {:>6}", "index", "unit")?;
    for l in labels.iter().chain(reference.iter().map(|r| &r.0)) {
        write!(out, " {:>14}", l)?;
    }
    writeln!(out, " {:>10}", "limit")?;
    for idx in &first.indices {
        let (_, unit) = shown(&idx.key, 0.0, &idx.unit);
        write!(out, "{:<40} {:>6}", idx.name, unit)?;
        for e in evals {
            match e.get(&idx.key) {
                Some(i) => {
                    let (v, _) = shown(&i.key, i.value, &i.unit);
                    let mark = if i.utilisation().is_some_and(|u| u > 1.0) {
                        "*"
                    } else {
                        " "
                    };
                    write!(out, " {v:>13.3}{mark}")?;
                }
                None => write!(out, " {:>14}", "-")?,
            }
        }
        for (_, col) in reference {
            match col.get(&idx.key) {
                Some(v) => write!(out, " {v:>13.3} ")?,
                None => write!(out, " {:>14}", "-")?,
            }
        }
        match idx.limit {
            Some(l) => writeln!(out, " {:>10.3}", shown(&idx.key, l, &idx.unit).0)?,
            None => writeln!(out, " {:>10}", "-")?,
        }
    }
    writeln!(out, "(* exceeds the limit of the paper's Table 2)")?;
    Ok(())
}

/// Rows: indices; columns: grid points as mean ± σ over their samples, then the reference.
pub fn write_summary_table(
    out: &mut dyn Write,
    sw: &Sweep,
    done: &[CaseResult],
    reference: &Reference,
) -> Result<()> {
    let summaries = report::grid_summaries(&sw.spec, done);
    let Some(first) = done.first() else {
        return Ok(());
    };
    let labels: Vec<String> = summaries
        .iter()
        .map(|(p, n, stopped, _)| {
            let l = report::point_label(&sw.spec, p, None);
            if *stopped > 0 {
                format!("{l} (n={n}, {stopped} stopped)")
            } else {
                format!("{l} (n={n})")
            }
        })
        .collect();
    for (i, l) in labels.iter().enumerate() {
        writeln!(out, "[{}] {l}", i + 1)?;
    }
    write!(out, "{:<40} {:>6}", "index", "unit")?;
    for i in 0..labels.len() {
        write!(out, " {:>17}", format!("[{}]", i + 1))?;
    }
    for (l, _) in reference {
        write!(out, " {l:>12}")?;
    }
    writeln!(out, " {:>8}", "limit")?;
    for idx in &first.evaluation.indices {
        let (_, unit) = shown(&idx.key, 0.0, &idx.unit);
        write!(out, "{:<40} {:>6}", idx.name, unit)?;
        for (_, _, _, stats) in &summaries {
            match stats.get(&idx.key) {
                Some(s) => {
                    let (m, _) = shown(&idx.key, s.mean, &idx.unit);
                    let (sd, _) = shown(&idx.key, s.std, &idx.unit);
                    write!(out, " {:>17}", format!("{m:.3} ± {sd:.3}"))?;
                }
                None => write!(out, " {:>17}", "-")?,
            }
        }
        for (_, col) in reference {
            match col.get(&idx.key) {
                Some(v) => write!(out, " {v:>12.3}")?,
                None => write!(out, " {:>12}", "-")?,
            }
        }
        match idx.limit {
            Some(l) => writeln!(out, " {:>8.3}", shown(&idx.key, l, &idx.unit).0)?,
            None => writeln!(out, " {:>8}", "-")?,
        }
    }
    writeln!(
        out,
        "(mean ± sample standard deviation over the seeds of each point)"
    )?;
    Ok(())
}

/// What the car-body lateral acceleration index measures in one run (`crosswind lateral-accel`):
/// the index at the floor points and the mass centre with each low-pass cut-off (0: none)
/// against the peak of F_y/m; with `svg`, a plot of a_y(t) and F_y(t)/m.
pub fn lateral_accel(
    out: &mut dyn Write,
    csv: &Path,
    mass: f64,
    cutoffs: &[f64],
    skip: f64,
    svg: Option<&Path>,
) -> Result<()> {
    let t = Table::read(csv).map_err(|e| anyhow!(e))?;
    let cs: Vec<Option<f64>> = cutoffs
        .iter()
        .map(|&c| if c > 0.0 { Some(c) } else { None })
        .collect();
    let s = crate::accel_study::study(&t, "vehicle", "wind", mass, &cs, skip)
        .map_err(|e| anyhow!(e))?;
    let g = crate::indices::G;
    writeln!(
        out,
        "car-body lateral acceleration of {} (after {skip} s):",
        csv.display()
    )?;
    writeln!(
        out,
        "{:<26} {:>10} {:>10}",
        "signal", "low-pass", "max |a| [g]"
    )?;
    for r in &s.rows {
        let c = r
            .cutoff
            .map(|c| format!("{c} Hz"))
            .unwrap_or_else(|| "none".into());
        writeln!(out, "{:<26} {:>10} {:>10.4}", r.signal, c, r.peak / g)?;
    }
    writeln!(
        out,
        "{:<26} {:>10} {:>10.4}",
        "max |F_y| / m_car",
        "",
        s.force_over_mass / g
    )?;
    if let Some(svg) = svg {
        let dt = t.dt().map_err(|e| anyhow!(e))?;
        let ay = t
            .col("vehicle.floor[1].ay")
            .ok_or_else(|| anyhow!("no vehicle.floor[1].ay"))?;
        let fy = t
            .col("wind.car.Fy")
            .ok_or_else(|| anyhow!("no wind.car.Fy"))?;
        let pts = |y: &[f64]| -> Vec<(f64, f64)> {
            t.time
                .iter()
                .copied()
                .zip(y.iter().map(|v| v / g))
                .collect()
        };
        let f_m: Vec<f64> = fy.iter().map(|f| f / mass).collect();
        Chart {
            title: "Car-body lateral acceleration and side force over car-body mass".into(),
            x_label: "time [s]".into(),
            y_label: "lateral acceleration [g]".into(),
            series: vec![
                Series {
                    name: "floor 1, 10 Hz low-pass".into(),
                    points: pts(&crate::filter::lowpass(ay, dt, 10.0)),
                },
                Series {
                    name: "floor 1, 2 Hz low-pass".into(),
                    points: pts(&crate::filter::lowpass(ay, dt, 2.0)),
                },
                Series {
                    name: "F_y / m_car".into(),
                    points: pts(&f_m),
                },
            ],
            bands: vec![],
            limits: vec![("0.2 g (Table 2)".into(), 0.2)],
            ..Default::default()
        }
        .write_svg(svg)
        .map_err(|e| anyhow!(e))?;
        writeln!(out, "crosswind: wrote {}", svg.display())?;
    }
    Ok(())
}

/// The quasi-static reference of a system (`crosswind quasi-static`): per mean wind speed
/// (default: the system's own), the steady load and the moment balance's indices, as a table or
/// JSON.
pub fn quasi_static(
    out: &mut dyn Write,
    file: &Path,
    u_refs: &[f64],
    vehicle: &str,
    wind: &str,
    json: bool,
) -> Result<()> {
    use cosim::system::ParamValue;
    let text = std::fs::read_to_string(file)
        .map_err(|e| anyhow!("cannot read {}: {e}", file.display()))?;
    let spec = cosim::system::parse(file, &text)?;
    let car = crate::quasi_static::car_of(&spec, vehicle).map_err(|e| anyhow!(e))?;
    let speed = match spec
        .fmus
        .get(vehicle)
        .and_then(|v| v.parameters.get("speed"))
    {
        Some(ParamValue::Number(v)) => *v,
        _ => return Err(anyhow!("{}: set {vehicle}.speed", file.display())),
    };
    let us: Vec<Option<f64>> = if u_refs.is_empty() {
        vec![None]
    } else {
        u_refs.iter().copied().map(Some).collect()
    };
    let mut rows = Vec::new();
    for u in us {
        let mut s = spec.clone();
        if let (Some(u), Some(w)) = (u, s.fmus.get_mut(wind)) {
            w.parameters.insert("U_ref".into(), ParamValue::Number(u));
        }
        let shown_u = match s.fmus.get(wind).and_then(|w| w.parameters.get("U_ref")) {
            Some(ParamValue::Number(v)) => *v,
            _ => f64::NAN,
        };
        let load = crate::quasi_static::steady_load(file, &s, wind, speed)?;
        let r = car.solve(&load).map_err(|e| anyhow!(e))?;
        rows.push((shown_u, load, r));
    }
    if json {
        let v: Vec<_> = rows
            .iter()
            .map(|(u, l, r)| serde_json::json!({"U_ref": u, "load": l, "result": r}))
            .collect();
        writeln!(out, "{}", serde_json::to_string_pretty(&v)?)?;
        return Ok(());
    }
    writeln!(
        out,
        "quasi-static reference of {} (car at {:.1} km/h, smooth rigid rails, steady mean wind)",
        file.display(),
        speed * 3.6
    )?;
    writeln!(
        out,
        "{:>8} {:>10} {:>10} {:>8} {:>8} {:>8} {:>8} {:>9} {:>9}",
        "U_ref", "Fy [kN]", "Mz [kN.m]", "ΔP/P̄", "D", "D front", "D rear", "lean", "y_body"
    )?;
    for (u, l, r) in &rows {
        writeln!(
            out,
            "{:>8.2} {:>10.2} {:>10.2} {:>8.3} {:>8.3} {:>8.3} {:>8.3} {:>9.3} {:>8.1}mm",
            u,
            l.fy / 1e3,
            l.mz / 1e3,
            r.offload,
            r.overturning,
            r.overturning_bogie[0],
            r.overturning_bogie[1],
            r.lean_factor,
            r.body_y * 1e3
        )?;
    }
    Ok(())
}

/// What `crosswind sweep` does with its plan of tasks (docs/sweep.md).
#[derive(Clone, Debug, PartialEq)]
pub enum SweepMode {
    /// Runs every task not finished before, then merges (the default).
    All,
    /// Writes `<output>/plan.jsonl` only.
    Plan,
    /// Runs task I of the plan and writes its record only.
    Case(usize),
    /// Collects the finished tasks into the tables and plots, lists the missing and failed
    /// ones; an error if any is missing.
    Merge,
    /// Writes the Slurm array job, its merge job and submit.sh: the time limit of one task
    /// (None: from a case run before) and its memory.
    Slurm {
        /// `--time`.
        time: Option<String>,
        /// `--mem`.
        mem: String,
    },
}

/// Runs a sweep (`crosswind sweep`) in one of its modes. The default runs the grid cases, then
/// the bisection chains, then writes grid.csv and its plots, the critical speeds and their
/// files, with a line per stopped case and per critical speed on `out` and failed cases on
/// stderr. Returns the number of failed tasks (of the one task with `--case`, of the plan with
/// `--merge`; a local run counts failed grid cases as results and returns 0).
pub fn sweep(out: &mut dyn Write, file: &Path, progress: bool, mode: SweepMode) -> Result<usize> {
    let sw = Sweep::load(file)?;

    let tasks = sw.tasks()?;
    // The temporary files a sweep killed mid-write left (those of running array tasks stay).
    for d in [sw.out.clone(), sw.out.join("cases"), sw.out.join("tasks")] {
        cosim::sweep::engine::remove_stale_parts(&d);
    }
    match mode {
        SweepMode::Plan => {
            let path = sw.write_plan(&tasks)?;
            let chains = tasks.iter().filter(|t| t.kind == Kind::Chain).count();
            writeln!(
                out,
                "crosswind: {} tasks ({} grid cases, {chains} bisection chains) -> {}",
                tasks.len(),
                tasks.len() - chains,
                path.display()
            )?;
            Ok(0)
        }
        SweepMode::Case(i) => {
            let task = sw.task(&tasks, i)?;
            let (r, reused) = sw.run_task(&task)?;
            match r.status {
                TaskStatus::Ok if reused => writeln!(
                    out,
                    "crosswind: task {i} ({}): reused (it ran in {:.3} s)",
                    task.label(),
                    r.wall_time
                )?,
                TaskStatus::Ok => writeln!(
                    out,
                    "crosswind: task {i} ({}): done in {:.3} s",
                    task.label(),
                    r.wall_time
                )?,
                TaskStatus::Failed => writeln!(
                    out,
                    "crosswind: task {i} ({}): failed: {}",
                    task.label(),
                    r.error.as_deref().unwrap_or("")
                )?,
            }
            Ok(usize::from(r.status == TaskStatus::Failed))
        }
        SweepMode::Slurm { time, mem } => {
            std::fs::create_dir_all(&sw.out)
                .with_context(|| format!("cannot create {}", sw.out.display()))?;
            sw.write_plan(&tasks)?;
            let (time, time_source) =
                cosim::sweep::slurm::choose_time(time.as_deref(), sw.measured_task_time());
            let q = cosim::sweep::slurm::sh;
            let exe = cosim::sweep::slurm::program()?;
            let spec = cosim::sweep::slurm::absolute(file)?;
            let n = tasks.len();
            let chains = tasks.iter().filter(|t| t.kind == Kind::Chain).count();
            let job = cosim::sweep::slurm::ArrayJob {
                name: "crosswind-sweep".into(),
                tasks: n,
                unit: "task".into(),
                mem: mem.clone(),
                time,
                time_source,
                task_comment: format!(
                    "# One task per grid case ({}) and per bisection chain ({chains}, its runs in\n\
                     # sequence); each writes its own files in the output folder; a task finished\n\
                     # before with the same fingerprint is not rerun.\n",
                    n - chains
                ),
                task_command: format!(
                    "{} sweep {} --case \"$SLURM_ARRAY_TASK_ID\" --quiet",
                    q(&exe),
                    q(&spec)
                ),
                merge_comment: "# Writes grid.csv, samples.csv, critical.csv, critical_seeds.csv and the plots\n\
                                # from the tasks' files; lists the failed and missing tasks (exit status 1\n\
                                # if any is missing, 3 if any failed).\n"
                    .into(),
                merge_command: format!("{} sweep {} --merge", q(&exe), q(&spec)),
            };
            let f = cosim::sweep::slurm::write_array(&sw.out, &job)?;
            for w in &f.warnings {
                writeln!(out, "crosswind: warning: {w}")?;
            }
            writeln!(
                out,
                "crosswind: {n} tasks ({} grid cases, {chains} bisection chains); time limit per task {} ({}), memory {mem}",
                n - chains,
                f.time,
                f.time_source
            )?;
            writeln!(
                out,
                "sbatch --parsable {}    # prints the array job id J\nsbatch --dependency=afterany:J {}\n# or both: {}",
                f.array.display(),
                f.merge.display(),
                f.submit.display()
            )?;
            Ok(0)
        }
        SweepMode::All => {
            if let Some(seeds) = sw.seed_spec() {
                writeln!(
                    out,
                    "crosswind: {} Monte-Carlo samples per case ({} drawn independently)",
                    seeds.count,
                    seeds.targets().join(", ")
                )?;
            }
            // The chains after the grid: they reuse the grid's cases at their ends.
            let (grid, chains): (Vec<Task>, Vec<Task>) =
                tasks.iter().cloned().partition(|t| t.kind == Kind::Case);
            sw.run_tasks(&grid, progress, "grid cases")?;
            sw.run_tasks(&chains, progress, "critical searches")?;
            report_sweep(out, &sw, &tasks, &sw.collect(&tasks))?;
            Ok(0)
        }
        SweepMode::Merge => {
            let c = sw.collect(&tasks);
            report_sweep(out, &sw, &tasks, &c)?;
            writeln!(
                out,
                "crosswind: {} tasks: {} finished, {} failed, {} missing",
                c.total,
                c.total - c.failed.len() - c.missing.len(),
                c.failed.len(),
                c.missing.len()
            )?;
            for (i, name, e) in &c.failed {
                writeln!(out, "  failed  task {i} ({name}): {e}")?;
            }
            for (i, name, e) in &c.missing {
                writeln!(out, "  missing task {i} ({name}): {e}")?;
            }
            if !c.missing.is_empty() {
                return Err(anyhow!(
                    "{} of {} tasks missing in {} (run them with --case I, or run the sweep again); \
                     the tables and plots above are of the finished ones",
                    c.missing.len(),
                    c.total,
                    sw.out.display()
                ));
            }
            Ok(c.failed.len())
        }
    }
}

/// The report of the collected tasks: grid.csv and its plots, the critical speeds and their
/// files, a line per stopped case and per critical speed on `out`, failed cases on stderr.
fn report_sweep(out: &mut dyn Write, sw: &Sweep, tasks: &[Task], c: &Collected) -> Result<()> {
    // The folder then says what was swept, for `crosswind report DIR`.
    crate::html::write_record(sw)?;
    let ok = &c.grid;
    let failed: Vec<&(usize, String, String)> = c
        .failed
        .iter()
        .filter(|f| tasks.get(f.0).is_some_and(|t| t.kind == Kind::Case))
        .collect();
    for f in &failed {
        eprintln!(
            "crosswind: case failed (no usable history): {}",
            f.2.lines().next().unwrap_or("")
        );
    }
    for r in ok.iter().filter(|r| r.stopped.is_some()) {
        let st = r.stopped.as_ref().expect("filtered");
        writeln!(
            out,
            "crosswind: {}: {}",
            report::case_label(&sw.spec, &r.parameters),
            report::readable_stop(st.at, &st.error)
        )?;
    }
    let grid = report::write_grid(sw, ok)?;
    writeln!(
        out,
        "crosswind: {} cases, {} failed; table {}",
        ok.len() + failed.len(),
        failed.len(),
        grid.display()
    )?;
    report::plot_grid(sw, ok)?;
    let crit = &c.critical;
    if let Some(spec) = &sw.spec.critical {
        let summaries = report::critical_summaries(sw, crit);
        let unit = spec.axis.unit.clone().unwrap_or_default();
        for s in &summaries {
            let label = report::point_label(&sw.spec, &s.point, Some(&spec.axis));
            let value = match (&s.speeds, sw.seed_spec().is_some()) {
                (None, _) => "no result".to_string(),
                (Some(v), true) => format!(
                    "median {:.2} {unit}, 5–95 % {:.2}–{:.2} {unit} ({} of {} found, {} below, {} above the range, {} failed)",
                    v.p50, v.p05, v.p95, s.found, s.samples, s.below, s.above, s.failed
                ),
                (Some(v), false) if s.found == 1 => format!("{:.2} {unit}", v.p50),
                (Some(_), false) if s.below == 1 => {
                    format!("below {} {unit}", spec.lo * spec.axis.scale.unwrap_or(1.0))
                }
                (Some(_), false) if s.above == 1 => {
                    format!("above {} {unit}", spec.hi * spec.axis.scale.unwrap_or(1.0))
                }
                (Some(_), false) => "failed".to_string(),
            };
            writeln!(
                out,
                "crosswind: critical {} at {label}, {}: {value}",
                spec.axis.label, s.key
            )?;
        }
        for p in report::write_critical(sw, crit)? {
            writeln!(out, "crosswind: wrote {}", p.display())?;
        }
    }
    if !failed.is_empty() {
        // Failed grid cases are results too (most are runs where the car's wheels lifted off);
        // they are listed above and left out of grid.csv and the plots.
        writeln!(
            out,
            "crosswind: {} grid case(s) failed; see their sidecar JSON in {}",
            failed.len(),
            sw.out.join("cases").display()
        )?;
    }
    Ok(())
}

/// A `LABEL=RESULT.csv` argument as (label, path).
pub fn labelled_run(arg: &str) -> Result<(&str, PathBuf)> {
    let (label, path) = arg
        .split_once('=')
        .ok_or_else(|| anyhow!("`{arg}`: expected LABEL=RESULT.csv"))?;
    Ok((label, PathBuf::from(path)))
}

/// Reads the optional reference columns (none: no column).
fn reference_of(path: Option<&Path>) -> Result<Reference> {
    match path {
        Some(p) => read_reference(p),
        None => Ok(Vec::new()),
    }
}

/// `crosswind evaluate`: one run's indices as a table, or as JSON.
pub fn evaluate_run(
    out: &mut dyn Write,
    csv: &Path,
    vehicle: &str,
    bridge: &str,
    skip: f64,
    json: bool,
) -> Result<()> {
    let e = evaluation_of(csv, vehicle, bridge, skip)?;
    if json {
        writeln!(out, "{}", serde_json::to_string_pretty(&e)?)?;
        Ok(())
    } else {
        write_index_table(out, &[csv.display().to_string()], &[e], &Vec::new())
    }
}

/// `crosswind compare`: the indices of several `LABEL=RESULT.csv` runs side by side, with the
/// reference columns.
pub fn compare(
    out: &mut dyn Write,
    runs: &[String],
    vehicle: &str,
    bridge: &str,
    skip: f64,
    reference: Option<&Path>,
) -> Result<()> {
    let mut labels = Vec::new();
    let mut evals = Vec::new();
    for r in runs {
        let (label, path) = labelled_run(r)?;
        labels.push(label.to_string());
        evals.push(evaluation_of(&path, vehicle, bridge, skip)?);
    }
    let reference = reference_of(reference)?;
    write_index_table(out, &labels, &evals, &reference)
}

/// `crosswind sweep-table`: the finished grid cases of a sweep as mean ± σ per point; runs
/// nothing.
pub fn sweep_table(out: &mut dyn Write, spec: &Path, reference: Option<&Path>) -> Result<()> {
    let sw = Sweep::load(spec)?;
    let done = sw.finished_grid()?;
    if done.is_empty() {
        return Err(anyhow!(
            "{}: no finished cases yet (run `crosswind sweep` first)",
            spec.display()
        ));
    }
    let reference = reference_of(reference)?;
    write_summary_table(out, &sw, &done, &reference)
}

/// `crosswind history`: the time histories of `var` from several `LABEL=RESULT.csv` runs in one
/// SVG chart.
pub fn history(out: &mut dyn Write, var: &str, svg: &Path, runs: &[String]) -> Result<()> {
    let d = crate::units::describe(var, None);
    let mut series = Vec::new();
    for r in runs {
        let (label, path) = labelled_run(r)?;
        let t = Table::read(&path).map_err(|e| anyhow!(e))?;
        let y = t
            .col(var)
            .ok_or_else(|| anyhow!("{}: no column `{var}`", path.display()))?;
        series.push(Series {
            name: label.to_string(),
            points: t
                .time
                .iter()
                .copied()
                .zip(y.iter().map(|v| v * d.scale))
                .collect(),
        });
    }
    Chart {
        title: d.title.clone(),
        x_label: "time [s]".into(),
        y_label: format!("{} [{}]", d.title, d.unit),
        series,
        bands: vec![],
        limits: vec![],
        ..Default::default()
    }
    .write_svg(svg)
    .map_err(|e| anyhow!(e))?;
    writeln!(out, "crosswind: wrote {}", svg.display())?;
    Ok(())
}

/// What `crosswind report` puts on its page.
pub struct ReportArgs<'a> {
    /// A finished sweep: its output folder or its specification file.
    pub sweep: Option<&'a Path>,
    /// `LABEL=RESULT.csv` runs.
    pub runs: &'a [String],
    /// Instance carrying the vehicle ports (runs).
    pub vehicle: &'a str,
    /// Instance carrying the bridge ports (runs).
    pub bridge: &'a str,
    /// Seconds at the start of each run left out of its indices (runs).
    pub skip: f64,
    /// Reference columns beside the runs' indices.
    pub reference: Option<&'a Path>,
    /// Columns to plot over time for the runs (empty: [`crate::html::default_plots`]).
    pub plots: &'a [String],
    /// Title of the page (default: from the sweep or the runs).
    pub title: Option<&'a str>,
    /// The HTML file (default: `report.html` in the sweep's folder, or in the current one).
    pub output: Option<&'a Path>,
}

/// `crosswind report`: one self-contained HTML page of a finished sweep and/or some runs.
/// Returns the file written.
pub fn report(out: &mut dyn Write, a: &ReportArgs<'_>) -> Result<PathBuf> {
    if a.sweep.is_none() && a.runs.is_empty() {
        return Err(anyhow!(
            "nothing to report: give a sweep folder (or its specification) and/or --runs"
        ));
    }
    let mut page: Option<crate::html::Page> = None;
    let mut default_out = PathBuf::from("report.html");
    if let Some(path) = a.sweep {
        let folder = crate::html::SweepFolder::read(path)?;
        default_out = folder.dir.join("report.html");
        page = Some(folder.page()?);
    }
    if !a.runs.is_empty() {
        let runs = a
            .runs
            .iter()
            .map(|r| labelled_run(r).map(|(l, p)| (l.to_string(), p)))
            .collect::<Result<Vec<_>>>()?;
        let reference = reference_of(a.reference)?;
        let plots = if a.plots.is_empty() {
            crate::html::default_plots(a.vehicle)
        } else {
            a.plots.to_vec()
        };
        let evaluate = |csv: &Path| evaluation_of(csv, a.vehicle, a.bridge, a.skip);
        let mut p =
            crate::html::runs_page(&runs, &evaluate, &reference, &plots, !a.plots.is_empty())?;
        if a.skip > 0.0 {
            p.facts.push((
                "indices of the runs".into(),
                format!("the first {} s of each run left out", a.skip),
            ));
        }
        match &mut page {
            Some(sweep) => sweep.append(p),
            None => page = Some(p),
        }
    }
    let mut page = page.expect("a sweep or runs");
    if let Some(t) = a.title {
        page.title = t.to_string();
    }
    let path = a.output.map(Path::to_path_buf).unwrap_or(default_out);
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    cosim::sweep::engine::write_atomic(&path, page.to_html().as_bytes())?;
    writeln!(out, "crosswind: wrote {}", path.display())?;
    Ok(path)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::indices::IndexValue;

    fn index(key: &str, name: &str, value: f64, limit: Option<f64>, unit: &str) -> IndexValue {
        IndexValue {
            key: key.into(),
            name: name.into(),
            value,
            limit,
            unit: unit.into(),
        }
    }

    #[test]
    fn the_index_table_shows_paper_units_marks_exceedances_and_the_reference() {
        let run = |q: f64| Evaluation {
            indices: vec![
                index("q", "wheelset lateral force Q", q, Some(60e3), "N"),
                index("span_uy", "span lateral displacement", 2.5e-3, None, "m"),
            ],
        };
        let reference: Reference = vec![("paper".into(), [("q".to_string(), 12.5)].into())];
        let mut out = Vec::new();
        write_index_table(
            &mut out,
            &["a".into(), "b".into()],
            &[run(30e3), run(61e3)],
            &reference,
        )
        .unwrap();
        let text = String::from_utf8(out).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 4, "{text}");
        assert_eq!(
            lines[0],
            format!(
                "{:<40} {:>6}{:>15}{:>15}{:>15} {:>10}",
                "index", "unit", "a", "b", "paper", "limit"
            )
        );
        // N → kN and m → mm; `*` after a value over its limit; no limit: `-`.
        assert_eq!(
            lines[1],
            format!(
                "{:<40} {:>6}        30.000         61.000*        12.500      60.000",
                "wheelset lateral force Q", "kN"
            )
        );
        assert_eq!(
            lines[2],
            format!(
                "{:<40} {:>6}         2.500          2.500               -          -",
                "span lateral displacement", "mm"
            )
        );
        assert_eq!(lines[3], "(* exceeds the limit of the paper's Table 2)");
    }

    #[test]
    fn labelled_runs_need_an_equals_sign() {
        let (l, p) = labelled_run("high pier=out/a=b.csv").unwrap();
        assert_eq!((l, p), ("high pier", PathBuf::from("out/a=b.csv")));
        let e = labelled_run("out.csv").unwrap_err().to_string();
        assert_eq!(e, "`out.csv`: expected LABEL=RESULT.csv");
    }
}
