//! Real multi-process runs of `cosim`: both transports bit-identical, faults (SIGKILL, hang,
//! non-finite) named and bounded with a readable record, signals (SIGINT, SIGTERM, SIGHUP)
//! ending a run cleanly, run directories claimed, a run after a crash, and two runs at once.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

fn cosim() -> Command {
    tests::binary("cosim")
}

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("cosim-proc-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The quickstart scene with `steps` steps, written into `d`.
fn scene(d: &Path, steps: u64) -> PathBuf {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../scenes/quickstart.toml"
    ))
    .unwrap()
    .replace("steps = 400", &format!("steps = {steps}"));
    let p = d.join("scene.toml");
    std::fs::write(&p, text).unwrap();
    p
}

/// The payloads of `topic` in a run's MCAP file, read with the mcap crate.
fn messages(file: &Path, topic: &str) -> Vec<Vec<u8>> {
    let bytes = std::fs::read(file).unwrap();
    mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| m.unwrap())
        .filter(|m| m.channel.topic == topic)
        .map(|m| m.data.into_owned())
        .collect()
}

fn summary(d: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(d.join("summary.json")).unwrap()).unwrap()
}

/// Messages per topic as Python's mcap package reads them (the independent reader).
fn python_counts(file: &Path) -> (u64, u64) {
    let script = r#"
import sys
from mcap.reader import make_reader
with open(sys.argv[1], "rb") as f:
    counts = {}
    for _, channel, _ in make_reader(f).iter_messages():
        counts[channel.topic] = counts.get(channel.topic, 0) + 1
print(counts.get("/filaments", 0), counts.get("/diagnostics", 0))
"#;
    let o = Command::new("python3")
        .args(["-c", script])
        .arg(file)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "python mcap could not read {}: {}",
        file.display(),
        String::from_utf8_lossy(&o.stderr)
    );
    let t = String::from_utf8_lossy(&o.stdout);
    let mut it = t.split_whitespace().map(|v| v.parse::<u64>().unwrap());
    (it.next().unwrap(), it.next().unwrap())
}

fn run(args: &[&str], env: &[(&str, &str)]) -> Output {
    let mut c = cosim();
    c.args(args);
    for (k, v) in env {
        c.env(k, v);
    }
    c.output().unwrap()
}

#[test]
fn both_transports_give_bit_identical_records() {
    let d = dir("transports");
    let s = scene(&d, 120);
    let mut records = vec![];
    for t in ["iceoryx2", "in-process"] {
        let out = d.join(t);
        let o = run(
            &[
                "run",
                s.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
                "--transport",
                t,
            ],
            &[],
        );
        assert!(
            o.status.success(),
            "{t}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        records.push(messages(&out.join("run.mcap"), "/filaments"));
    }
    assert_eq!(records[0].len(), 12);
    assert!(records[0] == records[1], "the transports' records differ");
}

/// A short run in a new folder `name` completes.
fn fresh_run_completes(name: &str) {
    let d = dir(name);
    let s = scene(&d, 40);
    let out = d.join("out");
    let o = run(
        &["run", s.to_str().unwrap(), "--out", out.to_str().unwrap()],
        &[],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

/// A run going on in the background: the coordinator, its nodes (nodes.json; none for a run
/// started by [`spawn_reading`]) and its stderr as read so far (a thread drains the pipe line by
/// line, so the coordinator never blocks on it).
struct Running {
    child: Child,
    nodes: serde_json::Value,
    stderr: Arc<Mutex<String>>,
    reader: std::thread::JoinHandle<()>,
}

/// Spawn `c` with its stderr drained into a string as it comes.
fn spawn_reading(mut c: Command) -> Running {
    let mut child = c
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let pipe = child.stderr.take().unwrap();
    let stderr = Arc::new(Mutex::new(String::new()));
    let sink = stderr.clone();
    let reader = std::thread::spawn(move || {
        use std::io::BufRead;
        let mut pipe = std::io::BufReader::new(pipe);
        let mut line = vec![];
        // Bytes, not UTF-8 lines: nothing the coordinator writes stops the draining.
        while pipe.read_until(b'\n', &mut line).is_ok_and(|n| n > 0) {
            sink.lock()
                .unwrap()
                .push_str(&String::from_utf8_lossy(&line));
            line.clear();
        }
    });
    Running {
        child,
        nodes: serde_json::Value::Null,
        stderr,
        reader,
    }
}

/// Wait for `ready` to hold, checking every 10 ms, for at most `limit`; fails at once, with
/// its stderr, if the run ends first.
fn wait_for(what: &str, limit: Duration, run: &mut Running, mut ready: impl FnMut() -> bool) {
    let t0 = Instant::now();
    while !ready() {
        if let Some(status) = run.child.try_wait().unwrap() {
            panic!(
                "{what}: the run ended first ({status}): {}",
                run.stderr.lock().unwrap()
            );
        }
        assert!(
            t0.elapsed() < limit,
            "{what}: not within {limit:?}: {}",
            run.stderr.lock().unwrap()
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// Start a long run in the background and wait until its nodes are up (the coordinator writes
/// nodes.json whole, by a rename: once it exists it is complete).
fn start_long(d: &Path, env: &[(&str, &str)], extra: &[&str]) -> Running {
    let s = scene(d, 200_000);
    let mut c = cosim();
    c.args([
        "run",
        s.to_str().unwrap(),
        "--out",
        d.join("out").to_str().unwrap(),
        "--progress-every",
        "0",
    ])
    .args(extra);
    for (k, v) in env {
        c.env(k, v);
    }
    let mut run = spawn_reading(c);
    let nodes = d.join("out/nodes.json");
    wait_for("nodes.json", Duration::from_secs(30), &mut run, || {
        nodes.exists()
    });
    run.nodes = serde_json::from_str(&std::fs::read_to_string(&nodes).unwrap()).unwrap();
    run
}

impl Running {
    /// Wait until the coordinator reports step `n` done (its progress line, written after the
    /// record of that step).
    fn wait_for_step(&mut self, n: u64) {
        let line = format!("step {n}/");
        let stderr = self.stderr.clone();
        wait_for(&line.clone(), Duration::from_secs(30), self, || {
            stderr.lock().unwrap().contains(&line)
        });
    }

    fn pid(&self, node: &str) -> u64 {
        self.nodes[node]["pid"].as_u64().unwrap()
    }
}

/// Wait for the run to exit within `limit`; its status and stderr.
fn finish(mut run: Running, limit: Duration) -> (std::process::ExitStatus, String) {
    let t0 = Instant::now();
    loop {
        if let Some(status) = run.child.try_wait().unwrap() {
            run.reader.join().unwrap();
            let err = run.stderr.lock().unwrap().clone();
            return (status, err);
        }
        if t0.elapsed() > limit {
            run.child.kill().unwrap();
            panic!("the coordinator did not exit within {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn alive(pid: u64) -> bool {
    Path::new(&format!("/proc/{pid}")).exists()
        && !std::fs::read_to_string(format!("/proc/{pid}/stat"))
            .unwrap_or_default()
            .contains(") Z ")
}

fn signal(pid: u64, sig: &str) {
    let ok = Command::new("kill")
        .args([sig, &pid.to_string()])
        .status()
        .unwrap()
        .success();
    assert!(ok, "kill {sig} {pid}");
}

/// The record of a failed run is complete up to its last step and readable independently.
fn check_record(d: &Path) {
    let s = summary(&d.join("out"));
    let records = s["records"].as_u64().unwrap();
    assert!(records >= 1, "nothing was recorded: {s}");
    assert_eq!(
        python_counts(&d.join("out/run.mcap")),
        (records, records),
        "the record does not hold every complete step"
    );
}

#[test]
fn a_node_killed_mid_run_is_named_and_the_run_after_works() {
    let d = dir("sigkill");
    let mut run = start_long(&d, &[], &[]);
    run.wait_for_step(20);
    let (fluid, filaments) = (run.pid("fluid"), run.pid("filaments"));
    signal(fluid, "-KILL");
    let (status, err) = finish(run, Duration::from_secs(15));
    assert!(!status.success());
    assert!(err.contains("fluid") && err.contains("signal 9"), "{err}");
    assert!(err.contains("at step"), "{err}");
    assert!(!alive(filaments), "the other node was left running");
    check_record(&d);
    // A second run after the crash works (stale resources of the dead node cleaned).
    fresh_run_completes("after-crash");
}

#[test]
fn a_hung_node_is_named_within_the_step_timeout() {
    let d = dir("hang");
    let run = start_long(
        &d,
        &[("COSIM_FAULT", "filaments:hang:60")],
        &["--step-timeout", "2"],
    );
    let nodes = run.nodes.clone();
    let (status, err) = finish(run, Duration::from_secs(20));
    assert!(!status.success());
    assert!(
        err.contains("filaments at step 60") && err.contains("hung"),
        "{err}"
    );
    for n in ["fluid", "filaments"] {
        assert!(
            !alive(nodes[n]["pid"].as_u64().unwrap()),
            "{n} left running"
        );
    }
    check_record(&d);
}

#[test]
fn non_finite_values_are_named_with_the_step() {
    let d = dir("nan");
    let run = start_long(&d, &[("COSIM_FAULT", "fluid:nan:35")], &[]);
    let (status, err) = finish(run, Duration::from_secs(20));
    assert!(!status.success());
    assert!(
        err.contains("fluid at step 35") && err.contains("non-finite"),
        "{err}"
    );
    check_record(&d);
}

/// SIGINT, SIGTERM and SIGHUP to the coordinator, and SIGTERM to the coordinator and its nodes
/// at once (what `docker stop` or systemd send): the run stops with status 128 + the signal,
/// the nodes are stopped, the summary says which signal, and the record is complete.
#[test]
fn signals_stop_the_run_cleanly_with_a_finalised_record() {
    for (sig, number, whole_group) in [
        ("INT", 2, false),
        ("TERM", 15, false),
        ("HUP", 1, false),
        ("TERM", 15, true),
    ] {
        let d = dir(&format!("signal-{sig}-{whole_group}"));
        let mut run = start_long(&d, &[], &[]);
        run.wait_for_step(20);
        let nodes = run.nodes.clone();
        if whole_group {
            // The nodes first, and the coordinator a while later: a group's signal reaches
            // its processes in no set order, and a node must not die under its coordinator.
            for n in ["fluid", "filaments"] {
                signal(run.pid(n), &format!("-{sig}"));
            }
            std::thread::sleep(Duration::from_millis(300));
        }
        signal(run.child.id() as u64, &format!("-{sig}"));
        let (status, err) = finish(run, Duration::from_secs(15));
        assert_eq!(
            status.code(),
            Some(128 + number),
            "SIG{sig} (group: {whole_group}): {err}"
        );
        let s = summary(&d.join("out"));
        assert_eq!(
            s["status"].as_str().unwrap(),
            format!("interrupted (SIG{sig})"),
            "{s}"
        );
        for n in ["fluid", "filaments"] {
            assert!(
                !alive(nodes[n]["pid"].as_u64().unwrap()),
                "SIG{sig}: {n} left running"
            );
        }
        assert!(
            !String::from_utf8_lossy(&std::fs::read(d.join("out/fluid.log")).unwrap())
                .contains("panicked"),
            "SIG{sig}: the fluid node panicked"
        );
        check_record(&d);
    }
}

/// A second run into a directory that a run is writing into is refused at once, naming the
/// first (its pid and run id), and changes nothing there; a finished run's directory is
/// refused unless `--overwrite`, which replaces it.
#[test]
fn run_directories_are_claimed_and_never_silently_overwritten() {
    let d = dir("rundir");
    let mut long = start_long(&d, &[], &[]);
    long.wait_for_step(10);
    let s = scene(&d, 30);
    let out = d.join("out");
    let listing = |p: &Path| {
        let mut v: Vec<String> = std::fs::read_dir(p)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    };
    let before = listing(&out);
    let t0 = Instant::now();
    let o = run(
        &["run", s.to_str().unwrap(), "--out", out.to_str().unwrap()],
        &[],
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(t0.elapsed() < Duration::from_secs(5), "not refused at once");
    let first = format!("pid {} run ", long.child.id());
    assert!(err.contains("another run") && err.contains(&first), "{err}");
    // --overwrite does not break a lock either.
    let o = run(
        &[
            "run",
            s.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--overwrite",
        ],
        &[],
    );
    assert_eq!(o.status.code(), Some(2));
    assert_eq!(
        listing(&out),
        before,
        "the refused run wrote into the directory"
    );
    signal(long.child.id() as u64, "-INT");
    let (status, err) = finish(long, Duration::from_secs(15));
    assert_eq!(status.code(), Some(130), "{err}");
    check_record(&d);
    // The finished run's directory: refused, nothing changed...
    let mcap_before = std::fs::read(out.join("run.mcap")).unwrap();
    let o = run(
        &["run", s.to_str().unwrap(), "--out", out.to_str().unwrap()],
        &[],
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("already holds a run")
            && err.contains("run.mcap")
            && err.contains("--overwrite"),
        "{err}"
    );
    assert_eq!(std::fs::read(out.join("run.mcap")).unwrap(), mcap_before);
    // ...unless --overwrite: then the new run replaces the old one.
    let o = run(
        &[
            "run",
            s.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--overwrite",
        ],
        &[],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = summary(&out);
    assert_eq!(s["steps_completed"].as_u64(), Some(30), "{s}");
    assert_eq!(messages(&out.join("run.mcap"), "/filaments").len(), 3);
}

#[test]
fn two_runs_at_once_do_not_interfere() {
    let d = dir("concurrent");
    let s = scene(&d, 150);
    let spawn = |name: &str| {
        let mut c = cosim();
        c.args([
            "run",
            s.to_str().unwrap(),
            "--out",
            d.join(name).to_str().unwrap(),
        ]);
        spawn_reading(c)
    };
    let (a, b) = (spawn("a"), spawn("b"));
    for r in [a, b] {
        let (status, err) = finish(r, Duration::from_secs(60));
        assert!(status.success(), "{err}");
    }
    let ra = messages(&d.join("a/run.mcap"), "/filaments");
    let rb = messages(&d.join("b/run.mcap"), "/filaments");
    assert_eq!(ra.len(), 15);
    assert!(
        ra == rb,
        "two runs of one scene at once gave different records"
    );
}

#[test]
fn a_run_restarted_from_a_checkpoint_equals_the_straight_run_bit_for_bit() {
    let d = dir("restart");
    let s = scene(&d, 120);
    let go = |out: &str, extra: &[&str]| {
        let mut args = vec!["run", s.to_str().unwrap(), "--out"];
        let out = d.join(out);
        args.push(out.to_str().unwrap());
        args.extend_from_slice(extra);
        let o = run(&args, &[]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        messages(&out.join("run.mcap"), "/filaments")
    };
    let straight = go("straight", &[]);
    let first = go("first", &["--checkpoint-every", "60"]);
    assert_eq!(first, straight, "checkpointing changed the run");
    let checkpoint = d.join("first/checkpoint-60.json");
    let second = go("second", &["--restart", checkpoint.to_str().unwrap()]);
    assert_eq!(second.len(), 6);
    assert!(
        second == straight[6..],
        "the restarted run differs from the straight one"
    );
    // A checkpoint of another scene is refused before anything starts.
    let other = d.join("other.toml");
    std::fs::write(
        &other,
        std::fs::read_to_string(&s)
            .unwrap()
            .replace("bending = 0.05", "bending = 0.06"),
    )
    .unwrap();
    let o = run(
        &[
            "run",
            other.to_str().unwrap(),
            "--out",
            d.join("other").to_str().unwrap(),
            "--restart",
            checkpoint.to_str().unwrap(),
        ],
        &[],
    );
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("another scene"));
}

#[test]
fn a_checkpoint_restarts_only_with_its_own_states_and_from_anywhere_it_is_moved() {
    let d = dir("checkpoint");
    let s = scene(&d, 120);
    let go = |out: &Path, extra: &[&str]| {
        let mut args = vec!["run", s.to_str().unwrap(), "--out", out.to_str().unwrap()];
        args.extend_from_slice(extra);
        run(&args, &[])
    };
    let ok = |o: &Output| assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let straight = d.join("straight");
    ok(&go(&straight, &[]));
    let straight = messages(&straight.join("run.mcap"), "/filaments");
    // Two runs of the same scene, checkpointed at steps 30, 60 and 90.
    let (first, other) = (d.join("first"), d.join("other"));
    ok(&go(&first, &["--checkpoint-every", "30"]));
    ok(&go(&other, &["--checkpoint-every", "30"]));
    // A run folder moved elsewhere restarts from its checkpoint as the original would.
    let moved = d.join("elsewhere/moved");
    std::fs::create_dir_all(moved.parent().unwrap()).unwrap();
    std::fs::rename(&first, &moved).unwrap();
    let checkpoint = moved.join("checkpoint-60.json");
    let resumed = d.join("resumed");
    ok(&go(&resumed, &["--restart", checkpoint.to_str().unwrap()]));
    assert!(
        messages(&resumed.join("run.mcap"), "/filaments") == straight[6..],
        "the restart from the moved folder differs from the straight run"
    );
    // Every mistake is refused with exit status 2, naming it, before anything is written.
    let refused = |name: &str, scene: &Path, spoil: &dyn Fn(&Path), expect: &[&str]| {
        let copy = d.join(format!("copy-{name}"));
        std::fs::create_dir_all(&copy).unwrap();
        for e in std::fs::read_dir(&moved).unwrap().flatten() {
            std::fs::copy(e.path(), copy.join(e.file_name())).unwrap();
        }
        spoil(&copy);
        let out = d.join(format!("refused-{name}"));
        let o = run(
            &[
                "run",
                scene.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
                "--restart",
                copy.join("checkpoint-60.json").to_str().unwrap(),
            ],
            &[],
        );
        let err = String::from_utf8_lossy(&o.stderr).to_string();
        assert_eq!(o.status.code(), Some(2), "{name}: {err}");
        for e in expect {
            assert!(err.contains(e), "{name}: {err:?} does not say {e:?}");
        }
        assert!(
            !out.exists(),
            "{name}: the refused run wrote {}",
            out.display()
        );
    };
    let nothing = |_: &Path| {};
    let changed = d.join("changed.toml");
    std::fs::write(
        &changed,
        std::fs::read_to_string(&s)
            .unwrap()
            .replace("bending = 0.05", "bending = 0.06"),
    )
    .unwrap();
    refused(
        "another-scene",
        &changed,
        &nothing,
        &[
            "another scene",
            "filaments.bending is 0.05 in the checkpoint, 0.06 here",
        ],
    );
    let replace = |state: &'static str, from: PathBuf| {
        move |c: &Path| {
            std::fs::copy(&from, c.join(state)).unwrap();
        }
    };
    refused(
        "another-run",
        &s,
        &replace("filaments-60.state", other.join("filaments-60.state")),
        &["filaments-60.state", "was written by run"],
    );
    refused(
        "another-step",
        &s,
        &replace("fluid-60.state", moved.join("fluid-30.state")),
        &["fluid-60.state", "holds step 30", "of step 60"],
    );
    refused(
        "missing",
        &s,
        &|c: &Path| std::fs::remove_file(c.join("fluid-60.state")).unwrap(),
        &["fluid-60.state", "No such file"],
    );
    refused(
        "truncated",
        &s,
        &|c: &Path| {
            let f = c.join("fluid-60.state");
            let b = std::fs::read(&f).unwrap();
            std::fs::write(&f, &b[..b.len() - 100]).unwrap();
        },
        &["fluid-60.state", "truncated"],
    );
    refused(
        "bit-flipped",
        &s,
        &|c: &Path| {
            let f = c.join("filaments-60.state");
            let mut b = std::fs::read(&f).unwrap();
            let k = b.len() / 2;
            b[k] ^= 0x10;
            std::fs::write(&f, &b).unwrap();
        },
        &["filaments-60.state", "SHA-256", "its bytes changed"],
    );
}

#[test]
fn a_run_stopped_by_a_signal_or_finished_goes_on_from_its_last_step_computing_none_again() {
    let d = dir("stop-checkpoint");
    let s = scene(&d, 400);
    let s_str = s.to_str().unwrap();
    let ok = |o: &Output| assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let straight = d.join("straight");
    ok(&run(
        &["run", s_str, "--out", straight.to_str().unwrap()],
        &[],
    ));
    let straight = messages(&straight.join("run.mcap"), "/filaments");
    // Stopped by SIGTERM part of the way, with checkpoints every 1000 steps (none periodic).
    let stopped = d.join("stopped");
    let mut c = cosim();
    c.args(["run", s_str, "--out", stopped.to_str().unwrap()])
        .args(["--checkpoint-every", "1000", "--progress-every", "0"]);
    let mut r = spawn_reading(c);
    r.wait_for_step(40);
    signal(r.child.id() as u64, "-TERM");
    let (status, err) = finish(r, Duration::from_secs(30));
    assert_eq!(status.code(), Some(143), "{err}");
    let first = summary(&stopped);
    let k = first["steps_completed"].as_u64().unwrap();
    assert!((40..400).contains(&k), "stopped at step {k}");
    let checkpoint = stopped.join(format!("checkpoint-{k}.json"));
    assert!(checkpoint.exists(), "no checkpoint at the stop, step {k}");
    // Continued from there: the straight run's records, and steps k..400 only.
    let rest = d.join("rest");
    ok(&run(
        &["run", s_str, "--out", rest.to_str().unwrap()]
            .into_iter()
            .chain(["--restart", checkpoint.to_str().unwrap()])
            .chain(["--checkpoint-every", "1000"])
            .collect::<Vec<_>>(),
        &[],
    ));
    let second = summary(&rest);
    assert_eq!(second["start_step"].as_u64(), Some(k), "{second}");
    let records = |d: &Path| messages(&d.join("run.mcap"), "/filaments");
    let (a, b) = (records(&stopped), records(&rest));
    // Records every 10 steps: the stopped run's up to k (and its last, at k), then the rest's.
    assert!(a[..(k / 10) as usize] == straight[..(k / 10) as usize]);
    assert!(
        b == straight[(k / 10) as usize..],
        "the continued run differs"
    );
    // The finished run checkpointed its last step: extended by 40 steps from there.
    let last = rest.join("checkpoint-400.json");
    assert!(last.exists(), "no checkpoint at the last step");
    let longer = scene(&d, 440);
    let extended = d.join("extended");
    ok(&run(
        &[
            "run",
            longer.to_str().unwrap(),
            "--out",
            extended.to_str().unwrap(),
            "--restart",
            last.to_str().unwrap(),
        ],
        &[],
    ));
    assert_eq!(summary(&extended)["start_step"].as_u64(), Some(400));
    assert_eq!(records(&extended).len(), 4);
}

#[test]
fn a_node_that_never_starts_is_named_within_the_startup_timeout_and_blocks_no_rerun() {
    let d = dir("startup");
    let text = std::fs::read_to_string(scene(&d, 40)).unwrap().replace(
        "[filaments]\n",
        "[filaments]\ncommand = [\"sh\", \"-c\", \"sleep 60\"]\n",
    );
    let s = d.join("never.toml");
    std::fs::write(&s, text).unwrap();
    let out = d.join("out");
    let go = || {
        let t0 = Instant::now();
        let o = run(
            &["run", s.to_str().unwrap(), "--out", out.to_str().unwrap()]
                .into_iter()
                .chain(["--startup-timeout", "1", "--quiet"])
                .collect::<Vec<_>>(),
            &[],
        );
        (o, t0.elapsed())
    };
    let (o, took) = go();
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("filaments") && err.contains("within 1s"),
        "{err}"
    );
    assert!(took < Duration::from_secs(30), "took {took:?}");
    let s1 = summary(&out);
    assert!(s1["status"].as_str().unwrap().starts_with("failed"), "{s1}");
    // Its node's children went with it (its process group).
    let sleeping = Command::new("pgrep")
        .args(["-f", "sleep 60"])
        .output()
        .unwrap();
    assert!(
        !String::from_utf8_lossy(&sleeping.stdout)
            .lines()
            .any(
                |p| std::fs::read_to_string(format!("/proc/{p}/cwd")).is_ok()
                    && std::fs::read_link(format!("/proc/{p}/cwd")).is_ok_and(|c| c == d)
            ),
        "the node's shell child outlived the run"
    );
    // A run that failed before its first step does not block the next one (no --overwrite).
    let (o, _) = go();
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert_eq!(o.status.code(), Some(1), "the rerun was refused: {err}");
    // Bad values of the option are refused by name.
    let o = run(
        &["run", s.to_str().unwrap(), "--out"]
            .into_iter()
            .chain([d.join("o2").to_str().unwrap(), "--startup-timeout", "0"])
            .collect::<Vec<_>>(),
        &[],
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--startup-timeout"));
}

#[test]
fn a_crashed_coordinator_leaves_a_readable_record_and_the_next_run_cleans_up() {
    let d = dir("coordinator-crash");
    let mut long = start_long(&d, &[], &[]);
    long.wait_for_step(30);
    signal(long.child.id() as u64, "-KILL");
    let nodes = long.nodes.clone();
    let _ = finish(long, Duration::from_secs(5));
    // The orphaned nodes notice their coordinator is gone and exit within a few seconds.
    for n in ["fluid", "filaments"] {
        let pid = nodes[n]["pid"].as_u64().unwrap();
        let t0 = Instant::now();
        while alive(pid) {
            assert!(
                t0.elapsed() < Duration::from_secs(10),
                "{n} outlived its coordinator"
            );
            std::thread::sleep(Duration::from_millis(10));
        }
    }
    // The record has no footer, but everything written before the crash reads in order.
    let record = d.join("out/run.mcap");
    let o = run(&["inspect", record.to_str().unwrap()], &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("incomplete") && text.contains("/filaments"),
        "{text}"
    );
    let script = r#"
import sys
from mcap.stream_reader import StreamReader
from mcap.records import Message
n = 0
try:
    for r in StreamReader(open(sys.argv[1], "rb")).records:
        n += isinstance(r, Message)
except Exception:
    pass
print(n)
"#;
    let py = Command::new("python3")
        .args(["-c", script])
        .arg(&record)
        .output()
        .unwrap();
    let n: u64 = String::from_utf8_lossy(&py.stdout).trim().parse().unwrap();
    assert!(n >= 2, "Python read {n} messages of the crashed run");
    // The next run starts, cleans what the dead run left in shared memory, and completes.
    fresh_run_completes("after-coordinator-crash");
}

/// A signal during a hung step stops the run at once as interrupted (not failed after the step
/// timeout), with its record finalised.
#[test]
fn a_signal_during_a_hung_step_stops_the_run_at_once() {
    let d = dir("signal-hung");
    let mut run = start_long(
        &d,
        &[("COSIM_FAULT", "filaments:hang:30")],
        &["--step-timeout", "60"],
    );
    run.wait_for_step(30);
    std::thread::sleep(Duration::from_millis(300));
    let nodes = run.nodes.clone();
    signal(run.child.id() as u64, "-TERM");
    // Well within the 60 s step timeout.
    let (status, err) = finish(run, Duration::from_secs(20));
    assert_eq!(status.code(), Some(143), "{err}");
    let s = summary(&d.join("out"));
    assert_eq!(
        s["status"].as_str().unwrap(),
        "interrupted (SIGTERM)",
        "{s}"
    );
    for n in ["fluid", "filaments"] {
        assert!(
            !alive(nodes[n]["pid"].as_u64().unwrap()),
            "{n} left running"
        );
    }
    check_record(&d);
}
