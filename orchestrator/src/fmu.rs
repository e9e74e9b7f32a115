//! An imported FMU (extracted archive + checked model description + loaded binary) and its
//! instances, with every FMI call checked and turned into an error that names the instance, the
//! call, the simulation time and the FMU's own recent log lines.

use std::ffi::CString;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, OnceLock};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, anyhow, bail};

use crate::archive::{self, Archive, Extracted, Limits};
use crate::fmi::{self, Binary, Fmi2Component, Fmi2FmuState, Fmi2Status, LogLine, LogSink};
use crate::master::Slave;
use crate::model_description::{self, MAX_XML_BYTES, ModelDescription};

/// How to open an FMU.
#[derive(Debug, Clone, Default)]
pub struct OpenOptions {
    /// Libraries to load with RTLD_GLOBAL before the FMU binary (e.g. libpython).
    pub preload: Vec<PathBuf>,
    /// Do not preload libpython automatically for binaries that need it.
    pub no_auto_python: bool,
    /// Echo FMU log messages of this status or worse to stderr.
    pub echo: Option<Fmi2Status>,
}

/// An FMU ready to be instantiated: its files stay extracted as long as this (or an instance
/// made from it) lives.
#[derive(Debug, Clone)]
pub struct Fmu {
    /// The `.fmu` file.
    pub path: PathBuf,
    /// The checked model description.
    pub md: Arc<ModelDescription>,
    files: Arc<Files>,
    binary: Arc<Binary>,
    echo: Option<Fmi2Status>,
    options: OpenOptions,
}

/// The unpacked part of an FMU: this platform's binaries folder from the start (the binary
/// and any library it loads from next to itself), the rest (resources, other files) on first
/// need, into the same folder so that the archive's layout is kept (some FMUs find their
/// resources relative to their binary).
struct Files {
    dir: Extracted,
    archive: Mutex<Option<Archive>>,
    rest: OnceLock<std::result::Result<(), String>>,
}

impl std::fmt::Debug for Files {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Files")
            .field("dir", &self.dir.root())
            .field("unpacked", &self.rest.get().is_some())
            .finish()
    }
}

impl Files {
    /// Unpacks everything outside `binaries/linux64/` (once; later calls return the first
    /// outcome).
    fn unpack_rest(&self) -> Result<&Path> {
        let done = self.rest.get_or_init(|| {
            let mut archive = self.archive.lock().unwrap_or_else(|e| e.into_inner());
            let Some(archive) = archive.as_mut() else {
                return Err("the archive is no longer open".into());
            };
            archive
                .extract(self.dir.root(), |name| !in_platform_folder(name))
                .map_err(|e| format!("{e:#}"))
        });
        match done {
            Ok(()) => Ok(self.dir.root()),
            Err(e) => Err(anyhow!("{e}")),
        }
    }
}

/// The platform folder of the FMI 2.0 standard for this build.
pub const PLATFORM: &str = "linux64";

/// Whether an entry lies in `binaries/<PLATFORM>/`.
fn in_platform_folder(name: &str) -> bool {
    name.strip_prefix("binaries/")
        .and_then(|rest| rest.strip_prefix(PLATFORM))
        .is_some_and(|rest| rest.starts_with('/'))
}

/// The functions every FMU must export for cosim to open it; the others are looked up too and
/// are an error only when a call needs them (e.g. `fmi2GetFMUstate` for iterative coupling).
pub const REQUIRED_FUNCTIONS: [&str; 9] = [
    "fmi2Instantiate",
    "fmi2FreeInstance",
    "fmi2SetupExperiment",
    "fmi2EnterInitializationMode",
    "fmi2ExitInitializationMode",
    "fmi2DoStep",
    "fmi2GetReal",
    "fmi2SetReal",
    "fmi2Terminate",
];

/// Reads `modelDescription.xml` straight from the archive (nothing is unpacked), parses and
/// checks it, and checks that the archive has this platform's binary; returns the open archive
/// (its entry names and declared sizes checked), the description and the binary's entry name.
pub fn read_description(path: &Path) -> Result<(Archive, ModelDescription, String)> {
    let mut archive = Archive::open(path, Limits::default())?;
    let xml = archive
        .read("modelDescription.xml", MAX_XML_BYTES)
        .with_context(|| format!("{}: modelDescription.xml", path.display()))?
        .ok_or_else(|| anyhow!("{}: no modelDescription.xml in the archive", path.display()))?;
    let md = std::str::from_utf8(&xml)
        .map_err(|e| anyhow!("not UTF-8: {e}"))
        .and_then(model_description::parse)
        .with_context(|| format!("{}: invalid modelDescription.xml", path.display()))?;
    let binary = format!(
        "binaries/{PLATFORM}/{}.so",
        md.co_simulation.model_identifier
    );
    if !archive.contains(&binary) {
        bail!(
            "{}: no {PLATFORM} binary: {binary} is missing",
            path.display()
        );
    }
    Ok((archive, md, binary))
}

/// Reads and checks the description of `path` and unpacks only its `binaries/linux64/`
/// folder, without loading the binary: (the private folder holding it, the description, the
/// binary's path).
pub fn open_description(path: &Path) -> Result<(Extracted, ModelDescription, PathBuf)> {
    let (archive, md, binary) = read_description(path)?;
    let (dir, binary_path) = unpack_binary(archive, &binary)?;
    Ok((dir.dir, md, binary_path))
}

fn unpack_binary(mut archive: Archive, binary: &str) -> Result<(Files, PathBuf)> {
    let dir = archive::temp_dir()?;
    archive.extract(dir.root(), in_platform_folder)?;
    let path = dir.root().join(binary);
    Ok((
        Files {
            dir,
            archive: Mutex::new(Some(archive)),
            rest: OnceLock::new(),
        },
        path,
    ))
}

impl Fmu {
    /// Reads and checks the FMU at `path` and loads its binary: the model description is read
    /// from the archive and only `binaries/linux64/` is unpacked; the rest (resources) is
    /// unpacked on the first [`Fmu::instantiate`] or [`Fmu::resource_uri`].
    pub fn open(path: &Path, options: &OpenOptions) -> Result<Fmu> {
        let (archive, md, binary) = read_description(path)?;
        let (files, binary_path) = unpack_binary(archive, &binary)?;
        for lib in &options.preload {
            fmi::preload_global(lib)?;
        }
        if !options.no_auto_python
            && options.preload.is_empty()
            && fmi::needs_libpython(&binary_path)
        {
            let libpython = fmi::find_libpython().with_context(|| format!("{}", path.display()))?;
            fmi::preload_global(&libpython)?;
        }
        let binary = Binary::load(&binary_path)
            .with_context(|| format!("{}: {binary} is not a loadable binary", path.display()))?;
        let missing = binary.functions.missing();
        let lacking: Vec<&str> = REQUIRED_FUNCTIONS
            .iter()
            .copied()
            .filter(|f| missing.contains(f))
            .collect();
        if !lacking.is_empty() {
            bail!(
                "{}: the binary does not export {}",
                path.display(),
                lacking.join(", ")
            );
        }
        Ok(Fmu {
            path: path.to_path_buf(),
            md: Arc::new(md),
            files: Arc::new(files),
            binary: Arc::new(binary),
            echo: options.echo,
            options: options.clone(),
        })
    }

    /// The folder the FMU is unpacked into (removed when the last clone of this `Fmu` is
    /// dropped).
    pub fn unpacked_dir(&self) -> &Path {
        self.files.dir.root()
    }

    /// `file://` URI of the extracted resources folder, as passed to fmi2Instantiate (unpacks
    /// the archive's other files on the first call).
    pub fn resource_uri(&self) -> Result<String> {
        let root = self
            .files
            .unpack_rest()
            .with_context(|| format!("{}: cannot unpack", self.path.display()))?;
        Ok(file_uri(&root.join("resources")))
    }

    /// The options it was opened with (a `cosim-host` process opens it again with them).
    pub fn options(&self) -> &OpenOptions {
        &self.options
    }

    /// Names of FMI functions the binary lacks.
    pub fn missing_functions(&self) -> Vec<&'static str> {
        self.binary.functions.missing()
    }

    /// Creates a co-simulation instance called `name`.
    pub fn instantiate(&self, name: &str) -> Result<Instance> {
        let log = LogSink::new(self.echo);
        let callbacks = fmi::callbacks_for(&log);
        let c_name = CString::new(name).map_err(|_| anyhow!("instance name {name:?} has a NUL"))?;
        let c_guid = CString::new(self.md.guid.clone())?;
        let c_res = CString::new(self.resource_uri()?)?;
        let f = self
            .binary
            .functions
            .instantiate
            .ok_or_else(|| anyhow!("fmi2Instantiate missing"))?;
        // SAFETY: arguments follow fmi2Instantiate's contract; callbacks and log outlive the
        // instance (both are owned by the Instance, freed after fmi2FreeInstance).
        let comp = unsafe {
            f(
                c_name.as_ptr(),
                fmi::FMI2_COSIMULATION,
                c_guid.as_ptr(),
                c_res.as_ptr(),
                &*callbacks,
                0,
                0,
            )
        };
        if comp.is_null() {
            let lines = log.recent(20);
            bail!(
                "{name}: fmi2Instantiate of {} returned NULL{}",
                self.path.display(),
                format_log(&lines)
            );
        }
        Ok(Instance {
            name: name.to_string(),
            fmu: self.clone(),
            comp,
            _callbacks: callbacks,
            log,
            saved: std::ptr::null_mut(),
            time: None,
            saved_time: None,
            step_time: Duration::ZERO,
            calls: 0,
            terminated: false,
            orders: Vec::new(),
            watch: None,
        })
    }
}

fn format_log(lines: &[LogLine]) -> String {
    if lines.is_empty() {
        String::new()
    } else {
        let mut s = String::from("\n  FMU log:");
        for l in lines {
            s.push_str("\n    ");
            s.push_str(&l.to_string());
        }
        s
    }
}

/// A time for a message: rounded to 15 significant digits, so that the FMU's time after a step
/// from 0.499 s over 1 ms reads 0.5 s, as the master's tₙ = t₀ + n·h does, not
/// 0.49999999999999994 s.
pub fn time_label(t: f64) -> String {
    let rounded: f64 = format!("{t:.14e}").parse().unwrap_or(t);
    format!("{rounded}")
}

/// Whether `e` is an fmi2Discard returned by fmi2DoStep (in this process, [`FmuError`], or in
/// an isolated host, [`crate::host::RemoteStatus`]).
pub fn is_discarded_step(e: &anyhow::Error) -> bool {
    let (status, call) = if let Some(f) = e.downcast_ref::<FmuError>() {
        (f.status, f.call)
    } else if let Some(r) = e.downcast_ref::<crate::host::RemoteStatus>() {
        (r.status, r.call.as_str())
    } else {
        return false;
    };
    status == Fmi2Status::Discard && call == "fmi2DoStep"
}

/// An FMI call that failed (Discard, Error, Fatal, or an ABI breach).
#[derive(Debug, thiserror::Error)]
#[error("{instance}: {call} returned {status}{}{}", time.map(|t| format!(" at t = {} s", time_label(t))).unwrap_or_default(), format_log(log))]
pub struct FmuError {
    /// Instance name.
    pub instance: String,
    /// FMI function name.
    pub call: &'static str,
    /// Simulation time of the call, if in step mode: the FMU's current time, i.e. the end of
    /// its last completed step (the start of the step for a failing fmi2DoStep).
    pub time: Option<f64>,
    /// Status returned.
    pub status: Fmi2Status,
    /// The FMU's recent log lines.
    pub log: Vec<LogLine>,
}

/// A live FMU instance; freed (terminate + fmi2FreeInstance) on drop.
pub struct Instance {
    name: String,
    fmu: Fmu,
    comp: Fmi2Component,
    _callbacks: Box<fmi::Fmi2CallbackFunctions>,
    log: Arc<LogSink>,
    saved: Fmi2FmuState,
    time: Option<f64>,
    saved_time: Option<f64>,
    step_time: Duration,
    calls: u64,
    terminated: bool,
    /// Derivative orders (all 1) for fmi2SetRealInputDerivatives, kept between calls.
    orders: Vec<i32>,
    /// Where the calls made through [`Slave`] are announced to the in-process call timeout.
    watch: Option<Arc<crate::watchdog::Watch>>,
}

// SAFETY: an FMI 2.0 instance may be used from any thread as long as calls are not concurrent
// (FMI 2.0 §2.1.1); `&mut self` on every call guarantees that.
unsafe impl Send for Instance {}

macro_rules! need {
    ($self:ident, $f:ident, $cname:literal) => {
        $self.fmu.binary.functions.$f.ok_or_else(|| {
            anyhow!(
                "{}: the FMU binary does not export {} (needed here)",
                $self.name,
                $cname
            )
        })?
    };
}

impl Instance {
    /// The FMU this instance was made from.
    pub fn fmu(&self) -> &Fmu {
        &self.fmu
    }

    /// Recent log lines.
    pub fn log(&self, n: usize) -> Vec<LogLine> {
        self.log.recent(n)
    }

    /// Announces every later call made through [`Slave`] on `watch` (the in-process
    /// `master.call_timeout`, [`crate::watchdog`]).
    pub fn set_watch(&mut self, watch: Arc<crate::watchdog::Watch>) {
        self.watch = Some(watch);
    }

    /// `f` as the FMI call `call`, announced on the watch if there is one.
    fn watched<R>(&mut self, call: &'static str, f: impl FnOnce(&mut Self) -> R) -> R {
        let Some(w) = self.watch.clone() else {
            return f(self);
        };
        w.enter(call, self.time);
        let r = f(self);
        w.leave();
        r
    }

    fn check(&mut self, call: &'static str, raw: fmi::Fmi2StatusRaw) -> Result<Fmi2Status> {
        self.calls += 1;
        let status = Fmi2Status::from_raw(raw);
        match status {
            Fmi2Status::Ok | Fmi2Status::Warning => Ok(status),
            _ => Err(FmuError {
                instance: self.name.clone(),
                call,
                time: self.time,
                status,
                log: self.log.recent(20),
            }
            .into()),
        }
    }

    /// fmi2SetupExperiment (tolerance undefined) with start and optional stop time, s.
    pub fn setup_experiment(&mut self, start: f64, stop: Option<f64>) -> Result<()> {
        let f = need!(self, setup_experiment, "fmi2SetupExperiment");
        // SAFETY: valid component.
        let s = unsafe {
            f(
                self.comp,
                0,
                0.0,
                start,
                stop.is_some() as i32,
                stop.unwrap_or(0.0),
            )
        };
        self.check("fmi2SetupExperiment", s).map(|_| ())
    }

    /// fmi2EnterInitializationMode.
    pub fn enter_initialization_mode(&mut self) -> Result<()> {
        let f = need!(
            self,
            enter_initialization_mode,
            "fmi2EnterInitializationMode"
        );
        // SAFETY: valid component.
        let s = unsafe { f(self.comp) };
        self.check("fmi2EnterInitializationMode", s).map(|_| ())
    }

    /// fmi2ExitInitializationMode.
    pub fn exit_initialization_mode(&mut self) -> Result<()> {
        let f = need!(self, exit_initialization_mode, "fmi2ExitInitializationMode");
        // SAFETY: valid component.
        let s = unsafe { f(self.comp) };
        self.check("fmi2ExitInitializationMode", s).map(|_| ())
    }

    /// fmi2SetReal.
    pub fn set_real(&mut self, vr: &[u32], values: &[f64]) -> Result<()> {
        debug_assert_eq!(vr.len(), values.len());
        let f = need!(self, set_real, "fmi2SetReal");
        // SAFETY: both slices have vr.len() elements.
        let s = unsafe { f(self.comp, vr.as_ptr(), vr.len(), values.as_ptr()) };
        self.check("fmi2SetReal", s).map(|_| ())
    }

    /// fmi2GetReal.
    pub fn get_real(&mut self, vr: &[u32], values: &mut [f64]) -> Result<()> {
        debug_assert_eq!(vr.len(), values.len());
        let f = need!(self, get_real, "fmi2GetReal");
        // SAFETY: both slices have vr.len() elements.
        let s = unsafe { f(self.comp, vr.as_ptr(), vr.len(), values.as_mut_ptr()) };
        self.check("fmi2GetReal", s).map(|_| ())
    }

    /// fmi2SetInteger.
    pub fn set_integer(&mut self, vr: &[u32], values: &[i32]) -> Result<()> {
        let f = need!(self, set_integer, "fmi2SetInteger");
        // SAFETY: both slices have vr.len() elements.
        let s = unsafe { f(self.comp, vr.as_ptr(), vr.len(), values.as_ptr()) };
        self.check("fmi2SetInteger", s).map(|_| ())
    }

    /// fmi2SetBoolean.
    pub fn set_boolean(&mut self, vr: &[u32], values: &[bool]) -> Result<()> {
        let f = need!(self, set_boolean, "fmi2SetBoolean");
        let v: Vec<i32> = values.iter().map(|&b| b as i32).collect();
        // SAFETY: both slices have vr.len() elements.
        let s = unsafe { f(self.comp, vr.as_ptr(), vr.len(), v.as_ptr()) };
        self.check("fmi2SetBoolean", s).map(|_| ())
    }

    /// fmi2GetInteger.
    pub fn get_integer(&mut self, vr: &[u32], values: &mut [i32]) -> Result<()> {
        debug_assert_eq!(vr.len(), values.len());
        let f = need!(self, get_integer, "fmi2GetInteger");
        // SAFETY: both slices have vr.len() elements.
        let s = unsafe { f(self.comp, vr.as_ptr(), vr.len(), values.as_mut_ptr()) };
        self.check("fmi2GetInteger", s).map(|_| ())
    }

    /// fmi2GetBoolean.
    pub fn get_boolean(&mut self, vr: &[u32], values: &mut [bool]) -> Result<()> {
        debug_assert_eq!(vr.len(), values.len());
        let f = need!(self, get_boolean, "fmi2GetBoolean");
        let mut raw = vec![0i32; vr.len()];
        // SAFETY: both slices have vr.len() elements.
        let s = unsafe { f(self.comp, vr.as_ptr(), vr.len(), raw.as_mut_ptr()) };
        self.check("fmi2GetBoolean", s)?;
        for (b, r) in values.iter_mut().zip(raw) {
            *b = r != 0;
        }
        Ok(())
    }

    /// fmi2SetString.
    pub fn set_string(&mut self, vr: &[u32], values: &[&str]) -> Result<()> {
        let f = need!(self, set_string, "fmi2SetString");
        let owned: Vec<CString> = values
            .iter()
            .map(|s| CString::new(*s))
            .collect::<Result<_, _>>()
            .map_err(|_| anyhow!("a string value contains NUL"))?;
        let ptrs: Vec<*const std::ffi::c_char> = owned.iter().map(|c| c.as_ptr()).collect();
        // SAFETY: pointers valid for the call.
        let s = unsafe { f(self.comp, vr.as_ptr(), vr.len(), ptrs.as_ptr()) };
        self.check("fmi2SetString", s).map(|_| ())
    }

    /// fmi2SetRealInputDerivatives with order 1 (derivatives in units of the input per second).
    pub fn set_real_input_derivatives(&mut self, vr: &[u32], der: &[f64]) -> Result<()> {
        let f = need!(
            self,
            set_real_input_derivatives,
            "fmi2SetRealInputDerivatives"
        );
        if self.orders.len() < vr.len() {
            self.orders.resize(vr.len(), 1);
        }
        // SAFETY: all slices have at least vr.len() elements.
        let s = unsafe {
            f(
                self.comp,
                vr.as_ptr(),
                vr.len(),
                self.orders.as_ptr(),
                der.as_ptr(),
            )
        };
        self.check("fmi2SetRealInputDerivatives", s).map(|_| ())
    }

    /// fmi2DoStep from `t` over `h` seconds.
    pub fn do_step(&mut self, t: f64, h: f64) -> Result<()> {
        let f = need!(self, do_step, "fmi2DoStep");
        self.time = Some(t);
        let t0 = Instant::now();
        // SAFETY: valid component.
        let s = unsafe { f(self.comp, t, h, 0) };
        self.step_time += t0.elapsed();
        if Fmi2Status::from_raw(s) == Fmi2Status::Discard
            && let Some(end) = self.terminated_at(t)
        {
            self.calls += 1;
            self.time = Some(end);
            return Err(crate::master::Terminated {
                instance: self.name.clone(),
                time: end,
                signal: crate::master::EndSignal::Terminated,
            }
            .into());
        }
        self.check("fmi2DoStep", s)?;
        // Calls after the step (fmi2GetReal of its outputs) happen at its end.
        self.time = Some(t + h);
        Ok(())
    }

    /// After a Discard from the step that started at `t`: the time the FMU reached if it has
    /// ended the simulation (fmi2GetBooleanStatus(fmi2Terminated) true, FMI 2.0 CS §4.2.3),
    /// from fmi2GetRealStatus(fmi2LastSuccessfulTime), else `t`, the one time known to be
    /// reached. None (the Discard is an error) if the FMU cannot tell or says it has not.
    fn terminated_at(&mut self, t: f64) -> Option<f64> {
        let f = self.fmu.binary.functions.get_boolean_status?;
        let mut terminated: fmi2_ffi::Fmi2Boolean = fmi2_ffi::FMI2_FALSE;
        // SAFETY: valid component; the FMU writes one fmi2Boolean.
        let s = unsafe { f(self.comp, fmi2_ffi::FMI2_TERMINATED, &mut terminated) };
        self.calls += 1;
        if Fmi2Status::from_raw(s) != Fmi2Status::Ok || terminated == fmi2_ffi::FMI2_FALSE {
            return None;
        }
        let Some(f) = self.fmu.binary.functions.get_real_status else {
            return Some(t);
        };
        let mut last = t;
        // SAFETY: valid component; the FMU writes one fmi2Real.
        let s = unsafe { f(self.comp, fmi2_ffi::FMI2_LAST_SUCCESSFUL_TIME, &mut last) };
        self.calls += 1;
        Some(
            if Fmi2Status::from_raw(s) == Fmi2Status::Ok && last.is_finite() {
                last
            } else {
                t
            },
        )
    }

    /// Saves the state into the instance's slot (fmi2GetFMUstate, reusing the slot).
    pub fn save_state(&mut self) -> Result<()> {
        let f = need!(self, get_fmu_state, "fmi2GetFMUstate");
        // SAFETY: `saved` is null or a state this FMU returned; the FMU may overwrite it.
        let s = unsafe { f(self.comp, &mut self.saved) };
        self.check("fmi2GetFMUstate", s)?;
        self.saved_time = self.time;
        Ok(())
    }

    /// Restores the state saved last (fmi2SetFMUstate).
    pub fn restore_state(&mut self) -> Result<()> {
        if self.saved.is_null() {
            bail!("{}: no saved FMU state to restore", self.name);
        }
        let f = need!(self, set_fmu_state, "fmi2SetFMUstate");
        // SAFETY: `saved` is a state this FMU returned.
        let s = unsafe { f(self.comp, self.saved) };
        self.check("fmi2SetFMUstate", s)?;
        self.time = self.saved_time;
        Ok(())
    }

    /// fmi2Terminate (once).
    pub fn terminate(&mut self) -> Result<()> {
        if self.terminated {
            return Ok(());
        }
        self.terminated = true;
        let f = need!(self, terminate, "fmi2Terminate");
        // SAFETY: valid component.
        let s = unsafe { f(self.comp) };
        self.check("fmi2Terminate", s).map(|_| ())
    }
}

impl Drop for Instance {
    fn drop(&mut self) {
        let funcs = self.fmu.binary.functions;
        if !self.saved.is_null()
            && let Some(free) = funcs.free_fmu_state
        {
            // SAFETY: `saved` is a state of this component.
            unsafe { free(self.comp, &mut self.saved) };
        }
        if let Some(free) = funcs.free_instance {
            // SAFETY: the component is freed exactly once, after which nothing uses it.
            unsafe { free(self.comp) };
        }
    }
}

impl Slave for Instance {
    fn name(&self) -> &str {
        &self.name
    }
    fn can_get_set_state(&self) -> bool {
        self.fmu.md.co_simulation.can_get_and_set_fmu_state
    }
    fn can_interpolate_inputs(&self) -> bool {
        self.fmu.md.co_simulation.can_interpolate_inputs
    }
    fn setup(&mut self, start: f64, stop: Option<f64>) -> Result<()> {
        self.watched("fmi2SetupExperiment", |i| i.setup_experiment(start, stop))?;
        self.watched(
            "fmi2EnterInitializationMode",
            Instance::enter_initialization_mode,
        )
    }
    fn exit_initialization(&mut self) -> Result<()> {
        self.watched(
            "fmi2ExitInitializationMode",
            Instance::exit_initialization_mode,
        )
    }
    fn set_real(&mut self, vr: &[u32], values: &[f64]) -> Result<()> {
        self.watched("fmi2SetReal", |i| i.set_real(vr, values))
    }
    fn get_real(&mut self, vr: &[u32], values: &mut [f64]) -> Result<()> {
        self.watched("fmi2GetReal", |i| i.get_real(vr, values))
    }
    fn set_real_input_derivatives(&mut self, vr: &[u32], der: &[f64]) -> Result<()> {
        self.watched("fmi2SetRealInputDerivatives", |i| {
            i.set_real_input_derivatives(vr, der)
        })
    }
    fn set_integer(&mut self, vr: &[u32], values: &[i32]) -> Result<()> {
        self.watched("fmi2SetInteger", |i| i.set_integer(vr, values))
    }
    fn get_integer(&mut self, vr: &[u32], values: &mut [i32]) -> Result<()> {
        self.watched("fmi2GetInteger", |i| i.get_integer(vr, values))
    }
    fn set_boolean(&mut self, vr: &[u32], values: &[bool]) -> Result<()> {
        self.watched("fmi2SetBoolean", |i| i.set_boolean(vr, values))
    }
    fn get_boolean(&mut self, vr: &[u32], values: &mut [bool]) -> Result<()> {
        self.watched("fmi2GetBoolean", |i| i.get_boolean(vr, values))
    }
    fn do_step(&mut self, t: f64, h: f64) -> Result<()> {
        // The watch records the step's start as its time: what the error message names.
        self.time = Some(t);
        self.watched("fmi2DoStep", |i| i.do_step(t, h))
    }
    fn save_state(&mut self) -> Result<()> {
        self.watched("fmi2GetFMUstate", Instance::save_state)
    }
    fn restore_state(&mut self) -> Result<()> {
        self.watched("fmi2SetFMUstate", Instance::restore_state)
    }
    fn terminate(&mut self) -> Result<()> {
        self.watched("fmi2Terminate", Instance::terminate)
    }
    fn calls(&self) -> u64 {
        self.calls
    }
    fn step_time(&self) -> Duration {
        self.step_time
    }
    fn recent_log(&self) -> Vec<LogLine> {
        self.log.recent(20)
    }
    fn log_counts(&self) -> Option<fmi::LogCounts> {
        Some(self.log.log_counts())
    }
}

/// The `file://` URI of an absolute path: every byte but RFC 3986's unreserved characters and
/// `/` percent-encoded (FMI 2.0 §2.1.9 asks for an RFC 3986 URI, and FMUs decode `%XX`: a
/// space or a `%` in the path must reach them escaped).
pub fn file_uri(path: &Path) -> String {
    use std::os::unix::ffi::OsStrExt;
    let mut uri = String::from("file://");
    for &b in path.as_os_str().as_bytes() {
        if b.is_ascii_alphanumeric() || b"-._~/".contains(&b) {
            uri.push(b as char);
        } else {
            uri.push_str(&format!("%{b:02X}"));
        }
    }
    uri
}

#[cfg(test)]
mod tests {
    use super::*;

    /// What the importer encodes, the exporter (`fmi2::resource_path`) decodes to the same
    /// path, byte for byte, for the characters a temporary or user folder may hold.
    #[test]
    fn file_uri_round_trips_through_the_exporter() {
        use std::os::unix::ffi::OsStrExt;
        let raw: &[u8] = b"/tmp/a b/100%/#?&=+;,@/\xc3\xbc/\xff/plain-._~/resources";
        let path = Path::new(std::ffi::OsStr::from_bytes(raw));
        let uri = file_uri(path);
        assert!(
            uri.is_ascii() && !uri[7..].contains([' ', '#', '?', '&']),
            "{uri}"
        );
        assert_eq!(
            uri,
            "file:///tmp/a%20b/100%25/%23%3F%26%3D%2B%3B%2C%40/%C3%BC/%FF/plain-._~/resources"
        );
        assert_eq!(fmi2::resource_path(&uri).as_deref(), Some(path));
        let plain = Path::new("/tmp/.tmpAb12/resources");
        assert_eq!(file_uri(plain), "file:///tmp/.tmpAb12/resources");
    }
}
