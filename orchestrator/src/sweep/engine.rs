//! The domain-free machinery of a sweep, shared by `cosim sweep` and by sweeps built on this
//! crate elsewhere (the safety crate's `crosswind sweep` adds the train's indices and the
//! bisection of critical speeds on top of it):
//!
//! - [`Fnv1a`]: the stable hash behind fingerprints and case names;
//! - [`write_atomic`] and [`Store`]: a results folder of one file per task, each written to a
//!   temporary file and renamed into place;
//! - [`write_plan`]: the plan file, one JSON line per task;
//! - [`progress_bar`] and [`run_parallel`]: the job pool of a local run.
//!
//! It knows nothing of what a task computes: a task is anything serialisable with a name.

use std::io::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use rayon::prelude::*;
use serde::Serialize;
use serde::de::DeserializeOwned;

/// FNV-1a, 64 bit: stable across platforms and Rust versions (std's hasher is not), so the
/// fingerprints and case names stay valid between builds.
#[derive(Clone, Debug)]
pub struct Fnv1a(u64);

impl Default for Fnv1a {
    fn default() -> Self {
        Fnv1a::new()
    }
}

impl Fnv1a {
    /// The hash of nothing (FNV's offset basis).
    pub fn new() -> Self {
        Fnv1a(0xcbf2_9ce4_8422_2325)
    }
    /// Adds `bytes`.
    pub fn eat(&mut self, bytes: &[u8]) {
        for b in bytes {
            self.0 = (self.0 ^ u64::from(*b)).wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    /// The hash so far.
    pub fn value(&self) -> u64 {
        self.0
    }
    /// The hash so far as 16 hex digits.
    pub fn hex(&self) -> String {
        format!("{:016x}", self.0)
    }
}

/// Removes the temporary files in `dir` that a sweep process of this machine left when it was
/// killed mid-write ([`write_atomic`]); those of running processes (other array tasks) stay.
pub fn remove_stale_parts(dir: &Path) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if crate::archive::left_by_ended_process(&name, ".sweep")
            && e.file_type().is_ok_and(|t| t.is_file())
        {
            let _ = std::fs::remove_file(e.path());
        }
    }
}

/// Writes `bytes` to a temporary file beside `path` and renames it into place, so that a
/// reader (a merge, a resumed sweep, another array task) sees the old file or the whole new
/// one, never a part.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    // The mode a plain write would give (0o666 less the umask), not a temporary file's 0o600:
    // the results of a study are read by others on a shared file system.
    use std::os::unix::fs::PermissionsExt as _;
    // Named after this process, so that the next sweep removes what a killed one left
    // ([`remove_stale_parts`]) without touching the files other array tasks are writing.
    let mut tmp = tempfile::Builder::new()
        .prefix(&crate::archive::owned_prefix(".sweep"))
        .suffix(".part")
        .permissions(std::fs::Permissions::from_mode(0o666))
        .tempfile_in(dir)
        .with_context(|| format!("cannot write in {}", dir.display()))?;
    tmp.write_all(bytes)
        .and_then(|()| tmp.flush())
        .with_context(|| format!("cannot write {}", path.display()))?;
    tmp.persist(path)
        .with_context(|| format!("cannot rename into {}", path.display()))?;
    Ok(())
}

/// A folder of result files, `<dir>/<name>.json`, one per task: written atomically, so that
/// any file found is whole, and read back by name on a resume or a merge.
#[derive(Clone, Debug)]
pub struct Store {
    dir: PathBuf,
}

impl Store {
    /// The store in `dir` (created on the first write).
    pub fn new(dir: impl Into<PathBuf>) -> Store {
        Store { dir: dir.into() }
    }
    /// Its folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }
    /// The file of the task `name`.
    pub fn path(&self, name: &str) -> PathBuf {
        self.dir.join(format!("{name}.json"))
    }
    /// The record of `name`; otherwise why not: "not run" if there is no file, else what is
    /// wrong with it (the message names the file).
    pub fn read<T: DeserializeOwned>(&self, name: &str) -> std::result::Result<T, String> {
        let path = self.path(name);
        let text = match std::fs::read_to_string(&path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Err("not run".into()),
            Err(e) => return Err(format!("cannot read {}: {e}", path.display())),
        };
        serde_json::from_str(&text)
            .map_err(|e| format!("{} is not a task result: {e}", path.display()))
    }
    /// Writes the record of `name` (pretty JSON) atomically.
    pub fn write<T: Serialize>(&self, name: &str, record: &T) -> Result<()> {
        let text = serde_json::to_string_pretty(record)?;
        write_atomic(&self.path(name), text.as_bytes())
    }
    /// Every record in the folder that parses as a `T`, whatever its name (e.g. to find the
    /// longest measured case for a time limit).
    pub fn all<T: DeserializeOwned>(&self) -> Vec<T> {
        let Ok(entries) = std::fs::read_dir(&self.dir) else {
            return Vec::new();
        };
        entries
            .filter_map(|e| e.ok())
            .filter(|e| e.path().extension().is_some_and(|x| x == "json"))
            .filter_map(|e| std::fs::read_to_string(e.path()).ok())
            .filter_map(|t| serde_json::from_str(&t).ok())
            .collect()
    }
}

/// Writes the plan, one JSON line per task, atomically to `path`.
pub fn write_plan<T: Serialize>(path: &Path, tasks: &[T]) -> Result<()> {
    let mut text = String::new();
    for t in tasks {
        text.push_str(&serde_json::to_string(t)?);
        text.push('\n');
    }
    write_atomic(path, text.as_bytes())
}

/// The number of CPUs, the default of parallel tasks.
pub fn default_jobs() -> usize {
    std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1)
}

/// A progress bar over `n` items called `what` ("cases"), hidden unless `show`.
pub fn progress_bar(n: u64, show: bool, what: &str) -> indicatif::ProgressBar {
    if !show {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new(n);
    if let Ok(style) = indicatif::ProgressStyle::with_template(&format!(
        "{{bar:40}} {{pos}}/{{len}} {what}, elapsed {{elapsed}}, eta {{eta}}"
    )) {
        bar.set_style(style);
    }
    bar
}

/// Runs `f` on every item, `jobs` at a time, advancing `bar` by one per item; the results in
/// the items' order.
pub fn run_parallel<T: Sync, R: Send>(
    jobs: usize,
    items: &[T],
    bar: &indicatif::ProgressBar,
    f: impl Fn(&T) -> R + Sync + Send,
) -> Result<Vec<R>> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs.max(1))
        .build()?;
    Ok(pool.install(|| {
        items
            .par_iter()
            .map(|t| {
                let r = f(t);
                bar.inc(1);
                r
            })
            .collect()
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fnv1a_is_the_published_function() {
        // Test vectors of the FNV reference (draft-eastlake-fnv): "" and "a".
        assert_eq!(Fnv1a::new().hex(), "cbf29ce484222325");
        let mut h = Fnv1a::new();
        h.eat(b"a");
        assert_eq!(h.value(), 0xaf63_dc4c_8601_ec8c);
    }

    #[test]
    fn a_store_tells_a_missing_record_from_a_broken_one() {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::new(dir.path().join("tasks"));
        assert_eq!(store.read::<Vec<u32>>("a"), Err("not run".to_string()));
        store.write("a", &vec![1u32, 2]).unwrap();
        assert_eq!(store.read::<Vec<u32>>("a"), Ok(vec![1, 2]));
        std::fs::write(store.path("b"), "{").unwrap();
        let e = store.read::<Vec<u32>>("b").unwrap_err();
        assert!(e.contains("b.json is not a task result"), "{e}");
        assert_eq!(store.all::<Vec<u32>>(), vec![vec![1, 2]]);
        use std::os::unix::fs::PermissionsExt as _;
        // The mode of a plain write, whatever the umask.
        std::fs::write(dir.path().join("plain"), "").unwrap();
        let mode = |p: PathBuf| std::fs::metadata(p).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode(store.path("a")), mode(dir.path().join("plain")));
    }
}
