//! Which models a scene switches on, and why: what `cosim check` states, so that a scene runs
//! with no more model than it needs and a missing one is visible before the run.

use interfaces::scene::{FilamentModel, Scene};

/// One line per model: on or off, and the reason.
pub fn summary(s: &Scene) -> Vec<String> {
    let mut out = vec![];
    let n = s.filament_count();
    match &s.fluid {
        Some(f) => out.push(format!(
            "fluid: on, Navier–Stokes at Re = {}; plane Couette walls at y = 0 and {} moving at \
             ∓{} (γ̇ = {})",
            f.reynolds,
            f.size[1],
            0.5 * f.shear_rate * f.size[1],
            f.shear_rate
        )),
        None => out.push("fluid: off (no [fluid] section): the filaments move in vacuum".into()),
    }
    let Some(fs) = &s.filaments else {
        out.push("filaments: none (no [filaments] section): the fluid alone".into());
        return out;
    };
    match (&s.fluid, s.dx()) {
        (Some(_), Some(dx)) => {
            out.push(format!(
                "coupling: on, immersed boundary with 5 markers a node (the node and 4 ghosts \
                 at r = {} = {} Δx, whose couple turns the filament with the flow's rotation)",
                fs.ghost_radius * dx,
                fs.ghost_radius
            ));
            if let Some(d) = fs.diameter {
                out.push(interfaces::thickness::describe(
                    fs.thickness,
                    fs.length,
                    d,
                    dx,
                    fs.ghost_radius,
                    fs.thickness_constants,
                ));
            }
            let c = &s.coupling;
            out.push(match c.scheme {
                interfaces::coupling::Scheme::Implicit => format!(
                    "coupling scheme: implicit, each step iterated until the slip is within {} \
                     of the velocity scale {} (at most {} iterations, {:?} acceleration, on \
                     divergence: {:?})",
                    c.tolerance,
                    s.velocity_scale(),
                    c.max_iterations,
                    c.acceleration,
                    c.on_divergence
                ),
                interfaces::coupling::Scheme::Explicit => "coupling scheme: explicit, the \
                     paper's one-shot direct forcing: a penalty whose force depends on Δt"
                    .into(),
            });
        }
        _ => out.push("coupling: off (no fluid)".into()),
    }
    out.push(match fs.model {
        FilamentModel::NeutrallyBuoyant => "filament inertia: neutrally buoyant (ρ_s = ρ_f, \
             eq. Eul_Ber_mod): the filament carries the inertia of the fluid it displaces"
            .into(),
        FilamentModel::Inertial => format!(
            "filament inertia: its own, (ρ_f/A_f − ρ)/ρ = {}",
            fs.inertia_coefficient.unwrap_or(1.0)
        ),
    });
    out.push(if fs.gravity == [0.0; 3] {
        match fs.model {
            FilamentModel::NeutrallyBuoyant => {
                "gravity: off (neutrally buoyant: weight and buoyancy cancel)".into()
            }
            FilamentModel::Inertial => "gravity: off (g = 0)".into(),
        }
    } else {
        format!("gravity: on, g = {:?}", fs.gravity)
    });
    out.push(if fs.bending == 0.0 {
        "bending: off (B = 0: a limp chain held only by its tension)".into()
    } else {
        format!("bending: on, B = {}", fs.bending)
    });
    if let Some(sp) = &fs.suspension {
        let phi = match (fs.diameter, &s.fluid) {
            (Some(d), Some(f)) => interfaces::scene::volume_fraction(n, fs.length, d, f.size),
            _ => f64::NAN,
        };
        out.push(format!(
            "placement: random suspension of {n} filaments, φ = {phi:.4}, seed {}, gap ≥ {} d",
            sp.seed, sp.min_gap
        ));
    }
    // The paper's concentrated regime: n L³ / V > L/d, where contacts dominate.
    let crowding = match (&s.fluid, fs.diameter) {
        (Some(f), Some(d)) => {
            let v = f.size[0] * f.size[1] * f.size[2];
            Some((n as f64 * fs.length.powi(3) / v, fs.length / d))
        }
        _ => None,
    };
    out.push(match (&fs.interactions, n, crowding) {
        (None, 1, _) => "interactions: off (a single filament has no partner)".into(),
        (None, _, Some((c, limit))) if c > limit => format!(
            "interactions: off, but n L³/V = {c:.1} is above L/d = {limit} (the concentrated \
             regime, where the paper needs lubrication and contacts): add [filaments.interactions]"
        ),
        (None, _, Some((c, limit))) => format!(
            "interactions: off (n L³/V = {c:.2}, below L/d = {limit}: dilute; filaments that \
             meet are not kept apart)"
        ),
        (None, _, None) => "interactions: off (not requested)".into(),
        (Some(it), _, _) => {
            let partners = if n == 1 {
                " (a single filament: with the walls only)"
            } else {
                ""
            };
            let repulsion = if it.repulsion {
                format!("Morse repulsion to r_e = {} d", it.repulsion_cutoff)
            } else {
                "no repulsion".into()
            };
            let lubrication = if it.lubrication {
                format!("lubrication below h = {} d", it.activation_gap)
            } else {
                "no lubrication".into()
            };
            format!(
                "interactions: on{partners}, {lubrication}, {repulsion}, friction {}, pair-list \
                 skin {} d",
                it.friction, it.skin
            )
        }
    });
    if fs.substeps > 1 {
        out.push(format!(
            "filament sub-steps: {} per fluid step (the filament's own stability limit)",
            fs.substeps
        ));
    }
    out
}
