//! `crosswind` — the safety analysis on top of `cosim`: indices of a run, comparisons
//! (the paper's Table 4), and sweeps of train speed × wind speed with the safety zone.
//!
//! This file parses the arguments; what each command computes and prints is
//! `safety::commands`.

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use safety::commands::{self, SweepMode};
use std::path::PathBuf;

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
    /// The quasi-static reference of a system: the car standing in the steady mean wind of
    /// its wind FMU (turbulence off, fully inside the zone) on smooth rigid rails — wheel
    /// loads, ΔP/P̄ and D from the moment balance of car body and bogies with the suspensions'
    /// lean (docs/safety.md).
    QuasiStatic {
        /// System description (JSON) with the vehicle and wind instances.
        system: PathBuf,
        /// Mean wind speeds U_ref to evaluate, m/s (default: the system's own).
        #[arg(long = "u-ref", num_args = 1..)]
        u_ref: Vec<f64>,
        #[arg(long, default_value = "vehicle")]
        vehicle: String,
        #[arg(long, default_value = "wind")]
        wind: String,
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// What the car-body lateral acceleration index measures in one run: the index at the
    /// floor points and at the mass centre with several low-pass cut-offs, against the peak of
    /// the side force over the car-body mass, F_y/m; optionally a plot of a_y(t) and F_y(t)/m.
    LateralAccel {
        /// Results CSV with vehicle.floor[b].ay, vehicle.body.ay and wind.car.Fy.
        csv: PathBuf,
        /// Car-body mass, kg (the b-type car: 35 800 kg).
        #[arg(long, default_value_t = 35_800.0)]
        mass: f64,
        /// Low-pass cut-offs, Hz (0: unfiltered).
        #[arg(long, num_args = 1.., default_values_t = [0.0, 2.0, 10.0])]
        cutoff: Vec<f64>,
        #[arg(long, default_value_t = 0.5)]
        skip: f64,
        /// SVG of a_y(t) at floor 1 (2 and 10 Hz) and F_y(t)/m.
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// The indices of a finished sweep's grid points side by side, as mean ± standard
    /// deviation over the seeds (e.g. the paper's Table 4 over 10 samples); runs nothing.
    SweepTable {
        /// Sweep specification whose grid cases have run.
        spec: PathBuf,
        /// JSON with reference columns to print alongside (as for `compare`).
        #[arg(long)]
        reference: Option<PathBuf>,
    },
    /// One self-contained HTML page of a finished sweep and/or of some runs: what was run
    /// (files, FMUs with their GUIDs, step, stop, seeds, dates, versions), the indices against
    /// the limits of the paper's Table 2 (exceeded values marked), the critical speeds, the
    /// runs that stopped, and the plots (inlined SVG). Opens from file:// in any browser.
    ///
    /// Examples: `crosswind report target/sweeps/demo_high_pier` (writes report.html in that
    /// folder); `crosswind report --runs "8 m/s=a.csv" "6 m/s=b.csv" -o runs.html`.
    Report {
        /// The output folder of a finished `crosswind sweep` (or the sweep specification).
        sweep: Option<PathBuf>,
        /// `LABEL=RESULT.csv` runs (their `.json` sidecars give the run metadata).
        #[arg(long, num_args = 1..)]
        runs: Vec<String>,
        /// The HTML file [default: report.html in the sweep folder, else in the current folder].
        #[arg(short, long)]
        out: Option<PathBuf>,
        /// Page title [default: from the sweep or the runs' labels].
        #[arg(long)]
        title: Option<String>,
        /// Columns of the runs to plot over time [default: vehicle.contact[1].L.P,
        /// vehicle.contact[1].R.P, vehicle.floor[1].ay, those the runs have].
        #[arg(long = "plot", num_args = 1..)]
        plots: Vec<String>,
        /// Instance carrying the vehicle ports (runs).
        #[arg(long, default_value = "vehicle")]
        vehicle: String,
        /// Instance carrying the bridge ports (runs).
        #[arg(long, default_value = "bridge")]
        bridge: String,
        /// Ignore the first SECONDS of each run in its indices.
        #[arg(long, default_value_t = 0.0)]
        skip: f64,
        /// JSON with reference columns beside the runs (as for `compare`).
        #[arg(long)]
        reference: Option<PathBuf>,
    },
    /// Runs a sweep specification: the grid, the critical speeds, CSV tables and SVG plots.
    /// Its tasks (every grid case, every bisection chain) can also be planned, run one by one
    /// and merged, or submitted as a Slurm array job (docs/sweep.md, docs/cluster.md). Exit
    /// status 3: with --case, the task failed; with --merge, some task failed (1: some missing).
    Sweep {
        /// Sweep specification (JSON; see docs/sweep.md).
        spec: PathBuf,
        /// Only write the task list, <output>/plan.jsonl.
        #[arg(long, conflicts_with_all = ["case", "merge", "slurm"])]
        plan: bool,
        /// Run task I of the plan (0-based) and write its files only.
        #[arg(long, value_name = "I", conflicts_with_all = ["merge", "slurm"])]
        case: Option<usize>,
        /// Collect the finished tasks into the tables and plots; list the missing and failed.
        #[arg(long, conflicts_with = "slurm")]
        merge: bool,
        /// Write <output>/sweep.sbatch (an array job, one task per index), merge.sbatch and
        /// submit.sh.
        #[arg(long)]
        slurm: bool,
        /// Time limit of one array task (Slurm format; default: from a case run before).
        #[arg(long, requires = "slurm")]
        time: Option<String>,
        /// Memory of one array task (Slurm format).
        #[arg(long, requires = "slurm", default_value = "1G")]
        mem: String,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
    },
}

fn main() {
    let cli = Cli::parse();
    // What runs killed by SIGKILL or by a crashing FMU left in TMPDIR (as `cosim` does).
    let stale = cosim::archive::remove_stale_temp_dirs(&std::env::temp_dir());
    if !stale.is_empty() {
        eprintln!(
            "crosswind: note: removed {} temporary folder(s) left by processes that were killed, e.g. {}",
            stale.len(),
            stale[0].display()
        );
    }
    if let Err(e) = run(cli) {
        if let Some(i) = e.downcast_ref::<cosim::signals::Interrupted>() {
            eprintln!(
                "crosswind: stopped by signal {}: the cases and searches finished so far are kept \
                 (the ones under way are not recorded); the same command resumes",
                i.signal
            );
            std::process::exit(i.exit_status().into());
        }
        eprintln!("crosswind: error: {e:#}");
        std::process::exit(1);
    }
}

fn run(cli: Cli) -> Result<()> {
    // Not locked for the whole command: nothing else may then print to it.
    let out = &mut std::io::stdout();
    match cli.command {
        Command::Evaluate {
            csv,
            vehicle,
            bridge,
            skip,
            json,
        } => commands::evaluate_run(out, &csv, &vehicle, &bridge, skip, json),
        Command::Compare {
            runs,
            vehicle,
            bridge,
            skip,
            reference,
        } => commands::compare(out, &runs, &vehicle, &bridge, skip, reference.as_deref()),
        Command::Sweep {
            spec,
            plan,
            case,
            merge,
            slurm,
            time,
            mem,
            quiet,
        } => {
            let mode = match (plan, case, merge, slurm) {
                (true, ..) => SweepMode::Plan,
                (_, Some(i), ..) => SweepMode::Case(i),
                (_, _, true, _) => SweepMode::Merge,
                (.., true) => SweepMode::Slurm { time, mem },
                _ => SweepMode::All,
            };
            let local = mode == SweepMode::All;
            if matches!(mode, SweepMode::All | SweepMode::Case(_)) {
                // SIGINT/SIGTERM (Ctrl-C, or Slurm at a task's time limit) then stop the runs
                // at a step boundary and start no more, so that nothing half-done is recorded
                // and the unpacked FMUs are removed; a second signal ends the process at once.
                cosim::signals::install().context("installing the SIGINT/SIGTERM handler")?;
            }
            let failed = commands::sweep(out, &spec, !quiet, mode)?;
            if failed > 0 && !local {
                // A failed task is a result, not an error; Slurm's accounting sees it.
                std::process::exit(3);
            }
            Ok(())
        }
        Command::SweepTable { spec, reference } => {
            commands::sweep_table(out, &spec, reference.as_deref())
        }
        Command::LateralAccel {
            csv,
            mass,
            cutoff,
            skip,
            out: svg,
        } => commands::lateral_accel(out, &csv, mass, &cutoff, skip, svg.as_deref()),
        Command::QuasiStatic {
            system,
            u_ref,
            vehicle,
            wind,
            json,
        } => commands::quasi_static(out, &system, &u_ref, &vehicle, &wind, json),
        Command::Report {
            sweep,
            runs,
            out: html,
            title,
            plots,
            vehicle,
            bridge,
            skip,
            reference,
        } => commands::report(
            out,
            &commands::ReportArgs {
                sweep: sweep.as_deref(),
                runs: &runs,
                vehicle: &vehicle,
                bridge: &bridge,
                skip,
                reference: reference.as_deref(),
                plots: &plots,
                title: title.as_deref(),
                output: html.as_deref(),
            },
        )
        .map(|_| ()),
        Command::History {
            var,
            out: svg,
            runs,
        } => commands::history(out, &var, &svg, &runs),
    }
}
