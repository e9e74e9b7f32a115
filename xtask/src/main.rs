//! `cargo xtask package | test | demo | lint | fuzz` — the project's build, test and demo
//! driver.
//!
//! Everything a fresh machine needs is installed from here: the release build, the `.fmu`
//! packages in `target/fmus/`, and a Python venv in `target/venv/` with the pinned FMPy
//! (tests/python/requirements.txt) for the cross-checks.

mod package;

use anyhow::{Context, Result, bail};
use std::path::{Path, PathBuf};
use std::process::Command;

const USAGE: &str = "usage: cargo xtask <command>

commands:
  package [--layout FILE]   build the FMUs in release mode and write target/fmus/<name>.fmu
  test                      package, then run every test: cargo tests and the FMPy cross-checks
  demo                      package and run the main demonstration
  bench                     package, then measure one passage (FMI and in-process), the master,
                            the FMUs' cost models and their scaling: target/bench.json and the
                            tables of docs/performance.md
  lint                      cargo fmt --check and cargo clippy -D warnings
  fuzz [SECONDS]            the fuzz targets in fuzz/ for SECONDS each (default 60) with
                            cargo-fuzz on nightly; without it, the same harnesses under
                            proptest with FUZZ_CASES=20000 (`test` runs 256 cases each)";

fn main() {
    if let Err(e) = run() {
        eprintln!("xtask: error: {e:#}");
        std::process::exit(1);
    }
}

fn run() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let root = workspace_root();
    match args.first().map(String::as_str) {
        Some("package") => {
            let layout = flag_value(&args, "--layout")
                .map(PathBuf::from)
                .unwrap_or_else(|| root.join("examples/layout/paper.json"));
            package::package_all(&root, &layout)?;
        }
        Some("test") => test(&root)?,
        Some("demo") => demo(&root)?,
        Some("bench") => bench(&root)?,
        Some("lint") => lint(&root)?,
        Some("fuzz") => {
            let seconds = match args.get(1) {
                Some(s) => s
                    .parse()
                    .with_context(|| format!("fuzz: {s:?} is not a number of seconds"))?,
                None => 60,
            };
            fuzz(&root, seconds)?
        }
        Some("-h" | "--help" | "help") | None => println!("{USAGE}"),
        Some(other) => bail!("unknown command {other}\n\n{USAGE}"),
    }
    Ok(())
}

fn flag_value(args: &[String], flag: &str) -> Option<String> {
    args.iter()
        .position(|a| a == flag)
        .and_then(|i| args.get(i + 1).cloned())
}

/// The workspace root: xtask lives one level below it.
pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("xtask is inside the workspace")
        .to_path_buf()
}

/// Runs a command, streaming its output, and fails with its exit status.
pub fn run_cmd(cmd: &mut Command) -> Result<()> {
    let shown = format!("{cmd:?}");
    let status = cmd
        .status()
        .with_context(|| format!("cannot start {shown}"))?;
    if !status.success() {
        bail!("{shown} failed with {status}");
    }
    Ok(())
}

fn cargo() -> Command {
    Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()))
}

/// Creates `target/venv` with the pinned requirements, once per requirements content.
fn venv(root: &Path) -> Result<PathBuf> {
    let dir = root.join("target/venv");
    let req = root.join("tests/python/requirements.txt");
    let wanted = std::fs::read_to_string(&req).with_context(|| req.display().to_string())?;
    let stamp = dir.join("requirements.installed");
    let python = dir.join("bin/python");
    if python.exists() && std::fs::read_to_string(&stamp).ok().as_deref() == Some(&wanted) {
        return Ok(python);
    }
    println!("xtask: creating the Python venv in {}", dir.display());
    let host_python = std::env::var("PYTHON").unwrap_or_else(|_| "python3".into());
    run_cmd(
        Command::new(&host_python)
            .args(["-m", "venv", "--clear"])
            .arg(&dir),
    )?;
    run_cmd(
        Command::new(&python)
            .args([
                "-m",
                "pip",
                "install",
                "--quiet",
                "--disable-pip-version-check",
                "-r",
            ])
            .arg(&req),
    )?;
    std::fs::write(&stamp, wanted)?;
    Ok(python)
}

fn test(root: &Path) -> Result<()> {
    let fmus = package::package_all(root, &root.join("examples/layout/paper.json"))?;
    let fmu_dir = root.join("target/fmus");
    println!("xtask: cargo test --workspace --release");
    run_cmd(
        cargo()
            .current_dir(root)
            .args(["test", "--workspace", "--release"])
            .env("FMU_DIR", &fmu_dir),
    )?;
    let python = venv(root)?;
    println!(
        "xtask: FMPy cross-checks (pytest tests/python) on {} FMUs",
        fmus.len()
    );
    run_cmd(
        Command::new(&python)
            .current_dir(root)
            .args(["-m", "pytest", "-q", "tests/python"])
            .env("FMU_DIR", &fmu_dir)
            .env("COSIM_BIN", root.join("target/release/cosim"))
            .env("PYTHONDONTWRITEBYTECODE", "1"),
    )?;
    println!("xtask: all tests passed");
    Ok(())
}

/// The main job (README): package; the paper's Table 4 (high and short pier, 8 m/s and no
/// wind, 80 km/h) over a few Monte-Carlo samples of wind and track with the default reading of
/// the car's aerodynamic coefficients, as mean ± σ beside the paper; the time histories of the
/// high-pier case with and without wind (Fig. 15); and a coarse safety zone over samples.
fn demo(root: &Path) -> Result<()> {
    package::package_all_with(
        root,
        &root.join("examples/layout/paper.json"),
        &["cosim", "safety"],
    )?;
    let bin = root.join("target/release");
    let crosswind = || {
        let mut c = Command::new(bin.join("crosswind"));
        c.current_dir(root);
        c
    };
    println!(
        "\nThe paper's Table 4 (U = 8 m/s, 80 km/h, high and short pier, with no-wind twins), 3 \
         samples of wind and track irregularity each (examples/sweep_demo_table4.json):"
    );
    run_cmd(crosswind().args(["sweep", "examples/sweep_demo_table4.json"]))?;
    run_cmd(crosswind().args([
        "sweep-table",
        "examples/sweep_demo_table4.json",
        "--reference",
        "examples/paper_table4.json",
    ]))?;
    // Time histories with and without wind, high pier, sample 1 (the paper's Fig. 15): one
    // run per core.
    let cases = ["high_pier_8ms_80kmh", "high_pier_nowind_80kmh"];
    let mut children = Vec::new();
    for case in cases {
        println!("xtask: cosim run examples/{case}.json");
        children.push((
            case,
            Command::new(bin.join("cosim"))
                .current_dir(root)
                .args(["run", "--quiet"])
                .arg(format!("examples/{case}.json"))
                .spawn()
                .with_context(|| format!("cannot start cosim for {case}"))?,
        ));
    }
    let mut failed = Vec::new();
    for (case, mut child) in children {
        if !child.wait()?.success() {
            failed.push(case);
        }
    }
    let runs = root.join("target/runs");
    if failed.is_empty() {
        let (wind, calm) = (cases[0], cases[1]);
        for (var, file) in [
            ("vehicle.floor[1].ay", "fig15_floor_ay.svg"),
            ("vehicle.contact[1].L.P", "fig15_wheel_P.svg"),
            ("vehicle.contact[1].L.Q", "fig15_wheel_Q.svg"),
            ("bridge.span[2].mid.uy", "fig15_span2_uy.svg"),
            ("bridge.pier[2].top.uy", "fig15_pier2_uy.svg"),
        ] {
            run_cmd(
                crosswind()
                    .args(["history", "--var", var, "--out"])
                    .arg(runs.join(file))
                    .arg(format!(
                        "U_ref 8 m/s={}",
                        runs.join(format!("{wind}.csv")).display()
                    ))
                    .arg(format!(
                        "no wind={}",
                        runs.join(format!("{calm}.csv")).display()
                    )),
            )?;
        }
    }
    for case in &failed {
        println!("xtask: FAILED: examples/{case}.json (see target/runs/{case}.csv.json)");
    }
    println!("\nCoarse safety zone over 3 samples (examples/sweep_demo.json):");
    run_cmd(crosswind().args(["sweep", "examples/sweep_demo.json"]))?;
    // One page per study to read in a browser (docs/sweep.md, "The report of a sweep").
    for dir in ["target/sweeps/demo_table4", "target/sweeps/demo_high_pier"] {
        run_cmd(crosswind().args(["report", dir]))?;
    }
    if failed.is_empty() {
        run_cmd(
            crosswind()
                .args(["report", "--skip", "0.5", "--runs"])
                .arg(format!(
                    "U_ref 8 m/s={}",
                    runs.join(format!("{}.csv", cases[0])).display()
                ))
                .arg(format!(
                    "no wind={}",
                    runs.join(format!("{}.csv", cases[1])).display()
                ))
                .arg("-o")
                .arg(runs.join("report.html")),
        )?;
    }
    println!(
        "xtask: results in target/sweeps/demo_table4/ (grid.csv: mean, std and percentiles per \
         case), target/runs/ (fig15_*.svg) and target/sweeps/demo_high_pier/ (grid.csv, \
         critical.csv, safety_zone.svg with the median and the 5-95 % band); each folder's \
         report.html shows it on one page (open it in a browser)"
    );
    if !failed.is_empty() {
        bail!("{} of {} runs failed", failed.len(), cases.len());
    }
    Ok(())
}

/// The cargo-fuzz targets of fuzz/ (their harnesses are the proptest drivers' too).
const FUZZ_TARGETS: [&str; 4] = ["model_description", "system", "archive", "fmi2_calls"];

/// Coverage-guided fuzzing when cargo-fuzz and a nightly toolchain are installed, else the
/// same harnesses under proptest with many cases.
fn fuzz(root: &Path, seconds: u64) -> Result<()> {
    let nightly = Command::new("cargo")
        .args(["+nightly", "fuzz", "--version"])
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false);
    if nightly {
        for target in FUZZ_TARGETS {
            println!("xtask: cargo +nightly fuzz run {target} for {seconds} s");
            run_cmd(
                Command::new("cargo")
                    .current_dir(root.join("fuzz"))
                    .args(["+nightly", "fuzz", "run", target, "--"])
                    .arg(format!("-max_total_time={seconds}")),
            )?;
        }
        return Ok(());
    }
    println!(
        "xtask: cargo-fuzz on nightly not found (`cargo install cargo-fuzz`, `rustup toolchain \
         install nightly`); running the same harnesses under proptest, 20000 cases each"
    );
    for (package, test) in [("cosim", "fuzz"), ("oscillator", "fuzz_abi")] {
        run_cmd(
            cargo()
                .current_dir(root)
                .args(["test", "--release", "-p", package, "--test", test])
                .env("FUZZ_CASES", "20000"),
        )?;
    }
    Ok(())
}

/// Issue 16's measurements (docs/performance.md): packages the FMUs for the paper layout and
/// for the scaling variants (3, 10, 30 spans; 5, 10, 20 wind points per span) into
/// `target/bench/variants/<name>/`, then runs `safety`'s `bench` example, which writes
/// `target/bench.json` and the tables between the markers of docs/performance.md.
fn bench(root: &Path) -> Result<()> {
    let paper = root.join("examples/layout/paper.json");
    package::package_all(root, &paper)?;
    run_cmd(cargo().current_dir(root).args([
        "build",
        "--release",
        "-p",
        "cosim",
        "-p",
        "safety",
        "--example",
        "bench",
    ]))?;
    let base: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&paper)?)?;
    let variants = root.join("target/bench/variants");
    let _ = std::fs::remove_dir_all(&variants);
    for (name, key, value) in [
        ("spans-03", "spans", 3),
        ("spans-10", "spans", 10),
        ("spans-30", "spans", 30),
        ("wind-05", "girder_load_points_per_span", 5),
        ("wind-10", "girder_load_points_per_span", 10),
        ("wind-20", "girder_load_points_per_span", 20),
    ] {
        let dir = variants.join(name);
        std::fs::create_dir_all(&dir)?;
        let mut l = base.clone();
        l[key] = value.into();
        let lf = dir.join("layout.json");
        std::fs::write(&lf, serde_json::to_string_pretty(&l)?)?;
        package::package_into(root, &lf, &dir, &["wind", "vehicle", "track", "bridge"])?;
    }
    run_cmd(
        Command::new(root.join("target/release/examples/bench"))
            .current_dir(root)
            .arg("all")
            .arg("--variants")
            .arg(&variants)
            .arg("--json")
            .arg(root.join("target/bench.json"))
            .arg("--doc")
            .arg(root.join("docs/performance.md")),
    )?;
    println!("xtask: wrote target/bench.json and the tables of docs/performance.md");
    Ok(())
}

fn lint(root: &Path) -> Result<()> {
    run_cmd(
        cargo()
            .current_dir(root)
            .args(["fmt", "--all", "--", "--check"]),
    )?;
    run_cmd(cargo().current_dir(root).args([
        "clippy",
        "--workspace",
        "--all-targets",
        "--release",
        "--",
        "-D",
        "warnings",
    ]))
}
