//! The fluid's communicator: the few collective operations a slab-decomposed solve needs
//! (rank and size, all-to-all with counts, send-receive, all-gather, gather and scatter with
//! counts, broadcast, max-reduce), over f64 buffers, behind a trait of the project's own so that the numerics do
//! not depend on a binding. Implementations: [`Serial`] (one rank) and [`Threads`] (ranks as
//! threads of one process, for tests without MPI).
//!
//! Every operation is collective: all ranks call it, in the same order. Data arrive in rank
//! order, so whatever a rank sums from them is summed in the same order on every rank and for
//! every implementation.

use std::sync::{Arc, Condvar, Mutex};

pub trait Communicator: Sync {
    fn rank(&self) -> usize;
    fn size(&self) -> usize;

    /// All-to-all: `send` holds, one after another, `send_counts[q]` values for each rank q;
    /// the result holds, one after another, what each rank p sent to this one (`recv_counts[p]`
    /// values each, which the caller knows from the decomposition).
    fn alltoallv(&self, send: &[f64], send_counts: &[usize], recv_counts: &[usize]) -> Vec<f64>;

    /// Send `send` to rank `dest` and receive `count` values from rank `source`.
    fn sendrecv(&self, send: &[f64], dest: usize, source: usize, count: usize) -> Vec<f64>;

    /// Every rank's `send`, in rank order (`counts[p]` values from rank p).
    fn allgatherv(&self, send: &[f64], counts: &[usize]) -> Vec<f64>;

    /// Every rank's `send` on rank `root` only, in rank order (`counts[p]` values from rank
    /// p); the other ranks get an empty vector.
    fn gatherv(&self, send: &[f64], counts: &[usize], root: usize) -> Vec<f64>;

    /// Rank p's block of rank `root`'s `send` on each rank p (`send` holds `counts[q]` values
    /// for each rank q, one after another; only the root's is read).
    fn scatterv(&self, send: &[f64], counts: &[usize], root: usize) -> Vec<f64>;

    /// Rank `root`'s `data` on every rank (`data` has the same length everywhere).
    fn bcast(&self, data: &mut [f64], root: usize);

    /// The largest of every rank's `x` (NaN if any is NaN).
    fn max(&self, x: f64) -> f64;

    /// End every rank at once, from any state (a rank that cannot go on with the others): MPI's
    /// abort. The threads communicator's ranks stop at their next operation when one panics,
    /// so there, and on one rank, it does nothing.
    fn abort(&self) {}
}

/// Offsets of consecutive blocks of the given lengths.
fn offsets(counts: &[usize]) -> Vec<usize> {
    let mut at = Vec::with_capacity(counts.len() + 1);
    at.push(0);
    for c in counts {
        at.push(at.last().copied().unwrap_or(0) + c);
    }
    at
}

fn check_counts(what: &str, counts: &[usize], size: usize) {
    assert_eq!(counts.len(), size, "{what}: one count per rank");
}

/// The largest of `values`, NaN if any is NaN.
fn max_of(values: impl Iterator<Item = f64>) -> f64 {
    values.fold(f64::NEG_INFINITY, |m, v| {
        if m.is_nan() || v.is_nan() {
            f64::NAN
        } else {
            m.max(v)
        }
    })
}

/// One rank: every operation is a copy.
#[derive(Debug, Clone, Copy, Default)]
pub struct Serial;

impl Communicator for Serial {
    fn rank(&self) -> usize {
        0
    }
    fn size(&self) -> usize {
        1
    }
    fn alltoallv(&self, send: &[f64], send_counts: &[usize], recv_counts: &[usize]) -> Vec<f64> {
        check_counts("alltoallv", send_counts, 1);
        check_counts("alltoallv", recv_counts, 1);
        assert_eq!(send.len(), send_counts[0], "alltoallv: send length");
        assert_eq!(recv_counts[0], send_counts[0], "alltoallv: counts disagree");
        send.to_vec()
    }
    fn sendrecv(&self, send: &[f64], dest: usize, source: usize, count: usize) -> Vec<f64> {
        assert!(dest == 0 && source == 0, "sendrecv: one rank");
        assert_eq!(send.len(), count, "sendrecv: counts disagree");
        send.to_vec()
    }
    fn allgatherv(&self, send: &[f64], counts: &[usize]) -> Vec<f64> {
        check_counts("allgatherv", counts, 1);
        assert_eq!(send.len(), counts[0], "allgatherv: send length");
        send.to_vec()
    }
    fn gatherv(&self, send: &[f64], counts: &[usize], root: usize) -> Vec<f64> {
        assert_eq!(root, 0, "gatherv: one rank");
        self.allgatherv(send, counts)
    }
    fn scatterv(&self, send: &[f64], counts: &[usize], root: usize) -> Vec<f64> {
        assert_eq!(root, 0, "scatterv: one rank");
        check_counts("scatterv", counts, 1);
        assert_eq!(send.len(), counts[0], "scatterv: send length");
        send.to_vec()
    }
    fn bcast(&self, _data: &mut [f64], root: usize) {
        assert_eq!(root, 0, "bcast: one rank");
    }
    fn max(&self, x: f64) -> f64 {
        x
    }
}

/// The operations of a [`Communicator`], as [`Timed`] names them.
pub const OPERATIONS: [&str; 7] = [
    "alltoallv",
    "sendrecv",
    "allgatherv",
    "gatherv",
    "scatterv",
    "bcast",
    "max",
];

/// A communicator that adds up the wall-clock seconds each kind of operation takes on this
/// rank, waiting for the others included (for benchmarks: the communication share of a step).
pub struct Timed<'a> {
    inner: &'a dyn Communicator,
    seconds: Mutex<[f64; 7]>,
    calls: Mutex<u64>,
}

impl<'a> Timed<'a> {
    pub fn new(inner: &'a dyn Communicator) -> Timed<'a> {
        Timed {
            inner,
            seconds: Mutex::new([0.0; 7]),
            calls: Mutex::new(0),
        }
    }

    /// Seconds so far of each of [`OPERATIONS`], in that order.
    pub fn seconds(&self) -> [f64; 7] {
        *self.seconds.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Calls so far, of every kind.
    pub fn calls(&self) -> u64 {
        *self.calls.lock().unwrap_or_else(|e| e.into_inner())
    }

    pub fn reset(&self) {
        *self.seconds.lock().unwrap_or_else(|e| e.into_inner()) = [0.0; 7];
        *self.calls.lock().unwrap_or_else(|e| e.into_inner()) = 0;
    }
}

impl Around for Timed<'_> {
    fn inner(&self) -> &dyn Communicator {
        self.inner
    }
    fn around<R>(&self, op: usize, f: impl FnOnce() -> R) -> R {
        let t0 = std::time::Instant::now();
        let r = f();
        self.seconds.lock().unwrap_or_else(|e| e.into_inner())[op] += t0.elapsed().as_secs_f64();
        *self.calls.lock().unwrap_or_else(|e| e.into_inner()) += 1;
        r
    }
}

/// A communicator around another: every operation of `inner` passes through `around`, with
/// its index in [`OPERATIONS`] ([`Timed`], [`Watched`]).
trait Around: Sync {
    fn inner(&self) -> &dyn Communicator;
    fn around<R>(&self, op: usize, f: impl FnOnce() -> R) -> R;
}

impl<T: Around> Communicator for T {
    fn rank(&self) -> usize {
        self.inner().rank()
    }
    fn size(&self) -> usize {
        self.inner().size()
    }
    fn alltoallv(&self, send: &[f64], send_counts: &[usize], recv_counts: &[usize]) -> Vec<f64> {
        self.around(0, || self.inner().alltoallv(send, send_counts, recv_counts))
    }
    fn sendrecv(&self, send: &[f64], dest: usize, source: usize, count: usize) -> Vec<f64> {
        self.around(1, || self.inner().sendrecv(send, dest, source, count))
    }
    fn allgatherv(&self, send: &[f64], counts: &[usize]) -> Vec<f64> {
        self.around(2, || self.inner().allgatherv(send, counts))
    }
    fn gatherv(&self, send: &[f64], counts: &[usize], root: usize) -> Vec<f64> {
        self.around(3, || self.inner().gatherv(send, counts, root))
    }
    fn scatterv(&self, send: &[f64], counts: &[usize], root: usize) -> Vec<f64> {
        self.around(4, || self.inner().scatterv(send, counts, root))
    }
    fn bcast(&self, data: &mut [f64], root: usize) {
        self.around(5, || self.inner().bcast(data, root))
    }
    fn max(&self, x: f64) -> f64 {
        self.around(6, || self.inner().max(x))
    }
    fn abort(&self) {
        self.inner().abort()
    }
}

/// A communicator that keeps, in a file of this rank's own, where the rank stands: the
/// collective calls it has entered and the one it is inside
/// ([`interfaces::standing`]), for the coordinator of a run that hangs to name the rank the
/// others wait for. Two small writes a call (the kernel's page cache, no flush).
pub struct Watched<'a> {
    inner: &'a dyn Communicator,
    keeper: interfaces::standing::Keeper,
    calls: Mutex<u64>,
}

impl<'a> Watched<'a> {
    pub fn new(inner: &'a dyn Communicator, keeper: interfaces::standing::Keeper) -> Watched<'a> {
        Watched {
            inner,
            keeper,
            calls: Mutex::new(0),
        }
    }

    /// A clean end: the rank's file goes.
    pub fn finish(self) {
        self.keeper.remove();
    }
}

impl Around for Watched<'_> {
    fn inner(&self) -> &dyn Communicator {
        self.inner
    }
    fn around<R>(&self, op: usize, f: impl FnOnce() -> R) -> R {
        use interfaces::standing::{now_ms, Standing};
        let calls = {
            let mut n = self.calls.lock().unwrap_or_else(|e| e.into_inner());
            *n += 1;
            *n
        };
        self.keeper.write(&Standing {
            calls,
            inside: Some(OPERATIONS[op].to_string()),
            since_ms: now_ms(),
        });
        let r = f();
        self.keeper.write(&Standing {
            calls,
            inside: None,
            since_ms: now_ms(),
        });
        r
    }
}

/// The panic of a rank stopped because another rank left (that rank's own panic is the one
/// to tell).
struct OtherRankLeft;

/// Where the ranks of [`Threads`] stand at their barrier.
struct GateState {
    arrived: usize,
    generation: u64,
    /// Ranks that have returned or panicked: no collective can complete after that.
    left: usize,
}

/// A barrier that a rank leaving (a panic, or a return while the others still call
/// collectives) opens for the others, who then panic too, instead of waiting forever.
struct Gate {
    state: Mutex<GateState>,
    turned: Condvar,
    size: usize,
}

impl Gate {
    fn wait(&self) {
        let mut s = self.state.lock().unwrap_or_else(|e| e.into_inner());
        if s.left > 0 {
            drop(s);
            std::panic::panic_any(OtherRankLeft);
        }
        let generation = s.generation;
        s.arrived += 1;
        if s.arrived == self.size {
            s.arrived = 0;
            s.generation += 1;
            self.turned.notify_all();
            return;
        }
        while s.generation == generation && s.left == 0 {
            s = self.turned.wait(s).unwrap_or_else(|e| e.into_inner());
        }
        if s.generation == generation {
            drop(s);
            std::panic::panic_any(OtherRankLeft);
        }
    }
    fn leave(&self) {
        self.state.lock().unwrap_or_else(|e| e.into_inner()).left += 1;
        self.turned.notify_all();
    }
}

/// What the ranks of [`Threads`] share: a mailbox per (sender, receiver) and a barrier.
struct World {
    size: usize,
    mail: Mutex<Vec<Option<Vec<f64>>>>,
    gate: Gate,
}

/// Ranks as threads of one process: each thread holds one endpoint. Made by [`Threads::run`].
pub struct Threads {
    rank: usize,
    world: Arc<World>,
}

impl Threads {
    /// Run `f` on `size` ranks, each on a thread of its own with its endpoint; their results in
    /// rank order. A panic on any rank is raised here (the other ranks stop at their next
    /// collective operation).
    pub fn run<R: Send>(size: usize, f: impl Fn(&Threads) -> R + Sync) -> Vec<R> {
        assert!(size >= 1, "at least one rank");
        let world = Arc::new(World {
            size,
            mail: Mutex::new(vec![None; size * size]),
            gate: Gate {
                state: Mutex::new(GateState {
                    arrived: 0,
                    generation: 0,
                    left: 0,
                }),
                turned: Condvar::new(),
                size,
            },
        });
        std::thread::scope(|s| {
            let handles: Vec<_> = (0..size)
                .map(|rank| {
                    let comm = Threads {
                        rank,
                        world: world.clone(),
                    };
                    let f = &f;
                    s.spawn(move || {
                        let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| f(&comm)));
                        comm.world.gate.leave();
                        r
                    })
                })
                .collect();
            let results: Vec<_> = handles
                .into_iter()
                .map(|h| h.join().expect("the rank's panic is caught"))
                .collect();
            // The panic to raise is a rank's own, not that of a rank stopped because another
            // left.
            let mut results = results;
            let own = results
                .iter()
                .position(|r| r.as_ref().is_err_and(|e| !e.is::<OtherRankLeft>()));
            if let Some(k) = own.or_else(|| results.iter().position(|r| r.is_err())) {
                match results.swap_remove(k) {
                    Err(e) if e.is::<OtherRankLeft>() => {
                        panic!("a rank returned while the others were in a collective operation")
                    }
                    Err(e) => std::panic::resume_unwind(e),
                    Ok(_) => unreachable!("an error was found"),
                }
            }
            results
                .into_iter()
                .map(|r| r.unwrap_or_else(|e| std::panic::resume_unwind(e)))
                .collect()
        })
    }

    /// Each rank's message to each rank delivered: `out(q)` is sent to q, and what each p sent
    /// here is returned in rank order.
    fn exchange(&self, out: impl Fn(usize) -> Option<Vec<f64>>) -> Vec<Option<Vec<f64>>> {
        let w = &self.world;
        {
            let mut mail = w.mail.lock().unwrap_or_else(|e| e.into_inner());
            for q in 0..w.size {
                if let Some(d) = out(q) {
                    let slot = &mut mail[self.rank * w.size + q];
                    assert!(slot.is_none(), "a rank sent twice to one rank");
                    *slot = Some(d);
                }
            }
        }
        w.gate.wait();
        let got = {
            let mut mail = w.mail.lock().unwrap_or_else(|e| e.into_inner());
            (0..w.size)
                .map(|p| mail[p * w.size + self.rank].take())
                .collect()
        };
        // No rank sends again before every rank has taken its messages.
        w.gate.wait();
        got
    }
}

impl Communicator for Threads {
    fn rank(&self) -> usize {
        self.rank
    }
    fn size(&self) -> usize {
        self.world.size
    }
    fn alltoallv(&self, send: &[f64], send_counts: &[usize], recv_counts: &[usize]) -> Vec<f64> {
        let size = self.world.size;
        check_counts("alltoallv", send_counts, size);
        check_counts("alltoallv", recv_counts, size);
        let at = offsets(send_counts);
        assert_eq!(send.len(), at[size], "alltoallv: send length");
        let got = self.exchange(|q| Some(send[at[q]..at[q + 1]].to_vec()));
        let mut out = Vec::with_capacity(recv_counts.iter().sum());
        for (p, d) in got.into_iter().enumerate() {
            let d = d.expect("every rank sends to every rank");
            assert_eq!(d.len(), recv_counts[p], "alltoallv: from rank {p}");
            out.extend_from_slice(&d);
        }
        out
    }
    fn sendrecv(&self, send: &[f64], dest: usize, source: usize, count: usize) -> Vec<f64> {
        let got = self.exchange(|q| (q == dest).then(|| send.to_vec()));
        let d = got[source]
            .clone()
            .unwrap_or_else(|| panic!("sendrecv: rank {source} sent nothing here"));
        assert_eq!(d.len(), count, "sendrecv: from rank {source}");
        d
    }
    fn allgatherv(&self, send: &[f64], counts: &[usize]) -> Vec<f64> {
        let size = self.world.size;
        check_counts("allgatherv", counts, size);
        let got = self.exchange(|_| Some(send.to_vec()));
        let mut out = Vec::with_capacity(counts.iter().sum());
        for (p, d) in got.into_iter().enumerate() {
            let d = d.expect("every rank sends");
            assert_eq!(d.len(), counts[p], "allgatherv: from rank {p}");
            out.extend_from_slice(&d);
        }
        out
    }
    fn gatherv(&self, send: &[f64], counts: &[usize], root: usize) -> Vec<f64> {
        check_counts("gatherv", counts, self.world.size);
        let got = self.exchange(|q| (q == root).then(|| send.to_vec()));
        if self.rank != root {
            return Vec::new();
        }
        let mut out = Vec::with_capacity(counts.iter().sum());
        for (p, d) in got.into_iter().enumerate() {
            let d = d.expect("every rank sends to the root");
            assert_eq!(d.len(), counts[p], "gatherv: from rank {p}");
            out.extend_from_slice(&d);
        }
        out
    }
    fn scatterv(&self, send: &[f64], counts: &[usize], root: usize) -> Vec<f64> {
        let size = self.world.size;
        check_counts("scatterv", counts, size);
        let mine = self.rank == root;
        let at = offsets(counts);
        if mine {
            assert_eq!(send.len(), at[size], "scatterv: send length");
        }
        let got = self.exchange(|q| mine.then(|| send[at[q]..at[q + 1]].to_vec()));
        let d = got[root].clone().expect("the root sends to every rank");
        assert_eq!(
            d.len(),
            counts[self.rank],
            "scatterv: to rank {}",
            self.rank
        );
        d
    }
    fn bcast(&self, data: &mut [f64], root: usize) {
        let mine = self.rank == root;
        let got = self.exchange(|_| mine.then(|| data.to_vec()));
        let d = got[root].as_ref().expect("the root sends");
        assert_eq!(d.len(), data.len(), "bcast: length");
        data.copy_from_slice(d);
    }
    fn max(&self, x: f64) -> f64 {
        let got = self.exchange(|_| Some(vec![x]));
        max_of(got.into_iter().map(|d| d.expect("every rank sends")[0]))
    }
}

/// The ranks of an MPI communicator (feature `mpi`, through ferrompi). An MPI error ends the
/// process with the operation named, as MPI's default error handler would.
#[cfg(feature = "mpi")]
pub struct Mpi {
    comm: ferrompi::Communicator,
}

#[cfg(feature = "mpi")]
impl Mpi {
    /// Every rank of the MPI job (`mpi` must stay alive while this is used).
    pub fn world(mpi: &ferrompi::Mpi) -> Mpi {
        Mpi { comm: mpi.world() }
    }
}

#[cfg(feature = "mpi")]
fn mpi_ok<T>(what: &str, r: ferrompi::Result<T>) -> T {
    r.unwrap_or_else(|e| panic!("MPI {what} failed: {e}"))
}

#[cfg(feature = "mpi")]
fn mpi_counts(counts: &[usize]) -> (Vec<i32>, Vec<i32>) {
    let c: Vec<i32> = counts
        .iter()
        .map(|&n| i32::try_from(n).expect("an MPI count fits an int"))
        .collect();
    let d = offsets(counts)[..counts.len()]
        .iter()
        .map(|&n| i32::try_from(n).expect("an MPI displacement fits an int"))
        .collect();
    (c, d)
}

#[cfg(feature = "mpi")]
impl Communicator for Mpi {
    fn rank(&self) -> usize {
        self.comm.rank() as usize
    }
    fn size(&self) -> usize {
        self.comm.size() as usize
    }
    fn alltoallv(&self, send: &[f64], send_counts: &[usize], recv_counts: &[usize]) -> Vec<f64> {
        check_counts("alltoallv", send_counts, self.size());
        check_counts("alltoallv", recv_counts, self.size());
        assert_eq!(
            send.len(),
            send_counts.iter().sum::<usize>(),
            "alltoallv: send length"
        );
        let (sc, sd) = mpi_counts(send_counts);
        let (rc, rd) = mpi_counts(recv_counts);
        let mut recv = vec![0.0; recv_counts.iter().sum()];
        mpi_ok(
            "alltoallv",
            self.comm.alltoallv(send, &sc, &sd, &mut recv, &rc, &rd),
        );
        recv
    }
    fn sendrecv(&self, send: &[f64], dest: usize, source: usize, count: usize) -> Vec<f64> {
        let mut recv = vec![0.0; count];
        let status = mpi_ok(
            "sendrecv",
            self.comm
                .sendrecv(send, dest as i32, 0, &mut recv, source as i32, 0),
        );
        assert_eq!(
            status.count,
            Some(count),
            "sendrecv: rank {source} sent another count"
        );
        recv
    }
    fn allgatherv(&self, send: &[f64], counts: &[usize]) -> Vec<f64> {
        check_counts("allgatherv", counts, self.size());
        let (c, d) = mpi_counts(counts);
        let mut recv = vec![0.0; counts.iter().sum()];
        mpi_ok("allgatherv", self.comm.allgatherv(send, &mut recv, &c, &d));
        recv
    }
    fn gatherv(&self, send: &[f64], counts: &[usize], root: usize) -> Vec<f64> {
        check_counts("gatherv", counts, self.size());
        let (c, d) = mpi_counts(counts);
        let n = if self.rank() == root {
            counts.iter().sum()
        } else {
            0
        };
        let mut recv = vec![0.0; n];
        mpi_ok(
            "gatherv",
            self.comm.gatherv(send, &mut recv, &c, &d, root as i32),
        );
        recv
    }
    fn scatterv(&self, send: &[f64], counts: &[usize], root: usize) -> Vec<f64> {
        check_counts("scatterv", counts, self.size());
        let (c, d) = mpi_counts(counts);
        let mut recv = vec![0.0; counts[self.rank()]];
        mpi_ok(
            "scatterv",
            self.comm.scatterv(send, &c, &d, &mut recv, root as i32),
        );
        recv
    }
    fn bcast(&self, data: &mut [f64], root: usize) {
        mpi_ok("bcast", self.comm.broadcast(data, root as i32));
    }
    fn max(&self, x: f64) -> f64 {
        // MPI's max of a NaN is undefined: gathered, and taken in rank order as elsewhere.
        let all = self.allgatherv(&[x], &vec![1; self.size()]);
        max_of(all.into_iter())
    }
    fn abort(&self) {
        self.comm.abort(1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// What rank p sends to rank q in the tests: p + q + 1 values, each naming (p, q, i).
    fn message(p: usize, q: usize) -> Vec<f64> {
        (0..p + q + 1)
            .map(|i| (100 * p + 10 * q + i) as f64)
            .collect()
    }

    #[test]
    fn alltoallv_delivers_each_block_to_its_rank_in_rank_order() {
        for size in 1..=4 {
            let got = Threads::run(size, |c| {
                let r = c.rank();
                let send: Vec<f64> = (0..size).flat_map(|q| message(r, q)).collect();
                let send_counts: Vec<usize> = (0..size).map(|q| r + q + 1).collect();
                let recv_counts: Vec<usize> = (0..size).map(|p| p + r + 1).collect();
                // Twice: the mailboxes are reusable.
                let first = c.alltoallv(&send, &send_counts, &recv_counts);
                let second = c.alltoallv(&send, &send_counts, &recv_counts);
                assert_eq!(first, second);
                first
            });
            for (r, got) in got.iter().enumerate() {
                let expected: Vec<f64> = (0..size).flat_map(|p| message(p, r)).collect();
                assert_eq!(got, &expected, "size {size}, rank {r}");
            }
        }
        let one = Serial.alltoallv(&message(0, 0), &[1], &[1]);
        assert_eq!(one, message(0, 0));
    }

    #[test]
    fn sendrecv_shifts_round_a_ring() {
        for size in 1..=4 {
            let got = Threads::run(size, |c| {
                let r = c.rank();
                let next = (r + 1) % size;
                let prev = (r + size - 1) % size;
                c.sendrecv(&message(r, next), next, prev, prev + r + 1)
            });
            for (r, got) in got.iter().enumerate() {
                let prev = (r + size - 1) % size;
                assert_eq!(got, &message(prev, r), "size {size}, rank {r}");
            }
        }
    }

    #[test]
    fn allgatherv_bcast_and_max_agree_on_every_rank() {
        for size in 1..=4 {
            let counts: Vec<usize> = (0..size).map(|p| p + 1).collect();
            let got = Threads::run(size, |c| {
                let r = c.rank();
                let all = c.allgatherv(&message(r, 0), &counts);
                let mut b = vec![r as f64; 3];
                c.bcast(&mut b, size - 1);
                let m = c.max(if r == 1 { 7.5 } else { -(r as f64) });
                let nan = c.max(if r + 1 == size { f64::NAN } else { 1.0 });
                (all, b, m, nan)
            });
            let all: Vec<f64> = (0..size).flat_map(|p| message(p, 0)).collect();
            for (r, (a, b, m, nan)) in got.into_iter().enumerate() {
                assert_eq!(a, all, "size {size}, rank {r}");
                assert_eq!(b, vec![(size - 1) as f64; 3]);
                assert_eq!(m, if size > 1 { 7.5 } else { 0.0 });
                assert!(nan.is_nan());
            }
        }
    }

    #[test]
    fn gatherv_reaches_the_root_only_and_scatterv_gives_each_rank_its_block() {
        for size in 1..=4 {
            let counts: Vec<usize> = (0..size).map(|p| p + 1).collect();
            let root = size / 2;
            let blocks: Vec<f64> = (0..size)
                .flat_map(|q| message(root, q)[..q + 1].to_vec())
                .collect();
            let got = Threads::run(size, |c| {
                let r = c.rank();
                // Twice, and the scatter's send is read on the root only.
                let g = c.gatherv(&message(r, 0), &counts, root);
                assert_eq!(g, c.gatherv(&message(r, 0), &counts, root));
                let send = if r == root {
                    blocks.clone()
                } else {
                    vec![f64::NAN]
                };
                (g, c.scatterv(&send, &counts, root))
            });
            let all: Vec<f64> = (0..size).flat_map(|p| message(p, 0)).collect();
            for (r, (g, s)) in got.into_iter().enumerate() {
                assert_eq!(
                    g,
                    if r == root { all.clone() } else { vec![] },
                    "size {size}, rank {r}"
                );
                assert_eq!(
                    s,
                    message(root, r)[..r + 1].to_vec(),
                    "size {size}, rank {r}"
                );
            }
        }
        assert_eq!(Serial.gatherv(&[1.0, 2.0], &[2], 0), vec![1.0, 2.0]);
        assert_eq!(Serial.scatterv(&[1.0, 2.0], &[2], 0), vec![1.0, 2.0]);
    }

    #[test]
    fn timed_passes_every_operation_through_and_counts_its_own() {
        let got = Threads::run(2, |c| {
            let t = Timed::new(c);
            let a = t.allgatherv(&[t.rank() as f64], &[1, 1]);
            let mut b = [t.rank() as f64];
            t.bcast(&mut b, 1);
            let s = t.seconds();
            (a, b, s, t.calls())
        });
        for (a, b, s, n) in got {
            assert_eq!((a, b, n), (vec![0.0, 1.0], [1.0], 2));
            assert!(s[2] > 0.0 && s[5] > 0.0, "{s:?}");
            assert_eq!((s[0], s[1], s[3], s[4], s[6]), (0.0, 0.0, 0.0, 0.0, 0.0));
        }
    }

    #[test]
    fn watched_passes_every_operation_through_and_says_where_each_rank_stands() {
        use interfaces::standing::{read_all, Keeper};
        let dir = std::env::temp_dir().join(format!("watched-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        // Rank 1 computes (waits for the observer) after two calls, while rank 0 enters its
        // third; the observer reads their files then.
        let gate = std::sync::Barrier::new(2);
        let (got, seen) = std::thread::scope(|s| {
            let observer = s.spawn(|| {
                let t0 = std::time::Instant::now();
                // Until rank 0 is inside its third call (or a minute: the asserts below then
                // fail, rank 1 let go first so that nothing hangs).
                let seen = loop {
                    let seen = read_all(&dir, "fluid");
                    let there = seen.len() == 2
                        && seen[0].1.calls == 3
                        && seen[0].1.inside.is_some()
                        && seen[1].1.calls == 2
                        && seen[1].1.inside.is_none();
                    if there || t0.elapsed().as_secs() > 60 {
                        break seen;
                    }
                    std::thread::sleep(std::time::Duration::from_millis(5));
                };
                gate.wait();
                seen
            });
            let got = Threads::run(2, |c| {
                let w = Watched::new(c, Keeper::create(&dir, "fluid", c.rank()).unwrap());
                let a = w.allgatherv(&[w.rank() as f64], &[1, 1]);
                let m = w.max(w.rank() as f64);
                if w.rank() == 1 {
                    gate.wait();
                }
                let mut b = [w.rank() as f64];
                w.bcast(&mut b, 1);
                let own = read_all(&dir, "fluid")
                    .into_iter()
                    .find(|(r, _)| *r == c.rank());
                w.finish();
                (a, m, b, own.map(|(_, s)| (s.calls, s.inside)))
            });
            (got, observer.join().unwrap())
        });
        assert_eq!(seen.len(), 2, "{seen:?}");
        assert_eq!(seen[0].1.calls, 3, "{seen:?}");
        assert_eq!(seen[0].1.inside.as_deref(), Some("bcast"));
        assert_eq!((seen[1].1.calls, seen[1].1.inside.as_deref()), (2, None));
        for (a, m, b, own) in got {
            assert_eq!((a, m, b), (vec![0.0, 1.0], 1.0, [1.0]));
            assert_eq!(own, Some((3, None)), "after its three calls");
        }
        assert!(read_all(&dir, "fluid").is_empty());
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_panic_on_one_rank_reaches_the_caller_and_does_not_hang_the_others() {
        let r = std::panic::catch_unwind(|| {
            Threads::run(3, |c| {
                assert!(c.rank() != 1, "rank 1 fails");
                // Ranks 0 and 2 wait in a collective for rank 1, which never comes.
                c.max(0.0)
            })
        });
        let e = r.expect_err("the panic is raised");
        assert_eq!(said(&*e), "rank 1 fails", "the failing rank's own panic");
        // A rank that returns while the others wait in a collective stops them too.
        let r = std::panic::catch_unwind(|| {
            Threads::run(3, |c| {
                if c.rank() != 2 {
                    c.max(0.0);
                }
            })
        });
        let e = r.expect_err("the mismatch is raised");
        assert!(said(&*e).contains("a rank returned"), "{}", said(&*e));
    }

    fn said(e: &(dyn std::any::Any + Send)) -> String {
        e.downcast_ref::<String>()
            .cloned()
            .or_else(|| e.downcast_ref::<&str>().map(|s| s.to_string()))
            .unwrap_or_default()
    }
}
