//! The fluid component over z-slabs on several ranks (an MPI job, or threads in tests): rank 0
//! is the node the coordinator sees, and drives the others. Each of its backend calls
//! ([`FluidBackend`]) broadcasts a command and its arguments (markers, forces, a state), then
//! every rank does its part of it; the other ranks wait in [`follow`] for the next command.
//!
//! Markers: rank 0 scatters to each rank, in marker order, the position, weight and force of
//! every marker within 2 z-cells of its rows, and the rank spreads them into its own cells
//! ([`crate::ibm::spread_slab`]); it scatters the positions of the markers in each rank's
//! z-cells, which the rank interpolates from its 2-row halo
//! ([`crate::ibm::interpolate_slab`]), and gathers the velocities (gathered there; states and snapshots too). Sums are by rows ([`crate::rows`]), so every value the component reports is
//! the serial node's, bit for bit, on any number of ranks.

use crate::comm::Communicator;
use crate::component::{FluidBackend, FluidStart};
use crate::error::FluidError;
use crate::field::{Field, Velocity};
use crate::grid::{Component, Grid};
use crate::ibm::kernel::WallStencil;
use crate::ibm::{interpolate_slab, spread_slab};
use crate::rows::{force_totals, Rows};
use crate::slab::Slabs;
use crate::slab_step::{gather_own, SlabFluid, HALO};
use crate::timestepper::{Fluctuations, FluidParams, FluidState, Health};
use interfaces::node::Injection;

/// What rank 0 asks of every rank.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Command {
    Stop = 0,
    SetDt = 1,
    Interpolate = 2,
    Spread = 3,
    Step = 4,
    Undo = 5,
    Checkpoint = 6,
    Restore = 7,
    Snapshot = 8,
}

impl Command {
    const ALL: [Command; 9] = [
        Command::Stop,
        Command::SetDt,
        Command::Interpolate,
        Command::Spread,
        Command::Step,
        Command::Undo,
        Command::Checkpoint,
        Command::Restore,
        Command::Snapshot,
    ];
}

/// One rank's part of the fluid, and what it needs to take its part in each command.
pub struct SlabPart<'c> {
    comm: &'c dyn Communicator,
    fluid: SlabFluid,
    wall: WallStencil,
    /// The spread force: the own rows (as [`spread_slab`] writes them) and with halos (as the
    /// step reads it).
    force_own: Velocity,
    force: Velocity,
    /// Rank 0: what a command scatters (each rank's markers, one rank after another).
    outbox: Vec<f64>,
}

impl<'c> SlabPart<'c> {
    /// This rank's part of the fluid `start` (every rank takes the same one from the scene):
    /// refused, naming the limit, when the grid cannot be split over the communicator's ranks.
    /// Nothing of the whole grid is allocated.
    pub fn new(comm: &'c dyn Communicator, start: &FluidStart) -> Result<SlabPart<'c>, FluidError> {
        let grid = start.grid;
        let slabs = Slabs::new(&grid, comm.size())?;
        slabs.check_halo(HALO)?;
        let rank = comm.rank();
        let mut fluid = SlabFluid::new(grid, start.params, slabs.clone(), rank);
        if let Some(v) = start.velocity(fluid.stored_grid()) {
            fluid.set_velocity_part(v);
        }
        Ok(SlabPart {
            force_own: Velocity::zeros(&slabs.halo_grid(&grid, rank, 0)),
            force: Velocity::zeros(&slabs.halo_grid(&grid, rank, HALO)),
            comm,
            fluid,
            wall: start.wall,
            outbox: Vec::new(),
        })
    }

    fn grid(&self) -> Grid {
        *self.fluid.grid()
    }

    /// Rank 0: send `command` and its arguments to every rank.
    fn send(&self, command: Command, args: &[f64]) {
        let mut head = [command as u8 as f64, args.len() as f64];
        self.comm.bcast(&mut head, 0);
        let mut args = args.to_vec();
        self.comm.bcast(&mut args, 0);
    }

    /// The other ranks: the next command and its arguments.
    fn receive(&self) -> (Command, Vec<f64>) {
        let mut head = [0.0; 2];
        self.comm.bcast(&mut head, 0);
        let command = Command::ALL
            .into_iter()
            .find(|c| *c as u8 as f64 == head[0])
            .unwrap_or_else(|| {
                panic!(
                    "fluid rank {}: unknown command {}",
                    self.comm.rank(),
                    head[0]
                )
            });
        let mut args = vec![0.0; head[1] as usize];
        self.comm.bcast(&mut args, 0);
        (command, args)
    }

    /// Every rank's part of `command` with its arguments; rank 0 gets the results.
    fn obey(&mut self, command: Command, args: &[f64]) -> Reply {
        match command {
            Command::Stop => Reply::None,
            Command::SetDt => {
                self.fluid
                    .set_dt(args[0])
                    .expect("rank 0 checked the time step");
                Reply::None
            }
            // The markers: `args` holds each rank's count, the values come by a scatter.
            Command::Interpolate => {
                let counts = counts_of(args);
                let mine = self.comm.scatterv(&self.outbox, &counts, 0);
                let out = self.interpolate(&positions(&mine));
                Reply::Gathered(self.comm.gatherv(out.as_flattened(), &counts, 0))
            }
            Command::Spread => {
                let mine = self.comm.scatterv(&self.outbox, &counts_of(args), 0);
                let (mut x, mut w, mut f) = (vec![], vec![], vec![]);
                for m in mine.chunks_exact(7) {
                    x.push([m[0], m[1], m[2]]);
                    w.push(m[3]);
                    f.push([m[4], m[5], m[6]]);
                }
                Reply::Totals(self.spread(&x, &w, &f))
            }
            Command::Step => {
                let force = (args[0] != 0.0).then_some(&self.force);
                self.fluid.step(self.comm, force);
                let (health, f, du) = self.fluid.measure(self.comm);
                Reply::Stepped(health, f, du)
            }
            Command::Undo => {
                self.fluid.undo_step().expect("rank 0 checked the undo");
                Reply::None
            }
            // The gathers of a checkpoint or a snapshot: rank 0 takes part through its own
            // `&self` calls, the others here, and drop what they gathered.
            Command::Checkpoint => {
                self.fluid.checkpoint(self.comm);
                Reply::None
            }
            Command::Restore => {
                self.fluid.restore_from_root(self.comm, None);
                Reply::None
            }
            Command::Snapshot => {
                self.fields();
                Reply::None
            }
        }
    }

    /// The velocity at this rank's markers (those in its z-cells), from its halo.
    fn interpolate(&self, x: &[[f64; 3]]) -> Vec<[f64; 3]> {
        let mut out = vec![[0.0; 3]; x.len()];
        let z = self.fluid.slabs().z(self.comm.rank());
        interpolate_slab(
            &self.grid(),
            self.wall,
            z,
            HALO,
            self.fluid.velocity(),
            x,
            &mut out,
        );
        out
    }

    fn spread(&mut self, x: &[[f64; 3]], w: &[f64], f: &[[f64; 3]]) -> ([f64; 3], f64) {
        let g = self.grid();
        let rank = self.comm.rank();
        let z = self.fluid.slabs().z(rank);
        for c in Component::ALL {
            self.force_own.component_mut(c).data.fill(0.0);
        }
        spread_slab(&g, self.wall, z, x, w, f, &mut self.force_own);
        // Into the layout with halos (the halos are not read by the step).
        let (nx, nzl) = (g.nx, self.fluid.slabs().z(rank).len());
        let rows = nzl + 2 * HALO;
        for c in Component::ALL {
            let (own, with) = (self.force_own.component(c), self.force.component_mut(c));
            for j in 0..own.planes {
                with.data[(j * rows + HALO) * nx..(j * rows + HALO + nzl) * nx]
                    .copy_from_slice(&own.data[j * nzl * nx..(j + 1) * nzl * nx]);
            }
        }
        let rows = Rows {
            comm: self.comm,
            slabs: self.fluid.slabs(),
            halo: 0,
            nx,
        };
        force_totals(&rows, &g, &self.force_own)
    }

    /// The whole velocity, pressure and spread force, on rank 0 (collective).
    fn fields(&self) -> Option<(Velocity, Field, Velocity)> {
        let (c, f) = (self.comm, &self.fluid);
        let v = f.whole(c, f.velocity());
        let p = f.whole_field(c, f.pressure());
        let force = self.whole_own(&self.force_own);
        Some((v?, p?, force?))
    }

    /// The whole of a field held as own rows without halos, on rank 0.
    fn whole_own(&self, part: &Velocity) -> Option<Velocity> {
        let (g, slabs, c) = (self.grid(), self.fluid.slabs(), self.comm);
        let u = gather_own(c, slabs, &g, &part.u.data, part.u.planes);
        let v = gather_own(c, slabs, &g, &part.v.data, part.v.planes);
        let w = gather_own(c, slabs, &g, &part.w.data, part.w.planes);
        Some(Velocity {
            u: u?,
            v: v?,
            w: w?,
        })
    }
}

/// The z-cell of marker position `x`, z wrapped into the box as the kernel wraps it
/// ([`crate::ibm::kernel::KernelGrid::periodic`]): markers are not wrapped by the filaments.
fn z_cell(g: &Grid, x: &[f64; 3]) -> usize {
    let z = if (0.0..g.lz).contains(&x[2]) {
        x[2]
    } else {
        x[2].rem_euclid(g.lz)
    };
    ((z / g.dz()) as usize).min(g.nz - 1)
}

/// The rank whose own z-cells hold marker position `x`.
fn owner(g: &Grid, slabs: &Slabs, x: &[f64; 3]) -> usize {
    let k = z_cell(g, x);
    (0..slabs.ranks())
        .find(|&r| slabs.z(r).contains(&k))
        .expect("the slabs cover every z-plane")
}

fn as_f64(counts: &[usize]) -> Vec<f64> {
    counts.iter().map(|&c| c as f64).collect()
}

fn counts_of(args: &[f64]) -> Vec<usize> {
    args.iter().map(|&c| c as usize).collect()
}

fn positions(flat: &[f64]) -> Vec<[f64; 3]> {
    flat.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect()
}

/// What a command gives rank 0.
enum Reply {
    None,
    /// The interpolated velocities of every rank's markers, rank after rank (rank 0).
    Gathered(Vec<f64>),
    Totals(([f64; 3], f64)),
    Stepped(Health, Fluctuations, f64),
}

/// A text that rank 0 reads (`read` is called there only; a scene file, say) given to every
/// rank (collective), so that the other ranks need not see rank 0's files. Rank 0's failure to
/// read it is every rank's error.
pub fn shared_text(
    comm: &dyn Communicator,
    read: impl FnOnce() -> Result<String, String>,
) -> Result<String, String> {
    let got = (comm.rank() == 0).then(read);
    let (ok, text) = match &got {
        Some(Ok(t)) => (1.0, t.as_bytes()),
        Some(Err(e)) => (0.0, e.as_bytes()),
        None => (0.0, &[][..]),
    };
    let mut head = [ok, text.len() as f64];
    comm.bcast(&mut head, 0);
    let mut bytes: Vec<f64> = if comm.rank() == 0 {
        text.iter().map(|&b| b as f64).collect()
    } else {
        vec![0.0; head[1] as usize]
    };
    comm.bcast(&mut bytes, 0);
    let text = String::from_utf8(bytes.iter().map(|&b| b as u8).collect())
        .map_err(|e| format!("the text from rank 0: {e}"))?;
    if head[0] == 1.0 {
        Ok(text)
    } else if comm.rank() == 0 {
        Err(text)
    } else {
        Err(format!("rank 0: {text}"))
    }
}

/// The ranks other than 0: take part in rank 0's commands until it stops. `fault` (tests of
/// the coordinator's fault handling: `COSIM_FAULT=fluid-rank-R:hang:K` or `...:exit:K`) makes
/// this rank compute forever, or exit with status 3, at the K-th step command it receives
/// (an implicitly coupled step is several).
pub fn follow(mut part: SlabPart, fault: Option<(Injection, u64)>) {
    assert_ne!(part.comm.rank(), 0, "rank 0 drives, the others follow");
    let mut steps = 0;
    loop {
        let (command, args) = part.receive();
        if command == Command::Step {
            steps += 1;
            match fault {
                Some((Injection::Hang, at)) if at == steps => loop {
                    std::hint::spin_loop();
                },
                Some((Injection::Exit, at)) if at == steps => std::process::exit(3),
                _ => {}
            }
        }
        part.obey(command, &args);
        if command == Command::Stop {
            return;
        }
    }
}

/// Rank 0's backend: every call is a command to all ranks. Dropped, it stops the others.
pub struct SlabDriver<'c> {
    part: SlabPart<'c>,
}

impl<'c> SlabDriver<'c> {
    pub fn new(part: SlabPart<'c>) -> SlabDriver<'c> {
        assert_eq!(part.comm.rank(), 0, "rank 0 drives");
        SlabDriver { part }
    }

    fn command(&mut self, command: Command, args: &[f64]) -> Reply {
        self.part.send(command, args);
        self.part.obey(command, args)
    }

    /// The split of the grid over the ranks.
    pub fn slabs(&self) -> &Slabs {
        self.part.fluid.slabs()
    }
}

impl Drop for SlabDriver<'_> {
    fn drop(&mut self) {
        if std::thread::panicking() {
            // Mid-command, the others wait in some collective other than the next command's:
            // end the job (MPI_Abort; the threads communicator lets them go by itself).
            self.part.comm.abort();
        } else {
            self.command(Command::Stop, &[]);
        }
    }
}

impl FluidBackend for SlabDriver<'_> {
    fn grid(&self) -> Grid {
        self.part.grid()
    }
    fn dt(&self) -> f64 {
        self.part.fluid.params().dt
    }
    fn set_dt(&mut self, dt: f64) -> Result<(), FluidError> {
        FluidParams {
            dt,
            ..*self.part.fluid.params()
        }
        .validate()?;
        self.command(Command::SetDt, &[dt]);
        Ok(())
    }
    fn interpolate(&mut self, positions: &[[f64; 3]], out: &mut [[f64; 3]]) {
        // Each rank gets the markers in its z-cells, in marker order, and rank 0 gets their
        // velocities back in the same order.
        let (g, slabs) = (self.part.grid(), self.part.fluid.slabs());
        let owner: Vec<usize> = positions.iter().map(|p| owner(&g, slabs, p)).collect();
        let ranks = slabs.ranks();
        let mut counts = vec![0; ranks];
        let mut packed = vec![vec![]; ranks];
        for (p, &o) in positions.iter().zip(&owner) {
            packed[o].extend_from_slice(p);
            counts[o] += 3;
        }
        self.part.outbox = packed.concat();
        let all = match self.command(Command::Interpolate, &as_f64(&counts)) {
            Reply::Gathered(v) => v,
            _ => unreachable!("interpolation gives velocities"),
        };
        let mut next: Vec<usize> = counts
            .iter()
            .scan(0, |at, c| {
                let start = *at;
                *at += c;
                Some(start)
            })
            .collect();
        for (o, &r) in out.iter_mut().zip(&owner) {
            *o = [all[next[r]], all[next[r] + 1], all[next[r] + 2]];
            next[r] += 3;
        }
    }
    fn spread(
        &mut self,
        positions: &[[f64; 3]],
        weights: &[f64],
        forces: &[[f64; 3]],
    ) -> ([f64; 3], f64) {
        // Each rank gets, in marker order, the markers whose stencils can reach its rows: those
        // within 2 z-cells of them (the kernel reaches from cell k − 1 to k + 2).
        let (g, slabs) = (self.part.grid(), self.part.fluid.slabs());
        let ranks = slabs.ranks();
        let mut counts = vec![0; ranks];
        let mut packed = vec![vec![]; ranks];
        for ((x, w), f) in positions.iter().zip(weights).zip(forces) {
            let k = z_cell(&g, x);
            for (r, (c, out)) in counts.iter_mut().zip(&mut packed).enumerate() {
                let z = slabs.z(r);
                if (0..5).any(|d| z.contains(&((k + g.nz + d - 2) % g.nz))) {
                    out.extend_from_slice(x);
                    out.push(*w);
                    out.extend_from_slice(f);
                    *c += 7;
                }
            }
        }
        self.part.outbox = packed.concat();
        match self.command(Command::Spread, &as_f64(&counts)) {
            Reply::Totals(t) => t,
            _ => unreachable!("spreading gives the totals"),
        }
    }
    fn step(&mut self, forced: bool) -> (Health, Fluctuations, f64) {
        match self.command(Command::Step, &[f64::from(u8::from(forced))]) {
            Reply::Stepped(h, f, du) => (h, f, du),
            _ => unreachable!("a step gives its diagnostics"),
        }
    }
    fn step_count(&self) -> u64 {
        self.part.fluid.step_count()
    }
    fn undo_step(&mut self) -> Result<(), FluidError> {
        if !self.part.fluid.can_undo() {
            return Err(FluidError::NoStepToUndo);
        }
        self.command(Command::Undo, &[]);
        Ok(())
    }
    fn checkpoint(&self) -> FluidState {
        // A command needs `&mut`; the state is gathered by the same collective on every rank.
        self.part.send(Command::Checkpoint, &[]);
        self.part
            .fluid
            .checkpoint(self.part.comm)
            .expect("rank 0 gathers the state")
    }
    fn restore(&mut self, state: &FluidState) {
        self.part.send(Command::Restore, &[]);
        self.part
            .fluid
            .restore_from_root(self.part.comm, Some(state));
    }
    fn snapshot(&self, step: u64, time: f64) -> interfaces::snapshot::Snapshot {
        self.part.send(Command::Snapshot, &[]);
        let (v, p, force) = self.part.fields().expect("rank 0 gathers the fields");
        crate::snapshot::snapshot(&self.grid(), &v, &p, &force, step, time)
    }
}
