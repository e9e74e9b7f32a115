//! # wind — turbulent crosswind on a viaduct and its loads, as an FMI 2.0 CS FMU
//!
//! The reference paper's crosswind (§3, Eqs. 12–25, Table 1; docs/wind.md): a stationary
//! Gaussian gust field (Davenport spectrum, Davenport coherence, power/log mean profile),
//! simulated once at initialization at the girder load points, the pier load points and
//! points along the car's path, and the quasi-steady loads it puts on the piers, the girders
//! and the moving car body, with the car entering and leaving the wind zone.
//!
//! Modules: [`profile`] (target statistics), [`field`] (simulation), [`loads`] (load
//! formulas), [`wind`] (the viaduct's points and loads), [`stats`] (estimators for checks).
//!
//! Ports (docs/ports.md). Inputs `car.x` (m, car-body mass centre), `car.v` (m/s). Outputs
//! `girder[n].Fy|Fz|Mx` (N, N·m; load on the segment of girder point n at its axis),
//! `pier[p].node[j].Fy` (N; load on the segment of pier p around node j), `car.Fy|Fz|Mx|Mz`
//! (N, N·m; on the car body about its mass centre), monitors. Self-description: `girder[n].x`
//! (constant), `girder[n].z`, `pier[p].node[j].z` (calculated parameters, m above the ground).

pub mod field;
pub mod loads;
pub mod profile;
pub mod stats;
pub mod wind;

use fmi2::{Context, Kind, Model, ModelInfo, Values, Var, VariableTable};
use layout::Layout;
use layout::ports::{GIRDER, GirderLoad, Height, PIER_NODE, PierLoad, Position};
use loads::{Car, Structure};
use profile::Profile;
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::sync::Arc;
use wind::{Params, Wind};

/// Period of the simulated field by default, s (the `duration` parameter's start value).
pub const DURATION: f64 = 60.0;

fmi2::variables! {
    /// Handles of the wind's parameters (the fields of [`WindParams`]).
    pub struct ParamVars(t, layout: &Layout);
    /// The wind FMU's parameters, each with its default and the default's source.
    #[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
    pub struct WindParams {
        /// Mean speed at the standard height, m/s: the paper's base case (§4.2: 8 m/s).
        #[fmi(parameter, "U_ref", "m/s", desc = "mean wind speed at z_ref (paper §4.2)", min = 0.0, max = 100.0)]
        pub u_ref: f64 = 8.0,
        /// Standard height, m: 20 m, TB 10002.1-2005 as quoted by the paper (§3.1, Eq. 17).
        #[fmi(parameter, "z_ref", "m", desc = "standard height of U_ref (Eq. 17)", min = 1.0, max = 1000.0)]
        pub z_ref: f64 = 20.0,
        /// Power-law exponent: 0.30, the paper (§3.1); GB 50009-2012 category D (docs/references.md).
        #[fmi(parameter, "alpha", "1", desc = "power-law exponent above z_blend", min = 0.0, max < 1.0)]
        pub alpha: f64 = 0.30,
        /// Roughness length, m: 1.0, JTG/T 3360-01-2018 category D, the category whose α₀ = 0.30
        /// matches the paper's α (docs/references.md, from warmwaver/calla `calla/JTG/wind.py`).
        #[fmi(parameter, "z0", "m", desc = "roughness length of the log law below z_blend", min = 1e-5, max = 10.0)]
        pub z0: f64 = 1.0,
        /// Blending height, m: 20 m = z_ref. The paper's Eq. 17 anchors both laws at the standard
        /// height, the only height where its two formulas agree; any other blending height keeps
        /// the profile continuous by anchoring the log law to the power law there.
        #[fmi(parameter, "z_blend", "m", desc = "height where log and power law meet", min > 0.0, max = 1000.0)]
        pub z_blend: f64 = 20.0,
        /// Davenport K: 0 means K = [0.4/ln(10/z0)]² (Davenport; docs/wind.md) = 0.0302 for z0 = 1 m,
        /// σ_u = 0.43 U10, near GB 50009 category D's I10 = 0.39 (docs/references.md).
        #[fmi(parameter, "K", "1", desc = "Davenport K; <= 0: [0.4/ln(10/z0)]^2", max = 1.0)]
        pub k: f64 = 0.0,
        /// Coherence decay along the span (horizontal, across the wind): 16 (Simiu & Scanlan,
        /// docs/references.md default C_span = 16).
        #[fmi(parameter, "C_x", "1", desc = "coherence decay along the track (horizontal)", min = 0.0, max = 100.0)]
        pub cx: f64 = 16.0,
        /// Vertical coherence decay: 10 (Simiu & Scanlan, docs/references.md).
        #[fmi(parameter, "C_z", "1", desc = "coherence decay, vertical", min = 0.0, max = 100.0)]
        pub cz: f64 = 10.0,
        /// simulate the fluctuation (false: mean wind only)
        #[fmi(parameter, "turbulence", "")]
        pub turbulence: bool = true,
        /// seed of the random phases
        #[fmi(parameter, "seed", "")]
        pub seed: i32 = 1,
        /// Time step of the stored field, s: 0.01 s = 20 samples per period at f_cut, so linear
        /// interpolation in time errs by at most (π f_cut dt)²/2 ≈ 1.2 % at f_cut and far less
        /// below (docs/wind.md).
        #[fmi(parameter, "dt", "s", desc = "time step of the generated field", min = 1e-4, max = 1.0)]
        pub dt: f64 = 0.01,
        /// Frequency cut-off, Hz: 5 Hz (docs/references.md "HSM numerics": covers car-body, pier/deck
        /// and the lower bogie modes; < 1.2 % of the Davenport variance lies above 5 Hz at 8 m/s).
        #[fmi(parameter, "f_cut", "Hz", desc = "highest simulated frequency", min > 0.0, max = 100.0)]
        pub f_cut: f64 = 5.0,
        /// Period of the simulated field, s: 60 s. The field is a function of the seed and the
        /// parameters only, never of the run's stop time, so the first seconds of a seed are the
        /// same in a run of any length and in hosts that announce no stop time. 60 s covers the
        /// longest passage the examples run (the 90 m viaduct with its approaches at 50 km/h,
        /// ≈ 9 s) several times over; a longer run sees the field repeat (warned once).
        #[fmi(parameter, "duration", "s", desc = "period of the simulated field (independent of the run's stop time; repeats after)", min > 0.0, max = 86400.0)]
        pub duration: f64 = DURATION,
        /// Spacing of the points along the car's path, m: 2 m, 1/10 of the car length, so the
        /// car's load integrates the field's spatial variation over 10 intervals.
        #[fmi(parameter, "path.spacing", "m", desc = "spacing of the field points along the car's path", min = 0.1, max = 100.0)]
        pub path_spacing: f64 = 2.0,
        /// x where the wind zone starts
        #[fmi(parameter, "zone.start", "m", min = -1e5, max = 1e5)]
        pub zone_start: f64 = 0.0,
        /// x where the wind zone ends (default: end of the bridge)
        #[fmi(parameter, "zone.end", "m", min = -1e5, max = 1e5)]
        pub zone_end: f64 = layout.bridge_length(),
        /// Pier height, m: 50 m, the paper's high-pier case (§4.2).
        #[fmi(parameter, "pier[{p}].height", "m", for p in layout.piers(), desc = "pier height, base (ground) to pier top", min = 1.0, max = 500.0)]
        pub pier_heights: Vec<f64> = 50.0,
        /// Pier top to girder soffit, m: 0.3 m, an estimate [E] for a pot bearing (≈ 0.1–0.15 m)
        /// on its plinth; replace with the drawing.
        #[fmi(parameter, "bearing.height", "m", desc = "pier top to girder soffit", min = 0.0, max = 10.0)]
        pub bearing_height: f64 = 0.3,
        /// Girder depth, m: 1.8 m (docs/references.md representative 30 m metro box [E]).
        #[fmi(parameter, "girder.depth", "m", desc = "girder depth", min > 0.0, max = 20.0)]
        pub girder_depth: f64 = 1.8,
        /// Girder centroid above its soffit, m: 1.144 m (docs/references.md [C]).
        #[fmi(parameter, "girder.axis_height", "m", desc = "girder axis (centroid) above the soffit", min = 0.0, max = 20.0)]
        pub girder_axis: f64 = 1.144,
        /// Rail top above deck top, m: 0.5 m (docs/references.md, HSR file id 16335883559 [V]; metro
        /// 0.5–0.7 m).
        #[fmi(parameter, "rail.height", "m", desc = "rail top above deck top", min = 0.0, max = 5.0)]
        pub rail_height: f64 = 0.5,
        /// Air density, kg/m³: 1.225, ISO 2533 standard atmosphere at sea level (docs/wind.md).
        #[fmi(parameter, "rho", "kg/m3", desc = "air density", min = 0.0, max = 2.0)]
        pub rho: f64 = 1.225,
        /// Pier width facing the wind, m: the 2.0 m side of the 3.8 m × 2.0 m section (paper
        /// Fig. 13; 3.8 m across the track, docs/references.md).
        #[fmi(parameter, "pier.b", "m", desc = "pier width facing the wind", min > 0.0, max = 50.0)]
        pub pier_b: f64 = 2.0,
        /// Pier force coefficient: c_f,0 = 1.70 for d/b = 3.8/2.0 = 1.9 (EN 1991-1-4 Fig. 7.23,
        /// docs/references.md), ψ_r = 1 (sharp corners, Fig. 7.24), ψ_λ = 1 (no free end: the cap and
        /// deck close the top; conservative, docs/references.md).
        #[fmi(parameter, "pier.C_D", "1", desc = "pier force coefficient on pier.b", min = 0.0, max = 10.0)]
        pub pier_cd: f64 = 1.70,
        /// Girder drag reference depth d_tot, m: 1.8 m girder + 1.0 m solid parapet [E]
        /// (EN 1991-1-4 Table 8.1; the car is loaded separately, so no traffic height).
        #[fmi(parameter, "girder.D", "m", desc = "girder drag reference depth", min > 0.0, max = 50.0)]
        pub girder_d: f64 = 2.8,
        /// Deck width, m: 9.3 m (docs/references.md [E]).
        #[fmi(parameter, "girder.B", "m", desc = "deck width (lift/moment)", min > 0.0, max = 100.0)]
        pub girder_b: f64 = 9.3,
        /// Girder drag coefficient: c_fx,0 = 1.51 at b/d_tot = 3.32 with solid parapets
        /// (EN 1991-1-4 §8.3.1, Fig. 8.3; docs/references.md [C]).
        #[fmi(parameter, "girder.C_D", "1", desc = "girder drag coefficient", min = 0.0, max = 10.0)]
        pub girder_cd: f64 = 1.51,
        /// Girder lift coefficient: +0.9 (upwards), EN 1991-1-4 §8.3.3(1) Note (±0.9 without
        /// tests).
        #[fmi(parameter, "girder.C_L", "1", desc = "girder lift coefficient (+up)", min = -10.0, max = 10.0)]
        pub girder_cl: f64 = 0.9,
        /// Girder moment coefficient about +x: −0.225 = the lift at e = b/4 on the windward side
        /// (EN 1991-1-4 §8.3.3(4)): M_x = −F_z b/4, so C_M = −C_L/4.
        #[fmi(parameter, "girder.C_M", "1", desc = "girder moment coefficient about +x on B^2", min = -10.0, max = 10.0)]
        pub girder_cm: f64 = -0.225,
        /// Height of the drag's line of action above the girder axis, m: d_tot/2 − 1.144 =
        /// 0.256 m (centre of the 2.8 m reference face over the soffit minus the centroid).
        #[fmi(parameter, "girder.e_D", "m", desc = "drag line of action above the girder axis", min = -20.0, max = 20.0)]
        pub girder_e_drag: f64 = 0.256,
        /// Car-body length, m: 20.02 m (paper Table 3).
        #[fmi(parameter, "car.length", "m", desc = "car-body length", min = 1.0, max = 100.0)]
        pub car_length: f64 = 20.02,
        /// Reference area A_ref of the car's C_F, C_L, C_M (the paper's S_v, which it does not
        /// give), m²: 10 m², the reference area A₀ of EN 14067-6, within 4 % of the car's frontal
        /// area (2.8 × 3.695 m). On the 74 m² side area the fits would give side-force coefficients
        /// of 2.7 at β = 26° and 13.9 at 90°, against ≈ 0.3–0.6 and at most ≈ 1.8 for rail vehicles
        /// (docs/wind.md §5 gives the evidence and the implied coefficients).
        #[fmi(parameter, "car.A_ref", "m2", desc = "reference area of the car's C_F, C_L, C_M (the paper's S_v)", min > 0.0, max = 500.0)]
        pub car_area: f64 = 10.0,
        /// Reference length l_ref of C_M, m: 3 m, the reference length of EN 14067-6, whose
        /// normalisation the 10 m² area follows (the paper's H_v is the other candidate; as a yaw
        /// moment it only shares the side force out between the bogies).
        #[fmi(parameter, "car.l_ref", "m", desc = "reference length of the car's C_M (the paper's H_v)", min > 0.0, max = 100.0)]
        pub car_l_ref: f64 = 3.0,
        /// Which moment C_M gives ([`crate::loads::MomentAxis`] code): 3, the yaw moment about the
        /// car's centre, as the paper names it ("the yaw moment", Eqs. 23–24, whose entry and exit
        /// ramps build it from the force times a longitudinal lever) and as its shape says (peak at
        /// β = 35.6°, zero at 69.5°, as a leading car's yaw moment; read as a rolling moment its
        /// centre of pressure would fall from 3 m to below the rail as β grows).
        #[fmi(parameter, "car.C_M_axis", "", desc = "moment of the C_M fit: 1 roll about the track centreline at rail level, 2 roll about the leeward rail (EN 14067-6), 3 yaw about the car centre", min = 1, max = 3)]
        pub car_cm_axis: i32 = 3,
        /// Height of the side force above rail top when C_M is a yaw moment, m: the mass centre,
        /// 1.929 m (paper Table 3), 0.08 m above the centroid of the car's side profile from rail
        /// to roof (3.695 m / 2): the side force then adds no aerodynamic roll moment about the
        /// mass centre, and the car overturns through its suspension and wheels alone.
        #[fmi(parameter, "car.h_F", "m", desc = "height of the side force above rail top when C_M is a yaw moment", min = 0.0, max = 10.0)]
        pub car_h_force: f64 = 1.929,
        /// Leeward rail's distance from the track centreline, m: half the 1435 mm standard gauge.
        #[fmi(parameter, "car.b_lee", "m", desc = "leeward rail's distance from the track centreline (lever of the lift, axis 2)", min > 0.0, max = 5.0)]
        pub car_b_lee: f64 = 0.7175,
        /// Mass-centre height above rail top, m: 1.929 m (paper Table 3).
        #[fmi(parameter, "car.h_cg", "m", desc = "car-body mass centre above rail top (the loads are given about it)", min > 0.0, max = 10.0)]
        pub car_h_cg: f64 = 1.929,
        /// Car lift coefficient: 0 (the paper gives no lift fit; lift is optional, issue 7).
        #[fmi(parameter, "car.C_L", "1", desc = "car lift coefficient on car.A_ref (+up)", min = -10.0, max = 10.0)]
        pub car_cl: f64 = 0.0,
        /// Wind direction to the track, rad: π/2, the paper's α = 90° (§4.2).
        #[fmi(parameter, "wind.angle", "rad", desc = "wind direction to the track for the car (Eq. 20)", min = -std::f64::consts::TAU, max = std::f64::consts::TAU)]
        pub wind_angle: f64 = std::f64::consts::FRAC_PI_2,
        /// Lower end of the C_F, C_M fits' range, rad: 0.
        #[fmi(parameter, "car.beta_min", "rad", desc = "lower end of the fits' range", min = 0.0, max = std::f64::consts::FRAC_PI_2)]
        pub beta_min: f64 = 0.0,
        /// Upper end of the fits' range, rad: 70° covers every case the paper itself applies them
        /// to (U_ref 5–30 m/s at 60–100 km/h on the 50 m pier: β ≈ 13°–67°); beyond it (a slow or
        /// standing car) the quadratic runs away (C_F(90°) = 13.9).
        #[fmi(parameter, "car.beta_max", "rad", desc = "upper end of the fits' range", min = 0.0, max = std::f64::consts::FRAC_PI_2)]
        pub beta_max: f64 = 70.0 * std::f64::consts::PI / 180.0,
    }
}

impl WindParams {
    /// The model's parameters; an unknown `car.C_M_axis` code is an error naming it.
    pub fn physics(&self) -> Result<Params, String> {
        Ok(Params {
            profile: Profile {
                u_ref: self.u_ref,
                z_ref: self.z_ref,
                alpha: self.alpha,
                z0: self.z0,
                z_blend: self.z_blend,
            },
            k: self.k,
            cx: self.cx,
            cz: self.cz,
            turbulence: self.turbulence,
            seed: self.seed as i64 as u64,
            dt: self.dt,
            f_cut: self.f_cut,
            path_spacing: self.path_spacing,
            zone_start: self.zone_start,
            zone_end: self.zone_end,
            pier_heights: self.pier_heights.clone(),
            bearing_height: self.bearing_height,
            girder_depth: self.girder_depth,
            girder_axis: self.girder_axis,
            rail_height: self.rail_height,
            structure: Structure {
                rho: self.rho,
                pier_b: self.pier_b,
                pier_cd: self.pier_cd,
                girder_d: self.girder_d,
                girder_b: self.girder_b,
                girder_cd: self.girder_cd,
                girder_cl: self.girder_cl,
                girder_cm: self.girder_cm,
                girder_e_drag: self.girder_e_drag,
            },
            car: Car {
                rho: self.rho,
                length: self.car_length,
                area: self.car_area,
                l_ref: self.car_l_ref,
                cm_axis: loads::MomentAxis::from_code(self.car_cm_axis)?,
                h_force: self.car_h_force,
                b_lee: self.car_b_lee,
                h_cg: self.car_h_cg,
                cl: self.car_cl,
                wind_angle: self.wind_angle,
                beta_min: self.beta_min,
                beta_max: self.beta_max,
            },
        })
    }
}

fmi2::record! {
    /// The loads on the car body about its mass centre, and the wind it sees (`car.*`).
    pub struct CarOut {
        /// lateral wind force on the car body
        fy = "Fy": "N",
        /// vertical wind force on the car body
        fz = "Fz": "N",
        /// roll moment about the mass centre
        mx = "Mx": "N.m",
        /// yaw moment about the mass centre
        mz = "Mz": "N.m",
        /// wind speed at the car centre
        u = "U": "m/s",
        /// relative wind speed at the car centre
        ur = "U_R": "m/s",
        /// yaw angle at the car centre
        beta: "rad",
    }
}

/// What the wind says about the shared load ports it declares.
const GIRDER_OUT: GirderLoad<&str> = GirderLoad {
    fy: "lateral wind force on girder segment n, at the girder axis",
    fz: "vertical wind force on girder segment n",
    mx: "wind moment about +x on girder segment n, at the girder axis",
};

fmi2::variables! {
    /// Handles of the wind's inputs, outputs, monitors and self-description for a layout.
    pub struct Ports(t, layout: &Layout) {
        /// x of the car-body mass centre
        #[fmi(input, "car.x", "m")]
        pub car_x: f64 = -1e3,
        /// car speed along +x
        #[fmi(input, "car.v", "m/s")]
        pub car_v: f64 = 0.0,
        /// `girder[n].Fy|Fz|Mx`.
        #[fmi(group)]
        pub girder: Vec<GirderLoad<Var<f64>>> =
            GIRDER.each(layout, |_, pre| GirderLoad::outputs(t, pre, &GIRDER_OUT)),
        /// `pier[p].node[j].Fy`.
        #[fmi(group)]
        pub pier: Vec<Vec<PierLoad<Var<f64>>>> = PIER_NODE.each(layout, |_, _, pre| {
            let desc = PierLoad { fy: "lateral wind force on the pier segment around node j" };
            PierLoad::outputs(t, pre, &desc)
        }),
        /// `car.Fy|Fz|Mx|Mz|U|U_R|beta`, functions of the car's position and speed.
        #[fmi(group)]
        pub car: CarOut<Var<f64>> = CarOut::declare(
            t,
            "car",
            CarOut::splat(Kind::Output(vec![car_x.vr(), car_v.vr()])),
            &CarOut::docs(),
        ),
        /// length of the car inside the wind zone
        #[fmi(output, "car.immersed", "m", depends = [car_x])]
        pub car_immersed: f64,
        /// wind speed at the girder point nearest mid-bridge
        #[fmi(output, "monitor.girder_mid.U", "m/s")]
        pub mon_girder_mid: f64,
        /// wind speed at the highest load point of pier p
        #[fmi(output, "monitor.pier[{p}].top.U", "m/s", for p in layout.piers())]
        pub mon_pier_top: Vec<f64>,
        /// `girder[n].x`.
        #[fmi(group)]
        pub girder_x: Vec<Position<Var<f64>>> = GIRDER.each(layout, |n, pre| {
            let x = Kind::Constant(layout.girder_x(n));
            Position::declare(t, pre, Position { x }, &Position { x: "x of girder load point n" })
        }),
        /// height of the girder axis at point n above the ground
        #[fmi(calculated, "girder[{n}].z", "m", for n in layout.girder_points())]
        pub girder_z: Vec<f64>,
        /// `pier[p].node[j].z`.
        #[fmi(group)]
        pub pier_z: Vec<Vec<Height<Var<f64>>>> = PIER_NODE.each(layout, |_, _, pre| {
            let desc = Height { z: "height of pier load point j above the pier base" };
            Height::declare(t, pre, Height { z: Kind::Calculated }, &desc)
        }),
        /// target sigma_u of the Davenport spectrum
        #[fmi(calculated, "sigma_u", "m/s")]
        pub sigma_u: f64,
    }
}

/// Every variable of the wind FMU, in declaration order.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Vrs {
    /// The parameters.
    pub p: ParamVars,
    /// The rest.
    pub io: Ports,
}

impl Vrs {
    /// Reads the parameters from the current values; an unknown `car.C_M_axis` code is an
    /// error naming it.
    pub fn params(&self, values: &Values) -> Result<Params, String> {
        self.p.read(values).physics()
    }
}

/// Declares the variable table for a layout and returns it with the handles.
pub fn declare(layout: &Layout) -> (VariableTable, Vrs) {
    let mut t = VariableTable::new();
    let p = ParamVars::declare(&mut t, layout);
    let io = Ports::declare(&mut t, layout);
    (t, Vrs { p, io })
}

/// The FMU: the layout, the value references and the wind built at initialization.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct WindFmu {
    layout: Layout,
    vr: Vrs,
    /// The built wind and the (parameters, duration) it was built for.
    built: Option<(Arc<Wind>, f64)>,
    warned_clamp: bool,
    warned_span: bool,
}

impl WindFmu {
    /// Builds the wind unless it already exists for the same parameters and period. The
    /// period is the parameter `duration`, not the host's stop time: a seed then gives the same
    /// history whatever the run's length (a field sized by the stop time would be another
    /// sample for every stop time, and for hosts that announce none).
    fn ensure_built(&mut self, values: &Values, ctx: &mut Context) -> Result<Arc<Wind>, String> {
        let params = self.vr.params(values)?;
        let duration = values.get(self.vr.p.duration);
        if let Some(stop) = ctx.stop_time
            && params.turbulence
            && stop - ctx.start_time > duration
        {
            self.warned_span = true;
            ctx.warn(&format!(
                "the run ({} s) is longer than the wind field's period (duration = {duration} s): \
                 the field repeats after it; set duration >= {} for a run without repetition",
                stop - ctx.start_time,
                stop - ctx.start_time
            ));
        }
        if let Some((w, d)) = &self.built
            && w.params == params
            && *d == duration
        {
            return Ok(w.clone());
        }
        let start = std::time::Instant::now();
        let w = Arc::new(Wind::new(&self.layout, &params, duration)?);
        ctx.info(&format!(
            "wind field: {} points, {} samples of {} s ({} s), K = {:.4}, sigma_u = {:.3} m/s, \
             built in {:.3} s",
            w.points.len(),
            w.field.n_t,
            params.dt,
            duration,
            w.k,
            w.sigma_u,
            start.elapsed().as_secs_f64()
        ));
        self.built = Some((w.clone(), duration));
        Ok(w)
    }

    fn write_outputs(
        &mut self,
        w: &Wind,
        values: &mut Values,
        t: f64,
        x: f64,
        v: f64,
        ctx: &mut Context,
    ) {
        let vr = &self.vr.io;
        let tf = t - ctx.start_time;
        if w.beyond_span(tf) && !self.warned_span {
            self.warned_span = true;
            ctx.warn(&format!(
                "t = {t} s is beyond the simulated wind field ({} s): the field repeats",
                w.field.span()
            ));
        }
        for n in 1..=self.layout.girder_points() {
            let g = w.girder_load(n, tf);
            let load = GirderLoad {
                fy: g.fy,
                fz: g.fz,
                mx: g.mx,
            };
            vr.girder[n - 1].write(values, &load);
        }
        for p in 1..=self.layout.piers() {
            for j in 1..=self.layout.pier_load_points {
                values.set(vr.pier[p - 1][j - 1].fy, w.pier_load(p, j, tf));
            }
        }
        let c = w.car_load(tf, x, v);
        values.set(vr.car_immersed, c.immersed);
        let u = w.path_speed(x, w.field.locate(tf));
        let (ur, beta) = loads::relative_wind(u, v, w.params.car.wind_angle);
        let car = CarOut {
            fy: c.fy,
            fz: c.fz,
            mx: c.mx,
            mz: c.mz,
            u,
            ur,
            beta,
        };
        vr.car.write(values, &car);
        if c.clamped && !self.warned_clamp {
            self.warned_clamp = true;
            ctx.warn(&format!(
                "yaw angle {:.1} deg at t = {t} s is outside the C_F/C_M fits' range [{:.1}, {:.1}] \
                 deg: clamped (reported once)",
                beta.to_degrees(),
                w.params.car.beta_min.to_degrees(),
                w.params.car.beta_max.to_degrees()
            ));
        }
        let mid = self.layout.bridge_length() / 2.0;
        let n_mid = (1..=self.layout.girder_points())
            .min_by(|&a, &b| {
                let da = (self.layout.girder_x(a) - mid).abs();
                let db = (self.layout.girder_x(b) - mid).abs();
                da.total_cmp(&db)
            })
            .unwrap_or(1);
        values.set(vr.mon_girder_mid, w.girder_speed(n_mid, tf));
        let top = self.layout.pier_load_points;
        for p in 1..=self.layout.piers() {
            values.set(vr.mon_pier_top[p - 1], w.pier_speed(p, top, tf));
        }
        for n in 1..=self.layout.girder_points() {
            values.set(vr.girder_z[n - 1], w.points[n - 1].z);
        }
        for p in 1..=self.layout.piers() {
            for j in 1..=top {
                let z = self.layout.pier_point_z(j, w.params.pier_heights[p - 1]);
                values.set(vr.pier_z[p - 1][j - 1].z, z);
            }
        }
        values.set(vr.sigma_u, w.sigma_u);
    }

    fn refresh(&mut self, values: &mut Values, ctx: &mut Context) -> Result<(), String> {
        let w = self.ensure_built(values, ctx)?;
        let io = &self.vr.io;
        let (x, v) = (values.get(io.car_x), values.get(io.car_v));
        self.write_outputs(&w, values, ctx.start_time, x, v, ctx);
        Ok(())
    }
}

impl Model for WindFmu {
    fn info() -> ModelInfo {
        ModelInfo {
            name: "wind",
            identifier: "wind",
            description: "Turbulent crosswind (Davenport, coherence, power/log profile) and its \
                          quasi-steady loads on piers, girders and the metro car body",
            can_interpolate_inputs: true,
            variable_step: true,
            default_experiment: Some((0.0, DURATION, 0.001)),
        }
    }

    fn variables(resources: Option<&Path>) -> Result<VariableTable, String> {
        let layout = Layout::from_resources(resources)?;
        Ok(declare(&layout).0)
    }

    fn instantiate(ctx: &mut Context) -> Result<Self, String> {
        let layout = Layout::from_resources(ctx.resources)?;
        let (_, vr) = declare(&layout);
        Ok(WindFmu {
            layout,
            vr,
            built: None,
            warned_clamp: false,
            warned_span: false,
        })
    }

    fn calculate_initial(&mut self, values: &mut Values, ctx: &mut Context) -> Result<(), String> {
        self.refresh(values, ctx)
    }

    fn do_step(
        &mut self,
        values: &mut Values,
        t: f64,
        h: f64,
        ctx: &mut Context,
    ) -> Result<(), String> {
        // Every parameter is fixed, so the wind built at initialization holds for the run.
        let w = match &self.built {
            Some((w, _)) => w.clone(),
            None => self.ensure_built(values, ctx)?,
        };
        // Outputs are for t + h. Inputs hold their values at t; the car's position at t + h
        // follows from its derivative when the host gave one, else from car.v (the port pair
        // body.x, body.v of docs/ports.md is a position and its rate).
        let (xv, vv) = (self.vr.io.car_x, self.vr.io.car_v);
        let x = if values.der(xv) != 0.0 {
            values.real_at(xv, h)
        } else {
            values.real(xv) + values.real(vv) * h
        };
        let v = values.real_at(vv, h);
        self.write_outputs(&w, values, t + h, x, v, ctx);
        Ok(())
    }
}
