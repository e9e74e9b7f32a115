//! Resolution of the initial coupling (outputs with direct feed-through from inputs) with
//! in-process static units, against exact solutions of the coupled linear equations.
//!
//! The stiff case is a simply supported beam (flexibility matrix C from the closed-form
//! influence coefficients) resting on stiff springs to the ground at n points and loaded there:
//! the spring unit returns the forces on the beam F = P − k u for the beam displacements u, the
//! beam returns u = C F. The coupled solution solves (I + k C) u = C P. With k ρ(C) > 1 plain
//! rounds of "read outputs, set inputs" diverge (the eigenvalues of the round map are
//! ±i √(k λ(C))), as in a track whose fasteners sit on a bridge deck.

use cosim::master::{
    AccelerationKind, Algorithm, Connection, InitializationSettings, InputMode, IterationSettings,
    Kind, Master, Settings, Slave,
};
use cosim::testing::LinearMap;

const N: usize = 10;
/// Span, m; bending stiffness EI, N·m²; spring stiffness, N/m (test values: a 30 m girder and
/// stiff supports, chosen so that k ρ(C) ≈ 19).
const L: f64 = 30.0;
const EI: f64 = 2.0e10;
const K: f64 = 6.0e8;

fn xs() -> Vec<f64> {
    (1..=N).map(|i| L * i as f64 / (N + 1) as f64).collect()
}

/// Deflection at x of a simply supported beam under a unit upward force at a (m/N), Maxwell's
/// influence coefficient b x (L² − b² − x²) / (6 EI L) for x ≤ a, b = L − a, and its mirror.
fn flexibility(x: f64, a: f64) -> f64 {
    let (x, a) = if x <= a { (x, a) } else { (L - x, L - a) };
    let b = L - a;
    b * x * (L * L - b * b - x * x) / (6.0 * EI * L)
}

fn c_matrix() -> Vec<Vec<f64>> {
    let x = xs();
    x.iter()
        .map(|&xi| x.iter().map(|&aj| flexibility(xi, aj)).collect())
        .collect()
}

/// Point loads, N (downward, varied so that every mode is excited).
fn loads() -> Vec<f64> {
    (0..N).map(|i| -1.0e5 * (1.0 + 0.3 * i as f64)).collect()
}

/// Solves A z = b by Gaussian elimination with partial pivoting.
fn solve(mut a: Vec<Vec<f64>>, mut b: Vec<f64>) -> Vec<f64> {
    let n = b.len();
    for col in 0..n {
        let p = (col..n)
            .max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs()))
            .unwrap();
        a.swap(col, p);
        b.swap(col, p);
        let (top, rest) = a.split_at_mut(col + 1);
        let pivot = &top[col];
        for (i, row) in rest.iter_mut().enumerate() {
            let f = row[col] / pivot[col];
            for (v, p) in row[col..].iter_mut().zip(&pivot[col..]) {
                *v -= f * p;
            }
            b[col + 1 + i] -= f * b[col];
        }
    }
    let mut z = vec![0.0; n];
    for i in (0..n).rev() {
        let s: f64 = (i + 1..n).map(|j| a[i][j] * z[j]).sum();
        z[i] = (b[i] - s) / a[i][i];
    }
    z
}

/// Exact (u, F) of the coupled static problem.
fn exact() -> (Vec<f64>, Vec<f64>) {
    let c = c_matrix();
    let p = loads();
    let mut a = c.clone();
    for (i, row) in a.iter_mut().enumerate() {
        for v in row.iter_mut() {
            *v *= K;
        }
        row[i] += 1.0;
    }
    let cp: Vec<f64> = c
        .iter()
        .map(|r| r.iter().zip(&p).map(|(x, y)| x * y).sum())
        .collect();
    let u = solve(a, cp);
    let f = p.iter().zip(&u).map(|(pi, ui)| pi - K * ui).collect();
    (u, f)
}

fn spectral_radius(m: &[Vec<f64>]) -> f64 {
    let mut v = vec![1.0; m.len()];
    let mut lambda = 0.0;
    for _ in 0..500 {
        let w: Vec<f64> = m
            .iter()
            .map(|r| r.iter().zip(&v).map(|(a, b)| a * b).sum())
            .collect();
        lambda = w.iter().map(|x| x * x).sum::<f64>().sqrt();
        v = w.iter().map(|x| x / lambda).collect();
    }
    lambda
}

fn settings(init: InitializationSettings) -> Settings {
    Settings {
        algorithm: Algorithm::Jacobi,
        start: 0.0,
        stop: 1.0,
        step: 1.0,
        inputs: InputMode::Constant,
        order: None,
        iteration: IterationSettings::default(),
        initialization: init,
        threads: Some(1),
        on_discard: cosim::master::OnDiscard::Error,
    }
}

/// Units 0 = beam (inputs F, outputs u), 1 = springs (inputs u, outputs F); connections 0..N
/// carry u (beam → springs), N..2N carry F (springs → beam).
fn beam_on_springs(init: InitializationSettings) -> Master {
    let beam = LinearMap::new("beam", c_matrix(), vec![0.0; N]);
    let springs = LinearMap::new(
        "springs",
        (0..N)
            .map(|i| (0..N).map(|j| if i == j { -K } else { 0.0 }).collect())
            .collect(),
        loads(),
    );
    let slaves: Vec<Box<dyn Slave>> = vec![Box::new(beam), Box::new(springs)];
    let out = LinearMap::OUTPUT_VR;
    let mut conns = Vec::new();
    for (from, to) in [(0, 1), (1, 0)] {
        for i in 0..N as u32 {
            conns.push(Connection {
                from: (from, out + i, format!("y[{i}]")),
                to: (to, i, format!("u[{i}]")),
                kind: Kind::Real,
            });
        }
    }
    Master::new(slaves, conns, vec![], settings(init)).unwrap()
}

fn max_rel_error(got: &[f64], want: &[f64]) -> f64 {
    let scale = want.iter().map(|v| v.abs()).fold(0.0, f64::max);
    got.iter()
        .zip(want)
        .map(|(g, w)| (g - w).abs() / scale)
        .fold(0.0, f64::max)
}

#[test]
fn the_stiff_problem_has_loop_gain_above_one() {
    let kc: Vec<Vec<f64>> = c_matrix()
        .iter()
        .map(|r| r.iter().map(|v| K * v).collect())
        .collect();
    let rho = spectral_radius(&kc);
    // The first influence coefficient of the mid-span point is L³/(48 EI) (closed form check of
    // the flexibility), and the loop gain of one beam–spring round trip is k ρ(C).
    let mid = L / 2.0;
    assert!(
        (flexibility(mid, mid) - L.powi(3) / (48.0 * EI)).abs() < 1e-12 * flexibility(mid, mid)
    );
    assert!(rho > 4.0, "k ρ(C) = {rho}");
}

#[test]
fn plain_rounds_diverge_and_report_the_residual() {
    let init = InitializationSettings {
        acceleration: AccelerationKind::None,
        max: 20,
        fail_on_divergence: true,
        ..InitializationSettings::default()
    };
    let mut m = beam_on_springs(init.clone());
    let e = format!("{:#}", m.initialize().unwrap_err());
    assert!(
        e.contains("the initial coupling did not converge in 23 rounds (acceleration none)")
            && e.contains("residual"),
        "{e}"
    );
    // As a warning the master starts from the best iterate it saw; plain rounds grow by about
    // k ρ(C) every two rounds, so that is far from the solution.
    let mut m = beam_on_springs(InitializationSettings {
        fail_on_divergence: false,
        ..init
    });
    m.initialize().unwrap();
    assert!(
        m.warnings()
            .iter()
            .any(|w| w.contains("did not converge in 23 rounds")),
        "{:?}",
        m.warnings()
    );
    let (u, _) = exact();
    assert!(max_rel_error(&m.coupling()[..N], &u) > 0.1);
    eprintln!("plain rounds: {:?}", m.warnings());
}

#[test]
fn iqn_ils_reaches_the_exact_static_solution() {
    let mut m = beam_on_springs(InitializationSettings::default());
    m.initialize().unwrap();
    assert!(m.warnings().is_empty(), "{:?}", m.warnings());
    let (u, f) = exact();
    let eu = max_rel_error(&m.coupling()[..N], &u);
    let ef = max_rel_error(&m.coupling()[N..], &f);
    let rounds = m.statistics().init_rounds;
    eprintln!("beam on springs, n = {N}: {rounds} rounds, relative error u {eu:.2e}, F {ef:.2e}");
    assert!(eu < 1e-10 && ef < 1e-10, "u {eu:e}, F {ef:e}");
    // Quasi-Newton on an affine map is exact once its columns span the residual space: here 2N
    // dimensions, plus the first read and the first (plain) round.
    assert!(rounds <= 2 * N + 2, "{rounds} rounds");
}

#[test]
fn feed_through_chains_take_as_many_rounds_as_plain_iteration() {
    // A (no inputs) → B (y = 2u + 1) → C (y = 3u): exact after round 2, confirmed in round 3, as
    // without acceleration.
    let a = LinearMap::new("A", vec![vec![]], vec![5.0]);
    let b = LinearMap::new("B", vec![vec![2.0]], vec![1.0]);
    let c = LinearMap::new("C", vec![vec![3.0]], vec![0.0]);
    let slaves: Vec<Box<dyn Slave>> = vec![Box::new(a), Box::new(b), Box::new(c)];
    let out = LinearMap::OUTPUT_VR;
    let conns = vec![
        Connection {
            from: (0, out, "y".into()),
            to: (1, 0, "u".into()),
            kind: Kind::Real,
        },
        Connection {
            from: (1, out, "y".into()),
            to: (2, 0, "u".into()),
            kind: Kind::Real,
        },
    ];
    let mut m = Master::new(
        slaves,
        conns,
        vec![(2, out, "y".into(), Kind::Real)],
        settings(InitializationSettings::default()),
    )
    .unwrap();
    m.initialize().unwrap();
    assert_eq!(m.coupling(), &[5.0, 11.0]);
    assert_eq!(m.recorded(), &[33.0]);
    assert_eq!(m.statistics().init_rounds, 3);
}
