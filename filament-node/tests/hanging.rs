//! The hanging filament of Huang, Shin & Sung (2007), the paper's first validation case:
//! L = 1, B = 0.01, Fr = 10, released from rest at 0.1π from the vertical, hinged top, free
//! end, no fluid: X_tt = (T X_s)_s - B X_ssss + Fr ĝ.
//!
//! Reference by a different method: `filament_node::reference`, a chain of rigid rods.

use filament_node::cases::hanging_filament;
use filament_node::reference::{period, rod_chain_tip};
use filament_node::Workspace;

const FR: f64 = 10.0;
const B: f64 = 0.01;

/// Free-end x(t) of the HSS filament with `nodes` nodes, `steps` steps of dt, from rest in the
/// inextensible shape whose angle from the downward vertical is `angle(s)`.
fn filament_tip(
    nodes: usize,
    dt: f64,
    steps: usize,
    angle: impl Fn(f64) -> f64,
    bending: f64,
) -> (Vec<f64>, f64) {
    let mut f = hanging_filament(nodes, bending, FR, angle).unwrap();
    let x0 = f.positions().to_vec();
    let zero = vec![[0.0; 3]; nodes];
    let mut work = Workspace::default();
    let mut tip = vec![x0[nodes - 1][0]];
    let mut worst = 0.0_f64;
    for _ in 0..steps {
        let d = f.step(dt, &zero, &mut work).unwrap();
        assert!(d.finite, "the hanging filament blew up");
        worst = worst.max(d.inextensibility_error);
        tip.push(f.positions()[nodes - 1][0]);
    }
    (tip, worst)
}

#[test]
fn hanging_filament_period_matches_an_independent_rod_chain() {
    let th0 = 0.1 * std::f64::consts::PI;
    let t_end = 5.0;
    // HSS filament: refine Δs and Δt together.
    let runs: Vec<(Vec<f64>, f64, f64)> = [(33, 1e-3), (65, 5e-4), (129, 2.5e-4)]
        .iter()
        .map(|&(n, dt)| {
            let (tip, strain) = filament_tip(n, dt, (t_end / dt) as usize, |_| th0, B);
            let p = period(&tip, dt);
            (tip, p, strain)
        })
        .collect();
    let hss: Vec<(f64, f64)> = runs.iter().map(|r| (r.1, r.2)).collect();
    // The free-end trajectory converges: sampled at the common times t = k·1e-3, the distance to
    // the finest run shrinks as Δs and Δt are halved together (second order: about 4×).
    let gap = |r: usize, stride: usize| -> f64 {
        (0..runs[0].0.len())
            .map(|k| (runs[r].0[k * stride] - runs[2].0[k * 4]).abs())
            .fold(0.0, f64::max)
    };
    let (g0, g1) = (gap(0, 1), gap(1, 2));
    eprintln!(
        "free-end x: max distance to the finest run {g0:.3e} (33 nodes), {g1:.3e} (65 nodes)"
    );
    assert!(
        g1 < 0.5 * g0,
        "the trajectory does not converge: {g0:e} then {g1:e}"
    );
    // Chain of rods: refine the links.
    let dtc = 5e-4;
    let chain: Vec<f64> = [32, 64]
        .iter()
        .map(|&k| {
            period(
                &rod_chain_tip(k, dtc, (t_end / dtc) as usize, th0, B, FR),
                dtc,
            )
        })
        .collect();
    // Both discretisations are second order: extrapolate the chain to K → ∞.
    let reference = chain[1] + (chain[1] - chain[0]) / 3.0;
    eprintln!("hanging filament: HSS periods {hss:?}; chain periods {chain:?}, extrapolated {reference:.5}");
    let converged = (hss[2].0 - hss[1].0).abs() < (hss[1].0 - hss[0].0).abs();
    assert!(
        converged,
        "the HSS period does not converge under refinement: {hss:?}"
    );
    let err = (hss[2].0 / reference - 1.0).abs();
    assert!(
        err < 0.01,
        "HSS period {:.5} vs rod chain {reference:.5}: {:.2}% apart",
        hss[2].0,
        err * 100.0
    );
    // Inextensibility held throughout: the penalty keeps |X_s|² - 1 at O(Δt²|X_ts|²).
    for (_, strain) in &hss {
        assert!(*strain < 1e-3, "strain {strain:e}");
    }
}

/// Bessel function J_n(x) by its power series (|x| ≤ 3 here: 30 terms are exact to round-off).
fn bessel_j(n: u32, x: f64) -> f64 {
    let mut term = (0.5 * x).powi(n as i32) / (1..=n).map(f64::from).product::<f64>();
    let mut sum = term;
    for k in 1..30 {
        term *= -(0.25 * x * x) / (k as f64 * (k + n) as f64);
        sum += term;
    }
    sum
}

#[test]
fn small_amplitude_limp_filament_swings_like_the_hanging_chain() {
    // For B → 0 and small amplitude the first mode of the hanging chain, u(z) = J₀(j z^½) with z
    // the distance from the free end and j = 2.4048, swings with T = 4π/(j √(g/L)).
    let j01 = 2.404825557695773;
    let exact = 4.0 * std::f64::consts::PI / (j01 * FR.sqrt());
    // Start from that mode: slope du/ds = J₁(j √z) j / (2 √z), z = 1 - s, scaled to 0.02 rad.
    let slope = |s: f64| {
        let z = (1.0 - s).max(1e-12);
        bessel_j(1, j01 * z.sqrt()) * j01 / (2.0 * z.sqrt())
    };
    let eps = 0.02 / slope(1.0);
    let p: Vec<f64> = [1e-4, 1e-5]
        .iter()
        .map(|&b| {
            let (tip, _) = filament_tip(129, 2.5e-4, 20_000, |s| eps * slope(s), b);
            period(&tip, 2.5e-4)
        })
        .collect();
    let e: Vec<f64> = p.iter().map(|t| (t / exact - 1.0).abs()).collect();
    eprintln!(
        "limp filament: periods {p:?} for B = 1e-4, 1e-5; hanging chain {exact:.5}; errors {e:?}"
    );
    // The bending correction shrinks with B; what is left is the O(Δs²) = 6e-5 discretisation
    // error and the O(θ²/16) = 2.5e-5 amplitude correction: 5e-4 bounds both with margin.
    assert!(
        e[1] <= e[0],
        "less stiffness did not bring the period closer to the chain's"
    );
    assert!(e[1] < 5e-4, "period {} vs {exact}", p[1]);
}
