//! The four FMUs coupled as in `examples/high_pier_nowind_80kmh.json`, on smooth track and in
//! still air, checked against what is known exactly: the static wheel loads at the start sum to
//! the car's weight, they stay static while the car runs on the rigid approach (a consistent
//! initialization and a stable coupling, after a start transient below 1 %), and with the car centred on span 1 the span's
//! mid-span deflection is the static beam deflection under the four axle loads, within the
//! small dynamic amplification of a speed parameter α ≈ 0.1 (Frýba: about 1.1).

use cosim::system::{Overrides, ParamValue, System, parse};
use safety::results::Table;
use std::path::PathBuf;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_path_buf()
}

#[test]
fn coupled_train_on_the_viaduct_matches_statics() {
    let file = root().join("examples/high_pier_nowind_80kmh.json");
    let fmu = root().join("target/fmus/vehicle.fmu");
    assert!(
        fmu.exists(),
        "{} missing: run `cargo xtask package`",
        fmu.display()
    );
    let mut spec = parse(&file, &std::fs::read_to_string(&file).unwrap()).unwrap();
    let track = spec.fmus.get_mut("track").unwrap();
    track
        .parameters
        .insert("irregularity.spectrum".into(), ParamValue::Number(0.0));
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("coupled.csv");
    // Car centre from x0 = −20 m to 15 m (centred on span 1) at 22.22 m/s: 1.575 s.
    let overrides = Overrides {
        stop: Some(1.6),
        step: None,
        output: Some(csv.clone()),
        preload: vec![],
    };
    let system = System::from_spec(&file, spec, &overrides).unwrap();
    cosim::run::run(&system, false).unwrap();
    let t = Table::read(&csv).unwrap();
    let p = |k: usize, s: &str| {
        t.col(&format!("vehicle.contact[{k}].{s}.P"))
            .unwrap()
            .clone()
    };

    // b-type car: body 35.8 t, two frames 2.56 t, four wheelsets 1.42 t (docs/vehicle.md), g = 9.81.
    let weight = (35_800.0 + 2.0 * 2_560.0 + 4.0 * 1_420.0) * 9.81;
    let sum0: f64 = (1..=4).map(|k| p(k, "L")[0] + p(k, "R")[0]).sum();
    assert!((sum0 - weight).abs() < 1e-6 * weight, "{sum0} vs {weight}");

    // On the approach (t < 0.4 s) the loads stay static: the start rings the wheel–rail contact
    // mode (about 400 Hz) by at most 1 % for a few periods — a 0.2 µm mismatch between the
    // track's static rail deflection and its first integrator step, measured 0.52 % — and
    // from 50 ms on they hold within 0.1 %.
    let settle = t.time.iter().take_while(|&&x| x < 0.05).count();
    let approach = t.time.iter().take_while(|&&x| x < 0.4).count();
    let wheel0 = weight / 8.0;
    for k in 1..=4 {
        for s in ["L", "R"] {
            let dev = |r: std::ops::Range<usize>| {
                p(k, s)[r]
                    .iter()
                    .fold(0.0f64, |m, v| m.max((v - wheel0).abs()))
            };
            let (start, steady) = (dev(0..settle), dev(settle..approach));
            assert!(
                start < 1e-2 * wheel0,
                "wheel {k}{s}: start transient {start} N"
            );
            assert!(
                steady < 1e-3 * wheel0,
                "wheel {k}{s} drifts by {steady} N on the approach"
            );
        }
    }

    // Static mid-span deflection of a simply supported span (E I of docs/bridge.md defaults)
    // under the axle loads at b = 7.55, 9.85, 9.85, 7.55 m from the supports:
    // Σ P b (3L² − 4b²) / (48 E I).
    let (l, ei, axle) = (30.0, 34.5e9 * 2.09, weight / 4.0);
    let delta: f64 = [7.55f64, 9.85, 9.85, 7.55]
        .iter()
        .map(|b| axle * b * (3.0 * l * l - 4.0 * b * b) / (48.0 * ei))
        .sum();
    let x = t.col("vehicle.body.x").unwrap();
    let uz = t.col("bridge.span[1].mid.uz").unwrap();
    let i = x
        .iter()
        .position(|&v| v >= 15.0)
        .expect("car reaches mid-span");
    let ratio = -uz[i] / delta;
    eprintln!(
        "mid-span deflection {} m, static {delta} m, ratio {ratio}",
        -uz[i]
    );
    assert!(
        (0.95..1.12).contains(&ratio),
        "mid-span deflection {} m vs static {delta} m",
        uz[i]
    );
}

/// The car standing on span 1 at t = 0 (x0 = 15 m, centred on it): initialization must solve
/// the track–bridge coupling under the car's weight, so that the rails start on the deflected
/// deck — the span's mid-span deflection is the static beam value at once and the wheel loads
/// do not ring more than the start transient of the approach (1 %). A convergence test that
/// lumps the track's deck displacements (m) with its wheel loads (N) accepts the undeflected
/// deck; the rails then fall onto it and the loads swing by tens of per cent.
#[test]
fn initialization_with_the_car_on_the_bridge() {
    let file = root().join("examples/high_pier_nowind_80kmh.json");
    let mut spec = parse(&file, &std::fs::read_to_string(&file).unwrap()).unwrap();
    spec.fmus
        .get_mut("track")
        .unwrap()
        .parameters
        .insert("irregularity.spectrum".into(), ParamValue::Number(0.0));
    spec.fmus
        .get_mut("vehicle")
        .unwrap()
        .parameters
        .insert("x0".into(), ParamValue::Number(15.0));
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("on_bridge.csv");
    let overrides = Overrides {
        stop: Some(0.05),
        step: None,
        output: Some(csv.clone()),
        preload: vec![],
    };
    let system = System::from_spec(&file, spec, &overrides).unwrap();
    cosim::run::run(&system, false).unwrap();
    let t = Table::read(&csv).unwrap();
    let weight = (35_800.0 + 2.0 * 2_560.0 + 4.0 * 1_420.0) * 9.81;
    let (l, ei, axle) = (30.0, 34.5e9 * 2.09, weight / 4.0);
    let delta: f64 = [7.55f64, 9.85, 9.85, 7.55]
        .iter()
        .map(|b| axle * b * (3.0 * l * l - 4.0 * b * b) / (48.0 * ei))
        .sum();
    let uz0 = -t.col("bridge.span[1].mid.uz").unwrap()[0];
    eprintln!("initial mid-span deflection {uz0} m, static {delta} m");
    // Static: the beam formula on rigid supports; the 50 m piers' shortening adds 1.7 %
    // (tests/python/test_swap.py), the rails' spreading takes a little off.
    assert!(
        (0.98..1.04).contains(&(uz0 / delta)),
        "initial deflection {uz0} m vs static {delta} m"
    );
    let wheel0 = weight / 8.0;
    for k in 1..=4 {
        for s in ["L", "R"] {
            let p = t.col(&format!("vehicle.contact[{k}].{s}.P")).unwrap();
            let dev = p.iter().fold(0.0f64, |m, v| m.max((v - wheel0).abs()));
            assert!(dev < 1e-2 * wheel0, "wheel {k}{s}: start transient {dev} N");
        }
    }
}
