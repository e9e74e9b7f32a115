//! Safe reading of an `.fmu` (a zip archive): single entries straight into memory
//! ([`Archive::read`], the model description), or entries into a private temporary directory
//! ([`extract`], [`Archive::extract`]).
//!
//! An FMU is untrusted input until it is loaded. Every entry name is checked before anything is
//! written: an absolute path (leading `/` or `\`, a drive letter such as `C:`, a UNC path), a
//! `..` component or a symbolic link is refused; a colon anywhere else is an ordinary character
//! (`resources/data_12:00.csv`). Sizes are limited on the bytes actually decompressed, not on the
//! sizes the headers claim: per entry, per archive, and by the compression ratio, all checked
//! while streaming and before each write, so a zip bomb stops after a few MiB.

use std::io::{BufReader, Read, Write};
use std::path::{Component, Path, PathBuf};

use anyhow::{Context, Result, anyhow, bail};

/// Limits on what one archive may unpack to.
#[derive(Debug, Clone, Copy)]
pub struct Limits {
    /// Largest decompressed entry, bytes.
    pub max_entry: u64,
    /// Largest total decompressed size of what is unpacked from one archive, bytes.
    pub max_total: u64,
    /// Most entries.
    pub max_entries: usize,
    /// Largest decompressed/compressed ratio of an entry, once it has decompressed more than
    /// `ratio_from` bytes.
    pub max_ratio: u64,
    /// Entries (and prefixes of entries) up to this many decompressed bytes may have any ratio.
    pub ratio_from: u64,
}

impl Default for Limits {
    /// 1 GiB per entry, 4 GiB in total, 100 000 entries, and at most 200:1 past the first MiB
    /// of an entry and for the whole archive (at least 16 MiB in all): far above any real FMU (ours are a few MiB; their largest entries, the
    /// binaries and the XML, compress 2–23:1), far below what fills a disk. Deflate reaches
    /// about 1030:1 on constant data, so the ratio is what stops a bomb; 200:1 still admits
    /// tables of mostly repeated values (own choice, because no FMU seen needs more).
    fn default() -> Self {
        Limits {
            max_entry: 1 << 30,
            max_total: 4 << 30,
            max_entries: 100_000,
            max_ratio: 200,
            ratio_from: 1 << 20,
        }
    }
}

/// An extracted archive; the directory is removed when this is dropped.
#[derive(Debug)]
pub struct Extracted {
    dir: tempfile::TempDir,
}

impl Extracted {
    /// Root of the extracted tree.
    pub fn root(&self) -> &Path {
        self.dir.path()
    }
}

/// Whether `name` starts with a Windows drive letter (`C:`, `C:\`, `C:/`): absolute (or
/// relative to another drive's current folder) wherever the FMU is unpacked on Windows.
fn has_drive(name: &str) -> bool {
    let b = name.as_bytes();
    b.len() >= 2 && b[0].is_ascii_alphabetic() && b[1] == b':'
}

/// Checks an entry name and returns the relative path it may be written to.
pub fn safe_relative(name: &str) -> Result<PathBuf> {
    if name.contains('\0') {
        bail!("entry name {name:?} contains a NUL byte");
    }
    // A leading separator covers `/etc`, `\x`, and UNC paths (`\\server\share`, `//server`).
    if name.starts_with(['/', '\\']) || has_drive(name) {
        bail!("entry {name:?} has an absolute path");
    }
    let mut out = PathBuf::new();
    for part in Path::new(&name.replace('\\', "/")).components() {
        match part {
            Component::Normal(p) => out.push(p),
            Component::CurDir => {}
            Component::ParentDir => bail!("entry {name:?} climbs out with '..'"),
            Component::RootDir | Component::Prefix(_) => {
                bail!("entry {name:?} has an absolute path")
            }
        }
    }
    Ok(out)
}

/// An open `.fmu`, its entry names checked.
pub struct Archive {
    path: PathBuf,
    zip: zip::ZipArchive<BufReader<std::fs::File>>,
    limits: Limits,
    /// Decompressed bytes taken from this archive so far (all entries, read or extracted).
    total: u64,
    /// What the whole archive may unpack to: `max_total`, and at most `max_ratio` times the
    /// archive's size (but at least 16 × `ratio_from`), so that many small entries each below
    /// `ratio_from` cannot add up to a bomb either.
    budget: u64,
}

impl Archive {
    /// Opens the zip at `path` and checks every entry's name, kind and declared size (a
    /// declared size over the limits is refused before anything is decompressed; the real size
    /// is checked again while decompressing).
    pub fn open(path: &Path, limits: Limits) -> Result<Archive> {
        let file =
            std::fs::File::open(path).with_context(|| format!("cannot open {}", path.display()))?;
        let size = file.metadata().map(|m| m.len()).unwrap_or(0);
        let budget = limits.max_total.min(
            limits
                .max_ratio
                .saturating_mul(size)
                .max(limits.ratio_from.saturating_mul(16)),
        );
        let mut zip = zip::ZipArchive::new(BufReader::new(file)).with_context(|| {
            format!(
                "{} is not a zip archive (an .fmu must be one)",
                path.display()
            )
        })?;
        let at = || path.display().to_string();
        if zip.len() > limits.max_entries {
            bail!(
                "{}: {} entries, more than the limit of {}",
                at(),
                zip.len(),
                limits.max_entries
            );
        }
        let mut declared = 0u64;
        for i in 0..zip.len() {
            let entry = zip
                .by_index_raw(i)
                .with_context(|| format!("{}: entry {i} is unreadable", at()))?;
            let name = entry
                .name()
                .map_err(|e| anyhow!("{}: entry {i} has an unreadable name: {e}", at()))?
                .to_string();
            safe_relative(&name).with_context(at)?;
            if entry.is_symlink() {
                bail!("{}: entry {name:?} is a symbolic link", at());
            }
            check_size(&limits, &name, entry.size(), entry.compressed_size()).with_context(at)?;
            declared = declared.saturating_add(entry.size());
            if declared > budget {
                bail!(
                    "{}: the archive declares more than {budget} bytes in all (the limit for \
                     {size} bytes: at most {}, and {}:1)",
                    at(),
                    limits.max_total,
                    limits.max_ratio
                );
            }
        }
        Ok(Archive {
            path: path.to_path_buf(),
            zip,
            limits,
            total: 0,
            budget,
        })
    }

    /// Entry names in archive order.
    pub fn names(&self) -> Vec<String> {
        self.zip
            .file_names()
            .filter_map(|n| n.ok().map(|n| n.to_string()))
            .collect()
    }

    /// Whether the archive has a file entry called `name`.
    pub fn contains(&self, name: &str) -> bool {
        self.zip.index_for_name(name).is_some()
    }

    /// The decompressed bytes of entry `name` (`None` if absent), at most `max` of them.
    pub fn read(&mut self, name: &str, max: u64) -> Result<Option<Vec<u8>>> {
        let Some(i) = self.zip.index_for_name(name) else {
            return Ok(None);
        };
        let mut out = Vec::new();
        let limits = Limits {
            max_entry: self.limits.max_entry.min(max),
            ..self.limits
        };
        self.copy(i, &mut out, limits)?;
        Ok(Some(out))
    }

    /// Unpacks into `dir` every entry whose name `keep` accepts.
    pub fn extract(&mut self, dir: &Path, keep: impl Fn(&str) -> bool) -> Result<()> {
        for i in 0..self.zip.len() {
            let (name, is_dir, mode) = {
                let e = self
                    .zip
                    .by_index_raw(i)
                    .with_context(|| format!("{}: entry {i} is unreadable", self.path.display()))?;
                let name = e.name().map(|n| n.to_string()).unwrap_or_default();
                (name, e.is_dir(), e.unix_mode())
            };
            if !keep(&name) {
                continue;
            }
            let rel = safe_relative(&name)?;
            let target = dir.join(&rel);
            if is_dir {
                std::fs::create_dir_all(&target)
                    .with_context(|| format!("cannot create {}", target.display()))?;
                continue;
            }
            if rel.as_os_str().is_empty() {
                continue;
            }
            if let Some(parent) = target.parent() {
                std::fs::create_dir_all(parent)
                    .with_context(|| format!("cannot create {}", parent.display()))?;
            }
            let mut out = std::fs::File::create(&target)
                .with_context(|| format!("cannot write {}", target.display()))?;
            self.copy(i, &mut out, self.limits)
                .with_context(|| format!("unpacking into {}", target.display()))?;
            #[cfg(unix)]
            if let Some(mode) = mode {
                use std::os::unix::fs::PermissionsExt;
                // Keep only the permission bits (no setuid/sticky) and always owner-readable.
                let mode = (mode & 0o777) | 0o600;
                std::fs::set_permissions(&target, std::fs::Permissions::from_mode(mode))?;
            }
        }
        Ok(())
    }

    /// Decompresses entry `i` into `out`, checking the limits before every write.
    fn copy(&mut self, i: usize, out: &mut dyn Write, limits: Limits) -> Result<()> {
        let path = self.path.display().to_string();
        let mut entry = self
            .zip
            .by_index(i)
            .with_context(|| format!("{path}: entry {i} is unreadable"))?;
        let name = entry.name().map(|n| n.to_string()).unwrap_or_default();
        // The decompressor reads at most this many bytes of the archive, so the ratio of the
        // bytes out so far to it only grows: exceeding the limit early means exceeding it at
        // the end. (The zip crate also stops an entry at its declared size, and the declared
        // sizes were checked in `open`: this is the second line.)
        let compressed = entry.compressed_size().max(1);
        let mut buf = vec![0u8; 64 * 1024];
        let mut written = 0u64;
        loop {
            let n = entry
                .read(&mut buf)
                .with_context(|| format!("{path}: entry {name:?} is corrupt"))?;
            if n == 0 {
                break;
            }
            written += n as u64;
            if written > limits.max_entry {
                bail!(
                    "{path}: entry {name:?} unpacks to more than {} bytes",
                    limits.max_entry
                );
            }
            let budget = self.budget.min(limits.max_total);
            if self.total + written > budget {
                bail!("{path}: the archive unpacks to more than {budget} bytes");
            }
            if written > limits.ratio_from && written > limits.max_ratio.saturating_mul(compressed)
            {
                bail!(
                    "{path}: entry {name:?} decompresses more than {}:1 ({written} bytes from \
                     {compressed}): refused as a zip bomb",
                    limits.max_ratio
                );
            }
            out.write_all(&buf[..n])
                .with_context(|| format!("{path}: cannot write entry {name:?}"))?;
        }
        self.total += written;
        Ok(())
    }
}

/// The declared sizes of an entry against the limits.
fn check_size(limits: &Limits, name: &str, size: u64, compressed: u64) -> Result<()> {
    if size > limits.max_entry {
        bail!(
            "entry {name:?} declares {size} bytes, more than the limit of {}",
            limits.max_entry
        );
    }
    if size > limits.ratio_from && size > limits.max_ratio.saturating_mul(compressed.max(1)) {
        bail!(
            "entry {name:?} declares {size} bytes from {compressed} compressed, more than {}:1: \
             refused as a zip bomb",
            limits.max_ratio
        );
    }
    Ok(())
}

/// A fresh private temporary directory for unpacked FMU files.
pub fn temp_dir() -> Result<Extracted> {
    let dir = tempfile::Builder::new()
        .prefix(&owned_prefix("cosim-fmu"))
        .tempdir()
        .context("cannot create a temporary directory")?;
    Ok(Extracted { dir })
}

/// The kinds of temporary folder this program makes in `$TMPDIR`, each named
/// `<kind>-<host>-<pid>-<random>` ([`owned_prefix`]).
pub const TEMP_KINDS: [&str; 2] = ["cosim-fmu", "cosim-host"];

/// `<kind>-<host>-<pid>-`: a temporary folder's name says which process on which machine made
/// it, so that one left by a process that was killed (SIGKILL, a crash in an FMU, the
/// in-process call timeout's `_exit`) is recognised and removed by a later run
/// ([`remove_stale_temp_dirs`]). The host is there because `$TMPDIR` can be shared between
/// machines, where a pid says nothing.
pub fn owned_prefix(kind: &str) -> String {
    format!("{kind}-{}-{}-", host_name(), std::process::id())
}

fn host_name() -> String {
    let mut buf = [0u8; 256];
    // SAFETY: gethostname writes at most buf.len() bytes into buf.
    let r = unsafe { libc::gethostname(buf.as_mut_ptr().cast(), buf.len()) };
    let end = buf.iter().position(|&b| b == 0).unwrap_or(buf.len());
    match (r, std::str::from_utf8(&buf[..end])) {
        (0, Ok(h)) if !h.is_empty() => h.replace('/', "_"),
        _ => "localhost".into(),
    }
}

/// Removes the temporary folders in `dir` that a process of this machine made
/// ([`owned_prefix`]) and that is no longer running; returns what it removed. A folder of a
/// running process, of another machine, or not named so is left alone.
pub fn remove_stale_temp_dirs(dir: &Path) -> Vec<PathBuf> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut removed = Vec::new();
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if TEMP_KINDS.iter().any(|k| left_by_ended_process(&name, k))
            && e.file_type().is_ok_and(|t| t.is_dir())
            && std::fs::remove_dir_all(e.path()).is_ok()
        {
            removed.push(e.path());
        }
    }
    removed
}

/// Whether `name` is `<kind>-<host>-<pid>-<random>` ([`owned_prefix`], the random part
/// possibly followed by a suffix such as `.part`) with this machine's host name and the pid of
/// a process that is no longer running.
pub fn left_by_ended_process(name: &str, kind: &str) -> bool {
    let Some(rest) = name.strip_prefix(kind).and_then(|r| r.strip_prefix('-')) else {
        return false;
    };
    // <host>-<pid>-<random>; the host itself may contain '-'.
    let mut parts = rest.rsplitn(3, '-');
    let (Some(random), Some(pid), Some(host)) = (parts.next(), parts.next(), parts.next()) else {
        return false;
    };
    let Ok(pid) = pid.parse::<i32>() else {
        return false;
    };
    host == host_name() && !random.is_empty() && pid > 0 && !process_alive(pid)
}

/// Whether a process with this pid exists (kill with signal 0: EPERM means it exists under
/// another user).
fn process_alive(pid: i32) -> bool {
    // SAFETY: signal 0 sends nothing; it only checks that the process exists.
    let r = unsafe { libc::kill(pid, 0) };
    r == 0 || std::io::Error::last_os_error().raw_os_error() == Some(libc::EPERM)
}

/// Extracts the zip at `path` into a fresh private temporary directory.
pub fn extract(path: &Path, limits: Limits) -> Result<Extracted> {
    let mut archive = Archive::open(path, limits)?;
    let dir = temp_dir()?;
    archive.extract(dir.root(), |_| true)?;
    Ok(dir)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_the_folders_of_ended_processes_of_this_machine_are_removed() {
        let tmp = tempfile::tempdir().unwrap();
        let host = host_name();
        // A pid above the kernel's maximum (4194304) never names a running process.
        let dead = format!("cosim-fmu-{host}-99999999-abc123");
        let dead_host = format!("cosim-host-{host}-99999999-Zz9yX8");
        let alive = format!("cosim-fmu-{host}-{}-abc123", std::process::id());
        let elsewhere = "cosim-fmu-other-machine-99999999-abc123".to_string();
        let foreign = "cosim-fmu-unrelated".to_string();
        for d in [&dead, &dead_host, &alive, &elsewhere, &foreign] {
            std::fs::create_dir(tmp.path().join(d)).unwrap();
            std::fs::write(tmp.path().join(d).join("f"), "x").unwrap();
        }
        let mut removed: Vec<String> = remove_stale_temp_dirs(tmp.path())
            .iter()
            .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
            .collect();
        removed.sort();
        let mut want = vec![dead.clone(), dead_host.clone()];
        want.sort();
        assert_eq!(removed, want);
        for d in [&alive, &elsewhere, &foreign] {
            assert!(tmp.path().join(d).is_dir(), "{d} was removed");
        }
        assert!(owned_prefix("cosim-fmu").starts_with(&format!("cosim-fmu-{host}-")));
    }
    use std::io::Write;
    use zip::write::SimpleFileOptions;

    fn make_zip(entries: &[(&str, &[u8])]) -> tempfile::NamedTempFile {
        let file = tempfile::NamedTempFile::new().unwrap();
        let mut w = zip::ZipWriter::new(file.reopen().unwrap());
        for (name, data) in entries {
            w.start_file(*name, SimpleFileOptions::default()).unwrap();
            w.write_all(data).unwrap();
        }
        w.finish().unwrap();
        file
    }

    #[test]
    fn extracts_ordinary_entries() {
        let z = make_zip(&[
            ("modelDescription.xml", b"<x/>"),
            ("resources/a/b.txt", b"hi"),
        ]);
        let e = extract(z.path(), Limits::default()).unwrap();
        assert_eq!(
            std::fs::read(e.root().join("resources/a/b.txt")).unwrap(),
            b"hi"
        );
        let root = e.root().to_path_buf();
        drop(e);
        assert!(!root.exists(), "the temporary folder must be removed");
    }

    #[test]
    fn rejects_traversal_and_absolute() {
        for bad in ["../evil", "a/../../evil", "/etc/evil"] {
            let z = make_zip(&[(bad, b"x")]);
            let err = format!("{:#}", extract(z.path(), Limits::default()).unwrap_err());
            assert!(
                err.contains("'..'") || err.contains("absolute"),
                "{bad}: {err}"
            );
        }
    }

    #[test]
    fn rejects_not_a_zip() {
        let mut f = tempfile::NamedTempFile::new().unwrap();
        f.write_all(b"this is not a zip").unwrap();
        let err = format!("{:#}", extract(f.path(), Limits::default()).unwrap_err());
        assert!(err.contains("not a zip"), "{err}");
    }

    #[test]
    fn rejects_symlink() {
        let file = tempfile::NamedTempFile::new().unwrap();
        let mut w = zip::ZipWriter::new(file.reopen().unwrap());
        w.add_symlink("link", "/etc/passwd", SimpleFileOptions::default())
            .unwrap();
        w.finish().unwrap();
        let err = format!("{:#}", extract(file.path(), Limits::default()).unwrap_err());
        assert!(err.contains("symbolic link"), "{err}");
    }

    #[test]
    fn a_colon_inside_a_name_is_fine_real_absolute_paths_are_not() {
        let z = make_zip(&[
            ("modelDescription.xml", b"<x/>"),
            ("resources/data_12:00.csv", b"t,x"),
            ("resources/a:b/c:", b"y"),
        ]);
        let e = extract(z.path(), Limits::default()).unwrap();
        assert_eq!(
            std::fs::read(e.root().join("resources/data_12:00.csv")).unwrap(),
            b"t,x"
        );
        assert_eq!(
            std::fs::read(e.root().join("resources/a:b/c:")).unwrap(),
            b"y"
        );
        for bad in [
            "/etc/evil",
            "\\evil",
            "C:\\evil",
            "C:/evil",
            "c:evil",
            "\\\\server\\share\\evil",
            "//server/share/evil",
            "resources/../../evil",
            "resources\\..\\..\\evil",
        ] {
            let z = make_zip(&[(bad, b"x")]);
            let err = format!("{:#}", extract(z.path(), Limits::default()).unwrap_err());
            assert!(
                err.contains("absolute path") || err.contains("'..'"),
                "{bad}: {err}"
            );
        }
    }

    fn deflated_zip(entries: &[(&str, &[u8])]) -> tempfile::NamedTempFile {
        let file = tempfile::NamedTempFile::new().unwrap();
        let mut w = zip::ZipWriter::new(file.reopen().unwrap());
        let options =
            SimpleFileOptions::default().compression_method(zip::CompressionMethod::Deflated);
        for (name, data) in entries {
            w.start_file(*name, options).unwrap();
            w.write_all(data).unwrap();
        }
        w.finish().unwrap();
        file
    }

    /// Overwrites the declared uncompressed size of every entry (local and central headers)
    /// with `size`: a bomb whose headers lie.
    fn lie_about_sizes(path: &Path, size: u32) {
        let mut bytes = std::fs::read(path).unwrap();
        for at in 0..bytes.len().saturating_sub(4) {
            let offset = match &bytes[at..at + 4] {
                [b'P', b'K', 3, 4] => 22,
                [b'P', b'K', 1, 2] => 24,
                _ => continue,
            };
            bytes[at + offset..at + offset + 4].copy_from_slice(&size.to_le_bytes());
        }
        std::fs::write(path, bytes).unwrap();
    }

    fn bytes_under(dir: &Path) -> u64 {
        let mut n = 0;
        for e in std::fs::read_dir(dir).unwrap() {
            let e = e.unwrap();
            let m = e.metadata().unwrap();
            n += if m.is_dir() {
                bytes_under(&e.path())
            } else {
                m.len()
            };
        }
        n
    }

    #[test]
    fn a_zip_bomb_is_refused_by_its_ratio_before_much_is_written() {
        // 64 MiB of zeros deflate to ≈ 64 KiB (≈ 1000:1).
        let zeros = vec![0u8; 64 << 20];
        let z = deflated_zip(&[
            ("modelDescription.xml", b"<x/>"),
            ("resources/zeros", &zeros),
        ]);
        // Refused from the central directory: nothing decompressed.
        let err = format!(
            "{:#}",
            Archive::open(z.path(), Limits::default()).err().unwrap()
        );
        assert!(
            err.contains("more than 200:1") && err.contains("zip bomb"),
            "{err}"
        );
        // The same check while streaming (the headers passed a looser limit): stops just past
        // the first MiB, 200 × the compressed size.
        let loose = Limits {
            max_ratio: 2000,
            ..Limits::default()
        };
        let mut a = Archive::open(z.path(), loose).unwrap();
        a.limits = Limits::default();
        let dir = tempfile::tempdir().unwrap();
        let err = format!("{:#}", a.extract(dir.path(), |_| true).unwrap_err());
        assert!(err.contains("more than 200:1"), "{err}");
        let written = bytes_under(dir.path());
        assert!(
            written < 16 << 20,
            "{written} bytes written before the refusal"
        );
        // Headers that lie (declared 1000 bytes, passing every limit): the zip crate stops the
        // entry at its declared size.
        lie_about_sizes(z.path(), 1000);
        let mut a = Archive::open(z.path(), Limits::default()).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let err = format!("{:#}", a.extract(dir.path(), |_| true).unwrap_err());
        assert!(err.contains("larger than its declared"), "{err}");
        assert!(bytes_under(dir.path()) <= 64 << 10);
        // Many entries of 1 MiB, each below the per-entry threshold: the archive's own ratio
        // stops them (2 MiB of archive may unpack to 400 MiB, not 4 GiB).
        let mib = vec![0u8; 1 << 20];
        let names: Vec<String> = (0..2000).map(|i| format!("resources/{i}")).collect();
        let many: Vec<(&str, &[u8])> = names.iter().map(|n| (n.as_str(), &mib[..])).collect();
        let z = deflated_zip(&many);
        let err = format!(
            "{:#}",
            Archive::open(z.path(), Limits::default()).err().unwrap()
        );
        assert!(
            err.contains("declares more than") && err.contains("200:1"),
            "{err}"
        );
        // Small entries may compress as well as they like; ordinary data passes.
        let small = vec![0u8; 1 << 20];
        let text: Vec<u8> = (0..400_000u32)
            .flat_map(|i| format!("{i},{}\n", i * 7 % 1000).into_bytes())
            .collect();
        let z = deflated_zip(&[("small", &small), ("table.csv", &text)]);
        let e = extract(z.path(), Limits::default()).unwrap();
        assert_eq!(std::fs::read(e.root().join("table.csv")).unwrap(), text);
    }

    #[test]
    fn the_total_limit_stops_before_writing_past_it() {
        let data: Vec<u8> = (0..(3u32 << 20))
            .map(|i| (i.wrapping_mul(2_654_435_761) >> 13) as u8)
            .collect();
        let z = deflated_zip(&[("a", &data), ("b", &data), ("c", &data)]);
        let limits = Limits {
            max_total: 7 << 20,
            ..Limits::default()
        };
        // Declared: refused up front.
        let err = format!("{:#}", Archive::open(z.path(), limits).err().unwrap());
        assert!(err.contains("declares more than 7340032 bytes"), "{err}");
        assert!(err.contains("at most 7340032"), "{err}");
        // While streaming: the third entry stops at the limit, nothing past it is written.
        let mut a = Archive::open(z.path(), Limits::default()).unwrap();
        a.limits = limits;
        let dir = tempfile::tempdir().unwrap();
        let err = format!("{:#}", a.extract(dir.path(), |_| true).unwrap_err());
        assert!(err.contains("unpacks to more than 7340032 bytes"), "{err}");
        let written = bytes_under(dir.path());
        assert!(written <= 7 << 20 && written > 6 << 20, "{written}");
    }

    #[test]
    fn reads_one_entry_without_unpacking_the_rest() {
        let z = make_zip(&[("modelDescription.xml", b"<x/>"), ("resources/r", b"r")]);
        let mut a = Archive::open(z.path(), Limits::default()).unwrap();
        assert_eq!(
            a.read("modelDescription.xml", 100).unwrap().unwrap(),
            b"<x/>"
        );
        assert!(a.read("missing.xml", 100).unwrap().is_none());
        let err = format!("{:#}", a.read("modelDescription.xml", 3).unwrap_err());
        assert!(err.contains("more than 3 bytes"), "{err}");
        assert!(a.contains("resources/r") && !a.contains("resources"));
    }

    #[test]
    fn rejects_oversize_entry_while_decompressing() {
        // 2 MiB of zeros compresses to a few KiB: the limit must hold on the decompressed bytes.
        let big = vec![0u8; 2 << 20];
        let z = make_zip(&[("bomb.bin", &big)]);
        let limits = Limits {
            max_entry: 1 << 20,
            ..Limits::default()
        };
        let err = format!("{:#}", extract(z.path(), limits).unwrap_err());
        assert!(err.contains("more than the limit of 1048576"), "{err}");
        let loose = Limits {
            max_ratio: 2000,
            ..Limits::default()
        };
        let mut a = Archive::open(z.path(), loose).unwrap();
        a.limits = limits;
        let dir = tempfile::tempdir().unwrap();
        let err = format!("{:#}", a.extract(dir.path(), |_| true).unwrap_err());
        assert!(err.contains("unpacks to more than 1048576 bytes"), "{err}");
        assert!(bytes_under(dir.path()) <= 1 << 20);
    }
}
