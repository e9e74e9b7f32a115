//! The viaduct as a frame model: simply supported box girders on bearings, rigid pier caps,
//! piers fixed at the base; its modes and the modal form of every port.
//!
//! Geometry (docs/ports.md axes): girder span s runs from x = (s − 1)·L to s·L with its
//! bearings on the axes of piers s and s + 1; the girder's centroidal axis and the pier axes
//! lie in the plane y = 0. Each span is fixed longitudinally at its first bearing
//! (x = (s − 1)·L) and slides at the other; both bearings restrain the girder vertically,
//! laterally and in torsion, and leave pitch (ry) and yaw (rz) free. The bearing acts at the
//! girder's soffit, `girder.centroid_height` below its centroid, and sits
//! `cap.height + bearing.height` above the pier top. Pier heights may differ; the girder is
//! still treated as horizontal (the deck grade this implies is neglected).

use crate::fe::{self, Dof, Section, Structure};
use faer::Mat;
use layout::Layout;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// The pier cap as a solid box of reinforced concrete: 2.4 m along x, 8.0 m across, 2.0 m deep,
/// ≈ 96 t (docs/references.md, [E]).
const CAP: (f64, f64, f64, f64) = (2.4, 8.0, 2.0, 96_000.0);

fmi2::variables! {
    /// Handles of the bridge's parameters (the fields of [`Params`]).
    pub struct ParamVars(t, piers: usize);
    /// Every physical parameter of the bridge model (SI units). Defaults are cited per field;
    /// each field is also the FMU parameter named in its attribute.
    #[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
    pub struct Params {
        /// Height of each pier from the fixed base to the top of the pier shaft (under the cap), m.
        /// Default 50 m, the paper's "high pier" (reference paper §4.2; 5 m for the short pier).
        #[fmi(parameter, "pier[{p}].height", "m", for p in piers, desc = "Height of pier p from its fixed base to the underside of the cap (paper: 50 m high, 5 m short pier)", min = 1.0, max = 500.0)]
        pub pier_height: Vec<f64> = 50.0,
        /// Pier Young's modulus, Pa. C40 concrete, 3.25×10⁴ MPa (GB 50010-2010 Table 4.1.5;
        /// docs/references.md).
        #[fmi(parameter, "pier.E", "Pa", desc = "Pier Young's modulus (C40, GB 50010-2010 Table 4.1.5)", min = 1e8, max = 1e12)]
        pub pier_e: f64 = 3.25e10,
        /// Pier shear modulus, Pa: G = 0.4·E (GB 50010-2010 §4.1.8; docs/references.md).
        #[fmi(parameter, "pier.G", "Pa", desc = "Pier shear modulus (0.4 E, GB 50010-2010 4.1.8)", min = 1e8, max = 1e12)]
        pub pier_g: f64 = 0.4 * 3.25e10,
        /// Pier section area, m²: solid 3.8 m × 2.0 m, 7.60 m² (paper Fig. 13; docs/references.md).
        #[fmi(parameter, "pier.A", "m2", desc = "Pier section area (solid 3.8 m x 2.0 m)", min = 1e-3, max = 1000.0)]
        pub pier_area: f64 = 7.60,
        /// Pier second moment for lateral (y) bending, m⁴: 2.0·3.8³/12 = 9.145 (docs/references.md).
        #[fmi(parameter, "pier.I_lat", "m4", desc = "Pier second moment for lateral (y) bending", min = 1e-4, max = 1e4)]
        pub pier_i_lat: f64 = 9.145,
        /// Pier second moment for longitudinal (x) bending, m⁴: 3.8·2.0³/12 = 2.533
        /// (docs/references.md).
        #[fmi(parameter, "pier.I_long", "m4", desc = "Pier second moment for longitudinal (x) bending", min = 1e-4, max = 1e4)]
        pub pier_i_long: f64 = 2.533,
        /// Pier St-Venant torsion constant, m⁴: 6.79 (exact rectangle series; docs/references.md).
        #[fmi(parameter, "pier.J", "m4", desc = "Pier torsion constant", min = 1e-4, max = 1e4)]
        pub pier_j: f64 = 6.79,
        /// Pier mass per unit height, kg/m: 2500 kg/m³ × 7.60 m² = 19 000 (GB 50010 §4.1.8 density;
        /// docs/references.md).
        #[fmi(parameter, "pier.mass_per_length", "kg/m", desc = "Pier mass per unit height", min = 10.0, max = 1e6)]
        pub pier_mass: f64 = 19_000.0,
        /// Pier mass moment of inertia about its axis per unit height, kg·m²/m: ρ(I_lat + I_long)
        /// = 2500 × 11.678 = 29 195 (computed from the rows above).
        #[fmi(parameter, "pier.polar_mass", "kg.m2/m", desc = "Pier mass moment of inertia about its axis per unit height", min = 1.0, max = 1e8)]
        pub pier_polar_mass: f64 = 2500.0 * (9.145 + 2.533),
        /// Target pier element length, m (5 m: 10 elements on a 50 m pier; see the convergence
        /// table in docs/bridge.md).
        #[fmi(parameter, "pier.element_length", "m", desc = "Target pier element length", min = 0.1, max = 100.0)]
        pub pier_element_length: f64 = 5.0,
        /// Pier-cap mass, kg: ≈ 8.0 × 2.4 × 2.0 m of RC ≈ 96 t (docs/references.md, [E]).
        #[fmi(parameter, "cap.mass", "kg", desc = "Pier-cap mass (rigid body above the pier top)", min = 0.0, max = 1e7)]
        pub cap_mass: f64 = CAP.3,
        /// Cap depth, m (2.0 m, docs/references.md [E]); the cap's mass centre is half of it above
        /// the pier top.
        #[fmi(parameter, "cap.height", "m", desc = "Pier-cap depth (mass centre at half of it)", min = 0.0, max = 20.0)]
        pub cap_height: f64 = CAP.2,
        /// Cap moment of inertia about x through its mass centre, kg·m²: solid box of 96 t,
        /// m(b² + c²)/12 over the 8.0 × 2.0 m cross-section (computed from docs/references.md).
        #[fmi(parameter, "cap.Jx", "kg.m2", desc = "Cap moment of inertia about x through its mass centre", min = 0.0, max = 1e10)]
        pub cap_jx: f64 = CAP.3 * (CAP.1 * CAP.1 + CAP.2 * CAP.2) / 12.0,
        /// Cap moment of inertia about y through its mass centre, kg·m² (2.4 × 2.0 m).
        #[fmi(parameter, "cap.Jy", "kg.m2", desc = "Cap moment of inertia about y through its mass centre", min = 0.0, max = 1e10)]
        pub cap_jy: f64 = CAP.3 * (CAP.0 * CAP.0 + CAP.2 * CAP.2) / 12.0,
        /// Cap moment of inertia about z through its mass centre, kg·m² (2.4 × 8.0 m).
        #[fmi(parameter, "cap.Jz", "kg.m2", desc = "Cap moment of inertia about z through its mass centre", min = 0.0, max = 1e10)]
        pub cap_jz: f64 = CAP.3 * (CAP.0 * CAP.0 + CAP.1 * CAP.1) / 12.0,
        /// Bearing height between cap top and girder soffit, m: 0.2 m, typical of GPZ pot bearings
        /// for this load class (JT/T 391 catalogue heights 0.15–0.3 m; [E]).
        #[fmi(parameter, "bearing.height", "m", desc = "Bearing height between cap top and girder soffit", min = 0.0, max = 10.0)]
        pub bearing_height: f64 = 0.2,
        /// Girder Young's modulus, Pa: C50, 3.45×10⁴ MPa (GB 50010-2010 Table 4.1.5; docs/references.md).
        #[fmi(parameter, "girder.E", "Pa", desc = "Girder Young's modulus (C50, GB 50010-2010 Table 4.1.5)", min = 1e8, max = 1e12)]
        pub girder_e: f64 = 3.45e10,
        /// Girder shear modulus, Pa: 0.4·E (GB 50010-2010 §4.1.8).
        #[fmi(parameter, "girder.G", "Pa", desc = "Girder shear modulus (0.4 E)", min = 1e8, max = 1e12)]
        pub girder_g: f64 = 0.4 * 3.45e10,
        /// Girder section area, m² (4.73, representative 9.3 m × 1.8 m single-cell box,
        /// docs/references.md [C]).
        #[fmi(parameter, "girder.A", "m2", desc = "Girder section area", min = 1e-3, max = 1000.0)]
        pub girder_area: f64 = 4.73,
        /// Girder second moment for vertical bending, m⁴ (2.09, docs/references.md [C]).
        #[fmi(parameter, "girder.I_vert", "m4", desc = "Girder second moment for vertical bending", min = 1e-4, max = 1e4)]
        pub girder_i_vert: f64 = 2.09,
        /// Girder second moment for lateral bending, m⁴ (26.1, docs/references.md [C]).
        #[fmi(parameter, "girder.I_lat", "m4", desc = "Girder second moment for lateral bending", min = 1e-4, max = 1e4)]
        pub girder_i_lat: f64 = 26.1,
        /// Girder torsion constant, m⁴ (4.2, Bredt + open parts, docs/references.md [C]).
        #[fmi(parameter, "girder.J", "m4", desc = "Girder torsion constant", min = 1e-4, max = 1e4)]
        pub girder_j: f64 = 4.2,
        /// Girder mass per length including ballastless track and secondary dead load, kg/m:
        /// 12 300 (self weight) + 60 kN/m / g ≈ 18 400 (docs/references.md [C]/[E]).
        #[fmi(parameter, "girder.mass_per_length", "kg/m", desc = "Girder mass per length incl. track and secondary dead load", min = 10.0, max = 1e6)]
        pub girder_mass: f64 = 18_400.0,
        /// Girder mass moment of inertia about its axis per length, kg·m²/m: m(B² + H²)/12 ≈
        /// 1.4×10⁵ (docs/references.md [E]).
        #[fmi(parameter, "girder.polar_mass", "kg.m2/m", desc = "Girder mass moment of inertia about its axis per length", min = 1.0, max = 1e8)]
        pub girder_polar_mass: f64 = 1.4e5,
        /// Height of the girder centroid above its soffit (the bearing level), m: 1.144
        /// (docs/references.md [C]).
        #[fmi(parameter, "girder.centroid_height", "m", desc = "Girder centroid above the soffit (bearing level)", min = 0.0, max = 20.0)]
        pub girder_centroid_height: f64 = 1.144,
        /// Target girder element length, m (1.5 m: 20 elements per 30 m span; see docs/bridge.md).
        #[fmi(parameter, "girder.element_length", "m", desc = "Target girder element length", min = 0.1, max = 100.0)]
        pub girder_element_length: f64 = 1.5,
        /// y of the track centreline relative to the girder's centroidal axis, m: −2.1 (windward
        /// track of a double-line deck with 4.2 m line spacing, docs/references.md [E]; the mean wind
        /// blows towards +y, so the windward side is −y).
        #[fmi(parameter, "track.offset_y", "m", desc = "y of the track centreline from the girder axis (windward track < 0)", min = -50.0, max = 50.0)]
        pub track_offset_y: f64 = -2.1,
        /// Height above the girder centroid of the point where fastener forces act and deck
        /// motion is reported (the deck top), m: 0.656 (docs/references.md [C]).
        #[fmi(parameter, "track.offset_z", "m", desc = "Height of the fastener/deck port point above the girder centroid", min = -20.0, max = 20.0)]
        pub track_offset_z: f64 = 0.656,
        /// Modal damping ratio of every mode, –: 0.02 (docs/references.md: 2 % for concrete metro
        /// viaducts in VBI practice; EN 1991-2 Table 6.6 lower limit 1 %).
        #[fmi(parameter, "damping_ratio", "1", desc = "Modal damping ratio of every mode", min = 0.0, max < 1.0)]
        pub damping_ratio: f64 = 0.02,
        /// Modes with natural frequency up to this are kept, Hz (docs/bridge.md: 30–50 Hz).
        #[fmi(parameter, "cutoff_frequency", "Hz", desc = "Modes up to this frequency are kept", min = 0.1, max = 1000.0)]
        pub cutoff_frequency: f64 = 50.0,
        /// Newmark sub-steps per period of each mode inside a macro step, – (40: period
        /// elongation (ωΔt)²/12 ≈ 0.2 %; Newmark 1959 / Hughes 2000 §9.3).
        #[fmi(parameter, "steps_per_period", "1", desc = "Newmark sub-steps per period of each mode", min = 1.0, max = 1e4)]
        pub steps_per_period: f64 = 40.0,
        /// Factor on the piers' bending stiffnesses E·I (both directions), –: 1, the stated
        /// 3.8 m × 2.0 m solid section. A sensitivity parameter: the paper reports 0.783 Hz for the
        /// high-pier lateral mode, which this model gives only with 3.05 times the section's stiffness
        /// (docs/bridge.md); results with another factor are labelled calibrated, never default.
        #[fmi(parameter, "pier.EI_factor", "1", desc = "Factor on the piers' bending stiffness E*I (1: the stated section; a sensitivity parameter)", min = 0.01, max = 100.0)]
        pub pier_ei_factor: f64 = 1.0,
        /// Fix the pier caps (rigid supports): a verification option for closed-form beam checks.
        #[fmi(parameter, "rigid_piers", "", desc = "Verification option: fix the pier caps (girders on rigid supports)")]
        pub rigid_piers: bool = false,
    }
}

impl Params {
    /// The reference paper's high-pier viaduct for `piers` piers (the FMU's start values).
    pub fn paper(piers: usize) -> Self {
        Params::start_values(piers)
    }

    /// The cap's moments of inertia about x, y, z through its mass centre, kg·m².
    pub fn cap_inertia(&self) -> [f64; 3] {
        [self.cap_jx, self.cap_jy, self.cap_jz]
    }

    fn girder_section(&self) -> Section {
        Section {
            ea: self.girder_e * self.girder_area,
            eiy: self.girder_e * self.girder_i_vert,
            eiz: self.girder_e * self.girder_i_lat,
            gj: self.girder_g * self.girder_j,
            m: self.girder_mass,
            jm: self.girder_polar_mass,
        }
    }

    fn pier_section(&self) -> Section {
        // Vertical element: local y = global y, local z = −global x (fe::rotation), so lateral
        // (y) bending is about local z.
        Section {
            ea: self.pier_e * self.pier_area,
            eiy: self.pier_ei_factor * self.pier_e * self.pier_i_long,
            eiz: self.pier_ei_factor * self.pier_e * self.pier_i_lat,
            gj: self.pier_g * self.pier_j,
            m: self.pier_mass,
            jm: self.pier_polar_mass,
        }
    }

    /// Rejects values no model can use.
    pub fn check(&self, layout: &Layout) -> Result<(), String> {
        if self.pier_height.len() != layout.piers() {
            return Err("one pier height per pier is needed".into());
        }
        let pos = [
            self.pier_e,
            self.pier_g,
            self.pier_area,
            self.pier_i_lat,
            self.pier_i_long,
            self.pier_j,
            self.pier_mass,
            self.pier_polar_mass,
            self.pier_element_length,
            self.girder_e,
            self.girder_g,
            self.girder_area,
            self.girder_i_vert,
            self.girder_i_lat,
            self.girder_j,
            self.girder_mass,
            self.girder_polar_mass,
            self.girder_element_length,
            self.cutoff_frequency,
            self.steps_per_period,
            self.pier_ei_factor,
        ];
        if pos.iter().any(|v| !(v.is_finite() && *v > 0.0)) {
            return Err("section, material, element-length, cut-off, sub-step and pier.EI_factor parameters must be positive".into());
        }
        if self
            .pier_height
            .iter()
            .any(|h| !(h.is_finite() && *h > 0.0))
        {
            return Err("pier heights must be positive".into());
        }
        if !(self.damping_ratio >= 0.0 && self.damping_ratio < 1.0) {
            return Err("damping ratio must be in [0, 1)".into());
        }
        if !(self.cap_mass >= 0.0 && self.cap_height >= 0.0 && self.bearing_height >= 0.0) {
            return Err("cap mass, cap height and bearing height must be ≥ 0".into());
        }
        Ok(())
    }
}

/// Where a port sits in the frame model.
#[derive(Clone, Debug)]
struct Girder {
    /// Element indices of span s, in x order.
    elems: Vec<usize>,
    /// Node indices, in x order.
    nodes: Vec<usize>,
    x0: f64,
    le: f64,
}

#[derive(Clone, Debug)]
struct Pier {
    elems: Vec<usize>,
    nodes: Vec<usize>,
    le: f64,
}

/// The frame model of the viaduct before the eigen solution.
#[derive(Clone, Debug)]
pub struct Frame {
    pub structure: Structure,
    girders: Vec<Girder>,
    piers: Vec<Pier>,
    pub params: Params,
    pub layout: Layout,
}

impl Frame {
    /// Builds nodes, elements, bearings and caps.
    pub fn new(layout: &Layout, p: &Params) -> Result<Frame, String> {
        p.check(layout)?;
        let mut s = Structure::default();
        let len = layout.span_length;
        let mut piers = Vec::new();
        for (i, &h) in p.pier_height.iter().enumerate() {
            let x = layout.pier_x(i + 1);
            if p.rigid_piers {
                // Only the (fixed) cap node: pier modes would otherwise crowd the spectrum.
                let top = s.add_node(x, 0.0, h);
                for c in 0..6 {
                    s.dofs[Structure::dof(top, c)] = Dof::Fixed;
                }
                piers.push(Pier {
                    elems: vec![],
                    nodes: vec![top],
                    le: h,
                });
                continue;
            }
            let ne = ((h / p.pier_element_length).round() as usize).max(1);
            let nodes: Vec<usize> = (0..=ne)
                .map(|k| s.add_node(x, 0.0, h * k as f64 / ne as f64))
                .collect();
            let sec = p.pier_section();
            let elems = (0..ne)
                .map(|k| s.add_element(nodes[k], nodes[k + 1], sec))
                .collect();
            for c in 0..6 {
                s.dofs[Structure::dof(nodes[0], c)] = Dof::Fixed;
            }
            let top = nodes[ne];
            if p.cap_mass > 0.0 {
                s.masses.push((
                    top,
                    [0.0, 0.0, 0.5 * p.cap_height],
                    p.cap_mass,
                    p.cap_inertia(),
                ));
            }
            piers.push(Pier {
                elems,
                nodes,
                le: h / ne as f64,
            });
        }
        let mut girders = Vec::new();
        let ne = ((len / p.girder_element_length).round() as usize).max(2);
        let le = len / ne as f64;
        let d = p.cap_height + p.bearing_height;
        let zc = p.girder_centroid_height;
        for span in 0..layout.spans {
            let x0 = span as f64 * len;
            let nodes: Vec<usize> = (0..=ne)
                .map(|k| s.add_node(x0 + le * k as f64, 0.0, 0.0))
                .collect();
            let sec = p.girder_section();
            let elems = (0..ne)
                .map(|k| s.add_element(nodes[k], nodes[k + 1], sec))
                .collect();
            for (end, g) in [(0usize, nodes[0]), (1, nodes[ne])] {
                let c = *piers[span + end].nodes.last().expect("pier has nodes");
                tie_bearing(&mut s, g, c, d, zc, end == 0);
            }
            girders.push(Girder {
                elems,
                nodes,
                x0,
                le,
            });
        }
        Ok(Frame {
            structure: s,
            girders,
            piers,
            params: p.clone(),
            layout: layout.clone(),
        })
    }

    /// Girder rows (ux, uy, uz, rx at the centroidal axis) at x in span `span` (0-based).
    fn girder_rows(&self, span: usize, x: f64) -> [Vec<(usize, f64)>; 4] {
        let g = &self.girders[span];
        let t = ((x - g.x0) / g.le).clamp(0.0, g.elems.len() as f64);
        let k = (t.floor() as usize).min(g.elems.len() - 1);
        self.structure.point_rows(g.elems[k], t - k as f64)
    }

    /// Pier rows (ux, uy, uz) at height z above the base of pier `pier` (0-based).
    fn pier_rows(&self, pier: usize, z: f64) -> [Vec<(usize, f64)>; 4] {
        let p = &self.piers[pier];
        if p.elems.is_empty() {
            // Rigid piers: loads on them do nothing.
            return Default::default();
        }
        let t = (z / p.le).clamp(0.0, p.elems.len() as f64);
        let k = (t.floor() as usize).min(p.elems.len() - 1);
        self.structure.point_rows(p.elems[k], t - k as f64)
    }

    /// The span (0-based) and the girder rows at a deck x; x on a shared bearing belongs to
    /// the later span.
    fn span_of(&self, x: f64) -> usize {
        ((x / self.layout.span_length).floor().max(0.0) as usize).min(self.layout.spans - 1)
    }
}

/// Ties girder end node `g` to cap node `c` through a bearing at the soffit (zc below the
/// centroid) that sits d above the pier top: vertical, lateral and torsion always; longitudinal
/// when `fixed`. Kinematics: soffit point u_S = u_G + θ_G × (0, 0, −zc), bearing point
/// u_B = u_C + θ_C × (0, 0, d).
fn tie_bearing(s: &mut Structure, g: usize, c: usize, d: f64, zc: f64, fixed: bool) {
    let dg = |k| Structure::dof(g, k);
    let dc = |k| Structure::dof(c, k);
    let cap_free = s.dofs[dc(0)] == Dof::Free;
    let tie = |v: Vec<(usize, f64)>| {
        if cap_free {
            Dof::Tied(v)
        } else {
            // Fixed cap: keep only the girder's own free DOFs.
            let v: Vec<(usize, f64)> = v.into_iter().filter(|&(i, _)| i / 6 == g).collect();
            if v.is_empty() {
                Dof::Fixed
            } else {
                Dof::Tied(v)
            }
        }
    };
    // u_Sz = u_Gz, u_Bz = u_Cz.
    s.dofs[dg(2)] = tie(vec![(dc(2), 1.0)]);
    // Torsion restrained: θ_Gx = θ_Cx.
    s.dofs[dg(3)] = tie(vec![(dc(3), 1.0)]);
    // u_Sy = u_Gy + zc θ_Gx, u_By = u_Cy − d θ_Cx.
    s.dofs[dg(1)] = tie(vec![(dc(1), 1.0), (dc(3), -(d + zc))]);
    if fixed {
        // u_Sx = u_Gx − zc θ_Gy, u_Bx = u_Cx + d θ_Cy.
        s.dofs[dg(0)] = tie(vec![(dc(0), 1.0), (dc(4), d), (dg(4), zc)]);
    }
}

/// Port kinds whose modal rows the FMU needs.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Modal {
    /// Circular frequencies, rad/s, ascending.
    pub omega: Vec<f64>,
    /// One-line description of each mode's shape.
    pub descriptions: Vec<String>,
    /// Kinetic-energy shares of each mode, in the order girder x, y, z, torsion, pier x, y, z,
    /// torsion (they sum to 1).
    pub shares: Vec<[f64; 8]>,
    /// Number of reduced DOFs of the FE model.
    pub dofs: usize,
    /// Fastener rows: for fastener i (0-based) and component c ∈ {Fz/uz, Fy/uy, Mx/rx},
    /// row 3i + c over the modes: deck displacement at the track point = row · q, and the
    /// modal force of that port's load = the same row (work-conjugate).
    pub deck: Vec<Vec<f64>>,
    /// Girder wind-load rows, 3n + c with c ∈ {Fy, Fz, Mx} at the girder axis.
    pub girder: Vec<Vec<f64>>,
    /// Pier wind-load rows, p·J + j (lateral Fy at pier node j of pier p).
    pub pier_load: Vec<Vec<f64>>,
    /// Pier-top lateral displacement rows (pier-top node, y), per pier.
    pub pier_top_uy: Vec<Vec<f64>>,
    /// Mid-span rows at the girder axis: uy and uz per span.
    pub mid_uy: Vec<Vec<f64>>,
    pub mid_uz: Vec<Vec<f64>>,
}

impl Frame {
    /// Solves the eigenproblem and projects every port onto the kept modes.
    pub fn modal(&self) -> Result<Modal, String> {
        let asm = self.structure.assemble();
        let (omega, phi) = fe::modes(&asm.k, &asm.m, self.params.cutoff_frequency)?;
        if omega.is_empty() {
            return Err(format!(
                "no mode below cutoff_frequency = {} Hz",
                self.params.cutoff_frequency
            ));
        }
        let nm = omega.len();
        let project = |raw: &[(usize, f64)]| -> Vec<f64> {
            let mut r = vec![0.0; nm];
            for &(i, a) in raw {
                for &(j, b) in &asm.map[i] {
                    for (m, rm) in r.iter_mut().enumerate() {
                        *rm += a * b * phi[(j, m)];
                    }
                }
            }
            r
        };
        let p = &self.params;
        let l = &self.layout;
        let (ey, ez) = (p.track_offset_y, p.track_offset_z);
        let mut deck = Vec::with_capacity(3 * l.fasteners());
        for i in 1..=l.fasteners() {
            let x = l.fastener_x(i);
            let [_, uy, uz, rx] = self.girder_rows(l.fastener_span(i) - 1, x);
            // Track point at (ey, ez) from the axis: uz_p = uz + ey·rx, uy_p = uy − ez·rx.
            let mut rz = uz.clone();
            rz.extend(rx.iter().map(|&(j, a)| (j, ey * a)));
            let mut ry = uy.clone();
            ry.extend(rx.iter().map(|&(j, a)| (j, -ez * a)));
            deck.push(project(&rz));
            deck.push(project(&ry));
            deck.push(project(&rx));
        }
        let mut girder = Vec::with_capacity(3 * l.girder_points());
        for n in 1..=l.girder_points() {
            let x = l.girder_x(n);
            let [_, uy, uz, rx] = self.girder_rows(self.span_of(x), x);
            girder.push(project(&uy));
            girder.push(project(&uz));
            girder.push(project(&rx));
        }
        let mut pier_load = Vec::new();
        let mut pier_top_uy = Vec::new();
        for (ip, h) in p.pier_height.iter().enumerate() {
            for j in 1..=l.pier_load_points {
                let [_, uy, _, _] = self.pier_rows(ip, l.pier_point_z(j, *h));
                pier_load.push(project(&uy));
            }
            let top = *self.piers[ip].nodes.last().expect("pier has nodes");
            pier_top_uy.push(project(&[(Structure::dof(top, 1), 1.0)]));
        }
        let mut mid_uy = Vec::new();
        let mut mid_uz = Vec::new();
        for s in 0..l.spans {
            let x = (s as f64 + 0.5) * l.span_length;
            let [_, uy, uz, _] = self.girder_rows(s, x);
            mid_uy.push(project(&uy));
            mid_uz.push(project(&uz));
        }
        let (descriptions, shares) = (0..nm).map(|m| self.describe(&asm.map, &phi, m)).unzip();
        Ok(Modal {
            omega,
            descriptions,
            shares,
            dofs: asm.n,
            deck,
            girder,
            pier_load,
            pier_top_uy,
            mid_uy,
            mid_uz,
        })
    }

    /// A one-line description of mode m from the kinetic-energy share of each part and
    /// direction (nodal translations weighted by tributary mass; cap masses with their pier),
    /// and those shares (see [`Modal::shares`]).
    pub fn describe(
        &self,
        map: &[Vec<(usize, f64)>],
        phi: &Mat<f64>,
        m: usize,
    ) -> (String, [f64; 8]) {
        let u = |raw: usize| -> f64 { map[raw].iter().map(|&(j, a)| a * phi[(j, m)]).sum() };
        let p = &self.params;
        // (label, energy)
        let mut parts: Vec<(String, f64)> = Vec::new();
        let names = ["longitudinal (x)", "lateral (y)", "vertical (z)"];
        let mut girder_dir = [0.0; 4];
        let mut span_e = vec![0.0; self.girders.len()];
        for (s, g) in self.girders.iter().enumerate() {
            for (k, &n) in g.nodes.iter().enumerate() {
                let w = if k == 0 || k + 1 == g.nodes.len() {
                    0.5
                } else {
                    1.0
                } * g.le;
                for c in 0..3 {
                    let e = w * p.girder_mass * u(Structure::dof(n, c)).powi(2);
                    girder_dir[c] += e;
                    span_e[s] += e;
                }
                let e = w * p.girder_polar_mass * u(Structure::dof(n, 3)).powi(2);
                girder_dir[3] += e;
                span_e[s] += e;
            }
        }
        let mut pier_dir = [0.0; 4];
        let mut pier_e = vec![0.0; self.piers.len()];
        for (ip, pr) in self.piers.iter().enumerate() {
            for (k, &n) in pr.nodes.iter().enumerate() {
                let last = k + 1 == pr.nodes.len();
                let mut w = if k == 0 || last { 0.5 } else { 1.0 } * pr.le * p.pier_mass;
                if last && !p.rigid_piers {
                    w += p.cap_mass;
                }
                for c in 0..3 {
                    let e = w * u(Structure::dof(n, c)).powi(2);
                    pier_dir[c] += e;
                    pier_e[ip] += e;
                }
                let e = pr.le * p.pier_polar_mass * u(Structure::dof(n, 5)).powi(2);
                pier_dir[3] += e;
                pier_e[ip] += e;
            }
        }
        for c in 0..3 {
            parts.push((format!("girder {}", names[c]), girder_dir[c]));
            parts.push((format!("pier {}", names[c]), pier_dir[c]));
        }
        parts.push(("girder torsion".into(), girder_dir[3]));
        parts.push(("pier torsion".into(), pier_dir[3]));
        let total: f64 = parts
            .iter()
            .map(|p| p.1)
            .sum::<f64>()
            .max(f64::MIN_POSITIVE);
        let mut shares = [0.0; 8];
        for c in 0..4 {
            shares[c] = girder_dir[c] / total;
            shares[4 + c] = pier_dir[c] / total;
        }
        parts.sort_by(|a, b| b.1.total_cmp(&a.1));
        let mut text = String::new();
        for (i, (name, e)) in parts.iter().take(2).enumerate() {
            let share = 100.0 * e / total;
            if i > 0 && share < 5.0 {
                break;
            }
            if i > 0 {
                text.push_str(" + ");
            }
            text.push_str(&format!("{name} {share:.0} %"));
        }
        // Where it happens: the parts carrying > 15 % of the energy, and half-wave counts for
        // girder bending.
        let gsum: f64 = span_e.iter().sum();
        let psum: f64 = pier_e.iter().sum();
        let where_: Vec<String> = span_e
            .iter()
            .enumerate()
            .filter(|(_, e)| **e > 0.15 * total)
            .map(|(s, _)| format!("span {}", s + 1))
            .chain(
                pier_e
                    .iter()
                    .enumerate()
                    .filter(|(_, e)| **e > 0.15 * total)
                    .map(|(ip, _)| format!("pier {}", ip + 1)),
            )
            .collect();
        if !where_.is_empty() {
            text.push_str(&format!("; {}", where_.join(", ")));
        }
        // Half-waves only mean something for girder bending or torsion.
        let longitudinal = girder_dir[0] > girder_dir[1].max(girder_dir[2]).max(girder_dir[3]);
        if gsum > psum && !longitudinal {
            let s = span_e
                .iter()
                .enumerate()
                .max_by(|a, b| a.1.total_cmp(b.1))
                .map(|x| x.0)
                .unwrap_or(0);
            let c = if girder_dir[2] >= girder_dir[1].max(girder_dir[3]) {
                2
            } else if girder_dir[1] >= girder_dir[3] {
                1
            } else {
                3
            };
            let vals: Vec<f64> = self.girders[s]
                .nodes
                .iter()
                .map(|&n| u(Structure::dof(n, c)))
                .collect();
            let peak = vals.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
            let mut waves = 1;
            let mut last = 0.0;
            for v in vals {
                if v.abs() > 0.05 * peak {
                    if last * v < 0.0 {
                        waves += 1;
                    }
                    last = v;
                }
            }
            text.push_str(&format!(", {waves} half-wave(s)"));
        }
        (text, shares)
    }
}

/// f (Hz) of a simply supported Euler–Bernoulli beam, mode j: (j²π / 2L²) √(EI / m̄).
pub fn simply_supported_frequency(j: usize, l: f64, ei: f64, m: f64) -> f64 {
    (j * j) as f64 * PI / (2.0 * l * l) * (ei / m).sqrt()
}
