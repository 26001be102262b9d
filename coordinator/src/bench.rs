//! Transport benchmark: the cost of one coupling round trip (a slice of M markers' Vec3 there
//! and back, as the marker velocities and forces travel each step) against M, for iceoryx2 in
//! event and spin mode and for the in-process transport, with the cost of writing the payload
//! measured on its own in the same run, and the CPU time each configuration burns.

use interfaces::ipc::{Iceoryx2, WaitMode};
use interfaces::ports::{Header, Vec3};
use interfaces::transport::{InProcess, Loan, Publisher, Subscriber, Transport, WriteFn};
use std::time::{Duration, Instant};

/// Marker counts of the table: one filament of 17 nodes' node markers up to the paper's
/// largest suspension (3455 × 17 × 5 = 293 775) and beyond.
pub const COUNTS: [usize; 6] = [17, 85, 1_000, 10_000, 100_000, 300_000];

/// Element j of message k.
fn value(k: usize, j: usize) -> Vec3 {
    let x = (k + j) as f64;
    Vec3 {
        v: [x, -x, 0.5 * x],
    }
}

/// Send message k of `len` elements: straight in (`publish_fn`), or as a component does,
/// through the loan's chunks (`write_fn` on a `dyn Loan`).
fn send<P: Publisher<Vec3>>(tx: &mut P, header: Header, len: usize, k: usize, chunked: bool) {
    if chunked {
        let mut loan = tx.loan(len).expect("loan");
        let lent: &mut dyn Loan<Vec3> = &mut loan;
        lent.write_fn(|j| value(k, j));
        tx.send(loan, header).expect("send");
    } else {
        tx.publish_fn(header, len, |j| value(k, j)).expect("send");
    }
}

/// Round trips of `len` elements between this thread and an echo thread, each side with its
/// own transport from `make`; returns the seconds per round trip (median of `reps`).
fn ping_pong<T: Transport>(
    make: impl Fn(&str) -> T + Send + Sync + Clone + 'static,
    prefix: &str,
    len: usize,
    reps: usize,
    chunked: bool,
) -> f64 {
    let (there, back) = (format!("{prefix}/there"), format!("{prefix}/back"));
    let (ready_tx, ready_rx) = std::sync::mpsc::channel();
    let (m2, there2, back2) = (make.clone(), there.clone(), back.clone());
    let echo = std::thread::spawn(move || {
        let t = m2("echo");
        let mut rx = t.subscriber::<Vec3>(&there2).expect("subscriber");
        let mut tx = t.publisher::<Vec3>(&back2, len).expect("publisher");
        ready_tx.send(()).expect("ready");
        for k in 0..reps + 1 {
            let (h, s) = rx.receive(Duration::from_secs(30)).expect("receive");
            let first = s[0].v[0];
            drop(s);
            send(&mut tx, h, len, k + first as usize, chunked);
        }
    });
    let t = make("ping");
    let mut tx = t.publisher::<Vec3>(&there, len).expect("publisher");
    let mut rx = t.subscriber::<Vec3>(&back).expect("subscriber");
    ready_rx.recv().expect("echo ready");
    let mut times = Vec::with_capacity(reps);
    for k in 0..reps + 1 {
        let t0 = Instant::now();
        send(&mut tx, Header::default(), len, k, chunked);
        let (_, s) = rx.receive(Duration::from_secs(30)).expect("receive");
        std::hint::black_box(s[len - 1].v[2]);
        drop(s);
        if k > 0 {
            times.push(t0.elapsed().as_secs_f64());
        }
    }
    echo.join().expect("echo thread");
    times.sort_by(f64::total_cmp);
    times[times.len() / 2]
}

/// Seconds to write `len` elements into a local buffer (median of `reps`): the payload cost
/// any transport pays.
fn payload_write(len: usize, reps: usize) -> f64 {
    let mut buf = vec![Vec3::default(); len];
    let mut times: Vec<f64> = (0..reps)
        .map(|k| {
            let t0 = Instant::now();
            for (j, v) in buf.iter_mut().enumerate() {
                *v = value(k, j);
            }
            std::hint::black_box(&buf);
            t0.elapsed().as_secs_f64()
        })
        .collect();
    times.sort_by(f64::total_cmp);
    times[times.len() / 2]
}

/// CPU time of this process so far, all threads (ns), from /proc; `None` where unavailable.
fn cpu_ns() -> Option<u64> {
    let mut total = 0;
    for task in std::fs::read_dir("/proc/self/task").ok()? {
        let stat = std::fs::read_to_string(task.ok()?.path().join("schedstat")).ok()?;
        total += stat.split_whitespace().next()?.parse::<u64>().ok()?;
    }
    Some(total)
}

/// One configuration's round trip: median seconds, and CPU seconds per round trip (both sides).
#[derive(Debug, Clone, Copy)]
pub struct Trip {
    pub seconds: f64,
    pub cpu_seconds: f64,
}

fn timed(trip: impl FnOnce() -> f64, reps: usize) -> Trip {
    let c0 = cpu_ns();
    let seconds = trip();
    let cpu_seconds = match (c0, cpu_ns()) {
        (Some(a), Some(b)) => (b - a) as f64 * 1e-9 / (reps + 1) as f64,
        _ => f64::NAN,
    };
    Trip {
        seconds,
        cpu_seconds,
    }
}

/// One row of the table.
#[derive(Debug, Clone, Copy)]
pub struct Row {
    pub markers: usize,
    /// Writing the payload into local memory, once.
    pub write: f64,
    pub in_process: Trip,
    /// iceoryx2, sleeping on the event at once (no poll before sleeping).
    pub event: Trip,
    /// iceoryx2, polling a while (by default `DEFAULT_SPIN`), then sleeping.
    pub hybrid: Trip,
    pub spin: Trip,
    /// Spin mode, each side writing as a component does (`dyn Loan` chunks).
    pub spin_chunked: Trip,
}

/// Print the table; returns its rows.
pub fn transport_table(
    run_id: u64,
    hybrid: WaitMode,
    out: &mut dyn std::io::Write,
) -> std::io::Result<Vec<Row>> {
    writeln!(
        out,
        "coupling round trip (Vec3 slice there and back), median of repeated trips; \
         cpu: CPU time of both sides per round trip"
    )?;
    writeln!(
        out,
        "{:>8} {:>9} {:>10} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9}",
        "markers",
        "write µs",
        "in-proc µs",
        "event µs",
        "cpu µs",
        "hybrid µs",
        "cpu µs",
        "spin µs",
        "cpu µs",
        "chunked µs",
        "hyb-2w µs",
    )?;
    let mut rows = vec![];
    for (i, &m) in COUNTS.iter().enumerate() {
        let reps = if m >= 100_000 { 40 } else { 400 };
        let write = payload_write(m, reps);
        let in_process = {
            let shared = InProcess::new();
            timed(
                || ping_pong(move |_| shared.clone(), "bench", m, reps, false),
                reps,
            )
        };
        let ice = |mode: WaitMode, salt: u64, chunked: bool| {
            let id = run_id ^ (salt << 8) ^ i as u64;
            timed(
                || {
                    ping_pong(
                        move |who| Iceoryx2::new(id, who, mode).expect("iceoryx2"),
                        "bench",
                        m,
                        reps,
                        chunked,
                    )
                },
                reps,
            )
        };
        let row = Row {
            markers: m,
            write,
            in_process,
            event: ice(
                WaitMode::Event {
                    spin: Duration::ZERO,
                },
                1,
                false,
            ),
            hybrid: ice(hybrid, 3, false),
            spin: ice(WaitMode::Spin, 2, false),
            spin_chunked: ice(WaitMode::Spin, 4, true),
        };
        let us = |x: f64| x * 1e6;
        writeln!(
        out,
            "{m:>8} {:>9.2} {:>10.2} {:>9.2} {:>9.2} {:>9.2} {:>9.2} {:>9.2} {:>9.2} {:>9.2} {:>9.2}",
            us(write),
            us(row.in_process.seconds),
            us(row.event.seconds),
            us(row.event.cpu_seconds),
            us(row.hybrid.seconds),
            us(row.hybrid.cpu_seconds),
            us(row.spin.seconds),
            us(row.spin.cpu_seconds),
            us(row.spin_chunked.seconds),
            us(row.hybrid.seconds - 2.0 * write),
        )?;
        rows.push(row);
    }
    Ok(rows)
}
