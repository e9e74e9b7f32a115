//! Results: a CSV file written as the run goes (with the `csv` crate) (header `time,<instance>.<variable>,…`), flushed
//! at least once a second and whenever the run ends, so a failed run keeps every row up to the
//! failure; and a sidecar JSON (`<csv>.json`) with the system, settings, versions and statistics.
//!
//! Output safety (docs/cosim.md §3): both files are written to temporary files in the target's
//! folder and renamed into place when the run ends, failed or not; an exclusive lock on
//! `<csv>.lock` (holding the pid of its run) keeps a second run off the same output; and no
//! output may be an input of the run.

use std::fs::File;
use std::io::{Read, Seek, Write};
use std::os::unix::fs::MetadataExt;
use std::os::unix::io::AsRawFd;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};

use crate::observe::{Finish, Observer};
use crate::run::{Sidecar, Versions};
use crate::system::System;

/// Streaming CSV writer into a temporary file beside `path`, renamed to `path` by
/// [`CsvWriter::finish`]; dropped unfinished, the temporary file is removed.
pub struct CsvWriter {
    out: csv::Writer<File>,
    path: PathBuf,
    temp: tempfile::TempPath,
    last_flush: Instant,
    every: u64,
    rows: u64,
    // Reused for every number: the values are formatted here, not by the csv crate, whose own
    // float formatting differs from Rust's `{:?}` that the results have always been written in.
    field: String,
}

impl CsvWriter {
    /// Creates the folder of `path` and a temporary file there, and writes the header.
    pub fn create(path: &Path, names: &[String], every: u64) -> Result<CsvWriter> {
        let (file, temp) = temp_beside(path)?;
        let mut out = csv::Writer::from_writer(file);
        // The csv crate quotes a name with a comma, quote or line break as RFC 4180 asks.
        out.write_record(std::iter::once("time").chain(names.iter().map(String::as_str)))
            .and_then(|()| out.flush().map_err(csv::Error::from))
            .with_context(|| format!("cannot write {}", path.display()))?;
        Ok(CsvWriter {
            out,
            path: path.to_path_buf(),
            temp,
            last_flush: Instant::now(),
            every: every.max(1),
            rows: 0,
            field: String::new(),
        })
    }

    /// Writes the row of step `n` at time `t` if n is a multiple of `every` (or `force`).
    /// Values are written with Rust's shortest round-trip formatting (no precision lost).
    pub fn row(&mut self, n: u64, t: f64, values: &[f64], force: bool) -> Result<()> {
        use std::fmt::Write as _;
        if !force && !n.is_multiple_of(self.every) {
            return Ok(());
        }
        for v in std::iter::once(&t).chain(values) {
            self.field.clear();
            write!(self.field, "{v:?}").expect("writing to a String");
            self.out.write_field(&self.field)?;
        }
        // An empty record ends the one written field by field.
        self.out.write_record(None::<&[u8]>)?;
        self.rows += 1;
        if self.last_flush.elapsed().as_secs_f64() >= 1.0 {
            self.flush()?;
        }
        Ok(())
    }

    /// Flushes to disk.
    pub fn flush(&mut self) -> Result<()> {
        self.out
            .flush()
            .with_context(|| format!("cannot write {}", self.path.display()))?;
        self.last_flush = Instant::now();
        Ok(())
    }

    /// Rows written.
    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// Flushes and renames the temporary file to the CSV path.
    pub fn finish(mut self) -> Result<()> {
        self.flush()?;
        let CsvWriter {
            out, path, temp, ..
        } = self;
        drop(out);
        temp.persist(&path)
            .with_context(|| format!("cannot rename the results into {}", path.display()))?;
        Ok(())
    }
}

/// The results CSV of a system and its sidecar JSON, as an [`Observer`]: what `cosim run`
/// writes ([`crate::run::run`]).
///
/// [`CsvFile::new`] refuses an output that is an input of the run, locks the output against
/// other runs ([`OutputLock`], held until the `CsvFile` is dropped) and removes the previous
/// run's sidecar; [`Observer::start`] opens the temporary CSV beside its final name and writes
/// the header; [`Observer::finish`] renames it into place, failed or not, and writes the
/// sidecar (with the error, if any).
pub struct CsvFile<'a> {
    system: &'a System,
    sidecar: PathBuf,
    writer: Option<CsvWriter>,
    _lock: OutputLock,
}

impl<'a> CsvFile<'a> {
    /// Checks, locks and clears the output of `system` (its `output` path).
    pub fn new(system: &'a System) -> Result<CsvFile<'a>> {
        check_outputs_are_not_inputs(&system.output, &system.inputs)?;
        let lock = OutputLock::acquire(&system.output)?;
        let sidecar = sidecar_path(&system.output);
        // Runs on this output are one at a time (the lock), so a temporary file of the CSV or
        // sidecar is what a run that was killed left behind.
        for stale in [&system.output, &sidecar]
            .into_iter()
            .flat_map(|p| stale_parts(p))
        {
            std::fs::remove_file(&stale)
                .with_context(|| format!("cannot remove {}", stale.display()))?;
            eprintln!(
                "note: removed {}, left by an earlier run on this output that was killed",
                stale.display()
            );
        }
        // A sidecar left beside the old CSV would describe the new one while this run goes on
        // (and for good if it stops before writing its own).
        remove_if_present(&sidecar)?;
        Ok(CsvFile {
            system,
            sidecar,
            writer: None,
            _lock: lock,
        })
    }
}

impl Observer for CsvFile<'_> {
    fn start(&mut self, names: &[String]) -> Result<()> {
        // The run hands over only the rows to keep: every row it is given is written.
        self.writer = Some(CsvWriter::create(&self.system.output, names, 1)?);
        Ok(())
    }

    fn row(&mut self, step: u64, t: f64, values: &[f64]) -> Result<()> {
        match &mut self.writer {
            Some(w) => w.row(step, t, values, true),
            None => bail!("a row before the start of the run"),
        }
    }

    fn finish(&mut self, end: &Finish<'_>) -> Result<()> {
        // The partial CSV of a failed run is kept under its final name too, its sidecar saying
        // why.
        let persisted = self.writer.take().map_or(Ok(()), CsvWriter::finish);
        let error = match (end.error, &persisted) {
            (Some(e), _) | (None, Err(e)) => Some(format!("{e:#}")),
            (None, Ok(())) => None,
        };
        self.write_sidecar(
            Some(end.statistics),
            end.warnings,
            end.initial_inputs,
            end.rows,
            error,
        )?;
        persisted
    }
}

impl CsvFile<'_> {
    /// Rows written so far.
    pub fn rows(&self) -> u64 {
        self.writer.as_ref().map_or(0, CsvWriter::rows)
    }

    /// Ends the output of a run that cannot come to its end (an in-process FMU call that does
    /// not return, [`crate::watchdog`]): the rows so far under the CSV's final name, the sidecar
    /// with `error` and without statistics (the master that holds them is stuck in the call),
    /// and the lock file removed, since the process is about to end without running
    /// destructors.
    pub fn abandon(&mut self, error: &str) -> Result<()> {
        let rows = self.rows();
        let persisted = self.writer.take().map_or(Ok(()), CsvWriter::finish);
        let sidecar =
            self.write_sidecar(None, &self.system.warnings, &[], rows, Some(error.into()));
        let _ = std::fs::remove_file(lock_path(&self.system.output));
        persisted.and(sidecar)
    }

    fn write_sidecar(
        &self,
        statistics: Option<&crate::master::Statistics>,
        warnings: &[String],
        initial_inputs: &[f64],
        rows: u64,
        error: Option<String>,
    ) -> Result<()> {
        let system = self.system;
        let sidecar = Sidecar {
            system_file: system.file.display().to_string(),
            system: &system.spec,
            settings: &system.settings,
            connections: system.connection_names(),
            initial_inputs: initial_inputs.to_vec(),
            versions: Versions {
                cosim: env!("CARGO_PKG_VERSION"),
                fmus: system
                    .instances
                    .iter()
                    .zip(&system.fmus)
                    .map(|(n, f)| {
                        (
                            n.clone(),
                            f.path.display().to_string(),
                            f.md.generation_tool.clone(),
                            f.md.guid.clone(),
                        )
                    })
                    .collect(),
            },
            statistics: statistics.cloned(),
            warnings: warnings.to_vec(),
            error,
            rows,
        };
        write_replacing(&self.sidecar, &serde_json::to_string_pretty(&sidecar)?)
    }
}

/// The folder of `path` (created if missing) and a new temporary file in it, named after `path`
/// so that a run killed before its end leaves a recognisable `.<name>.<random>.part`. It is in
/// the same folder so that the final rename is atomic (same file system).
fn temp_beside(path: &Path) -> Result<(File, tempfile::TempPath)> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    // tempfile's default mode is 0600; results are ordinary files (0666 less the umask).
    let temp = tempfile::Builder::new()
        .prefix(&format!(".{name}."))
        .suffix(".part")
        .permissions(std::os::unix::fs::PermissionsExt::from_mode(0o666))
        .tempfile_in(dir)
        .with_context(|| format!("cannot create a temporary file in {}", dir.display()))?;
    Ok(temp.into_parts())
}

/// The temporary files of `path` ([`temp_beside`]: `.<name>.<6 letters or digits>.part`) in its
/// folder.
pub fn stale_parts(path: &Path) -> Vec<PathBuf> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let Some(name) = path.file_name().map(|n| n.to_string_lossy().into_owned()) else {
        return Vec::new();
    };
    let prefix = format!(".{name}.");
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut found: Vec<PathBuf> = entries
        .flatten()
        .filter(|e| {
            let n = e.file_name().to_string_lossy().into_owned();
            n.strip_prefix(&prefix)
                .and_then(|r| r.strip_suffix(".part"))
                .is_some_and(|r| r.len() == 6 && r.bytes().all(|b| b.is_ascii_alphanumeric()))
                && e.file_type().is_ok_and(|t| t.is_file())
        })
        .map(|e| e.path())
        .collect();
    found.sort();
    found
}

/// Writes `text` to `path` through a temporary file beside it, renamed into place.
pub fn write_replacing(path: &Path, text: &str) -> Result<()> {
    let (mut file, temp) = temp_beside(path)?;
    file.write_all(text.as_bytes())
        .and_then(|()| file.flush())
        .with_context(|| format!("cannot write {}", path.display()))?;
    drop(file);
    temp.persist(path)
        .with_context(|| format!("cannot rename into {}", path.display()))?;
    Ok(())
}

/// Removes `path` if it exists.
pub fn remove_if_present(path: &Path) -> Result<()> {
    match std::fs::remove_file(path) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
            Err(e).with_context(|| format!("cannot remove {}", path.display()))
        }
        _ => Ok(()),
    }
}

/// Path of the lock file of a CSV file: the CSV path with `.lock` appended.
pub fn lock_path(csv: &Path) -> PathBuf {
    let mut s = csv.as_os_str().to_os_string();
    s.push(".lock");
    PathBuf::from(s)
}

/// The output is being written by another run (its lock is held): a caller that computes the
/// same result (two searches of a sweep needing one case) may wait for it and use its result.
#[derive(Debug, thiserror::Error)]
#[error(
    "{} is being written by another cosim run{}: its lock {} is held; wait for that run to end or \
     choose another output (-o)",
    .csv.display(),
    .pid.map(|p| format!(" (pid {p})")).unwrap_or_default(),
    .lock.display()
)]
pub struct OutputBusy {
    /// The results CSV.
    pub csv: PathBuf,
    /// Its lock file.
    pub lock: PathBuf,
    /// The pid the lock file names, if readable.
    pub pid: Option<u32>,
}

/// An exclusive `flock(2)` on `<csv>.lock`, which holds the pid of the run that owns it. The
/// kernel drops the lock when the process ends however it ends, so a crashed run never leaves a
/// stale lock behind (a left-over file is just re-locked). The file is removed on drop.
#[derive(Debug)]
pub struct OutputLock {
    file: File,
    path: PathBuf,
}

impl OutputLock {
    /// Locks the output `csv` for this process, or fails naming the run that holds it.
    pub fn acquire(csv: &Path) -> Result<OutputLock> {
        let path = lock_path(csv);
        if let Some(dir) = path.parent()
            && !dir.as_os_str().is_empty()
        {
            std::fs::create_dir_all(dir)
                .with_context(|| format!("cannot create {}", dir.display()))?;
        }
        // A holder removes the file when it is done; a run that opened it just before is then
        // locking an unlinked file, so the lock only counts if the path still names that file.
        for _ in 0..100 {
            let mut file = std::fs::OpenOptions::new()
                .read(true)
                .write(true)
                .create(true)
                .truncate(false)
                .open(&path)
                .with_context(|| format!("cannot open the lock file {}", path.display()))?;
            // SAFETY: flock on a descriptor this function owns; no memory is involved.
            let r = unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) };
            if r != 0 {
                let err = std::io::Error::last_os_error();
                if err.raw_os_error() != Some(libc::EWOULDBLOCK) {
                    return Err(err).with_context(|| format!("cannot lock {}", path.display()));
                }
                let mut pid = String::new();
                let _ = file.read_to_string(&mut pid);
                return Err(OutputBusy {
                    csv: csv.to_path_buf(),
                    lock: path,
                    pid: pid.trim().parse().ok(),
                }
                .into());
            }
            let same = match (std::fs::metadata(&path), file.metadata()) {
                (Ok(a), Ok(b)) => a.dev() == b.dev() && a.ino() == b.ino(),
                _ => false,
            };
            if !same {
                continue;
            }
            file.set_len(0)
                .and_then(|()| file.rewind())
                .and_then(|()| writeln!(file, "{}", std::process::id()))
                .and_then(|()| file.flush())
                .with_context(|| format!("cannot write the lock file {}", path.display()))?;
            return Ok(OutputLock { file, path });
        }
        bail!("cannot lock {}: it keeps being replaced", path.display())
    }
}

impl Drop for OutputLock {
    fn drop(&mut self) {
        // Unlinked while still locked, so that no other run can lock this file in between.
        let _ = std::fs::remove_file(&self.path);
        let _ = &self.file;
    }
}

/// A file's identity for comparisons: its canonical path, or for a path that does not exist
/// (yet) the path resolved component by component as the kernel will once the missing folders
/// are created (`new/../sys.json` is `sys.json`); and (device, inode) when it exists, which also
/// catches hard links.
fn identity(p: &Path) -> (PathBuf, Option<(u64, u64)>) {
    use std::path::Component;
    if let Ok(c) = p.canonicalize() {
        let id = std::fs::metadata(&c).ok().map(|m| (m.dev(), m.ino()));
        return (c, id);
    }
    let abs = std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf());
    // `out` is canonical while `missing` is 0; missing folders will be real ones, so `..` after
    // them just drops them.
    let mut out = PathBuf::new();
    let mut missing = 0usize;
    for c in abs.components() {
        match c {
            Component::Prefix(_) | Component::RootDir => out.push(c),
            Component::CurDir => {}
            Component::ParentDir => {
                out.pop();
                missing = missing.saturating_sub(1);
            }
            Component::Normal(name) => {
                out.push(name);
                if missing > 0 {
                    missing += 1;
                } else if let Ok(c) = out.canonicalize() {
                    out = c;
                } else {
                    missing = 1;
                }
            }
        }
    }
    (out, None)
}

/// Refuses an output file (the CSV, its sidecar, its lock) that is one of `inputs` (what the
/// run reads: the system description, the FMUs, preloaded libraries), each given with a label.
pub fn check_outputs_are_not_inputs(csv: &Path, inputs: &[(String, PathBuf)]) -> Result<()> {
    // Found here, before the run, rather than by the rename at its end.
    for (what, p) in [
        ("the results CSV", csv.to_path_buf()),
        ("the sidecar JSON", sidecar_path(csv)),
    ] {
        if p.is_dir() {
            bail!(
                "{what} {} is a folder: give a file name for the results (e.g. {})",
                p.display(),
                p.join("results.csv").display()
            );
        }
    }
    let outputs = [
        ("the results CSV", csv.to_path_buf()),
        ("the sidecar JSON", sidecar_path(csv)),
        ("the lock file", lock_path(csv)),
    ];
    let inputs: Vec<_> = inputs
        .iter()
        .map(|(label, p)| (label, p, identity(p)))
        .collect();
    for (what, out) in &outputs {
        let (canon, id) = identity(out);
        for (label, p, (icanon, iid)) in &inputs {
            if canon == *icanon || (id.is_some() && id == *iid) {
                bail!(
                    "{what} {} would overwrite {label} {}: an output must not be an input of the \
                     run (choose another output path)",
                    out.display(),
                    p.display()
                );
            }
        }
    }
    Ok(())
}

/// Path of the sidecar JSON of a CSV file: the CSV path with `.json` appended.
pub fn sidecar_path(csv: &Path) -> PathBuf {
    let mut s = csv.as_os_str().to_os_string();
    s.push(".json");
    PathBuf::from(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_temporary_files_of_an_output_are_recognised_and_nothing_else() {
        let dir = tempfile::tempdir().unwrap();
        let csv = dir.path().join("r.csv");
        let side = sidecar_path(&csv);
        // Made by the same function as a run's, so the pattern cannot drift from the maker.
        let (_, t1) = temp_beside(&csv).unwrap();
        let (_, t2) = temp_beside(&side).unwrap();
        let (t1, t2) = (t1.keep().unwrap(), t2.keep().unwrap());
        for other in [
            ".r.csv.toolong7.part",
            ".r.csv.ab-12.part",
            "r.csv",
            ".q.csv.abc123.part",
        ] {
            std::fs::write(dir.path().join(other), "x").unwrap();
        }
        assert_eq!(stale_parts(&csv), [t1]);
        assert_eq!(stale_parts(&side), [t2]);
    }

    #[test]
    fn rows_are_exact_and_thinned() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("sub/r.csv");
        {
            let mut w = CsvWriter::create(&p, &["a.x".into(), "b.y[1],z".into()], 2).unwrap();
            for n in 0..5u64 {
                w.row(n, n as f64 * 0.1, &[1.0 / 3.0, -(n as f64)], n == 4)
                    .unwrap();
            }
            assert!(!p.exists(), "the CSV appears only when finished");
            w.finish().unwrap();
        }
        assert_eq!(
            std::fs::read_dir(dir.path().join("sub")).unwrap().count(),
            1,
            "no temporary file left"
        );
        let text = std::fs::read_to_string(&p).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[0], "time,a.x,\"b.y[1],z\"");
        assert_eq!(lines.len(), 4, "{text}");
        let v: f64 = lines[1].split(',').nth(1).unwrap().parse().unwrap();
        assert_eq!(v, 1.0 / 3.0, "round trip must be exact");
        assert_eq!(sidecar_path(&p), dir.path().join("sub/r.csv.json"));
    }
}
