//! The exact propagation of the modal blocks (`Track::advance_exact`, the FMU's default) against
//! closed forms and against Zhai's explicit method as its sub-step shrinks.

use std::sync::Arc;
use track::rails::*;

/// 70 fasteners per rail (50 on the bridge), with `modes` modes (0: one per fastener).
fn short(modes: usize) -> TrackConfig {
    let cfg = TrackConfig::from_layout(&layout::Layout::default(), 0);
    TrackConfig {
        n_bridge: 50,
        n_approach: 10,
        modes: if modes == 0 { 70 } else { modes },
        ..cfg
    }
}

fn lcg(seed: u64) -> impl FnMut() -> f64 {
    let mut s = seed;
    move || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((s >> 11) as f64 / (1u64 << 53) as f64) - 0.5
    }
}

/// A rough state, two wheelsets rolling at 22 m/s with loads that change in time, and the deck
/// moving as a quadratic in time under the bridge fasteners.
/// (`rough` false: from rest).
fn scenario(cfg: TrackConfig, rough: bool) -> (Track, Loads) {
    let mut t = Track::new(Arc::new(Basis::new(cfg).unwrap()));
    if rough {
        let mut rnd = lcg(3);
        t.q.iter_mut().for_each(|q| *q = 1e-6 * rnd());
        t.v.iter_mut().for_each(|v| *v = 1e-3 * rnd());
    }
    let l = Loads {
        deck: DeckMotion::zero(cfg.n_bridge),
        wheels: vec![WheelLoad::default(); 2],
    };
    (t, l)
}

fn loads_at(t0: f64) -> impl FnMut(f64, &mut Loads) {
    move |tau: f64, l: &mut Loads| {
        let t = t0 + tau;
        for (k, w) in l.wheels.iter_mut().enumerate() {
            w.x = 10.0 + 2.5 * k as f64 + 22.0 * t;
            w.p = [6e4 + 2e6 * t, 5.5e4 - 1e6 * t];
            w.q = [8e3 - 3e5 * t, -4e3];
            w.e = [0.01 + 0.5 * t, -0.005];
        }
        let n = l.deck.uz.len();
        for i in 0..n {
            let s = (i as f64 * 0.3).sin();
            l.deck.uz[i] = 1e-3 * s * (1.0 + 20.0 * t + 400.0 * t * t);
            l.deck.vz[i] = 1e-3 * s * (20.0 + 800.0 * t);
            l.deck.uy[i] = -5e-4 * s * (1.0 + 10.0 * t * t);
            l.deck.vy[i] = -5e-4 * s * 20.0 * t;
            l.deck.rx[i] = 2e-4 * s * (1.0 - 30.0 * t);
            l.deck.wx[i] = -2e-4 * s * 30.0;
        }
    }
}

/// Runs `steps` macro steps of `h`; `sub` = None: exact propagation, Some(dt): Zhai at dt.
fn run(
    cfg: TrackConfig,
    rough: bool,
    h: f64,
    steps: usize,
    sub: Option<f64>,
) -> (Vec<f64>, Vec<f64>, DeckForces) {
    let (mut t, mut l) = scenario(cfg, rough);
    let mut deck = DeckForces::default();
    for s in 0..steps {
        let mut at = loads_at(s as f64 * h);
        match sub {
            None => t.advance_exact(h, &mut at, &mut l, &mut deck).map(|_| ()),
            Some(dt) => t
                .advance(h, Some(dt), &mut at, &mut l, &mut deck)
                .map(|_| ()),
        }
        .unwrap();
    }
    (t.q.clone(), t.v.clone(), deck)
}

fn rel(a: &[f64], b: &[f64]) -> f64 {
    let scale = b.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    a.iter()
        .zip(b)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
        / scale
}

#[test]
fn zhai_converges_to_the_exact_propagation_at_second_order() {
    // The same loaded, rough, moving-deck scenario over 5 ms: Zhai's method at shrinking
    // fractions of its stability limit against the exact propagation. Zhai is second order, so
    // its distance to the exact answer must fall by about 4 per halving, and the exact answer
    // must be where it goes. With aliased modes (2N_f + 5) the rank-one coupling within a bin
    // puts Zhai's explicit damping out of its asymptotic range until about Δt_crit/8 (at 0.9 of
    // the limit its velocities are 4 % off); with one mode per fastener, from Δt_crit/2.
    for (modes, fractions) in [
        (0, [0.45, 0.225, 0.1125]),
        (2 * 70 + 5, [0.1125, 0.05625, 0.028125]),
    ] {
        let cfg = short(modes);
        let crit = Basis::new(cfg).unwrap().dt_critical;
        let (h, steps) = (5e-4, 10);
        let (q, v, deck) = run(cfg, true, h, steps, None);
        let mut errs = Vec::new();
        for f in fractions {
            let (qz, vz, dz) = run(cfg, true, h, steps, Some(f * crit));
            let e = [
                rel(&qz, &q),
                rel(&vz, &v),
                rel(&dz.fz, &deck.fz),
                rel(&dz.mx, &deck.mx),
            ];
            eprintln!(
                "modes {}: Zhai at {f} Δt_crit vs exact: q {:.3e}, v {:.3e}, Fz {:.3e}, Mx {:.3e}",
                cfg.modes, e[0], e[1], e[2], e[3]
            );
            errs.push(e);
        }
        for w in errs.windows(2) {
            for (c, (a, b)) in w[0].iter().zip(&w[1]).enumerate() {
                let ratio = a / b;
                assert!(
                    (3.3..4.7).contains(&ratio),
                    "ratio {ratio} in column {c}: {errs:?}"
                );
            }
        }
        assert!(errs[2].iter().all(|e| *e < 1e-3), "{errs:?}");
    }
}

#[test]
fn the_exact_propagation_does_not_depend_on_its_interval() {
    // Half the macro step, twice as many steps, from rest: the same answer up to the quadratic
    // sampling of the forcing (the sines of the moving wheels' positions are the only
    // non-polynomial inputs here).
    let cfg = short(0);
    // At 22 m/s the top mode's phase turns by 0.115 rad in 1 ms: two intervals of 0.5 ms,
    // against four steps of 0.25 ms in one interval each.
    let (q1, v1, d1) = run(cfg, false, 1e-3, 1, None);
    let (q2, v2, d2) = run(cfg, false, 2.5e-4, 4, None);
    let e = [rel(&q2, &q1), rel(&v2, &v1), rel(&d2.fz, &d1.fz)];
    eprintln!(
        "intervals of 0.5 ms vs 0.25 ms: q {:.2e}, v {:.2e}, Fz {:.2e}",
        e[0], e[1], e[2]
    );
    assert!(e.iter().all(|x| *x < 1e-6), "{e:?}");
}

#[test]
fn undamped_free_rails_keep_their_energy_exactly() {
    // Aliased modes (2N_f + 5), so the fasteners couple modes within a bin; no damping, no
    // load: the propagation is an exact rotation in each block, whatever the step (here 1 ms,
    // 9.5 times Zhai's stability limit).
    let mut cfg = short(2 * 70 + 5);
    cfg.rail.zeta = 0.0;
    cfg.fastener.cv = 0.0;
    cfg.fastener.ch = 0.0;
    let mut t = Track::new(Arc::new(Basis::new(cfg).unwrap()));
    let nm = t.basis.n_modes();
    let mut rnd = lcg(5);
    for i in 0..6 {
        for k in 0..nm {
            t.v[i * nm + k] = 1e-3 * rnd();
            t.q[i * nm + k] = 1e-6 * rnd();
        }
    }
    let mut l = Loads {
        deck: DeckMotion::zero(cfg.n_bridge),
        wheels: vec![],
    };
    let mut deck = DeckForces::default();
    let e0 = t.energy();
    let h = 1e-3;
    assert!(h > 9.0 * t.basis.dt_critical);
    let mut worst = 0.0f64;
    for _ in 0..2000 {
        t.advance_exact(h, &mut |_, _| {}, &mut l, &mut deck)
            .unwrap();
        worst = worst.max((t.energy() / e0 - 1.0).abs());
    }
    eprintln!("undamped, 2000 steps of 1 ms: largest relative energy error {worst:.2e}");
    assert!(worst < 1e-10);
}

#[test]
fn one_mode_vibrates_at_its_exact_frequency_and_decay() {
    // One mode per fastener: vertical mode 7 is a block of its own, with
    // ω² = ω_k² + k_v/(m s) and damping 2ζω_k + c_v/(m s). Its free motion after 30 steps of
    // 1 ms must be the closed form to rounding.
    let cfg = short(0);
    let mut t = Track::new(Arc::new(Basis::new(cfg).unwrap()));
    let k = 7;
    let w0 = t.basis.omega2(0)[k - 1];
    let (m, s) = (cfg.rail.mass, cfg.spacing);
    let w2 = w0 + cfg.fastener.kv / (m * s);
    let c = 2.0 * cfg.rail.zeta * w0.sqrt() + cfg.fastener.cv / (m * s);
    let (q0, v0) = (1e-4, 0.0);
    t.q[k - 1] = q0;
    let mut l = Loads {
        deck: DeckMotion::zero(cfg.n_bridge),
        wheels: vec![],
    };
    let mut deck = DeckForces::default();
    let (h, n) = (1e-3, 30);
    for _ in 0..n {
        t.advance_exact(h, &mut |_, _| {}, &mut l, &mut deck)
            .unwrap();
    }
    let tt = h * n as f64;
    let zeta_w = 0.5 * c;
    let wd = (w2 - zeta_w * zeta_w).sqrt();
    let exact =
        (-zeta_w * tt).exp() * (q0 * (wd * tt).cos() + (v0 + zeta_w * q0) / wd * (wd * tt).sin());
    eprintln!(
        "mode {k}: q = {:.12e}, closed form {exact:.12e}",
        t.q[k - 1]
    );
    assert!((t.q[k - 1] - exact).abs() < 1e-12 * q0);
    let nm = t.basis.n_modes();
    assert!(
        t.q.iter()
            .enumerate()
            .all(|(i, x)| i == k - 1 || x.abs() < 1e-20 * (nm as f64))
    );
}

/// Free vibration of vertical mode `k` alone (one mode per fastener) over `n` steps of 1 ms
/// with `unresolved_zeta` set: (q, closed form with damping `extra`·2ω added to the mode).
fn free_mode(k: usize, n: usize, unresolved_zeta: f64, extra: f64) -> (f64, f64) {
    let cfg = short(0);
    let mut t = Track::new(Arc::new(Basis::new(cfg).unwrap()));
    t.unresolved_zeta = unresolved_zeta;
    let w0 = t.basis.omega2(0)[k - 1];
    let (m, s) = (cfg.rail.mass, cfg.spacing);
    let w2 = w0 + cfg.fastener.kv / (m * s);
    let c = 2.0 * cfg.rail.zeta * w0.sqrt() + cfg.fastener.cv / (m * s) + 2.0 * extra * w2.sqrt();
    let q0 = 1e-4;
    t.q[k - 1] = q0;
    let mut l = Loads {
        deck: DeckMotion::zero(cfg.n_bridge),
        wheels: vec![],
    };
    let mut deck = DeckForces::default();
    let h = 1e-3;
    for _ in 0..n {
        t.advance_exact(h, &mut |_, _| {}, &mut l, &mut deck)
            .unwrap();
    }
    let tt = h * n as f64;
    let zeta_w = 0.5 * c;
    let wd = (w2 - zeta_w * zeta_w).sqrt();
    let exact = (-zeta_w * tt).exp() * q0 * ((wd * tt).cos() + zeta_w / wd * (wd * tt).sin());
    (t.q[k - 1], exact)
}

#[test]
fn unresolved_damping_acts_only_above_the_macro_steps_nyquist_frequency() {
    // At h = 1 ms the cutoff is π/h = 3142 rad/s. Mode 7 (1287 rad/s on its pads) is below:
    // unchanged. Mode 60 (6763 rad/s) is above: it decays with ζ = 0.05 more, exactly.
    let (q, plain) = free_mode(7, 3, 0.05, 0.0);
    eprintln!("mode 7: q = {q:.12e}, closed form without added damping {plain:.12e}");
    assert!((q - plain).abs() < 1e-12 * 1e-4);
    let (q, damped) = free_mode(60, 3, 0.05, 0.05);
    let (q0, undamped) = free_mode(60, 3, 0.0, 0.0);
    eprintln!(
        "mode 60: q = {q:.6e}, closed form with ζ + 0.05 {damped:.6e}; plain exact {q0:.6e} (closed form {undamped:.6e})"
    );
    assert!((q - damped).abs() < 1e-12 * 1e-4);
    assert!((q0 - undamped).abs() < 1e-12 * 1e-4);
    // The added damping is visible: the two closed forms differ by far more than the tolerance.
    assert!((damped - undamped).abs() > 1e-3 * 1e-4);
}
