//! Which models a scene switches on, and why: what `cosim check` states, so that a scene runs
//! with no more model than it needs and a missing one is visible before the run.

use interfaces::scene::{FilamentModel, FilamentScene, Implementation, Scene};

/// The elastoviscous number below which a straight fibre in shear cannot buckle, μ̄ =
/// 8π μ γ̇ L⁴ / (E I ln(e ε⁻²)) < 306.4 with ε = d/(2L) (Becker & Shelley 2001, PRL 87, 198301):
/// `cosim check` proposes the rigid model there. Measured against the flexible model
/// (validation/rigid, one fibre's Jeffery orbit at L/d = 8): the period is within 1 % of the
/// rigid one's down to μ̄ ≈ 520 (−0.70 %, end-to-end shortened by 0.16 % at most), and misses
/// by 3.9 % at μ̄ ≈ 1560, where the fibre buckles to 0.66 L; so the theory's bound is the
/// conservative one.
pub const BUCKLING_ELASTOVISCOUS: f64 = 306.4;

/// S = (π/4) d² Re B / (γ̇ L⁴): bending over the shear's viscous load in the scene's units (the
/// paper's B̃ where L = γ̇ = 1); None without a fluid, a diameter or a shear.
pub fn stiffness(s: &Scene, fs: &FilamentScene) -> Option<f64> {
    let f = s.fluid.as_ref()?;
    let d = fs.diameter?;
    (f.shear_rate != 0.0).then(|| {
        std::f64::consts::FRAC_PI_4 * d * d * f.reynolds * fs.bending
            / (f.shear_rate.abs() * fs.length.powi(4))
    })
}

/// μ̄ of [`BUCKLING_ELASTOVISCOUS`] = 8π / (S ln(e (2L/d)²)) (infinite for B = 0).
pub fn elastoviscous(s: &Scene, fs: &FilamentScene) -> Option<f64> {
    let k = stiffness(s, fs)?;
    let d = fs.diameter?;
    let log = 1.0 + 2.0 * (2.0 * fs.length / d).ln();
    Some(8.0 * std::f64::consts::PI / (k * log))
}

/// Which filament model runs, and whether another would do.
fn filament_model(s: &Scene, fs: &FilamentScene) -> String {
    if let Some(f) = &fs.fmu {
        return format!(
            "filament model: the FMI 3.0 FMU {f} (filaments.fmu, relative to the scene), hosted \
             by fmu-node: its variables are the ports (docs/fmi.md)"
        );
    }
    if let Some(c) = &fs.command {
        return format!(
            "filament model: an external program, `{}` (filaments.command), run in the scene's \
             directory with the node arguments",
            c.join(" ")
        );
    }
    let mu = elastoviscous(s, fs);
    let free = fs.ends == [interfaces::scene::EndKind::Free; 2];
    let c = BUCKLING_ELASTOVISCOUS;
    match (fs.implementation, mu) {
        (Implementation::Flexible, Some(m)) if m < c && free => format!(
            "filament model: flexible (filament-node), as the scene asks; but the filaments are \
             effectively rigid: elastoviscous number μ̄ = {m:.1} < {c}, below which a fibre in \
             shear cannot buckle (Becker & Shelley 2001; measured: the period within 1 % of the \
             rigid model's up to μ̄ ≈ 520, validation/rigid): implementation = \"rigid\" would \
             do, stable at larger Δt"
        ),
        (Implementation::Flexible, Some(m)) => format!(
            "filament model: flexible (filament-node): the filaments can bend, μ̄ = {m:.1}{}",
            if free {
                format!(" ≥ {c}, where a fibre in shear buckles")
            } else {
                ", and are anchored (a rigid fibre is free)".into()
            }
        ),
        (Implementation::Flexible, None) => {
            "filament model: flexible (filament-node), inextensible Euler–Bernoulli filaments"
                .into()
        }
        (Implementation::Rigid, Some(m)) if m >= c => format!(
            "filament model: rigid (rigid-fibre-node), as the scene asks; but μ̄ = {m:.1} ≥ \
             {c}: these fibres can buckle in the shear, which the rigid model leaves out \
             (implementation = \"flexible\" models it)"
        ),
        (Implementation::Rigid, _) => format!(
            "filament model: rigid (rigid-fibre-node), 6-DOF rigid fibres{}: no bending, the \
             bending stiffness B is not used",
            mu.map_or(String::new(), |m| format!(
                " (μ̄ = {m:.1} < {c}: they could not buckle)"
            ))
        ),
    }
}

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
        (Some(f), Some(dx)) => {
            out.push(format!(
                "coupling: on, immersed boundary with 5 markers a node (the node and 4 ghosts \
                 at r = {} = {} Δx, whose couple turns the filament with the flow's rotation); {}",
                fs.ghost_radius * dx,
                fs.ghost_radius,
                match f.wall_stencil {
                    interfaces::scene::WallStencil::Renormalised => {
                        "at the walls v's stencil renormalised (a marker on a wall still moves \
                         with a fifth of v one cell in)"
                    }
                    interfaces::scene::WallStencil::Image => {
                        "at the walls v's stencil with odd images (v vanishes on a wall: the \
                         flow carries no marker through it)"
                    }
                }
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
    out.push(filament_model(s, fs));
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
    out.push(
        if fs.implementation == Implementation::Rigid && fs.command.is_none() {
            "bending: not modelled (rigid fibres)".into()
        } else if fs.bending == 0.0 {
            "bending: off (B = 0: a limp chain held only by its tension)".into()
        } else {
            format!("bending: on, B = {}", fs.bending)
        },
    );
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

#[cfg(test)]
mod tests {
    use super::*;

    /// One fibre (L = 1, d = 1/16) in Couette flow at Re 0.1, γ̇ = 1, with bending B.
    fn scene(bending: f64, implementation: &str, shear: f64) -> Scene {
        let text = format!(
            "[run]\nname = \"m\"\nsteps = 1\ndt = 0.001\n[fluid]\ncells = [32, 32, 32]\n\
             size = [2.0, 2.0, 2.0]\nreynolds = 0.1\nshear_rate = {shear}\n[filaments]\n\
             implementation = \"{implementation}\"\nmodel = \"neutrally-buoyant\"\nnodes = 17\n\
             length = 1.0\nbending = {bending}\ndiameter = 0.0625\nghost_radius = 0.5\n\
             [[filaments.placement]]\nstart = [0.5, 1.0, 1.0]\ndirection = [1.0, 0.0, 0.0]\n"
        );
        Scene::from_toml(&text).unwrap()
    }

    /// Becker & Shelley's μ̄ = 8π μ γ̇ L⁴ / (E I ln(e ε⁻²)), ε = a/L, a = d/2, in the scene's
    /// units: μ = 1/Re, E I = (π/4) d² B (the filament equation is per (π/4) d² of fluid).
    fn becker_shelley(bending: f64) -> f64 {
        let (re, d, l, shear) = (0.1, 0.0625, 1.0, 1.0);
        let ei = std::f64::consts::FRAC_PI_4 * d * d * bending;
        let eps: f64 = (d / 2.0) / l;
        8.0 * std::f64::consts::PI * (1.0 / re) * shear * l.powi(4)
            / (ei * (std::f64::consts::E / (eps * eps)).ln())
    }

    fn line(s: &Scene) -> String {
        summary(s)
            .into_iter()
            .find(|l| l.starts_with("filament model"))
            .unwrap()
    }

    #[test]
    fn the_elastoviscous_number_is_becker_and_shelleys() {
        for b in [0.5, 6.52, 150.0] {
            let s = scene(b, "flexible", 1.0);
            let got = elastoviscous(&s, s.filaments.as_ref().unwrap()).unwrap();
            let want = becker_shelley(b);
            assert!(
                (got - want).abs() < 1e-12 * want,
                "B = {b}: {got} against {want}"
            );
        }
        let s = scene(150.0, "flexible", 0.0);
        assert_eq!(elastoviscous(&s, s.filaments.as_ref().unwrap()), None);
    }

    #[test]
    fn check_proposes_the_rigid_model_below_the_buckling_threshold_only() {
        // B = 150: μ̄ = 68.9, rigid would do.
        let l = line(&scene(150.0, "flexible", 1.0));
        assert!(
            l.contains("effectively rigid") && l.contains("μ̄ = 68.9"),
            "{l}"
        );
        // B = 20: μ̄ = 517 > 306.4, the flexible model is needed.
        let l = line(&scene(20.0, "flexible", 1.0));
        assert!(
            l.contains("can bend") && !l.contains("rigid\" would"),
            "{l}"
        );
        // Asked for rigid where fibres can buckle: said so.
        let l = line(&scene(20.0, "rigid", 1.0));
        assert!(l.contains("can buckle"), "{l}");
        let l = line(&scene(150.0, "rigid", 1.0));
        assert!(l.contains("could not buckle"), "{l}");
        // Without shear there is no load to compare with: no proposal.
        let l = line(&scene(150.0, "flexible", 0.0));
        assert!(!l.contains("effectively rigid"), "{l}");
        // The threshold itself: just below and just above.
        let at = |mu: f64| becker_shelley(1.0) / mu;
        assert!(
            line(&scene(at(BUCKLING_ELASTOVISCOUS * 0.99), "flexible", 1.0))
                .contains("effectively rigid")
        );
        assert!(
            line(&scene(at(BUCKLING_ELASTOVISCOUS * 1.01), "flexible", 1.0)).contains("can bend")
        );
    }
}
