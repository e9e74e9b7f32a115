//! `cosim sweep --slurm` on a real one-node Slurm cluster (`cosim::testing::slurm`: Slurm is
//! installed from Debian's packages if missing, root only; slurmctld and slurmd run in the
//! foreground as children of the test with a slurm.conf for this host under a temporary
//! folder, stopped by pid at the end): the two-mass sweep is
//! submitted through DIR/submit.sh, and the merged DIR/grid.csv must equal that of a local
//! `cosim sweep` of the same spec byte for byte. Skipped, with a message, only where Slurm
//! cannot be installed.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use cosim::testing::oscillator_fmu;
use cosim::testing::slurm::{Cluster, ensure_slurm, text};
use serde_json::Value;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Writes DIR/sys.json and DIR/sweep.json (the two-mass example on the packaged FMU).
fn setup(dir: &Path) -> PathBuf {
    let mut sys: Value = serde_json::from_str(
        &std::fs::read_to_string(root().join("examples/two_mass/iterative.json")).unwrap(),
    )
    .unwrap();
    let fmu = oscillator_fmu().canonicalize().unwrap();
    for inst in ["A", "B"] {
        sys["fmus"][inst]["path"] = Value::String(fmu.display().to_string());
    }
    std::fs::write(dir.join("sys.json"), sys.to_string()).unwrap();
    let mut sweep: Value = serde_json::from_str(
        &std::fs::read_to_string(root().join("examples/two_mass/sweep.json")).unwrap(),
    )
    .unwrap();
    sweep["system"] = Value::String("sys.json".into());
    let file = dir.join("sweep.json");
    std::fs::write(&file, sweep.to_string()).unwrap();
    file
}

#[test]
fn a_sweep_on_a_one_node_slurm_cluster_equals_the_local_sweep() {
    if let Err(why) = ensure_slurm() {
        println!("SKIPPED: the Slurm test needs Slurm: {why}");
        eprintln!("SKIPPED: the Slurm test needs Slurm: {why}");
        return;
    }
    let started = Instant::now();
    let tmp = tempfile::tempdir().unwrap();
    // Ports of its own (the crosswind test takes the odd ones).
    let port = 20000 + (std::process::id() % 20000) as u16 * 2;
    let cluster = Cluster::start("cosimtest", &tmp.path().join("slurm"), port);
    println!("cluster up after {:.1} s", started.elapsed().as_secs_f64());

    let work = tmp.path().join("work");
    std::fs::create_dir_all(&work).unwrap();
    let spec = setup(&work);
    let cosim = env!("CARGO_BIN_EXE_cosim");
    let local = work.join("local");
    let o = Command::new(cosim)
        .args(["sweep", s(&spec), "--output", s(&local), "--quiet"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let out = work.join("slurm");
    let o = Command::new(cosim)
        .args([
            "sweep",
            s(&spec),
            "--output",
            s(&out),
            "--slurm",
            "--mem",
            "200M",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let (array, merge) = cluster.submit(&out.join("submit.sh"));
    let state = cluster.wait_for_job(&merge, Duration::from_secs(180));
    let merge_log = std::fs::read_to_string(out.join("logs/merge.out")).unwrap_or_default();
    println!(
        "array job {array} and merge job {merge} done after {:.1} s; merge said:\n{merge_log}",
        started.elapsed().as_secs_f64()
    );
    assert_eq!(state, "COMPLETED", "merge job: {merge_log}");
    assert!(
        merge_log.contains("6 cases: 6 finished (0 failed), 0 missing"),
        "{merge_log}"
    );
    for i in 0..6 {
        let log = std::fs::read_to_string(out.join(format!("logs/case-{i}.out"))).unwrap();
        assert!(
            log.contains(&format!("case {i} (")) && log.contains("done in"),
            "{log}"
        );
    }
    assert_eq!(
        std::fs::read_to_string(out.join("grid.csv")).unwrap(),
        std::fs::read_to_string(local.join("grid.csv")).unwrap()
    );
    drop(cluster);
}
