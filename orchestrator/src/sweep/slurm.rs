//! A sweep as a Slurm array job (one task per case) and a merge job that runs after it.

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

/// A time limit of a task from a measured case: three times the longest case plus a minute
/// (a loaded node, a cold file cache), whole minutes.
pub fn time_limit(case_seconds: f64) -> String {
    let minutes = ((3.0 * case_seconds + 60.0) / 60.0).ceil().max(1.0) as u64;
    format!("{:02}:{:02}:00", minutes / 60, minutes % 60)
}

/// Quotes `s` for a POSIX shell.
fn sh(s: &Path) -> String {
    format!("'{}'", s.display().to_string().replace('\'', r"'\''"))
}

fn absolute(p: &Path) -> Result<PathBuf> {
    std::path::absolute(p).with_context(|| format!("cannot make {} absolute", p.display()))
}

/// Writes DIR/sweep.sbatch, DIR/merge.sbatch, DIR/submit.sh and DIR/plan.jsonl, and creates
/// DIR/logs/. `time` is a Slurm time limit; None takes it from a case run before in DIR
/// ([`Sweep::measured_case_time`]), else one hour. `mem` is the memory of one task.
pub fn write(sweep: &Sweep, dir: &Path, time: Option<&str>, mem: &str) -> Result<SlurmFiles> {
    if mem.is_empty() || mem.contains(char::is_whitespace) {
        bail!("--mem {mem:?}: give a Slurm memory size such as 500M or 2G");
    }
    std::fs::create_dir_all(dir.join("logs"))
        .with_context(|| format!("cannot create {}", dir.join("logs").display()))?;
    sweep.write_plan(dir)?;
    let dir = absolute(dir)?.canonicalize()?;
    let spec = absolute(&sweep.file)?.canonicalize()?;
    let exe = std::env::current_exe()
        .context("cannot find the running program")?
        .canonicalize()?;
    let (time, time_source) = match (time, sweep.measured_case_time(&dir)) {
        (Some(t), _) => (t.to_string(), "--time".to_string()),
        (None, Some(s)) => (
            time_limit(s),
            format!("3 × the longest case run before ({s:.2} s) + 1 min"),
        ),
        (None, None) => (
            "01:00:00".to_string(),
            "default: no case was run before (run one with --case 0, or give --time)".to_string(),
        ),
    };
    let n = sweep.cases.len();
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
         #SBATCH --job-name=cosim-sweep\n\
         #SBATCH --array=0-{last}\n\
         #SBATCH --ntasks=1\n\
         #SBATCH --cpus-per-task=1\n\
         #SBATCH --mem={mem}\n\
         #SBATCH --time={time}\n\
         #SBATCH --output={logs}/case-%a.out\n\
         # One task per case ({n} cases); each writes its DIR/cases/<case>.json itself; a\n\
         # case finished before with the same fingerprint is not rerun.\n\
         exec {exe} sweep {spec_q} --output {dir_q} --case \"$SLURM_ARRAY_TASK_ID\" --quiet\n",
        last = n - 1,
        logs = logs.display(),
        exe = sh(&exe),
        spec_q = sh(&spec),
        dir_q = sh(&dir),
    );
    let merge = format!(
        "#!/bin/bash\n\
         #SBATCH --job-name=cosim-sweep-merge\n\
         #SBATCH --ntasks=1\n\
         #SBATCH --cpus-per-task=1\n\
         #SBATCH --mem=500M\n\
         #SBATCH --time=00:10:00\n\
         #SBATCH --output={logs}/merge.out\n\
         # Collects cases/ into grid.csv; lists the failed and missing cases (exit status 1 if\n\
         # any is missing, 3 if any failed).\n\
         exec {exe} sweep {spec_q} --output {dir_q} --merge\n",
        logs = logs.display(),
        exe = sh(&exe),
        spec_q = sh(&spec),
        dir_q = sh(&dir),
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
        time,
        time_source,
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
