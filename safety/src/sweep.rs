//! Sweeps of a coupled system over parameters (train speed × wind speed), with the indices of
//! each case and the critical wind speed per train speed by bisection.
//!
//! Every case is a run of `cosim` on the base system with some parameters replaced; its CSV
//! (with its sidecar) and a JSON with its parameters and indices are written to
//! `<output>/cases/` as soon as it finishes (the indices are computed from the rows in memory), so a sweep that is stopped and started again skips the finished cases (a case is
//! identified by its parameter values, and reused only if the base system, the run settings and
//! the FMUs are unchanged). Cases run in parallel over the cores (rayon).

use crate::indices::{Evaluation, Limits, Options, evaluate};
use crate::results::Table;
use anyhow::{Context, Result, anyhow, bail};
use cosim::observe::Series;
use cosim::sweep::engine::{self, Fnv1a};
use cosim::system::{Overrides, ParamValue, System, SystemFile};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// One swept quantity: the same value is written into every target (`<instance>.<variable>`);
/// `values` or `range` give its values in the targets' units, `scale` converts the value shown
/// in tables and plots (e.g. 3.6 for m/s → km/h).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Axis {
    /// Name in tables and plots.
    pub label: String,
    /// Parameters set to the value, `<instance>.<variable>`.
    pub targets: Vec<String>,
    /// Explicit values.
    #[serde(default)]
    pub values: Option<Vec<f64>>,
    /// `[from, to, count]`, evenly spaced, both ends included.
    #[serde(default)]
    pub range: Option<(f64, f64, usize)>,
    /// Display factor (value × scale is shown), default 1.
    #[serde(default)]
    pub scale: Option<f64>,
    /// Display unit.
    #[serde(default)]
    pub unit: Option<String>,
}

impl Axis {
    /// The axis values, in the targets' units.
    pub fn points(&self) -> Result<Vec<f64>> {
        match (&self.values, self.range) {
            (Some(v), None) if !v.is_empty() => Ok(v.clone()),
            (None, Some((a, b, n))) if n >= 2 => Ok((0..n)
                .map(|i| a + (b - a) * i as f64 / (n - 1) as f64)
                .collect()),
            (None, Some((a, _, 1))) => Ok(vec![a]),
            _ => bail!(
                "axis {}: give either `values` (non-empty) or `range` [from, to, count]",
                self.label
            ),
        }
    }
    fn shown(&self, v: f64) -> f64 {
        v * self.scale.unwrap_or(1.0)
    }
}

/// The critical-speed search: for each point of the grid's other axes, bisect this axis
/// between `lo` (safe) and `hi` until the bracket is narrower than `tolerance`.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CriticalSpec {
    /// The bisected quantity (its `values`/`range` are ignored).
    pub axis: Axis,
    /// Lower end of the search, assumed safe (targets' units).
    pub lo: f64,
    /// Upper end of the search (targets' units).
    pub hi: f64,
    /// Width of the final bracket (targets' units).
    pub tolerance: f64,
    /// Indices searched, each on its own (the paper's critical speeds are per index); empty: the
    /// first index of any kind to exceed its limit.
    #[serde(default)]
    pub indices: Vec<String>,
}

/// Which instances carry the vehicle and bridge ports, and the conditioning options.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AnalysisSpec {
    /// Instance with the vehicle's ports.
    #[serde(default = "default_vehicle")]
    pub vehicle: String,
    /// Instance with the bridge's ports.
    #[serde(default = "default_bridge")]
    pub bridge: String,
    /// Conditioning options (default: docs/safety.md).
    #[serde(default)]
    pub options: Option<Options>,
    /// Limits (default: the paper's Table 2).
    #[serde(default)]
    pub limits: Option<Limits>,
}

fn default_vehicle() -> String {
    "vehicle".into()
}
fn default_bridge() -> String {
    "bridge".into()
}

impl Default for AnalysisSpec {
    fn default() -> Self {
        AnalysisSpec {
            vehicle: default_vehicle(),
            bridge: default_bridge(),
            options: None,
            limits: None,
        }
    }
}

/// A sweep specification file.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepSpec {
    /// Base system description, relative to the sweep file.
    pub system: String,
    /// Output folder, relative to the sweep file.
    pub output: String,
    /// Axes of the grid (Cartesian product).
    #[serde(default)]
    pub grid: Vec<Axis>,
    /// Optional critical-speed search.
    #[serde(default)]
    pub critical: Option<CriticalSpec>,
    /// Which instances the indices read, and how.
    #[serde(default)]
    pub analysis: AnalysisSpec,
    /// Override of the base system's stop time, s.
    #[serde(default)]
    pub stop: Option<f64>,
    /// Override of the base system's macro step, s.
    #[serde(default)]
    pub step: Option<f64>,
    /// Parallel cases (default: the number of cores).
    #[serde(default)]
    pub jobs: Option<usize>,
    /// How much of a stopped run's history before its first non-converged step is dropped as
    /// the run-up to the stop, s (default [`DEFAULT_STOP_MARGIN`]).
    #[serde(default)]
    pub stop_margin: Option<f64>,
    /// Run each case until the car body reaches this x (m, track axes): stop = (until_x − x0) /
    /// speed with the vehicle's `x0` and `speed` of the case (swept or from the base system), so
    /// that every train speed crosses the same stretch and none runs off the modelled track.
    /// Replaces `stop`.
    #[serde(default)]
    pub until_x: Option<f64>,
    /// Monte-Carlo samples: every grid case and every critical-speed search runs once per
    /// sample, each seed target set to its own seed drawn for that sample ([`SeedSpec`]).
    /// `"seeds": N` is the short form with the default targets.
    #[serde(default)]
    pub seeds: Option<Seeds>,
    /// Published values drawn on the safety zone as markers, in the axes' display units
    /// (x: the first grid axis other than the critical one; y: the critical axis).
    #[serde(default)]
    pub reference: Vec<ReferencePoints>,
}

/// What a sweep's grid is, from its specification alone: the cases, samples and display values
/// the report of a finished sweep folder needs without loading the base system or its FMUs.
impl SweepSpec {
    /// Every case of the grid.
    pub fn grid_cases(&self) -> Result<Vec<Case>> {
        let mut cases = vec![Case::new()];
        for axis in &self.grid {
            let pts = axis.points()?;
            cases = cases
                .into_iter()
                .flat_map(|c| {
                    pts.iter().map(move |v| {
                        let mut c = c.clone();
                        for t in &axis.targets {
                            c.insert(t.clone(), *v);
                        }
                        c
                    })
                })
                .collect();
        }
        Ok(cases)
    }

    /// The Monte-Carlo samples (None: one run per case with the base system's seeds).
    pub fn seed_spec(&self) -> Option<SeedSpec> {
        self.seeds.as_ref().map(Seeds::spec)
    }

    /// The cases of one point: the point itself, or one case per sample with that sample's
    /// seeds. Returns (sample number, case).
    pub fn samples_of(&self, point: &Case) -> Vec<(Option<u64>, Case)> {
        match self.seed_spec() {
            None => vec![(None, point.clone())],
            Some(spec) => spec
                .samples()
                .into_iter()
                .map(|(k, seeds)| {
                    let mut c = point.clone();
                    for (t, v) in seeds {
                        c.insert(t, f64::from(v));
                    }
                    (Some(k), c)
                })
                .collect(),
        }
    }

    /// A case without its seed parameters: the grid point it samples.
    pub fn point_of(&self, case: &Case) -> Case {
        let mut p = case.clone();
        if let Some(spec) = self.seed_spec() {
            for t in spec.targets() {
                p.remove(&t);
            }
        }
        p
    }

    /// Display value of a case's parameter on an axis.
    pub fn shown(&self, axis: &Axis, case: &Case) -> Option<f64> {
        axis.targets
            .first()
            .and_then(|t| case.get(t))
            .map(|v| axis.shown(*v))
    }
}

/// A named set of reference points (e.g. the paper's Fig. 18 boundary).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReferencePoints {
    /// Legend entry, with its source.
    pub label: String,
    /// Points (x, y) in display units.
    pub points: Vec<(f64, f64)>,
}

/// The `seeds` field: a count, or the full form.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Seeds {
    /// `"seeds": N`: N samples over [`DEFAULT_SEED_TARGETS`].
    Count(usize),
    /// `"seeds": {"count": N, "targets": [...], "stream": S}`.
    Spec(SeedSpec),
}

/// Which seeds a Monte-Carlo sample draws, and how many samples.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SeedSpec {
    /// Number of samples.
    pub count: usize,
    /// Integer parameters given a drawn seed each, `<instance>.<variable>` (default
    /// [`DEFAULT_SEED_TARGETS`]).
    #[serde(default)]
    pub targets: Option<Vec<String>>,
    /// Stream of the draw (default 0): another stream gives other samples.
    #[serde(default)]
    pub stream: u64,
}

/// Seed targets of `"seeds": N`: the wind field's and the track irregularity's seeds, drawn
/// independently of each other.
pub const DEFAULT_SEED_TARGETS: [&str; 2] = ["wind.seed", "track.seed"];

impl Seeds {
    /// The full form.
    pub fn spec(&self) -> SeedSpec {
        match self {
            Seeds::Count(n) => SeedSpec {
                count: *n,
                targets: None,
                stream: 0,
            },
            Seeds::Spec(s) => s.clone(),
        }
    }
}

impl SeedSpec {
    /// The seed targets.
    pub fn targets(&self) -> Vec<String> {
        self.targets
            .clone()
            .unwrap_or_else(|| DEFAULT_SEED_TARGETS.iter().map(|s| s.to_string()).collect())
    }

    /// The seed of target `t` in sample `sample` (1-based): a SplitMix64 hash of the stream,
    /// the sample and the target's position, mapped to 1..=2³¹ − 1 so that it fits an FMI
    /// Integer. Sample k's seeds do not depend on the count, so a study grown from 10 to 20
    /// samples reuses its first 10 cases; the targets' seeds are independent draws.
    pub fn seed(&self, sample: u64, target: usize) -> i32 {
        let mut x = splitmix64(self.stream ^ 0x5EED_0000_0000_0000);
        x = splitmix64(x ^ sample);
        x = splitmix64(x ^ (target as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
        1 + (x % (i32::MAX as u64)) as i32
    }

    /// Every sample's seeds: (sample number, [(target, seed)]).
    pub fn samples(&self) -> Vec<(u64, Vec<(String, i32)>)> {
        let targets = self.targets();
        (1..=self.count as u64)
            .map(|k| {
                let seeds = targets
                    .iter()
                    .enumerate()
                    .map(|(i, t)| (t.clone(), self.seed(k, i)))
                    .collect();
                (k, seeds)
            })
            .collect()
    }
}

/// SplitMix64's finaliser (Steele, Lea and Flood 2014): a bijective mix of 64 bits.
fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Default of [`SweepSpec::stop_margin`], s. Measured on the high-pier 80 km/h runs that stop
/// (docs/sweep.md): the leeward wheels' flange loads start to swing by 10–30 % from one
/// millisecond to the next about 10 ms before the first non-converged step (12 m/s); the margin
/// is five times that.
pub const DEFAULT_STOP_MARGIN: f64 = 0.05;

/// A one-line reason from the error text of a stopped run (the sidecar's `error`): its first
/// line ("vehicle: fmi2DoStep returned fmi2Error at t = …") and, when an FMU log follows, the
/// message of its last line with the logger's prefix ("[vehicle] fmi2Error logStatusError:")
/// dropped — the FMU's own account of what happened.
pub fn stop_reason(error: &str) -> String {
    let mut lines = error.lines();
    let first = lines.next().unwrap_or("unknown error").trim().to_string();
    let Some(last) = error
        .lines()
        .skip_while(|l| l.trim() != "FMU log:")
        .skip(1)
        .filter(|l| !l.trim().is_empty())
        .last()
    else {
        return first;
    };
    let last = last.trim();
    // "[instance] status category: message"
    let msg = last
        .strip_prefix('[')
        .and_then(|r| r.split_once("] "))
        .and_then(|(_, r)| r.split_once(": "))
        .map_or(last, |(_, m)| m);
    format!("{first}: {msg}")
}

/// Where a case's run stopped before its stop time and which part of it was evaluated.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Stopped {
    /// Time of the last row the run wrote, s.
    pub at: f64,
    /// The indices are of the history up to this time, s: the first non-converged step of the
    /// trailing run of them (or `at`) less the stop margin.
    pub evaluated_until: f64,
    /// The error that stopped the run: its first line and, when the FMU logged why, the last
    /// message of its log (see [`stop_reason`]).
    pub error: String,
}

/// One case's parameters: target → value.
pub type Case = BTreeMap<String, f64>;

/// A finished case, as written to `<output>/cases/<id>.json`.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct CaseResult {
    /// File name stem of the case ([`case_id`]).
    pub id: String,
    /// The parameters set in the base system.
    pub parameters: Case,
    /// The indices of the run.
    pub evaluation: Evaluation,
    /// The case's results CSV.
    pub csv: String,
    /// Wall time of the run, s.
    pub seconds: f64,
    /// Set when the run stopped early: its indices are then those of the reliable part of its
    /// history, lower bounds of the full run's.
    #[serde(default)]
    pub stopped: Option<Stopped>,
    /// [`Sweep::fingerprint`] of the sweep that computed it.
    #[serde(default)]
    pub fingerprint: String,
}

impl CaseResult {
    /// Why this case counts as beyond `key`'s limit (None: within it). An index over its limit
    /// in the evaluated part counts whether or not the run went on; a run that stopped before
    /// the index exceeded counts too (conservative), with the stop as the reason. `key` None:
    /// the first index of any kind.
    pub fn beyond(&self, key: Option<&str>) -> Option<String> {
        let over = match key {
            Some(k) => self
                .evaluation
                .get(k)
                .and_then(|i| i.utilisation().filter(|u| *u > 1.0).map(|_| k.to_string())),
            None => self.evaluation.exceeded().first().map(|i| i.key.clone()),
        };
        over.or_else(|| {
            self.stopped
                .as_ref()
                .map(|s| format!("run stopped at t = {:.4} s: {}", s.at, s.error))
        })
    }
}

/// Key under which a search for the first index of any kind to exceed is reported.
pub const FIRST_INDEX: &str = "first index to exceed";

/// One critical-speed search: at a grid point, for an index, and (with seeds) for one sample.
#[derive(Clone, Debug)]
pub struct CriticalResult {
    /// The grid point (without the critical axis and without seeds).
    pub point: Case,
    /// The index searched, or [`FIRST_INDEX`].
    pub key: String,
    /// The Monte-Carlo sample (None without seeds).
    pub sample: Option<u64>,
    /// The sample's seeds (target, seed).
    pub seeds: Vec<(String, i32)>,
    /// The search's outcome.
    pub critical: crate::critical::Critical,
}

/// A loaded sweep.
pub struct Sweep {
    /// The sweep file.
    pub file: PathBuf,
    /// Its content.
    pub spec: SweepSpec,
    /// The base system description file.
    pub base_file: PathBuf,
    /// The base system as parsed.
    pub base: SystemFile,
    /// The output folder.
    pub out: PathBuf,
    /// What a finished case must have been computed with to be reused ([`fingerprint`]).
    pub fingerprint: String,
}

/// FNV-1a (64 bit) of the base system as parsed, the sweep's run and analysis settings, the
/// bytes of every FMU the base system loads and those of the running program (the master and
/// the analysis are compiled into it): a finished case is reused only if all of them are
/// unchanged, so rebuilding an FMU or the program (or editing the base system) reruns the cases
/// instead of mixing results of two builds.
fn fingerprint(base_file: &Path, base: &SystemFile, spec: &SweepSpec) -> Result<String> {
    let mut fnv = Fnv1a::new();
    let mut eat = |bytes: &[u8]| fnv.eat(bytes);
    eat(serde_json::to_string(base)?.as_bytes());
    eat(serde_json::to_string(&(
        &spec.stop,
        &spec.step,
        &spec.analysis,
        &spec.stop_margin,
        &spec.until_x,
    ))?
    .as_bytes());
    if let Ok(exe) = std::env::current_exe()
        && let Ok(bytes) = std::fs::read(exe)
    {
        eat(&bytes);
    }
    let dir = base_file.parent().unwrap_or(Path::new("."));
    for (name, f) in &base.fmus {
        let path = dir.join(&f.path);
        let bytes = std::fs::read(&path)
            .with_context(|| format!("instance {name}: reading {}", path.display()))?;
        eat(&bytes);
    }
    Ok(fnv.hex())
}

/// A stable file name for a case: its targets and values, readable while short. File systems
/// refuse names past 255 bytes (ext4, XFS, APFS), which eight pier heights and two seeds already
/// pass; a longer name keeps its first part and ends in a hash of the whole.
pub fn case_id(case: &Case) -> String {
    const MAX: usize = 160;
    let s = case_label_full(case);
    if s.len() <= MAX {
        return s;
    }
    let mut h = Fnv1a::new();
    h.eat(s.as_bytes());
    let h = h.value();
    let mut cut = MAX - 17;
    while !s.is_char_boundary(cut) {
        cut -= 1;
    }
    format!("{}~{h:016x}", &s[..cut])
}

fn case_label_full(case: &Case) -> String {
    let mut s = String::new();
    for (k, v) in case {
        if !s.is_empty() {
            s.push('_');
        }
        let key: String = k
            .chars()
            .map(|c| if c.is_ascii_alphanumeric() { c } else { '-' })
            .collect();
        s.push_str(&format!("{key}={v:.6}"));
    }
    if s.is_empty() { "base".into() } else { s }
}

impl Sweep {
    /// Reads and checks a sweep file and its base system.
    pub fn load(file: &Path) -> Result<Sweep> {
        let text = std::fs::read_to_string(file)
            .with_context(|| format!("cannot read {}", file.display()))?;
        let de = &mut serde_json::Deserializer::from_str(&text);
        let spec: SweepSpec = serde_path_to_error::deserialize(de)
            .map_err(|e| anyhow!("{}: {}: {}", file.display(), e.path(), e.inner()))?;
        let dir = file.parent().unwrap_or(Path::new("."));
        let base_file = dir.join(&spec.system);
        let base_text = std::fs::read_to_string(&base_file).with_context(|| {
            format!(
                "{}: system: cannot read {}",
                file.display(),
                base_file.display()
            )
        })?;
        let base = cosim::system::parse(&base_file, &base_text)?;
        for axis in spec
            .grid
            .iter()
            .chain(spec.critical.as_ref().map(|c| &c.axis))
        {
            for t in &axis.targets {
                let (inst, _) = cosim::system::split_name(t).ok_or_else(|| {
                    anyhow!(
                        "{}: axis {}: target `{t}` is not <instance>.<variable>",
                        file.display(),
                        axis.label
                    )
                })?;
                if !base.fmus.contains_key(inst) {
                    bail!(
                        "{}: axis {}: no instance `{inst}` in {}",
                        file.display(),
                        axis.label,
                        base_file.display()
                    );
                }
            }
        }
        for a in &spec.grid {
            a.points().with_context(|| file.display().to_string())?;
        }
        if let Some(seeds) = &spec.seeds {
            let seeds = seeds.spec();
            if seeds.count == 0 {
                bail!("{}: seeds: the count must be at least 1", file.display());
            }
            let swept: Vec<&String> = spec
                .grid
                .iter()
                .chain(spec.critical.as_ref().map(|c| &c.axis))
                .flat_map(|a| &a.targets)
                .collect();
            for t in seeds.targets() {
                let (inst, _) = cosim::system::split_name(&t).ok_or_else(|| {
                    anyhow!(
                        "{}: seeds: target `{t}` is not <instance>.<variable>",
                        file.display()
                    )
                })?;
                if !base.fmus.contains_key(inst) {
                    bail!(
                        "{}: seeds: no instance `{inst}` in {}",
                        file.display(),
                        base_file.display()
                    );
                }
                if swept.contains(&&t) {
                    bail!(
                        "{}: seeds: `{t}` is also an axis target; a seed is drawn per sample, not swept",
                        file.display()
                    );
                }
            }
        }
        let out = dir.join(&spec.output);
        let fingerprint = fingerprint(&base_file, &base, &spec)?;
        Ok(Sweep {
            file: file.to_path_buf(),
            spec,
            base_file,
            base,
            out,
            fingerprint,
        })
    }

    /// Every case of the grid ([`SweepSpec::grid_cases`]).
    pub fn grid_cases(&self) -> Result<Vec<Case>> {
        self.spec.grid_cases()
    }

    /// The Monte-Carlo samples ([`SweepSpec::seed_spec`]).
    pub fn seed_spec(&self) -> Option<SeedSpec> {
        self.spec.seed_spec()
    }

    /// The cases of one point ([`SweepSpec::samples_of`]).
    pub fn samples_of(&self, point: &Case) -> Vec<(Option<u64>, Case)> {
        self.spec.samples_of(point)
    }

    /// The grid point a case samples ([`SweepSpec::point_of`]).
    pub fn point_of(&self, case: &Case) -> Case {
        self.spec.point_of(case)
    }

    fn case_dir(&self) -> PathBuf {
        self.out.join("cases")
    }

    /// The result of `case` if a sweep with this fingerprint finished it.
    pub fn cached(&self, case: &Case) -> Option<CaseResult> {
        let json = self.case_dir().join(format!("{}.json", case_id(case)));
        let r: CaseResult = serde_json::from_str(&std::fs::read_to_string(json).ok()?).ok()?;
        (&r.parameters == case && r.fingerprint == self.fingerprint).then_some(r)
    }

    /// Every finished grid case (all samples), without running any.
    pub fn finished_grid(&self) -> Result<Vec<CaseResult>> {
        Ok(self
            .grid_cases()?
            .iter()
            .flat_map(|p| self.samples_of(p))
            .filter_map(|(_, c)| self.cached(&c))
            .collect())
    }

    /// Runs one case, or reads it back if a previous sweep finished it. After SIGINT or
    /// SIGTERM (once [`cosim::signals::install`] is called) it starts no run, and a run under
    /// way stops at its next step boundary: both return [`cosim::signals::Interrupted`], which
    /// leaves no record, so that the case runs again when the sweep is resumed.
    pub fn run_case(&self, case: &Case) -> Result<CaseResult> {
        if let Some(r) = self.cached(case) {
            return Ok(r);
        }
        if let Some(signal) = cosim::signals::pending() {
            return Err(cosim::signals::Interrupted { signal, time: 0.0 }.into());
        }
        let id = case_id(case);
        let dir = self.case_dir();
        let json = dir.join(format!("{id}.json"));
        std::fs::create_dir_all(&dir)?;
        let mut spec = self.base.clone();
        for (target, v) in case {
            let (inst, var) = cosim::system::split_name(target).expect("checked at load");
            spec.fmus
                .get_mut(inst)
                .expect("checked at load")
                .parameters
                .insert(var.to_string(), ParamValue::Number(*v));
        }
        let csv = dir.join(format!("{id}.csv"));
        let stop = match self.spec.until_x {
            Some(x_end) => Some(self.stop_for(case, x_end)?),
            None => self.spec.stop,
        };
        let overrides = Overrides {
            stop,
            step: self.spec.step,
            output: Some(csv.clone()),
            preload: vec![],
            // A case that ends with the car overturning is an expected end, reported as one
            // readable line (report::readable_stop) and kept in full in the case's sidecar;
            // the FMU's raw error line on stderr would only repeat it.
            quiet_fmu_log: true,
        };
        let started = std::time::Instant::now();
        let system = System::from_spec(&self.base_file, spec, &overrides)?;
        // The case's CSV and sidecar are written as `cosim run` writes them, and the indices are
        // computed from the same rows kept in memory (not read back from the file).
        // Two searches of this sweep (threads here, or array tasks elsewhere) may need the same
        // case at once, e.g. the first midpoint of every index's bisection: the later one waits
        // for the earlier's result instead of failing on its output lock.
        let mut file = loop {
            match cosim::output::CsvFile::new(&system) {
                Ok(f) => break f,
                Err(e) if e.downcast_ref::<cosim::output::OutputBusy>().is_some() => {
                    std::thread::sleep(std::time::Duration::from_millis(100));
                    if let Some(r) = self.cached(case) {
                        return Ok(r);
                    }
                }
                Err(e) => return Err(e),
            }
        };
        let mut series = Series::new();
        let run = cosim::run::run_observed(&system, false, &mut [&mut file, &mut series]);
        drop(file);
        let mut table = Table::from_series(&series);
        let stopped = match run {
            Ok(_) => None,
            Err(e) if interrupted(&e) => return Err(e),
            Err(e) => {
                let why = format!("case {id}: {}", first_line(&e));
                let stopped = self.stopped_run(&table, &series).context(why)?;
                table.truncate_after(stopped.evaluated_until);
                Some(stopped)
            }
        };
        let evaluation = self.evaluate_table(&table)?;
        let r = CaseResult {
            id: id.clone(),
            parameters: case.clone(),
            evaluation,
            csv: csv.display().to_string(),
            seconds: started.elapsed().as_secs_f64(),
            stopped,
            fingerprint: self.fingerprint.clone(),
        };
        // Written atomically so that an interrupted write is never taken for a finished case,
        // through a temporary file of its own: two searches may finish the same case at once.
        engine::write_atomic(&json, serde_json::to_string_pretty(&r)?.as_bytes())?;
        Ok(r)
    }

    /// The stop time (s) at which the car body of `case` reaches `x_end` (m).
    pub fn stop_for(&self, case: &Case, x_end: f64) -> Result<f64> {
        let veh = &self.spec.analysis.vehicle;
        let param = |name: &str| -> Result<f64> {
            let key = format!("{veh}.{name}");
            if let Some(v) = case.get(&key) {
                return Ok(*v);
            }
            match self.base.fmus.get(veh).and_then(|f| f.parameters.get(name)) {
                Some(ParamValue::Number(v)) => Ok(*v),
                _ => {
                    bail!("until_x needs {key}: sweep it or set it in the base system's parameters")
                }
            }
        };
        let (x0, v) = (param("x0")?, param("speed")?);
        if v.is_nan() || x_end.is_nan() || v <= 0.0 || x_end <= x0 {
            bail!("until_x = {x_end} m cannot be reached from x0 = {x0} m at {v} m/s");
        }
        Ok((x_end - x0) / v)
    }

    /// What a run that stopped early left: the time of its last row and the start of its
    /// trailing non-converged steps (as its sidecar has them); fails when too little of it is
    /// reliable.
    fn stopped_run(&self, table: &Table, series: &Series) -> Result<Stopped> {
        let at = *table
            .time
            .last()
            .ok_or_else(|| anyhow!("the run stopped before its first row"))?;
        let since = series
            .statistics
            .as_ref()
            .and_then(|s| s.unconverged_since)
            .unwrap_or(at);
        let error = stop_reason(series.error.as_deref().unwrap_or("unknown error"));
        let margin = self.spec.stop_margin.unwrap_or(DEFAULT_STOP_MARGIN);
        let evaluated_until = since.min(at) - margin;
        if table.time.iter().filter(|&&t| t <= evaluated_until).count() < 2 {
            bail!("stopped at t = {at} s, too early for any index ({error})");
        }
        Ok(Stopped {
            at,
            evaluated_until,
            error,
        })
    }

    /// The indices of a results table with this sweep's analysis settings.
    pub fn evaluate_table(&self, table: &Table) -> Result<Evaluation> {
        let a = &self.spec.analysis;
        let signals = table
            .signals(&a.vehicle, &a.bridge)
            .map_err(|e| anyhow!(e))?;
        Ok(evaluate(
            &signals,
            &a.limits.clone().unwrap_or_default(),
            &a.options.clone().unwrap_or_default(),
        ))
    }

    /// Parallel cases: the spec's `jobs`, else the number of cores.
    pub fn jobs(&self) -> usize {
        self.spec.jobs.unwrap_or_else(engine::default_jobs).max(1)
    }

    /// Runs every grid case in parallel with a progress bar; failed cases are reported, not
    /// fatal to the others.
    pub fn run_grid(&self, progress: bool) -> Result<Vec<Result<CaseResult, String>>> {
        let cases: Vec<Case> = self
            .grid_cases()?
            .iter()
            .flat_map(|p| self.samples_of(p).into_iter().map(|(_, c)| c))
            .collect();
        let bar = engine::progress_bar(cases.len() as u64, progress, "grid cases");
        let out = engine::run_parallel(self.jobs(), &cases, &bar, |c| {
            self.run_case(c)
                .map_err(|e| format!("{}: {e:#}", case_id(c)))
        })?;
        bar.finish_and_clear();
        Ok(out)
    }

    /// For each point of the grid (the critical axis's targets excluded), the critical value of
    /// the critical axis per index, by bisection; with seeds, one bisection per sample, each
    /// with that sample's seeds throughout. These are the plan's chain tasks
    /// ([`Sweep::tasks`]), run here in parallel (a chain finished before is reused).
    pub fn run_critical(&self, progress: bool) -> Result<Vec<CriticalResult>> {
        let chains: Vec<_> = self
            .tasks()?
            .into_iter()
            .filter(|t| t.kind == crate::tasks::Kind::Chain)
            .collect();
        self.run_tasks(&chains, progress, "critical searches")?;
        Ok(self.collect(&chains).critical)
    }

    /// One bisection chain: the critical value of the critical axis for the case `base`
    /// (every parameter but the bisected one) and index `key` (None: the first of any kind),
    /// its runs made in sequence. A run that fails ends the search as `Failed`.
    pub fn run_chain(&self, base: &Case, key: Option<&str>) -> Result<crate::critical::Critical> {
        let crit = self
            .spec
            .critical
            .as_ref()
            .ok_or_else(|| anyhow!("{}: no `critical` search", self.file.display()))?;
        // An interrupted run is no verdict either, but not a failure of the search: the chain
        // ends without a result, so that it runs again when the sweep is resumed.
        let stop = std::cell::RefCell::new(None);
        let r = crate::critical::bisect(
            |u| {
                let mut case = base.clone();
                for t in &crit.axis.targets {
                    case.insert(t.clone(), u);
                }
                // A run that stops counts as beyond the limit (CaseResult::beyond);
                // the reason goes to critical.csv.
                // A run that fails without a usable history is no verdict on the
                // index: the search at this point ends as Failed.
                match self.run_case(&case) {
                    Ok(r) => Ok(r.beyond(key)),
                    Err(e) if interrupted(&e) => {
                        let why = first_line(&e);
                        *stop.borrow_mut() = Some(e);
                        Err(why)
                    }
                    Err(e) => Err(format!("run failed at {u}: {}", first_line(&e))),
                }
            },
            crit.lo,
            crit.hi,
            crit.tolerance,
        );
        if let Some(e) = stop.into_inner() {
            return Err(e);
        }
        Ok(r.unwrap_or_else(|e| crate::critical::Critical {
            speed: None,
            index: Some(e),
            bracket: (crit.lo, crit.hi),
            evaluations: 0,
            status: crate::critical::Status::Failed,
        }))
    }

    /// Display value of a case's parameter on an axis ([`SweepSpec::shown`]).
    pub fn shown(&self, axis: &Axis, case: &Case) -> Option<f64> {
        self.spec.shown(axis, case)
    }
}

/// Whether `e` is a run stopped by SIGINT or SIGTERM ([`cosim::signals::Interrupted`]).
pub fn interrupted(e: &anyhow::Error) -> bool {
    e.downcast_ref::<cosim::signals::Interrupted>().is_some()
}

/// The first line of an error chain, without the case prefix, for tables.
fn first_line(e: &anyhow::Error) -> String {
    let text = format!("{e:#}");
    let line = text.lines().next().unwrap_or("").to_string();
    line.rsplit(": ")
        .take(2)
        .collect::<Vec<_>>()
        .into_iter()
        .rev()
        .collect::<Vec<_>>()
        .join(": ")
        .replace(',', ";")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::indices::IndexValue;

    #[test]
    fn case_ids_stay_file_names_and_distinct() {
        let short: Case = [("wind.U_ref".to_string(), 8.0)].into();
        assert_eq!(case_id(&short), "wind-U-ref=8.000000");
        let long = |seed: f64| -> Case {
            let mut c: Case = (1..=4)
                .flat_map(|p| {
                    [
                        (format!("bridge.pier[{p}].height"), 50.0),
                        (format!("wind.pier[{p}].height"), 50.0),
                    ]
                })
                .collect();
            c.insert("wind.seed".into(), seed);
            c.insert("track.seed".into(), 84272831.0);
            c
        };
        let (a, b) = (case_id(&long(1759025271.0)), case_id(&long(1759025272.0)));
        assert!(a.len() <= 160 && b.len() <= 160, "{a}");
        assert!(a.starts_with("bridge-pier-1--height=50.000000_"));
        assert_ne!(a, b);
        assert_eq!(a, case_id(&long(1759025271.0)));
    }

    fn case(values: &[(&str, f64, f64)], stopped: Option<Stopped>) -> CaseResult {
        CaseResult {
            id: "c".into(),
            parameters: Case::new(),
            evaluation: Evaluation {
                indices: values
                    .iter()
                    .map(|(k, v, l)| IndexValue {
                        key: k.to_string(),
                        name: k.to_string(),
                        value: *v,
                        limit: Some(*l),
                        unit: "1".into(),
                    })
                    .collect(),
            },
            csv: String::new(),
            seconds: 0.0,
            stopped,
            fingerprint: String::new(),
        }
    }

    #[test]
    fn the_stop_reason_carries_the_fmus_own_message() {
        let e = "vehicle: fmi2DoStep returned fmi2Error at t = 0.9695 s\n  FMU log:\n    \
                 [vehicle] fmi2Warning logStatusWarning: wheelset 3 lost contact\n    \
                 [vehicle] fmi2Error logStatusError: fmi2DoStep: at t = 0.9695: wheelset 3 \
                 displaced by x 0.001 m";
        assert_eq!(
            stop_reason(e),
            "vehicle: fmi2DoStep returned fmi2Error at t = 0.9695 s: fmi2DoStep: at t = 0.9695: \
             wheelset 3 displaced by x 0.001 m"
        );
        assert_eq!(
            stop_reason("track: state diverged"),
            "track: state diverged"
        );
    }

    #[test]
    fn a_stopped_run_is_beyond_unless_an_index_exceeded_first() {
        let stop = Stopped {
            at: 1.48,
            evaluated_until: 1.43,
            error: "vehicle: state diverged".into(),
        };
        // Complete run: only a real exceedance counts.
        let done = case(&[("unload", 0.5, 0.6), ("overturn", 0.9, 0.8)], None);
        assert_eq!(done.beyond(Some("unload")), None);
        assert_eq!(done.beyond(Some("overturn")).as_deref(), Some("overturn"));
        assert_eq!(done.beyond(None).as_deref(), Some("overturn"));
        // Stopped run: an index over its limit before the stop names itself; one within it
        // counts as beyond, with the stop as the reason.
        let cut = case(&[("unload", 0.5, 0.6), ("overturn", 0.9, 0.8)], Some(stop));
        assert_eq!(cut.beyond(Some("overturn")).as_deref(), Some("overturn"));
        let why = cut.beyond(Some("unload")).unwrap();
        assert!(why.starts_with("run stopped at t = 1.4800 s"), "{why}");
        assert_eq!(cut.beyond(None).as_deref(), Some("overturn"));
    }

    #[test]
    fn truncating_a_table_keeps_rows_up_to_the_time() {
        let mut t = Table {
            time: vec![0.0, 0.5, 1.0, 1.5],
            columns: [("a".to_string(), vec![1.0, 2.0, 3.0, 4.0])].into(),
        };
        t.truncate_after(1.0);
        assert_eq!(t.time, vec![0.0, 0.5, 1.0]);
        assert_eq!(t.col("a").unwrap(), &vec![1.0, 2.0, 3.0]);
    }
}
