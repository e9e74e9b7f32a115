//! `cosim`: command-line front end of the co-simulation master.

use std::path::PathBuf;
use std::process::ExitCode;

use std::fmt::Write as _;
use std::io::Write as _;

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand};

use cosim::fmu::{Fmu, OpenOptions};
use cosim::master::Slave;
use cosim::model_description::{ModelDescription, json_name};
use cosim::system::{Overrides, System};

/// A domain-free FMI 2.0 Co-Simulation master (Jacobi, Gauss–Seidel, iterative coupling with
/// constant, Aitken or IQN-ILS acceleration), driven by a JSON system description.
///
/// The system format is described in docs/cosim.md (JSON Schema: docs/system.schema.json).
#[derive(Parser)]
#[command(
    name = "cosim",
    version,
    about,
    long_about = None,
    after_help = "Examples:\n  cosim inspect target/fmus/oscillator.fmu\n  cosim check examples/two_mass/iterative.json\n  cosim run examples/two_mass/iterative.json --output results.csv\n  cosim run examples/two_mass/jacobi.json --step 1e-4 --stop 1\n\nThe system description format, the algorithms and error messages are described in\ndocs/cosim.md; the JSON Schema is docs/system.schema.json.\n\nExit status: 0 success; 1 error (a line `error: ...`); 2 bad command line; 3 (run) completed, but\nsome steps or the initial coupling did not converge to the tolerance (counted on stderr and in\nthe sidecar), (sweep) some cases failed or did not converge; 130/143 (run) stopped by SIGINT/SIGTERM at a step boundary, rows and sidecar kept."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a system to its stop time, writing the CSV results and a sidecar JSON
    /// (<csv>.json) with settings and statistics.
    Run {
        /// System description (JSON, or SSP: an .ssp archive or an .ssd file).
        system: PathBuf,
        /// CSV result file (default: output.path of the system, else SYSTEM.csv).
        #[arg(long, short)]
        output: Option<PathBuf>,
        /// Stop time in seconds (overrides master.stop).
        #[arg(long)]
        stop: Option<f64>,
        /// Macro step in seconds (overrides master.step).
        #[arg(long)]
        step: Option<f64>,
        /// Shared library to load with RTLD_GLOBAL before the FMUs (repeatable), e.g.
        /// libpython for pythonfmu FMUs when automatic detection is not enough.
        #[arg(long)]
        preload: Vec<PathBuf>,
        /// No progress bar.
        #[arg(long, short)]
        quiet: bool,
    },
    /// Load and validate a system: read every FMU's model description from its archive, load
    /// its binary and check its fmi2 functions, check parameters, connections and settings and
    /// connect; no resources unpacked, nothing instantiated, no stepping.
    Check {
        /// System description (JSON, or SSP: an .ssp archive or an .ssd file).
        system: PathBuf,
        /// Shared library to load globally before the FMUs (repeatable).
        #[arg(long)]
        preload: Vec<PathBuf>,
        /// Also unpack the FMUs, instantiate them, set their parameters and initialize them (the
        /// FMUs' own checks at fmi2ExitInitializationMode and the initial coupling); no stepping.
        #[arg(long)]
        instantiate: bool,
        /// Macro step in seconds (overrides master.step; needed for an SSP system without
        /// a cosim annotation, as SSP has no step size).
        #[arg(long)]
        step: Option<f64>,
    },
    /// Sweep FMU or system-level parameters over a grid (and seeds): one run per case with the
    /// statistics of chosen outputs, DIR/grid.csv and DIR/cases/<case>.json, resumable, in
    /// parallel or as a Slurm array job (docs/sweeps.md). Exit status 3: some cases failed or
    /// did not converge.
    Sweep {
        /// Sweep description (JSON).
        spec: PathBuf,
        /// Results folder.
        #[arg(long, short)]
        output: PathBuf,
        /// Cases run at once (default: the number of CPUs).
        #[arg(long, short)]
        jobs: Option<usize>,
        /// Only write the case list, DIR/plan.jsonl.
        #[arg(long, conflicts_with_all = ["case", "merge", "slurm"])]
        plan: bool,
        /// Run case I of the plan (0-based) and write its result file only.
        #[arg(long, value_name = "I", conflicts_with_all = ["merge", "slurm"])]
        case: Option<usize>,
        /// Collect DIR/cases/ into DIR/grid.csv; exit status 1 if a case is missing.
        #[arg(long, conflicts_with = "slurm")]
        merge: bool,
        /// Write DIR/sweep.sbatch (an array job), DIR/merge.sbatch and DIR/submit.sh.
        #[arg(long)]
        slurm: bool,
        /// Time limit of one array task (Slurm format; default: from a case run before).
        #[arg(long, requires = "slurm")]
        time: Option<String>,
        /// Memory of one array task (Slurm format).
        #[arg(long, requires = "slurm", default_value = "1G")]
        mem: String,
        /// Rerun the cases that failed before (by default a finished case is reused, failed or
        /// not).
        #[arg(long)]
        retry_failed: bool,
        /// No progress bar.
        #[arg(long, short)]
        quiet: bool,
    },
    /// Write a JSON system as an SSP 1.0 archive: SystemStructure.ssd and the FMUs under
    /// resources/; step, algorithm and output travel in an org.crosswind.cosim annotation.
    ExportSsp {
        /// System description (JSON).
        system: PathBuf,
        /// The .ssp archive to write.
        #[arg(long, short)]
        output: PathBuf,
    },
    /// Show an FMU's capabilities and variables: reads the model description from the archive
    /// and loads the binary to check its fmi2 functions (nothing else is unpacked).
    Inspect {
        /// The .fmu file.
        fmu: PathBuf,
        /// Print the model description as JSON.
        #[arg(long)]
        json: bool,
    },
}

/// Exit status of a run that completed with steps (or the initial coupling) not converged:
/// the results are complete but not to the requested tolerance.
const EXIT_NOT_CONVERGED: u8 = 3;

fn main() -> ExitCode {
    let cli = Cli::parse();
    match real_main(cli) {
        Ok(Outcome::Done) => ExitCode::SUCCESS,
        Ok(Outcome::NotConverged) => ExitCode::from(EXIT_NOT_CONVERGED),
        Err(e) => {
            eprintln!("error: {e:#}");
            // As if the signal had ended the process (128 + N), for shells and job runners.
            match e
                .chain()
                .find_map(|c| c.downcast_ref::<cosim::signals::Interrupted>())
            {
                Some(i) => ExitCode::from(i.exit_status()),
                None => ExitCode::FAILURE,
            }
        }
    }
}

/// How a command that did not fail ended.
enum Outcome {
    Done,
    NotConverged,
}

fn real_main(cli: Cli) -> Result<Outcome> {
    // What runs killed by SIGKILL or by a crashing in-process FMU left in TMPDIR (they had no
    // chance to remove it): the unpacked FMUs and the isolated hosts' folders.
    let stale = cosim::archive::remove_stale_temp_dirs(&std::env::temp_dir());
    if !stale.is_empty() {
        eprintln!(
            "note: removed {} temporary folder(s) left by cosim processes that were killed, e.g. {}",
            stale.len(),
            stale[0].display()
        );
    }
    match cli.command {
        Command::Run {
            system,
            output,
            stop,
            step,
            preload,
            quiet,
        } => {
            let overrides = Overrides {
                stop,
                step,
                output,
                preload,
                quiet_fmu_log: false,
            };
            cosim::signals::install().context("cannot install the SIGINT/SIGTERM handlers")?;
            let (sys, _unpacked) = load(&system, &overrides)?;
            let report = cosim::run::run(&sys, !quiet)?;
            for w in &report.warnings {
                eprintln!("warning: {w}");
            }
            let s = &report.statistics;
            eprintln!(
                "{} steps, {} rows -> {} ({:.3} s wall, iterations per step mean {:.2} max {})",
                s.steps,
                report.rows,
                sys.output.display(),
                s.wall_time,
                s.iterations_mean,
                s.iterations_max
            );
            for u in &s.units {
                eprintln!(
                    "  {}: {} FMI calls, {:.6} s in fmi2DoStep",
                    u.name, u.calls, u.step_seconds
                );
            }
            if let Some(end) = &s.ended_by {
                eprintln!(
                    "note: {end}; the run ended there: the last row is at t = {} s",
                    cosim::fmu::time_label(sys.settings.start + s.steps as f64 * sys.settings.step)
                );
            }
            let mut outcome = Outcome::Done;
            if s.not_converged > 0 {
                eprintln!(
                    "warning: {} of {} steps did not converge: worst residual {:e}, first at t = {} s \
                     (exit status {EXIT_NOT_CONVERGED})",
                    s.not_converged,
                    s.steps,
                    s.worst_residual,
                    s.first_not_converged.unwrap_or(f64::NAN)
                );
                outcome = Outcome::NotConverged;
            }
            if !s.init_converged {
                eprintln!(
                    "warning: the initial coupling did not converge (residual {:e}; exit status \
                     {EXIT_NOT_CONVERGED})",
                    s.init_residual
                );
                outcome = Outcome::NotConverged;
            }
            Ok(outcome)
        }
        Command::Check {
            system,
            preload,
            instantiate,
            step,
        } => {
            let overrides = Overrides {
                preload,
                step,
                ..Overrides::default()
            };
            let (sys, _unpacked) = load(&system, &overrides)?;
            cosim::host::call_timeout(&sys)?;
            let master = if instantiate {
                let mut m = cosim::host::instantiate(&sys)?;
                // What `run` would refuse at initialization (a parameter outside its range, an
                // inconsistent set) is refused here too.
                m.initialize()?;
                m.terminate()?;
                m
            } else {
                sys.instantiate_with(|name, fmu, _| {
                    Ok(Some(Box::new(Unopened {
                        name: name.to_string(),
                        fmu: fmu.clone(),
                    })))
                })?
            };
            for w in sys.warnings.iter().chain(master.warnings()) {
                eprintln!("warning: {w}");
            }
            print(format!(
                "{}: OK: {} instances, {} connections, {} recorded variables, {} steps of {} s ({})",
                system.display(),
                sys.instances.len(),
                sys.connections.len(),
                sys.record.len(),
                master.step_total(),
                sys.settings.step,
                json_name(&sys.settings.algorithm)
            ))?;
            Ok(Outcome::Done)
        }
        Command::Sweep {
            spec,
            output,
            jobs,
            plan,
            case,
            merge,
            slurm,
            time,
            mem,
            retry_failed,
            quiet,
        } => sweep(
            &spec,
            &output,
            jobs,
            (plan, case, merge, slurm),
            time.as_deref(),
            &mem,
            retry_failed,
            quiet,
        ),
        Command::ExportSsp { system, output } => {
            let e = cosim::ssp::export(&system, &output)?;
            eprintln!(
                "{} components, {} connections, {} FMU files -> {}",
                e.components,
                e.connections,
                e.fmus.len(),
                output.display()
            );
            Ok(Outcome::Done)
        }
        Command::Inspect { fmu, json } => {
            let fmu = Fmu::open(&fmu, &OpenOptions::default())?;
            let text = if json {
                serde_json::to_string_pretty(&*fmu.md)?
            } else {
                describe(&fmu.md, &fmu.missing_functions())
            };
            print(text)?;
            Ok(Outcome::Done)
        }
    }
}

/// A system by its file's extension: `.ssp`/`.ssd` translated from SSP (the unpacked archive
/// must outlive the run), anything else JSON.
fn load(
    system: &std::path::Path,
    overrides: &Overrides,
) -> Result<(System, Option<cosim::ssp::Unpacked>)> {
    if cosim::ssp::is_ssp(system) {
        let (sys, unpacked) = cosim::ssp::load(system, overrides)?;
        Ok((sys, Some(unpacked)))
    } else {
        Ok((System::load(system, overrides)?, None))
    }
}

/// `cosim sweep` in its five modes: run all, plan, one case, merge, Slurm scripts.
#[allow(clippy::too_many_arguments)]
fn sweep(
    spec: &std::path::Path,
    dir: &std::path::Path,
    jobs: Option<usize>,
    (plan, case, merge, slurm): (bool, Option<usize>, bool, bool),
    time: Option<&str>,
    mem: &str,
    retry_failed: bool,
    quiet: bool,
) -> Result<Outcome> {
    use cosim::sweep::{Status, Sweep};
    let sw = Sweep::load(spec)?;
    let failed = |n: usize| {
        if n > 0 {
            Outcome::NotConverged
        } else {
            Outcome::Done
        }
    };
    if plan {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
        let path = sw.write_plan(dir)?;
        eprintln!("{} cases -> {}", sw.cases.len(), path.display());
        return Ok(Outcome::Done);
    }
    if let Some(i) = case {
        let (r, reused) = sw.run_one(dir, i, retry_failed)?;
        let how = if reused { "reused" } else { "done" };
        match r.status {
            Status::Ok => eprintln!("case {i} ({}): {how} in {:.3} s", r.case.case, r.wall_time),
            s => eprintln!(
                "case {i} ({}): {how}, {}: {}",
                r.case.case,
                s.name(),
                r.error.as_deref().unwrap_or("")
            ),
        }
        return Ok(failed(usize::from(r.status != Status::Ok)));
    }
    if merge {
        let s = sw.merge(dir)?;
        eprintln!("{}", s.merge_report());
        eprintln!("-> {}", dir.join("grid.csv").display());
        if !s.missing.is_empty() {
            bail!(
                "{} of {} cases missing in {} (rerun them with --case I, or run the sweep again)",
                s.missing.len(),
                s.total,
                dir.join("cases").display()
            );
        }
        return Ok(failed(s.failed.len()));
    }
    if slurm {
        let f = cosim::sweep::slurm::write(&sw, dir, time, mem)?;
        for w in &f.warnings {
            eprintln!("warning: {w}");
        }
        eprintln!(
            "{} cases; time limit per case {} ({}), memory {mem}",
            sw.cases.len(),
            f.time,
            f.time_source
        );
        print(format!(
            "sbatch --parsable {}    # prints the array job id J\nsbatch --dependency=afterany:J {}\n# or both: {}",
            f.array.display(),
            f.merge.display(),
            f.submit.display()
        ))?;
        return Ok(Outcome::Done);
    }
    let jobs = jobs.unwrap_or_else(|| {
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
    });
    let s = sw.run_all(dir, jobs, !quiet, retry_failed)?;
    eprintln!("{}", s.run_report());
    eprintln!("-> {}", dir.join("grid.csv").display());
    Ok(failed(s.failed.len()))
}

/// Writes `text` and a newline to stdout: a failed write is an error naming stdout, where
/// `println!` would panic.
fn print(mut text: String) -> Result<()> {
    text.push('\n');
    let mut out = std::io::stdout().lock();
    out.write_all(text.as_bytes())
        .and_then(|()| out.flush())
        .context("cannot write to standard output")
}

/// An instance for `cosim check` without instantiation: it carries the FMU's capabilities to
/// the master, which checks the wiring, and refuses every call.
struct Unopened {
    name: String,
    fmu: Fmu,
}

impl Unopened {
    fn refuse(&self) -> Result<()> {
        bail!("{}: not instantiated (cosim check)", self.name)
    }
}

impl Slave for Unopened {
    fn name(&self) -> &str {
        &self.name
    }
    fn can_get_set_state(&self) -> bool {
        self.fmu.md.co_simulation.can_get_and_set_fmu_state
    }
    fn can_interpolate_inputs(&self) -> bool {
        self.fmu.md.co_simulation.can_interpolate_inputs
    }
    fn setup(&mut self, _: f64, _: Option<f64>) -> Result<()> {
        self.refuse()
    }
    fn exit_initialization(&mut self) -> Result<()> {
        self.refuse()
    }
    fn set_real(&mut self, _: &[u32], _: &[f64]) -> Result<()> {
        self.refuse()
    }
    fn get_real(&mut self, _: &[u32], _: &mut [f64]) -> Result<()> {
        self.refuse()
    }
    fn set_real_input_derivatives(&mut self, _: &[u32], _: &[f64]) -> Result<()> {
        self.refuse()
    }
    fn do_step(&mut self, _: f64, _: f64) -> Result<()> {
        self.refuse()
    }
    fn save_state(&mut self) -> Result<()> {
        self.refuse()
    }
    fn restore_state(&mut self) -> Result<()> {
        self.refuse()
    }
}

fn describe(md: &ModelDescription, missing: &[&str]) -> String {
    let mut out = String::new();
    // Writing to a String cannot fail.
    macro_rules! println {
        ($($arg:tt)*) => {{ let _ = writeln!(out, $($arg)*); }};
    }
    print_description(md, &mut out);
    if !missing.is_empty() {
        println!(
            "not exported (an error only if a call needs them): {}",
            missing.join(", ")
        );
    }
    out.pop();
    out
}

fn print_description(md: &ModelDescription, out: &mut String) {
    macro_rules! println {
        ($($arg:tt)*) => {{ let _ = writeln!(out, $($arg)*); }};
    }
    let cs = &md.co_simulation;
    println!("model          {}", md.model_name);
    println!("guid           {}", md.guid);
    if let Some(t) = &md.generation_tool {
        println!("generated by   {t}");
    }
    println!("identifier     {}", cs.model_identifier);
    println!("capabilities");
    for (name, v) in [
        ("canGetAndSetFMUstate", cs.can_get_and_set_fmu_state),
        ("canSerializeFMUstate", cs.can_serialize_fmu_state),
        ("canInterpolateInputs", cs.can_interpolate_inputs),
        (
            "canHandleVariableCommunicationStepSize",
            cs.can_handle_variable_communication_step_size,
        ),
        (
            "canBeInstantiatedOnlyOncePerProcess",
            cs.can_be_instantiated_only_once_per_process,
        ),
        (
            "providesDirectionalDerivative",
            cs.provides_directional_derivative,
        ),
        ("needsExecutionTool", cs.needs_execution_tool),
    ] {
        println!("  {name:<40} {v}");
    }
    println!(
        "  maxOutputDerivativeOrder                 {}",
        cs.max_output_derivative_order
    );
    if let Some(d) = &md.default_experiment {
        let shown =
            |v: Option<f64>| v.map_or_else(|| "(not given)".to_string(), |x| format!("{x}"));
        println!(
            "default experiment: start {} stop {} step {} tolerance {}",
            shown(d.start_time),
            shown(d.stop_time),
            shown(d.step_size),
            shown(d.tolerance)
        );
    }
    println!("{} variables", md.variables.len());
    println!(
        "  {:<40} {:>6} {:<20} {:<11} {:<12} {:<8} start",
        "name", "vr", "causality", "type", "variability", "unit"
    );
    for v in &md.variables {
        let start = match &v.start {
            Some(s) => serde_json::to_string(s).unwrap_or_default(),
            None => String::new(),
        };
        println!(
            "  {:<40} {:>6} {:<20} {:<11} {:<12} {:<8} {}",
            v.name,
            v.value_reference,
            json_name(&v.causality),
            json_name(&v.base_type),
            json_name(&v.variability),
            v.unit.as_deref().unwrap_or(""),
            start
        );
    }
}
