//! The measurements of `cargo xtask bench` (issue 16, docs/performance.md). Needs the FMUs
//! packaged (`cargo xtask package`; the scaling variants are packaged by `cargo xtask bench`).
//!
//! ```text
//! bench passage [--stop S] [--step H] [--mode fmi|inprocess|both] [--json FILE] [SYSTEM.json]
//! bench overhead [--steps N]                      master cost per FMU per step, oscillator FMU
//! bench track [--layout FILE] [--modes K] [--step H]   one track step in isolation, cost model
//! bench bridge [--layout FILE] [--step H]             one bridge step in isolation, cost model
//! bench coupled --fmus DIR [--step H] [--stop S]      the coupled example on those FMUs, per step
//! bench all --variants DIR --json FILE --doc FILE     everything above; bench.json and the tables
//! ```
//!
//! Every run is on one thread (`master.threads = 1`) and keeps its rows in memory (no CSV).
//! Times are wall times on a shared machine; the CPU time of the measuring thread is reported
//! next to each passage.

use anyhow::{Context, Result, bail};
use cosim::fmu::Fmu;
use cosim::inprocess::InProcess;
use cosim::master::{Slave, Statistics};
use cosim::system::{Overrides, ParamValue, ParameterSetting, System, SystemFile, parse};
use serde::Serialize;
use serde_json::{Value, json};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_path_buf()
}

/// CPU time this thread has run, s (Linux schedstat: nanoseconds on a CPU), or None.
fn thread_cpu() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    let ns: f64 = s.split_whitespace().next()?.parse().ok()?;
    Some(ns * 1e-9)
}

#[derive(Serialize, Clone)]
struct UnitTime {
    name: String,
    step_s: f64,
}

/// One run of a coupled system.
#[derive(Serialize, Clone)]
struct Passage {
    mode: String,
    /// Instantiation, initialization and all steps, s.
    wall_s: f64,
    /// The same span in CPU time of this thread, s.
    cpu_s: Option<f64>,
    /// Instantiation and initialization, s.
    init_s: f64,
    /// Stepping only, s.
    steps_wall_s: f64,
    steps: u64,
    iterations_total: u64,
    iterations_mean: f64,
    iterations_max: usize,
    not_converged: u64,
    units: Vec<UnitTime>,
    acceleration_s: f64,
    exchange_s: f64,
    /// The part of `exchange_s` inside the units' set/get calls.
    exchange_calls_s: f64,
    state_s: f64,
    /// Steps' wall time minus the units' do_step time: everything outside the FMUs' steps.
    master_s: f64,
    /// `master_s` without the units' set/get and state calls: the master's own code, outside
    /// every FMU call.
    master_own_s: f64,
    #[serde(skip)]
    rows: Vec<f64>,
}

/// Runs `spec` (from `file`) to its stop time; `in_process` replaces our four models by their
/// in-process twins.
fn run_spec(
    file: &Path,
    mut spec: SystemFile,
    ov: &Overrides,
    in_process: bool,
) -> Result<Passage> {
    spec.master.threads = Some(1);
    let system = System::from_spec(file, spec, ov)?;
    let twin = |name: &str, fmu: &Fmu, p: &[ParameterSetting]| -> Result<Option<Box<dyn Slave>>> {
        if !in_process {
            return Ok(None);
        }
        let id = fmu.md.co_simulation.model_identifier.as_str();
        Ok(Some(match id {
            "wind" => Box::new(InProcess::<wind::WindFmu>::for_fmu(name, fmu, p)?),
            "vehicle" => Box::new(InProcess::<vehicle::fmu::Vehicle>::for_fmu(name, fmu, p)?),
            "track" => Box::new(InProcess::<track::TrackFmu>::for_fmu(name, fmu, p)?),
            "bridge" => Box::new(InProcess::<bridge::Bridge>::for_fmu(name, fmu, p)?),
            other => bail!("no in-process twin for model {other}"),
        }))
    };
    let (c0, w0) = (thread_cpu(), Instant::now());
    let mut master = system.instantiate_with(twin)?;
    master.initialize()?;
    let mut rows = master.recorded().to_vec();
    let ws = Instant::now();
    while master.steps_taken() < master.step_total() {
        master
            .step()
            .with_context(|| format!("at t = {} s", master.time()))?;
        rows.extend_from_slice(master.recorded());
    }
    let steps_wall_s = ws.elapsed().as_secs_f64();
    let wall_s = w0.elapsed().as_secs_f64();
    let cpu_s = c0.zip(thread_cpu()).map(|(a, b)| b - a);
    master.terminate()?;
    let s: Statistics = master.statistics();
    let step_total: f64 = s.units.iter().map(|u| u.step_seconds).sum();
    Ok(Passage {
        mode: if in_process { "inprocess" } else { "fmi" }.into(),
        wall_s,
        cpu_s,
        init_s: wall_s - steps_wall_s,
        steps_wall_s,
        steps: s.steps,
        iterations_total: s.iterations_total,
        iterations_mean: s.iterations_mean,
        iterations_max: s.iterations_max,
        not_converged: s.not_converged,
        units: s
            .units
            .iter()
            .map(|u| UnitTime {
                name: u.name.clone(),
                step_s: u.step_seconds,
            })
            .collect(),
        acceleration_s: s.timing.acceleration,
        exchange_s: s.timing.exchange,
        exchange_calls_s: s.timing.exchange_calls,
        state_s: s.timing.state,
        master_s: steps_wall_s - step_total,
        // The state account is its loops over the units' save/restore calls.
        master_own_s: steps_wall_s - step_total - s.timing.exchange_calls - s.timing.state,
        rows,
    })
}

fn describe(p: &Passage) -> String {
    let t = |x: f64| 100.0 * x / p.steps_wall_s;
    format!(
        "{:>9}: wall {:.3} s (cpu {:.3} s, init {:.3} s); {:.2} iterations/step (max {}); outside \
         the steps {:.1} % (acceleration {:.1} %, exchange {:.1} % of which calls {:.1} %, state \
         {:.1} %; the master's own code {:.1} %); {}",
        p.mode,
        p.wall_s,
        p.cpu_s.unwrap_or(f64::NAN),
        p.init_s,
        p.iterations_mean,
        p.iterations_max,
        t(p.master_s),
        t(p.acceleration_s),
        t(p.exchange_s),
        t(p.exchange_calls_s),
        t(p.state_s),
        t(p.master_own_s),
        p.units
            .iter()
            .map(|u| format!("{} {:.1} %", u.name, t(u.step_s)))
            .collect::<Vec<_>>()
            .join(", ")
    )
}

/// The default passage through FMI and in-process, one after the other.
fn passage(file: &Path, stop: Option<f64>, step: Option<f64>, modes: &[bool]) -> Result<Value> {
    let spec = parse(file, &std::fs::read_to_string(file)?)?;
    let ov = Overrides {
        stop,
        step,
        ..Overrides::default()
    };
    let mut runs = Vec::new();
    for &inp in modes {
        let p = run_spec(file, spec.clone(), &ov, inp)?;
        eprintln!("{}", describe(&p));
        runs.push(p);
    }
    let identical = (runs.len() == 2).then(|| {
        runs[0].rows.len() == runs[1].rows.len()
            && runs[0]
                .rows
                .iter()
                .zip(&runs[1].rows)
                .all(|(a, b)| a.to_bits() == b.to_bits())
    });
    if let Some(same) = identical {
        eprintln!("recorded rows FMI vs in-process bit-identical: {same}");
    }
    Ok(json!({
        "system": file.display().to_string(),
        "runs": runs,
        "bit_identical": identical,
    }))
}

/// µs per FMU per macro step of the master on the trivial oscillator FMU.
fn overhead(steps: u64) -> Result<Value> {
    let osc = root().join("target/fmus/oscillator.fmu");
    let mut out = Vec::new();
    for (pair, label) in [(false, "1 FMU"), (true, "2 coupled FMUs")] {
        for alg in ["jacobi", "gauss-seidel"] {
            let s = cosim::testing::master_overhead(&osc, alg, pair, steps)?;
            eprintln!(
                "overhead {label}, {alg}: {:.3} µs per FMU per step",
                s * 1e6
            );
            out.push(json!({"case": format!("{label}, {alg}"), "us_per_fmu_step": s * 1e6}));
        }
    }
    Ok(json!(out))
}

/// Median of `reps` timings of `f`, s.
fn median_time(reps: usize, mut f: impl FnMut()) -> f64 {
    let mut t: Vec<f64> = (0..reps)
        .map(|_| {
            let t0 = Instant::now();
            f();
            t0.elapsed().as_secs_f64()
        })
        .collect();
    t.sort_by(|a, b| a.total_cmp(b));
    t[reps / 2]
}

fn load_layout(path: Option<&Path>) -> Result<layout::Layout> {
    match path {
        Some(p) => layout::Layout::from_file(p).map_err(anyhow::Error::msg),
        None => Ok(layout::Layout::default()),
    }
}

/// One track macro step of `h` (exact propagation, four loaded wheelsets at 22.2 m/s on the
/// first span, a deflected deck moving under them) in isolation, with its cost model:
/// flops and bytes moved per step, and the rates they give at the measured time.
fn track_step(layout: &layout::Layout, modes_factor: usize, h: f64) -> Result<Value> {
    use track::rails::*;
    let cfg0 = TrackConfig::from_layout(layout, 0);
    let cfg = TrackConfig {
        modes: modes_factor * cfg0.n_fasteners(),
        ..cfg0
    };
    let mut t = Track::new(Arc::new(Basis::new(cfg).map_err(anyhow::Error::msg)?));
    let x0 = [8.85, 11.15, 21.45, 23.75];
    let mut loads = Loads {
        deck: DeckMotion::zero(cfg.n_bridge),
        wheels: x0
            .iter()
            .map(|&x| WheelLoad {
                x,
                p: [62e3, 58e3],
                q: [5e3, -3e3],
                e: [0.002, -0.003],
            })
            .collect(),
    };
    for (i, u) in loads.deck.uz.iter_mut().enumerate() {
        *u = -1e-3 * (i as f64 * 0.02).sin();
    }
    t.solve_static(&loads).map_err(anyhow::Error::msg)?;
    let mut deck = DeckForces::default();
    let mut n_int = 0;
    let mut k = 0;
    let mut step = |t: &mut Track, loads: &mut Loads, deck: &mut DeckForces| {
        let t0 = k as f64 * h;
        k += 1;
        let mut at = |tau: f64, l: &mut Loads| {
            for (w, x) in l.wheels.iter_mut().zip(x0) {
                w.x = x + 22.2 * (t0 + tau);
                w.p[0] = 62e3 + 1e6 * tau;
            }
            for (v, u) in l.deck.vz.iter_mut().zip(&l.deck.uz) {
                *v = -0.1 * u + 1e-3 * tau;
            }
        };
        t.advance_exact(h, &mut at, loads, deck).unwrap()
    };
    for _ in 0..20 {
        n_int = step(&mut t, &mut loads, &mut deck);
    }
    let reps = 200;
    let secs = median_time(9, || {
        for _ in 0..reps {
            step(&mut t, &mut loads, &mut deck);
        }
    }) / reps as f64;
    // Cost model per macro step of n intervals (one mode per fastener: 1-DOF vertical and 2-DOF
    // lateral–torsion blocks; with p = N_m/N_f modes per bin the blocks are p and 2p wide).
    let (nf, nm) = (t.basis.n_fasteners() as f64, t.basis.n_modes() as f64);
    let (w, nb) = (loads.wheels.len() as f64, cfg.n_bridge as f64);
    let p = (nm / nf).max(1.0);
    let n = n_int as f64;
    // A paired DST of N points: one complex FFT (≈ 5 N log₂N flops) plus ≈ 20 N of packing.
    let dst = 5.0 * nf * nf.log2() + 20.0 * nf;
    // Forces of deck and wheels at a sample: seat terms, two paired DSTs, the bin map on both
    // rails, and per wheelset the mode values (complex rotation, 6 flops per mode) and six axpys.
    let forcing = 6.0 * nb + 2.0 * dst + 12.0 * nm + w * (6.0 * nm + 12.0 * nm);
    // Propagation per rail and bin: (2p)² + 3·2p·p multiply-adds vertical, (4p)² + 3·4p·2p
    // lateral–torsion, over N_f bins.
    let prop = 2.0 * 2.0 * nf * ((4.0 + 6.0) * p * p + (16.0 + 24.0) * p * p);
    // End of the step: six paired syntheses, fasteners on both rails, rail heads at the wheels
    // (mode values and slopes, 18 sums over the modes).
    let end = 6.0 * dst + 2.0 * 30.0 * nf + w * (12.0 * nm + 36.0 * nm);
    let flops = n * (2.0 * forcing + prop) + end;
    // Bytes: state (q, v) read and written per interval, three forcing vectors, the
    // propagators (10 + 40 numbers per mode and per p²), and the end-of-step syntheses.
    let bytes = 8.0
        * (n * (4.0 * 6.0 * nm + 3.0 * 6.0 * nm + nf * 50.0 * p * p)
            + 12.0 * 2.0 * nf
            + 2.0 * 6.0 * nm);
    Ok(json!({
        "fasteners": nf, "modes": nm, "wheelsets": w, "bridge_fasteners": nb,
        "intervals": n_int, "h": h,
        "seconds_per_step": secs, "flops_per_step": flops, "bytes_per_step": bytes,
        "gflops": flops / secs * 1e-9, "gbytes_per_s": bytes / secs * 1e-9,
    }))
}

/// One bridge macro step in isolation (every input non-zero, with derivatives, as in a coupled
/// step after the first iteration), with its cost model.
fn bridge_step(layout_path: Option<&Path>, h: f64) -> Result<Value> {
    let l = load_layout(layout_path)?;
    let dir = tempfile::tempdir()?;
    std::fs::write(dir.path().join("layout.json"), serde_json::to_string(&l)?)?;
    let mut b = InProcess::<bridge::Bridge>::new("bridge", Some(dir.path()))?;
    b.setup_experiment(0.0, None)?;
    b.enter_initialization_mode()?;
    b.exit_initialization_mode()?;
    let table = b.table();
    let inputs: Vec<u32> = table
        .variables()
        .iter()
        .filter(|v| v.causality == fmi2::Causality::Input)
        .map(|v| v.vr)
        .collect();
    let outputs = table
        .variables()
        .iter()
        .filter(|v| v.causality == fmi2::Causality::Output)
        .count();
    let modes = b.model().modes();
    let vals: Vec<f64> = (0..inputs.len())
        .map(|i| 1e3 * (i as f64 * 0.7).sin())
        .collect();
    let ders: Vec<f64> = (0..inputs.len())
        .map(|i| 1e4 * (i as f64 * 0.3).cos())
        .collect();
    let mut t = 0.0;
    let mut step = |b: &mut InProcess<bridge::Bridge>| {
        b.set_real(&inputs, &vals).unwrap();
        b.set_real_input_derivatives(&inputs, &ders).unwrap();
        b.do_step(t, h).unwrap();
        t += h;
    };
    for _ in 0..20 {
        step(&mut b);
    }
    let reps = 200;
    let secs = median_time(9, || {
        for _ in 0..reps {
            step(&mut b);
        }
    }) / reps as f64;
    let (ni, m, nd) = (
        inputs.len() as f64,
        modes as f64,
        3.0 * l.fasteners() as f64,
    );
    // f₀ once per step and the rates every iteration: two input sums (2 flops per input and
    // mode each, the modal-force rows read once); Newmark ≈ 30 flops per mode and sub-step;
    // deck outputs: displacement and velocity rows (4 flops per row and mode, the transposed
    // rows read once); the monitors are a few rows more.
    let flops = 2.0 * 2.0 * ni * m + 30.0 * m + 4.0 * nd * m;
    let bytes = 8.0 * (ni * m + nd * m + 2.0 * ni + 6.0 * m + 2.0 * nd);
    Ok(json!({
        "inputs": ni, "outputs": outputs, "modes": m, "deck_rows": nd, "h": h,
        "seconds_per_step": secs, "flops_per_step": flops, "bytes_per_step": bytes,
        "gflops": flops / secs * 1e-9, "gbytes_per_s": bytes / secs * 1e-9,
    }))
}

/// The high-pier example on the FMUs in `fmus` (packaged for some layout), the car on span 1
/// (x0 = 10 m), pier heights left at their defaults (50 m), to `stop`: cost per macro step and
/// per iteration, per unit and for the master.
fn coupled(fmus: &Path, h: f64, stop: f64, set: &[(String, f64)]) -> Result<Value> {
    let file = root().join("examples/high_pier_8ms_80kmh.json");
    let mut spec = parse(&file, &std::fs::read_to_string(&file)?)?;
    for (name, f) in spec.fmus.iter_mut() {
        let base = Path::new(&f.path).file_name().unwrap().to_owned();
        f.path = fmus.join(base).display().to_string();
        f.parameters.retain(|k, _| !k.starts_with("pier["));
        if name == "vehicle" {
            f.parameters.insert("x0".into(), ParamValue::Number(10.0));
        }
    }
    for (k, v) in set {
        let (inst, par) = k.split_once('.').context("--set inst.param=value")?;
        spec.fmus
            .get_mut(inst)
            .with_context(|| format!("no instance {inst}"))?
            .parameters
            .insert(par.into(), ParamValue::Number(*v));
    }
    let ov = Overrides {
        stop: Some(stop),
        step: Some(h),
        ..Overrides::default()
    };
    let p = run_spec(&file, spec, &ov, false)?;
    eprintln!("{}", describe(&p));
    let it = p.iterations_total.max(1) as f64;
    let per_it: serde_json::Map<String, Value> = p
        .units
        .iter()
        .map(|u| (u.name.clone(), json!(u.step_s / it * 1e6)))
        .collect();
    Ok(json!({
        "h": h, "stop": stop, "init_s": p.init_s, "steps": p.steps,
        "iterations_mean": p.iterations_mean,
        "us_per_step": p.steps_wall_s / p.steps as f64 * 1e6,
        "us_per_iteration": p.steps_wall_s / it * 1e6,
        "unit_us_per_iteration": per_it,
        "master_us_per_iteration": p.master_s / it * 1e6,
        "acceleration_us_per_iteration": p.acceleration_s / it * 1e6,
    }))
}

fn main() -> Result<()> {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    if args.is_empty() {
        bail!("usage: bench passage|overhead|track|bridge|coupled|all [options] (see the source)");
    }
    let cmd = args.remove(0);
    let mut opt = std::collections::BTreeMap::new();
    let mut sets = Vec::new();
    let mut free = Vec::new();
    let mut it = args.into_iter();
    while let Some(a) = it.next() {
        if let Some(k) = a.strip_prefix("--") {
            let v = it.next().with_context(|| format!("--{k} needs a value"))?;
            if k == "set" {
                let (n, x) = v.split_once('=').context("--set inst.param=value")?;
                sets.push((n.to_string(), x.parse()?));
            } else {
                opt.insert(k.to_string(), v);
            }
        } else {
            free.push(a);
        }
    }
    let num = |k: &str| -> Result<Option<f64>> {
        opt.get(k)
            .map(|v| v.parse::<f64>())
            .transpose()
            .map_err(Into::into)
    };
    let out = match cmd.as_str() {
        "passage" => {
            let file = free
                .first()
                .map(PathBuf::from)
                .unwrap_or_else(|| root().join("examples/high_pier_8ms_80kmh.json"));
            let modes: Vec<bool> = match opt.get("mode").map(String::as_str) {
                Some("fmi") => vec![false],
                Some("inprocess") => vec![true],
                None | Some("both") => vec![false, true],
                Some(m) => bail!("--mode {m}: fmi, inprocess or both"),
            };
            passage(&file, num("stop")?, num("step")?, &modes)?
        }
        "overhead" => overhead(num("steps")?.unwrap_or(2e5) as u64)?,
        "track" => {
            let l = load_layout(opt.get("layout").map(Path::new))?;
            track_step(
                &l,
                num("modes")?.unwrap_or(1.0) as usize,
                num("step")?.unwrap_or(5e-4),
            )?
        }
        "bridge" => bridge_step(
            opt.get("layout").map(Path::new),
            num("step")?.unwrap_or(5e-4),
        )?,
        "coupled" => coupled(
            Path::new(opt.get("fmus").context("--fmus DIR")?),
            num("step")?.unwrap_or(5e-4),
            num("stop")?.unwrap_or(0.1),
            &sets,
        )?,
        "all" => all(
            Path::new(opt.get("variants").context("--variants DIR")?),
            opt.get("doc").map(Path::new),
        )?,
        c => bail!("unknown command {c}"),
    };
    match opt.get("json") {
        Some(p) => std::fs::write(p, serde_json::to_string_pretty(&out)?)?,
        None => println!("{}", serde_json::to_string_pretty(&out)?),
    }
    Ok(())
}

/// A layout variant packaged by `cargo xtask bench`: `DIR/<name>/layout.json` and its FMUs.
struct Variant {
    name: String,
    dir: PathBuf,
    layout: layout::Layout,
}

fn variants(dir: &Path) -> Result<Vec<Variant>> {
    let mut v = Vec::new();
    for e in std::fs::read_dir(dir).with_context(|| dir.display().to_string())? {
        let d = e?.path();
        let lf = d.join("layout.json");
        if lf.is_file() {
            v.push(Variant {
                name: d.file_name().unwrap().to_string_lossy().into_owned(),
                layout: layout::Layout::from_file(&lf).map_err(anyhow::Error::msg)?,
                dir: d,
            });
        }
    }
    v.sort_by(|a, b| a.name.cmp(&b.name));
    Ok(v)
}

/// Least-squares slope of log y against log x.
fn slope(pts: &[(f64, f64)]) -> f64 {
    let n = pts.len() as f64;
    let (lx, ly): (Vec<f64>, Vec<f64>) = pts.iter().map(|(x, y)| (x.ln(), y.ln())).unzip();
    let (mx, my) = (lx.iter().sum::<f64>() / n, ly.iter().sum::<f64>() / n);
    let sxy: f64 = lx.iter().zip(&ly).map(|(x, y)| (x - mx) * (y - my)).sum();
    let sxx: f64 = lx.iter().map(|x| (x - mx).powi(2)).sum();
    sxy / sxx
}

fn machine() -> String {
    std::process::Command::new("lscpu")
        .output()
        .ok()
        .and_then(|o| {
            String::from_utf8_lossy(&o.stdout)
                .lines()
                .find_map(|l| l.strip_prefix("Model name:").map(|s| s.trim().to_string()))
        })
        .unwrap_or_else(|| "unknown".into())
}

fn today() -> String {
    std::process::Command::new("date")
        .args(["-u", "+%Y-%m-%d"])
        .output()
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_default()
}

fn all(variants_dir: &Path, doc: Option<&Path>) -> Result<Value> {
    let vs = variants(variants_dir)?;
    let get = |name: &str| vs.iter().find(|v| v.name == name);
    // 1. The default passage, FMI and in-process.
    let file = root().join("examples/high_pier_8ms_80kmh.json");
    let pass = passage(&file, None, None, &[false, true])?;
    let runs = pass["runs"].as_array().unwrap();
    let (fmi, inp) = (&runs[0], &runs[1]);
    // 2. The master on the trivial FMU.
    let over = overhead(200_000)?;
    // 3. Track and bridge in isolation (paper layout) with their cost models.
    let paper = layout::Layout::default();
    let track = track_step(&paper, 1, 5e-4)?;
    let bridge = bridge_step(None, 5e-4)?;
    // 4. Scaling.
    let mut spans = Vec::new();
    for name in ["spans-03", "spans-10", "spans-30"] {
        let v = get(name).with_context(|| format!("variant {name} not packaged"))?;
        let lp = v.dir.join("layout.json");
        let c = coupled(&v.dir, 5e-4, 0.05, &[])?;
        let t = track_step(&v.layout, 1, 5e-4)?;
        let b = bridge_step(Some(&lp), 5e-4)?;
        spans.push(json!({"spans": v.layout.spans, "coupled": c, "track": t, "bridge": b}));
    }
    let mut modes = Vec::new();
    for f in [1usize, 2, 4] {
        let t = track_step(&paper, f, 5e-4)?;
        let c = coupled(
            &root().join("target/fmus"),
            5e-4,
            0.05,
            &[(
                "track.modes".into(),
                (f * t["fasteners"].as_f64().unwrap() as usize) as f64,
            )],
        )?;
        modes.push(json!({"factor": f, "track": t, "coupled": c}));
    }
    let mut wind = Vec::new();
    for name in ["wind-05", "wind-10", "wind-20"] {
        let v = get(name).with_context(|| format!("variant {name} not packaged"))?;
        let c = coupled(&v.dir, 5e-4, 0.05, &[])?;
        let lp = v.dir.join("layout.json");
        let b = bridge_step(Some(&lp), 5e-4)?;
        let pts = v.layout.girder_points() + v.layout.piers() * v.layout.pier_load_points;
        wind.push(json!({"girder_points_per_span": v.layout.girder_load_points_per_span,
            "pier_points": v.layout.pier_load_points, "load_points": pts, "coupled": c, "bridge": b}));
    }
    let mut step = Vec::new();
    for h in [2.5e-4, 5e-4, 1e-3] {
        let p = passage(&file, None, Some(h), &[false])?;
        let r = &p["runs"][0];
        step.push(
            json!({"h": h, "passage_s": r["wall_s"], "steps_s": r["steps_wall_s"],
            "iterations_mean": r["iterations_mean"], "iterations_total": r["iterations_total"],
            "track": track_step(&paper, 1, h)?, "bridge": bridge_step(None, h)?}),
        );
    }
    let f = |v: &Value| v.as_f64().unwrap_or(f64::NAN);
    let unit_share = |r: &Value, name: &str| {
        r["units"]
            .as_array()
            .unwrap()
            .iter()
            .find(|u| u["name"] == name)
            .map(|u| f(&u["step_s"]) / f(&r["steps_wall_s"]))
            .unwrap_or(f64::NAN)
    };
    let report = json!({
        "machine": machine(),
        "date": today(),
        "passage_fmi_s": fmi["wall_s"],
        "passage_inprocess_s": inp["wall_s"],
        "fmi_over_inprocess": f(&fmi["wall_s"]) / f(&inp["wall_s"]),
        "master_share": f(&fmi["master_s"]) / f(&fmi["steps_wall_s"]),
        "master_own_share": f(&fmi["master_own_s"]) / f(&fmi["steps_wall_s"]),
        "iterations_per_step": fmi["iterations_mean"],
        "shares": {
            "track": unit_share(fmi, "track"), "bridge": unit_share(fmi, "bridge"),
            "vehicle": unit_share(fmi, "vehicle"), "wind": unit_share(fmi, "wind"),
            "acceleration": f(&fmi["acceleration_s"]) / f(&fmi["steps_wall_s"]),
            "exchange": f(&fmi["exchange_s"]) / f(&fmi["steps_wall_s"]),
            "exchange_calls": f(&fmi["exchange_calls_s"]) / f(&fmi["steps_wall_s"]),
            "state": f(&fmi["state_s"]) / f(&fmi["steps_wall_s"]),
        },
        "passage": pass,
        "overhead": over,
        "track": track,
        "bridge": bridge,
        "scaling": {"spans": spans, "modes": modes, "wind_points": wind, "macro_step": step},
    });
    if let Some(doc) = doc {
        write_doc(&report, doc)?;
    }
    Ok(report)
}

/// Replaces the part of `doc` between the bench markers with the tables of `r`, and writes
/// the scaling plots next to it.
fn write_doc(r: &Value, doc: &Path) -> Result<()> {
    use std::fmt::Write;
    let f = |v: &Value| v.as_f64().unwrap_or(f64::NAN);
    let mut s = String::new();
    let fmi = &r["passage"]["runs"][0];
    let inp = &r["passage"]["runs"][1];
    writeln!(
        s,
        "Machine: `lscpu` model name \"{}\", date {} (UTC), one thread, `cargo xtask bench`.",
        r["machine"].as_str().unwrap_or(""),
        r["date"].as_str().unwrap_or("")
    )?;
    writeln!(s)?;
    writeln!(
        s,
        "| passage (examples/high_pier_8ms_80kmh.json, 5.5 s) | through FMI | in process |"
    )?;
    writeln!(s, "|---|---|---|")?;
    writeln!(
        s,
        "| wall time, s | {:.2} | {:.2} |",
        f(&fmi["wall_s"]),
        f(&inp["wall_s"])
    )?;
    writeln!(
        s,
        "| CPU time of the thread, s | {:.2} | {:.2} |",
        f(&fmi["cpu_s"]),
        f(&inp["cpu_s"])
    )?;
    writeln!(
        s,
        "| of which initialization, s | {:.2} | {:.2} |",
        f(&fmi["init_s"]),
        f(&inp["init_s"])
    )?;
    writeln!(
        s,
        "| iterations per step (max) | {:.2} ({}) | {:.2} ({}) |",
        f(&fmi["iterations_mean"]),
        fmi["iterations_max"],
        f(&inp["iterations_mean"]),
        inp["iterations_max"]
    )?;
    let share = |run: &Value, key: &str| 100.0 * f(&run[key]) / f(&run["steps_wall_s"]);
    let ushare = |run: &Value, name: &str| {
        run["units"]
            .as_array()
            .unwrap()
            .iter()
            .find(|u| u["name"] == name)
            .map(|u| 100.0 * f(&u["step_s"]) / f(&run["steps_wall_s"]))
            .unwrap_or(f64::NAN)
    };
    for name in ["track", "bridge", "vehicle", "wind"] {
        writeln!(
            s,
            "| {name} `fmi2DoStep`, % of the steps | {:.1} | {:.1} |",
            ushare(fmi, name),
            ushare(inp, name)
        )?;
    }
    for (label, key) in [
        ("master (everything outside the FMUs' steps)", "master_s"),
        ("&nbsp;&nbsp;acceleration", "acceleration_s"),
        ("&nbsp;&nbsp;exchange (set/get, checks)", "exchange_s"),
        (
            "&nbsp;&nbsp;&nbsp;&nbsp;of which in the FMUs' set/get calls",
            "exchange_calls_s",
        ),
        (
            "&nbsp;&nbsp;state save/restore (the FMUs' calls)",
            "state_s",
        ),
        (
            "the master's own code (outside every FMU call)",
            "master_own_s",
        ),
    ] {
        writeln!(
            s,
            "| {label}, % | {:.1} | {:.1} |",
            share(fmi, key),
            share(inp, key)
        )?;
    }
    writeln!(
        s,
        "| FMI / in process | {:.3} | |",
        f(&r["fmi_over_inprocess"])
    )?;
    writeln!(
        s,
        "| recorded rows bit-identical | {} | |",
        r["passage"]["bit_identical"]
    )?;
    writeln!(s)?;
    writeln!(
        s,
        "Master overhead on the trivial oscillator FMU (µs per FMU per macro step, 2·10⁵ steps):"
    )?;
    writeln!(s)?;
    writeln!(s, "| case | µs |")?;
    writeln!(s, "|---|---|")?;
    for o in r["overhead"].as_array().unwrap() {
        writeln!(
            s,
            "| {} | {:.3} |",
            o["case"].as_str().unwrap(),
            f(&o["us_per_fmu_step"])
        )?;
    }
    writeln!(s)?;
    writeln!(
        s,
        "Track and bridge alone, one macro step of 0.5 ms (cost model of §2):"
    )?;
    writeln!(s)?;
    writeln!(
        s,
        "| FMU | size | µs per step | Mflop per step | kB moved per step | Gflop/s | GB/s |"
    )?;
    writeln!(s, "|---|---|---|---|---|---|---|")?;
    let t = &r["track"];
    writeln!(
        s,
        "| track | N_f = {}, N_m = {}, {} wheelsets, {} interval(s) | {:.1} | {:.3} | {:.0} | {:.2} | {:.2} |",
        t["fasteners"],
        t["modes"],
        t["wheelsets"],
        t["intervals"],
        1e6 * f(&t["seconds_per_step"]),
        1e-6 * f(&t["flops_per_step"]),
        1e-3 * f(&t["bytes_per_step"]),
        f(&t["gflops"]),
        f(&t["gbytes_per_s"])
    )?;
    let b = &r["bridge"];
    writeln!(
        s,
        "| bridge | {} modes, {} inputs, {} deck rows | {:.1} | {:.3} | {:.0} | {:.2} | {:.2} |",
        b["modes"],
        b["inputs"],
        b["deck_rows"],
        1e6 * f(&b["seconds_per_step"]),
        1e-6 * f(&b["flops_per_step"]),
        1e-3 * f(&b["bytes_per_step"]),
        f(&b["gflops"]),
        f(&b["gbytes_per_s"])
    )?;
    writeln!(s)?;
    // Scaling tables.
    let sc = &r["scaling"];
    let coupled_row = |c: &Value| {
        let u = &c["unit_us_per_iteration"];
        format!(
            "{:.0} | {:.0} | {:.0} | {:.0} | {:.0} | {:.0} | {:.2} | {:.1}",
            f(&c["us_per_iteration"]),
            f(&u["track"]),
            f(&u["bridge"]),
            f(&u["vehicle"]),
            f(&u["wind"]),
            f(&c["master_us_per_iteration"]),
            f(&c["iterations_mean"]),
            f(&c["init_s"])
        )
    };
    let head = "iteration µs | track | bridge | vehicle | wind | master | iterations/step | init s";
    writeln!(
        s,
        "Spans (coupled: 0.05 s from the car on span 1; track and bridge alone):"
    )?;
    writeln!(s)?;
    writeln!(
        s,
        "| spans | {head} | track alone µs (N_f) | bridge alone µs (modes) |"
    )?;
    writeln!(s, "|---|---|---|---|---|---|---|---|---|---|---|")?;
    let mut pts_t = Vec::new();
    let mut pts_b = Vec::new();
    let mut pts_c = Vec::new();
    for x in sc["spans"].as_array().unwrap() {
        let n = f(&x["spans"]);
        writeln!(
            s,
            "| {} | {} | {:.1} ({}) | {:.1} ({}) |",
            x["spans"],
            coupled_row(&x["coupled"]),
            1e6 * f(&x["track"]["seconds_per_step"]),
            x["track"]["fasteners"],
            1e6 * f(&x["bridge"]["seconds_per_step"]),
            x["bridge"]["modes"]
        )?;
        pts_t.push((n, 1e6 * f(&x["track"]["seconds_per_step"])));
        pts_b.push((n, 1e6 * f(&x["bridge"]["seconds_per_step"])));
        pts_c.push((n, f(&x["coupled"]["us_per_iteration"])));
    }
    writeln!(s)?;
    writeln!(
        s,
        "Log–log slopes against the number of spans: track {:.2}, bridge {:.2}, coupled iteration {:.2}.",
        slope(&pts_t),
        slope(&pts_b),
        slope(&pts_c)
    )?;
    writeln!(s)?;
    plot(
        doc,
        "spans",
        "spans",
        &[
            ("track alone", &pts_t),
            ("bridge alone", &pts_b),
            ("coupled iteration", &pts_c),
        ],
    )?;
    writeln!(s, "Rail modes (paper layout, N_f = 250):")?;
    writeln!(s)?;
    writeln!(s, "| modes | track alone µs | Mflop | Gflop/s | {head} |")?;
    writeln!(s, "|---|---|---|---|---|---|---|---|---|---|---|---|")?;
    let mut pts_m = Vec::new();
    for x in sc["modes"].as_array().unwrap() {
        let t = &x["track"];
        writeln!(
            s,
            "| {} | {:.1} | {:.3} | {:.2} | {} |",
            t["modes"],
            1e6 * f(&t["seconds_per_step"]),
            1e-6 * f(&t["flops_per_step"]),
            f(&t["gflops"]),
            coupled_row(&x["coupled"])
        )?;
        pts_m.push((f(&t["modes"]), 1e6 * f(&t["seconds_per_step"])));
    }
    writeln!(s)?;
    writeln!(
        s,
        "Log–log slope of the track step against N_m: {:.2}.",
        slope(&pts_m)
    )?;
    writeln!(s)?;
    plot(doc, "modes", "rail modes N_m", &[("track alone", &pts_m)])?;
    writeln!(
        s,
        "Wind load points (girder points per span; pier points 5):"
    )?;
    writeln!(s)?;
    writeln!(
        s,
        "| girder points/span | load points | bridge inputs | bridge alone µs | {head} |"
    )?;
    writeln!(s, "|---|---|---|---|---|---|---|---|---|---|---|---|")?;
    let mut pts_w = Vec::new();
    let mut pts_ww = Vec::new();
    for x in sc["wind_points"].as_array().unwrap() {
        let c = &x["coupled"];
        writeln!(
            s,
            "| {} | {} | {} | {:.1} | {} |",
            x["girder_points_per_span"],
            x["load_points"],
            x["bridge"]["inputs"],
            1e6 * f(&x["bridge"]["seconds_per_step"]),
            coupled_row(c)
        )?;
        pts_w.push((
            f(&x["load_points"]),
            1e6 * f(&x["bridge"]["seconds_per_step"]),
        ));
        pts_ww.push((f(&x["load_points"]), f(&c["unit_us_per_iteration"]["wind"])));
    }
    writeln!(s)?;
    writeln!(
        s,
        "Log–log slopes against the load points: bridge {:.2}, wind {:.2}.",
        slope(&pts_w),
        slope(&pts_ww)
    )?;
    writeln!(s)?;
    plot(
        doc,
        "wind",
        "wind load points",
        &[("bridge alone", &pts_w), ("wind per iteration", &pts_ww)],
    )?;
    writeln!(s, "Macro step (the whole passage through FMI):")?;
    writeln!(s)?;
    writeln!(
        s,
        "| h, s | passage s | steps s | iterations/step | iterations | track alone µs (intervals) | bridge alone µs |"
    )?;
    writeln!(s, "|---|---|---|---|---|---|---|")?;
    let mut pts_h = Vec::new();
    for x in sc["macro_step"].as_array().unwrap() {
        writeln!(
            s,
            "| {} | {:.2} | {:.2} | {:.2} | {} | {:.1} ({}) | {:.1} |",
            x["h"],
            f(&x["passage_s"]),
            f(&x["steps_s"]),
            f(&x["iterations_mean"]),
            x["iterations_total"],
            1e6 * f(&x["track"]["seconds_per_step"]),
            x["track"]["intervals"],
            1e6 * f(&x["bridge"]["seconds_per_step"])
        )?;
        pts_h.push((f(&x["h"]), f(&x["steps_s"])));
    }
    writeln!(s)?;
    writeln!(
        s,
        "Log–log slope of the stepping time against h: {:.2}.",
        slope(&pts_h)
    )?;
    plot(
        doc,
        "step",
        "macro step h, s",
        &[("passage stepping, s", &pts_h)],
    )?;
    let text = std::fs::read_to_string(doc).unwrap_or_default();
    let (a, b) = ("<!-- bench:begin -->", "<!-- bench:end -->");
    let new = match (text.find(a), text.find(b)) {
        (Some(i), Some(j)) if j > i => format!("{}{a}\n{s}{}", &text[..i], &text[j..]),
        _ => format!("{text}\n{a}\n{s}{b}\n"),
    };
    std::fs::write(doc, new)?;
    Ok(())
}

/// docs/performance_<name>.svg: log10 of the cost against log10 of the parameter.
fn plot(doc: &Path, name: &str, x: &str, series: &[(&str, &Vec<(f64, f64)>)]) -> Result<()> {
    let chart = safety::plot::Chart {
        title: format!("cost against {x} (log10–log10)"),
        x_label: format!("log10 {x}"),
        y_label: "log10 µs (s for the passage)".into(),
        series: series
            .iter()
            .map(|(n, p)| safety::plot::Series {
                name: n.to_string(),
                points: p.iter().map(|(a, b)| (a.log10(), b.log10())).collect(),
            })
            .collect(),
        limits: vec![],
        bands: vec![],
        markers: vec![],
        shade_above: None,
    };
    let path = doc.with_file_name(format!("performance_{name}.svg"));
    chart.write_svg(&path).map_err(anyhow::Error::msg)
}
