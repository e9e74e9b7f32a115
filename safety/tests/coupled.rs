//! The four FMUs coupled as in `examples/high_pier_nowind_80kmh.json`, on smooth track and in
//! still air, checked against what is known exactly: the static wheel loads at the start sum to
//! the car's weight, they stay static while the car runs on the rigid approach (a consistent
//! initialization and a stable coupling, after a start transient below 1 %), and with the car
//! centred on span 1 the span's mid-span deflection is the static beam deflection under the four
//! axle loads, within the small dynamic amplification of a speed parameter α ≈ 0.1 (Frýba:
//! about 1.1).

mod common;

use common::{
    WEIGHT, example, fmu, load_deviations, run_to, static_midspan_deflection, wheel_load,
};

#[test]
fn coupled_train_on_the_viaduct_matches_statics() {
    fmu("vehicle");
    let (file, spec) = example(
        "high_pier_nowind_80kmh.json",
        &[("track", "irregularity.spectrum", 0.0)],
    );
    let dir = tempfile::tempdir().unwrap();
    // Car centre from x0 = −20 m to 15 m (centred on span 1) at 22.22 m/s: 1.575 s.
    let t = run_to(&file, spec, 1.6, dir.path());

    let sum0: f64 = (1..=4)
        .map(|k| wheel_load(&t, k, "L")[0] + wheel_load(&t, k, "R")[0])
        .sum();
    assert!((sum0 - WEIGHT).abs() < 1e-6 * WEIGHT, "{sum0} vs {WEIGHT}");

    // On the approach (t < 0.4 s) the loads stay static: the start rings the wheel–rail contact
    // mode (about 400 Hz) by at most 1 % for a few periods — a 0.2 µm mismatch between the
    // track's static rail deflection and its first integrator step, measured 0.52 % — and
    // from 50 ms on they hold within 0.1 %.
    let settle = t.time.iter().take_while(|&&x| x < 0.05).count();
    let approach = t.time.iter().take_while(|&&x| x < 0.4).count();
    let wheel0 = WEIGHT / 8.0;
    let start = load_deviations(&t, wheel0, 0..settle);
    let steady = load_deviations(&t, wheel0, settle..approach);
    for ((w, a), (_, b)) in start.iter().zip(&steady) {
        assert!(*a < 1e-2 * wheel0, "wheel {w}: start transient {a} N");
        assert!(
            *b < 1e-3 * wheel0,
            "wheel {w} drifts by {b} N on the approach"
        );
    }

    let delta = static_midspan_deflection();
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
    fmu("vehicle");
    let (file, spec) = example(
        "high_pier_nowind_80kmh.json",
        &[
            ("track", "irregularity.spectrum", 0.0),
            ("vehicle", "x0", 15.0),
        ],
    );
    let dir = tempfile::tempdir().unwrap();
    let t = run_to(&file, spec, 0.05, dir.path());
    let delta = static_midspan_deflection();
    let uz0 = -t.col("bridge.span[1].mid.uz").unwrap()[0];
    eprintln!("initial mid-span deflection {uz0} m, static {delta} m");
    // Static: the beam formula on rigid supports; the 50 m piers' shortening adds 1.7 %
    // (tests/python/test_swap.py), the rails' spreading takes a little off.
    assert!(
        (0.98..1.04).contains(&(uz0 / delta)),
        "initial deflection {uz0} m vs static {delta} m"
    );
    for (w, dev) in load_deviations(&t, WEIGHT / 8.0, 0..t.time.len()) {
        assert!(
            dev < 1e-2 * WEIGHT / 8.0,
            "wheel {w}: start transient {dev} N"
        );
    }
}
