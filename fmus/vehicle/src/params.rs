//! Vehicle parameter sets. Every value is SI (kg, kg·m², m, N/m, N·s/m, N·m/rad).
//!
//! Two sets, selected by the FMU parameter `parameter_set`:
//! - `paper`: the reference paper's Table 3 read literally (car 35.443 t, CG 1.929 m, frame
//!   4.007 t, wheelset 1.878 t, wheel Ø 840 mm, bogie centres 12.6 m, wheelbase 2.3 m,
//!   transverse span 1.493 m taken as the lateral spacing of both suspension stages,
//!   primary 0.34 MN/m vertical and 0.22 MN/m longitudinal/lateral per axle box, secondary
//!   0.34 MN/m vertical and 0.15 MN/m longitudinal/lateral per air spring). Values the paper
//!   does not give (inertias, dampers, heights, anti-roll bar) come from the Hangzhou Line 1
//!   B-type trailer (Hindawi MPE 2020, art. 1584624, Table 6) and the Manchester benchmark
//!   vehicle (Iwnicki 1998, VSD 30:295; as listed in docs/vehicle.md).
//! - `b-type`: the Hangzhou Line 1 B-type trailer at AW2 (same source, Table 6) with its own
//!   masses, inertias and primary stiffnesses (6.6/5.2/1.7 MN/m per axle box), and the
//!   Manchester benchmark's secondary suspension, dampers, heights and spacings where Table 6
//!   stops.
//!
//! docs/vehicle.md argues that Table 3's primary values look like secondary ones; the
//! `paper` set keeps them as printed so that their effect can be shown against `b-type`.

use serde::{Deserialize, Serialize};

macro_rules! params {
    ($( $field:ident, $name:literal, $unit:literal, $paper:expr, $btype:expr, [$($range:tt)*], $doc:literal; )*) => {
        /// All vehicle parameters (see the module doc for the sources of both sets).
        #[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
        pub struct VehicleParams {
            $( #[doc = $doc] pub $field: f64, )*
        }

        /// One overridable parameter: FMU name, unit, description and its value in both sets.
        pub struct ParamInfo {
            /// FMU parameter name.
            pub name: &'static str,
            /// SI unit.
            pub unit: &'static str,
            /// Description with its source.
            pub doc: &'static str,
            /// Value in the `paper` set.
            pub paper: f64,
            /// Value in the `b-type` set.
            pub btype: f64,
        }

        /// The table of overridable parameters, in declaration order.
        pub const PARAMS: &[ParamInfo] = &[
            $( ParamInfo { name: $name, unit: $unit, doc: $doc, paper: $paper, btype: $btype }, )*
        ];

        fmi2::variables! {
            /// The FMU parameters of [`VehicleParams`], one per field: the start value is the
            /// default set's (`def`), the description gives both sets' values.
            pub struct ParamVars(t, def: &VehicleParams) {
                $(
                    #[doc = $doc]
                    #[fmi(parameter, $name, $unit, text = format!("{} paper: {}, b-type: {}", $doc, $paper, $btype), $($range)*)]
                    pub $field: f64 = def.$field,
                )*
            }
        }

        impl ParamVars {
            /// The parameters of set `chosen`, except where the host set a value other than the
            /// start value (the `default` set's): that value wins. The values are in their
            /// declared ranges (the layer refuses others at initialization).
            pub fn read_over(
                &self,
                values: &fmi2::Values,
                mut chosen: VehicleParams,
                default: &VehicleParams,
            ) -> VehicleParams {
                $(
                    let x = values.get(self.$field);
                    if x != default.$field {
                        chosen.$field = x;
                    }
                )*
                chosen
            }
        }

        impl VehicleParams {
            /// The `paper` set.
            pub fn paper() -> Self {
                VehicleParams { $( $field: $paper, )* }
            }
            /// The `b-type` set.
            pub fn b_type() -> Self {
                VehicleParams { $( $field: $btype, )* }
            }
            /// Mutable access by FMU name.
            pub fn get_mut(&mut self, name: &str) -> Option<&mut f64> {
                match name {
                    $( $name => Some(&mut self.$field), )*
                    _ => None,
                }
            }
        }
    };
}

params! {
    m_c, "car.m", "kg", 35443.0, 35800.0, [min = 1e3, max = 1e6],
        "Car-body mass. paper: Table 3; b-type: Hangzhou B trailer AW2 (MPE 2020/1584624 Tab. 6).";
    ix_c, "car.Ix", "kg.m2", 29335.0, 29335.0, [min = 1e2, max = 1e8],
        "Car-body roll inertia: Hangzhou B trailer AW2 (MPE 2020/1584624 Tab. 6).";
    iy_c, "car.Iy", "kg.m2", 1202387.0, 1202387.0, [min = 1e2, max = 1e8],
        "Car-body pitch inertia: Hangzhou B trailer AW2 (MPE 2020/1584624 Tab. 6).";
    iz_c, "car.Iz", "kg.m2", 1192428.0, 1192428.0, [min = 1e2, max = 1e8],
        "Car-body yaw inertia: Hangzhou B trailer AW2 (MPE 2020/1584624 Tab. 6).";
    h_c, "car.h", "m", 1.929, 1.929, [min > 0.0, max = 10.0],
        "Car-body mass-centre height above rail top: paper Table 3 (both sets; Tab. 6 gives none).";
    m_f, "frame.m", "kg", 4007.0, 2560.0, [min = 10.0, max = 1e5],
        "Bogie-frame mass. paper: Table 3; b-type: Hangzhou B trailer (Tab. 6).";
    ix_f, "frame.Ix", "kg.m2", 1050.0, 1050.0, [min = 1.0, max = 1e6],
        "Bogie-frame roll inertia: Hangzhou B trailer (Tab. 6).";
    iy_f, "frame.Iy", "kg.m2", 1750.0, 1750.0, [min = 1.0, max = 1e6],
        "Bogie-frame pitch inertia: Hangzhou B trailer (Tab. 6).";
    iz_f, "frame.Iz", "kg.m2", 1980.0, 1980.0, [min = 1.0, max = 1e6],
        "Bogie-frame yaw inertia: Hangzhou B trailer (Tab. 6).";
    h_f, "frame.h", "m", 0.6, 0.6, [min > 0.0, max = 5.0],
        "Bogie-frame mass-centre height above rail top: Manchester benchmark (Iwnicki 1998).";
    m_w, "wheelset.m", "kg", 1878.0, 1420.0, [min = 10.0, max = 1e5],
        "Wheelset mass incl. axle boxes. paper: Table 3; b-type: Hangzhou B trailer (Tab. 6).";
    ix_w, "wheelset.Ix", "kg.m2", 739.0, 739.0, [min = 1.0, max = 1e5],
        "Wheelset roll inertia: Hangzhou B trailer (Tab. 6).";
    iy_w, "wheelset.Iy", "kg.m2", 96.0, 96.0, [min = 1.0, max = 1e5],
        "Wheelset spin (pitch) inertia: Hangzhou B trailer (Tab. 6).";
    iz_w, "wheelset.Iz", "kg.m2", 751.0, 751.0, [min = 1.0, max = 1e5],
        "Wheelset yaw inertia: Hangzhou B trailer (Tab. 6).";
    r0, "wheel.r0", "m", 0.42, 0.42, [min = 0.3, max = 0.65],
        "Nominal rolling radius: paper Table 3 (840 mm wheel).";
    lc, "bogie.lc", "m", 6.3, 6.3, [min > 0.0, max = 50.0],
        "Half bogie-centre distance: paper Table 3 (12.6 m).";
    lw, "bogie.lw", "m", 1.15, 1.15, [min > 0.0, max = 10.0],
        "Half wheelbase: paper Table 3 (2.3 m).";
    b1, "prim.b", "m", 0.7465, 1.0, [min > 0.0, max = 5.0],
        "Half lateral spacing of the primary springs. paper: transverse span 1.493 m / 2 (docs/vehicle.md); b-type: Manchester 1.0 m.";
    b2, "sec.b", "m", 0.7465, 1.0, [min > 0.0, max = 5.0],
        "Half lateral spacing of the air springs. paper: 1.493 m / 2; b-type: Manchester 1.0 m.";
    h_s, "sec.h", "m", 0.8275, 0.8275, [min = 0.0, max = 10.0],
        "Height of the secondary suspension plane above rail top: Manchester benchmark.";
    kpx, "prim.kx", "N/m", 0.22e6, 6.6e6, [min = 1e4, max = 1e10],
        "Primary longitudinal stiffness per axle box. paper: Table 3 kpxy; b-type: Tab. 6.";
    kpy, "prim.ky", "N/m", 0.22e6, 5.2e6, [min = 1e4, max = 1e10],
        "Primary lateral stiffness per axle box. paper: Table 3 kpxy; b-type: Tab. 6.";
    kpz, "prim.kz", "N/m", 0.34e6, 1.7e6, [min = 1e4, max = 1e10],
        "Primary vertical stiffness per axle box. paper: Table 3 kpz; b-type: Tab. 6.";
    cpx, "prim.cx", "N.s/m", 15e3, 15e3, [min = 0.0, max = 1e6],
        "Primary longitudinal damping per axle box: Manchester benchmark.";
    cpy, "prim.cy", "N.s/m", 2e3, 2e3, [min = 0.0, max = 1e6],
        "Primary lateral damping per axle box: Manchester benchmark.";
    cpz, "prim.cz", "N.s/m", 4e3, 4e3, [min = 0.0, max = 1e6],
        "Primary vertical damping per axle box: Manchester benchmark.";
    ksx, "sec.kx", "N/m", 0.15e6, 0.21e6, [min = 1e4, max = 1e10],
        "Secondary longitudinal stiffness per air spring. paper: Table 3 ksxy; b-type: Tab. 6.";
    ksy, "sec.ky", "N/m", 0.15e6, 0.16e6, [min = 1e4, max = 1e10],
        "Secondary lateral stiffness per air spring. paper: Table 3 ksxy; b-type: Manchester.";
    ksz, "sec.kz", "N/m", 0.34e6, 0.43e6, [min = 1e4, max = 1e10],
        "Secondary vertical stiffness per air spring. paper: Table 3 ksz; b-type: Manchester.";
    csx, "sec.cx", "N.s/m", 0.0, 0.0, [min = 0.0, max = 1e6],
        "Secondary longitudinal damping per side (none in the Manchester benchmark).";
    csy, "sec.cy", "N.s/m", 32e3, 32e3, [min = 0.0, max = 1e6],
        "Secondary lateral damping per bogie side: Manchester benchmark.";
    csz, "sec.cz", "N.s/m", 20e3, 20e3, [min = 0.0, max = 1e6],
        "Secondary vertical damping per bogie side: Manchester benchmark.";
    k_arb, "sec.k_arb", "N.m/rad", 0.94e6, 0.94e6, [min = 0.0, max = 1e10],
        "Anti-roll bar roll stiffness per bogie: Manchester benchmark (940 kN·m/rad).";
    j_ab, "axlebox.J", "kg.m2", 10.0, 10.0, [min = 1.0, max = 1e4],
        "Axle-box pitch inertia about the axle: [E] estimate (≈ 120 kg box, 0.3 m gyration radius).";
    k_ab, "axlebox.k", "N.m/rad", 1.0e5, 1.0e5, [min = 0.0, max = 1e7],
        "Rotational restraint of the axle box by its positioning arm, about the axle: [E] estimate.";
    c_ab, "axlebox.c", "N.m.s/rad", 200.0, 200.0, [min = 0.0, max = 1e4],
        "Rotational damping of the axle-box positioning arm: [E] estimate.";
    bump_gap, "sec.bump_gap", "m", 0.025, 0.025, [min = 0.0, max = 1.0],
        "Free lateral clearance of the secondary bump stops: Manchester benchmark (±25 mm).";
    bump_k, "sec.bump_k", "N/m3", 4.0e9, 4.0e9, [min = 0.0, max = 1e14],
        "Cubic stiffness of the bump stop beyond the clearance, F = k (|d| − gap)³: [C] fit to the Manchester table (600 N at 30 mm, 230 kN at 65 mm).";
    bump_h, "sec.bump_h", "m", 0.65, 0.65, [min = 0.0, max = 10.0],
        "Height of the bump stops above rail top: Manchester benchmark.";
    c_trac, "traction.c", "N.s/m", 1.0e5, 1.0e5, [min = 0.0, max = 1e7],
        "Speed governor: longitudinal damping of the car body against the nominal speed (traction/ATO holding V; [E] ≈ 2 × vehicle mass per second).";
    floor_y, "floor.y", "m", 1.0, 1.0, [min = -10.0, max = 10.0],
        "Lateral offset of the floor points floor[b] from the centreline (docs/ports.md: 1 m).";
    floor_h, "floor.h", "m", 1.1, 1.1, [min = -10.0, max = 10.0],
        "Height of the floor points above rail top: [E] typical metro floor height 1.1 m.";
    mu, "mu", "1", 0.3, 0.3, [min = 0.0, max = 2.0],
        "Wheel–rail friction coefficient (docs/vehicle.md default).";
    e_steel, "contact.E", "Pa", 2.059e11, 2.059e11, [min = 1e9, max = 1e13],
        "Young's modulus of wheel and rail steel: Zhai (docs/references.md).";
    nu_steel, "contact.nu", "1", 0.3, 0.3, [min = 0.0, max < 0.5],
        "Poisson ratio of wheel and rail steel (docs/references.md).";
    hertz_g, "contact.G", "m/N^(2/3)", 4.265e-8, 4.265e-8, [min = 1e-9, max = 1e-6],
        "Hertz constant G = 3.86 R^-0.115 x 1e-8 for a worn-type tread at R = 0.42 m (paper Eq. 7).";
    gauge, "track.gauge", "m", 1.435, 1.435, [min > 0.0, max = 3.0],
        "Track gauge (docs/references.md).";
    back_to_back, "wheel.back_to_back", "m", 1.360, 1.360, [min > 0.0, max = 3.0],
        "Wheel back-to-back distance for the S1002 wheel: 1360 mm (EN 13715 pairing; Manchester benchmark, docs/vehicle.md); tape circles 70 mm outside.";
    cant, "track.cant", "rad", 0.025, 0.025, [min = 0.0, max = 0.05],
        "Rail inclination 1/40 (docs/references.md).";
}

/// Standard gravity, m/s².
pub const G: f64 = 9.81;

impl VehicleParams {
    /// The set called `name` (`paper` or `b-type`).
    pub fn by_name(name: &str) -> Result<Self, String> {
        match name.trim().to_ascii_lowercase().as_str() {
            "paper" | "" => Ok(Self::paper()),
            "b-type" | "btype" | "b_type" => Ok(Self::b_type()),
            other => Err(format!(
                "parameter_set '{other}' unknown (use 'paper' or 'b-type')"
            )),
        }
    }

    /// Total vehicle mass, kg.
    pub fn total_mass(&self) -> f64 {
        self.m_c + 2.0 * self.m_f + 4.0 * self.m_w
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sets_differ_where_sources_differ_and_names_are_unique() {
        let p = VehicleParams::paper();
        let b = VehicleParams::b_type();
        assert_eq!(p.m_c, 35443.0);
        assert_eq!(b.kpz, 1.7e6);
        // Paper axle load (docs/vehicle.md): 12.74 t.
        assert!((p.total_mass() / 4.0 - 12740.0).abs() < 5.0);
        let mut names: Vec<_> = PARAMS.iter().map(|p| p.name).collect();
        names.sort();
        names.dedup();
        assert_eq!(names.len(), PARAMS.len());
        let mut q = VehicleParams::paper();
        *q.get_mut("prim.kz").unwrap() = 1.0;
        assert_eq!(q.kpz, 1.0);
    }
}
