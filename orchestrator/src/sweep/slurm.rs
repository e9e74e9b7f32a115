//! A sweep as a Slurm array job (one task per case) and a merge job that runs after it.
//!
//! [`write_array`] writes the scripts of any array of tasks (it is reused by `crosswind sweep`,
//! whose tasks are cases and bisection chains); [`write`] is `cosim sweep`'s use of it.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};

use super::Sweep;

/// Slurm's default `MaxArraySize` is 1001: array indices above 1000 are refused at submission.
const DEFAULT_MAX_ARRAY_INDEX: usize = 1000;

/// What `--slurm` wrote.
#[derive(Debug)]
pub struct SlurmFiles {
    /// DIR/sweep.sbatch, the array job.
    pub array: PathBuf,
    /// DIR/merge.sbatch.
    pub merge: PathBuf,
    /// DIR/submit.sh: submits both, the merge depending on the array.
    pub submit: PathBuf,
    /// The time limit of a task, as given to `--time`.
    pub time: String,
    /// Where the time limit came from.
    pub time_source: String,
    /// Warnings (e.g. an array larger than Slurm's default limit).
    pub warnings: Vec<String>,
}

/// An array job of `tasks` tasks and its merge, as [`write_array`] writes them.
#[derive(Debug, Clone)]
pub struct ArrayJob {
    /// Job name of the array; the merge's is `<name>-merge`.
    pub name: String,
    /// Number of tasks (array indices 0 to tasks − 1).
    pub tasks: usize,
    /// What a task is, for the log names (`logs/<unit>-<i>.out`).
    pub unit: String,
    /// Memory of one task (Slurm format).
    pub mem: String,
    /// The time limit of one task (Slurm format).
    pub time: String,
    /// Where the time limit came from (reported, not written).
    pub time_source: String,
    /// Comment lines of the array script (each starting with `#`, ending in a newline).
    pub task_comment: String,
    /// The command of task `$SLURM_ARRAY_TASK_ID` (quoted for the shell).
    pub task_command: String,
    /// Comment lines of the merge script.
    pub merge_comment: String,
    /// The merge command.
    pub merge_command: String,
}

/// A time limit of a task from a measured case: three times the longest case plus a minute
/// (a loaded node, a cold file cache), whole minutes.
pub fn time_limit(case_seconds: f64) -> String {
    let minutes = ((3.0 * case_seconds + 60.0) / 60.0).ceil().max(1.0) as u64;
    format!("{:02}:{:02}:00", minutes / 60, minutes % 60)
}

/// The time limit of a task and where it came from: `time` if given, else from a measured
/// task time (seconds, and how it was measured), else one hour.
pub fn choose_time(time: Option<&str>, measured: Option<(f64, String)>) -> (String, String) {
    match (time, measured) {
        (Some(t), _) => (t.to_string(), "--time".to_string()),
        (None, Some((s, how))) => (time_limit(s), format!("3 × {how} + 1 min")),
        (None, None) => (
            "01:00:00".to_string(),
            "default: no case was run before (run one with --case 0, or give --time)".to_string(),
        ),
    }
}

/// Checks a `--mem` value.
pub fn check_mem(mem: &str) -> Result<()> {
    if mem.is_empty() || mem.contains(char::is_whitespace) {
        bail!("--mem {mem:?}: give a Slurm memory size such as 500M or 2G");
    }
    Ok(())
}

/// Quotes `s` for a POSIX shell.
pub fn sh(s: &Path) -> String {
    format!("'{}'", s.display().to_string().replace('\'', r"'\''"))
}

/// `p` absolute and with symbolic links resolved (it must exist): the path every node sees.
pub fn absolute(p: &Path) -> Result<PathBuf> {
    std::path::absolute(p)
        .and_then(|p| p.canonicalize())
        .with_context(|| format!("cannot make {} absolute", p.display()))
}

/// The running program, absolute.
pub fn program() -> Result<PathBuf> {
    Ok(std::env::current_exe()
        .context("cannot find the running program")?
        .canonicalize()?)
}

/// Writes DIR/sweep.sbatch, DIR/merge.sbatch and DIR/submit.sh for `job` and creates
/// DIR/logs/. `dir` must exist.
pub fn write_array(dir: &Path, job: &ArrayJob) -> Result<SlurmFiles> {
    check_mem(&job.mem)?;
    std::fs::create_dir_all(dir.join("logs"))
        .with_context(|| format!("cannot create {}", dir.join("logs").display()))?;
    let dir = absolute(dir)?;
    let n = job.tasks;
    if n == 0 {
        bail!("the plan has no tasks");
    }
    let mut warnings = Vec::new();
    if n - 1 > DEFAULT_MAX_ARRAY_INDEX {
        warnings.push(format!(
            "the array has indices 0-{} but Slurm's default MaxArraySize allows 0-{DEFAULT_MAX_ARRAY_INDEX}: \
             ask for a larger MaxArraySize or split the sweep",
            n - 1
        ));
    }
    let logs = dir.join("logs");
    let array = format!(
        "#!/bin/bash\n\
         #SBATCH --job-name={name}\n\
         #SBATCH --array=0-{last}\n\
         #SBATCH --ntasks=1\n\
         #SBATCH --cpus-per-task=1\n\
         #SBATCH --mem={mem}\n\
         #SBATCH --time={time}\n\
         #SBATCH --output={logs}/{unit}-%a.out\n\
         {comment}\
         exec {command}\n",
        name = job.name,
        last = n - 1,
        mem = job.mem,
        time = job.time,
        logs = logs.display(),
        unit = job.unit,
        comment = job.task_comment,
        command = job.task_command,
    );
    let merge = format!(
        "#!/bin/bash\n\
         #SBATCH --job-name={name}-merge\n\
         #SBATCH --ntasks=1\n\
         #SBATCH --cpus-per-task=1\n\
         #SBATCH --mem=500M\n\
         #SBATCH --time=00:10:00\n\
         #SBATCH --output={logs}/merge.out\n\
         {comment}\
         exec {command}\n",
        name = job.name,
        logs = logs.display(),
        comment = job.merge_comment,
        command = job.merge_command,
    );
    let submit = format!(
        "#!/bin/sh\n\
         # Submits the array job, then the merge, which runs once every task has ended (afterany:\n\
         # failed tasks too, so that the merge can report them).\n\
         set -e\n\
         array=$(sbatch --parsable {array_q})\n\
         array=${{array%%;*}}\n\
         merge=$(sbatch --parsable --dependency=afterany:\"$array\" {merge_q})\n\
         echo \"array job $array ({n} tasks), merge job $merge; logs in {logs}\"\n",
        array_q = sh(&dir.join("sweep.sbatch")),
        merge_q = sh(&dir.join("merge.sbatch")),
        logs = logs.display(),
    );
    let files = SlurmFiles {
        array: dir.join("sweep.sbatch"),
        merge: dir.join("merge.sbatch"),
        submit: dir.join("submit.sh"),
        time: job.time.clone(),
        time_source: job.time_source.clone(),
        warnings,
    };
    super::write_atomic(&files.array, array.as_bytes())?;
    super::write_atomic(&files.merge, merge.as_bytes())?;
    super::write_atomic(&files.submit, submit.as_bytes())?;
    use std::os::unix::fs::PermissionsExt as _;
    std::fs::set_permissions(&files.submit, std::fs::Permissions::from_mode(0o755))
        .with_context(|| format!("cannot make {} executable", files.submit.display()))?;
    Ok(files)
}

/// Writes DIR/sweep.sbatch, DIR/merge.sbatch, DIR/submit.sh and DIR/plan.jsonl, and creates
/// DIR/logs/. `time` is a Slurm time limit; None takes it from a case run before in DIR
/// ([`Sweep::measured_case_time`]), else one hour. `mem` is the memory of one task.
pub fn write(sweep: &Sweep, dir: &Path, time: Option<&str>, mem: &str) -> Result<SlurmFiles> {
    check_mem(mem)?;
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    sweep.write_plan(dir)?;
    let dir = absolute(dir)?;
    let spec = absolute(&sweep.file)?;
    let exe = program()?;
    let measured = sweep
        .measured_case_time(&dir)
        .map(|s| (s, format!("the longest case run before ({s:.2} s)")));
    let (time, time_source) = choose_time(time, measured);
    let n = sweep.cases.len();
    let job = ArrayJob {
        name: "cosim-sweep".into(),
        tasks: n,
        unit: "case".into(),
        mem: mem.to_string(),
        time,
        time_source,
        task_comment: format!(
            "# One task per case ({n} cases); each writes its DIR/cases/<case>.json itself; a\n\
             # case finished before with the same fingerprint is not rerun.\n"
        ),
        task_command: format!(
            "{} sweep {} --output {} --case \"$SLURM_ARRAY_TASK_ID\" --quiet",
            sh(&exe),
            sh(&spec),
            sh(&dir)
        ),
        merge_comment: "# Collects cases/ into grid.csv; lists the failed and missing cases (exit status 1 if\n\
                        # any is missing, 3 if any failed).\n"
            .into(),
        merge_command: format!("{} sweep {} --output {} --merge", sh(&exe), sh(&spec), sh(&dir)),
    };
    write_array(&dir, &job)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn time_limits_round_up_to_minutes() {
        assert_eq!(time_limit(0.0), "00:01:00");
        assert_eq!(time_limit(0.5), "00:02:00");
        assert_eq!(time_limit(20.0), "00:02:00");
        assert_eq!(time_limit(1200.0), "01:01:00");
    }
}
