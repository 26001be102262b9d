//! The filament's hydrodynamic thickness (issue 15).
//!
//! With converged coupling, a line of nodes and ghosts held to the fluid's motion acts as a
//! cylinder whose diameter is set by the kernel and the ghosts, not by the scene's d: about
//! 2.0–2.9 Δx with ghosts at Δx/2 (measured: validation/thickness). Two rules:
//!
//! - `grid`: the markers are held to the fluid (no slip). The filament's hydrodynamic diameter
//!   is the layout's, [`PERPENDICULAR`] Δx and so on, whatever d is; d sets only the
//!   spreading weight and the volume fraction.
//! - `nominal` (asked for by the scene; implicit coupling only): each node slips against the fluid by the
//!   difference between the local mobilities of a cylinder of the scene's d and one of the
//!   layout's. In slender-body theory the diameter enters the velocity of a line of force
//!   density f only through the local term ln(1/d)(I + t t) f/(4πμ) (Batchelor 1970; Keller &
//!   Rubinow 1976), so the slip
//!
//! ```text
//!   U − J u = [ln(d⊥/d)(I − t t) + 2 ln(d∥/d) t t] f / (4πμ)      (f per unit length, on the fluid)
//! ```
//!
//!   gives the line the friction of diameter d at every aspect ratio, to the accuracy that
//!   the layout is a cylinder of diameters d⊥ (perpendicular) and d∥ (axial). The rotation of
//!   the cross-section about a normal, which the ghosts carry and which sets how a filament
//!   aligned with a shear turns out of it (the Jeffery period), slips by a compliance on the
//!   scale of a cross-section's rotational mobility (the two-dimensional rotlet of a cylinder,
//!   1/(π μ d²) per unit length), with one constant k_r:
//!
//! ```text
//!   ω − Ω = k_r m / (π μ d²)                                          (m per unit length, on the fluid)
//! ```
//!
//!   (k_r = 1 − (d/d_r)² would be the difference of two cylinders' cross-sections; the
//!   measured k_r is larger: most of the aligned filament's torque reaches the fluid through
//!   the centre line's forces the couples induce, not through the couples themselves.)
//!
//! d⊥ and d∥ (in Δx) and k_r are measured once, for ghosts at Δx/2, at L/d = 16 and d = Δx,
//! by the scripts in validation/thickness, and checked there at the other aspect ratios. The
//! constants hold at d = Δx only: d⊥ and d∥ also absorb the layout's extra length (the kernel
//! reaches past the end nodes, 1.4 Δx in all), which does not scale with d, so at d = 1.5 Δx
//! the friction is 2–9 % off and the Jeffery r_e 20 % (measured). The rule therefore needs
//! Δx = d: it ties the grid to the diameter, as the paper's grid does.

use serde::{Deserialize, Serialize};

/// How the filament's hydrodynamic thickness is set.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Thickness {
    /// The marker layout's own thickness, whatever d is (no slip).
    Grid,
    /// The scene's d, by the slip of the module documentation.
    Nominal,
}

/// The ghost radius (in Δx) at which the layout diameters below were measured.
pub const CALIBRATED_GHOST_RADIUS: f64 = 0.5;
/// Perpendicular translation: the layout acts as a cylinder of this diameter (in Δx).
pub const PERPENDICULAR: f64 = 1.85;
/// Axial translation.
pub const AXIAL: f64 = 1.66;
/// The compliance constant k_r of the cross-section's rotation.
pub const ROTATION: f64 = 2.21;
/// The `grid` rule's filament (no slip), ghosts at Δx/2: the diameters of the cylinders with
/// its perpendicular and axial friction at L/d = 16 (in Δx; measured, validation/thickness:
/// 2.40 / 2.24 / 2.17 and 2.11 / 2.05 / 2.01 at L/d = 8 / 16 / 24).
pub const GRID_PERPENDICULAR: f64 = 2.24;
pub const GRID_AXIAL: f64 = 2.05;
/// Where the constants come from, for `cosim check` and the scene documentation.
pub const ORIGIN: &str = "validation/thickness/calibrate.py: held rods at Re = 0.01, \
     L/d = 16, d = Δx, ghosts at Δx/2, boxes 2, 3 and 4 L extrapolated";

/// The slip mobilities per unit length of the `nominal` rule: velocity per force per length,
/// rotation rate per couple per length (in the fluid's units, ρ = 1, μ = 1/Re).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Compliance {
    /// ln(d⊥/d)/(4πμ), acting on the force normal to the tangent.
    pub perpendicular: f64,
    /// 2 ln(d∥/d)/(4πμ), on the force along the tangent.
    pub axial: f64,
    /// k_r/(πμd²), on the couple normal to the tangent.
    pub rotation: f64,
}

/// Why a scene cannot have the `nominal` thickness.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ThicknessError {
    #[error(
        "filaments.diameter = {diameter} cannot be represented on a grid of Δx = {dx} (d = \
         {ratio} Δx) by the nominal thickness rule: it is calibrated at d = Δx only (at d = 1.5 \
         Δx its friction is 2–9 % and its Jeffery r_e 20 % off: validation/thickness); the rule \
         needs Δx = d = {diameter}, or `thickness = \"grid\"`"
    )]
    GridNotDiameter { diameter: f64, dx: f64, ratio: f64 },
    #[error(
        "filaments.thickness_constants: the layout diameters {perpendicular} Δx and {axial} Δx \
         must be at least d = {ratio} Δx (a slip can make the line thinner, not thicker)"
    )]
    TooThick {
        perpendicular: f64,
        axial: f64,
        ratio: f64,
    },
    #[error(
        "filaments.ghost_radius = {value} Δx: the nominal thickness rule is calibrated for \
         ghosts at {CALIBRATED_GHOST_RADIUS} Δx only; set ghost_radius = \
         {CALIBRATED_GHOST_RADIUS} or `thickness = \"grid\"`"
    )]
    Uncalibrated { value: f64 },
}

/// The rule's constants: the layout's diameters in Δx (perpendicular, axial) and k_r.
pub const CALIBRATED: [f64; 3] = [PERPENDICULAR, AXIAL, ROTATION];

/// How far d may be from Δx (relative) and still be the grid's spacing, and Δy, Δz from Δx
/// and the cells still cubic: round-off of size/cells.
pub const DIAMETER_TOLERANCE: f64 = 1e-9;

/// The `nominal` rule's slip mobilities for diameter `d` on a grid `dx`, at Reynolds number
/// `reynolds` (μ = 1/Re), with ghosts at `ghost_radius` Δx. With `constants` absent the
/// calibrated ones ([`CALIBRATED`]), which hold at d = Δx only; constants a calibration gives
/// are taken at any d they can represent (d at most both layout diameters). Refused where the
/// rule cannot represent d.
pub fn compliance(
    d: f64,
    dx: f64,
    reynolds: f64,
    ghost_radius: f64,
    constants: Option<[f64; 3]>,
) -> Result<Compliance, ThicknessError> {
    if ghost_radius != CALIBRATED_GHOST_RADIUS {
        return Err(ThicknessError::Uncalibrated {
            value: ghost_radius,
        });
    }
    let layout = match constants {
        None => {
            // Written so that a NaN d is refused too.
            let on_grid = (d - dx).abs() <= DIAMETER_TOLERANCE * dx;
            if !on_grid {
                return Err(ThicknessError::GridNotDiameter {
                    diameter: d,
                    dx,
                    ratio: d / dx,
                });
            }
            CALIBRATED
        }
        Some(c) => {
            let thick_enough = d <= c[0].min(c[1]) * dx;
            if !thick_enough {
                return Err(ThicknessError::TooThick {
                    perpendicular: c[0],
                    axial: c[1],
                    ratio: d / dx,
                });
            }
            c
        }
    };
    let four_pi_mu = 4.0 * std::f64::consts::PI / reynolds;
    let [perpendicular, axial, k_r] = layout;
    Ok(Compliance {
        perpendicular: (perpendicular * dx / d).ln() / four_pi_mu,
        axial: 2.0 * (axial * dx / d).ln() / four_pi_mu,
        rotation: 4.0 * k_r / (d * d * four_pi_mu),
    })
}

/// One line for `cosim check`: the rule, its constants and their origin, and the aspect
/// ratio the fluid sees (ghosts at `ghost_radius` Δx; `constants` a calibration's, if given).
pub fn describe(
    rule: Thickness,
    length: f64,
    d: f64,
    dx: f64,
    ghost_radius: f64,
    constants: Option<[f64; 3]>,
) -> String {
    match rule {
        Thickness::Grid if ghost_radius == CALIBRATED_GHOST_RADIUS => format!(
            "thickness: grid (no slip): the filament acts as a cylinder of {GRID_PERPENDICULAR} \
             Δx = {:.4} across ({GRID_AXIAL} Δx along), not d = {d}: effective aspect ratio \
             {:.2} (nominal {:.2}; measured in validation/thickness); `thickness = \
             \"nominal\"` gives it the hydrodynamics of d",
            GRID_PERPENDICULAR * dx,
            length / (GRID_PERPENDICULAR * dx),
            length / d
        ),
        Thickness::Grid => format!(
            "thickness: grid (no slip): the filament's hydrodynamic diameter is set by the \
             kernel and the ghosts at {ghost_radius} Δx, not by d = {d}, and is not measured \
             for this ghost radius (at {CALIBRATED_GHOST_RADIUS} Δx it is {GRID_PERPENDICULAR} \
             Δx: validation/thickness)"
        ),
        Thickness::Nominal => {
            let [p, a, k] = constants.unwrap_or(CALIBRATED);
            let origin = match constants {
                None => format!("constants from {ORIGIN}"),
                Some(_) => "constants given by the scene (a calibration's, not validated)".into(),
            };
            format!(
                "thickness: nominal: each node slips by the mobility difference between the \
                 layout's cylinder (d⊥ = {p} Δx, d∥ = {a} Δx) and d = {d}, its cross-section's \
                 rotation by k_r = {k} times a rotlet's mobility: effective aspect ratio {:.2}; \
                 {origin}",
                length / d
            )
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn the_slip_is_the_difference_of_two_cylinders_local_mobilities() {
        // Re = 0.5 (μ = 2), Δx = 0.1, d = 0.1: ln(d⊥/d)/(8π), 2 ln(d∥/d)/(8π) and
        // k_r/(2π d²), from the formulas of the module documentation.
        let c = compliance(0.1, 0.1, 0.5, 0.5, None).unwrap();
        let rel = |a: f64, b: f64| ((a - b) / b).abs();
        assert!(rel(c.perpendicular, PERPENDICULAR.ln() / (8.0 * PI)) < 1e-14);
        assert!(rel(c.axial, 2.0 * AXIAL.ln() / (8.0 * PI)) < 1e-14);
        assert!(rel(c.rotation, ROTATION * 100.0 / (2.0 * PI)) < 1e-14);
        // With layout diameters equal to d the slip vanishes.
        let c = compliance(0.1, 0.1, 1.0, 0.5, Some([1.0, 1.0, 0.0])).unwrap();
        assert!(c.perpendicular.abs() < 1e-15 && c.axial.abs() < 1e-15 && c.rotation == 0.0);
    }

    #[test]
    fn check_states_the_aspect_ratio_the_fluid_sees_under_each_rule() {
        // L = 1 on Δx = d = 1/16: the grid rule's filament is a cylinder of 2.24 Δx, aspect
        // ratio 16/2.24 = 7.14; the nominal rule's is d's, 16; at other ghost radii the grid
        // rule's diameter is not measured.
        let dx = 1.0 / 16.0;
        let grid = describe(Thickness::Grid, 1.0, dx, dx, 0.5, None);
        assert!(
            grid.contains("effective aspect ratio 7.14 (nominal 16.00"),
            "{grid}"
        );
        let nominal = describe(Thickness::Nominal, 1.0, dx, dx, 0.5, None);
        assert!(
            nominal.contains("effective aspect ratio 16.00"),
            "{nominal}"
        );
        assert!(
            nominal.contains("k_r = 2.21") && nominal.contains(ORIGIN),
            "{nominal}"
        );
        let other = describe(Thickness::Grid, 1.0, dx, dx, 1.0, None);
        assert!(
            other.contains("not measured for this ghost radius"),
            "{other}"
        );
        let given = describe(Thickness::Nominal, 1.0, dx, dx, 0.5, Some([2.0, 1.5, 3.0]));
        assert!(
            given.contains("d⊥ = 2 Δx, d∥ = 1.5 Δx") && given.contains("k_r = 3 times"),
            "{given}"
        );
    }

    #[test]
    fn a_diameter_the_rule_cannot_represent_is_refused_naming_what_it_needs() {
        for d in [0.15, 0.05, 0.1 * (1.0 + 1e-8)] {
            let e = compliance(d, 0.1, 1.0, 0.5, None).unwrap_err();
            let msg = e.to_string();
            assert!(msg.contains(&format!("filaments.diameter = {d}")), "{msg}");
            assert!(msg.contains("Δx = 0.1"), "{msg}");
            assert!(msg.contains(&format!("needs Δx = d = {d}")), "{msg}");
        }
        // Round-off of size/cells is d = Δx.
        assert!(compliance(0.1 * (1.0 + 1e-12), 0.1, 1.0, 0.5, None).is_ok());
        // A calibration's constants are taken at another d/Δx, while d is at most the
        // layout's diameters.
        assert!(compliance(0.15, 0.1, 1.0, 0.5, Some(CALIBRATED)).is_ok());
        let e = compliance(0.17, 0.1, 1.0, 0.5, Some(CALIBRATED)).unwrap_err();
        assert!(matches!(e, ThicknessError::TooThick { .. }), "{e}");
        let e = compliance(0.1, 0.1, 1.0, 1.0, None).unwrap_err();
        assert_eq!(e, ThicknessError::Uncalibrated { value: 1.0 });
        assert!(e.to_string().contains("ghost_radius = 1"), "{e}");
    }
}
