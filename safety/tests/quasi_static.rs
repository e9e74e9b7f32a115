//! The coupled car against its quasi-static reference (safety::quasi_static): turbulence off,
//! smooth rails on the rigid deck, 80 km/h, the car fully inside the wind zone. Once the
//! entry transient has decayed (window 3.0–4.3 s, the car centred between x = 45 and 73 m) the
//! mean wheel loads are compared with two references, for both readings of the car's
//! coefficients: the default (A_ref 10 m², C_M a yaw moment) at U_ref = 10, 20 and 25 m/s, and
//! the Table-4 reading (A_ref 74 m², C_M a rolling moment) at 4, 6 and 8 m/s (it overturns the
//! car above about 12 m/s).
//!
//! 1. The hand calculation, every wheelset centred on the rails: D of each bogie and ΔP/P̄
//!    averaged over each bogie's two wheelsets within 5 %; the worst wheel (the index ΔP/P̄)
//!    above it by less than 10 %. Measured (2026-12-18): +0.5…+1.5 %, except +3.0 % (front) and
//!    +3.9 % (rear) at the smallest side force (default reading, 10 m/s: 14 kN); the worst wheel
//!    +4.2…+7.4 %. Centred wheelsets share a bogie's load equally, but in the coupled run the
//!    side force presses them towards the leeward rail, the trailing one of each bogie furthest
//!    (2.6 mm at 8 m/s in the Table-4 reading, its leeward contact 11.5 mm towards the gauge
//!    corner), and the bogie yaws: the trailing wheelset takes more of the side force (20.6 kN
//!    against the leading one's 16.5) and unloads its windward wheel more.
//! 2. The same balance on the wheelsets' mean positions from the run (lateral shift, roll, yaw,
//!    contact points; kinematics only, every force is the balance's): D of each bogie,
//!    the bogie-mean ΔP/P̄ and the worst wheel's ΔP/P̄ within 3 % — the bound the reference must
//!    meet. Measured (2026-12-18): within 0.8 % everywhere except the default reading at 10 m/s
//!    (+1.6 % front, +2.8 % rear bogie, where D is 0.10–0.13 and 0.3 kN of wheel load is 3 %);
//!    each wheelset's lateral force within 0.1 kN of the run's.
//!
//! The no-wind D is 0 to 1e-11, and the reference's sensitivities (b₀, air-spring and anti-roll
//! stiffness, bump-stop clearance, each ±10 %) are about 1 %: a sign, lean or arm error in
//! either model shows as 10 % or more.

mod common;

use common::{example, fmu, run_to};
use cosim::system::ParamValue;
use safety::quasi_static::{QuasiStatic, Wheelsets, car_of, steady_load};
use safety::results::Table;

/// The variables the comparison reads, besides the wheel loads the example records.
const KINEMATICS: [&str; 7] = [
    "vehicle.wheelset[*].y",
    "vehicle.wheelset[*].roll",
    "vehicle.wheelset[*].yaw",
    "vehicle.contact[*].L.e",
    "vehicle.contact[*].R.e",
    "vehicle.rail[*].L.y",
    "vehicle.rail[*].R.y",
];

/// Mean wheel loads [wheelset][L, R] over the window, the static ones (t = 0), and the
/// wheelsets' mean positions on the rails over the window.
fn settled(t: &Table) -> ([[f64; 2]; 4], [[f64; 2]; 4], Wheelsets) {
    let (mut p, mut p0) = ([[0.0; 2]; 4], [[0.0; 2]; 4]);
    let mut ws = Wheelsets::default();
    let window: Vec<usize> = (0..t.time.len())
        .filter(|&i| (3.0..=4.3).contains(&t.time[i]))
        .collect();
    assert!(window.len() > 100, "the run must reach 4.3 s");
    let mean = |name: String| {
        let c = t
            .col(&name)
            .unwrap_or_else(|| panic!("{name} not recorded"));
        (
            window.iter().map(|&i| c[i]).sum::<f64>() / window.len() as f64,
            c[0],
        )
    };
    let col = |name: String| {
        t.col(&name)
            .unwrap_or_else(|| panic!("{name} not recorded"))
    };
    for k in 0..4 {
        for (s, side) in ["L", "R"].iter().enumerate() {
            (p[k][s], p0[k][s]) = mean(format!("vehicle.contact[{}].{side}.P", k + 1));
            // The contact point's shift (across the head, plus the head itself) weighted by
            // the load it carries: the balance of mean forces needs the mean moment P·y, and
            // the trailing wheelsets' contacts wander several mm as their load changes.
            let load = col(format!("vehicle.contact[{}].{side}.P", k + 1));
            let e = col(format!("vehicle.contact[{}].{side}.e", k + 1));
            let r = col(format!("vehicle.rail[{}].{side}.y", k + 1));
            let moment: f64 = window
                .iter()
                .map(|&i| load[i] * ((e[i] - e[0]) + (r[i] - r[0])))
                .sum();
            ws.contact[k][s] = moment / window.iter().map(|&i| load[i]).sum::<f64>();
        }
        ws.y[k] = mean(format!("vehicle.wheelset[{}].y", k + 1)).0;
        ws.roll[k] = mean(format!("vehicle.wheelset[{}].roll", k + 1)).0;
        ws.yaw[k] = mean(format!("vehicle.wheelset[{}].yaw", k + 1)).0;
    }
    (p, p0, ws)
}

fn bogie_d(p: &[[f64; 2]; 4], b: usize) -> f64 {
    let lee = p[2 * b][0] + p[2 * b + 1][0];
    let wind = p[2 * b][1] + p[2 * b + 1][1];
    (lee - wind) / (lee + wind)
}

/// ΔP/P̄ of the windward wheels averaged over bogie b's two wheelsets.
fn bogie_offload(p: &[[f64; 2]; 4], p0: &[[f64; 2]; 4], b: usize) -> f64 {
    (2 * b..2 * b + 2)
        .map(|k| {
            let mean = 0.5 * (p0[k][0] + p0[k][1]);
            (mean - p[k][1]) / mean
        })
        .sum::<f64>()
        / 2.0
}

/// The centred reference, the reference on the run's wheelset positions, and the run's mean
/// and static wheel loads.
type Case = (
    QuasiStatic,
    QuasiStatic,
    [[f64; 2]; 4],
    [[f64; 2]; 4],
    Wheelsets,
    [f64; 4],
);

fn case(reading: &[(&str, f64)], u: f64) -> Case {
    let mut set = vec![
        ("wind", "U_ref", u),
        ("track", "irregularity.spectrum", 0.0),
    ];
    set.extend(reading.iter().map(|(k, v)| ("wind", *k, *v)));
    let (file, mut spec) = example("rigid_deck_8ms_80kmh.json", &set);
    spec.fmus
        .get_mut("wind")
        .unwrap()
        .parameters
        .insert("turbulence".into(), ParamValue::Bool(false));
    let dir = tempfile::tempdir().unwrap();
    let speed = 22.222222;
    let car = car_of(&spec, "vehicle").unwrap();
    let load = steady_load(&file, &spec, "wind", speed).unwrap();
    let qs = car.solve(&load).unwrap();
    spec.output
        .as_mut()
        .expect("the example records its outputs")
        .variables
        .get_or_insert_with(Vec::new)
        .extend(KINEMATICS.iter().map(|v| v.to_string()));
    let t = run_to(&file, spec, 4.4, dir.path());
    let (p, p0, ws) = settled(&t);
    let on = car.solve_on(&load, &ws).unwrap();
    // Mean lateral force of each wheelset on the rails.
    let q = std::array::from_fn(|k| {
        ["L", "R"]
            .iter()
            .map(|side| {
                let c = t
                    .col(&format!("vehicle.contact[{}].{side}.Q", k + 1))
                    .unwrap();
                let w: Vec<f64> = (0..t.time.len())
                    .filter(|&i| (3.0..=4.3).contains(&t.time[i]))
                    .map(|i| c[i])
                    .collect();
                w.iter().sum::<f64>() / w.len() as f64
            })
            .sum()
    });
    (qs, on, p, p0, ws, q)
}

/// Largest ΔP/P̄ over the wheels of wheelset loads p against the static p0.
fn worst_offload(p: &[[f64; 2]; 4], p0: &[[f64; 2]; 4]) -> f64 {
    (0..4)
        .flat_map(|k| {
            let mean = 0.5 * (p0[k][0] + p0[k][1]);
            [(mean - p[k][0]) / mean, (mean - p[k][1]) / mean]
        })
        .fold(f64::NEG_INFINITY, f64::max)
}

fn check(label: &str, reading: &[(&str, f64)], speeds: &[f64]) {
    fmu("rigid_deck");
    let results: Vec<_> = std::thread::scope(|s| {
        let handles: Vec<_> = speeds
            .iter()
            .map(|&u| s.spawn(move || (u, case(reading, u))))
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    for (u, (qs, on, p, p0, ws, q)) in results {
        let worst = worst_offload(&p, &p0);
        println!(
            "{label}, U_ref {u} m/s: wheelsets at y = {:?} mm, contact shifts {:?} mm",
            ws.y.map(|y| (1e4 * y).round() / 10.0),
            ws.contact.map(|c| c.map(|e| (1e4 * e).round() / 10.0))
        );
        for b in 0..2 {
            let d = bogie_d(&p, b);
            let off = bogie_offload(&p, &p0, b);
            for (name, r, bound) in [
                ("centred", &qs, 0.05),
                ("on the run's wheelsets", &on, 0.03),
            ] {
                let d_ref = r.overturning_bogie[b];
                let off_ref = bogie_offload(&r.p, &r.p_static, b);
                println!(
                    "{label}, U_ref {u} m/s, bogie {}, reference {name}: D {d:.4} vs {d_ref:.4} \
                     ({:+.2} %), bogie-mean ΔP/P̄ {off:.4} vs {off_ref:.4} ({:+.2} %)",
                    b + 1,
                    100.0 * (d / d_ref - 1.0),
                    100.0 * (off / off_ref - 1.0)
                );
                assert!(
                    (d / d_ref - 1.0).abs() < bound,
                    "{label} {u} m/s bogie {b}, reference {name}: D {d} vs {d_ref}"
                );
                assert!(
                    (off / off_ref - 1.0).abs() < bound,
                    "{label} {u} m/s bogie {b}, reference {name}: ΔP/P̄ {off} vs {off_ref}"
                );
            }
        }
        for k in 0..4 {
            println!(
                "{label}, U_ref {u} m/s, wheelset {}: P_L, P_R {:.1}, {:.1} kN; centred {:.1}, {:.1}; \
                 on the run's wheelsets {:.1}, {:.1}; Q {:.1} kN (reference {:.1})",
                k + 1,
                p[k][0] / 1e3,
                p[k][1] / 1e3,
                qs.p[k][0] / 1e3,
                qs.p[k][1] / 1e3,
                on.p[k][0] / 1e3,
                on.p[k][1] / 1e3,
                q[k] / 1e3,
                on.q[k] / 1e3
            );
        }
        let worst_on = worst_offload(&on.p, &on.p_static);
        println!(
            "{label}, U_ref {u} m/s: index ΔP/P̄ (worst wheel) {worst:.4} vs {:.4} centred \
             ({:+.2} %), {worst_on:.4} on the run's wheelsets ({:+.2} %)",
            qs.offload,
            100.0 * (worst / qs.offload - 1.0),
            100.0 * (worst / worst_on - 1.0)
        );
        // The worst wheel is the flanging trailing wheelset's windward one: above the
        // centred reference by less than 10 %, and within 3 % of the reference that knows
        // where the wheelsets are.
        assert!(
            worst >= qs.offload * 0.99 && worst < qs.offload * 1.10,
            "{label} {u} m/s: worst-wheel ΔP/P̄ {worst} vs {}",
            qs.offload
        );
        assert!(
            (worst / worst_on - 1.0).abs() < 0.03,
            "{label} {u} m/s: worst-wheel ΔP/P̄ {worst} vs {worst_on} on the run's wheelsets"
        );
    }
}

#[test]
fn default_reading_settles_to_the_quasi_static_balance() {
    check("default", &[], &[10.0, 20.0, 25.0]);
}

#[test]
fn table4_reading_settles_to_the_quasi_static_balance() {
    check(
        "Table-4 reading",
        &[
            ("car.A_ref", 74.0),
            ("car.l_ref", 1.929),
            ("car.C_M_axis", 1.0),
        ],
        &[4.0, 6.0, 8.0],
    );
}
