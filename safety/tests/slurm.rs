//! `crosswind sweep --slurm` on a real one-node Slurm cluster, the one
//! orchestrator/tests/slurm.rs uses (`cosim::testing::slurm`: Slurm installed from Debian's
//! packages if missing, root only; slurmctld and slurmd in the foreground as children of the
//! test, with a slurm.conf for this host under a temporary folder): a short high-pier sweep with one
//! bisection chain is submitted through <output>/submit.sh, and the merge job's grid.csv,
//! samples.csv, critical.csv, critical_seeds.csv and safety_zone.svg must equal those of a local
//! `crosswind sweep` of the same spec byte for byte. Skipped, with a message, only where Slurm
//! cannot be installed.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use cosim::testing::slurm::{Cluster, ensure_slurm, text};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A spec of the high-pier system cut to 0.2 s: one train speed, two wind speeds, one sample,
/// one bisection chain of three runs (2 grid tasks and 1 chain task).
fn setup(dir: &Path, output: &str) -> PathBuf {
    let spec = serde_json::json!({
        "system": root().join("examples/high_pier_8ms_80kmh.json").canonicalize().unwrap(),
        "output": output,
        "grid": [
            {"label": "train speed", "targets": ["vehicle.speed", "track.speed"],
             "values": [22.222222], "scale": 3.6, "unit": "km/h"},
            {"label": "wind speed", "targets": ["wind.U_ref"], "values": [0.0, 40.0], "unit": "m/s"}
        ],
        "critical": {
            "axis": {"label": "wind speed", "targets": ["wind.U_ref"], "unit": "m/s"},
            "lo": 0.0, "hi": 40.0, "tolerance": 20.0, "indices": []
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

#[test]
fn a_crosswind_sweep_on_a_one_node_slurm_cluster_equals_the_local_sweep() {
    for f in ["wind", "vehicle", "track", "bridge"] {
        let fmu = root().join(format!("target/fmus/{f}.fmu"));
        assert!(
            fmu.exists(),
            "{} missing: run `cargo xtask package`",
            fmu.display()
        );
    }
    if let Err(why) = ensure_slurm() {
        println!("SKIPPED: the Slurm test needs Slurm: {why}");
        eprintln!("SKIPPED: the Slurm test needs Slurm: {why}");
        return;
    }
    let started = Instant::now();
    let tmp = tempfile::tempdir().unwrap();
    // Ports of its own (the cosim test takes the even ones).
    let port = 20001 + (std::process::id() % 19999) as u16 * 2;
    let cluster = Cluster::start("crosswindtest", &tmp.path().join("slurm"), port);
    println!("cluster up after {:.1} s", started.elapsed().as_secs_f64());

    let work = tmp.path().join("work");
    std::fs::create_dir_all(&work).unwrap();
    let crosswind = env!("CARGO_BIN_EXE_crosswind");
    let local = setup(&work, "local");
    let o = Command::new(crosswind)
        .args(["sweep", s(&local), "--quiet"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let spec = setup(&work, "slurm");
    let out = work.join("slurm");
    let o = Command::new(crosswind)
        .args(["sweep", s(&spec), "--slurm", "--mem", "300M"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    assert!(
        text(&o).contains("3 tasks (2 grid cases, 1 bisection chains)"),
        "{}",
        text(&o)
    );
    let (array, merge) = cluster.submit(&out.join("submit.sh"));
    let state = cluster.wait_for_job(&merge, Duration::from_secs(600));
    let merge_log = std::fs::read_to_string(out.join("logs/merge.out")).unwrap_or_default();
    println!(
        "array job {array} and merge job {merge} done after {:.1} s; merge said:\n{merge_log}",
        started.elapsed().as_secs_f64()
    );
    assert_eq!(state, "COMPLETED", "merge job: {merge_log}");
    assert!(
        merge_log.contains("3 tasks: 3 finished, 0 failed, 0 missing"),
        "{merge_log}"
    );
    for i in 0..3 {
        let log = std::fs::read_to_string(out.join(format!("logs/task-{i}.out"))).unwrap();
        assert!(
            log.contains(&format!("task {i} (")) && log.contains("done in"),
            "{log}"
        );
    }
    for f in [
        "grid.csv",
        "samples.csv",
        "critical.csv",
        "critical_seeds.csv",
        "safety_zone.svg",
    ] {
        assert_eq!(
            std::fs::read_to_string(out.join(f)).unwrap(),
            std::fs::read_to_string(work.join("local").join(f)).unwrap(),
            "{f} differs between the Slurm run and the local one"
        );
    }
    drop(cluster);
}
