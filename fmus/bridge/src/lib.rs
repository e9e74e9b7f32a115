//! # bridge — the viaduct FMU
//!
//! Three (per the layout: `spans`) simply supported box girders on four piers (reference paper
//! §2.3), modelled with 3D Euler–Bernoulli frame elements with consistent mass ([`fe`]),
//! bearings and rigid pier caps ([`model`]), reduced to its modes up to a cut-off frequency and
//! integrated per mode with Newmark-β average acceleration ([`newmark`]).
//!
//! Ports (docs/ports.md; axes x along the track from the start of span 1, z up, y = z × x; SI):
//! - inputs `fastener[i].Fz|Fy|Mx` (N, N, N·m; force on the deck at the track centreline, at
//!   `fastener[i].x` and `track.offset_y|z` from the girder centroid), `girder[n].Fy|Fz|Mx`
//!   (N, N, N·m, nodal wind loads at the girder's centroidal axis at `girder[n].x`),
//!   `pier[p].node[j].Fy` (N, lateral wind load on pier p at height `pier[p].node[j].z`);
//! - outputs `deck[i].uz|uy|rx|vz|vy|wx` (m, m, rad, m/s, m/s, rad/s, the deck at the same
//!   point as the force, through the same shape functions: the work-conjugate displacement),
//!   monitors `pier[p].top.uy|ay` (pier-top node), `span[s].mid.uy|ay|uz|az` (girder axis);
//! - self-description `fastener[i].x`, `girder[n].x` (constants), `pier[p].node[j].z`,
//!   `mode[m].f` (Hz, ascending; 0 beyond the kept modes) and `mode_count`.
//!
//! Displacements are measured from the bridge's equilibrium under its own dead load: the
//! inputs are the loads beyond it. With `static_start` (default) the run starts from the
//! static response to the inputs present at initialization, so a train standing on the bridge
//! at t = 0 does not set it ringing.

// Index loops mirror the matrix formulas of the element and assembly code.
#![allow(clippy::needless_range_loop)]

pub mod fe;
mod kernels;
pub mod model;
pub mod newmark;

use fmi2::{Context, Kind, Model, ModelInfo, Values, Var, VariableTable};
use layout::Layout;
use layout::ports::{
    DECK, DeckMotion, FASTENER, FastenerLoad, GIRDER, GirderLoad, Height, PIER, PIER_NODE,
    PierLoad, Position,
};
use model::{Frame, Modal, ParamVars, Params};
use newmark::ModalState;
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::sync::Arc;

/// How many `mode[m].f` outputs the FMU declares (the kept count depends on parameters, the
/// port list cannot).
pub const MODES_REPORTED: usize = 50;

fmi2::record! {
    /// Monitors at a pier top (`pier[p].top.uy|ay`).
    pub struct PierTop {
        /// Lateral displacement of the pier top
        uy: "m",
        /// Lateral acceleration of the pier top
        ay: "m/s2",
    }
}

fmi2::record! {
    /// Monitors at mid-span on the girder axis (`span[s].mid.uy|ay|uz|az`).
    pub struct SpanMid {
        /// Lateral mid-span displacement (girder axis)
        uy: "m",
        /// Lateral mid-span acceleration (girder axis)
        ay: "m/s2",
        /// Vertical mid-span displacement (girder axis)
        uz: "m",
        /// Vertical mid-span acceleration (girder axis)
        az: "m/s2",
    }
}

/// What the bridge says about the shared ports (layout::ports) it declares.
const FASTENER_IN: FastenerLoad<&str> = FastenerLoad {
    fz: "Vertical force on the deck at fastener i (track centreline)",
    fy: "Lateral force on the deck at fastener i (track centreline)",
    mx: "Roll moment on the deck at fastener i (track centreline)",
};
const GIRDER_IN: GirderLoad<&str> = GirderLoad {
    fy: "Lateral wind load at girder node n (centroidal axis)",
    fz: "Vertical wind load at girder node n (centroidal axis)",
    mx: "Wind moment about the girder axis at node n",
};
const DECK_OUT: DeckMotion<&str> = DeckMotion {
    uz: "Vertical deck displacement at fastener i, track centreline",
    uy: "Lateral deck displacement at fastener i, track centreline",
    rx: "Deck roll at fastener i",
    vz: "Vertical deck velocity at fastener i, track centreline",
    vy: "Lateral deck velocity at fastener i, track centreline",
    wx: "Deck roll rate at fastener i",
};

fmi2::variables! {
    /// The bridge's ports, monitors and self-description for one layout, after its parameters
    /// (`params`, for the dependencies of the pier node heights).
    pub struct Ports(t, layout: &Layout, params: &ParamVars) {
        /// Start from the static response to the inputs present at initialization
        #[fmi(parameter, "static_start", "")]
        pub static_start: bool = true,
        /// Inputs `fastener[i].Fz|Fy|Mx`.
        #[fmi(group)]
        pub fastener_in: Vec<FastenerLoad<Var<f64>>> =
            FASTENER.each(layout, |_, pre| FastenerLoad::inputs(t, pre, &FASTENER_IN)),
        /// Inputs `girder[n].Fy|Fz|Mx`.
        #[fmi(group)]
        pub girder_in: Vec<GirderLoad<Var<f64>>> =
            GIRDER.each(layout, |_, pre| GirderLoad::inputs(t, pre, &GIRDER_IN)),
        /// Inputs `pier[p].node[j].Fy`.
        #[fmi(group)]
        pub pier_in: Vec<Vec<PierLoad<Var<f64>>>> = PIER_NODE.each(layout, |_, _, pre| {
            PierLoad::inputs(t, pre, &PierLoad { fy: "Lateral wind load on pier p at node j" })
        }),
        /// Outputs `deck[i].uz|uy|rx|vz|vy|wx`.
        #[fmi(group)]
        pub deck: Vec<DeckMotion<Var<f64>>> =
            DECK.each(layout, |_, pre| DeckMotion::outputs(t, pre, &DECK_OUT)),
        /// Monitors `pier[p].top.uy|ay`.
        #[fmi(group)]
        pub pier_top: Vec<PierTop<Var<f64>>> =
            PIER.each(layout, |_, pre| PierTop::outputs(t, &format!("{pre}.top"), &PierTop::docs())),
        /// Monitors `span[s].mid.uy|ay|uz|az`.
        #[fmi(group)]
        pub mid: Vec<SpanMid<Var<f64>>> = (1..=layout.spans)
            .map(|s| SpanMid::outputs(t, &format!("span[{s}].mid"), &SpanMid::docs()))
            .collect(),
        /// Constants `fastener[i].x`.
        #[fmi(group)]
        pub fastener_x: Vec<Position<Var<f64>>> = FASTENER.each(layout, |i, pre| {
            let x = Kind::Constant(layout.fastener_x(i));
            Position::declare(t, pre, Position { x }, &Position { x: "x of fastener i" })
        }),
        /// Constants `girder[n].x`.
        #[fmi(group)]
        pub girder_x: Vec<Position<Var<f64>>> = GIRDER.each(layout, |n, pre| {
            let x = Kind::Constant(layout.girder_x(n));
            Position::declare(t, pre, Position { x }, &Position { x: "x of girder load point n" })
        }),
        /// Calculated `pier[p].node[j].z`, each from its pier's height.
        #[fmi(group)]
        pub pier_node_z: Vec<Vec<Height<Var<f64>>>> = PIER_NODE.each(layout, |p, _, pre| {
            let desc = Height { z: "Height of pier load point j above the pier base" };
            let z = Height::declare(t, pre, Height { z: Kind::Calculated }, &desc);
            t.set_initial_dependencies(z.z.vr(), &[params.pier_height[p - 1].vr()]);
            z
        }),
        /// Natural frequency of mode m (ascending; 0 beyond the kept modes)
        #[fmi(calculated, "mode[{m}].f", "Hz", for m in MODES_REPORTED)]
        pub mode_f: Vec<f64>,
        /// Number of modes kept below the cut-off frequency
        #[fmi(calculated, "mode_count", "")]
        pub mode_count: i32,
    }
}

/// Every variable of the bridge, in declaration order.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Vars {
    /// The parameters of [`Params`].
    pub params: ParamVars,
    /// Everything else.
    pub ports: Ports,
}

/// Declares every variable for `layout` and returns the table with the handles.
pub fn declare(layout: &Layout) -> (VariableTable, Vars) {
    let mut t = VariableTable::new();
    let params = ParamVars::declare(&mut t, layout.piers());
    let ports = Ports::declare(&mut t, layout, &params);
    (t, Vars { params, ports })
}

/// What the eigen solution gives, shared read-only between saved FMU states.
#[derive(Debug, Serialize, Deserialize)]
pub struct Built {
    pub params: Params,
    pub modal: Modal,
    /// The fastener rows transposed, mode-major (`[k·rows + i]`), for the outputs.
    #[serde(skip)]
    deck_t: std::sync::OnceLock<Vec<f64>>,
}

impl Built {
    /// Builds the frame model for `layout` and `params` and solves its modes.
    pub fn new(layout: &Layout, params: &Params) -> Result<Built, String> {
        let modal = Frame::new(layout, params)?.modal()?;
        Ok(Built {
            params: params.clone(),
            modal,
            deck_t: Default::default(),
        })
    }

    /// Number of inputs, in the order [`Built::modal_force`] expects: `fastener[i].Fz|Fy|Mx`
    /// for every i, then `girder[n].Fy|Fz|Mx`, then `pier[p].node[j].Fy` (p outer).
    pub fn input_count(&self) -> usize {
        let m = &self.modal;
        m.deck.len() + m.girder.len() + m.pier_load.len()
    }

    /// Modal forces f₀ of the inputs `x` (N, N·m) and their rates from the input derivatives
    /// `d` (per second), in the order of [`Built::input_count`]; zero inputs cost nothing.
    pub fn modal_force(&self, x: &[f64], d: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let nm = self.modal.omega.len();
        let mut f0 = vec![0.0; nm];
        let mut df = vec![0.0; nm];
        let m = &self.modal;
        let rows = m.deck.iter().chain(&m.girder).chain(&m.pier_load);
        kernels::row_sums(rows, x, d, &mut f0, &mut df);
        (f0, df)
    }

    /// Physical outputs of modal state `s`, appended to `out` in port order: per fastener
    /// `deck[i].uz, uy, rx, vz, vy, wx`; per pier `pier[p].top.uy, ay`; per span
    /// `span[s].mid.uy, ay, uz, az` (SI units).
    pub fn outputs(&self, s: &ModalState, out: &mut Vec<f64>) {
        let md = &self.modal;
        let rows = md.deck.len();
        let nm = md.omega.len();
        let t = self.deck_t.get_or_init(|| {
            let mut t = vec![0.0; nm * rows];
            for (i, r) in md.deck.iter().enumerate() {
                for (k, &x) in r.iter().enumerate().take(nm) {
                    t[k * rows + i] = x;
                }
            }
            t
        });
        // Row i · q summed over the modes in order, for all rows at once: the sums of
        // `a.iter().zip(b).map(|(x, y)| x * y).sum()` (from −0.0, mode by mode), vectorised
        // over the rows.
        let (mut uq, mut uv) = (vec![-0.0f64; rows], vec![-0.0f64; rows]);
        kernels::column_sums(t, rows, &s.q, &s.v, &mut uq, &mut uv);
        for i in 0..rows / 3 {
            out.extend_from_slice(&uq[3 * i..3 * i + 3]);
            out.extend_from_slice(&uv[3 * i..3 * i + 3]);
        }
        for r in &md.pier_top_uy {
            out.extend(dots([(r, &s.q), (r, &s.a)]));
        }
        for (ry, rz) in md.mid_uy.iter().zip(&md.mid_uz) {
            out.extend(dots([(ry, &s.q), (ry, &s.a), (rz, &s.q), (rz, &s.a)]));
        }
    }
}

/// N dot products at once, each summed in index order from −0.0 exactly as
/// `a.iter().zip(b).map(|(x, y)| x * y).sum()` does: the same results, but N independent
/// chains of additions in flight instead of one (a dot product of 95 terms is bound by the
/// latency of its additions, not by the multiplications).
fn dots<const N: usize>(pairs: [(&[f64], &[f64]); N]) -> [f64; N] {
    let n = pairs
        .iter()
        .map(|(a, b)| a.len().min(b.len()))
        .min()
        .unwrap_or(0);
    let mut s = [-0.0f64; N];
    for k in 0..n {
        for (sj, (a, b)) in s.iter_mut().zip(&pairs) {
            *sj += a[k] * b[k];
        }
    }
    s
}

/// The FMU's state: modal coordinates plus the shared model.
#[derive(Serialize, Deserialize)]
pub struct Bridge {
    layout: Layout,
    vars: Arc<Vars>,
    built: Option<Arc<Built>>,
    state: ModalState,
    #[serde(skip)]
    memo: ForceMemo,
}

fmi2::clone_by_fields!(Bridge {
    layout,
    vars,
    built,
    state,
    memo
});

/// The inputs of the last step and their modal forces f₀: an iterative master repeats a step
/// with the same input values (those at the communication point) and new derivatives, so f₀
/// is computed once per step. A memo of a pure function, not state: a copy starts empty and a
/// restored state keeps the memo it has.
#[derive(Default)]
struct ForceMemo {
    /// The model the forces were computed with (its address).
    built: usize,
    x: Vec<f64>,
    f0: Vec<f64>,
}

impl Clone for ForceMemo {
    fn clone(&self) -> Self {
        ForceMemo::default()
    }
    fn clone_from(&mut self, _source: &Self) {}
}

impl Bridge {
    /// Modes kept (0 before initialization).
    pub fn modes(&self) -> usize {
        self.built.as_ref().map_or(0, |b| b.modal.omega.len())
    }

    /// Builds the modal model if the parameters changed since the last build.
    fn ensure_built(&mut self, v: &Values, ctx: &mut Context) -> Result<Arc<Built>, String> {
        let p = self.vars.params.read(v);
        if let Some(b) = &self.built
            && b.params == p
        {
            return Ok(b.clone());
        }
        let t0 = std::time::Instant::now();
        let built = Built::new(&self.layout, &p)?;
        let modal = &built.modal;
        ctx.info(&format!(
            "bridge: {} DOFs, {} modes up to {} Hz, eigen solution in {:.3} s",
            modal.dofs,
            modal.omega.len(),
            p.cutoff_frequency,
            t0.elapsed().as_secs_f64()
        ));
        for (m, (w, d)) in modal.omega.iter().zip(&modal.descriptions).enumerate() {
            ctx.info(&format!(
                "mode {:3}: {:9.4} Hz  {d}",
                m + 1,
                w / (2.0 * std::f64::consts::PI)
            ));
        }
        let b = Arc::new(built);
        self.built = Some(b.clone());
        Ok(b)
    }

    fn write_calculated(&self, b: &Built, v: &mut Values) {
        let l = &self.layout;
        let ports = &self.vars.ports;
        for (p, row) in ports.pier_node_z.iter().enumerate() {
            for (j, z) in row.iter().enumerate() {
                v.set(z.z, l.pier_point_z(j + 1, b.params.pier_height[p]));
            }
        }
        for (m, &vr) in ports.mode_f.iter().enumerate() {
            let f = b
                .modal
                .omega
                .get(m)
                .map_or(0.0, |w| w / (2.0 * std::f64::consts::PI));
            v.set(vr, f);
        }
        v.set(ports.mode_count, b.modal.omega.len() as i32);
    }

    /// Input values and their time derivatives, in [`Built::modal_force`] order.
    fn gather_inputs(&self, v: &Values) -> (Vec<f64>, Vec<f64>) {
        let ports = &self.vars.ports;
        let vrs = ports
            .fastener_in
            .iter()
            .flat_map(|f| f.into_array())
            .chain(ports.girder_in.iter().flat_map(|g| g.into_array()))
            .chain(ports.pier_in.iter().flatten().map(|p| p.fy));
        vrs.map(|r| (v.real(r), v.der(r))).unzip()
    }

    fn write_outputs(&self, b: &Built, v: &mut Values) {
        let mut out = Vec::new();
        b.outputs(&self.state, &mut out);
        let ports = &self.vars.ports;
        let vrs = ports
            .deck
            .iter()
            .flat_map(|d| d.into_array())
            .chain(ports.pier_top.iter().flat_map(|p| p.into_array()))
            .chain(ports.mid.iter().flat_map(|m| m.into_array()));
        for (r, x) in vrs.zip(out) {
            v.set(r, x);
        }
    }

    /// The static modal response q = f/ω² to the current inputs (v = a = 0).
    fn static_state(&mut self, b: &Built, v: &Values) {
        let (x, d) = self.gather_inputs(v);
        let (f0, _) = b.modal_force(&x, &d);
        self.state = ModalState::zeros(f0.len());
        for (m, w) in b.modal.omega.iter().enumerate() {
            self.state.q[m] = f0[m] / (w * w);
        }
    }
}

impl Model for Bridge {
    fn info() -> ModelInfo {
        ModelInfo {
            name: "bridge",
            identifier: "bridge",
            description: "Simply supported box-girder viaduct on piers: 3D frame FE, modal reduction, Newmark-beta",
            can_interpolate_inputs: true,
            variable_step: true,
            default_experiment: Some((0.0, 10.0, 1e-3)),
        }
    }

    fn variables(resources: Option<&Path>) -> Result<VariableTable, String> {
        let layout = Layout::from_resources(resources)?;
        Ok(declare(&layout).0)
    }

    fn instantiate(ctx: &mut Context) -> Result<Self, String> {
        let layout = Layout::from_resources(ctx.resources)?;
        let (_, vars) = declare(&layout);
        Ok(Bridge {
            layout,
            vars: Arc::new(vars),
            built: None,
            state: ModalState::default(),
            memo: ForceMemo::default(),
        })
    }

    fn calculate_initial(&mut self, values: &mut Values, ctx: &mut Context) -> Result<(), String> {
        let b = self.ensure_built(values, ctx)?;
        self.write_calculated(&b, values);
        if values.get(self.vars.ports.static_start) {
            self.static_state(&b, values);
        } else {
            self.state = ModalState::zeros(b.modal.omega.len());
        }
        self.write_outputs(&b, values);
        Ok(())
    }

    fn do_step(
        &mut self,
        values: &mut Values,
        _t: f64,
        h: f64,
        ctx: &mut Context,
    ) -> Result<(), String> {
        let b = match &self.built {
            Some(b) => b.clone(),
            None => self.ensure_built(values, ctx)?,
        };
        let (x, d) = self.gather_inputs(values);
        let key = Arc::as_ptr(&b) as usize;
        let (f0, df) = if self.memo.built == key && self.memo.x == x {
            let zero = vec![0.0; x.len()];
            (self.memo.f0.clone(), b.modal_force(&zero, &d).1)
        } else {
            let (f0, df) = b.modal_force(&x, &d);
            self.memo = ForceMemo {
                built: key,
                x,
                f0: f0.clone(),
            };
            (f0, df)
        };
        let p = &b.params;
        newmark::step(
            &mut self.state,
            &b.modal.omega,
            p.damping_ratio,
            &f0,
            &df,
            h,
            p.steps_per_period,
        );
        self.write_outputs(&b, values);
        Ok(())
    }
}
