//! Transport benchmark: the cost of one coupling round trip (a slice of M markers' Vec3 there
//! and back, as the marker velocities and forces travel each step) against M, for iceoryx2 in
//! event and spin mode and for the in-process transport, with the cost of writing the payload
//! measured on its own in the same run.

use interfaces::ipc::{Iceoryx2, WaitMode};
use interfaces::ports::{Header, Vec3};
use interfaces::transport::{InProcess, Publisher, Subscriber, Transport};
use std::time::{Duration, Instant};

/// Marker counts of the table: one filament of 17 nodes' node markers up to the paper's
/// largest suspension (3455 × 17 × 5 = 293 775) and beyond.
pub const COUNTS: [usize; 6] = [17, 85, 1_000, 10_000, 100_000, 300_000];

fn fill(s: &mut [Vec3], k: usize) {
    for (j, v) in s.iter_mut().enumerate() {
        let x = (k + j) as f64;
        v.v = [x, -x, 0.5 * x];
    }
}

/// Round trips of `len` elements between this thread and an echo thread, each side with its
/// own transport from `make`; returns the seconds per round trip (median of `reps`).
fn ping_pong<T: Transport>(
    make: impl Fn(&str) -> T + Send + Sync + Clone + 'static,
    prefix: &str,
    len: usize,
    reps: usize,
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
            let mut loan = tx.loan(len).expect("loan");
            fill(&mut loan, k + first as usize);
            tx.send(loan, h).expect("send");
        }
    });
    let t = make("ping");
    let mut tx = t.publisher::<Vec3>(&there, len).expect("publisher");
    let mut rx = t.subscriber::<Vec3>(&back).expect("subscriber");
    ready_rx.recv().expect("echo ready");
    let mut times = Vec::with_capacity(reps);
    for k in 0..reps + 1 {
        let t0 = Instant::now();
        let mut loan = tx.loan(len).expect("loan");
        fill(&mut loan, k);
        tx.send(loan, Header::default()).expect("send");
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
            fill(&mut buf, k);
            std::hint::black_box(&buf);
            t0.elapsed().as_secs_f64()
        })
        .collect();
    times.sort_by(f64::total_cmp);
    times[times.len() / 2]
}

/// Print the table; returns its rows (count, payload write, in-process, event, spin), seconds.
pub fn transport_table(run_id: u64) -> Vec<[f64; 5]> {
    println!("coupling round trip (Vec3 slice there and back), median of repeated trips");
    println!(
        "{:>8} {:>12} {:>14} {:>14} {:>14} {:>12} {:>12}",
        "markers",
        "write µs",
        "in-process µs",
        "ice event µs",
        "ice spin µs",
        "event-2w µs",
        "spin-2w µs"
    );
    let mut rows = vec![];
    for (i, &m) in COUNTS.iter().enumerate() {
        let reps = if m >= 100_000 { 40 } else { 400 };
        let w = payload_write(m, reps);
        let inproc = {
            let shared = InProcess::new();
            ping_pong(move |_| shared.clone(), "bench", m, reps)
        };
        let ice = |mode: WaitMode, salt: u64| {
            let id = run_id ^ (salt << 8) ^ i as u64;
            ping_pong(
                move |who| Iceoryx2::new(id, who, mode).expect("iceoryx2"),
                "bench",
                m,
                reps,
            )
        };
        let event = ice(WaitMode::Event, 1);
        let spin = ice(WaitMode::Spin, 2);
        println!(
            "{m:>8} {:>12.2} {:>14.2} {:>14.2} {:>14.2} {:>12.2} {:>12.2}",
            w * 1e6,
            inproc * 1e6,
            event * 1e6,
            spin * 1e6,
            (event - 2.0 * w) * 1e6,
            (spin - 2.0 * w) * 1e6
        );
        rows.push([m as f64, w, inproc, event, spin]);
    }
    rows
}
