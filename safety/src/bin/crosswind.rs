//! `crosswind` — the safety analysis on top of `cosim`: indices of a run, comparisons
//! (the paper's Table 4), and sweeps of train speed × wind speed with the safety zone.

use anyhow::{Result, anyhow};
use clap::{Parser, Subcommand};
use safety::indices::{Evaluation, Limits, Options, evaluate};
use safety::plot::{Chart, Series};
use safety::results::Table;
use safety::sweep::{CaseResult, Sweep};
use std::path::{Path, PathBuf};

#[derive(Parser)]
#[command(
    version,
    about = "Running safety of a metro car on a viaduct under crosswind: indices, comparisons, sweeps"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Indices of one run's CSV against the limits of the paper's Table 2.
    Evaluate {
        /// Results CSV written by `cosim run`.
        csv: PathBuf,
        /// Instance carrying the vehicle ports.
        #[arg(long, default_value = "vehicle")]
        vehicle: String,
        /// Instance carrying the bridge ports.
        #[arg(long, default_value = "bridge")]
        bridge: String,
        /// Ignore the first SECONDS of the run.
        #[arg(long, default_value_t = 0.0)]
        skip: f64,
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Side-by-side indices of several runs (e.g. high pier vs short pier, as Table 4).
    Compare {
        /// `LABEL=RESULT.csv` pairs.
        #[arg(required = true)]
        runs: Vec<String>,
        #[arg(long, default_value = "vehicle")]
        vehicle: String,
        #[arg(long, default_value = "bridge")]
        bridge: String,
        #[arg(long, default_value_t = 0.0)]
        skip: f64,
        /// JSON with reference columns to print alongside (e.g. examples/paper_table4.json):
        /// `{"columns": {"label": {"<index key>": value in the table's units}}}`.
        #[arg(long)]
        reference: Option<PathBuf>,
    },
    /// Time histories of one variable from several runs in one SVG chart (the paper's Fig. 15).
    History {
        /// Column to plot, e.g. `vehicle.floor[1].ay`.
        #[arg(long)]
        var: String,
        /// Output SVG.
        #[arg(long)]
        out: PathBuf,
        /// `LABEL=RESULT.csv` pairs.
        #[arg(required = true)]
        runs: Vec<String>,
    },
    /// Runs a sweep specification: the grid, the critical speeds, CSV tables and SVG plots.
    Sweep {
        /// Sweep specification (JSON; see docs/sweep.md).
        spec: PathBuf,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
    },
}

fn main() {
    if let Err(e) = run(Cli::parse()) {
        eprintln!("crosswind: error: {e:#}");
        std::process::exit(1);
    }
}

fn evaluation_of(csv: &Path, vehicle: &str, bridge: &str, skip: f64) -> Result<Evaluation> {
    let t = Table::read(csv).map_err(|e| anyhow!(e))?;
    let s = t.signals(vehicle, bridge).map_err(|e| anyhow!(e))?;
    let opt = Options {
        skip,
        ..Options::default()
    };
    Ok(evaluate(&s, &Limits::default(), &opt))
}

/// Value in the unit of the paper's tables (kN, mm, g for the car-body acceleration).
fn shown(key: &str, v: f64, unit: &str) -> (f64, String) {
    match (key, unit) {
        ("body_lateral_accel", _) => (v / safety::indices::G, "g".into()),
        (_, "N") => (v / 1e3, "kN".into()),
        (_, "m") => (v * 1e3, "mm".into()),
        (_, u) => (v, u.to_string()),
    }
}

/// Reference columns: label → index key → value in display units.
type Reference = Vec<(String, std::collections::BTreeMap<String, f64>)>;

fn read_reference(path: &Path) -> Result<Reference> {
    #[derive(serde::Deserialize)]
    struct File {
        columns: std::collections::BTreeMap<String, std::collections::BTreeMap<String, f64>>,
    }
    let text = std::fs::read_to_string(path).map_err(|e| anyhow!("{}: {e}", path.display()))?;
    let f: File = serde_json::from_str(&text).map_err(|e| anyhow!("{}: {e}", path.display()))?;
    Ok(f.columns.into_iter().collect())
}

fn print_table(labels: &[String], evals: &[Evaluation], reference: &Reference) {
    let Some(first) = evals.first() else { return };
    print!("{:<40} {:>6}", "index", "unit");
    for l in labels.iter().chain(reference.iter().map(|r| &r.0)) {
        print!(" {:>14}", l);
    }
    println!(" {:>10}", "limit");
    for idx in &first.indices {
        let (_, unit) = shown(&idx.key, 0.0, &idx.unit);
        print!("{:<40} {:>6}", idx.name, unit);
        for e in evals {
            match e.get(&idx.key) {
                Some(i) => {
                    let (v, _) = shown(&i.key, i.value, &i.unit);
                    let mark = if i.utilisation().is_some_and(|u| u > 1.0) {
                        "*"
                    } else {
                        " "
                    };
                    print!(" {v:>13.3}{mark}");
                }
                None => print!(" {:>14}", "-"),
            }
        }
        for (_, col) in reference {
            match col.get(&idx.key) {
                Some(v) => print!(" {v:>13.3} "),
                None => print!(" {:>14}", "-"),
            }
        }
        match idx.limit {
            Some(l) => println!(" {:>10.3}", shown(&idx.key, l, &idx.unit).0),
            None => println!(" {:>10}", "-"),
        }
    }
    println!("(* exceeds the limit of the paper's Table 2)");
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Evaluate {
            csv,
            vehicle,
            bridge,
            skip,
            json,
        } => {
            let e = evaluation_of(&csv, &vehicle, &bridge, skip)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&e)?);
            } else {
                print_table(&[csv.display().to_string()], &[e], &Vec::new());
            }
        }
        Command::Compare {
            runs,
            vehicle,
            bridge,
            skip,
            reference,
        } => {
            let mut labels = Vec::new();
            let mut evals = Vec::new();
            for r in &runs {
                let (label, path) = r
                    .split_once('=')
                    .ok_or_else(|| anyhow!("`{r}`: expected LABEL=RESULT.csv"))?;
                labels.push(label.to_string());
                evals.push(evaluation_of(
                    &PathBuf::from(path),
                    &vehicle,
                    &bridge,
                    skip,
                )?);
            }
            let reference = match reference {
                Some(p) => read_reference(&p)?,
                None => Vec::new(),
            };
            print_table(&labels, &evals, &reference);
        }
        Command::Sweep { spec, quiet } => sweep(&spec, !quiet)?,
        Command::History { var, out, runs } => {
            let mut series = Vec::new();
            for r in &runs {
                let (label, path) = r
                    .split_once('=')
                    .ok_or_else(|| anyhow!("`{r}`: expected LABEL=RESULT.csv"))?;
                let t = Table::read(Path::new(path)).map_err(|e| anyhow!(e))?;
                let y = t
                    .col(&var)
                    .ok_or_else(|| anyhow!("{path}: no column `{var}`"))?;
                series.push(Series {
                    name: label.to_string(),
                    points: t.time.iter().copied().zip(y.iter().copied()).collect(),
                });
            }
            Chart {
                title: var.clone(),
                x_label: "time [s]".into(),
                y_label: format!("{var} [SI]"),
                series,
                limits: vec![],
            }
            .write_svg(&out)
            .map_err(|e| anyhow!(e))?;
            println!("crosswind: wrote {}", out.display());
        }
    }
    Ok(())
}

fn sweep(file: &Path, progress: bool) -> Result<()> {
    let sw = Sweep::load(file)?;
    let results = sw.run_grid(progress)?;
    let (ok, failed): (Vec<_>, Vec<_>) = results.into_iter().partition(Result::is_ok);
    let ok: Vec<CaseResult> = ok.into_iter().map(Result::unwrap).collect();
    for f in &failed {
        eprintln!("crosswind: case failed: {}", f.as_ref().unwrap_err());
    }
    let grid = sw.write_grid_csv(&ok)?;
    println!(
        "crosswind: {} cases, {} failed; table {}",
        ok.len() + failed.len(),
        failed.len(),
        grid.display()
    );
    plot_grid(&sw, &ok)?;
    let crit = sw.run_critical(progress)?;
    if let Some(spec) = &sw.spec.critical {
        let mut text =
            String::from("point,index,critical,status,bracket_lo,bracket_hi,runs,exceeded_by\n");
        let mut by_index: std::collections::BTreeMap<String, Vec<(f64, f64)>> = Default::default();
        let first_axis = sw.spec.grid.iter().find(|a| a.targets != spec.axis.targets);
        for (point, key, c) in &crit {
            let shown_speed = c.speed.map(|u| u * spec.axis.scale.unwrap_or(1.0));
            // What put the unsafe end of the bracket over: an index key, or why the run counted
            // as over (quoted: the reason may hold commas).
            let exceeded_by = format!("\"{}\"", c.index.as_deref().unwrap_or("").replace('"', "'"));
            text += &format!(
                "{},{key},{},{:?},{},{},{},{}\n",
                safety::sweep::case_id(point),
                shown_speed
                    .map(|v| v.to_string())
                    .unwrap_or_else(|| "none".into()),
                c.status,
                c.bracket.0,
                c.bracket.1,
                c.evaluations,
                exceeded_by
            );
            if let (Some(axis), Some(v)) = (first_axis, shown_speed)
                && let Some(x) = sw.shown(axis, point)
            {
                by_index.entry(key.clone()).or_default().push((x, v));
            }
            println!(
                "crosswind: critical {} at {}: {:?}",
                spec.axis.label,
                safety::sweep::case_id(point),
                shown_speed
            );
        }
        std::fs::write(sw.out.join("critical.csv"), text)?;
        if let Some(axis) = first_axis {
            let chart = Chart {
                title: "Safety zone: critical wind speed".into(),
                x_label: format!("{} [{}]", axis.label, axis.unit.clone().unwrap_or_default()),
                y_label: format!(
                    "critical {} [{}]",
                    spec.axis.label,
                    spec.axis.unit.clone().unwrap_or_default()
                ),
                series: by_index
                    .into_iter()
                    .map(|(k, mut pts)| {
                        pts.sort_by(|a, b| a.0.total_cmp(&b.0));
                        Series {
                            name: k,
                            points: pts,
                        }
                    })
                    .collect(),
                limits: vec![],
            };
            let p = sw.out.join("safety_zone.svg");
            chart.write_svg(&p).map_err(|e| anyhow!(e))?;
            println!("crosswind: wrote {}", p.display());
        }
    }
    if !failed.is_empty() {
        // Failed grid cases are results too (most are runs where the car's wheels lifted off);
        // they are listed above and left out of grid.csv and the plots.
        println!(
            "crosswind: {} grid case(s) failed; see their sidecar JSON in {}",
            failed.len(),
            sw.out.join("cases").display()
        );
    }
    Ok(())
}

/// Indices against each grid axis, one curve per value of the other (Figs. 16 and 17).
fn plot_grid(sw: &Sweep, results: &[CaseResult]) -> Result<()> {
    if sw.spec.grid.len() != 2 || results.is_empty() {
        return Ok(());
    }
    let keys: Vec<(String, String, Option<f64>, String)> = results[0]
        .evaluation
        .indices
        .iter()
        .map(|i| (i.key.clone(), i.name.clone(), i.limit, i.unit.clone()))
        .collect();
    for (xa, ca) in [(0usize, 1usize), (1, 0)] {
        let (x_axis, c_axis) = (&sw.spec.grid[xa], &sw.spec.grid[ca]);
        for (key, name, limit, unit) in &keys {
            let mut series: Vec<Series> = Vec::new();
            for cv in c_axis.points()? {
                let c_shown = cv * c_axis.scale.unwrap_or(1.0);
                let mut pts: Vec<(f64, f64)> = results
                    .iter()
                    .filter(|r| {
                        c_axis.targets.first().and_then(|t| r.parameters.get(t)) == Some(&cv)
                    })
                    .filter_map(|r| {
                        Some((
                            sw.shown(x_axis, &r.parameters)?,
                            shown(key, r.evaluation.get(key)?.value, unit).0,
                        ))
                    })
                    .collect();
                pts.sort_by(|a, b| a.0.total_cmp(&b.0));
                series.push(Series {
                    name: format!(
                        "{} = {c_shown:.3} {}",
                        c_axis.label,
                        c_axis.unit.clone().unwrap_or_default()
                    ),
                    points: pts,
                });
            }
            let (_, u) = shown(key, 0.0, unit);
            let chart = Chart {
                title: name.clone(),
                x_label: format!(
                    "{} [{}]",
                    x_axis.label,
                    x_axis.unit.clone().unwrap_or_default()
                ),
                y_label: format!("{name} [{u}]"),
                series,
                limits: limit
                    .map(|l| vec![("Table 2".to_string(), shown(key, l, unit).0)])
                    .unwrap_or_default(),
            };
            let slug: String = x_axis
                .label
                .chars()
                .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
                .collect();
            let p = sw.out.join(format!("{key}_vs_{slug}.svg"));
            chart.write_svg(&p).map_err(|e| anyhow!(e))?;
        }
    }
    Ok(())
}
