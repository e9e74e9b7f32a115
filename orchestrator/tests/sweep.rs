//! `cosim sweep` over the packaged oscillator FMU (`cargo xtask package`; env FMU_DIR
//! overrides): the example sweep of the two-mass coupling against direct `cosim run`s, resume,
//! failed cases, bad specs, plan/case/merge and the Slurm scripts.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use cosim::testing::oscillator_fmu;
use serde_json::Value;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// Writes DIR/sys.json (examples/two_mass/iterative.json with the packaged FMU's absolute path)
/// and DIR/sweep.json (examples/two_mass/sweep.json on it); returns the sweep file.
fn setup(dir: &Path) -> PathBuf {
    let mut sys: Value = serde_json::from_str(
        &std::fs::read_to_string(root().join("examples/two_mass/iterative.json")).unwrap(),
    )
    .unwrap();
    let fmu = oscillator_fmu().canonicalize().unwrap();
    for inst in ["A", "B"] {
        sys["fmus"][inst]["path"] = Value::String(fmu.display().to_string());
    }
    std::fs::write(
        dir.join("sys.json"),
        serde_json::to_string_pretty(&sys).unwrap(),
    )
    .unwrap();
    let mut sweep: Value = serde_json::from_str(
        &std::fs::read_to_string(root().join("examples/two_mass/sweep.json")).unwrap(),
    )
    .unwrap();
    sweep["system"] = Value::String("sys.json".into());
    let file = dir.join("sweep.json");
    std::fs::write(&file, serde_json::to_string_pretty(&sweep).unwrap()).unwrap();
    file
}

fn cosim(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_cosim"))
        .args(args)
        .output()
        .unwrap()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// grid.csv as (header, rows of fields).
fn grid(dir: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let mut r = csv::Reader::from_path(dir.join("grid.csv")).unwrap();
    let header = r.headers().unwrap().iter().map(String::from).collect();
    let rows = r
        .records()
        .map(|x| x.unwrap().iter().map(String::from).collect())
        .collect();
    (header, rows)
}

fn col(header: &[String], name: &str) -> usize {
    header
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column {name} in {header:?}"))
}

/// (min, max, mean, rms, end) of CSV column `c` over rows with from <= t <= to, summed in row
/// order as the sweep does.
fn csv_stats(rows: &[Vec<f64>], c: usize, window: Option<(f64, f64)>) -> [f64; 5] {
    let (mut min, mut max, mut sum, mut sq, mut last, mut n) =
        (f64::INFINITY, f64::NEG_INFINITY, 0.0, 0.0, f64::NAN, 0u64);
    for r in rows {
        if let Some((a, b)) = window
            && !(a <= r[0] && r[0] <= b)
        {
            continue;
        }
        let v = r[c];
        min = min.min(v);
        max = max.max(v);
        sum += v;
        sq += v * v;
        last = v;
        n += 1;
    }
    [min, max, sum / n as f64, (sq / n as f64).sqrt(), last]
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-12 * b.abs().max(1.0)
}

#[test]
fn sweep_statistics_equal_those_of_direct_runs() {
    let dir = tempfile::tempdir().unwrap();
    let spec = setup(dir.path());
    let out = dir.path().join("out");
    let o = cosim(&[
        "sweep",
        s(&spec),
        "--output",
        s(&out),
        "--jobs",
        "2",
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("6 cases: 6 done, 0 reused, 0 failed"),
        "{}",
        stderr(&o)
    );
    let (header, rows) = grid(&out);
    assert_eq!(rows.len(), 6);
    // Grid order: k_c ∈ {10, 20} outer, c_c ∈ {0.1, 0.2, 0.3} inner.
    let (kc, cc) = (col(&header, "k_c"), col(&header, "c_c"));
    let pairs: Vec<(f64, f64)> = rows
        .iter()
        .map(|r| (r[kc].parse().unwrap(), r[cc].parse().unwrap()))
        .collect();
    assert_eq!(
        pairs,
        [
            (10.0, 0.1),
            (10.0, 0.2),
            (10.0, 0.3),
            (20.0, 0.1),
            (20.0, 0.2),
            (20.0, 0.3)
        ]
    );
    // Two cases against `cosim run` of the same system with the parameters written in.
    for row in [&rows[1], &rows[5]] {
        let (k, c): (f64, f64) = (row[kc].parse().unwrap(), row[cc].parse().unwrap());
        let mut sys: Value =
            serde_json::from_str(&std::fs::read_to_string(dir.path().join("sys.json")).unwrap())
                .unwrap();
        sys["fmus"]["A"]["parameters"]["k_c"] = k.into();
        sys["fmus"]["A"]["parameters"]["c_c"] = c.into();
        let file = dir.path().join("direct.json");
        std::fs::write(&file, sys.to_string()).unwrap();
        let csv = dir.path().join("direct.csv");
        let o = cosim(&["run", s(&file), "--output", s(&csv), "--quiet"]);
        assert!(o.status.success(), "{}", stderr(&o));
        let text = std::fs::read_to_string(&csv).unwrap();
        let mut lines = text.lines();
        let names: Vec<&str> = lines.next().unwrap().split(',').collect();
        let data: Vec<Vec<f64>> = lines
            .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
            .collect();
        assert_eq!(
            data.len(),
            2001,
            "one row per step of 1 ms over 2 s, t₀ included"
        );
        let mut compared = 0;
        for (var, stats, window) in [
            ("A.x", &["min", "max", "mean", "rms", "end"][..], None),
            ("B.x", &["min", "max", "mean", "rms", "end"][..], None),
            ("A.F_c", &["max", "rms"][..], Some((1.0, 2.0))),
        ] {
            let c = names.iter().position(|n| *n == var).unwrap();
            let direct = csv_stats(&data, c, window);
            for st in stats {
                let k = ["min", "max", "mean", "rms", "end"]
                    .iter()
                    .position(|x| x == st)
                    .unwrap();
                let swept: f64 = row[col(&header, &format!("{var}.{st}"))].parse().unwrap();
                assert!(
                    close(swept, direct[k]),
                    "{var}.{st} at k_c = {k}, c_c = {c}: sweep {swept}, run {}",
                    direct[k]
                );
                compared += 1;
            }
        }
        assert_eq!(compared, 12);
        // x₁(0) = 1 m is the largest displacement of A (damped, energy only leaves it).
        assert_eq!(row[col(&header, "A.x.max")], "1.0");
        assert_eq!(row[col(&header, "status")], "ok");
    }
    // The case with the base system's k_c = 20, c_c = 0.2 is examples/two_mass/iterative.json.
    assert_eq!((pairs[4].0, pairs[4].1), (20.0, 0.2));
}

#[test]
fn a_finished_case_is_reused_and_a_changed_system_reruns() {
    let dir = tempfile::tempdir().unwrap();
    let spec = setup(dir.path());
    let out = dir.path().join("out");
    let run = || cosim(&["sweep", s(&spec), "--output", s(&out), "--quiet"]);
    let o = run();
    assert!(o.status.success(), "{}", stderr(&o));
    let first = std::fs::read(out.join("grid.csv")).unwrap();
    let o = run();
    assert!(
        stderr(&o).contains("6 cases: 0 done, 6 reused, 0 failed"),
        "{}",
        stderr(&o)
    );
    assert_eq!(std::fs::read(out.join("grid.csv")).unwrap(), first);
    // One case file removed: only it runs again, with the same result.
    let (_, rows) = grid(&out);
    std::fs::remove_file(out.join("cases").join(format!("{}.json", rows[2][1]))).unwrap();
    let o = run();
    assert!(
        stderr(&o).contains("6 cases: 1 done, 5 reused, 0 failed"),
        "{}",
        stderr(&o)
    );
    assert_eq!(std::fs::read(out.join("grid.csv")).unwrap(), first);
    // A changed system (B's damping) changes the fingerprint: every case reruns.
    let sys = dir.path().join("sys.json");
    let text = std::fs::read_to_string(&sys).unwrap();
    std::fs::write(&sys, text.replace("\"c\": 0.2", "\"c\": 0.25")).unwrap();
    let o = run();
    assert!(
        stderr(&o).contains("6 cases: 6 done, 0 reused, 0 failed"),
        "{}",
        stderr(&o)
    );
    assert_ne!(std::fs::read(out.join("grid.csv")).unwrap(), first);
}

#[test]
fn a_failing_case_is_recorded_and_the_others_run() {
    let dir = tempfile::tempdir().unwrap();
    let spec = setup(dir.path());
    let mut v: Value = serde_json::from_str(&std::fs::read_to_string(&spec).unwrap()).unwrap();
    // m = -1 is refused by the FMU (outside its declared range); m = 1 and 2 run.
    v["axes"] =
        serde_json::json!([{ "name": "m", "targets": ["A.m"], "values": [1.0, -1.0, 2.0] }]);
    std::fs::write(&spec, v.to_string()).unwrap();
    let out = dir.path().join("out");
    let o = cosim(&["sweep", s(&spec), "--output", s(&out), "--quiet"]);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(err.contains("3 cases: 3 done, 0 reused, 1 failed"), "{err}");
    assert!(
        err.contains("failed  case 1") && err.contains("m = -1 is outside its range"),
        "{err}"
    );
    let (header, rows) = grid(&out);
    let st = col(&header, "status");
    let status: Vec<&str> = rows.iter().map(|r| r[st].as_str()).collect();
    assert_eq!(status, ["ok", "failed", "ok"]);
    assert_eq!(rows[1][col(&header, "A.x.max")], "");
    assert!(rows[1][col(&header, "error")].contains("m = -1 is outside its range"));
    // A failed case is reused as finished unless asked to retry it.
    let o = cosim(&["sweep", s(&spec), "--output", s(&out), "--quiet"]);
    assert!(
        stderr(&o).contains("0 done, 3 reused, 1 failed"),
        "{}",
        stderr(&o)
    );
    let o = cosim(&[
        "sweep",
        s(&spec),
        "--output",
        s(&out),
        "--quiet",
        "--retry-failed",
    ]);
    assert!(
        stderr(&o).contains("1 done, 2 reused, 1 failed"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn a_bad_spec_is_one_error_line_naming_the_field() {
    let dir = tempfile::tempdir().unwrap();
    let spec = setup(dir.path());
    let base: Value = serde_json::from_str(&std::fs::read_to_string(&spec).unwrap()).unwrap();
    for (edit, field) in [
        (
            serde_json::json!({"axes": [{"targets": ["A.k_c"], "from": 1.0, "to": 2.0}]}),
            "axes[0].steps",
        ),
        (
            serde_json::json!({"axes": [{"targets": ["A.nope"], "values": [1.0]}]}),
            "axes[0].targets[0]",
        ),
        (
            serde_json::json!({"axes": [{"targets": ["C.k"], "values": [1.0]}]}),
            "axes[0].targets[0]",
        ),
        (
            serde_json::json!({"axes": [{"targets": ["A.k"], "seeds": 3}]}),
            "axes[0].targets[0]",
        ),
        (
            serde_json::json!({"axes": [{"targets": ["A.k"], "values": [1.0], "seeds": 3}]}),
            "axes[0].seeds",
        ),
        (
            serde_json::json!({"axes": [{"targets": ["A.k"], "values": "x"}]}),
            "axes[0].values",
        ),
        (
            serde_json::json!({"outputs": [{"variable": "A.x", "window": [2.0, 1.0]}]}),
            "outputs[0].window",
        ),
        (serde_json::json!({"stopp": 1.0}), "stopp"),
    ] {
        let mut v = base.clone();
        for (k, x) in edit.as_object().unwrap() {
            v[k] = x.clone();
        }
        std::fs::write(&spec, v.to_string()).unwrap();
        let o = cosim(&["sweep", s(&spec), "--output", s(&dir.path().join("o"))]);
        assert_eq!(o.status.code(), Some(1), "{field}");
        let err = stderr(&o);
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(
            err.starts_with("error: ") && err.contains(field),
            "{field}: {err}"
        );
    }
}

#[test]
fn plan_case_and_merge_give_the_grid_of_a_local_run() {
    let dir = tempfile::tempdir().unwrap();
    let spec = setup(dir.path());
    let local = dir.path().join("local");
    let o = cosim(&["sweep", s(&spec), "--output", s(&local), "--quiet"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = dir.path().join("split");
    let o = cosim(&["sweep", s(&spec), "--output", s(&out), "--plan"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let plan = std::fs::read_to_string(out.join("plan.jsonl")).unwrap();
    let lines: Vec<Value> = plan
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 6);
    assert_eq!(lines[3]["index"], 3);
    assert_eq!(
        lines[3]["parameters"],
        serde_json::json!([["A.k_c", 20.0], ["A.c_c", 0.1]])
    );
    assert_eq!(lines[3]["fingerprint"].as_str().unwrap().len(), 16);
    // Nothing run yet: the merge names all six missing, exit status 1.
    let o = cosim(&["sweep", s(&spec), "--output", s(&out), "--merge"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("6 cases: 0 finished (0 failed), 6 missing"),
        "{}",
        stderr(&o)
    );
    assert!(
        stderr(&o).contains("error: 6 of 6 cases missing"),
        "{}",
        stderr(&o)
    );
    for i in [5, 0, 3, 1, 2] {
        let o = cosim(&[
            "sweep",
            s(&spec),
            "--output",
            s(&out),
            "--case",
            &i.to_string(),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    let o = cosim(&["sweep", s(&spec), "--output", s(&out), "--merge"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("missing case 4 ("), "{}", stderr(&o));
    let o = cosim(&["sweep", s(&spec), "--output", s(&out), "--case", "4"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = cosim(&["sweep", s(&spec), "--output", s(&out), "--case", "6"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("the plan has 6 cases"),
        "{}",
        stderr(&o)
    );
    let o = cosim(&["sweep", s(&spec), "--output", s(&out), "--merge"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        std::fs::read_to_string(out.join("grid.csv")).unwrap(),
        std::fs::read_to_string(local.join("grid.csv")).unwrap()
    );
}

#[test]
fn slurm_scripts_name_an_array_of_all_cases_with_absolute_paths() {
    let dir = tempfile::tempdir().unwrap();
    let spec = setup(dir.path());
    let out = dir.path().join("out");
    let o = cosim(&[
        "sweep",
        s(&spec),
        "--output",
        s(&out),
        "--slurm",
        "--mem",
        "200M",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let array = std::fs::read_to_string(out.join("sweep.sbatch")).unwrap();
    let out_abs = out.canonicalize().unwrap();
    for want in [
        "#SBATCH --array=0-5\n".to_string(),
        "#SBATCH --cpus-per-task=1\n".to_string(),
        "#SBATCH --mem=200M\n".to_string(),
        "#SBATCH --time=01:00:00\n".to_string(),
        format!("#SBATCH --output={}/logs/case-%a.out\n", out_abs.display()),
        format!(
            "--output '{}' --case \"$SLURM_ARRAY_TASK_ID\"",
            out_abs.display()
        ),
    ] {
        assert!(array.contains(&want), "{want} not in\n{array}");
    }
    assert!(out.join("logs").is_dir());
    let submit = std::fs::read_to_string(out.join("submit.sh")).unwrap();
    assert!(
        submit.contains("--dependency=afterany:\"$array\""),
        "{submit}"
    );
    assert!(
        std::fs::read_to_string(out.join("merge.sbatch"))
            .unwrap()
            .contains("--merge")
    );
    // After one measured case the time limit follows from it: 3 × t + 1 min, whole minutes.
    let o = cosim(&["sweep", s(&spec), "--output", s(&out), "--case", "0"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = cosim(&["sweep", s(&spec), "--output", s(&out), "--slurm"]);
    assert!(
        stderr(&o).contains("3 × the longest case run before"),
        "{}",
        stderr(&o)
    );
    let array = std::fs::read_to_string(out.join("sweep.sbatch")).unwrap();
    assert!(array.contains("#SBATCH --time=00:02:00\n"), "{array}");
    let o = cosim(&[
        "sweep",
        s(&spec),
        "--output",
        s(&out),
        "--slurm",
        "--time",
        "7",
    ]);
    assert!(o.status.success());
    assert!(
        std::fs::read_to_string(out.join("sweep.sbatch"))
            .unwrap()
            .contains("#SBATCH --time=7\n")
    );
}

#[test]
fn divergence_and_non_convergence_are_recorded() {
    let dir = tempfile::tempdir().unwrap();
    let spec = setup(dir.path());
    let sys = dir.path().join("sys.json");
    let text = std::fs::read_to_string(&sys).unwrap();
    // At most 1 iteration at 1e-13 diverges at the first step (the residual stays above 1e6
    // times its limit: a stop); 4 iterations leave one step above the tolerance (measured
    // 1.7e-9): the case runs to its end and is kept as not converged.
    for (max, status, says) in [
        (1, "failed", "diverged"),
        (4, "not-converged", "did not converge"),
    ] {
        std::fs::write(
            &sys,
            text.replace("\"max\": 50", &format!("\"max\": {max}")),
        )
        .unwrap();
        let out = dir.path().join(format!("out{max}"));
        let o = cosim(&["sweep", s(&spec), "--output", s(&out), "--quiet"]);
        assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
        assert!(
            stderr(&o).contains("6 cases: 6 done, 0 reused, 6 failed"),
            "{}",
            stderr(&o)
        );
        let (header, rows) = grid(&out);
        for r in &rows {
            assert_eq!(r[col(&header, "status")], status);
            assert!(
                r[col(&header, "error")].contains(says),
                "{}",
                r[col(&header, "error")]
            );
            // Statistics of a run that reached its end are kept, of a stopped one not.
            assert_eq!(r[col(&header, "A.x.max")].is_empty(), status == "failed");
        }
    }
}

#[test]
fn a_changed_fmu_or_program_reruns_every_case() {
    let dir = tempfile::tempdir().unwrap();
    let spec = setup(dir.path());
    // A copy of the FMU and of the program that this test may change: bytes appended after a
    // zip archive's end record or an ELF file's sections change neither's meaning.
    let fmu = dir.path().join("osc.fmu");
    std::fs::copy(oscillator_fmu(), &fmu).unwrap();
    let sys = dir.path().join("sys.json");
    let text = std::fs::read_to_string(&sys).unwrap();
    let orig = oscillator_fmu().canonicalize().unwrap();
    std::fs::write(&sys, text.replace(orig.to_str().unwrap(), s(&fmu))).unwrap();
    let exe = dir.path().join("cosim");
    std::fs::copy(env!("CARGO_BIN_EXE_cosim"), &exe).unwrap();
    let out = dir.path().join("out");
    let run = || {
        // ETXTBSY: another test thread's fork may hold the just-written copy open for a moment.
        let o = (0..50)
            .find_map(|_| {
                match Command::new(&exe)
                    .args(["sweep", s(&spec), "--output", s(&out), "--quiet"])
                    .output()
                {
                    Err(e) if e.raw_os_error() == Some(26) => {
                        std::thread::sleep(std::time::Duration::from_millis(20));
                        None
                    }
                    r => Some(r.unwrap()),
                }
            })
            .expect("the copied program stayed busy");
        assert!(o.status.success(), "{}", stderr(&o));
        stderr(&o)
    };
    let append = |p: &Path| {
        let mut bytes = std::fs::read(p).unwrap();
        bytes.push(0);
        std::fs::write(p, bytes).unwrap();
    };
    assert!(run().contains("6 done, 0 reused"));
    assert!(run().contains("0 done, 6 reused"));
    append(&fmu);
    assert!(run().contains("6 done, 0 reused"));
    assert!(run().contains("0 done, 6 reused"));
    append(&exe);
    assert!(run().contains("6 done, 0 reused"));
}

/// An axis may name one of the system's own `parameters`: sweeping the system parameter
/// `mass` (targets A.m and B.m) gives the grid of sweeping A.m and B.m together on one axis.
#[test]
fn an_axis_over_a_system_parameter_equals_one_over_its_targets() {
    let dir = tempfile::tempdir().unwrap();
    let spec_file = setup(dir.path());
    let sys_file = dir.path().join("sys.json");
    let mut sys: Value =
        serde_json::from_str(&std::fs::read_to_string(&sys_file).unwrap()).unwrap();
    for inst in ["A", "B"] {
        sys["fmus"][inst]["parameters"]
            .as_object_mut()
            .unwrap()
            .remove("m");
    }
    sys["parameters"] = serde_json::json!({
        "mass": {"value": 1.0, "unit": "kg", "targets": ["A.m", "B.m"]}
    });
    std::fs::write(
        dir.path().join("sys_param.json"),
        serde_json::to_string_pretty(&sys).unwrap(),
    )
    .unwrap();
    let mut sweep: Value =
        serde_json::from_str(&std::fs::read_to_string(&spec_file).unwrap()).unwrap();
    let masses = serde_json::json!([0.5, 1.5]);
    sweep["axes"] =
        serde_json::json!([{ "name": "mass", "targets": ["A.m", "B.m"], "values": masses }]);
    std::fs::write(
        dir.path().join("direct.json"),
        serde_json::to_string_pretty(&sweep).unwrap(),
    )
    .unwrap();
    sweep["system"] = Value::String("sys_param.json".into());
    sweep["axes"] = serde_json::json!([{ "name": "mass", "targets": ["mass"], "values": masses }]);
    std::fs::write(
        dir.path().join("param.json"),
        serde_json::to_string_pretty(&sweep).unwrap(),
    )
    .unwrap();
    for name in ["direct", "param"] {
        let o = cosim(&[
            "sweep",
            s(&dir.path().join(format!("{name}.json"))),
            "--output",
            s(&dir.path().join(name)),
            "--quiet",
        ]);
        assert!(o.status.success(), "{name}: {}", stderr(&o));
    }
    let (h1, r1) = grid(&dir.path().join("direct"));
    let (h2, r2) = grid(&dir.path().join("param"));
    assert_eq!(h1, h2);
    assert_eq!(r1.len(), 2);
    // Every statistic equal; only the case ids (hashes of the targets) may differ.
    let id = col(&h1, "case");
    for (a, b) in r1.iter().zip(&r2) {
        for (j, (x, y)) in a.iter().zip(b).enumerate() {
            if j != id {
                assert_eq!(x, y, "{}", h1[j]);
            }
        }
    }
    assert_ne!(r1[0], r1[1], "the two masses must give different rows");
    // An axis naming no system parameter is refused naming it.
    sweep["axes"] = serde_json::json!([{ "name": "mass", "targets": ["masse"], "values": masses }]);
    let bad = dir.path().join("bad.json");
    std::fs::write(&bad, serde_json::to_string_pretty(&sweep).unwrap()).unwrap();
    let o = cosim(&[
        "sweep",
        s(&bad),
        "--output",
        s(&dir.path().join("bad")),
        "--quiet",
    ]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("axes[0].targets[0]")
            && stderr(&o).contains("no system parameter \"masse\""),
        "{}",
        stderr(&o)
    );
}

/// The case files in DIR/cases (name, parsed JSON), and any other file found there.
fn case_files(dir: &Path) -> (Vec<(String, Value)>, Vec<String>) {
    let (mut cases, mut other) = (Vec::new(), Vec::new());
    let Ok(entries) = std::fs::read_dir(dir.join("cases")) else {
        return (cases, other);
    };
    for e in entries {
        let name = e.unwrap().file_name().to_string_lossy().into_owned();
        let path = dir.join("cases").join(&name);
        match name.ends_with(".json") && !name.starts_with('.') {
            true => {
                let text = std::fs::read_to_string(&path).unwrap();
                // Every case file is whole: it parses, whenever the sweep was killed.
                let v: Value = serde_json::from_str(&text)
                    .unwrap_or_else(|e| panic!("{name} is not whole JSON ({e}): {text}"));
                cases.push((name, v));
            }
            false => other.push(name),
        }
    }
    (cases, other)
}

/// A sweep killed with SIGKILL mid-run and started again reuses the finished cases, runs the
/// rest, gives the grid of an uninterrupted sweep byte for byte, and leaves no temporary file
/// or folder of the killed process behind (TMPDIR and the cases folder).
#[test]
fn a_sweep_killed_and_restarted_reuses_finished_cases_and_leaves_every_file_whole() {
    let base = tempfile::tempdir().unwrap();
    // Slow enough cases (2e5 steps each, about a second here) to kill the sweep between its
    // second and last case.
    let slow = |dir: &Path| {
        let file = setup(dir);
        let mut spec: Value =
            serde_json::from_str(&std::fs::read_to_string(&file).unwrap()).unwrap();
        spec["stop"] = serde_json::json!(200.0);
        spec["outputs"] = serde_json::json!(["A.x", "B.x"]);
        std::fs::write(&file, spec.to_string()).unwrap();
        file
    };
    let reference = base.path().join("reference");
    std::fs::create_dir(&reference).unwrap();
    let spec = slow(&reference);
    let o = cosim(&[
        "sweep",
        s(&spec),
        "-o",
        s(&reference.join("out")),
        "--jobs",
        "1",
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));

    let d = base.path().join("killed");
    let tmp = d.join("tmp");
    std::fs::create_dir_all(&tmp).unwrap();
    let spec = slow(&d);
    let out = d.join("out");
    let sweep = |out: &Path| {
        Command::new(env!("CARGO_BIN_EXE_cosim"))
            .args(["sweep", s(&spec), "-o", s(out), "--jobs", "1", "--quiet"])
            .env("TMPDIR", &tmp)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap()
    };
    let mut child = sweep(&out);
    let t = std::time::Instant::now();
    while case_files(&out).0.len() < 2 {
        assert!(
            t.elapsed().as_secs() < 300,
            "the sweep finished no two cases in 300 s"
        );
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    child.kill().unwrap();
    let status = child.wait().unwrap();
    assert_eq!(
        std::os::unix::process::ExitStatusExt::signal(&status),
        Some(9)
    );
    let (finished, _) = case_files(&out);
    let k = finished.len();
    assert!(
        (2..6).contains(&k),
        "killed after {k} of 6 cases: make the cases slower"
    );
    assert!(
        !out.join("grid.csv").exists(),
        "grid.csv is written only at the end"
    );
    // What the killed process had unpacked is still in TMPDIR: nothing removed it.
    let left = std::fs::read_dir(&tmp).unwrap().count();
    assert!(
        left > 0,
        "the killed sweep left nothing in TMPDIR to clean up"
    );
    // A temporary case file of a dead process (as a kill mid-write leaves it) and one of a
    // live process (another array task writing now: this test's own pid).
    let mine = cosim::archive::owned_prefix(".sweep");
    let pid = std::process::id().to_string();
    let dead = format!(
        "{}abc123.part",
        mine.replace(&format!("-{pid}-"), "-99999999-")
    );
    let live = format!("{mine}abc123.part");
    std::fs::write(out.join("cases").join(&dead), "{\"half").unwrap();
    std::fs::write(out.join("cases").join(&live), "{\"half").unwrap();

    let o = sweep(&out).wait_with_output().unwrap();
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains(&format!("6 cases: {} done, {k} reused, 0 failed", 6 - k)),
        "{err}"
    );
    assert!(
        err.contains("temporary folder(s) left by cosim processes that were killed"),
        "{err}"
    );
    assert_eq!(
        std::fs::read(out.join("grid.csv")).unwrap(),
        std::fs::read(reference.join("out/grid.csv")).unwrap(),
        "the restarted sweep's grid differs from the uninterrupted one"
    );
    let (finished, other) = case_files(&out);
    assert_eq!(finished.len(), 6);
    assert_eq!(
        other,
        [live],
        "only the live process's temporary file may stay"
    );
    let left: Vec<_> = std::fs::read_dir(&tmp).unwrap().collect();
    assert!(left.is_empty(), "TMPDIR still holds {left:?}");
}
