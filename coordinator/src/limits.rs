//! The time-step limits of a scene, as `cosim check` states them: the advective CFL at the wall
//! speed, the filaments' own limit and the contacts' limit, each with the measurement it rests
//! on; a warning where Δt exceeds what was measured stable, and a refusal where it is far beyond
//! every limit. Pure: the scene in, lines and a verdict out.
//!
//! Measured (validation/speed-accuracy, the campaign's reduced box 2.5 × 3 × 2.5 L on the
//! paper's Δx = L/16, φ = 0.053 and 0.106, Morse D_e = 0.1, implicit coupling; Δt doubled from 1e-3 to
//! 3.2e-2, to t = 6): what fails first in a suspension is a contact at a wall or between
//! filaments, the explicit Morse repulsion and lubrication — a marker thrown through a wall —
//! at a wall CFL of 0.1–0.38, while one filament alone at Re 10 runs stably at a wall CFL of
//! 1.5 (Δt 6.4e-2) and the fluid alone to 2.06 (validation/fluid/stability.md). Weakening the
//! repulsion tenfold at Δt 1.6e-2 (Re 10) does not save the run: the marker then goes through
//! the wall at step 197 instead of 153; without repulsion a filament placed near a wall drifts
//! through it by t ≈ 0.5 at any Δt. Over a long run a rarer, closer contact can fail at a Δt
//! that passed to t = 20: the campaign's nominal Re 10, φ 0.053, B̃ 0.5 case at 8e-3 threw a
//! marker to y = 70 at t = 154 (validation/speed-accuracy/long_runs.md): that kind is listed
//! stable to 4e-3 and failing at 8e-3.

use interfaces::scene::Scene;
use interfaces::thickness::Thickness;

/// The largest Δt measured stable on a suspension with contacts, and the first that failed, for
/// a thickness rule at a Reynolds number and volume fraction (validation/speed-accuracy/table.md,
/// both B̃ 0.005 and 0.5: the smaller of the two where they differ).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measured {
    pub thickness: Thickness,
    pub reynolds: f64,
    pub volume_fraction: f64,
    pub stable: f64,
    pub failed: f64,
}

pub const MEASURED: [Measured; 8] = [
    // To t = 20 it ran at 8e-3 and failed at 1.6e-2; at 8e-3 it failed at t = 154.
    Measured {
        thickness: Thickness::Nominal,
        reynolds: 10.0,
        volume_fraction: 0.053,
        stable: 4e-3,
        failed: 8e-3,
    },
    Measured {
        thickness: Thickness::Nominal,
        reynolds: 10.0,
        volume_fraction: 0.106,
        stable: 4e-3,
        failed: 8e-3,
    },
    Measured {
        thickness: Thickness::Grid,
        reynolds: 10.0,
        volume_fraction: 0.053,
        stable: 4e-3,
        failed: 8e-3,
    },
    Measured {
        thickness: Thickness::Nominal,
        reynolds: 0.1,
        volume_fraction: 0.053,
        stable: 4e-3,
        failed: 8e-3,
    },
    Measured {
        thickness: Thickness::Grid,
        reynolds: 0.1,
        volume_fraction: 0.053,
        stable: 2e-3,
        failed: 4e-3,
    },
    // At φ 0.106 the grid rule at Re 10 fails from 4e-3 (B̃ 0.005; B̃ 0.5 from 1.6e-2) and the
    // nominal one at Re 0.1 from 4e-3 (B̃ 0.5; B̃ 0.005 from 8e-3).
    Measured {
        thickness: Thickness::Grid,
        reynolds: 10.0,
        volume_fraction: 0.106,
        stable: 2e-3,
        failed: 4e-3,
    },
    Measured {
        thickness: Thickness::Nominal,
        reynolds: 0.1,
        volume_fraction: 0.106,
        stable: 2e-3,
        failed: 4e-3,
    },
    // The grid rule at Re 0.1 fails from 2e-3 at both B̃, and runs at 1e-3.
    Measured {
        thickness: Thickness::Grid,
        reynolds: 0.1,
        volume_fraction: 0.106,
        stable: 1e-3,
        failed: 2e-3,
    },
];

/// The wall CFL beyond which a suspension with contacts is refused: 2.6 times the largest
/// measured first failure (0.38, Re 10 under the nominal rule), far beyond every limit
/// measured.
pub const REFUSED_CFL: f64 = 1.0;

/// The advective CFL at the wall speed: (γ̇ L_y / 2 + the frame's speed) Δt / min Δ.
pub fn wall_cfl(s: &Scene) -> Option<(f64, f64)> {
    let f = s.fluid.as_ref()?;
    let h = (0..3)
        .map(|k| f.size[k] / f.cells[k] as f64)
        .fold(f64::INFINITY, f64::min);
    let frame = f.frame_velocity[0].hypot(f.frame_velocity[1]);
    let speed = 0.5 * f.shear_rate.abs() * f.size[1] + frame;
    Some((speed, speed * s.run.dt / h))
}

/// Whether the scene's filaments touch each other or the walls through the contact forces.
fn has_contacts(s: &Scene) -> bool {
    s.fluid.is_some()
        && s.filaments
            .as_ref()
            .is_some_and(|f| f.interactions.is_some() && f.diameter.is_some())
}

/// The measured limit of the scene's thickness rule nearest its Reynolds number (in log Re;
/// between two as far, the smaller stable Δt), at the smallest measured volume fraction not
/// below the scene's (the largest measured where the scene's is beyond them, or unknown: a
/// crowded suspension fails at a smaller Δt).
pub fn measured_for(s: &Scene) -> Option<Measured> {
    let f = s.fluid.as_ref()?;
    let fs = s.filaments.as_ref()?;
    let phi = fs
        .suspension
        .as_ref()
        .and_then(|p| p.volume_fraction)
        .unwrap_or(f64::INFINITY);
    let of_rule = || MEASURED.iter().filter(|m| m.thickness == fs.thickness);
    let distance = |m: &Measured| (m.reynolds.ln() - f.reynolds.ln()).abs();
    let nearest = of_rule().map(distance).fold(f64::INFINITY, f64::min);
    let at_re: Vec<&Measured> = of_rule().filter(|m| distance(m) == nearest).collect();
    let crowded = at_re.iter().map(|m| m.volume_fraction).fold(0.0, f64::max);
    let phi = at_re
        .iter()
        .map(|m| m.volume_fraction)
        .filter(|&v| v >= phi)
        .fold(crowded, f64::min);
    at_re
        .into_iter()
        .filter(|m| m.volume_fraction == phi)
        .min_by(|a, b| a.stable.total_cmp(&b.stable))
        .copied()
}

fn rule(t: Thickness) -> &'static str {
    match t {
        Thickness::Grid => "grid",
        Thickness::Nominal => "nominal",
    }
}

/// What `cosim check` says of the time step: the lines, and the warnings.
pub fn describe(s: &Scene) -> (Vec<String>, Vec<String>) {
    let (mut lines, mut warnings) = (vec![], vec![]);
    let dt = s.run.dt;
    if let Some((speed, c)) = wall_cfl(s) {
        lines.push(format!(
            "advective CFL at the wall speed {speed}: {c:.3} (the fluid alone measured stable to \
             2.06 at Re 10, Δx = L/16: validation/fluid/stability.md)"
        ));
        if c > 1.0 && !has_contacts(s) {
            warnings.push(format!(
                "Δt = {dt}: the wall CFL is {c:.2} > 1; the markers near the walls move more \
                 than a cell a step"
            ));
        }
    }
    if s.filaments.is_some() && s.fluid.is_some() {
        lines.push(
            "one filament alone: stable to Δt = 6.4e-2 at Re 10, B̃ 0.5 (wall CFL 1.5, implicit \
             coupling: validation/speed-accuracy), to 0.25 at Re 10 and 0.5 at Re 0.1 with the \
             explicit coupling (validation/stability)"
                .into(),
        );
    }
    if has_contacts(s) {
        if let Some(m) = measured_for(s) {
            lines.push(format!(
                "contacts (explicit Morse repulsion and lubrication, what fails first): measured \
                 stable to Δt = {} under the {} rule at Re {}, φ {}, failing at {} (a marker \
                 thrown through a wall or out of the channel; validation/speed-accuracy)",
                m.stable,
                rule(m.thickness),
                m.reynolds,
                m.volume_fraction,
                m.failed
            ));
            if dt > m.stable {
                warnings.push(format!(
                    "Δt = {dt} exceeds the largest measured stable for suspensions with contacts \
                     under the {} rule at Re {} ({}; the first failure {}): the contact \
                     forces may throw a filament through a wall",
                    rule(m.thickness),
                    m.reynolds,
                    m.stable,
                    m.failed
                ));
            }
        }
    }
    (lines, warnings)
}

/// Why the scene's Δt is refused, if it is far beyond every limit: a suspension with contacts
/// at a wall CFL above [`REFUSED_CFL`].
pub fn refusal(s: &Scene) -> Option<String> {
    let (speed, c) = wall_cfl(s)?;
    (has_contacts(s) && c > REFUSED_CFL).then(|| {
        let h = s.run.dt / c * REFUSED_CFL;
        format!(
            "run.dt = {}: the advective CFL at the wall speed {speed} is {c:.2}, beyond \
             {REFUSED_CFL} for filaments with contacts (Δt must be ≤ {h:.3e}; the contacts \
             were measured to fail from a CFL of 0.1–0.38: validation/speed-accuracy)",
            s.run.dt
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const SUSPENSION: &str = include_str!("../../scenes/suspension-reduced.toml");

    fn scene(dt: f64, extra: &str) -> Scene {
        let text = SUSPENSION.replace("dt = 0.001", &format!("dt = {dt}"));
        let text = text.replace(
            "ghost_radius = 0.5\n",
            &format!("ghost_radius = 0.5\n{extra}"),
        );
        Scene::from_toml(&text).unwrap()
    }

    #[test]
    fn the_wall_cfl_is_the_wall_speed_times_dt_over_the_finest_spacing() {
        // L_y = 3 at γ̇ = 1: walls at ∓1.5; Δx = Δy = Δz = 1/16.
        let (speed, c) = wall_cfl(&scene(8e-3, "")).unwrap();
        assert_eq!(speed, 1.5);
        assert!((c - 1.5 * 8e-3 * 16.0).abs() < 1e-12, "{c}");
    }

    #[test]
    fn a_suspension_far_beyond_every_limit_is_refused_naming_the_field_and_the_bound() {
        // CFL 2.4 at Δt 0.1 (the "valid" scene that failed at step 88).
        let why = refusal(&scene(0.1, "")).expect("refused");
        assert!(
            why.starts_with("run.dt = 0.1:") && why.contains("2.40"),
            "{why}"
        );
        assert!(why.contains("4.167e-2"), "the largest Δt allowed: {why}");
        // Just below CFL 1 it runs, with a warning.
        let s = scene(0.04, "");
        assert!(refusal(&s).is_none());
        assert!(!describe(&s).1.is_empty());
    }

    #[test]
    fn beyond_the_measured_stable_step_the_contacts_are_named_in_a_warning() {
        let nominal = "thickness = \"nominal\"\n";
        let at = |dt: f64, re: &str| {
            let mut s = scene(dt, nominal);
            s.fluid.as_mut().unwrap().reynolds = re.parse().unwrap();
            describe(&s).1
        };
        // Re 10 under the nominal rule: stable to 4e-3, failed at 8e-3 (at t = 154).
        assert!(at(4e-3, "10").is_empty());
        let w = at(6e-3, "10");
        assert!(
            w.len() == 1 && w[0].contains("contact") && w[0].contains("0.004"),
            "{w:?}"
        );
        // Re 0.1: stable to 4e-3.
        assert!(at(4e-3, "0.1").is_empty());
        assert_eq!(at(6e-3, "0.1").len(), 1);
        // Re 1 lies as far from both in log Re: the smaller measured limit, Re 0.1's.
        assert_eq!(at(6e-3, "1").len(), 1);
        // At φ 0.106, Re 10 fails from 8e-3: stable to 4e-3.
        let crowded_under = |rule: &str, dt: f64| {
            let mut s = scene(dt, rule);
            s.fluid.as_mut().unwrap().reynolds = 10.0;
            s.filaments
                .as_mut()
                .unwrap()
                .suspension
                .as_mut()
                .unwrap()
                .volume_fraction = Some(0.1);
            describe(&s).1
        };
        let crowded = |dt: f64| crowded_under(nominal, dt);
        assert!(crowded(4e-3).is_empty());
        assert_eq!(crowded(6e-3).len(), 1);
        // There the grid rule fails from 4e-3 at Re 10 (B̃ 0.005): stable to 2e-3.
        let grid = |dt: f64| crowded_under("thickness = \"grid\"\n", dt);
        assert!(grid(2e-3).is_empty());
        let w = grid(3e-3);
        assert!(w.len() == 1 && w[0].contains("0.002"), "{w:?}");
    }

    #[test]
    fn filaments_without_contacts_are_warned_of_a_large_cfl_not_refused() {
        let text = SUSPENSION
            .replace("dt = 0.001", "dt = 0.1")
            .replace("[filaments.interactions]", "[not_interactions]")
            .replace("repulsion_strength = 0.1", "");
        let text = text.replace("[not_interactions]\n", "");
        let s = Scene::from_toml(&text).unwrap();
        assert!(refusal(&s).is_none());
        let (_, w) = describe(&s);
        assert!(w.len() == 1 && w[0].contains("CFL is 2.40"), "{w:?}");
    }
}
