//! Issue 8a: the wind–vehicle–track–bridge system of `examples/high_pier_8ms_80kmh.json`
//! (iterative coupling, IQN-ILS, serial sweeps, linear inputs, h = 0.5 ms) run through the
//! packaged FMUs equals the same models run in-process (`cosim::inprocess::InProcess`, the
//! `fmi2::Model` trait called directly) under the same master: every output of every unit
//! within 1e-12 of the column's magnitude, and the same iterations, step by step. The FMI C ABI,
//! `dlopen`, the packaging (resources, layout, GUID) and the FMU-state copies of the rollback
//! must add nothing.
//!
//! Shortened to 0.25 s with the car on span 1 all along (x0 = 10 m: wheelsets at x0 ± 6.3 ±
//! 1.15 m, from 2.55 m to 23.0 m over the run; span 1 is 0–30 m, fmus/layout), in the wind, so
//! that all four models and all their couplings are active.
//! The FMUs must have been packaged from the sources this test is built from (`cargo xtask
//! package`): the GUID check catches a changed interface, not changed numerics.

use cosim::fmu::Fmu;
use cosim::inprocess::InProcess;
use cosim::master::Slave;
use cosim::system::{Overrides, ParamValue, ParameterSetting, System, parse};
use std::time::Instant;

mod common;
use common::{fmu, root};

/// Every recorded row, the iterations of every step, and what else the master reports.
struct Run {
    names: Vec<String>,
    rows: Vec<Vec<f64>>,
    iterations: Vec<u64>,
    init: (usize, u64),
    warnings: Vec<String>,
    seconds: f64,
}

/// The example shortened; `in_process` replaces every instance by its in-process twin.
fn run(in_process: bool) -> Run {
    let file = root().join("examples/high_pier_8ms_80kmh.json");
    for name in ["wind", "vehicle", "track", "bridge"] {
        fmu(name);
    }
    let mut spec = parse(&file, &std::fs::read_to_string(&file).unwrap()).unwrap();
    spec.fmus
        .get_mut("vehicle")
        .unwrap()
        .parameters
        .insert("x0".into(), ParamValue::Number(10.0));
    // Every Real output of every unit, not only the example's selection.
    spec.output.as_mut().unwrap().variables = None;
    let overrides = Overrides {
        stop: Some(0.25),
        ..Overrides::default()
    };
    let system = System::from_spec(&file, spec, &overrides).unwrap();
    let names = system.record.iter().map(|r| r.2.clone()).collect();
    let twin =
        |name: &str, fmu: &Fmu, p: &[ParameterSetting]| -> anyhow::Result<Option<Box<dyn Slave>>> {
            if !in_process {
                return Ok(None);
            }
            Ok(Some(match name {
                "wind" => Box::new(InProcess::<wind::WindFmu>::for_fmu(name, fmu, p)?),
                "vehicle" => Box::new(InProcess::<vehicle::fmu::Vehicle>::for_fmu(name, fmu, p)?),
                "track" => Box::new(InProcess::<track::TrackFmu>::for_fmu(name, fmu, p)?),
                "bridge" => Box::new(InProcess::<bridge::Bridge>::for_fmu(name, fmu, p)?),
                other => panic!("unexpected instance {other}"),
            }))
        };
    let started = Instant::now();
    let mut master = system.instantiate_with(twin).unwrap();
    master.initialize().unwrap();
    let mut rows = vec![master.recorded().to_vec()];
    let mut iterations = Vec::new();
    let mut before = 0;
    while master.steps_taken() < master.step_total() {
        master.step().unwrap();
        rows.push(master.recorded().to_vec());
        let total = master.statistics().iterations_total;
        iterations.push(total - before);
        before = total;
    }
    master.terminate().unwrap();
    let stats = master.statistics();
    Run {
        names,
        rows,
        iterations,
        init: (stats.init_rounds, stats.init_residual.to_bits()),
        warnings: master.warnings().to_vec(),
        seconds: started.elapsed().as_secs_f64(),
    }
}

/// Largest |a − b| / max(1, max|a|) over the columns, the column's name, and how many columns
/// differ at all.
fn worst(a: &Run, b: &Run) -> (f64, String, usize) {
    assert_eq!(a.rows.len(), b.rows.len());
    let (mut rel, mut column, mut differing) = (0.0f64, a.names[0].clone(), 0);
    for (j, name) in a.names.iter().enumerate() {
        let scale = a.rows.iter().fold(1.0f64, |m, r| m.max(r[j].abs()));
        let d = a
            .rows
            .iter()
            .zip(&b.rows)
            .fold(0.0f64, |m, (x, y)| m.max((x[j] - y[j]).abs()));
        if d > 0.0 {
            differing += 1;
        }
        if d / scale > rel {
            (rel, column) = (d / scale, name.clone());
        }
    }
    (rel, column, differing)
}

#[test]
fn the_system_through_fmi_equals_the_same_models_in_process() {
    let fmu = run(false);
    let inp = run(true);
    let (rel, column, differing) = worst(&fmu, &inp);
    println!(
        "{} columns × {} rows; FMUs {:.1} s, in-process {:.1} s; {} iterations, {} init rounds; \
         worst relative difference {rel:e} ({column}); {differing} columns differ at all",
        fmu.names.len(),
        fmu.rows.len(),
        fmu.seconds,
        inp.seconds,
        fmu.iterations.iter().sum::<u64>(),
        fmu.init.0,
    );
    assert_eq!(fmu.rows.len(), 501, "t = 0 and 500 steps of 0.5 ms");
    assert!(fmu.names.len() > 100, "every output is compared");
    // Not a comparison of zeros: the car loads span 1 and the wind loads the car.
    let peak = |name: &str| {
        let j = fmu.names.iter().position(|n| n == name).unwrap();
        fmu.rows.iter().fold(0.0f64, |m, r| m.max(r[j].abs()))
    };
    let (uz, fy) = (peak("bridge.span[1].mid.uz"), peak("wind.car.Fy"));
    println!("peaks: span 1 mid-span |uz| {uz:e} m, car side force |Fy| {fy:e} N");
    assert!(uz > 1e-4 && fy > 1e3, "{uz} m, {fy} N");
    assert!(
        rel <= 1e-12,
        "{column} differs by {rel:e} of its magnitude between the FMU and the in-process run \
         (FMUs packaged from older sources? run `cargo xtask package`)"
    );
    assert_eq!(
        fmu.iterations, inp.iterations,
        "the same iterations in every step"
    );
    assert_eq!(
        fmu.init, inp.init,
        "the same initialization rounds and residual"
    );
    assert_eq!(fmu.warnings, inp.warnings);
}
