//! The FMI 2.0 Co-Simulation C ABI as seen from the importing side: the function table
//! resolved from a shared library, and the callbacks handed to `fmi2Instantiate`.
//!
//! The C types and function types are `fmi2-ffi`'s, written from the FMI 2.0.4 headers
//! (fmi2FunctionTypes.h, fmi2TypesPlatform.h) and shared with the export layer; the master
//! depends on no exporter crate.

use std::collections::VecDeque;
use std::ffi::{CStr, c_char, c_int, c_void};
use std::path::Path;
use std::sync::{Arc, Mutex};

pub use fmi2_ffi::{
    Fmi2Boolean, Fmi2CallbackAllocateMemory, Fmi2CallbackFreeMemory, Fmi2CallbackFunctions,
    Fmi2CallbackLogger, Fmi2Component, Fmi2ComponentEnvironment, Fmi2FmuState, Fmi2Integer,
    Fmi2Real, Fmi2StepFinished, Fmi2String, Fmi2ValueReference,
};

/// `fmi2Status` as an integer (returned by every function). Values outside 0..=5 are a broken FMU.
pub type Fmi2StatusRaw = fmi2_ffi::Fmi2Status;

/// `fmi2Status`, ordered by severity.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, serde::Serialize)]
pub enum Fmi2Status {
    /// fmi2OK
    Ok,
    /// fmi2Warning
    Warning,
    /// fmi2Discard
    Discard,
    /// fmi2Error
    Error,
    /// fmi2Fatal
    Fatal,
    /// fmi2Pending (only from asynchronous fmi2DoStep)
    Pending,
    /// A value that is no fmi2Status: the FMU broke the ABI. It is an error like fmi2Fatal,
    /// but reported as what it is, not as a status the FMU never returned.
    Invalid(Fmi2StatusRaw),
}

impl Fmi2Status {
    /// Maps the raw C value.
    pub fn from_raw(raw: Fmi2StatusRaw) -> Fmi2Status {
        match raw {
            0 => Fmi2Status::Ok,
            1 => Fmi2Status::Warning,
            2 => Fmi2Status::Discard,
            3 => Fmi2Status::Error,
            4 => Fmi2Status::Fatal,
            5 => Fmi2Status::Pending,
            other => Fmi2Status::Invalid(other),
        }
    }

    /// The standard's name, e.g. `fmi2Discard` (`invalid status` for a value outside 0..=5;
    /// [`std::fmt::Display`] adds the value).
    pub fn name(self) -> &'static str {
        match self {
            Fmi2Status::Ok => "fmi2OK",
            Fmi2Status::Warning => "fmi2Warning",
            Fmi2Status::Discard => "fmi2Discard",
            Fmi2Status::Error => "fmi2Error",
            Fmi2Status::Fatal => "fmi2Fatal",
            Fmi2Status::Pending => "fmi2Pending",
            Fmi2Status::Invalid(_) => "invalid status",
        }
    }
}

impl std::fmt::Display for Fmi2Status {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Fmi2Status::Invalid(raw) => write!(f, "invalid status {raw}"),
            other => f.write_str(other.name()),
        }
    }
}

/// `fmi2Type`: fmi2ModelExchange = 0, fmi2CoSimulation = 1.
pub const FMI2_COSIMULATION: c_int = fmi2_ffi::FMI2_COSIMULATION;

unsafe extern "C" {
    fn cosim_logger(
        env: Fmi2ComponentEnvironment,
        instance: Fmi2String,
        status: Fmi2StatusRaw,
        category: Fmi2String,
        message: Fmi2String,
        ...
    );
    fn cosim_allocate(n: usize, size: usize) -> *mut c_void;
    fn cosim_free(p: *mut c_void);
}

/// One message an FMU sent through the logger callback.
#[derive(Debug, Clone, serde::Serialize)]
pub struct LogLine {
    /// Instance name the FMU passed.
    pub instance: String,
    /// Status the FMU attached.
    pub status: Fmi2Status,
    /// Category the FMU attached.
    pub category: String,
    /// The formatted message.
    pub message: String,
}

impl std::fmt::Display for LogLine {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "[{}] {} {}: {}",
            self.instance, self.status, self.category, self.message
        )
    }
}

/// Receives an instance's log messages: keeps the last `LOG_KEEP` for error reports, counts
/// them all, and echoes warnings and worse to stderr if asked, at most `ECHO_LIMIT` of them per
/// instance (an FMU that logs every step would otherwise bury the run's own output and slow it
/// down by its terminal).
#[derive(Debug)]
pub struct LogSink {
    lines: Mutex<VecDeque<LogLine>>,
    counts: Mutex<LogCounts>,
    /// Echo messages with at least this status to stderr (None: never).
    pub echo: Option<Fmi2Status>,
}

/// How many recent log lines an instance keeps for error messages.
pub const LOG_KEEP: usize = 200;

/// How many messages per instance are echoed to stderr; the rest are counted (and the last
/// `LOG_KEEP` kept) but not shown.
pub const ECHO_LIMIT: u64 = 100;

/// Longest message kept, in bytes (csrc/callbacks.c cuts there too).
pub const MESSAGE_MAX: usize = 4096;

/// Flags csrc/callbacks.c passes with a message.
const FLAG_TRUNCATED: c_int = 1;
const FLAG_UNFORMATTED: c_int = 2;

/// What an instance logged over the run, for the sidecar.
#[derive(Debug, Clone, Default, PartialEq, Eq, serde::Serialize)]
pub struct LogCounts {
    /// Messages received.
    pub messages: u64,
    /// Messages echoed to stderr.
    pub echoed: u64,
    /// Messages that would have been echoed but for `ECHO_LIMIT`.
    pub suppressed: u64,
    /// Messages cut at `MESSAGE_MAX` bytes.
    pub truncated: u64,
    /// Messages whose format had a conversion cosim does not expand (such as `%n`): kept as
    /// the raw format text.
    pub unformatted: u64,
}

impl LogSink {
    /// A sink that echoes messages of status `echo` or worse to stderr.
    pub fn new(echo: Option<Fmi2Status>) -> Arc<LogSink> {
        Arc::new(LogSink {
            lines: Mutex::new(VecDeque::new()),
            counts: Mutex::new(LogCounts::default()),
            echo,
        })
    }

    /// Counts and stores a line (cut at `MESSAGE_MAX` bytes; the oldest dropped beyond
    /// `LOG_KEEP`), echoing it if its status asks for it and the instance has not used up
    /// `ECHO_LIMIT`.
    pub fn push(&self, mut line: LogLine) {
        if line.message.len() > MESSAGE_MAX {
            let mut cut = MESSAGE_MAX;
            while !line.message.is_char_boundary(cut) {
                cut -= 1;
            }
            line.message.truncate(cut);
            line.message.push_str(" [truncated]");
            self.counts().truncated += 1;
        }
        self.store(line);
    }

    /// As `push` for a message already bounded (and its marks appended) by csrc/callbacks.c.
    fn store(&self, line: LogLine) {
        {
            let mut c = self.counts();
            c.messages += 1;
            if let Some(level) = self.echo
                && line.status >= level
            {
                if c.echoed < ECHO_LIMIT {
                    c.echoed += 1;
                    eprintln!("{line}");
                } else {
                    if c.suppressed == 0 {
                        eprintln!(
                            "[{}] further messages suppressed ({ECHO_LIMIT} shown; all are \
                             counted in the sidecar)",
                            line.instance
                        );
                    }
                    c.suppressed += 1;
                }
            }
        }
        let mut lines = self.lines.lock().unwrap_or_else(|e| e.into_inner());
        if lines.len() == LOG_KEEP {
            lines.pop_front();
        }
        lines.push_back(line);
    }

    fn counts(&self) -> std::sync::MutexGuard<'_, LogCounts> {
        self.counts.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// The counts so far.
    pub fn log_counts(&self) -> LogCounts {
        self.counts().clone()
    }

    /// The last `n` stored lines, oldest first.
    pub fn recent(&self, n: usize) -> Vec<LogLine> {
        let lines = self.lines.lock().unwrap_or_else(|e| e.into_inner());
        let skip = lines.len().saturating_sub(n);
        lines.iter().skip(skip).cloned().collect()
    }
}

fn lossy(p: *const c_char) -> String {
    if p.is_null() {
        String::new()
    } else {
        // SAFETY: the FMU passes NUL-terminated strings (FMI 2.0 §2.1.5); null was checked.
        unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
    }
}

/// Called from csrc/callbacks.c with the formatted message (at most `MESSAGE_MAX` bytes, its
/// strings copied there from the FMU's memory without faulting); `env` is a `*const LogSink`.
///
/// # Safety
/// `env` must be null or the pointer to a live `LogSink` given as componentEnvironment; the
/// strings must be NUL-terminated.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn cosim_log_forward(
    env: *mut c_void,
    instance: *const c_char,
    status: c_int,
    category: *const c_char,
    message: *const c_char,
    flags: c_int,
) {
    let mut line = LogLine {
        instance: lossy(instance),
        status: Fmi2Status::from_raw(status),
        category: lossy(category),
        message: lossy(message),
    };
    if flags & FLAG_UNFORMATTED != 0 {
        line.message
            .push_str(" [format not expanded: it has a conversion such as %n]");
    }
    if flags & FLAG_TRUNCATED != 0 {
        line.message.push_str(" [truncated]");
    }
    // A panic must not unwind into C.
    let _ = std::panic::catch_unwind(|| {
        if env.is_null() {
            eprintln!("{line}");
        } else {
            // SAFETY: env is the LogSink pointer we registered; it outlives the instance.
            let sink = unsafe { &*(env as *const LogSink) };
            {
                let mut c = sink.counts();
                c.truncated += u64::from(flags & FLAG_TRUNCATED != 0);
                c.unformatted += u64::from(flags & FLAG_UNFORMATTED != 0);
            }
            sink.store(line);
        }
    });
}

/// The callbacks struct for an instance whose messages go to `sink`.
pub fn callbacks_for(sink: &Arc<LogSink>) -> Box<Fmi2CallbackFunctions> {
    Box::new(Fmi2CallbackFunctions {
        logger: Some(cosim_logger),
        allocate_memory: Some(cosim_allocate),
        free_memory: Some(cosim_free),
        step_finished: None,
        component_environment: Arc::as_ptr(sink) as *mut c_void,
    })
}

macro_rules! fmi_functions {
    ($( $field:ident : $sym:literal => $ty:ident; )*) => {
        /// Every FMI 2.0 CS function the binary exports; `None` when missing (an error only when
        /// the master needs that call).
        #[allow(missing_docs)]
        #[derive(Clone, Copy)]
        pub struct Functions {
            $( pub $field: Option<fmi2_ffi::types::$ty>, )*
        }

        impl Functions {
            /// Resolves every symbol in `lib`.
            fn resolve(lib: &libloading::Library) -> Functions {
                Functions {
                    $( $field: unsafe {
                        // SAFETY: the symbol's type is the one the FMI 2.0 headers declare.
                        lib.get::<fmi2_ffi::types::$ty>($sym)
                            .ok()
                            .map(|s| *s)
                    }, )*
                }
            }

            /// C names of the functions the binary lacks.
            pub fn missing(&self) -> Vec<&'static str> {
                let mut out = Vec::new();
                $( if self.$field.is_none() {
                    out.push(std::str::from_utf8(&$sym[..$sym.len() - 1]).unwrap_or("?"));
                } )*
                out
            }
        }
    };
}

fmi_functions! {
    get_types_platform: b"fmi2GetTypesPlatform\0" => GetTypesPlatform;
    get_version: b"fmi2GetVersion\0" => GetVersion;
    set_debug_logging: b"fmi2SetDebugLogging\0" => SetDebugLogging;
    instantiate: b"fmi2Instantiate\0" => Instantiate;
    free_instance: b"fmi2FreeInstance\0" => FreeInstance;
    setup_experiment: b"fmi2SetupExperiment\0" => SetupExperiment;
    enter_initialization_mode: b"fmi2EnterInitializationMode\0" => EnterInitializationMode;
    exit_initialization_mode: b"fmi2ExitInitializationMode\0" => ExitInitializationMode;
    terminate: b"fmi2Terminate\0" => Terminate;
    reset: b"fmi2Reset\0" => Reset;
    get_real: b"fmi2GetReal\0" => GetReal;
    get_integer: b"fmi2GetInteger\0" => GetInteger;
    get_boolean: b"fmi2GetBoolean\0" => GetBoolean;
    get_string: b"fmi2GetString\0" => GetString;
    set_real: b"fmi2SetReal\0" => SetReal;
    set_integer: b"fmi2SetInteger\0" => SetInteger;
    set_boolean: b"fmi2SetBoolean\0" => SetBoolean;
    set_string: b"fmi2SetString\0" => SetString;
    get_fmu_state: b"fmi2GetFMUstate\0" => GetFmuState;
    set_fmu_state: b"fmi2SetFMUstate\0" => SetFmuState;
    free_fmu_state: b"fmi2FreeFMUstate\0" => FreeFmuState;
    serialized_fmu_state_size: b"fmi2SerializedFMUstateSize\0" => SerializedFmuStateSize;
    serialize_fmu_state: b"fmi2SerializeFMUstate\0" => SerializeFmuState;
    deserialize_fmu_state: b"fmi2DeSerializeFMUstate\0" => DeSerializeFmuState;
    get_directional_derivative: b"fmi2GetDirectionalDerivative\0" => GetDirectionalDerivative;
    set_real_input_derivatives: b"fmi2SetRealInputDerivatives\0" => SetRealInputDerivatives;
    get_real_output_derivatives: b"fmi2GetRealOutputDerivatives\0" => GetRealOutputDerivatives;
    do_step: b"fmi2DoStep\0" => DoStep;
    cancel_step: b"fmi2CancelStep\0" => CancelStep;
    get_status: b"fmi2GetStatus\0" => GetStatus;
    get_real_status: b"fmi2GetRealStatus\0" => GetRealStatus;
    get_integer_status: b"fmi2GetIntegerStatus\0" => GetIntegerStatus;
    get_boolean_status: b"fmi2GetBooleanStatus\0" => GetBooleanStatus;
    get_string_status: b"fmi2GetStringStatus\0" => GetStringStatus;
}

/// A loaded FMU binary and its resolved function table. The library stays loaded while any
/// `Arc<Binary>` lives, so function pointers copied from `functions` stay valid.
pub struct Binary {
    /// Resolved functions (`None` where the binary lacks the symbol).
    pub functions: Functions,
    _lib: libloading::Library,
}

impl std::fmt::Debug for Binary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Binary")
            .field("missing", &self.functions.missing())
            .finish()
    }
}

impl Binary {
    /// Loads the shared library at `path` (RTLD_NOW | RTLD_LOCAL, so two FMUs exporting the same
    /// `fmi2*` names do not clash) and resolves every FMI function.
    pub fn load(path: &Path) -> anyhow::Result<Binary> {
        use libloading::os::unix::{Library, RTLD_LOCAL, RTLD_NOW};
        // SAFETY: loading runs the library's initialisers; an FMU binary is trusted code by
        // nature (the user asked to run it).
        let lib = unsafe { Library::open(Some(path), RTLD_NOW | RTLD_LOCAL) }.map_err(|e| {
            anyhow::anyhow!(
                "cannot load the FMU binary {}: {e}{}",
                path.display(),
                if e.to_string().contains("undefined symbol: Py") {
                    " (the FMU expects libpython in the host process: see `preload` in docs/cosim.md)"
                } else {
                    ""
                }
            )
        })?;
        let lib: libloading::Library = lib.into();
        let functions = Functions::resolve(&lib);
        Ok(Binary {
            functions,
            _lib: lib,
        })
    }
}

/// Loads a shared library with RTLD_GLOBAL and keeps it loaded for the life of the process, so
/// FMUs that expect symbols from the host (pythonfmu FMUs expect libpython) find them.
pub fn preload_global(path: &Path) -> anyhow::Result<()> {
    use libloading::os::unix::{Library, RTLD_GLOBAL, RTLD_NOW};
    // SAFETY: as for Binary::load; the user named this library.
    let lib = unsafe { Library::open(Some(path), RTLD_NOW | RTLD_GLOBAL) }
        .map_err(|e| anyhow::anyhow!("cannot preload {} globally: {e}", path.display()))?;
    // Never unloaded: symbols resolved against it by later FMUs must stay valid.
    std::mem::forget(lib);
    Ok(())
}

/// Finds libpython for FMUs built with pythonfmu: `$COSIM_LIBPYTHON` if set, else asks the
/// `python3` on PATH (a venv's python reports its base installation's library).
pub fn find_libpython() -> anyhow::Result<std::path::PathBuf> {
    if let Some(p) = std::env::var_os("COSIM_LIBPYTHON") {
        return Ok(p.into());
    }
    let python = std::env::var_os("COSIM_PYTHON").unwrap_or_else(|| "python3".into());
    let out = std::process::Command::new(&python)
        .args([
            "-c",
            "import sysconfig,os;print(os.path.join(sysconfig.get_config_var('LIBDIR') or '', sysconfig.get_config_var('LDLIBRARY') or ''))",
        ])
        .output()
        .map_err(|e| {
            anyhow::anyhow!(
                "this FMU needs libpython; could not run {}: {e} (set COSIM_LIBPYTHON to the library)",
                python.to_string_lossy()
            )
        })?;
    let path = String::from_utf8_lossy(&out.stdout).trim().to_string();
    if !out.status.success() || path.is_empty() || !Path::new(&path).exists() {
        anyhow::bail!(
            "this FMU needs libpython; {} did not report an existing shared libpython ({path:?}); set COSIM_LIBPYTHON",
            python.to_string_lossy()
        );
    }
    Ok(path.into())
}

/// Whether a binary expects the Python C API from its host (pythonfmu FMUs do): scans the file
/// for the `Py_Initialize` symbol name without loading it.
pub fn needs_libpython(binary: &Path) -> bool {
    let Ok(bytes) = std::fs::read(binary) else {
        return false;
    };
    let needle = b"Py_Initialize";
    let mentions = bytes.windows(needle.len()).any(|w| w == needle);
    // A binary that links libpython itself (DT_NEEDED) brings it along: no preload needed.
    let links = bytes.windows(10).any(|w| w == b"libpython3");
    mentions && !links
}
