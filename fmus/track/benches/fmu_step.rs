//! One 0.5 ms communication step of the track FMU through its Rust API, as an iterating master
//! calls it: state restored to the step's start, new wheel loads, `step` (the exact propagation,
//! the rail heads under the 4 wheelsets, the 150 fastener resultants). The `step` bench does
//! not see the FMU's own per-call work (inputs, rail heads, outputs).

use criterion::{Criterion, criterion_group, criterion_main};
use fmi2::Values;
use layout::Layout;
use std::hint::black_box;
use track::TrackFmu;
use track::fmu::variable_table;

fn bench(c: &mut Criterion) {
    let l = Layout::default();
    let t = variable_table(&l);
    let mut v = Values::from_table(&t);
    let mut m = TrackFmu::new(l.clone(), &t, None).unwrap();
    let vr = |n: &str| t.vr(n).unwrap_or_else(|| panic!("{n}"));
    let xs = [38.85, 41.15, 51.45, 53.75];
    let wheels: Vec<_> = (1..=4)
        .map(|k| {
            ["L", "R"].map(|s| {
                (
                    vr(&format!("wheel[{k}].{s}.P")),
                    vr(&format!("wheel[{k}].{s}.Q")),
                )
            })
        })
        .collect();
    for (k, x) in xs.iter().enumerate() {
        v.set_real(vr(&format!("wheel[{}].x", k + 1)), *x);
        for (r, (p, q)) in wheels[k].iter().enumerate() {
            v.set_real(*p, [62e3, 58e3][r]);
            v.set_real(*q, [5e3, -3e3][r]);
        }
    }
    for i in 1..=l.fasteners() {
        let a = (i as f64 * 0.02).sin();
        v.set_real(vr(&format!("deck[{i}].uz")), -1e-3 * a);
        v.set_real(vr(&format!("deck[{i}].vz")), -3e-2 * a);
    }
    m.initialize(&mut v).unwrap();
    let h = 5e-4;
    m.step(&mut v, 0.0, h).unwrap();
    let (sm, sv) = (m.clone(), v.clone());
    let mut it = 0u64;
    c.bench_function("fmu_step_0.5ms_150m_exact", |b| {
        b.iter(|| {
            m.clone_from(&sm);
            v.clone_from(&sv);
            it += 1;
            let f = 1.0 + 1e-6 * (it % 1000) as f64;
            for (k, w) in wheels.iter().enumerate() {
                for (r, (p, _)) in w.iter().enumerate() {
                    v.set_real(*p, [62e3, 58e3][r] * f * (1.0 + 0.01 * k as f64));
                }
            }
            m.step(&mut v, h, h).unwrap();
            black_box(&v);
        })
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .sample_size(20)
        .measurement_time(std::time::Duration::from_secs(5));
    targets = bench
}
criterion_main!(benches);
