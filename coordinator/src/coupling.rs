//! The coupling scheme as the coordinator runs it within one step: explicit (one iteration) or
//! implicit (iterations from the step's start until the convergence measure holds; see
//! [`interfaces::coupling`]). The same loop drives the nodes over a transport (the master) and
//! the components in process ([`crate::Run`]), through [`Iterations`].

use interfaces::coupling::{decide, CouplingScene, Decision, OnDivergence};
use interfaces::lifecycle::Convergence;

/// What one step's coupling did: recorded on `/coupling`, summarised in `summary.json`.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize)]
pub struct CouplingStep {
    /// Iterations taken (1 for the explicit scheme).
    pub iterations: u32,
    /// The convergence measure of the committed iterate (relative; NaN when explicit: none is
    /// measured) and its absolute value.
    pub residual: f64,
    pub absolute: f64,
    /// The measure after every iteration, in order.
    pub residuals: Vec<f64>,
    /// Columns the acceleration used to compute the committed iterate (0: the warm start).
    pub columns: usize,
    /// False when the iterations ran out and the step was committed anyway (`continue`).
    pub converged: bool,
}

/// The two halves of an iteration, as the caller runs them.
pub trait Iterations {
    type Error;
    /// Take iteration `k` of the step (k ≥ 1: from the step's start again).
    fn take(&mut self, k: u32) -> Result<(), Self::Error>;
    /// The convergence measure of the iteration just taken.
    fn converge(&mut self) -> Result<Convergence, Self::Error>;
    /// The error of a step that did not converge.
    fn diverged(&self, step: &CouplingStep, tolerance: f64) -> Self::Error;
}

/// Run one step's iterations under `config` (`implicit`: the scheme is implicit and the scene
/// is coupled).
pub fn run_step<I: Iterations>(
    config: &CouplingScene,
    implicit: bool,
    it: &mut I,
) -> Result<CouplingStep, I::Error> {
    let mut out = CouplingStep {
        residual: f64::NAN,
        absolute: f64::NAN,
        converged: true,
        ..CouplingStep::default()
    };
    for k in 0.. {
        it.take(k)?;
        out.iterations = k + 1;
        if !implicit {
            return Ok(out);
        }
        let c = it.converge()?;
        out.residual = c.residual;
        out.absolute = c.absolute;
        out.columns = c.columns;
        out.residuals.push(c.residual);
        match decide(config, k, c.residual) {
            Decision::Commit => return Ok(out),
            Decision::Repeat => {}
            Decision::Diverged => {
                out.converged = false;
                // A non-finite measure is never committed.
                if config.on_divergence == OnDivergence::Fail || !c.residual.is_finite() {
                    return Err(it.diverged(&out, config.tolerance));
                }
                return Ok(out);
            }
        }
    }
    unreachable!("the iterations end by commit or divergence")
}

/// The message of a step that did not converge.
pub fn divergence_message(step: &CouplingStep, tolerance: f64) -> String {
    let tail: Vec<String> = step
        .residuals
        .iter()
        .rev()
        .take(4)
        .rev()
        .map(|r| format!("{r:.3e}"))
        .collect();
    format!(
        "the coupling did not converge: after iteration {} the residual is {:.3e} (tolerance \
         {tolerance:e}; last residuals {})",
        step.iterations,
        step.residual,
        tail.join(", ")
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A scripted sequence of residuals.
    struct Script {
        residuals: Vec<f64>,
        taken: Vec<u32>,
    }

    impl Iterations for Script {
        type Error = String;
        fn take(&mut self, k: u32) -> Result<(), String> {
            self.taken.push(k);
            Ok(())
        }
        fn converge(&mut self) -> Result<Convergence, String> {
            let k = self.taken.len() - 1;
            Ok(Convergence {
                residual: self.residuals[k],
                absolute: 2.0 * self.residuals[k],
                columns: k,
            })
        }
        fn diverged(&self, step: &CouplingStep, tolerance: f64) -> String {
            divergence_message(step, tolerance)
        }
    }

    fn script(r: &[f64]) -> Script {
        Script {
            residuals: r.to_vec(),
            taken: vec![],
        }
    }

    #[test]
    fn iterations_run_until_the_tolerance_holds_and_are_counted() {
        let c = CouplingScene {
            scheme: interfaces::coupling::Scheme::Implicit,
            ..CouplingScene::default()
        };
        let mut s = script(&[0.5, 1e-2, 2e-3, 9e-4, 1e-9]);
        let out = run_step(&c, true, &mut s).unwrap();
        assert_eq!(s.taken, [0, 1, 2, 3]);
        assert_eq!(out.iterations, 4);
        assert_eq!(out.residual, 9e-4);
        assert_eq!(out.absolute, 1.8e-3);
        assert_eq!(out.residuals, [0.5, 1e-2, 2e-3, 9e-4]);
        assert!(out.converged);
        // Explicit: one iteration, nothing measured.
        let mut s = script(&[0.5]);
        let out = run_step(&c, false, &mut s).unwrap();
        assert_eq!((s.taken.as_slice(), out.iterations), (&[0][..], 1));
        assert!(out.residual.is_nan());
    }

    #[test]
    fn a_step_out_of_iterations_fails_or_is_counted_by_the_rule() {
        let fail = CouplingScene {
            scheme: interfaces::coupling::Scheme::Implicit,
            max_iterations: 3,
            ..CouplingScene::default()
        };
        let r = [0.5, 0.4, 0.3, 0.2];
        let e = run_step(&fail, true, &mut script(&r)).unwrap_err();
        assert!(
            e.contains("after iteration 3") && e.contains("3.000e-1") && e.contains("1e-3"),
            "{e}"
        );
        let go_on = CouplingScene {
            on_divergence: OnDivergence::Continue,
            ..fail.clone()
        };
        let out = run_step(&go_on, true, &mut script(&r)).unwrap();
        assert_eq!((out.iterations, out.converged), (3, false));
        // A non-finite measure stops the run even with `continue`.
        let e = run_step(&go_on, true, &mut script(&[0.5, f64::NAN])).unwrap_err();
        assert!(e.contains("NaN"), "{e}");
    }
}
