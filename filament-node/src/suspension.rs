//! Many filaments stepped together, in parallel over batches of filaments (rayon). Each batch
//! has its own workspace, reused from step to step, and every filament is stepped by the same
//! arithmetic whatever the thread, so the result does not depend on the number of threads;
//! nothing is allocated in the time loop.

use crate::error::FilamentError;
use crate::filament::{Diagnostics, Filament, Workspace};
use crate::vec3::V3;
use rayon::prelude::*;

/// Filaments and where each one's nodes start in the concatenated node arrays.
#[derive(Debug, Clone)]
pub struct Suspension {
    filaments: Vec<Filament>,
    offsets: Vec<usize>,
    nodes: usize,
    /// One per batch of `BATCH` filaments.
    workspaces: Vec<Workspace>,
}

/// Filaments per parallel task: enough to amortise the task, few enough to balance two cores.
const BATCH: usize = 32;

/// Summary of one step of the whole suspension, combined in filament order.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SuspensionDiagnostics {
    pub max_inextensibility_error: f64,
    pub curvature_integral: f64,
    pub mean_end_to_end: f64,
    /// The first filament with a non-finite position, if any.
    pub non_finite: Option<usize>,
}

impl Suspension {
    pub fn new(filaments: Vec<Filament>) -> Suspension {
        let mut offsets = Vec::with_capacity(filaments.len());
        let mut nodes = 0;
        for f in &filaments {
            offsets.push(nodes);
            nodes += f.nodes();
        }
        let workspaces = vec![Workspace::default(); filaments.len().div_ceil(BATCH)];
        Suspension {
            filaments,
            offsets,
            nodes,
            workspaces,
        }
    }

    pub fn filaments(&self) -> &[Filament] {
        &self.filaments
    }

    /// The filaments, to step them another way (the coupled step); their count is fixed.
    pub fn filaments_mut(&mut self) -> &mut [Filament] {
        &mut self.filaments
    }

    /// Total number of nodes.
    pub fn nodes(&self) -> usize {
        self.nodes
    }

    /// Step every filament by `dt`; `forces` holds the nodal forces per unit length of all
    /// filaments one after another, `diagnostics` receives one entry per filament.
    pub fn step(
        &mut self,
        dt: f64,
        forces: &[V3],
        diagnostics: &mut [Diagnostics],
    ) -> Result<SuspensionDiagnostics, FilamentError> {
        if forces.len() != self.nodes {
            return Err(FilamentError::LengthMismatch {
                what: "suspension forces",
                got: forces.len(),
                expected: self.nodes,
            });
        }
        if diagnostics.len() != self.filaments.len() {
            return Err(FilamentError::LengthMismatch {
                what: "suspension diagnostics",
                got: diagnostics.len(),
                expected: self.filaments.len(),
            });
        }
        self.filaments
            .par_chunks_mut(BATCH)
            .zip(self.offsets.par_chunks(BATCH))
            .zip(diagnostics.par_chunks_mut(BATCH))
            .zip(self.workspaces.par_iter_mut())
            .try_for_each(|(((fs, offs), ds), work)| {
                for ((f, &off), d) in fs.iter_mut().zip(offs).zip(ds) {
                    *d = f.step(dt, &forces[off..off + f.nodes()], work)?;
                }
                Ok::<(), FilamentError>(())
            })?;
        Ok(summarise(diagnostics))
    }
}

/// Combine per-filament diagnostics in filament order.
pub fn summarise(diagnostics: &[Diagnostics]) -> SuspensionDiagnostics {
    let n = diagnostics.len().max(1) as f64;
    SuspensionDiagnostics {
        max_inextensibility_error: diagnostics
            .iter()
            .map(|d| d.inextensibility_error)
            .fold(0.0, f64::max),
        curvature_integral: diagnostics.iter().map(|d| d.curvature_integral).sum(),
        mean_end_to_end: diagnostics.iter().map(|d| d.end_to_end).sum::<f64>() / n,
        non_finite: diagnostics.iter().position(|d| !d.finite),
    }
}
