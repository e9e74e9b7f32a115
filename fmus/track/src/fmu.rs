//! The FMI 2.0 wrapper of the track: ports of docs/ports.md, parameters, and the mapping of
//! inputs over a communication step onto [`crate::rails::Track`].

use crate::irregularity::{GermanSpectrum, Irregularity};
use crate::rails::{
    Basis, DeckForces, DeckMotion, FastenerVars, Loads, RailVars, Track, TrackConfig, WheelLoad,
};
use fmi2::{Context, Kind, Model, ModelInfo, Values, Var, VariableTable};
use layout::Layout;
use layout::ports::{self, DECK, FASTENER, FastenerLoad, Position};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The rails, in the order of the arrays below: L at y = +gauge/2, R at −gauge/2.
const RAILS: [&str; 2] = ["L", "R"];

/// Smallest sub-step of Zhai's method a host may ask for, s (10⁻⁷ s: 10⁴ sub-steps per 1 ms).
pub const MIN_SUBSTEP: f64 = 1e-7;
/// Damping ratio the exact propagation adds to the rail modes above the macro step's Nyquist
/// frequency π/h (the vertical modes above 1 kHz at h = 0.5 ms: wavelengths under 1.4 m, beyond
/// the Euler–Bernoulli rail's range). The communication points cannot resolve them; with only
/// their pads' damping they rang on over the steps after a load change (9 % more rail-head
/// velocity than under Zhai's method, which damps that band numerically), and in one
/// Monte-Carlo case of 40 the coupled iteration diverged in that ringing (docs/track.md).
/// 0.05 is about what Zhai's method adds there at its automatic sub-step (0.03–0.04 at
/// 1.2–1.5 kHz).
const UNRESOLVED_ZETA: f64 = 0.05;

fmi2::variables! {
    /// Handles of the track's parameters and calculated parameters.
    pub struct ParamVars(t) {
        /// `rail.*`.
        #[fmi(group)]
        pub rail: RailVars = RailVars::declare(t),
        /// `fastener.*`.
        #[fmi(group)]
        pub fastener: FastenerVars = FastenerVars::declare(t),
        /// Lateral offset of each rail seat from the track centreline (half gauge, paper Eq. 9)
        #[fmi(parameter, "rail_offset", "m", min > 0.0, max = 5.0)]
        pub rail_offset: f64 = 0.7175,
        /// Sine modes per direction; 0 = one per fastener (shortest half-wavelength = fastener spacing)
        #[fmi(parameter, "modes", "", min = 0, max = 10_000)]
        pub modes: i32 = 0,
        /// Largest sub-step of Zhai's explicit method; 0 = automatic (0.9 x stability limit)
        #[fmi(parameter, "substep", "s", min = 0.0, max = 0.01)]
        pub substep: f64 = 0.0,
        /// Propagate the rails' modal blocks exactly (default; about 6 times faster than Zhai's method, with damping ratio 0.05 added to the rail modes above the macro step's Nyquist frequency: docs/track.md); false: Zhai's explicit method
        #[fmi(parameter, "exact", "")]
        pub exact: bool = true,
        /// Start from static equilibrium under the initial wheel loads and deck position
        #[fmi(parameter, "static_init", "")]
        pub static_init: bool = true,
        /// Wheel speed assumed until two wheel positions are known (paper 4.2: 80 km/h)
        #[fmi(parameter, "speed", "m/s", min = 0.0, max = 150.0)]
        pub speed: f64 = 80.0 / 3.6,
        /// Seed of the irregularity sample (ChaCha20)
        #[fmi(parameter, "seed", "")]
        pub seed: i32 = 1,
        /// 0 none, 1 German low interference (paper 4.2), 2 German high interference
        #[fmi(parameter, "irregularity.spectrum", "", min = 0, max = 2)]
        pub spectrum: i32 = 1,
        /// Amplitude scale of the irregularity (0 switches it off)
        #[fmi(parameter, "irregularity.scale", "1", min = 0.0, max = 100.0)]
        pub scale: f64 = 1.0,
        /// Shortest irregularity wavelength
        #[fmi(parameter, "irregularity.lambda_min", "m", min = 0.01, max = 1000.0)]
        pub lambda_min: f64 = 1.0,
        /// Longest irregularity wavelength
        #[fmi(parameter, "irregularity.lambda_max", "m", min > 0.0, max = 10_000.0)]
        pub lambda_max: f64 = 120.0,
        /// Measured irregularity CSV in resources/ (x, vertical, alignment, cross_level, gauge); overrides the spectrum
        #[fmi(parameter, "irregularity.file", "")]
        pub file: String = String::new(),
        /// Modelled rail length (bridge plus approaches)
        #[fmi(calculated, "track_length", "m")]
        pub length: f64,
        /// Stability limit of the internal sub-step
        #[fmi(calculated, "dt_critical", "s")]
        pub dt_critical: f64,
        /// Bound on the highest natural frequency of the rails on their fasteners
        #[fmi(calculated, "f_max", "Hz")]
        pub f_max: f64,
        /// Sine modes per direction in use
        #[fmi(calculated, "modes_used", "1")]
        pub n_modes: f64,
    }
}

fmi2::record! {
    /// What a wheel puts on one rail: `wheel[k].L|R.P|Q|e`.
    pub struct WheelOnRail {
        /// Normal load of the wheel on the rail, positive pressing down
        p = "P": "N",
        /// Lateral force of the wheel on the rail, +y
        q = "Q": "N",
        /// Lateral offset of the contact point from the rail centreline, +y
        e: "m",
    }
}

fmi2::record! {
    /// The rail head under a wheel: `wheel[k].L|R.z|y|roll|vz|vy|vroll`.
    pub struct RailHead {
        /// Vertical position of the rail head at the contact point, irregularity included
        z: "m",
        /// Lateral position of the rail head, irregularity included
        y: "m",
        /// Roll of the rail (right-handed about x), cross level included
        roll: "rad",
        /// Rate of the vertical rail-head position along the wheel path (d/dt = d/dt at fixed x + v d/dx)
        vz: "m/s",
        /// Rate of the lateral rail-head position along the wheel path
        vy: "m/s",
        /// Rate of the rail roll along the wheel path
        vroll: "rad/s",
    }
}

fmi2::variables! {
    /// Ports of one wheelset `wheel[k]`: its position and loads in, the rail heads out.
    pub struct WheelVars(t, k: usize) {
        /// Position of wheelset {k} along the track
        #[fmi(input, "wheel[{k}].x", "m")]
        pub x: f64 = 0.0,
        /// The loads on rails L and R.
        #[fmi(group)]
        pub on: [WheelOnRail<Var<f64>>; 2] =
            RAILS.map(|s| WheelOnRail::inputs(t, &format!("wheel[{k}].{s}"), &WheelOnRail::docs())),
        /// The rail heads L and R: the vertical ones depend on where the wheel is and on its
        /// contact offset, the others on where it is.
        #[fmi(group)]
        pub head: [RailHead<Var<f64>>; 2] = [0, 1].map(|r| {
            let at = || Kind::Output(vec![x.vr()]);
            let with_e = || Kind::Output(vec![x.vr(), on[r].e.vr()]);
            let kind = RailHead { z: with_e(), y: at(), roll: at(), vz: with_e(), vy: at(), vroll: at() };
            RailHead::declare(t, &format!("wheel[{k}].{}", RAILS[r]), kind, &RailHead::docs())
        }),
    }
}

/// What the track says about the deck ports it reads.
const DECK_IN: ports::DeckMotion<&str> = ports::DeckMotion {
    uz: "Vertical displacement of the deck at fastener i, track centreline, rail-seat level",
    uy: "Lateral displacement of the deck at fastener i, track centreline, rail-seat level",
    rx: "Roll of the deck at fastener i (right-handed about x)",
    vz: "Vertical velocity of the deck at fastener i",
    vy: "Lateral velocity of the deck at fastener i",
    wx: "Roll rate of the deck at fastener i",
};
/// ... and about the fastener forces it puts on the deck.
const FASTENER_OUT: FastenerLoad<&str> = FastenerLoad {
    fz: "Vertical force of both rails' fasteners on the deck at the track centreline",
    fy: "Lateral force of both rails' fasteners on the deck",
    mx: "Moment about x of both rails' fasteners on the deck about the track centreline at rail-seat level",
};

fmi2::variables! {
    /// Ports of one bridge fastener i: the deck motion in, the fastener forces out (each
    /// depending on the deck motion it acts against), and where it sits.
    pub struct FastenerPorts(t, layout: &Layout, i: usize) {
        /// `deck[i].uz|uy|rx|vz|vy|wx`.
        #[fmi(group)]
        pub deck: ports::DeckMotion<Var<f64>> =
            ports::DeckMotion::inputs(t, &DECK.prefix(i), &DECK_IN),
        /// `fastener[i].Fz|Fy|Mx`.
        #[fmi(group)]
        pub out: FastenerLoad<Var<f64>> = {
            let d = &deck;
            let vertical = || Kind::Output(vec![d.uz.vr(), d.rx.vr(), d.vz.vr(), d.wx.vr()]);
            let kind = FastenerLoad {
                fz: vertical(),
                fy: Kind::Output(vec![d.uy.vr(), d.vy.vr()]),
                mx: vertical(),
            };
            FastenerLoad::declare(t, &FASTENER.prefix(i), kind, &FASTENER_OUT)
        },
        /// `fastener[i].x`.
        #[fmi(group)]
        pub x: Position<Var<f64>> = Position::declare(
            t,
            &FASTENER.prefix(i),
            Position { x: Kind::Constant(layout.fastener_x(i)) },
            &Position { x: "Position of fastener i along the track" },
        ),
    }
}

fmi2::variables! {
    /// Every variable of the track FMU for a layout (docs/track.md lists them).
    pub struct Ports(t, layout: &Layout) {
        /// Parameters.
        #[fmi(group)]
        pub p: ParamVars = ParamVars::declare(t),
        /// Wheelsets 1..=layout.wheelsets().
        #[fmi(group)]
        pub wheels: Vec<WheelVars> = (1..=layout.wheelsets()).map(|k| WheelVars::declare(t, k)).collect(),
        /// Fasteners 1..=layout.fasteners().
        #[fmi(group)]
        pub fasteners: Vec<FastenerPorts> =
            FASTENER.each(layout, |i, _| FastenerPorts::declare(t, layout, i)),
    }
}

/// The track FMU: the rails, the irregularity and what a step needs from the last one.
#[derive(Serialize, Deserialize)]
pub struct TrackFmu {
    layout: Layout,
    resources: Option<PathBuf>,
    ports: Ports,
    track: Option<Track>,
    irregularity: Arc<Irregularity>,
    substep: Option<f64>,
    /// Exact propagation of the modal blocks instead of Zhai's method.
    exact: bool,
    speed: f64,
    /// Time and wheel positions at the previous communication point (speed estimate).
    previous: Option<(f64, Vec<f64>)>,
    loads: Loads,
    deck: DeckForces,
    /// What the last initialization built from the parameters, kept while they stay the same:
    /// in initialization mode every get after a set re-initializes (the initial coupling takes
    /// tens of rounds), and the irregularity's spectral sampling and the basis do not depend on
    /// the inputs.
    #[serde(skip)]
    built: Option<Built>,
    #[serde(skip)]
    deck_in: DeckInputs,
}

/// The deck inputs of a step, read from the values once: the loads are sampled at three
/// times per interval of the step.
#[derive(Default)]
struct DeckInputs {
    /// Per bridge fastener: the values of (u_z, u_y, r_x, v_z, v_y, ω_x) and their
    /// derivatives.
    real: Vec<[f64; 6]>,
    der: Vec<[f64; 6]>,
}

/// A buffer, read anew at every use: a copy of a state need not carry it.
impl Clone for DeckInputs {
    fn clone(&self) -> Self {
        DeckInputs::default()
    }
    fn clone_from(&mut self, _: &Self) {}
}

impl DeckInputs {
    fn read(&mut self, ports: &Ports, v: &Values) {
        let n = ports.fasteners.len();
        self.real.resize(n, [0.0; 6]);
        self.der.resize(n, [0.0; 6]);
        for ((f, r), d) in ports
            .fasteners
            .iter()
            .zip(&mut self.real)
            .zip(&mut self.der)
        {
            let p = f.deck;
            for (c, x) in [p.uz, p.uy, p.rx, p.vz, p.vy, p.wx].into_iter().enumerate() {
                r[c] = v.real(x);
                d[c] = v.der(x);
            }
        }
    }
}

fmi2::clone_by_fields!(TrackFmu {
    layout,
    resources,
    ports,
    track,
    irregularity,
    substep,
    exact,
    speed,
    previous,
    loads,
    deck,
    built,
    deck_in,
});

/// The parameter-dependent parts of an initialization and what they were built from.
#[derive(Clone)]
struct Built {
    cfg: TrackConfig,
    basis: Arc<Basis>,
    irregularity_key: IrregularityKey,
    irregularity: Arc<Irregularity>,
}

/// Everything the irregularity sample depends on.
#[derive(Clone, PartialEq)]
enum IrregularityKey {
    File(PathBuf, f64),
    German(i32, [f64; 3], u64, [f64; 2]),
    None,
}

/// Declares every variable of the track FMU for a layout and returns the table with the
/// handles.
pub fn declare(l: &Layout) -> (VariableTable, Ports) {
    let mut t = VariableTable::new();
    let ports = Ports::declare(&mut t, l);
    (t, ports)
}

/// Declares every variable of the track FMU for a layout (see docs/track.md for the list).
pub fn variable_table(l: &Layout) -> VariableTable {
    declare(l).0
}

impl TrackFmu {
    /// A model for `layout` with the ports of `table` (no parameters read yet); `table` must
    /// be this layout's ([`variable_table`]).
    pub fn new(
        layout: Layout,
        table: &VariableTable,
        resources: Option<&Path>,
    ) -> Result<Self, String> {
        let (own, ports) = declare(&layout);
        if own != *table {
            return Err("the variable table is not the track's for this layout".into());
        }
        let n = layout.fasteners();
        Ok(TrackFmu {
            resources: resources.map(Path::to_path_buf),
            ports,
            track: None,
            irregularity: Arc::new(Irregularity::none()),
            substep: None,
            exact: false,
            speed: 0.0,
            previous: None,
            loads: Loads {
                deck: DeckMotion::zero(n),
                wheels: vec![WheelLoad::default(); layout.wheelsets()],
            },
            deck: DeckForces::default(),
            built: None,
            deck_in: DeckInputs::default(),
            layout,
        })
    }

    /// The rails (after initialization).
    pub fn track(&self) -> Option<&Track> {
        self.track.as_ref()
    }

    /// Builds the rails and the irregularity from the parameters, solves the initial static
    /// equilibrium if asked, and writes calculated parameters and outputs at the start time.
    /// Returns informative messages for the log.
    pub fn initialize(&mut self, v: &mut Values) -> Result<Vec<String>, String> {
        let p = self.ports.p.clone();
        let modes = v.get(p.modes);
        if modes < 0 {
            return Err(format!("modes = {modes} must be 0 (automatic) or positive"));
        }
        let mut cfg = TrackConfig::from_layout(&self.layout, modes as usize);
        cfg.rail = p.rail.read(v);
        cfg.fastener = p.fastener.read(v);
        cfg.rail_offset = v.get(p.rail_offset);
        let basis = match &self.built {
            Some(b) if b.cfg == cfg => b.basis.clone(),
            _ => Arc::new(Basis::new(cfg)?),
        };
        let sub = v.get(p.substep);
        // 0 or >= MIN_SUBSTEP: a range cannot say "0 or at least", and a tinier sub-step would
        // take ~h/sub sub-steps per step (the declared range gives [0, 0.01] s).
        if !(sub == 0.0 || sub >= MIN_SUBSTEP) {
            return Err(format!(
                "substep = {sub} s must be 0 (automatic) or at least {MIN_SUBSTEP} s"
            ));
        }
        if sub > basis.dt_critical {
            return Err(format!(
                "substep = {sub:.3e} s exceeds the stability limit {:.3e} s of the {} modes per \
                 direction (highest frequency {:.0} Hz); lower it or set 0 for automatic sub-steps",
                basis.dt_critical,
                basis.n_modes(),
                basis.omega_max / (2.0 * std::f64::consts::PI)
            ));
        }
        self.substep = (sub > 0.0).then_some(sub);
        self.exact = v.get(p.exact);
        if self.exact && sub > 0.0 {
            return Err(format!(
                "substep = {sub} applies to Zhai's method: set exact = false to use it (the default exact = true has no sub-step; leave substep 0)"
            ));
        }
        self.speed = v.get(p.speed);
        let mut msgs = vec![format!(
            "track: {} fasteners per rail over {:.1} m, {} modes per direction, highest frequency \
             {:.0} Hz, sub-step limit {:.3e} s",
            cfg.n_fasteners(),
            cfg.length(),
            basis.n_modes(),
            basis.omega_max / (2.0 * std::f64::consts::PI),
            basis.dt_critical
        )];
        // Irregularity over the rails plus a margin for wheels just off the modelled track.
        let (xa, xb) = (cfg.x_start() - 10.0, cfg.x_start() + cfg.length() + 10.0);
        let file = v.get(p.file);
        let scale = v.get(p.scale);
        let key = if !file.is_empty() {
            let path = match &self.resources {
                Some(d) => d.join(&file),
                None => PathBuf::from(&file),
            };
            IrregularityKey::File(path, scale)
        } else if scale != 0.0 && v.get(p.spectrum) != 0 {
            IrregularityKey::German(
                v.get(p.spectrum),
                [scale, v.get(p.lambda_min), v.get(p.lambda_max)],
                v.get(p.seed) as u32 as u64,
                [xa, xb],
            )
        } else {
            // Spectrum 0, or scale 0 with a valid spectrum (an invalid one is still refused).
            match v.get(p.spectrum) {
                0..=2 => IrregularityKey::None,
                _ => IrregularityKey::German(v.get(p.spectrum), [0.0; 3], 0, [0.0; 2]),
            }
        };
        let cached = match &self.built {
            Some(b) if b.irregularity_key == key => Some(b.irregularity.clone()),
            _ => None,
        };
        let irr = if let Some(irr) = cached {
            if let IrregularityKey::File(path, _) = &key {
                msgs.push(format!(
                    "track: measured irregularity from {}",
                    path.display()
                ));
            }
            irr
        } else if let IrregularityKey::File(path, _) = &key {
            msgs.push(format!(
                "track: measured irregularity from {}",
                path.display()
            ));
            Arc::new(Irregularity::from_csv(path, scale)?)
        } else {
            let spec = match v.get(p.spectrum) {
                0 => None,
                1 => Some(GermanSpectrum::low()),
                2 => Some(GermanSpectrum::high()),
                s => {
                    return Err(format!(
                        "irregularity.spectrum = {s}: use 0 (none), 1 (German low interference) or 2 (German high interference)"
                    ));
                }
            };
            Arc::new(match spec {
                Some(s) if scale != 0.0 => {
                    let seed = v.get(p.seed) as u32 as u64;
                    Irregularity::german(
                        &s,
                        v.get(p.lambda_min),
                        v.get(p.lambda_max),
                        scale,
                        seed,
                        xa,
                        xb,
                    )?
                }
                _ => Irregularity::none(),
            })
        };
        self.irregularity = irr.clone();
        self.built = Some(Built {
            cfg,
            basis: basis.clone(),
            irregularity_key: key,
            irregularity: irr,
        });
        let mut track = Track::new(basis.clone());
        track.unresolved_zeta = UNRESOLVED_ZETA;
        self.deck_in.read(&self.ports, v);
        read_loads(&self.ports, v, &self.deck_in, 0.0, None, &mut self.loads);
        if v.get(p.static_init) {
            let it = track.solve_static(&self.loads)?;
            msgs.push(format!("track: static equilibrium in {it} CG iterations"));
        }
        track.deck_forces(&self.loads, &mut self.deck);
        self.track = Some(track);
        self.previous = None;
        v.set(p.length, cfg.length());
        v.set(p.dt_critical, basis.dt_critical);
        v.set(p.f_max, basis.omega_max / (2.0 * std::f64::consts::PI));
        v.set(p.n_modes, basis.n_modes() as f64);
        let rates = self.wheel_rates(v, None);
        self.write_outputs(v, 0.0, &rates);
        Ok(msgs)
    }

    /// Wheel speeds over the coming step: the host's input derivative, else the finite
    /// difference since the previous communication point, else the `speed` parameter.
    fn wheel_rates(&self, v: &Values, t: Option<f64>) -> Vec<f64> {
        self.ports
            .wheels
            .iter()
            .enumerate()
            .map(|(k, w)| {
                let d = v.der(w.x);
                if d != 0.0 {
                    return d;
                }
                match (&self.previous, t) {
                    (Some((tp, xs)), Some(t)) if t > *tp => (v.real(w.x) - xs[k]) / (t - tp),
                    _ => self.speed,
                }
            })
            .collect()
    }

    /// Fills `self.loads` with the inputs at τ after the start of the step: positions
    /// extrapolated with their rates (deck displacement with the deck velocity input unless
    /// the host gave a derivative), forces with the host's derivatives if any.
    fn write_outputs(&mut self, v: &mut Values, tau: f64, rates: &[f64]) {
        let track = self.track.as_mut().expect("initialized");
        for (k, w) in self.ports.wheels.iter().enumerate() {
            let x = v.real(w.x) + rates[k] * tau;
            let irr = self.irregularity.rails(x, rates[k]);
            let e = [0, 1].map(|r| v.real_at(w.on[r].e, tau));
            let heads = track.heads_at(x, e, rates[k]);
            for (r, h) in heads.iter().enumerate() {
                let o = RailHead {
                    z: h.z + irr.z[r],
                    y: h.y + irr.y[r],
                    roll: h.roll + irr.roll,
                    vz: h.vz + irr.vz[r],
                    vy: h.vy + irr.vy[r],
                    vroll: h.vroll + irr.vroll,
                };
                w.head[r].write(v, &o);
            }
        }
        for (i, f) in self.ports.fasteners.iter().enumerate() {
            let d = &self.deck;
            let out = FastenerLoad {
                fz: d.fz[i],
                fy: d.fy[i],
                mx: d.mx[i],
            };
            f.out.write(v, &out);
        }
    }

    /// Advances from t to t + h with the inputs in `v`; writes the outputs at t + h.
    /// Returns the number of internal sub-steps (intervals of the exact propagation).
    pub fn step(&mut self, v: &mut Values, t: f64, h: f64) -> Result<usize, String> {
        let rates = self.wheel_rates(v, Some(t));
        // Off the modelled rail a wheel's load would be dropped and the rail under it would be
        // the pinned end of the sine modes: say so instead of returning such numbers.
        if let Some(track) = &self.track {
            let cfg = &track.basis.cfg;
            let (xa, xb) = (cfg.x_start(), cfg.x_start() + cfg.length());
            for (k, w) in self.ports.wheels.iter().enumerate() {
                let x = v.real(w.x) + rates[k] * h;
                // A wheel parked off the rail without load (a test rig's unused wheelset) is
                // fine: nothing is dropped.
                let loaded = (0..2).any(|r| v.real(w.on[r].p) != 0.0 || v.real(w.on[r].q) != 0.0);
                if loaded && !(x > xa && x < xb) {
                    // A train reaching the end crosses it by at most one step's travel; a wheel
                    // well beyond that is a bad input (a diverging vehicle).
                    let reach = 1.0 + 2.0 * (rates[k] * h).abs();
                    let hint = if x < xa - reach || x > xb + reach {
                        "far beyond the end: the wheel position input is wrong (a diverging vehicle?)"
                    } else {
                        "stop the run earlier or lengthen the approaches (layout approach_length)"
                    };
                    return Err(format!(
                        "wheel[{}] reaches x = {x:.2} m by t = {:.4} s, off the modelled rail ({xa:.1} to {xb:.1} m): {hint}",
                        k + 1,
                        t + h
                    ));
                }
            }
        }
        let mut track = self.track.take().ok_or("the track is not initialized")?;
        let mut loads = std::mem::take(&mut self.loads);
        let mut deck = std::mem::take(&mut self.deck);
        self.deck_in.read(&self.ports, v);
        let res = {
            let (ports, deck_in) = (&self.ports, &self.deck_in);
            let vals: &Values = v;
            let mut at =
                |tau: f64, l: &mut Loads| read_loads(ports, vals, deck_in, tau, Some(&rates), l);
            if self.exact {
                track.advance_exact(h, &mut at, &mut loads, &mut deck)
            } else {
                track.advance(h, self.substep, &mut at, &mut loads, &mut deck)
            }
        };
        self.track = Some(track);
        self.loads = loads;
        self.deck = deck;
        let n = res?;
        self.write_outputs(v, h, &rates);
        self.previous = Some((t, self.ports.wheels.iter().map(|w| v.real(w.x)).collect()));
        Ok(n)
    }
}

impl Model for TrackFmu {
    fn info() -> ModelInfo {
        ModelInfo {
            name: "track",
            identifier: "track",
            description: "Left and right rails (vertical, lateral, torsion) by sine modes on discrete fasteners, German-spectrum irregularities",
            can_interpolate_inputs: true,
            variable_step: true,
            default_experiment: Some((0.0, 10.0, 1e-3)),
        }
    }

    fn variables(resources: Option<&Path>) -> Result<VariableTable, String> {
        Ok(variable_table(&Layout::from_resources(resources)?))
    }

    fn instantiate(ctx: &mut Context) -> Result<Self, String> {
        let layout = Layout::from_resources(ctx.resources)?;
        TrackFmu::new(layout, ctx.table, ctx.resources)
    }

    fn calculate_initial(&mut self, values: &mut Values, _ctx: &mut Context) -> Result<(), String> {
        self.initialize(values).map(|_| ())
    }

    fn exit_initialization(
        &mut self,
        values: &mut Values,
        ctx: &mut Context,
    ) -> Result<(), String> {
        for m in self.initialize(values)? {
            ctx.info(&m);
        }
        Ok(())
    }

    fn do_step(
        &mut self,
        values: &mut Values,
        t: f64,
        h: f64,
        _ctx: &mut Context,
    ) -> Result<(), String> {
        self.step(values, t, h).map(|_| ())
    }
}

/// Fills `loads` with the inputs at τ after the start of the step: positions extrapolated
/// with their rates (deck displacement with the deck velocity input unless the host gave a
/// derivative, plus ½·(derivative of the velocity input)·τ² when the host gave one), forces
/// with the host's derivatives if any.
fn read_loads(
    ports: &Ports,
    v: &Values,
    deck: &DeckInputs,
    tau: f64,
    rates: Option<&[f64]>,
    loads: &mut Loads,
) {
    let dm = &mut loads.deck;
    for (i, (r, d)) in deck.real.iter().zip(&deck.der).enumerate() {
        // Second order when the host gives the deck acceleration as the velocity's
        // derivative: the pads are stiff, so ½·a·τ² matters against their small compression.
        // Displacement c with its velocity c + 3.
        let disp = |c: usize| {
            let rate = if d[c] != 0.0 { d[c] } else { r[c + 3] };
            r[c] + rate * tau + 0.5 * d[c + 3] * tau * tau
        };
        dm.uz[i] = disp(0);
        dm.uy[i] = disp(1);
        dm.rx[i] = disp(2);
        dm.vz[i] = r[3] + d[3] * tau;
        dm.vy[i] = r[4] + d[4] * tau;
        dm.wx[i] = r[5] + d[5] * tau;
    }
    for (k, w) in ports.wheels.iter().enumerate() {
        let wl = &mut loads.wheels[k];
        wl.x = v.real(w.x) + rates.map_or(0.0, |r| r[k]) * tau;
        for r in 0..2 {
            wl.p[r] = v.real_at(w.on[r].p, tau);
            wl.q[r] = v.real_at(w.on[r].q, tau);
            wl.e[r] = v.real_at(w.on[r].e, tau);
        }
    }
}
