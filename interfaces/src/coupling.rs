//! The coupling scheme between the nodes within one time window (a step), in the terms of
//! preCICE: explicit (one exchange per step, the paper's one-shot direct forcing) or implicit
//! (the exchange is repeated from the step's start until the convergence measure holds, then the
//! step is committed), and the acceleration of the implicit fixed point x = H(x).
//!
//! ```toml
//! [coupling]
//! scheme = "implicit"        # or "explicit"
//! tolerance = 1e-3           # relative slip: rms |U − J u| over the velocity scale
//! max_iterations = 100       # per step (an impulsive start takes 40–60)
//! acceleration = "iqn-ils"   # "none" | "aitken" | "iqn-ils"
//! initial_relaxation = 1.0   # ω of the first iteration (Aitken, and IQN-ILS with no columns)
//! reuse = 4                  # IQN-ILS: past steps whose columns are reused
//! filter = 1e-8              # IQN-ILS: QR filter, a column is dropped where |R_ii| < filter ‖v_i‖
//! max_columns = 16           # IQN-ILS: the newest columns used in one update
//! on_divergence = "fail"     # or "continue": commit the last iterate and count it
//! ```
//!
//! Pure numerics: [`decide`] is the scheme's choice after an iteration, [`Accelerator`] the
//! acceleration (no acceleration: x_{k+1} = H(x_k); Aitken after Küttler & Wall, Arch. Comput.
//! Mech. 15 (2008) 61; IQN-ILS after Degroote, Bathe & Vierendeels, Comput. Struct. 87 (2009)
//! 793, with the reuse of past windows and a QR filter as in preCICE's `src/acceleration/`).

use crate::scene::SceneError;
use crate::state::{StateReader, StateWriter};
use crate::LifecycleError;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Scheme {
    /// Iterate every step until the slip holds the tolerance.
    #[default]
    Implicit,
    /// One exchange per step (the paper's one-shot direct forcing), kept for comparison.
    Explicit,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum AccelerationKind {
    None,
    Aitken,
    #[default]
    IqnIls,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum OnDivergence {
    /// The run stops, naming the node, step, iteration and residual.
    #[default]
    Fail,
    /// The last iterate is committed and counted (`coupling.unconverged_steps`).
    Continue,
}

/// The `[coupling]` table of a scene.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CouplingScene {
    #[serde(default)]
    pub scheme: Scheme,
    #[serde(default = "default_tolerance")]
    pub tolerance: f64,
    #[serde(default = "default_max_iterations")]
    pub max_iterations: u32,
    #[serde(default)]
    pub acceleration: AccelerationKind,
    #[serde(default = "default_relaxation")]
    pub initial_relaxation: f64,
    #[serde(default = "default_reuse")]
    pub reuse: usize,
    #[serde(default = "default_filter")]
    pub filter: f64,
    /// IQN-ILS: the most columns (newest first) in one least-squares problem.
    #[serde(default = "default_max_columns")]
    pub max_columns: usize,
    #[serde(default)]
    pub on_divergence: OnDivergence,
}

fn default_tolerance() -> f64 {
    1e-3
}
fn default_max_iterations() -> u32 {
    100
}
fn default_relaxation() -> f64 {
    1.0
}
fn default_reuse() -> usize {
    4
}
fn default_max_columns() -> usize {
    16
}
fn default_filter() -> f64 {
    1e-8
}

impl Default for CouplingScene {
    fn default() -> CouplingScene {
        CouplingScene {
            scheme: Scheme::default(),
            tolerance: default_tolerance(),
            max_iterations: default_max_iterations(),
            acceleration: AccelerationKind::default(),
            initial_relaxation: default_relaxation(),
            reuse: default_reuse(),
            filter: default_filter(),
            max_columns: default_max_columns(),
            on_divergence: OnDivergence::default(),
        }
    }
}

/// Most iterations a step may take, and most past windows IQN-ILS may reuse.
pub const MAX_ITERATIONS: u32 = 10_000;
pub const MAX_REUSE: usize = 100;
pub const MAX_COLUMNS: usize = 1000;

fn invalid(path: &str, value: impl std::fmt::Debug, allowed: &str) -> SceneError {
    SceneError::Invalid {
        path: format!("coupling.{path}"),
        value: format!("{value:?}"),
        allowed: allowed.into(),
    }
}

impl CouplingScene {
    pub fn validate(&self) -> Result<(), SceneError> {
        let t = self.tolerance;
        if !(t.is_finite() && t > 0.0 && t < 1.0) {
            return Err(invalid("tolerance", t, "must be in (0, 1)"));
        }
        if !(1..=MAX_ITERATIONS).contains(&self.max_iterations) {
            return Err(invalid(
                "max_iterations",
                self.max_iterations,
                &format!("must be in [1, {MAX_ITERATIONS}]"),
            ));
        }
        let w = self.initial_relaxation;
        if !(w.is_finite() && w > 0.0 && w <= 2.0) {
            return Err(invalid("initial_relaxation", w, "must be in (0, 2]"));
        }
        if self.reuse > MAX_REUSE {
            return Err(invalid(
                "reuse",
                self.reuse,
                &format!("must be in [0, {MAX_REUSE}]"),
            ));
        }
        let f = self.filter;
        if !(f.is_finite() && f > 0.0 && f < 1.0) {
            return Err(invalid("filter", f, "must be in (0, 1)"));
        }
        if !(1..=MAX_COLUMNS).contains(&self.max_columns) {
            return Err(invalid(
                "max_columns",
                self.max_columns,
                &format!("must be in [1, {MAX_COLUMNS}]"),
            ));
        }
        Ok(())
    }

    pub fn is_implicit(&self) -> bool {
        self.scheme == Scheme::Implicit
    }
}

/// What the scheme does after iteration `k` of a step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Decision {
    /// Keep the iterate and go on to the next step.
    Commit,
    /// Go back to the step's start and iterate again.
    Repeat,
    /// The iterations ran out (or the residual is not finite) before the tolerance held.
    Diverged,
}

/// The scheme's choice after iteration `iteration` (0 for the first) left the convergence
/// measure `residual`.
pub fn decide(c: &CouplingScene, iteration: u32, residual: f64) -> Decision {
    match c.scheme {
        Scheme::Explicit => Decision::Commit,
        Scheme::Implicit if !residual.is_finite() => Decision::Diverged,
        Scheme::Implicit if residual <= c.tolerance => Decision::Commit,
        Scheme::Implicit if iteration + 1 >= c.max_iterations => Decision::Diverged,
        Scheme::Implicit => Decision::Repeat,
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn norm(a: &[f64]) -> f64 {
    dot(a, a).sqrt()
}

fn minus(a: &[f64], b: &[f64]) -> Vec<f64> {
    a.iter().zip(b).map(|(x, y)| x - y).collect()
}

/// The acceleration of the fixed point x = H(x) of one node's coupling data, window after
/// window. Per iteration, [`Accelerator::observe`] takes x_k and H(x_k), and
/// [`Accelerator::next_iterate`] gives x_{k+1} when another iteration follows
/// ([`Accelerator::next`] does both); at the start of each window [`Accelerator::new_window`].
#[derive(Debug, Clone)]
pub struct Accelerator {
    kind: AccelerationKind,
    relaxation: f64,
    reuse: usize,
    filter: f64,
    max_columns: usize,
    /// This window's previous residual r_{k-1} = H(x_{k-1}) − x_{k-1} and H(x_{k-1}).
    previous: Option<(Vec<f64>, Vec<f64>)>,
    /// The iterate last observed, until its successor is computed.
    latest: Option<Vec<f64>>,
    /// Aitken's ω of the previous iteration.
    omega: f64,
    /// IQN-ILS columns of this window: (Δr, ΔH), newest last.
    columns: Vec<(Vec<f64>, Vec<f64>)>,
    /// Those of past windows, newest first.
    past: VecDeque<Vec<(Vec<f64>, Vec<f64>)>>,
    /// Columns the filter kept in the last least-squares problem.
    kept: usize,
}

/// A Householder QR factorisation of a tall matrix on one thread. faer's parallel
/// factorisation splits its sums by the thread count, so that the least squares (and with it
/// every iterate of the coupling) would change in the last bits with the threads a node runs;
/// on one thread it does not. The matrix is m × c with c ≤ the accelerator's columns (tens).
struct SerialQr {
    /// The Householder basis (unit lower trapezoidal, m × c) and its block coefficients.
    basis: faer::Mat<f64>,
    coefficients: faer::Mat<f64>,
    /// R, c × c upper triangular.
    r: faer::Mat<f64>,
}

impl SerialQr {
    fn new(mut a: faer::Mat<f64>) -> SerialQr {
        use faer::dyn_stack::{MemBuffer, MemStack};
        use faer::linalg::qr::no_pivoting::factor;
        let (m, n) = a.shape();
        assert!(m >= n, "a tall matrix");
        let block = factor::recommended_block_size::<f64>(m, n);
        let mut coefficients = faer::Mat::zeros(block, n);
        let params = Default::default();
        let scratch = factor::qr_in_place_scratch::<f64>(m, n, block, faer::Par::Seq, params);
        factor::qr_in_place(
            a.as_mut(),
            coefficients.as_mut(),
            faer::Par::Seq,
            MemStack::new(&mut MemBuffer::new(scratch)),
            params,
        );
        // Split as faer's own solver does: R from the upper triangle, the basis below it.
        let r = faer::Mat::from_fn(n, n, |i, j| if i <= j { a[(i, j)] } else { 0.0 });
        for j in 0..n {
            for i in 0..j {
                a[(i, j)] = 0.0;
            }
            a[(j, j)] = 1.0;
        }
        SerialQr {
            basis: a,
            coefficients,
            r,
        }
    }

    /// R's diagonal entry j.
    fn r_diagonal(&self, j: usize) -> f64 {
        self.r[(j, j)]
    }

    /// argmin ‖A α − b‖.
    fn solve_lstsq(&self, b: impl Iterator<Item = f64>) -> Vec<f64> {
        use faer::dyn_stack::{MemBuffer, MemStack};
        use faer::linalg::qr::no_pivoting::solve;
        let (m, n) = self.basis.shape();
        let mut rhs = faer::Mat::<f64>::zeros(m, 1);
        for (i, v) in b.enumerate() {
            rhs[(i, 0)] = v;
        }
        let block = self.coefficients.nrows();
        let scratch = solve::solve_lstsq_in_place_scratch::<f64>(m, n, block, 1, faer::Par::Seq);
        solve::solve_lstsq_in_place(
            self.basis.as_ref(),
            self.coefficients.as_ref(),
            self.r.as_ref(),
            rhs.as_mut(),
            faer::Par::Seq,
            MemStack::new(&mut MemBuffer::new(scratch)),
        );
        (0..n).map(|j| rhs[(j, 0)]).collect()
    }
}

impl Accelerator {
    pub fn new(c: &CouplingScene) -> Accelerator {
        Accelerator {
            kind: c.acceleration,
            relaxation: c.initial_relaxation,
            reuse: c.reuse,
            filter: c.filter,
            max_columns: c.max_columns,
            previous: None,
            latest: None,
            omega: c.initial_relaxation,
            columns: vec![],
            past: VecDeque::new(),
            kept: 0,
        }
    }

    /// A new window starts: this window's columns join the reused past (the oldest beyond
    /// `reuse` windows are dropped).
    pub fn new_window(&mut self) {
        self.previous = None;
        self.latest = None;
        self.kept = 0;
        self.omega = self.relaxation;
        let columns = std::mem::take(&mut self.columns);
        if self.reuse > 0 && !columns.is_empty() {
            self.past.push_front(columns);
            self.past.truncate(self.reuse);
        }
    }

    /// Columns (after the filter) of the IQN-ILS update that gave this window's latest iterate:
    /// 0 for a window's first iterate, which is the caller's warm start.
    pub fn columns_used(&self) -> usize {
        self.kept
    }

    /// x_{k+1} from x_k and H(x_k): [`Accelerator::observe`], then [`Accelerator::next_iterate`].
    pub fn next(&mut self, x: &[f64], hx: &[f64]) -> Vec<f64> {
        self.observe(x, hx);
        self.next_iterate()
            .expect("an iterate was observed just before")
    }

    /// Learn from x_k and H(x_k): the IQN-ILS column of this iteration, Aitken's ω. What the
    /// next iterate needs is kept; [`Accelerator::next_iterate`] computes it only if the step
    /// is taken again (a committed iteration costs no least-squares solve).
    pub fn observe(&mut self, x: &[f64], hx: &[f64]) {
        assert_eq!(x.len(), hx.len(), "one image per unknown");
        let r = minus(hx, x);
        match self.kind {
            AccelerationKind::None => {}
            AccelerationKind::Aitken => {
                if let Some((r0, _)) = &self.previous {
                    let dr = minus(&r, r0);
                    let d = dot(&dr, &dr);
                    if d > 0.0 {
                        self.omega = -self.omega * dot(r0, &dr) / d;
                    }
                }
            }
            AccelerationKind::IqnIls => {
                if let Some((r0, h0)) = &self.previous {
                    self.columns.push((minus(&r, r0), minus(hx, h0)));
                }
            }
        }
        self.latest = Some(x.to_vec());
        self.previous = Some((r, hx.to_vec()));
    }

    /// x_{k+1} from the iterate last observed (None before any in this window).
    pub fn next_iterate(&mut self) -> Option<Vec<f64>> {
        let x = self.latest.take()?;
        let (r, hx) = self.previous.as_ref()?;
        Some(match self.kind {
            AccelerationKind::None => hx.clone(),
            AccelerationKind::Aitken => x.iter().zip(r).map(|(a, b)| a + self.omega * b).collect(),
            AccelerationKind::IqnIls => {
                let (r, hx) = (r.clone(), hx.clone());
                self.quasi_newton(&x, &hx, &r)
            }
        })
    }

    /// x̃ + W α with α = argmin ‖V α + r‖ over this window's and the reused columns, newest
    /// first, after the QR filter; relaxation when there are none.
    fn quasi_newton(&mut self, x: &[f64], hx: &[f64], r: &[f64]) -> Vec<f64> {
        let mut cols: Vec<&(Vec<f64>, Vec<f64>)> = self.columns.iter().rev().collect();
        for w in &self.past {
            cols.extend(w.iter().rev());
        }
        // Only columns of this problem's size (a window of another size is never reused), and
        // none of zero length (two equal residuals: nothing to learn, and no reflection).
        cols.retain(|(v, _)| v.len() == r.len() && norm(v) > 0.0);
        let m = r.len();
        loop {
            if cols.is_empty() || m == 0 {
                self.kept = 0;
                return x
                    .iter()
                    .zip(r)
                    .map(|(a, b)| a + self.relaxation * b)
                    .collect();
            }
            let c = cols.len().min(m).min(self.max_columns);
            cols.truncate(c);
            let qr = SerialQr::new(faer::Mat::<f64>::from_fn(m, c, |i, j| cols[j].0[i]));
            // QR filter: the first column nearly dependent on those before it is dropped, and
            // the factorisation is repeated (preCICE's QR1 filter, relative to the column).
            let drop = (0..c).find(|&j| {
                let d = qr.r_diagonal(j).abs();
                d.is_nan() || d < self.filter * norm(&cols[j].0)
            });
            if let Some(j) = drop {
                cols.remove(j);
                continue;
            }
            let alpha = qr.solve_lstsq(r.iter().map(|v| -v));
            self.kept = c;
            let mut out = hx.to_vec();
            for (j, (_, w)) in cols.iter().enumerate() {
                let a = alpha[j];
                for (o, wi) in out.iter_mut().zip(w) {
                    *o += a * wi;
                }
            }
            return out;
        }
    }

    /// The state a restart needs for bitwise identical iterations: the reused columns (the
    /// window's own are empty between steps) and Aitken's ω.
    pub fn save(&self, w: &mut StateWriter) {
        w.f64s(&[self.omega]);
        // Between steps this window's columns are not yet in the past: saved as the newest
        // reused window, as the next `new_window` would make them.
        let mut windows: Vec<&Vec<(Vec<f64>, Vec<f64>)>> = vec![];
        if self.reuse > 0 && !self.columns.is_empty() {
            windows.push(&self.columns);
        }
        windows.extend(self.past.iter());
        windows.truncate(self.reuse);
        w.u64(windows.len() as u64);
        for window in windows {
            w.u64(window.len() as u64);
            for (v, h) in window {
                w.u64(v.len() as u64);
                w.f64s(v);
                w.f64s(h);
            }
        }
    }

    /// Read what [`Accelerator::save`] wrote.
    pub fn load(&mut self, r: &mut StateReader) -> Result<(), LifecycleError> {
        let mut omega = [0.0];
        r.f64s_into(&mut omega, "coupling relaxation")?;
        let windows = r.u64()? as usize;
        if windows > MAX_REUSE {
            return Err(LifecycleError::Component(format!(
                "state holds {windows} reused windows; at most {MAX_REUSE}"
            )));
        }
        let mut past = VecDeque::with_capacity(windows);
        for _ in 0..windows {
            let count = r.u64()? as usize;
            let mut window = Vec::with_capacity(count.min(1024));
            for _ in 0..count {
                let len = r.u64()? as usize;
                let (mut v, mut h) = (vec![0.0; len], vec![0.0; len]);
                r.f64s_into(&mut v, "coupling column")?;
                r.f64s_into(&mut h, "coupling column")?;
                window.push((v, h));
            }
            past.push_back(window);
        }
        self.omega = omega[0];
        self.past = past;
        self.previous = None;
        self.latest = None;
        self.kept = 0;
        self.columns.clear();
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_serial_least_squares_solves_the_normal_equations_and_ignores_the_threads() {
        // 200 × 3, with b = A α* + e, e orthogonal to A's columns: the minimiser is α*.
        let m = 200;
        let col = |i: usize, j: usize| ((i * (j + 3)) as f64 * 0.37).sin() + (j as f64) * 0.1;
        let a = faer::Mat::<f64>::from_fn(m, 3, col);
        let star = [0.5, -2.0, 3.25];
        // e: a vector made orthogonal to the columns by Gram–Schmidt on them.
        let mut e: Vec<f64> = (0..m).map(|i| ((i * i) as f64 * 0.11).cos()).collect();
        let mut basis: Vec<Vec<f64>> = vec![];
        for j in 0..3 {
            let mut q: Vec<f64> = (0..m).map(|i| col(i, j)).collect();
            for b in &basis {
                let d = dot(&q, b);
                q.iter_mut().zip(b).for_each(|(x, y)| *x -= d * y);
            }
            let n = norm(&q);
            q.iter_mut().for_each(|x| *x /= n);
            basis.push(q);
        }
        for b in &basis {
            let d = dot(&e, b);
            e.iter_mut().zip(b).for_each(|(x, y)| *x -= d * y);
        }
        let b: Vec<f64> = (0..m)
            .map(|i| (0..3).map(|j| col(i, j) * star[j]).sum::<f64>() + e[i])
            .collect();
        let solve = |threads: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| SerialQr::new(a.clone()).solve_lstsq(b.iter().copied()))
        };
        let alpha = solve(1);
        for j in 0..3 {
            assert!(
                (alpha[j] - star[j]).abs() < 1e-12 * star[j].abs().max(1.0),
                "{alpha:?} against {star:?}"
            );
        }
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&alpha), bits(&solve(3)));
        // |R_jj| is the length of column j's part orthogonal to the columns before it.
        let qr = SerialQr::new(a.clone());
        let first = norm(&(0..m).map(|i| col(i, 0)).collect::<Vec<_>>());
        assert!((qr.r_diagonal(0).abs() - first).abs() < 1e-12 * first);
    }

    /// H(x) = A x + b with A = diag(a): the fixed point x* = b / (1 − a), known exactly.
    fn affine<'a>(a: &'a [f64], b: &'a [f64]) -> impl Fn(&[f64]) -> Vec<f64> + 'a {
        move |x| {
            x.iter()
                .zip(a)
                .zip(b)
                .map(|((x, a), b)| a * x + b)
                .collect()
        }
    }

    fn solve(
        h: &dyn Fn(&[f64]) -> Vec<f64>,
        x0: Vec<f64>,
        exact: &[f64],
        acc: &mut Accelerator,
        limit: usize,
    ) -> usize {
        acc.new_window();
        let mut x = x0;
        for k in 0..limit {
            let err = norm(&minus(&x, exact)) / norm(exact);
            if err < 1e-10 {
                return k;
            }
            let hx = h(&x);
            x = acc.next(&x, &hx);
        }
        limit
    }

    /// `kind`, with a filter that keeps every column not dependent to round-off (the
    /// properties of exact arithmetic are tested; the default filter trades some for safety).
    fn config(kind: AccelerationKind) -> CouplingScene {
        CouplingScene {
            acceleration: kind,
            filter: 1e-12,
            ..CouplingScene::default()
        }
    }

    /// A spread of contraction rates like the forcing's modes: 1 − λ with λ from 2e-3 to 0.7.
    fn spectrum(n: usize) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let a: Vec<f64> = (0..n)
            .map(|i| {
                1.0 - (0.7f64.ln() + (2e-3f64.ln() - 0.7f64.ln()) * i as f64 / (n - 1) as f64).exp()
            })
            .collect();
        let b: Vec<f64> = (0..n).map(|i| ((i * 7 + 3) % 11) as f64 - 5.0).collect();
        let exact: Vec<f64> = b.iter().zip(&a).map(|(b, a)| b / (1.0 - a)).collect();
        (a, b, exact)
    }

    #[test]
    fn plain_iteration_contracts_at_the_slowest_rate() {
        // Without acceleration the error of mode i shrinks by a_i per iteration: from x = 0 the
        // slowest mode (a = 1 − 2e-3) keeps a^k of its error, so 1e-10 relative takes
        // ln(1e-10 · ‖x*‖/|x*_slow|)/ln(a) iterations, thousands; it has not converged in 1000.
        let (a, b, exact) = spectrum(12);
        let h = affine(&a, &b);
        let mut acc = Accelerator::new(&config(AccelerationKind::None));
        let k = solve(&h, vec![0.0; 12], &exact, &mut acc, 1000);
        assert_eq!(k, 1000);
        // One plain step is H itself.
        let x = vec![1.0; 12];
        assert_eq!(acc.next(&x, &h(&x)), h(&x));
    }

    #[test]
    fn iqn_ils_solves_a_linear_fixed_point_in_at_most_n_plus_one_iterations() {
        // For an affine H, IQN-ILS is GMRES on (I − A): with n distinct modes the residual is
        // exactly zero (up to round-off) after at most n + 1 evaluations.
        let n = 12;
        let (a, b, exact) = spectrum(n);
        let h = affine(&a, &b);
        let mut acc = Accelerator::new(&config(AccelerationKind::IqnIls));
        let k = solve(&h, vec![0.0; n], &exact, &mut acc, 200);
        assert!(k <= n + 2, "IQN-ILS took {k} iterations for {n} modes");
    }

    #[test]
    fn reused_columns_solve_the_next_window_at_once() {
        // The same A with another b: the reused columns span the modes already, so the second
        // window converges in far fewer iterations than the first (here ≤ 3).
        let n = 12;
        let (a, b, exact) = spectrum(n);
        let mut acc = Accelerator::new(&config(AccelerationKind::IqnIls));
        let first = solve(&affine(&a, &b), vec![0.0; n], &exact, &mut acc, 200);
        let b2: Vec<f64> = b.iter().map(|v| 2.0 * v + 1.0).collect();
        let exact2: Vec<f64> = b2.iter().zip(&a).map(|(b, a)| b / (1.0 - a)).collect();
        let second = solve(&affine(&a, &b2), exact.clone(), &exact2, &mut acc, 200);
        assert!(second <= 3 && second < first, "{first} then {second}");
        // Without reuse the second window is as slow as a first one.
        let mut fresh = Accelerator::new(&CouplingScene {
            reuse: 0,
            ..config(AccelerationKind::IqnIls)
        });
        solve(&affine(&a, &b), vec![0.0; n], &exact, &mut fresh, 200);
        let again = solve(&affine(&a, &b2), exact.clone(), &exact2, &mut fresh, 200);
        assert!(again > 3, "without reuse: {again}");
    }

    #[test]
    fn a_committed_iteration_is_learnt_from_without_a_solve() {
        // The node observes every iterate and computes a successor only for a step taken
        // again. The committed iterate's column must still be reused: the next window's
        // iterates are those of an accelerator that also solved for the unused successor.
        let n = 12;
        let (a, b, _) = spectrum(n);
        let h = affine(&a, &b);
        let b2: Vec<f64> = b.iter().map(|v| 2.0 * v + 1.0).collect();
        let h2 = affine(&a, &b2);
        let mut lazy = Accelerator::new(&config(AccelerationKind::IqnIls));
        let mut eager = Accelerator::new(&config(AccelerationKind::IqnIls));
        assert!(lazy.next_iterate().is_none(), "a successor of nothing");
        for acc in [&mut lazy, &mut eager] {
            acc.new_window();
        }
        let mut x = vec![0.0; n];
        for _ in 0..4 {
            lazy.observe(&x, &h(&x));
            let y = lazy.next_iterate().unwrap();
            assert!(
                lazy.next_iterate().is_none(),
                "one successor per observation"
            );
            assert_eq!(eager.next(&x, &h(&x)), y);
            x = y;
        }
        // The committed iterate: observed, no successor asked for (the eager one solves).
        lazy.observe(&x, &h(&x));
        eager.next(&x, &h(&x));
        let (mut xl, mut xe) = (x.clone(), x);
        for acc in [&mut lazy, &mut eager] {
            acc.new_window();
        }
        for _ in 0..3 {
            xl = lazy.next(&xl, &h2(&xl));
            xe = eager.next(&xe, &h2(&xe));
            assert_eq!(xl, xe, "the committed iterate's column was lost");
        }
    }

    #[test]
    fn aitken_finds_the_relaxation_of_a_scalar_contraction_in_two_steps() {
        // H(x) = a x + b in one unknown: after the first (ω = 1) step, Aitken's ω is
        // −ω r₀/(r₁ − r₀) = 1/(1 − a), the exact relaxation, so x₂ = x*.
        for a in [0.5, 0.9, -0.8, 0.999] {
            let b = 3.0;
            let exact = b / (1.0 - a);
            let h = |x: &[f64]| vec![a * x[0] + b];
            let mut acc = Accelerator::new(&config(AccelerationKind::Aitken));
            acc.new_window();
            let x1 = acc.next(&[0.0], &h(&[0.0]));
            // The first step is relaxed by the initial ω (1): x₁ = H(x₀).
            assert_eq!(x1, h(&[0.0]), "a = {a}: the first step");
            let x2 = acc.next(&x1, &h(&x1));
            assert!(
                (x2[0] - exact).abs() < 1e-12 * exact.abs(),
                "a = {a}: {} against {exact}",
                x2[0]
            );
        }
    }

    #[test]
    fn aitken_keeps_its_relaxation_when_the_residual_does_not_change() {
        // H(x) = x + c: every residual is c, so r₁ − r₀ = 0 and Aitken's quotient is 0/0. The
        // relaxation must be kept (ω = 0.5 here), and each step is x + ω c, finite.
        let c = [0.25, -1.0];
        let h = |x: &[f64]| vec![x[0] + c[0], x[1] + c[1]];
        let mut acc = Accelerator::new(&CouplingScene {
            initial_relaxation: 0.5,
            ..config(AccelerationKind::Aitken)
        });
        acc.new_window();
        let mut x = vec![1.0, 2.0];
        for _ in 0..3 {
            let next = acc.next(&x, &h(&x));
            assert_eq!(next, vec![x[0] + 0.5 * c[0], x[1] + 0.5 * c[1]]);
            x = next;
        }
    }

    #[test]
    fn the_filter_drops_a_repeated_column_and_the_update_stays_finite() {
        // A fixed point whose iterates move along one direction only makes the second
        // difference column parallel to the first: the filter must drop it (else R is
        // singular and α not finite).
        let h = |x: &[f64]| vec![0.5 * x[0] + 1.0, 0.5 * x[1] + 1.0];
        let mut acc = Accelerator::new(&config(AccelerationKind::IqnIls));
        acc.new_window();
        let mut x = vec![0.0, 0.0];
        for _ in 0..4 {
            let hx = h(&x);
            x = acc.next(&x, &hx);
            assert!(x.iter().all(|v| v.is_finite()), "{x:?}");
        }
        assert!(acc.columns_used() <= 1);
        assert!(
            (x[0] - 2.0).abs() < 1e-12 && (x[1] - 2.0).abs() < 1e-12,
            "{x:?}"
        );
    }

    #[test]
    fn the_scheme_commits_repeats_and_diverges_by_the_rules() {
        let c = CouplingScene {
            scheme: Scheme::Implicit,
            max_iterations: 3,
            ..CouplingScene::default()
        };
        assert_eq!(decide(&c, 0, 2e-3), Decision::Repeat);
        assert_eq!(decide(&c, 0, 1e-3), Decision::Commit);
        assert_eq!(decide(&c, 1, 5e-4), Decision::Commit);
        assert_eq!(decide(&c, 2, 2e-3), Decision::Diverged);
        assert_eq!(decide(&c, 0, f64::NAN), Decision::Diverged);
        let e = CouplingScene {
            scheme: Scheme::Explicit,
            ..c.clone()
        };
        assert_eq!(decide(&e, 0, 1.0), Decision::Commit);
    }

    #[test]
    fn bad_values_are_refused_naming_the_field() {
        let cases: [(CouplingScene, &str); 6] = [
            (
                CouplingScene {
                    tolerance: 0.0,
                    ..Default::default()
                },
                "coupling.tolerance",
            ),
            (
                CouplingScene {
                    tolerance: 1.0,
                    ..Default::default()
                },
                "coupling.tolerance",
            ),
            (
                CouplingScene {
                    max_iterations: 0,
                    ..Default::default()
                },
                "coupling.max_iterations",
            ),
            (
                CouplingScene {
                    initial_relaxation: 0.0,
                    ..Default::default()
                },
                "coupling.initial_relaxation",
            ),
            (
                CouplingScene {
                    reuse: MAX_REUSE + 1,
                    ..Default::default()
                },
                "coupling.reuse",
            ),
            (
                CouplingScene {
                    filter: 1.0,
                    ..Default::default()
                },
                "coupling.filter",
            ),
        ];
        for (c, path) in cases {
            match c.validate() {
                Err(SceneError::Invalid { path: p, .. }) => assert_eq!(p, path),
                other => panic!("{path}: {other:?}"),
            }
        }
        assert!(CouplingScene::default().validate().is_ok());
    }

    #[test]
    fn the_saved_state_gives_the_same_next_iterate() {
        let n = 6;
        let (a, b, exact) = spectrum(n);
        let h = affine(&a, &b);
        let mut acc = Accelerator::new(&config(AccelerationKind::IqnIls));
        solve(&h, vec![0.0; n], &exact, &mut acc, 3);
        acc.new_window();
        let mut w = StateWriter::new("test");
        acc.save(&mut w);
        let bytes = w.finish();
        let mut other = Accelerator::new(&config(AccelerationKind::IqnIls));
        let mut r = StateReader::new(&bytes, "test").unwrap();
        other.load(&mut r).unwrap();
        r.finish().unwrap();
        let x = vec![0.5; n];
        let hx = h(&x);
        let (p, q) = (acc.next(&x, &hx), other.next(&x, &hx));
        assert_eq!(p, q);
        assert!(acc.columns_used() > 0);
    }
}
