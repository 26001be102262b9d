//! The in-process transport passes the conformance suite.

use interfaces::conformance;
use interfaces::ports::{Header, Vec3};
use interfaces::transport::{InProcess, Publisher, Subscriber, Transport, TransportError};
use std::time::Duration;

#[test]
fn in_process_transport_conforms() {
    let shared = InProcess::new();
    conformance::transport(move || shared.clone(), "conformance").unwrap();
}

#[test]
fn receiving_with_nothing_sent_times_out_and_types_are_checked() {
    let t = InProcess::new();
    let mut sub = t.subscriber::<Vec3>("quiet").unwrap();
    let e = sub
        .receive_with(Duration::from_millis(20), |_, _| ())
        .unwrap_err();
    assert!(matches!(e, TransportError::Timeout { .. }), "{e}");
    assert!(t.publisher::<interfaces::Marker>("quiet", 1).is_err());
    let mut tx = t.publisher::<Vec3>("quiet", 4).unwrap();
    tx.publish_fn(Header::default(), 3, |j| Vec3 {
        v: [if j == 2 { 1.0 } else { 0.0 }, 0.0, 0.0],
    })
    .unwrap();
    let got = sub
        .receive_with(Duration::from_millis(20), |h, s| (h.count, s[2].v[0]))
        .unwrap();
    assert_eq!(got, (3, 1.0));
}

fn run_id(salt: u64) -> u64 {
    let t = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_nanos() as u64;
    t ^ (u64::from(std::process::id()) << 32) ^ salt
}

#[test]
fn iceoryx2_transport_conforms_in_event_and_spin_mode() {
    use interfaces::ipc::{Iceoryx2, WaitMode};
    let sleep_at_once = WaitMode::Event {
        spin: Duration::ZERO,
    };
    for (k, mode) in [sleep_at_once, WaitMode::default(), WaitMode::Spin]
        .into_iter()
        .enumerate()
    {
        let id = run_id(k as u64);
        let who = std::sync::atomic::AtomicUsize::new(0);
        let who = std::sync::Arc::new(who);
        conformance::transport(
            move || {
                let n = who.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
                Iceoryx2::new(id, &format!("side{n}"), mode).unwrap()
            },
            "conformance",
        )
        .unwrap_or_else(|e| panic!("{mode:?}: {e}"));
    }
}

/// The shared memory a port takes, as `port_bytes` counts it for `cosim check`, is what
/// iceoryx2 allocates: the data segment that appears on /dev/shm when the publisher is made.
#[test]
fn a_ports_shared_memory_is_what_port_bytes_counts() {
    use interfaces::ipc::{port_bytes, Iceoryx2};
    let segments = || -> std::collections::BTreeMap<String, u64> {
        std::fs::read_dir("/dev/shm")
            .unwrap()
            .filter_map(|e| {
                let e = e.ok()?;
                let name = e.file_name().to_string_lossy().into_owned();
                name.ends_with(".data")
                    .then(|| (name, e.metadata().map_or(0, |m| m.len())))
            })
            .collect()
    };
    for len in [1, 1000, 100_000, 300_000] {
        let t = Iceoryx2::new(run_id(len as u64), "sizes", Default::default()).unwrap();
        let before = segments();
        let _sub = t.subscriber::<Vec3>("sized").unwrap();
        let _publisher = t.publisher::<Vec3>("sized", len).unwrap();
        let new: Vec<u64> = segments()
            .into_iter()
            .filter(|(name, _)| !before.contains_key(name))
            .map(|(_, size)| size)
            .collect();
        let expected = port_bytes(len, std::mem::size_of::<Vec3>());
        // Other tests of this binary may make segments meanwhile: one new segment must match,
        // to the byte.
        assert!(
            new.contains(&expected),
            "{len} elements: port_bytes {expected} B, new segments {new:?}"
        );
    }
}
