//! The FMI 2.0 Co-Simulation wrapper: ports of docs/ports.md, parameters, initialization at
//! static equilibrium and the macro step.

use crate::car::{CAR, Car, Inputs, RailInput, bogie, ws};
use crate::params::{ParamVars, VehicleParams};
use crate::sim::Sim;
use fmi2::{Context, Model, ModelInfo, Values, Var, VariableTable};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The default parameter set (see docs/vehicle.md for why it is not `paper`).
pub const DEFAULT_SET: &str = "b-type";
/// Default nominal speed: 80 km/h (paper §4.2), m/s.
pub const DEFAULT_SPEED: f64 = 80.0 / 3.6;

/// The rails, in the order of the arrays below.
const SIDES: [&str; 2] = ["L", "R"];

fmi2::record! {
    /// The rail head at one wheel, in track axes: `rail[k].L|R.*`.
    pub struct RailHead {
        /// vertical displacement of the rail head at the wheel
        z: "m",
        /// lateral displacement of the rail head at the wheel
        y: "m",
        /// roll of the rail head at the wheel
        roll: "rad",
        /// vertical velocity of the rail head at the wheel
        vz: "m/s",
        /// lateral velocity of the rail head at the wheel
        vy: "m/s",
        /// roll rate of the rail head at the wheel
        vroll: "rad/s",
    }
}

fmi2::record! {
    /// The aerodynamic loads on the car body: `aero.*`.
    pub struct Aero {
        /// Aerodynamic lateral force on the car body
        fy = "Fy": "N",
        /// Aerodynamic vertical force on the car body
        fz = "Fz": "N",
        /// Aerodynamic roll moment about the car-body mass centre
        mx = "Mx": "N.m",
        /// Aerodynamic yaw moment about the car-body mass centre
        mz = "Mz": "N.m",
    }
}

fmi2::record! {
    /// What one wheel puts on its rail: `contact[k].L|R.*`.
    pub struct Contact {
        /// normal load on the rail, positive pressing down
        p = "P": "N",
        /// lateral force on the rail, positive towards +y
        q = "Q": "N",
        /// lateral offset of the contact point from the rail centreline (+y)
        e: "m",
    }
}

fmi2::record! {
    /// The car body's mass centre: `body.*`.
    pub struct Body {
        /// x of the car-body mass centre along the track
        x: "m",
        /// Forward speed of the car body
        v: "m/s",
        /// Lateral acceleration of the car-body mass centre
        ay: "m/s2",
        /// Vertical acceleration of the car-body mass centre
        az: "m/s2",
    }
}

fmi2::record! {
    /// The floor above one bogie: `floor[b].ay|az`.
    pub struct Floor {
        /// Lateral acceleration.
        ay: "m/s2",
        /// Vertical acceleration.
        az: "m/s2",
    }
}

fmi2::variables! {
    /// Handles of every variable (docs/ports.md ports; one car, so no layout).
    pub struct Vrs(t) {
        /// Vehicle parameter set: 'paper' (Table 3 read literally) or 'b-type' (Hangzhou B trailer); a parameter left at its start value takes the chosen set's value
        #[fmi(parameter, "parameter_set", "")]
        pub set: String = DEFAULT_SET.into(),
        /// Constant running speed (default 80 km/h, paper §4.2)
        #[fmi(parameter, "speed", "m/s", min = 1.0, max = 150.0)]
        pub speed: f64 = DEFAULT_SPEED,
        /// Initial x of the car-body mass centre
        #[fmi(parameter, "x0", "m", min = -1e5, max = 1e5)]
        pub x0: f64 = 0.0,
        /// Upper bound of the internal Zhai sub-step (the model may choose a smaller one)
        #[fmi(parameter, "max_substep", "s", min = 1e-7, max = 1.0)]
        pub max_substep: f64 = 2e-4,
        /// The vehicle parameters, starting at the default set's values.
        #[fmi(group)]
        pub params: ParamVars = {
            let def = VehicleParams::by_name(DEFAULT_SET).expect("default set");
            ParamVars::declare(t, &def)
        },
        /// `rail[k].L|R.*`, wheelset k = 1..4.
        #[fmi(group)]
        pub rail: Vec<[RailHead<Var<f64>>; 2]> = (1..=4)
            .map(|k| {
                SIDES.map(|s| {
                    let desc = RailHead::docs().map(|d| format!("Rail {s}: {d} of wheelset {k} (track axes)"));
                    RailHead::inputs(t, &format!("rail[{k}].{s}"), &desc)
                })
            })
            .collect(),
        /// `aero.*`.
        #[fmi(group)]
        pub aero: Aero<Var<f64>> = Aero::inputs(t, "aero", &Aero::docs()),
        /// x of wheelset {k} along the track
        #[fmi(output, "wheelset[{k}].x", "m", for k in 4)]
        pub ws_x: Vec<f64>,
        /// `contact[k].L|R.*`.
        #[fmi(group)]
        pub contact: Vec<[Contact<Var<f64>>; 2]> = (1..=4)
            .map(|k| {
                SIDES.map(|s| {
                    let desc = Contact::docs().map(|d| format!("Wheelset {k}, rail {s}: {d}"));
                    Contact::outputs(t, &format!("contact[{k}].{s}"), &desc)
                })
            })
            .collect(),
        /// `body.*`.
        #[fmi(group)]
        pub body: Body<Var<f64>> = Body::outputs(t, "body", &Body::docs()),
        /// `floor[b].ay|az`, bogie b = 1, 2.
        #[fmi(group)]
        pub floor: Vec<Floor<Var<f64>>> = (1..=2)
            .map(|b| {
                let at = "(offset floor.y, height floor.h)";
                let desc = Floor {
                    ay: format!("Lateral acceleration of the floor above bogie {b} {at}"),
                    az: format!("Vertical acceleration of the floor above bogie {b} {at}"),
                };
                Floor::outputs(t, &format!("floor[{b}]"), &desc)
            })
            .collect(),
        /// Derailment quotient Q/P of wheelset {k}, wheel {s} (Q positive pushing the rail outwards)
        #[fmi(output, "qp[{k}].{s}", "1", for k in 4, for s in SIDES)]
        pub qp: Vec<Vec<f64>>,
        /// Offload factor ΔP/P̄ of wheelset {k} (paper Eq. 28)
        #[fmi(output, "unload[{k}]", "1", for k in 4)]
        pub unload: Vec<f64>,
        /// Overturning factor D = |P₂ − P₁|/(P₂ + P₁) of bogie {b}'s two sides (paper Eq. 29)
        #[fmi(output, "overturn[{b}]", "1", for b in 2)]
        pub overturn: Vec<f64>,
        /// Internal Zhai sub-step chosen at initialization
        #[fmi(calculated, "calc.dt_sub", "s")]
        pub dt_sub: f64,
        /// Half distance between the contact points of the centred wheelset
        #[fmi(calculated, "calc.b0", "m")]
        pub b0: f64,
        /// Rolling radius of the centred wheelset
        #[fmi(calculated, "calc.r0", "m")]
        pub r0: f64,
        /// Equivalent conicity of the profile pair at 3 mm amplitude
        #[fmi(calculated, "calc.conicity", "1")]
        pub conicity: f64,
        // Declared last so that the earlier variables keep their value references.
        /// Lateral displacement of wheelset {k}'s centre from the track centreline, +y
        #[fmi(output, "wheelset[{k}].y", "m", for k in 4)]
        pub ws_y: Vec<f64>,
        /// Roll of wheelset {k} about +x (positive lifts wheel L)
        #[fmi(output, "wheelset[{k}].roll", "rad", for k in 4)]
        pub ws_roll: Vec<f64>,
        /// Yaw of wheelset {k} about +z (positive turns its front towards +y)
        #[fmi(output, "wheelset[{k}].yaw", "rad", for k in 4)]
        pub ws_yaw: Vec<f64>,
    }
}

fn table() -> (VariableTable, Vrs) {
    let mut t = VariableTable::new();
    let v = Vrs::declare(&mut t);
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
        let chosen = VehicleParams::by_name(values.string(self.vr.set))?;
        let def = VehicleParams::by_name(DEFAULT_SET)?;
        // Each value is in its declared range (checked by the layer), and so is each set's.
        Ok(self.vr.params.read_over(values, chosen, &def))
    }

    fn inputs(&self, values: &Values, tau: f64) -> Inputs {
        let mut inp = Inputs::default();
        for k in 0..4 {
            for s in 0..2 {
                let r = self.vr.rail[k][s].read_at(values, tau);
                inp.rail[k][s] = RailInput {
                    z: r.z,
                    y: r.y,
                    roll: r.roll,
                    vz: r.vz,
                    vy: r.vy,
                    vroll: r.vroll,
                };
            }
        }
        inp.aero = self.vr.aero.read_at(values, tau).into_array();
        inp
    }

    /// Builds the car when parameters changed and puts it at static equilibrium under the
    /// current inputs.
    fn initialize(&mut self, values: &mut Values, ctx: &mut Context) -> Result<(), String> {
        let p = self.params(values)?;
        // Both in their declared ranges: speed >= 1 m/s (the creep model's), max_substep > 0.
        let speed = values.get(self.vr.speed);
        let cap = values.get(self.vr.max_substep);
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
        self.x0 = values.get(self.vr.x0);
        self.time = 0.0;
        self.warned = false;
        self.lifted = None;
        values.set(self.vr.dt_sub, sim.dt_max);
        values.set(self.vr.b0, sim.car.table.b0);
        values.set(self.vr.r0, sim.car.table.r0);
        values.set(self.vr.conicity, sim.car.table.equivalent_conicity(0.003));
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
            values.set(self.vr.ws_x[k], travel + car.g_nom[w][0] + sim.q[6 * w]);
            values.set(self.vr.ws_y[k], sim.q[6 * w + 1]);
            values.set(self.vr.ws_roll[k], sim.q[6 * w + 3]);
            values.set(self.vr.ws_yaw[k], sim.q[6 * w + 5]);
        }
        for k in 0..4 {
            for s in 0..2 {
                let wo = &sim.wheels[k][s];
                let c = Contact {
                    p: wo.p,
                    q: wo.q,
                    e: wo.e,
                };
                self.vr.contact[k][s].write(values, &c);
                let out = if s == 0 { wo.q } else { -wo.q };
                let qp = if wo.p > 1.0 { out / wo.p } else { 0.0 };
                values.set(self.vr.qp[k][s], qp);
            }
            let pst = 0.5 * (self.p_static[k][0] + self.p_static[k][1]);
            let pmin = sim.wheels[k][0].p.min(sim.wheels[k][1].p);
            values.set(self.vr.unload[k], (pst - pmin) / pst);
        }
        let a = &sim.acc;
        let body = Body {
            x: travel + sim.q[6 * CAR],
            v: v + sim.v[6 * CAR],
            ay: a[6 * CAR + 1],
            az: a[6 * CAR + 2],
        };
        self.vr.body.write(values, &body);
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
            self.vr.floor[b].write(values, &Floor { ay, az });
            let side = |s: usize| sim.wheels[2 * b][s].p + sim.wheels[2 * b + 1][s].p;
            let (pl, pr) = (side(0), side(1));
            let d = if pl + pr > 0.0 {
                (pl - pr).abs() / (pl + pr)
            } else {
                1.0
            };
            values.set(self.vr.overturn[b], d);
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
        // One car per FMU (docs/ports.md): the port list does not depend on the layout.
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
        assert_eq!(fmi2::vrs_of(&v.rail).len(), 48);
        assert_eq!(fmi2::vrs_of(&v.contact).len(), 24);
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
        let x = [1.5e-3, -0.7e-3, 2e-3, 0.03, -0.02, 0.05];
        vr.rail[2][1].write(&mut values, &RailHead::from_array(x));
        values.set_real(vr.aero.fy, 1e4);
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
