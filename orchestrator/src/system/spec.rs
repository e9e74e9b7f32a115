//! The system description's JSON types (docs/cosim.md, docs/system.schema.json) and their
//! parsing: unknown fields and keys given twice are rejected, every error names the JSON path.

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::{Result, anyhow};
use serde::{Deserialize, Serialize};

use crate::master::{AccelerationKind, Algorithm, InputMode, Predictor};

/// The whole file.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SystemFile {
    /// Instances by name (no dot in a name).
    #[serde(deserialize_with = "unique_map")]
    pub fmus: BTreeMap<String, FmuSpec>,
    /// System-level parameters by name: one value set into several FMU variables (the train's
    /// speed into the vehicle and the track, a pier's height into the wind and the bridge), so
    /// that they cannot disagree.
    #[serde(default, deserialize_with = "unique_map")]
    pub parameters: BTreeMap<String, SystemParameter>,
    /// Connections output → input.
    #[serde(default)]
    pub connections: Vec<ConnectionSpec>,
    /// Master settings.
    pub master: MasterSpec,
    /// Result file settings.
    #[serde(default)]
    pub output: Option<OutputSpec>,
}

/// Deserializes a JSON object into a map, rejecting a key given twice (serde's own maps keep
/// the last silently, which would drop an instance or a parameter without a word).
fn unique_map<'de, D, V>(de: D) -> std::result::Result<BTreeMap<String, V>, D::Error>
where
    D: serde::Deserializer<'de>,
    V: Deserialize<'de>,
{
    struct Visitor<V>(std::marker::PhantomData<V>);
    impl<'de, V: Deserialize<'de>> serde::de::Visitor<'de> for Visitor<V> {
        type Value = BTreeMap<String, V>;
        fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
            f.write_str("an object")
        }
        fn visit_map<A: serde::de::MapAccess<'de>>(
            self,
            mut map: A,
        ) -> std::result::Result<Self::Value, A::Error> {
            let mut out = BTreeMap::new();
            while let Some(key) = map.next_key::<String>()? {
                if out.contains_key(&key) {
                    return Err(serde::de::Error::custom(format!("{key:?} is given twice")));
                }
                let value = map.next_value()?;
                out.insert(key, value);
            }
            Ok(out)
        }
    }
    de.deserialize_map(Visitor(std::marker::PhantomData))
}

/// One instance.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FmuSpec {
    /// `.fmu` path, relative to the JSON file or absolute.
    pub path: String,
    /// Start values set before initialization.
    #[serde(default, deserialize_with = "unique_map")]
    pub parameters: BTreeMap<String, ParamValue>,
    /// Shared libraries to load globally before this FMU's binary (relative paths as `path`).
    #[serde(default)]
    pub preload: Vec<String>,
}

/// A system-level parameter: its value, set into every target before initialization.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SystemParameter {
    /// The value, as an FMU parameter's.
    pub value: ParamValue,
    /// The value's unit; when given, every target that declares a unit must declare this one.
    #[serde(default)]
    pub unit: Option<String>,
    /// `<instance>.<variable>` names, `[*]` patterns allowed; each must match at least one
    /// settable variable, none may also be set in its instance's own `parameters`.
    pub targets: Vec<String>,
    /// What the parameter is, for people.
    #[serde(default)]
    pub description: Option<String>,
}

/// A parameter value.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(untagged)]
pub enum ParamValue {
    /// Real, Integer or Enumeration variable.
    Number(f64),
    /// Boolean variable.
    Bool(bool),
    /// String variable.
    String(String),
}

/// One connection (or pattern of connections with `[*]`).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConnectionSpec {
    /// `<instance>.<output>`.
    pub from: String,
    /// `<instance>.<input>`.
    pub to: String,
}

/// What to do when an iterative step does not converge.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum OnDivergence {
    /// Warn with the time and residual, accept the last iterate.
    Warn,
    /// Stop the run with an error.
    Error,
}

/// Iterative-scheme settings.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IterationSpec {
    /// Most iterations per step (default 50).
    pub max: Option<usize>,
    /// Absolute residual limit.
    pub tolerance: Option<f64>,
    /// Relative residual limit (default 1e-10 when neither limit is given).
    pub relative_tolerance: Option<f64>,
    /// Acceleration (default iqn-ils).
    pub acceleration: Option<AccelerationKind>,
    /// ω (default 0.5).
    pub relaxation: Option<f64>,
    /// IQN-ILS windows reused (default 8).
    pub reuse: Option<usize>,
    /// Most IQN-ILS secant columns kept over those windows (default 100).
    pub columns: Option<usize>,
    /// IQN-ILS QR2 filter (default 1e-3).
    pub filter: Option<f64>,
    /// First iterate of a step: `constant` (default) or `linear` extrapolation.
    pub predictor: Option<Predictor>,
    /// The instances whose input connections the acceleration works on (default: all); the
    /// connections into the others take the plain fixed-point update. Each at most once, at
    /// least one.
    pub accelerate: Option<Vec<String>>,
    /// Non-convergence policy (default warn).
    pub on_divergence: Option<OnDivergence>,
    /// Sweep inside an iteration: parallel (Jacobi, default) or serial (Gauss–Seidel).
    pub scheme: Option<Sweep>,
}

/// Settings of the initial coupling (docs/cosim.md §2), each overriding its default: the
/// iteration's `max`, `tolerance`, `relative_tolerance` and `on_divergence`, and IQN-ILS with
/// relaxation 1 and filter 1e-6 whatever the steps use.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitializationSpec {
    /// Acceleration of the rounds (default iqn-ils).
    pub acceleration: Option<AccelerationKind>,
    /// ω of `constant`, first factor of Aitken and IQN-ILS (default 1).
    pub relaxation: Option<f64>,
    /// Most rounds beyond one per unit plus one (default: `iteration.max`, else 100).
    pub max: Option<usize>,
    /// Absolute residual limit (default: the iteration's).
    pub tolerance: Option<f64>,
    /// Relative residual limit (default: the iteration's).
    pub relative_tolerance: Option<f64>,
    /// IQN-ILS filter: secant columns with less than this fraction of their norm orthogonal
    /// to the newer ones are dropped (default 1e-6).
    pub filter: Option<f64>,
    /// Not settling: warn (default: the iteration's policy) or error.
    pub on_divergence: Option<OnDivergence>,
}

/// How units step inside one iteration of the iterative algorithm.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Sweep {
    /// All units step from the same iterate (preCICE parallel-implicit).
    Parallel,
    /// Units step in order, each using its predecessors' fresh outputs (serial-implicit).
    Serial,
}

/// Master settings.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MasterSpec {
    /// Scheme.
    pub algorithm: Algorithm,
    /// Macro step, s.
    pub step: f64,
    /// Start time, s (default 0).
    #[serde(default)]
    pub start: Option<f64>,
    /// Stop time, s.
    #[serde(default)]
    pub stop: Option<f64>,
    /// Input hold (default constant).
    #[serde(default)]
    pub inputs: Option<InputMode>,
    /// Gauss–Seidel order.
    #[serde(default)]
    pub order: Option<Vec<String>>,
    /// Iterative settings.
    #[serde(default)]
    pub iteration: Option<IterationSpec>,
    /// Initial-coupling settings.
    #[serde(default)]
    pub initialization: Option<InitializationSpec>,
    /// 1: never step units in parallel threads.
    #[serde(default)]
    pub threads: Option<usize>,
    /// Where the FMUs run: in this process (default) or each in a `cosim-host` child process
    /// ([`crate::host`]).
    #[serde(default)]
    pub isolation: Option<crate::host::Isolation>,
    /// Seconds an FMI call may take: with process isolation its host process is killed; in
    /// process `cosim run` ends the run around the call ([`crate::watchdog`]).
    #[serde(default)]
    pub call_timeout: Option<f64>,
    /// What an fmi2Discard from fmi2DoStep without fmi2Terminated does (default `error`).
    #[serde(default)]
    pub on_discard: Option<crate::master::OnDiscard>,
}

/// Result settings.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputSpec {
    /// CSV path (relative to the JSON file); default `<system>.csv`.
    pub path: Option<String>,
    /// Recorded variables (`[*]` allowed); default every Real output.
    pub variables: Option<Vec<String>>,
    /// Write every n-th step (default 1).
    pub every: Option<u64>,
}

/// Parses the JSON text of a system description; errors name `file` and the JSON path.
pub fn parse(file: &Path, text: &str) -> Result<SystemFile> {
    let de = &mut serde_json::Deserializer::from_str(text);
    serde_path_to_error::deserialize(de).map_err(|e| {
        let path = e.path().to_string();
        let inner = e.into_inner();
        let path = if path == "." {
            "(top level)".to_string()
        } else {
            path
        };
        anyhow!("{}: {path}: {inner}", file.display())
    })
}
