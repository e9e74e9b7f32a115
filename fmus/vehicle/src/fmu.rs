//! The FMI 2.0 Co-Simulation wrapper: ports of DESIGN.md §4, parameters, initialization at
//! static equilibrium and the macro step.

use crate::car::{CAR, Car, Inputs, RailInput, bogie, ws};
use crate::params::{PARAMS, VehicleParams};
use crate::sim::Sim;
use fmi2::{Context, Model, ModelInfo, Value, Values, VariableTable, Vr};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The default parameter set (see docs/vehicle.md for why it is not `paper`).
pub const DEFAULT_SET: &str = "b-type";
/// Default nominal speed: 80 km/h (paper §4.2), m/s.
pub const DEFAULT_SPEED: f64 = 80.0 / 3.6;

/// Value references of every port, resolved once from the variable table.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Vrs {
    set: Vr,
    speed: Vr,
    x0: Vr,
    max_substep: Vr,
    params: Vec<Vr>,
    /// rail[k][s][z, y, roll, vz, vy, vroll]
    rail: Vec<Vr>,
    aero: [Vr; 4],
    ws_x: [Vr; 4],
    /// contact[k][s][P, Q, e]
    contact: Vec<Vr>,
    body: [Vr; 4],
    floor: [Vr; 4],
    qp: Vec<Vr>,
    unload: [Vr; 4],
    overturn: [Vr; 2],
    calc: [Vr; 4],
}

const SIDES: [&str; 2] = ["L", "R"];
const RAIL_Q: [(&str, &str, &str); 6] = [
    (
        "z",
        "m",
        "vertical displacement of the rail head at the wheel",
    ),
    (
        "y",
        "m",
        "lateral displacement of the rail head at the wheel",
    ),
    ("roll", "rad", "roll of the rail head at the wheel"),
    (
        "vz",
        "m/s",
        "vertical velocity of the rail head at the wheel",
    ),
    (
        "vy",
        "m/s",
        "lateral velocity of the rail head at the wheel",
    ),
    ("vroll", "rad/s", "roll rate of the rail head at the wheel"),
];

fn table() -> (VariableTable, Vrs) {
    let mut t = VariableTable::new();
    let mut v = Vrs {
        set: t.parameter_value(
            "parameter_set",
            Value::String(DEFAULT_SET.into()),
            "",
            "Vehicle parameter set: 'paper' (Table 3 read literally) or 'b-type' (Hangzhou B \
             trailer); a parameter left at its start value takes the chosen set's value",
        ),
        speed: t.parameter(
            "speed",
            DEFAULT_SPEED,
            "m/s",
            "Constant running speed (default 80 km/h, paper §4.2)",
        ),
        x0: t.parameter("x0", 0.0, "m", "Initial x of the car-body mass centre"),
        max_substep: t.parameter(
            "max_substep",
            2e-4,
            "s",
            "Upper bound of the internal Zhai sub-step (the model may choose a smaller one)",
        ),
        ..Default::default()
    };
    let def = VehicleParams::by_name(DEFAULT_SET).expect("default set");
    let mut dp = def.clone();
    for pi in PARAMS {
        let x = *dp.get_mut(pi.name).expect("parameter");
        let doc = format!("{} paper: {}, b-type: {}", pi.doc, pi.paper, pi.btype);
        v.params.push(t.parameter(pi.name, x, pi.unit, &doc));
    }
    for k in 1..=4 {
        for s in SIDES {
            for (q, unit, d) in RAIL_Q {
                v.rail.push(t.input(
                    &format!("rail[{k}].{s}.{q}"),
                    0.0,
                    unit,
                    &format!("Rail {s}: {d} of wheelset {k} (track axes)"),
                ));
            }
        }
    }
    let aero = [
        ("Fy", "N", "Aerodynamic lateral force on the car body"),
        ("Fz", "N", "Aerodynamic vertical force on the car body"),
        (
            "Mx",
            "N.m",
            "Aerodynamic roll moment about the car-body mass centre",
        ),
        (
            "Mz",
            "N.m",
            "Aerodynamic yaw moment about the car-body mass centre",
        ),
    ];
    for (i, (n, u, d)) in aero.iter().enumerate() {
        v.aero[i] = t.input(&format!("aero.{n}"), 0.0, u, d);
    }
    for k in 1..=4 {
        v.ws_x[k - 1] = t.output(
            &format!("wheelset[{k}].x"),
            "m",
            &format!("x of wheelset {k} along the track"),
            &[],
        );
    }
    for k in 1..=4 {
        for s in SIDES {
            for (q, unit, d) in [
                ("P", "N", "normal load on the rail, positive pressing down"),
                ("Q", "N", "lateral force on the rail, positive towards +y"),
                (
                    "e",
                    "m",
                    "lateral offset of the contact point from the rail centreline (+y)",
                ),
            ] {
                v.contact.push(t.output(
                    &format!("contact[{k}].{s}.{q}"),
                    unit,
                    &format!("Wheelset {k}, rail {s}: {d}"),
                    &[],
                ));
            }
        }
    }
    let body = [
        ("x", "m", "x of the car-body mass centre along the track"),
        ("v", "m/s", "Forward speed of the car body"),
        (
            "ay",
            "m/s2",
            "Lateral acceleration of the car-body mass centre",
        ),
        (
            "az",
            "m/s2",
            "Vertical acceleration of the car-body mass centre",
        ),
    ];
    for (i, (n, u, d)) in body.iter().enumerate() {
        v.body[i] = t.output(&format!("body.{n}"), u, d, &[]);
    }
    for b in 1..=2 {
        for (i, q) in ["ay", "az"].iter().enumerate() {
            v.floor[2 * (b - 1) + i] = t.output(
                &format!("floor[{b}].{q}"),
                "m/s2",
                &format!(
                    "{} acceleration of the floor above bogie {b} (offset floor.y, height floor.h)",
                    if i == 0 { "Lateral" } else { "Vertical" }
                ),
                &[],
            );
        }
    }
    for k in 1..=4 {
        for s in SIDES {
            v.qp.push(t.output(
                &format!("qp[{k}].{s}"),
                "1",
                &format!(
                    "Derailment quotient Q/P of wheelset {k}, wheel {s} (Q positive pushing the rail outwards)"
                ),
                &[],
            ));
        }
    }
    for k in 1..=4 {
        v.unload[k - 1] = t.output(
            &format!("unload[{k}]"),
            "1",
            &format!("Offload factor ΔP/P̄ of wheelset {k} (paper Eq. 28)"),
            &[],
        );
    }
    for b in 1..=2 {
        v.overturn[b - 1] = t.output(
            &format!("overturn[{b}]"),
            "1",
            &format!(
                "Overturning factor D = |P₂ − P₁|/(P₂ + P₁) of bogie {b}'s two sides (paper Eq. 29)"
            ),
            &[],
        );
    }
    let calc = [
        (
            "calc.dt_sub",
            "s",
            "Internal Zhai sub-step chosen at initialization",
        ),
        (
            "calc.b0",
            "m",
            "Half distance between the contact points of the centred wheelset",
        ),
        ("calc.r0", "m", "Rolling radius of the centred wheelset"),
        (
            "calc.conicity",
            "1",
            "Equivalent conicity of the profile pair at 3 mm amplitude",
        ),
    ];
    for (i, (n, u, d)) in calc.iter().enumerate() {
        v.calc[i] = t.calculated(n, u, d);
    }
    (t, v)
}

/// The vehicle FMU.
#[derive(Clone, Serialize, Deserialize)]
pub struct Vehicle {
    vr: Vrs,
    sim: Option<Sim>,
    /// Parameters the current `sim` was built from (rebuild when they change).
    built: Option<(VehicleParams, f64)>,
    time: f64,
    x0: f64,
    /// Static wheel loads without wind, for ΔP/P̄ (N).
    p_static: [[f64; 2]; 4],
    warned: bool,
    /// The first wheelset to lose both wheel loads and when (s), reported once.
    lifted: Option<(usize, f64)>,
}

impl Vehicle {
    fn params(&self, values: &Values) -> Result<VehicleParams, String> {
        let name = values.string(self.vr.set).to_string();
        let mut p = VehicleParams::by_name(&name)?;
        let def = VehicleParams::by_name(DEFAULT_SET)?;
        let mut dp = def.clone();
        for (pi, &vr) in PARAMS.iter().zip(&self.vr.params) {
            let x = values.real(vr);
            let d = *dp.get_mut(pi.name).unwrap_or(&mut 0.0);
            // a value left at its start value takes the chosen set's value
            if x != d {
                if !x.is_finite() {
                    return Err(format!("{} must be finite", pi.name));
                }
                *p.get_mut(pi.name).unwrap_or(&mut 0.0) = x;
            }
        }
        if p.m_c <= 0.0 || p.m_f <= 0.0 || p.m_w <= 0.0 || p.r0 <= 0.0 || p.hertz_g <= 0.0 {
            return Err("masses, r0 and contact.G must be positive".into());
        }
        Ok(p)
    }

    fn inputs(&self, values: &Values, tau: f64) -> Inputs {
        let mut inp = Inputs::default();
        for k in 0..4 {
            for s in 0..2 {
                let b = 12 * k + 6 * s;
                let r = |j: usize| values.real_at(self.vr.rail[b + j], tau);
                inp.rail[k][s] = RailInput {
                    z: r(0),
                    y: r(1),
                    roll: r(2),
                    vz: r(3),
                    vy: r(4),
                    vroll: r(5),
                };
            }
        }
        for i in 0..4 {
            inp.aero[i] = values.real_at(self.vr.aero[i], tau);
        }
        inp
    }

    /// Builds the car when parameters changed and puts it at static equilibrium under the
    /// current inputs.
    fn initialize(&mut self, values: &mut Values, ctx: &mut Context) -> Result<(), String> {
        let p = self.params(values)?;
        let speed = values.real(self.vr.speed);
        if !(speed.is_finite() && speed >= 1.0) {
            return Err(format!(
                "speed = {speed} m/s: the creep model needs at least 1 m/s"
            ));
        }
        let cap = values.real(self.vr.max_substep);
        if !(cap.is_finite() && cap > 0.0) {
            return Err("max_substep must be positive".into());
        }
        let key = (p.clone(), speed);
        if self.built.as_ref() != Some(&key) || self.sim.is_none() {
            let table = crate::contact_table(&p);
            let mut sim = Sim::new(Car::new(p.clone(), speed, table));
            sim.equilibrium(&Inputs::default())?;
            self.p_static = sim.static_p;
            sim.size_substep(&Inputs::default(), cap);
            ctx.info(&format!(
                "vehicle: {} set, sub-step {:.3e} s, λe(3 mm) = {:.4}",
                values.string(self.vr.set),
                sim.dt_max,
                sim.car.table.equivalent_conicity(0.003)
            ));
            self.sim = Some(sim);
            self.built = Some(key);
        }
        let inp = self.inputs(values, 0.0);
        let sim = self.sim.as_mut().ok_or("no model")?;
        sim.q.fill(0.0);
        sim.equilibrium(&inp)?;
        sim.dt_max = sim.dt_max.min(cap);
        self.x0 = values.real(self.vr.x0);
        self.time = 0.0;
        self.warned = false;
        self.lifted = None;
        let c = [
            sim.dt_max,
            sim.car.table.b0,
            sim.car.table.r0,
            sim.car.table.equivalent_conicity(0.003),
        ];
        for (i, x) in c.iter().enumerate() {
            values.set_real(self.vr.calc[i], *x);
        }
        self.write_outputs(values);
        Ok(())
    }

    fn write_outputs(&self, values: &mut Values) {
        let Some(sim) = &self.sim else { return };
        let car = &sim.car;
        let v = car.speed;
        let travel = self.x0 + v * self.time;
        for k in 0..4 {
            let w = ws(k);
            values.set_real(self.vr.ws_x[k], travel + car.g_nom[w][0] + sim.q[6 * w]);
        }
        for k in 0..4 {
            for s in 0..2 {
                let wo = &sim.wheels[k][s];
                let b = 6 * k + 3 * s;
                values.set_real(self.vr.contact[b], wo.p);
                values.set_real(self.vr.contact[b + 1], wo.q);
                values.set_real(self.vr.contact[b + 2], wo.e);
                let out = if s == 0 { wo.q } else { -wo.q };
                let qp = if wo.p > 1.0 { out / wo.p } else { 0.0 };
                values.set_real(self.vr.qp[2 * k + s], qp);
            }
            let pst = 0.5 * (self.p_static[k][0] + self.p_static[k][1]);
            let pmin = sim.wheels[k][0].p.min(sim.wheels[k][1].p);
            values.set_real(self.vr.unload[k], (pst - pmin) / pst);
        }
        let a = &sim.acc;
        values.set_real(self.vr.body[0], travel + sim.q[6 * CAR]);
        values.set_real(self.vr.body[1], v + sim.v[6 * CAR]);
        values.set_real(self.vr.body[2], a[6 * CAR + 1]);
        values.set_real(self.vr.body[3], a[6 * CAR + 2]);
        let p = &car.p;
        for b in 0..2 {
            // rigid-body acceleration of the floor point: a + α × r (rates are small)
            let r = [
                car.g_nom[bogie(b)][0] - car.g_nom[CAR][0],
                p.floor_y,
                p.floor_h - p.h_c,
            ];
            let al = [a[6 * CAR + 3], a[6 * CAR + 4], a[6 * CAR + 5]];
            let ay = a[6 * CAR + 1] + al[2] * r[0] - al[0] * r[2];
            let az = a[6 * CAR + 2] + al[0] * r[1] - al[1] * r[0];
            values.set_real(self.vr.floor[2 * b], ay);
            values.set_real(self.vr.floor[2 * b + 1], az);
            let side = |s: usize| sim.wheels[2 * b][s].p + sim.wheels[2 * b + 1][s].p;
            let (pl, pr) = (side(0), side(1));
            let d = if pl + pr > 0.0 {
                (pl - pr).abs() / (pl + pr)
            } else {
                1.0
            };
            values.set_real(self.vr.overturn[b], d);
        }
    }
}

impl Model for Vehicle {
    fn info() -> ModelInfo {
        ModelInfo {
            name: "vehicle",
            identifier: "vehicle",
            description: "50-DOF metro car with Hertz/Kalker/Shen-Hedrick-Elkins wheel-rail contact (Zhai integration)",
            can_interpolate_inputs: true,
            variable_step: true,
            default_experiment: Some((0.0, 10.0, 1e-3)),
        }
    }

    fn variables(_resources: Option<&Path>) -> Result<VariableTable, String> {
        // One car per FMU (DESIGN.md §4): the port list does not depend on the layout.
        Ok(table().0)
    }

    fn instantiate(_ctx: &mut Context) -> Result<Self, String> {
        Ok(Vehicle {
            vr: table().1,
            sim: None,
            built: None,
            time: 0.0,
            x0: 0.0,
            p_static: [[0.0; 2]; 4],
            warned: false,
            lifted: None,
        })
    }

    fn calculate_initial(&mut self, values: &mut Values, ctx: &mut Context) -> Result<(), String> {
        self.initialize(values, ctx)
    }

    fn exit_initialization(
        &mut self,
        values: &mut Values,
        ctx: &mut Context,
    ) -> Result<(), String> {
        self.initialize(values, ctx)
    }

    fn do_step(
        &mut self,
        values: &mut Values,
        _t: f64,
        h: f64,
        ctx: &mut Context,
    ) -> Result<(), String> {
        if !(h > 0.0 && h.is_finite()) {
            return Err(format!("step size {h} must be positive"));
        }
        let vrs = self.clone_inputs_fn(values);
        let sim = self.sim.as_mut().ok_or("not initialized")?;
        sim.step(h, &|tau| vrs(tau));
        self.time += h;
        let off = sim.wheels.iter().flatten().any(|w| w.off_table);
        if sim.q.iter().chain(&sim.v).any(|x| !x.is_finite()) {
            return Err(format!("state diverged at t = {:.4} s", self.time));
        }
        if let Some(what) = sim.implausible() {
            return Err(format!(
                "{what}: the car has left the track or the run is unstable{}; no result beyond \
                 is meaningful",
                self.lifted
                    .map(|(k, t)| format!(
                        " (wheelset {} lost both wheel loads at t = {t:.4} s)",
                        k + 1
                    ))
                    .unwrap_or_default()
            ));
        }
        if self.lifted.is_none()
            && let Some(k) = (0..4).find(|&k| sim.wheels[k].iter().all(|w| w.n == 0.0))
        {
            self.lifted = Some((k, self.time));
            ctx.warn(&format!(
                "wheelset {} lost contact with both rails at t = {:.4} s (wheel jump or derailment)",
                k + 1,
                self.time
            ));
        }
        if off && !self.warned {
            ctx.warn(&format!(
                "a wheelset left the contact table (|y| > {} m or |yaw| > {} rad) at t = {:.4} s: derailment, results beyond are not meaningful",
                crate::TABLE_Y_MAX,
                crate::TABLE_YAW[crate::TABLE_YAW.len() - 1],
                self.time
            ));
            self.warned = true;
        }
        self.write_outputs(values);
        Ok(())
    }
}

impl Vehicle {
    /// A closure giving the inputs at τ (s) within the coming step (values are read now).
    ///
    /// Rail rates: first-order hold with the host's input derivatives (zero-order hold when it
    /// gives none). Rail position: the integral of that rate from the step start,
    /// z(τ) = z + v τ + ½ v̇ τ² (likewise y with vy, roll with vroll), so the position is
    /// predicted from the rail's own velocity (the track's rate of the same rail point at the
    /// step start) and stays consistent with the rate used in the creepages; the host's
    /// derivative of the position itself is not used (in Jacobi / Gauss–Seidel it is a
    /// backward difference that lags by half a step). Holding the position constant instead
    /// lags the 1.35e9 N/m contact spring by half a step, a negative damping of about k h / 2
    /// that destabilises explicit coupling with the track (docs/vehicle.md, "Notes for
    /// coupling"). Aero loads: first-order hold with the host's derivatives.
    fn clone_inputs_fn(&self, values: &Values) -> impl Fn(f64) -> Inputs + use<> {
        let i0 = self.inputs(values, 0.0);
        let i1 = self.inputs(values, 1.0);
        move |tau: f64| {
            let mut inp = i0.clone();
            for k in 0..4 {
                for s in 0..2 {
                    let (a, b) = (&i0.rail[k][s], &i1.rail[k][s]);
                    let r = &mut inp.rail[k][s];
                    let (dvz, dvy, dvr) = (b.vz - a.vz, b.vy - a.vy, b.vroll - a.vroll);
                    r.z += (a.vz + 0.5 * dvz * tau) * tau;
                    r.y += (a.vy + 0.5 * dvy * tau) * tau;
                    r.roll += (a.vroll + 0.5 * dvr * tau) * tau;
                    r.vz += dvz * tau;
                    r.vy += dvy * tau;
                    r.vroll += dvr * tau;
                }
            }
            for i in 0..4 {
                inp.aero[i] += (i1.aero[i] - i0.aero[i]) * tau;
            }
            inp
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn variable_table_is_valid_and_has_the_design_ports() {
        let (t, v) = table();
        t.validate().unwrap();
        for name in [
            "rail[1].L.z",
            "rail[4].R.vroll",
            "aero.Fy",
            "aero.Mz",
            "wheelset[4].x",
            "contact[1].L.P",
            "contact[4].R.e",
            "body.x",
            "body.v",
            "body.ay",
            "body.az",
            "floor[2].az",
            "qp[3].R",
            "unload[4]",
            "overturn[2]",
            "speed",
            "x0",
            "parameter_set",
        ] {
            assert!(t.vr(name).is_some(), "missing {name}");
        }
        assert_eq!(v.rail.len(), 48);
        assert_eq!(v.contact.len(), 24);
    }

    /// Without host derivatives the rail position within a step is z + v_z τ (and y, roll
    /// likewise) exactly, the rates are held, and the aero loads are held.
    #[test]
    fn rail_position_is_predicted_from_the_rail_rate() {
        let (t, vr) = table();
        let mut values = Values::from_table(&t);
        let car = Vehicle {
            vr: vr.clone(),
            sim: None,
            built: None,
            time: 0.0,
            x0: 0.0,
            p_static: [[0.0; 2]; 4],
            warned: false,
            lifted: None,
        };
        // rail[3].R: z, y, roll, vz, vy, vroll
        let b = 12 * 2 + 6;
        let x = [1.5e-3, -0.7e-3, 2e-3, 0.03, -0.02, 0.05];
        for (j, xj) in x.iter().enumerate() {
            values.set_real(vr.rail[b + j], *xj);
        }
        values.set_real(vr.aero[0], 1e4);
        let f = car.clone_inputs_fn(&values);
        for tau in [0.0, 1e-4, 7.5e-4] {
            let r = f(tau).rail[2][1];
            assert_eq!(r.z, x[0] + x[3] * tau);
            assert_eq!(r.y, x[1] + x[4] * tau);
            assert_eq!(r.roll, x[2] + x[5] * tau);
            assert_eq!((r.vz, r.vy, r.vroll), (x[3], x[4], x[5]));
            assert_eq!(f(tau).rail[0][0], RailInput::default());
            assert_eq!(f(tau).aero[0], 1e4);
        }
    }
}
