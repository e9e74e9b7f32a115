//! The master algorithms on the two-mass benchmark with in-process units, against the
//! closed-form solution of the monolithic 2-DOF system (matrix exponential).

use cosim::master::{
    AccelerationKind, Algorithm, Connection, InitializationSettings, InputMode, IterationSettings,
    Kind, Master, Predictor, Settings, Slave,
};
use cosim::testing::{Oscillator, TwoMass, vr};

const T_END: f64 = 2.0;

fn connections() -> Vec<Connection> {
    vec![
        Connection {
            from: (0, vr::FC, "F_c".into()),
            to: (1, vr::F, "F".into()),
            kind: Kind::Real,
        },
        Connection {
            from: (1, vr::X, "x".into()),
            to: (0, vr::X_OTHER, "x_other".into()),
            kind: Kind::Real,
        },
        Connection {
            from: (1, vr::V, "v".into()),
            to: (0, vr::V_OTHER, "v_other".into()),
            kind: Kind::Real,
        },
    ]
}

fn settings(alg: Algorithm, inputs: InputMode, acc: AccelerationKind, h: f64) -> Settings {
    Settings {
        algorithm: alg,
        start: 0.0,
        stop: T_END,
        step: h,
        inputs,
        order: None,
        iteration: IterationSettings {
            max: 100,
            tolerance: Some(1e-13),
            relative_tolerance: Some(1e-11),
            acceleration: acc,
            relaxation: 0.5,
            reuse: 8,
            fail_on_divergence: true,
            serial: false,
            ..IterationSettings::default()
        },
        initialization: InitializationSettings::default(),
        threads: Some(1),
        on_discard: cosim::master::OnDiscard::Error,
    }
}

/// Max over the time grid of |x₁ − x₁*| and |x₂ − x₂*| (m; amplitudes are ≈ 1 m), and the
/// mean iteration count.
fn run(alg: Algorithm, inputs: InputMode, acc: AccelerationKind, h: f64) -> (f64, f64) {
    run_with(settings(alg, inputs, acc, h))
}

fn run_with(s: Settings) -> (f64, f64) {
    let (_, err, it) = run_recorded(s);
    (err, it)
}

/// [`run_with`] with the recorded values of every row before them.
fn run_recorded(s: Settings) -> (Vec<f64>, f64, f64) {
    let sys = TwoMass::default();
    let slaves: Vec<Box<dyn Slave>> = vec![
        Box::new(Oscillator::new("A", sys.a)),
        Box::new(Oscillator::new("B", sys.b)),
    ];
    let record = vec![
        (0, vr::X, "A.x".into(), Kind::Real),
        (1, vr::X, "B.x".into(), Kind::Real),
    ];
    let mut m = Master::new(slaves, connections(), record, s).unwrap();
    let mut err = 0.0f64;
    let mut rows = Vec::new();
    m.run(|_, t, v| {
        let e = sys.exact(t);
        err = err.max((v[0] - e[0]).abs()).max((v[1] - e[2]).abs());
        rows.extend_from_slice(v);
        Ok(())
    })
    .unwrap();
    (rows, err, m.statistics().iterations_mean)
}

fn order(alg: Algorithm, inputs: InputMode) -> (f64, f64) {
    let acc = AccelerationKind::IqnIls;
    let (e1, _) = run(alg, inputs, acc, 4e-3);
    let (e2, _) = run(alg, inputs, acc, 2e-3);
    let (e3, _) = run(alg, inputs, acc, 1e-3);
    let p1 = (e1 / e2).log2();
    let p2 = (e2 / e3).log2();
    println!("{alg:?} {inputs:?}: errors {e1:.3e} {e2:.3e} {e3:.3e}, orders {p1:.3} {p2:.3}");
    (p2, e3)
}

#[test]
fn constant_inputs_are_first_order() {
    for alg in [
        Algorithm::Jacobi,
        Algorithm::GaussSeidel,
        Algorithm::Iterative,
    ] {
        let (p, _) = order(alg, InputMode::Constant);
        assert!((0.85..1.2).contains(&p), "{alg:?}: observed order {p}");
    }
}

#[test]
fn iterative_with_linear_inputs_is_second_order_and_accurate() {
    let (p, e) = order(Algorithm::Iterative, InputMode::Linear);
    assert!((1.85..2.2).contains(&p), "observed order {p}");
    // Amplitudes are ≈ 1 m, so the absolute error is the relative one.
    assert!(e < 1e-4, "error {e} at h = 1e-3");
}

#[test]
fn extrapolated_inputs_beat_constant_ones() {
    for alg in [Algorithm::Jacobi, Algorithm::GaussSeidel] {
        let (ec, _) = run(alg, InputMode::Constant, AccelerationKind::None, 1e-3);
        let (el, _) = run(alg, InputMode::Linear, AccelerationKind::None, 1e-3);
        println!("{alg:?}: constant {ec:.3e}, linear {el:.3e}");
        assert!(el < 0.2 * ec, "{alg:?}: linear {el} vs constant {ec}");
    }
}

#[test]
fn accelerated_iterations_need_fewer_iterations() {
    let h = 1e-2;
    for serial in [false, true] {
        let mut counts = Vec::new();
        for acc in [
            AccelerationKind::None,
            AccelerationKind::Constant,
            AccelerationKind::Aitken,
            AccelerationKind::IqnIls,
        ] {
            let mut s = settings(Algorithm::Iterative, InputMode::Linear, acc, h);
            s.iteration.serial = serial;
            // Aitken's scalar factor stalls in some parallel windows: those end at `max`.
            s.iteration.fail_on_divergence = false;
            let (e, it) = run_with(s);
            println!("serial {serial} {acc:?}: mean iterations {it:.2}, error {e:.3e}");
            counts.push((e, it));
        }
        // All converge to the same coupled solution (tolerance 1e-11 relative).
        for c in &counts {
            assert!((c.0 - counts[3].0).abs() < 1e-8, "{counts:?}");
        }
        assert!(
            counts[3].1 < counts[1].1 / 4.0,
            "iqn-ils vs constant: {counts:?}"
        );
        if serial {
            assert!(counts[2].1 < counts[1].1, "aitken vs constant: {counts:?}");
        }
    }
}

#[test]
fn the_linear_predictor_saves_iterations_and_keeps_the_coupled_solution() {
    // A smooth coupling: extrapolating the last two accepted steps starts every window
    // O(h²) from its solution instead of O(h), so a linearly converging iteration (constant
    // relaxation) needs fewer iterations to reach the same limit.
    let h = 1e-2;
    for serial in [false, true] {
        let mut out = Vec::new();
        for p in [Predictor::Constant, Predictor::Linear] {
            let mut s = settings(
                Algorithm::Iterative,
                InputMode::Linear,
                AccelerationKind::Constant,
                h,
            );
            s.iteration.serial = serial;
            s.iteration.predictor = p;
            out.push(run_with(s));
        }
        println!(
            "serial {serial}: constant {:?}, linear {:?}",
            out[0], out[1]
        );
        // The same coupled solution (tolerance 1e-11 relative; amplitudes ≈ 1 m).
        assert!((out[0].0 - out[1].0).abs() < 1e-8, "{out:?}");
        assert!(out[1].1 < out[0].1 - 0.5, "serial {serial}: {out:?}");
    }
}

#[test]
fn accelerating_some_instances_keeps_the_coupled_solution() {
    let h = 1e-2;
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    for serial in [false, true] {
        let with = |accelerate: Option<Vec<usize>>| {
            let mut s = settings(
                Algorithm::Iterative,
                InputMode::Linear,
                AccelerationKind::IqnIls,
                h,
            );
            s.iteration.serial = serial;
            s.iteration.accelerate = accelerate;
            run_recorded(s)
        };
        let all = with(None);
        // Listing every instance is the default, bit for bit (in any order).
        let listed = with(Some(vec![1, 0]));
        assert_eq!(bits(&listed.0), bits(&all.0), "serial {serial}");
        assert_eq!(listed.2, all.2, "serial {serial}");
        for only in [0, 1] {
            let (rows, e, it) = with(Some(vec![only]));
            println!(
                "serial {serial}: all {:.3} iterations, only unit {only} {it:.3} (errors {:.3e}, {e:.3e})",
                all.2, all.1
            );
            // The same coupled solution (tolerance 1e-11 relative; amplitudes ≈ 1 m).
            let diff = rows
                .iter()
                .zip(&all.0)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            assert!(
                rows.len() == all.0.len() && diff < 1e-8 && (e - all.1).abs() < 1e-8,
                "serial {serial}, only {only}: differs by {diff}, error {e} vs {}",
                all.1
            );
            if serial && only == 0 {
                // A (unit 0) steps first, so its inputs are all the feedback there is: the
                // serial iteration accelerated exactly those before.
                assert_eq!(bits(&rows), bits(&all.0));
            } else {
                // Without acceleration on those inputs the iteration is plain fixed point
                // there: the setting must show in the iteration count.
                assert!(
                    it > all.2 + 0.5,
                    "serial {serial}, only {only}: {it} vs {}",
                    all.2
                );
            }
        }
    }
    // A unit that does not exist, one listed twice and an empty list are refused.
    for (accelerate, what) in [
        (
            vec![2],
            "master.iteration.accelerate: unit 2 does not exist",
        ),
        (
            vec![1, 1],
            "master.iteration.accelerate: lists unit 1 twice",
        ),
        (vec![], "master.iteration.accelerate: lists no instance"),
    ] {
        let sys = TwoMass::default();
        let slaves: Vec<Box<dyn Slave>> = vec![
            Box::new(Oscillator::new("A", sys.a)),
            Box::new(Oscillator::new("B", sys.b)),
        ];
        let mut s = settings(
            Algorithm::Iterative,
            InputMode::Linear,
            AccelerationKind::IqnIls,
            h,
        );
        s.iteration.accelerate = Some(accelerate);
        let e = Master::new(slaves, connections(), vec![], s).err().unwrap();
        assert!(format!("{e}").contains(what), "{e}");
    }
}

#[test]
fn a_failing_unit_stops_the_run_with_its_name_and_time() {
    let sys = TwoMass::default();
    let mut b = Oscillator::new("B", sys.b);
    b.fail_at = Some(0.5);
    let slaves: Vec<Box<dyn Slave>> = vec![Box::new(Oscillator::new("A", sys.a)), Box::new(b)];
    let mut m = Master::new(
        slaves,
        connections(),
        vec![],
        settings(
            Algorithm::Jacobi,
            InputMode::Constant,
            AccelerationKind::None,
            0.1,
        ),
    )
    .unwrap();
    let mut last = 0.0;
    let e = m
        .run(|_, t, _| {
            last = t;
            Ok(())
        })
        .unwrap_err();
    assert!(format!("{e:#}").contains("B: fmi2DoStep"), "{e:#}");
    assert!(
        (last - 0.5).abs() < 1e-12,
        "rows up to the failure: last t {last}"
    );
}

#[test]
fn a_nan_output_stops_the_run() {
    let sys = TwoMass::default();
    let mut a = Oscillator::new("A", sys.a);
    a.nan_at = Some(0.3);
    let slaves: Vec<Box<dyn Slave>> = vec![Box::new(a), Box::new(Oscillator::new("B", sys.b))];
    let mut m = Master::new(
        slaves,
        connections(),
        vec![],
        settings(
            Algorithm::GaussSeidel,
            InputMode::Constant,
            AccelerationKind::None,
            0.1,
        ),
    )
    .unwrap();
    let e = format!("{:#}", m.run(|_, _, _| Ok(())).unwrap_err());
    assert!(e.contains("A: output F_c is NaN at t = 0.3"), "{e}");
}

/// An oscillator that claims neither state handling nor input interpolation.
struct Plain(Oscillator);

impl Slave for Plain {
    fn name(&self) -> &str {
        self.0.name()
    }
    fn can_get_set_state(&self) -> bool {
        false
    }
    fn can_interpolate_inputs(&self) -> bool {
        false
    }
    fn setup(&mut self, s: f64, e: Option<f64>) -> anyhow::Result<()> {
        self.0.setup(s, e)
    }
    fn exit_initialization(&mut self) -> anyhow::Result<()> {
        self.0.exit_initialization()
    }
    fn set_real(&mut self, vr: &[u32], v: &[f64]) -> anyhow::Result<()> {
        self.0.set_real(vr, v)
    }
    fn get_real(&mut self, vr: &[u32], v: &mut [f64]) -> anyhow::Result<()> {
        self.0.get_real(vr, v)
    }
    fn set_real_input_derivatives(&mut self, _: &[u32], _: &[f64]) -> anyhow::Result<()> {
        anyhow::bail!("not supported")
    }
    fn do_step(&mut self, t: f64, h: f64) -> anyhow::Result<()> {
        self.0.do_step(t, h)
    }
    fn save_state(&mut self) -> anyhow::Result<()> {
        anyhow::bail!("not supported")
    }
    fn restore_state(&mut self) -> anyhow::Result<()> {
        anyhow::bail!("not supported")
    }
}

#[test]
fn capabilities_are_checked() {
    let sys = TwoMass::default();
    let make = || -> Vec<Box<dyn Slave>> {
        vec![
            Box::new(Oscillator::new("A", sys.a)),
            Box::new(Plain(Oscillator::new("B", sys.b))),
        ]
    };
    let e = Master::new(
        make(),
        connections(),
        vec![],
        settings(
            Algorithm::Iterative,
            InputMode::Constant,
            AccelerationKind::None,
            0.1,
        ),
    )
    .err()
    .unwrap();
    assert!(
        format!("{e}").contains("B does not support fmi2GetFMUstate"),
        "{e}"
    );
    let mut m = Master::new(
        make(),
        connections(),
        vec![],
        settings(
            Algorithm::Jacobi,
            InputMode::Linear,
            AccelerationKind::None,
            0.1,
        ),
    )
    .unwrap();
    assert!(
        m.warnings()
            .iter()
            .any(|w| w.contains("B cannot interpolate inputs")),
        "{:?}",
        m.warnings()
    );
    // The run goes on with constant inputs for B (set_real_input_derivatives is never called).
    m.run(|_, _, _| Ok(())).unwrap();
}

#[test]
fn gauss_seidel_order_is_topological_and_cycles_are_reported() {
    let sys = TwoMass::default();
    let slaves: Vec<Box<dyn Slave>> = vec![
        Box::new(Oscillator::new("A", sys.a)),
        Box::new(Oscillator::new("B", sys.b)),
    ];
    let m = Master::new(
        slaves,
        connections(),
        vec![],
        settings(
            Algorithm::GaussSeidel,
            InputMode::Constant,
            AccelerationKind::None,
            0.1,
        ),
    )
    .unwrap();
    assert_eq!(m.statistics().order, vec!["A", "B"]);
    assert!(
        m.warnings()
            .iter()
            .any(|w| w.contains("cycle, broken at B → A")),
        "{:?}",
        m.warnings()
    );
    // Acyclic: C → A → B gives that order whatever the declaration order.
    let conns = |a: usize, b: usize| Connection {
        from: (a, vr::X, "x".into()),
        to: (b, vr::F, "F".into()),
        kind: Kind::Real,
    };
    let (o, broken) = cosim::master::topological_order(3, &[conns(2, 0), conns(0, 1)]);
    assert_eq!(o, vec![2, 0, 1]);
    assert!(broken.is_empty());
}

#[test]
fn time_is_t0_plus_n_h() {
    let sys = TwoMass::default();
    let slaves: Vec<Box<dyn Slave>> = vec![
        Box::new(Oscillator::new("A", sys.a)),
        Box::new(Oscillator::new("B", sys.b)),
    ];
    let mut s = settings(
        Algorithm::Jacobi,
        InputMode::Constant,
        AccelerationKind::None,
        0.1,
    );
    s.start = 0.3;
    s.stop = 1.3;
    let mut m = Master::new(slaves, connections(), vec![], s).unwrap();
    let mut times = Vec::new();
    m.run(|_, t, _| {
        times.push(t);
        Ok(())
    })
    .unwrap();
    assert_eq!(times.len(), 11);
    for (n, t) in times.iter().enumerate() {
        assert_eq!(*t, 0.3 + n as f64 * 0.1);
    }
    assert_eq!(cosim::master::step_count(0.0, 1.0, 0.1), 10);
    assert_eq!(cosim::master::step_count(0.0, 1.05, 0.1), 11);
}

#[test]
fn parallel_threads_give_the_sequential_result_bit_for_bit() {
    for alg in [Algorithm::Jacobi, Algorithm::Iterative] {
        let mut seq = settings(alg, InputMode::Linear, AccelerationKind::IqnIls, 1e-2);
        seq.stop = 0.5;
        let mut par = seq.clone();
        par.threads = Some(2);
        let record = || {
            vec![
                (0, vr::X, "A.x".to_string(), Kind::Real),
                (1, vr::X, "B.x".to_string(), Kind::Real),
            ]
        };
        let sys = TwoMass::default();
        let mut rows = Vec::new();
        for s in [seq, par] {
            let slaves: Vec<Box<dyn Slave>> = vec![
                Box::new(Oscillator::new("A", sys.a)),
                Box::new(Oscillator::new("B", sys.b)),
            ];
            let mut m = Master::new(slaves, connections(), record(), s).unwrap();
            let mut out = Vec::new();
            m.run(|_, _, v| {
                out.extend_from_slice(v);
                Ok(())
            })
            .unwrap();
            rows.push((out, m.statistics().parallel));
        }
        assert!(
            !rows[0].1 && rows[1].1,
            "{alg:?}: the second run must use threads"
        );
        assert_eq!(rows[0].0, rows[1].0, "{alg:?}");
    }
}
