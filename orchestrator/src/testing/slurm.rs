//! A real one-node Slurm cluster for the sweep tests (orchestrator/tests/slurm.rs,
//! safety/tests/slurm.rs): Slurm installed from Debian's packages if missing (root only; Slurm
//! 22.05 there, where `AuthType=auth/none` with `CredType=cred/none` needs no munge daemon),
//! slurmctld and slurmd started in the foreground as children of the test with a slurm.conf for
//! this host under a temporary folder, and stopped by pid when the [`Cluster`] is dropped — also
//! when the test fails.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

/// stdout and stderr of a finished command, for messages.
pub fn text(o: &Output) -> String {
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

/// Slurm's daemons and client, installed with apt-get if missing; Err(why) where that is
/// impossible (not root), for the test to skip with that message.
pub fn ensure_slurm() -> Result<(), String> {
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

fn slurm_conf(name: &str, dir: &Path, node: &str, cpus: u32, mem: u64, port: u16) -> String {
    let d = dir.display();
    format!(
        "ClusterName={name}\n\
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

/// A running one-node cluster: its folder (slurm.conf, state, spool, logs) and its daemons.
pub struct Cluster {
    dir: PathBuf,
    conf: PathBuf,
    daemons: Vec<Child>,
}

impl Cluster {
    /// Starts a cluster named `name` in `dir` (created) and waits until its node is idle. Its
    /// ports are `port` and `port + 1`: each test takes its own, so that a Slurm already on the
    /// machine, or the other test running at the same time, does not answer.
    pub fn start(name: &str, dir: &Path, port: u16) -> Cluster {
        for d in ["state", "spool"] {
            std::fs::create_dir_all(dir.join(d)).unwrap();
        }
        let node = Command::new("hostname").arg("-s").output().unwrap();
        let node = String::from_utf8_lossy(&node.stdout).trim().to_string();
        let (cpus, mem) = machine();
        let conf = dir.join("slurm.conf");
        std::fs::write(
            &conf,
            slurm_conf(name, dir, &node, cpus, mem.min(4000), port),
        )
        .unwrap();
        let mut cluster = Cluster {
            dir: dir.to_path_buf(),
            conf,
            daemons: Vec::new(),
        };
        cluster.daemons.push(cluster.daemon("slurmctld"));
        std::thread::sleep(Duration::from_millis(500));
        cluster.daemons.push(cluster.daemon("slurmd"));
        cluster.wait_for(
            "the node to be idle (sinfo)",
            Duration::from_secs(30),
            || {
                cluster
                    .cmd("sinfo")
                    .args(["-h", "-o", "%T"])
                    .output()
                    .is_ok_and(|o| String::from_utf8_lossy(&o.stdout).trim() == "idle")
            },
        );
        cluster
    }

    fn daemon(&self, program: &str) -> Child {
        let log = std::fs::File::create(self.dir.join(format!("{program}.out"))).unwrap();
        self.cmd(program)
            .args(["-D", "-f"])
            .arg(&self.conf)
            .stdout(log.try_clone().unwrap())
            .stderr(log)
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start {program}: {e}"))
    }

    /// `program` with SLURM_CONF naming this cluster's slurm.conf.
    pub fn cmd(&self, program: &str) -> Command {
        let mut c = Command::new(program);
        c.env("SLURM_CONF", &self.conf);
        c
    }

    /// Waits until `done`; after `timeout` panics with the daemons' logs.
    pub fn wait_for(&self, what: &str, timeout: Duration, mut done: impl FnMut() -> bool) {
        let until = Instant::now() + timeout;
        while !done() {
            if Instant::now() > until {
                let log = |f: &str| std::fs::read_to_string(self.dir.join(f)).unwrap_or_default();
                panic!(
                    "timed out after {timeout:?} waiting for {what}\n--- slurmctld.log\n{}\n--- slurmd.log\n{}",
                    log("slurmctld.log"),
                    log("slurmd.log")
                );
            }
            std::thread::sleep(Duration::from_millis(250));
        }
    }

    /// `scontrol show job`'s JobState of `job` (empty when unknown).
    pub fn job_state(&self, job: &str) -> String {
        let o = self
            .cmd("scontrol")
            .args(["show", "job", job])
            .output()
            .unwrap();
        let t = String::from_utf8_lossy(&o.stdout).into_owned();
        t.split_whitespace()
            .find_map(|w| w.strip_prefix("JobState=").map(String::from))
            .unwrap_or_default()
    }

    /// Runs DIR/submit.sh (written by `--slurm`) and returns the ids of the array job and of
    /// the merge job it printed.
    pub fn submit(&self, submit: &Path) -> (String, String) {
        let o = self.cmd("sh").arg(submit).output().unwrap();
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
        (id_after("array job "), id_after("merge job "))
    }

    /// Waits (up to `timeout`) until `job` has ended and returns its final state.
    pub fn wait_for_job(&self, job: &str, timeout: Duration) -> String {
        self.wait_for(&format!("job {job} to end"), timeout, || {
            matches!(
                self.job_state(job).as_str(),
                "COMPLETED" | "FAILED" | "CANCELLED" | "TIMEOUT"
            )
        });
        self.job_state(job)
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        for c in &mut self.daemons {
            // SIGTERM lets slurmctld stop its slurmscriptd helper, which SIGKILL would orphan.
            let _ = Command::new("kill").arg(c.id().to_string()).status();
        }
        let until = Instant::now() + Duration::from_secs(10);
        for c in &mut self.daemons {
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
