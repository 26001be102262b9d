//! How much memory the fluid node needs for a scene, estimated from the scene alone (nothing is
//! allocated), so that `cosim check` can refuse a scene that cannot fit.
//!
//! Every term below is read off the code that allocates it; sizes are in bytes, f64 = 8,
//! Complex64 = 16. With `plane = nx·nz`, `nxh = nx/2 + 1`, `modes = nxh·nz`, `M` markers
//! (`Scene::marker_count`) and `T = fluid.threads`:
//!
//! ```text
//!   fields         = 8 plane [(4 + f)(3 ny + 1) + 3 ny]        f = 1 with markers, else 0
//!   solver_scratch = 3 spectral solvers + SpectralWork + advection + small tables
//!                    + [T > 1] (SpectralWork + the Poisson solver it builds and drops)
//!   markers        = 80 M
//!   baseline       = 5.5 MiB + 2 MiB T + 0.3 MiB × 3 coupling ports (with markers)
//! ```
//!
//! What it counts is what becomes resident: every array here is written at construction or in
//! the first step. It leaves out the shared-memory samples of the ports (the coordinator counts
//! them per port), the temporaries of construction (freed before the fields are first touched,
//! so never at the peak) and the copies a checkpoint (`get_state`) makes.

use crate::operators::YStencil;
use interfaces::scene::Scene;

const F64: u64 = 8;
const COMPLEX: u64 = 16;
const MIB: u64 = 1 << 20;

/// Fixed cost of a fluid-node process, without its threads' stacks: the resident text and data
/// of the binary and libc (≈ 6.4 MiB file-backed), the iceoryx2 node with its control, report
/// and describe ports, rayon's registry, the malloc arenas (≈ 1.3 MiB anonymous). Measured:
/// the peak resident set (VmHWM) of a fluid node on a 4 × 4 × 4 grid without markers, 7.6 MiB,
/// less the 2 MiB stack allowance of its one thread.
pub const PROCESS_BASE: u64 = 11 * MIB / 2;

/// Resident cost of one coupling port (publisher or subscriber: iceoryx2's port state and the
/// mapped service and event configuration), without its samples (the coordinator counts those):
/// measured as the difference between nodes with and without markers, 0.2 to 0.4 MiB a port.
pub const PORT_BASE: u64 = 3 * MIB / 10;

/// Stack allowance per rayon worker thread (`fluid.threads` of them, see `node_main`): std's
/// default of 2 MiB. An upper bound: only the pages a thread touches are resident.
pub const THREAD_STACK: u64 = 2 * MIB;

/// Bytes per marker in `FluidComponent` (component.rs): `positions` and `velocities` and
/// `forces` ([f64; 3] each) and `weights` (f64).
pub const MARKER_BYTES: u64 = 3 * 24 + 8;

/// The fluid node's memory for a scene, part by part (bytes).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MemoryEstimate {
    /// Grid fields: [`field_bytes`].
    pub fields: u64,
    /// Direct solvers and their scratch: [`solver_scratch_bytes`].
    pub solver_scratch: u64,
    /// Marker arrays of the component: [`MARKER_BYTES`] per marker.
    pub markers: u64,
    /// Process fixed cost: [`PROCESS_BASE`] + [`THREAD_STACK`] per thread + [`PORT_BASE`] per
    /// coupling port (markers, marker-forces, marker-velocities when there are markers).
    pub baseline: u64,
}

impl MemoryEstimate {
    pub fn total(&self) -> u64 {
        self.fields + self.solver_scratch + self.markers + self.baseline
    }

    /// One line per part, in MB (10⁶ bytes).
    pub fn lines(&self) -> Vec<String> {
        let mb = |b: u64| b as f64 / 1e6;
        vec![
            format!(
                "fields {:.2} MB (velocity, advection, history, u*, force; p, φ, D u*)",
                mb(self.fields)
            ),
            format!(
                "solver scratch {:.2} MB (Thomas factors, FFT spectra, advection fluxes)",
                mb(self.solver_scratch)
            ),
            format!("markers {:.2} MB", mb(self.markers)),
            format!(
                "baseline {:.2} MB (process, thread stacks)",
                mb(self.baseline)
            ),
        ]
    }
}

/// The estimate for `scene`; `None` without a [fluid] section. A fluid of several ranks: all
/// of them together, each taken as rank 0 (which holds the most z-planes), see
/// [`rank_estimate`].
pub fn estimate(scene: &Scene) -> Option<MemoryEstimate> {
    let f = scene.fluid.as_ref()?;
    if f.ranks > 1 {
        let r = rank_estimate(scene)?;
        let n = f.ranks as u64;
        let e = r.per_rank;
        return Some(MemoryEstimate {
            fields: n * e.fields,
            solver_scratch: n * e.solver_scratch,
            markers: n * e.markers,
            baseline: n * e.baseline,
        });
    }
    let markers = scene.marker_count() as u64;
    Some(MemoryEstimate {
        fields: field_bytes(f.cells, markers > 0),
        solver_scratch: solver_scratch_bytes(f.cells, f.threads),
        markers: markers * MARKER_BYTES,
        baseline: PROCESS_BASE
            + THREAD_STACK * f.threads.max(1) as u64
            + if markers > 0 { 3 * PORT_BASE } else { 0 },
    })
}

/// The fields on the staggered grid (field.rs: `Field::zeros` holds `planes · nx·nz` f64, with
/// `ny` planes at cell centres and `ny + 1` for v on the y-faces, walls included; no ghost
/// layers: x and z wrap by index, the walls are stencil rows). A [`crate::Velocity`] is thus
/// `(3 ny + 1) · plane` f64. Held:
///
/// - `FluidSolver` (timestepper.rs): `vel`, `conv`, `conv_old`, `star` (Velocity each) and `p`,
///   `p_start`, `phi`, `div` (centred);
/// - `FluidComponent::force_field` (component.rs), a Velocity, only with markers: it is
///   cleared and spread into every step; without markers it is never written (a zeroed
///   allocation, never resident).
pub fn field_bytes(cells: [usize; 3], with_markers: bool) -> u64 {
    let [nx, ny, nz] = cells.map(|n| n as u64);
    let plane = nx * nz;
    let velocities = 4 + u64::from(with_markers);
    F64 * plane * (velocities * (3 * ny + 1) + 4 * ny)
}

/// Bytes of the FFT plans of one [`crate::spectral::SpectralSolver`] (r2c and c2r of length nx
/// from realfft, forward and inverse c2c of length nz from rustfft; each solver plans its own):
/// twiddle tables of about one complex value per point, counted twice for the algorithms'
/// own tables, plus a few hundred bytes of plan structure each. Kilobytes: a rough figure.
pub fn fft_plan_bytes(nx: usize, nz: usize) -> u64 {
    let (nx, nz) = (nx as u64, nz as u64);
    2 * (2 * COMPLEX * nx + 2 * COMPLEX * nz) + 4 * 512
}

/// Scratch of the FFTs per y-plane in [`crate::spectral::SpectralWork`] (`scratch_len`: the
/// largest scratch any of the four plans asks for). rustfft's mixed-radix and realfft's
/// transforms ask for at most their length; taken as the larger length, a bound.
pub fn fft_scratch_len(nx: usize, nz: usize) -> u64 {
    (nx / 2 + 1).max(nz).max(1) as u64
}

/// One [`crate::spectral::SpectralWork`] (spectral.rs, `SpectralWork::new`): `spec`, `sol` and
/// `tmp` of `ny · nxh · nz` Complex64 each (written element by element by `vec!`: all
/// resident) and `scratch` of `ny · scratch_len` Complex64.
pub fn spectral_work_bytes(cells: [usize; 3]) -> u64 {
    let [nx, ny, nz] = cells;
    let modes = (nx / 2 + 1) as u64 * nz as u64;
    COMPLEX * ny as u64 * (3 * modes + fft_scratch_len(nx, nz))
}

/// One [`crate::spectral::SpectralSolver`] for `stencil` (spectral.rs, `SpectralSolver::new`):
/// `cprime` and `inv` of `n · modes` f64 (n = `stencil.unknowns(ny)`), `lower` of n,
/// `lambda_x` of nxh and `lambda_z` of nz, and its FFT plans.
pub fn spectral_solver_bytes(cells: [usize; 3], stencil: YStencil) -> u64 {
    let [nx, ny, nz] = cells;
    let (nxh, n) = ((nx / 2 + 1) as u64, stencil.unknowns(ny) as u64);
    let modes = nxh * nz as u64;
    F64 * (2 * n * modes + n + nxh + nz as u64) + fft_plan_bytes(nx, nz)
}

/// Direct solvers and scratch of `FluidSolver` (timestepper.rs):
///
/// - `helmholtz_centre` (DirichletCentre, ny unknowns), `helmholtz_face` (DirichletFace,
///   ny − 1), `poisson` (NeumannCentre, ny): [`spectral_solver_bytes`];
/// - `work`: [`spectral_work_bytes`], and `work_second`, the same again, made on the first step
///   that runs on more than one thread (`fluid.threads > 1`). `SpectralWork::new` builds a
///   Poisson solver to size its scratch and drops it: in `FluidSolver::new` that happens
///   before any field is written, but for `work_second` it happens with every field resident,
///   so its Thomas factors count in the peak too;
/// - `advection_scratch` (operators.rs, `advection`): `4 · groups · plane` f64 with
///   `groups = threads` clamped to [1, ny − 1];
/// - `nb` (operators.rs, `Neighbours`): `kzm`, `kzp` of nz usize;
/// - the diagnostics' partial sums by z-rows (rows.rs, 3 ny + 8 values a z-plane in the first
///   pass, held twice: the own rows' and the gathered), freed after each step's diagnostics:
///   16 (3 ny + 8) nz bytes.
pub fn solver_scratch_bytes(cells: [usize; 3], threads: usize) -> u64 {
    let [nx, ny, nz] = cells;
    let solvers = [
        YStencil::DirichletCentre,
        YStencil::DirichletFace,
        YStencil::NeumannCentre,
    ]
    .map(|s| spectral_solver_bytes(cells, s))
    .iter()
    .sum::<u64>();
    let second = if threads > 1 {
        spectral_work_bytes(cells) + spectral_solver_bytes(cells, YStencil::NeumannCentre)
    } else {
        0
    };
    let groups = threads.clamp(1, ny.saturating_sub(1).max(1)) as u64;
    let advection = F64 * 4 * groups * (nx * nz) as u64;
    let neighbours = 2 * 8 * nz as u64;
    let health = 2 * F64 * (3 * ny as u64 + 8) * nz as u64;
    solvers + spectral_work_bytes(cells) + second + advection + neighbours + health
}

/// A fluid split in z-slabs over `fluid.ranks` ranks ([`crate::distributed`]): the split and
/// what rank 0, the largest part, holds.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RankEstimate {
    /// z-planes and x-wavenumbers of each rank.
    pub planes: Vec<usize>,
    pub wavenumbers: Vec<usize>,
    /// Rank 0's memory: the others hold as much or less.
    pub per_rank: MemoryEstimate,
    /// What rank 0 gathers for a checkpoint, on top: the whole state (u, p, C^{n-1}), held
    /// twice while it is written (the gathered fields and their bytes).
    pub gathered_state: u64,
}

/// The per-rank estimate of a scene's fluid on `fluid.ranks` ranks (None without a fluid, or
/// on a rank count the grid cannot take). Read off the code, with `z` rank 0's planes and
/// `k` its wavenumbers, rows with halos `z + 4`:
///
/// - fields (slab_step.rs, `SlabFluid`): 4 velocities and 4 centred fields on the rows with
///   halos, as [`field_bytes`]; with markers the spread force twice (distributed.rs,
///   `SlabPart`: with halos, and its own rows);
/// - solvers: the three spectral solvers' factors of its k wavenumbers
///   ([`SpectralSolver::for_modes`](crate::spectral::SpectralSolver::for_modes)) and plans,
///   and the buffers of one split solve (`solve_slabs`: the rows' spectra with the first
///   all-to-all's send, receive and z-lines, the first two freed before the solution; then
///   the rows, the solution and the second all-to-all's send and receive: four of
///   n · max(z · nxh, nz · k) complex values at once, counted as five); the advection's fluxes
///   on its rows;
/// - markers: the component's marker arrays, and what rank 0 scatters and gathers (at most
///   13 values a marker, two copies: packed and sent), a bound for every rank;
/// - baseline: as one process's (the MPI library's own memory is not counted).
pub fn rank_estimate(scene: &Scene) -> Option<RankEstimate> {
    let f = scene.fluid.as_ref()?;
    let g = crate::Grid::new(f.cells, f.size).ok()?;
    let slabs = crate::slab::Slabs::new(&g, f.ranks).ok()?;
    slabs.check_halo(crate::slab_step::HALO).ok()?;
    let [nx, ny, nz] = f.cells;
    let (z, k) = (slabs.z(0).len(), slabs.kx(0).len());
    let rows = (z + 2 * crate::slab_step::HALO) as u64;
    let markers = scene.marker_count() as u64;
    let with = markers > 0;
    let (nxu, nyu) = (nx as u64, ny as u64);
    let velocity = nxu * rows * (3 * nyu + 1);
    let fields = F64 * (4 * velocity + 4 * nxu * rows * nyu)
        + if with {
            F64 * (velocity + nxu * z as u64 * (3 * nyu + 1))
        } else {
            0
        };
    let nxh = (nx / 2 + 1) as u64;
    let factors = [
        YStencil::DirichletCentre,
        YStencil::DirichletFace,
        YStencil::NeumannCentre,
    ]
    .iter()
    .map(|s| {
        let n = s.unknowns(ny) as u64;
        F64 * (2 * n * k as u64 * nz as u64 + n + nxh + nz as u64) + fft_plan_bytes(nx, nz)
    })
    .sum::<u64>();
    let solve = 5 * COMPLEX * nyu * (z as u64 * nxh).max((nz * k) as u64);
    let groups = f.threads.clamp(1, ny.saturating_sub(1).max(1)) as u64;
    let advection = F64 * 4 * groups * nxu * rows;
    let per_rank = MemoryEstimate {
        fields,
        solver_scratch: factors + solve + advection,
        markers: markers * (MARKER_BYTES + 2 * 13 * F64),
        baseline: PROCESS_BASE
            + THREAD_STACK * f.threads.max(1) as u64
            + if with { 3 * PORT_BASE } else { 0 },
    };
    let plane = (nx * nz) as u64;
    Some(RankEstimate {
        planes: (0..f.ranks).map(|r| slabs.z(r).len()).collect(),
        wavenumbers: (0..f.ranks).map(|r| slabs.kx(r).len()).collect(),
        per_rank,
        gathered_state: 2 * F64 * plane * (2 * (3 * nyu + 1) + nyu),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scene(cells: [usize; 3], threads: usize, filaments: Option<usize>) -> Scene {
        let mut text = format!(
            "[run]\nname = \"m\"\nsteps = 1\ndt = 0.001\n\
             [fluid]\ncells = [{}, {}, {}]\nsize = [8.0, 8.0, 8.0]\nreynolds = 1.0\n\
             threads = {threads}\n",
            cells[0], cells[1], cells[2]
        );
        if let Some(n) = filaments {
            text.push_str(&format!(
                "[filaments]\nmodel = \"neutrally-buoyant\"\nnodes = 17\nlength = 1.0\n\
                 bending = 1.0\ndiameter = 0.0625\n\
                 [filaments.suspension]\ncount = {n}\n"
            ));
        }
        Scene::from_toml(&text).expect("a valid scene")
    }

    /// The fields, counted from the grid: 4 or 5 velocities of nx·nz·(ny + ny + 1 + ny) values
    /// and four centred fields of nx·nz·ny, 8 bytes each.
    fn fields_by_hand(nx: u64, ny: u64, nz: u64, markers: bool) -> u64 {
        let velocity = nx * ny * nz + nx * (ny + 1) * nz + nx * ny * nz;
        let centred = nx * ny * nz;
        8 * ((if markers { 5 } else { 4 }) * velocity + 4 * centred)
    }

    #[test]
    fn fields_follow_the_grid_exactly() {
        for (cells, markers) in [
            ([32, 32, 32], false),
            ([64, 32, 32], true),
            ([32, 64, 32], false),
            ([32, 32, 64], true),
            ([80, 128, 80], true),
        ] {
            let [nx, ny, nz] = cells.map(|n| n as u64);
            assert_eq!(
                field_bytes(cells, markers),
                fields_by_hand(nx, ny, nz, markers)
            );
        }
        // Doubling x or z doubles them exactly; doubling y doubles all but the extra wall plane
        // of each v: (4 velocities) × nx·nz × 1 plane more than double.
        let base = field_bytes([32, 32, 32], false);
        assert_eq!(field_bytes([64, 32, 32], false), 2 * base);
        assert_eq!(field_bytes([32, 32, 64], false), 2 * base);
        assert_eq!(field_bytes([32, 64, 32], false), 2 * base - 4 * 8 * 32 * 32);
    }

    #[test]
    fn the_estimate_uses_the_scene() {
        let s = scene([32, 32, 32], 1, None);
        let e = estimate(&s).expect("a fluid");
        assert_eq!(e.fields, fields_by_hand(32, 32, 32, false));
        assert_eq!(e.markers, 0);
        assert_eq!(e.baseline, PROCESS_BASE + THREAD_STACK);
        assert_eq!(
            estimate(&scene([32, 32, 32], 1, Some(1))).unwrap().baseline,
            PROCESS_BASE + THREAD_STACK + 3 * PORT_BASE
        );
        assert_eq!(
            e.total(),
            e.fields + e.solver_scratch + e.markers + e.baseline
        );
        assert_eq!(e.lines().len(), 4);
        // The markers add the force field and 80 bytes a marker.
        let s = scene([64, 64, 64], 1, Some(10));
        let e = estimate(&s).expect("a fluid");
        assert_eq!(s.marker_count(), 10 * 17 * 5);
        assert_eq!(e.markers, 80 * 850);
        assert_eq!(e.fields, fields_by_hand(64, 64, 64, true));
        let mut filament_only = s.clone();
        filament_only.fluid = None;
        assert_eq!(estimate(&filament_only), None);
    }

    #[test]
    fn markers_are_linear_in_their_count() {
        let e = |n| estimate(&scene([64, 64, 64], 1, Some(n))).unwrap();
        let (one, two, five) = (e(1), e(2), e(5));
        assert_eq!(two.markers, 2 * one.markers);
        assert_eq!(five.markers, 5 * one.markers);
        assert_eq!(one.markers, 85 * MARKER_BYTES);
        // Nothing else changes with the count.
        assert_eq!(
            (one.fields, one.solver_scratch, one.baseline),
            (five.fields, five.solver_scratch, five.baseline)
        );
    }

    #[test]
    fn threads_add_the_second_spectral_work_its_transient_solver_and_flux_planes() {
        let cells = [32, 48, 40];
        let plane = 32 * 40;
        let one = estimate(&scene(cells, 1, None)).unwrap();
        let four = estimate(&scene(cells, 4, None)).unwrap();
        // SpectralWork: spec, sol, tmp of ny·nxh·nz Complex64 and ny·scratch_len.
        let work = 16 * 48 * (3 * 17 * 40 + 40);
        assert_eq!(spectral_work_bytes(cells), work);
        // The Poisson solver SpectralWork::new builds: cprime and inv of ny·nxh·nz f64, lower
        // of ny, the eigenvalues of nxh + nz, and its plans.
        let poisson = 8 * (2 * 48 * 17 * 40 + 48 + 17 + 40) + fft_plan_bytes(32, 40);
        // Advection: 4 flux planes per thread group (3 more groups).
        let advection = 8 * 4 * 3 * plane;
        assert_eq!(
            four.solver_scratch - one.solver_scratch,
            work + poisson + advection
        );
        // Two threads make the same second work; only the flux planes differ from four.
        let two = estimate(&scene(cells, 2, None)).unwrap();
        assert_eq!(four.solver_scratch - two.solver_scratch, 8 * 4 * 2 * plane);
        assert_eq!(four.baseline - one.baseline, 3 * THREAD_STACK);
        assert_eq!(four.fields, one.fields);
    }

    #[test]
    fn the_thomas_factors_dominate_the_solvers() {
        // Three solvers of 2·n·modes f64 with n = ny, ny − 1, ny.
        let cells = [80, 128, 80];
        let modes = 41 * 80;
        let factors = 8 * 2 * modes * (128 + 127 + 128);
        let solvers: u64 = [
            YStencil::DirichletCentre,
            YStencil::DirichletFace,
            YStencil::NeumannCentre,
        ]
        .iter()
        .map(|&s| spectral_solver_bytes(cells, s))
        .sum();
        assert!(solvers >= factors && solvers < factors + factors / 50);
    }

    fn on_ranks(ranks: usize, filaments: Option<usize>) -> Scene {
        let mut s = scene([32, 32, 32], 1, filaments);
        s.fluid.as_mut().unwrap().ranks = ranks;
        s
    }

    #[test]
    fn a_rank_holds_its_slab_with_halos_and_its_share_of_the_factors() {
        // 32 z-planes on 2 ranks: 16 each, 20 rows with the halos; 17 x-wavenumbers, 9 and 8.
        let r = rank_estimate(&on_ranks(2, Some(1))).unwrap();
        assert_eq!(
            (r.planes.clone(), r.wavenumbers.clone()),
            (vec![16, 16], vec![9, 8])
        );
        let velocity = 32 * 20 * 97;
        let by_hand = 8 * (4 * velocity + 4 * 32 * 20 * 32) + 8 * (velocity + 32 * 16 * 97);
        assert_eq!(r.per_rank.fields, by_hand);
        // Without markers, no force fields.
        let bare = rank_estimate(&on_ranks(2, None)).unwrap();
        assert_eq!(bare.per_rank.fields, 8 * (4 * velocity + 4 * 32 * 20 * 32));
        // The gathered state: u, C^{n-1} (97 planes each) and p (32), whole, and its bytes.
        assert_eq!(r.gathered_state, 2 * 8 * 32 * 32 * (2 * 97 + 32));
        // More ranks, less each: the slab and the factors shrink with the count.
        let four = rank_estimate(&on_ranks(4, Some(1))).unwrap();
        assert!(four.per_rank.fields < r.per_rank.fields);
        assert!(four.per_rank.solver_scratch < r.per_rank.solver_scratch);
        // All ranks together, as `estimate` counts them for one machine.
        let all = estimate(&on_ranks(2, Some(1))).unwrap();
        assert_eq!(all.fields, 2 * r.per_rank.fields);
        // A count the grid cannot take has no estimate.
        assert!(rank_estimate(&on_ranks(17, None)).is_none());
    }
}
