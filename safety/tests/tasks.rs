//! `crosswind sweep` as tasks: a local run and `--plan`, every `--case I`, `--merge` give the
//! same files byte for byte; a merge of a partial set names what is missing; a finished case or
//! chain is reused; a changed search reruns its chains; two searches needing one case at once
//! share it; a sweep killed with SIGKILL, or stopped by SIGINT in its bisection, and restarted
//! ends as an uninterrupted one. On the high-pier system cut to 0.2–0.5 s: about 80 s on two
//! cores.

use safety::commands::{SweepMode, sweep};
use safety::sweep::Sweep;
use safety::tasks::{Kind, Task};
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_path_buf()
}

fn spec(dir: &Path, output: &str, tolerance: f64) -> PathBuf {
    let spec = serde_json::json!({
        "system": root().join("examples/high_pier_8ms_80kmh.json"),
        "output": output,
        "grid": [
            {"label": "train speed", "targets": ["vehicle.speed", "track.speed"],
             "values": [22.222222], "scale": 3.6, "unit": "km/h"},
            {"label": "wind speed", "targets": ["wind.U_ref"], "values": [0.0, 40.0], "unit": "m/s"}
        ],
        "critical": {
            "axis": {"label": "wind speed", "targets": ["wind.U_ref"], "unit": "m/s"},
            "lo": 0.0, "hi": 40.0, "tolerance": tolerance, "indices": []
        },
        "analysis": {"options": {"accel_cutoff": 10.0, "duration": 0.002, "skip": 0.0}},
        "stop": 0.2,
        "seeds": 1,
        "jobs": 2
    });
    let file = dir.join(format!("{output}.json"));
    std::fs::write(&file, spec.to_string()).unwrap();
    file
}

fn run(file: &Path, mode: SweepMode) -> (anyhow::Result<usize>, String) {
    let mut out = Vec::new();
    let r = sweep(&mut out, file, false, mode);
    (r, String::from_utf8(out).unwrap())
}

fn read(p: PathBuf) -> String {
    std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

#[test]
fn plan_cases_and_merge_equal_the_local_run_and_finished_tasks_are_reused() {
    for f in ["wind", "vehicle", "track", "bridge"] {
        let fmu = root().join(format!("target/fmus/{f}.fmu"));
        assert!(
            fmu.exists(),
            "{} missing: run `cargo xtask package`",
            fmu.display()
        );
    }
    let dir = tempfile::tempdir().unwrap();
    let local = spec(dir.path(), "local", 20.0);
    let split = spec(dir.path(), "split", 20.0);

    let (r, text) = run(&local, SweepMode::All);
    assert_eq!(r.unwrap(), 0, "{text}");

    let (r, text) = run(&split, SweepMode::Plan);
    assert_eq!(r.unwrap(), 0);
    assert!(
        text.contains("3 tasks (2 grid cases, 1 bisection chains)"),
        "{text}"
    );
    let plan: Vec<Task> = read(dir.path().join("split/plan.jsonl"))
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let kinds: Vec<Kind> = plan.iter().map(|t| t.kind).collect();
    assert_eq!(kinds, [Kind::Case, Kind::Case, Kind::Chain]);
    assert_eq!(plan[2].parameters.get("wind.U_ref"), None, "{:?}", plan[2]);
    assert_eq!(plan[2].sample, Some(1));

    // A merge of a partial set writes what is there and names every missing task.
    assert_eq!(run(&split, SweepMode::Case(0)).0.unwrap(), 0);
    let (r, text) = run(&split, SweepMode::Merge);
    let e = format!("{:#}", r.unwrap_err());
    assert!(e.contains("2 of 3 tasks missing"), "{e}");
    assert!(text.contains("1 finished, 0 failed, 2 missing"), "{text}");
    for i in [1, 2] {
        assert!(text.contains(&format!("missing task {i} (")), "{text}");
    }
    assert!(!text.contains("missing task 0"), "{text}");
    assert!(run(&split, SweepMode::Case(3)).0.is_err());

    for i in 1..3 {
        let (r, text) = run(&split, SweepMode::Case(i));
        assert_eq!(r.unwrap(), 0, "{text}");
        assert!(text.contains(": done in "), "task {i}: {text}");
    }
    let (r, text) = run(&split, SweepMode::Merge);
    assert_eq!(r.unwrap(), 0, "{text}");
    assert!(
        text.contains("3 tasks: 3 finished, 0 failed, 0 missing"),
        "{text}"
    );
    for f in [
        "grid.csv",
        "samples.csv",
        "critical.csv",
        "critical_seeds.csv",
        "safety_zone.svg",
    ] {
        let (a, b) = (
            read(dir.path().join("local").join(f)),
            read(dir.path().join("split").join(f)),
        );
        assert_eq!(a, b, "{f} differs between the local run and the merge");
    }
    let seeds = read(dir.path().join("split/critical_seeds.csv"));
    assert!(seeds.lines().nth(1).unwrap().contains(",found,"), "{seeds}");

    // Resume: the chain's record and the cases' files are read back, not rewritten.
    let sw = Sweep::load(&split).unwrap();
    let chain = sw.task_store().path(&plan[2].task);
    let cases = dir.path().join("split/cases");
    let snapshot = |p: &Path| -> Vec<(PathBuf, String)> {
        let mut v: Vec<_> = std::fs::read_dir(p)
            .unwrap()
            .map(|e| e.unwrap().path())
            .map(|p| (p.clone(), read(p)))
            .collect();
        v.sort();
        v
    };
    let (chain_before, cases_before) = (read(chain.clone()), snapshot(&cases));
    // 0 and 40 m/s, and the chain's 20 m/s: CSV, its sidecar and the case's JSON each.
    assert_eq!(cases_before.len(), 9, "{cases_before:?}");
    let (r, text) = run(&split, SweepMode::Case(2));
    assert_eq!(r.unwrap(), 0);
    assert!(text.contains(": reused (it ran in "), "{text}");
    let (r, text) = run(&split, SweepMode::All);
    assert_eq!(r.unwrap(), 0, "{text}");
    assert_eq!(read(chain.clone()), chain_before);
    assert_eq!(snapshot(&cases), cases_before);

    // Another search (a finer tolerance) is another chain: not reused, its cases still are.
    let finer = spec(dir.path(), "split", 10.0);
    let sw = Sweep::load(&finer).unwrap();
    let tasks = sw.tasks().unwrap();
    let why = sw.task_result(&tasks[2]).unwrap_err();
    assert!(why.contains("computed with another"), "{why}");
    assert!(sw.task_result(&tasks[0]).is_ok());
}

/// A grid case whose run fails (here a mass the FMU refuses, m > 0 in its model description) is
/// a failed task: `--case` says so and returns it as failed, the merge lists it and writes the
/// others, and it runs again next time (it left no case file). The two-mass oscillator, 50 ms.
#[test]
fn a_failed_case_is_listed_by_the_merge_and_run_again() {
    let fmu = root().join("target/fmus/oscillator.fmu");
    assert!(
        fmu.exists(),
        "{} missing: run `cargo xtask package`",
        fmu.display()
    );
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("s.json");
    std::fs::write(
        &file,
        serde_json::json!({
            "system": root().join("examples/two_mass/jacobi.json"),
            "output": "out",
            "grid": [{"label": "mass of B", "targets": ["B.m"], "values": [2.0, -1.0]}],
            "stop": 0.05
        })
        .to_string(),
    )
    .unwrap();
    let (r, text) = run(&file, SweepMode::Case(1));
    assert_eq!(r.unwrap(), 1, "{text}");
    assert!(text.contains("task 1 (B-m=-1.000000): failed: "), "{text}");
    assert_eq!(run(&file, SweepMode::Case(0)).0.unwrap(), 0);
    let (r, text) = run(&file, SweepMode::Merge);
    assert_eq!(r.unwrap(), 1, "{text}");
    assert!(
        text.contains("2 tasks: 1 finished, 1 failed, 0 missing"),
        "{text}"
    );
    assert!(text.contains("failed  task 1 (B-m=-1.000000): "), "{text}");
    let grid = read(dir.path().join("out/grid.csv"));
    assert_eq!(
        grid.lines().count(),
        2,
        "header and the finished case: {grid}"
    );
    // Run again: the failed case is not taken for a result.
    let (r, text) = run(&file, SweepMode::Case(1));
    assert_eq!(r.unwrap(), 1);
    assert!(text.contains(": failed: "), "{text}");
}

/// Two searches that need the same case at the same moment (every index's bisection starts at
/// the same midpoint) both get it: the later waits for the earlier's run instead of failing on
/// the case's output lock. The limits are set halfway between the indices at the two ends, read
/// from a first sweep over the grid alone, so that each search has a midpoint to compute.
#[test]
fn searches_that_need_the_same_case_at_once_share_it() {
    let dir = tempfile::tempdir().unwrap();
    let grid_only = spec(dir.path(), "ends", 10.0);
    let mut s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&grid_only).unwrap()).unwrap();
    s.as_object_mut().unwrap().remove("critical");
    // One sample without seeds: grid.csv then holds the indices themselves.
    s.as_object_mut().unwrap().remove("seeds");
    s["stop"] = serde_json::json!(0.3);
    std::fs::write(&grid_only, s.to_string()).unwrap();
    let (r, log) = run(&grid_only, SweepMode::All);
    r.unwrap_or_else(|e| panic!("{e:#}\n{log}"));
    let mut grid = csv::Reader::from_path(dir.path().join("ends/grid.csv")).unwrap();
    let header = grid.headers().unwrap().clone();
    let rows: Vec<csv::StringRecord> = grid.records().map(Result::unwrap).collect();
    let at = |row: usize, key: &str| -> f64 {
        let c = header.iter().position(|h| h == key).unwrap();
        rows[row][c].parse().unwrap()
    };
    let keys = ["sperling_lateral", "body_lateral_accel"];
    let mut limits = serde_json::to_value(safety::indices::Limits::default()).unwrap();
    for k in keys {
        let (calm, windy) = (at(0, k), at(1, k));
        assert!(
            windy > calm,
            "{k}: {windy} at 40 m/s is not above {calm} at 0 m/s"
        );
        limits[k] = serde_json::json!(0.5 * (calm + windy));
    }
    let file = spec(dir.path(), "shared", 10.0);
    let mut s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&file).unwrap()).unwrap();
    s.as_object_mut().unwrap().remove("seeds");
    s["stop"] = serde_json::json!(0.3);
    s["critical"]["indices"] = serde_json::json!(keys);
    s["analysis"]["limits"] = limits;
    std::fs::write(&file, s.to_string()).unwrap();
    let (r, log) = run(&file, SweepMode::All);
    r.unwrap_or_else(|e| panic!("{e:#}\n{log}"));
    let critical = read(dir.path().join("shared/critical.csv"));
    let found: Vec<&str> = critical
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(3).unwrap())
        .collect();
    assert_eq!(found, ["found", "found"], "{critical}");
}

/// `crosswind sweep --quiet FILE` started with TMPDIR = `tmp`, its output piped.
fn crosswind_in(tmp: &Path) -> impl Fn(&Path) -> std::process::Child + '_ {
    move |file: &Path| {
        std::process::Command::new(env!("CARGO_BIN_EXE_crosswind"))
            .args(["sweep", "--quiet"])
            .arg(file)
            .env("TMPDIR", tmp)
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap()
    }
}

/// The finished case records (`cases/<id>.json`, not the runs' sidecars) of sweep output `out`.
fn case_records(out: &Path) -> Vec<PathBuf> {
    let Ok(d) = std::fs::read_dir(out.join("cases")) else {
        return vec![];
    };
    d.map(|e| e.unwrap().path())
        .filter(|p| {
            p.extension().is_some_and(|x| x == "json")
                && !p.to_string_lossy().ends_with(".csv.json")
        })
        .collect()
}

/// Every table and plot of `reference` equals `out`'s byte for byte (more than `at_least`).
fn assert_same_outputs(reference: &Path, out: &Path, at_least: usize) {
    let mut compared = 0;
    for e in std::fs::read_dir(reference).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "csv" || x == "svg") {
            let name = p.file_name().unwrap();
            assert!(
                std::fs::read(&p).unwrap() == std::fs::read(out.join(name)).unwrap(),
                "{name:?} differs from the uninterrupted sweep's"
            );
            compared += 1;
        }
    }
    assert!(compared > at_least, "only {compared} files compared");
}

/// No `.part` or `.lock` in sweep output `out`, nothing in `tmp`.
fn assert_nothing_temporary(out: &Path, tmp: &Path) {
    let leftovers: Vec<String> = ["", "cases", "tasks"]
        .iter()
        .filter_map(|d| std::fs::read_dir(out.join(d)).ok())
        .flatten()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".part") || n.ends_with(".lock"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
    let left: Vec<_> = std::fs::read_dir(tmp).unwrap().collect();
    assert!(left.is_empty(), "TMPDIR still holds {left:?}");
}

/// `spec` with its runs made slow enough to interrupt (0.5 s each, one at a time) after `edit`.
fn interruptible_spec(
    dir: &Path,
    name: &str,
    tolerance: f64,
    edit: impl Fn(&mut serde_json::Value),
) -> PathBuf {
    let file = spec(dir, name, tolerance);
    let mut s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&file).unwrap()).unwrap();
    edit(&mut s);
    s["stop"] = serde_json::json!(0.5);
    s["jobs"] = serde_json::json!(1);
    std::fs::write(&file, s.to_string()).unwrap();
    file
}

/// Waits for a `crosswind` process and asserts that it succeeded.
fn runs_to_the_end(child: std::process::Child) {
    let o = child.wait_with_output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

/// Waits until `out` holds `n` case records (at most 300 s).
fn wait_for_records(out: &Path, n: usize) {
    let t = std::time::Instant::now();
    while case_records(out).len() < n {
        assert!(
            t.elapsed().as_secs() < 300,
            "no {n} cases finished in 300 s"
        );
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
}

/// A `crosswind sweep` killed with SIGKILL mid-run and started again reuses the finished
/// cases, runs the rest, and ends with the tables and plots of an uninterrupted sweep byte for
/// byte; every file left by the killed one is whole (case records, CSVs and sidecars), and
/// nothing temporary stays (in the output folder or in TMPDIR).
#[test]
fn a_sweep_killed_and_restarted_ends_as_an_uninterrupted_one() {
    let dir = tempfile::tempdir().unwrap();
    let make = |name: &str| {
        interruptible_spec(dir.path(), name, 10.0, |s| {
            s.as_object_mut().unwrap().remove("critical");
            s.as_object_mut().unwrap().remove("seeds");
            s["grid"][1]["values"] = serde_json::json!([0.0, 10.0, 20.0, 30.0]);
        })
    };
    let tmp = dir.path().join("tmp");
    std::fs::create_dir(&tmp).unwrap();
    let crosswind = crosswind_in(&tmp);
    let reference = make("reference");
    runs_to_the_end(crosswind(&reference));

    let killed = make("killed");
    let out = dir.path().join("killed");
    let mut child = crosswind(&killed);
    wait_for_records(&out, 2);
    child.kill().unwrap();
    child.wait().unwrap();
    let finished = case_records(&out);
    assert!(
        finished.len() < 4,
        "all cases finished before the kill: make them slower"
    );
    for r in &finished {
        let v: serde_json::Value = serde_json::from_str(&read(r.clone()))
            .unwrap_or_else(|e| panic!("{} is not whole: {e}", r.display()));
        // Its run's CSV and sidecar are whole too: the sidecar counts the CSV's rows.
        let csv = PathBuf::from(v["csv"].as_str().unwrap());
        let side: serde_json::Value =
            serde_json::from_str(&read(PathBuf::from(format!("{}.json", csv.display())))).unwrap();
        let rows = read(csv).lines().count() as u64 - 1;
        assert_eq!(side["rows"].as_u64(), Some(rows));
    }
    assert!(!out.join("grid.csv").exists());

    runs_to_the_end(crosswind(&killed));
    assert_same_outputs(&dir.path().join("reference"), &out, 10);
    assert_nothing_temporary(&out, &tmp);
}

/// A `crosswind sweep` stopped by SIGINT while its bisection runs exits with status 130 at the
/// next step of the runs under way, leaving nothing temporary (in the output folder or in
/// TMPDIR) and no record of what it did not finish, so that started again it ends with the
/// tables of an uninterrupted sweep byte for byte (an interrupted search recorded as failed
/// would be reused as failed).
#[test]
fn a_sweep_stopped_by_sigint_records_only_what_it_finished() {
    let dir = tempfile::tempdir().unwrap();
    let make = |name: &str| interruptible_spec(dir.path(), name, 5.0, |_| {});
    let tmp = dir.path().join("tmp");
    std::fs::create_dir(&tmp).unwrap();
    let crosswind = crosswind_in(&tmp);
    let reference = make("reference");
    runs_to_the_end(crosswind(&reference));

    let stopped = make("stopped");
    let out = dir.path().join("stopped");
    let child = crosswind(&stopped);
    // The two grid cases finished: the search is under way.
    wait_for_records(&out, 2);
    let kill = std::process::Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(130), "{err}");
    assert!(err.contains("stopped by signal 2"), "{err}");
    assert!(!out.join("critical.csv").exists());
    assert_nothing_temporary(&out, &tmp);

    runs_to_the_end(crosswind(&stopped));
    assert_same_outputs(&dir.path().join("reference"), &out, 5);
}
