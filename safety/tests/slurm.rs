//! `crosswind sweep --slurm` on a real one-node Slurm cluster, set up as
//! orchestrator/tests/slurm.rs sets up its own (Slurm installed from Debian's packages if
//! missing, root only; slurmctld and slurmd in the foreground as children of the test, with a
//! slurm.conf for this host under a temporary folder): a short high-pier sweep with one
//! bisection chain is submitted through <output>/submit.sh, and the merge job's grid.csv,
//! samples.csv, critical.csv, critical_seeds.csv and safety_zone.svg must equal those of a local
//! `crosswind sweep` of the same spec byte for byte. Skipped, with a message, only where Slurm
//! cannot be installed.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// Whether `program` is on the PATH (its exit status does not tell: the clients fail `-V`
/// without a slurm.conf).
fn found(program: &str) -> bool {
    Command::new(program)
        .arg("-V")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok()
}

/// Slurm's daemons and client, installed if missing; Err(why) where that is impossible.
fn ensure_slurm() -> Result<(), String> {
    if ["slurmctld", "slurmd", "sbatch", "sinfo", "squeue"]
        .iter()
        .all(|p| found(p))
    {
        return Ok(());
    }
    let uid = Command::new("id")
        .arg("-u")
        .output()
        .map_err(|e| e.to_string())?;
    if String::from_utf8_lossy(&uid.stdout).trim() != "0" {
        return Err("Slurm is not installed and installing it needs root".into());
    }
    eprintln!("slurm test: installing slurmctld slurmd slurm-client with apt-get");
    let apt = |args: &[&str]| {
        Command::new("apt-get")
            .args(args)
            .env("DEBIAN_FRONTEND", "noninteractive")
            .output()
            .map_err(|e| format!("apt-get: {e}"))
    };
    let o = apt(&["install", "-y", "slurmctld", "slurmd", "slurm-client"])?;
    if !o.status.success() {
        // The package lists may be missing or stale in a fresh container.
        let _ = apt(&["update"]);
        let o = apt(&["install", "-y", "slurmctld", "slurmd", "slurm-client"])?;
        if !o.status.success() {
            return Err(format!("apt-get install failed: {}", text(&o)));
        }
    }
    Ok(())
}

/// The daemons: stopped (SIGTERM, then SIGKILL) when dropped, also when the test fails.
struct Daemons(Vec<Child>);

impl Drop for Daemons {
    fn drop(&mut self) {
        for c in &mut self.0 {
            // SIGTERM lets slurmctld stop its slurmscriptd helper, which SIGKILL would orphan.
            let _ = Command::new("kill").arg(c.id().to_string()).status();
        }
        let until = Instant::now() + Duration::from_secs(10);
        for c in &mut self.0 {
            while Instant::now() < until {
                if let Ok(Some(_)) = c.try_wait() {
                    break;
                }
                std::thread::sleep(Duration::from_millis(100));
            }
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// `slurmd -C`'s CPUs and RealMemory (MB).
fn machine() -> (u32, u64) {
    let o = Command::new("slurmd").arg("-C").output().unwrap();
    let t = String::from_utf8_lossy(&o.stdout).into_owned();
    let field = |k: &str| -> String {
        t.split_whitespace()
            .find_map(|w| w.strip_prefix(&format!("{k}=")).map(String::from))
            .unwrap_or_else(|| panic!("no {k} in slurmd -C: {t}"))
    };
    (
        field("CPUs").parse().unwrap(),
        field("RealMemory").parse().unwrap(),
    )
}

fn slurm_conf(dir: &Path, node: &str, cpus: u32, mem: u64, port: u16) -> String {
    let d = dir.display();
    format!(
        "ClusterName=crosswindtest\n\
         SlurmctldHost=localhost\n\
         SlurmUser=root\n\
         SlurmdUser=root\n\
         AuthType=auth/none\n\
         CredType=cred/none\n\
         MpiDefault=none\n\
         ProctrackType=proctrack/linuxproc\n\
         TaskPlugin=task/none\n\
         JobAcctGatherType=jobacct_gather/none\n\
         AccountingStorageType=accounting_storage/none\n\
         SelectType=select/cons_tres\n\
         SelectTypeParameters=CR_Core_Memory\n\
         SchedulerType=sched/backfill\n\
         SchedulerParameters=bf_interval=1\n\
         DependencyParameters=kill_invalid_depend\n\
         ReturnToService=2\n\
         StateSaveLocation={d}/state\n\
         SlurmdSpoolDir={d}/spool\n\
         SlurmctldPidFile={d}/slurmctld.pid\n\
         SlurmdPidFile={d}/slurmd.pid\n\
         SlurmctldPort={port}\n\
         SlurmdPort={}\n\
         SlurmctldLogFile={d}/slurmctld.log\n\
         SlurmdLogFile={d}/slurmd.log\n\
         NodeName={node} NodeAddr=127.0.0.1 CPUs={cpus} RealMemory={mem} State=UNKNOWN\n\
         PartitionName=test Nodes={node} Default=YES MaxTime=INFINITE State=UP\n",
        port + 1
    )
}

fn wait_for(what: &str, timeout: Duration, mut done: impl FnMut() -> bool, logs: &Path) {
    let until = Instant::now() + timeout;
    while !done() {
        if Instant::now() > until {
            let log = |f: &str| std::fs::read_to_string(logs.join(f)).unwrap_or_default();
            panic!(
                "timed out after {timeout:?} waiting for {what}\n--- slurmctld.log\n{}\n--- slurmd.log\n{}",
                log("slurmctld.log"),
                log("slurmd.log")
            );
        }
        std::thread::sleep(Duration::from_millis(250));
    }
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
    let cluster = tmp.path().join("slurm");
    for d in ["state", "spool"] {
        std::fs::create_dir_all(cluster.join(d)).unwrap();
    }
    let node = Command::new("hostname").arg("-s").output().unwrap();
    let node = String::from_utf8_lossy(&node.stdout).trim().to_string();
    let (cpus, mem) = machine();
    // Ports of their own, so that a Slurm already on the machine (or the cosim test's) does not
    // answer.
    let port = 20001 + (std::process::id() % 19999) as u16 * 2;
    let conf = cluster.join("slurm.conf");
    std::fs::write(
        &conf,
        slurm_conf(&cluster, &node, cpus, mem.min(4000), port),
    )
    .unwrap();
    let cmd = |program: &str| {
        let mut c = Command::new(program);
        c.env("SLURM_CONF", &conf);
        c
    };
    let daemon = |program: &str| {
        let log = std::fs::File::create(cluster.join(format!("{program}.out"))).unwrap();
        cmd(program)
            .args(["-D", "-f", s(&conf)])
            .stdout(log.try_clone().unwrap())
            .stderr(log)
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start {program}: {e}"))
    };
    let mut daemons = Daemons(vec![daemon("slurmctld")]);
    std::thread::sleep(Duration::from_millis(500));
    daemons.0.push(daemon("slurmd"));
    wait_for(
        "the node to be idle (sinfo)",
        Duration::from_secs(30),
        || {
            cmd("sinfo")
                .args(["-h", "-o", "%T"])
                .output()
                .is_ok_and(|o| String::from_utf8_lossy(&o.stdout).trim() == "idle")
        },
        &cluster,
    );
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
    let o = cmd("sh").arg(out.join("submit.sh")).output().unwrap();
    assert!(o.status.success(), "submit.sh: {}", text(&o));
    let said = text(&o);
    println!("{}", said.trim());
    let id_after = |key: &str| -> String {
        said.split(key)
            .nth(1)
            .unwrap_or_else(|| panic!("no {key:?} in {said}"))
            .chars()
            .take_while(char::is_ascii_digit)
            .collect()
    };
    let (array, merge) = (id_after("array job "), id_after("merge job "));
    let state = |job: &str| -> String {
        let o = cmd("scontrol").args(["show", "job", job]).output().unwrap();
        let t = String::from_utf8_lossy(&o.stdout).into_owned();
        t.split_whitespace()
            .find_map(|w| w.strip_prefix("JobState=").map(String::from))
            .unwrap_or_default()
    };
    wait_for(
        "the merge job to end",
        Duration::from_secs(600),
        || {
            matches!(
                state(&merge).as_str(),
                "COMPLETED" | "FAILED" | "CANCELLED" | "TIMEOUT"
            )
        },
        &cluster,
    );
    let merge_log = std::fs::read_to_string(out.join("logs/merge.out")).unwrap_or_default();
    println!(
        "array job {array} and merge job {merge} done after {:.1} s; merge said:\n{merge_log}",
        started.elapsed().as_secs_f64()
    );
    assert_eq!(state(&merge), "COMPLETED", "merge job: {merge_log}");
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
    drop(daemons);
}
