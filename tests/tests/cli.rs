//! The `cosim` binary end to end: check, run, inspect, and bad scenes refused before any work.
//! The MCAP file is read back by an independent reader, Python's `mcap` package (installed by
//! `.ci/run`).

use std::path::{Path, PathBuf};
use std::process::Command;

fn cosim() -> Command {
    tests::binary("cosim")
}

fn scene(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../scenes")
        .join(name)
}

fn out_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("cosim-test-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// `cosim report RUN --out DIR` (it must succeed): the report.json it wrote and what it printed.
fn report(run: &Path, dir: &Path) -> (serde_json::Value, String) {
    let o = cosim()
        .arg("report")
        .arg(run)
        .arg("--out")
        .arg(dir)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let json =
        serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap();
    (json, String::from_utf8_lossy(&o.stdout).into_owned())
}

#[test]
fn the_quickstart_runs_and_its_record_reads_back_with_python_mcap() {
    let out = out_dir("quickstart");
    let o = cosim()
        .args(["run", scene("quickstart.toml").to_str().unwrap(), "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["status"], "completed");
    assert_eq!(summary["steps_completed"], 400);
    // The implicit coupling (the default) converged every step: its last step's residual is
    // within the tolerance, no step was committed unconverged.
    let last = &summary["last_step"]["coupling"];
    assert!(last["iterations"].as_u64().unwrap() >= 1, "{last}");
    assert!(last["residual"].as_f64().unwrap() <= 1e-3, "{last}");
    let c = &summary["coupling"];
    assert_eq!(c["scheme"], "implicit");
    assert_eq!(c["unconverged_steps"], 0, "{c}");
    assert!(c["mean_iterations"].as_f64().unwrap() >= 1.0, "{c}");
    let records = summary["records"].as_u64().unwrap();
    assert_eq!(records, 40);
    let script = r#"
import sys
from mcap.reader import make_reader
with open(sys.argv[1], "rb") as f:
    r = make_reader(f)
    topics = {}
    for schema, channel, message in r.iter_messages():
        topics[channel.topic] = topics.get(channel.topic, 0) + 1
    f.seek(0)
    meta = {m.name: m.metadata for m in make_reader(f).iter_metadata()}
    f.seek(0)
    attached = {a.name: a.data for a in make_reader(f).iter_attachments()}
names = ",".join(sorted(meta))
run = meta["run"]
print(topics.get("/filaments", 0), topics.get("/diagnostics", 0), names)
print(run["scene.sha256"], run["transport"], run["fluid.threads"], run["machine.cores"])
print(meta["versions"]["iceoryx2"], meta["versions"]["mcap"], "git_commit" in meta["versions"])
print(attached["scene.toml"].decode() == meta["scene"]["toml"])
"#;
    let py = Command::new("python3")
        .args(["-c", script])
        .arg(out.join("run.mcap"))
        .output()
        .expect("python3");
    assert!(
        py.status.success(),
        "the Python mcap reader failed: {}",
        String::from_utf8_lossy(&py.stderr)
    );
    let text = String::from_utf8_lossy(&py.stdout);
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[0], format!("{records} {records} run,scene,versions"));
    // The run's settings: the scene's sha256 (64 hex digits), transport, threads, machine.
    let run: Vec<&str> = lines[1].split_whitespace().collect();
    assert_eq!(run[0].len(), 64, "{text}");
    assert!(run[0].chars().all(|c| c.is_ascii_hexdigit()), "{text}");
    assert!(
        lines[1].contains("iceoryx2 (event, polls 200 µs)"),
        "{text}"
    );
    assert_eq!(lines[2], "0.10.0 0.26.0 True", "{text}");
    assert_eq!(
        lines[3], "True",
        "the attached scene is not the recorded one: {text}"
    );
    let o = cosim()
        .args(["inspect"])
        .arg(out.join("run.mcap"))
        .output()
        .unwrap();
    assert!(o.status.success());
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("/filaments: 40 messages"), "{text}");
    assert!(text.contains("name = \"quickstart\""), "{text}");
    assert!(
        text.contains("metadata run:") && text.contains("scene.sha256: "),
        "{text}"
    );
    assert!(
        text.contains("attachment scene.toml (application/toml"),
        "{text}"
    );
    layout_paths_exist(&out.join("run.mcap"));
    // The report: averages after the transient with errors, the time series and the plots.
    let report_dir = out.join("report");
    let (r, printed) = report(&out.join("run.mcap"), &report_dir);
    assert_eq!(
        r["window"]["from"], 1.0,
        "half the recorded time by default"
    );
    // Every step's coupling reached the record (/coupling) and the report: 400 steps, each
    // converged within the tolerance, with its iterations plotted.
    assert!(text.contains("/coupling: 400 messages"), "{text}");
    let c = &r["coupling"]["run"];
    assert_eq!(c["steps"], 400, "{c}");
    assert_eq!(c["unconverged_steps"], 0, "{c}");
    assert!(c["mean_iterations"].as_f64().unwrap() >= 1.0, "{c}");
    assert!(c["max_residual"].as_f64().unwrap() <= 1e-3, "{c}");
    // The record's iterations are the run's own count (summary.json, kept by the coordinator
    // as it ran), and the printed line gives the window's mean and the whole run's.
    let counted = summary["coupling"]["mean_iterations"].as_f64().unwrap();
    assert_eq!(c["mean_iterations"].as_f64().unwrap(), counted, "{c}");
    let window = &r["coupling"]["window"];
    let steps = window["steps"].as_u64().unwrap();
    assert!(
        (200..=201).contains(&steps),
        "t ≥ 1 of 400 steps of 0.005: {window}"
    );
    let in_window = window["mean_iterations"].as_f64().unwrap();
    // The start-up takes more iterations than the window: the two means tell the parts apart.
    assert_ne!(format!("{in_window:.3}"), format!("{counted:.3}"), "{r}");
    let line = format!(
        "coupling (implicit): {in_window:.3} iterations a step over the window's {steps} steps, \
         at most {}, {} unconverged; over the whole run's 400 steps: {counted:.3} a step, at most \
         {}, 0 unconverged",
        window["max_iterations"], window["unconverged_steps"], c["max_iterations"]
    );
    assert!(printed.contains(&line), "{line} in {printed}");
    assert!(report_dir.join("coupling.png").is_file());
    for name in [
        "eta_wall",
        "eta_stress",
        "eta_filaments",
        "eta_reynolds",
        "eta_particle",
        "n1",
        "n2",
    ] {
        let a = &r["averages"][name];
        assert!(
            a["mean"].as_f64().is_some_and(f64::is_finite),
            "{name}: {a}"
        );
        assert!(a["stderr"].as_f64().is_some(), "{name}: {a}");
        assert_eq!(a["records"], 21, "{name}: t = 1.0, 1.05 .. 2.0: {a}");
    }
    let csv = std::fs::read_to_string(report_dir.join("series.csv")).unwrap();
    assert_eq!(csv.lines().count(), 41, "a header and one line per record");
    assert!(csv.lines().next().unwrap().contains("eta_wall"));
    // Across the process boundary too, the force the fluid spread is minus the force the
    // filament felt, in every record, to the round-off of the two sums over its 85 markers.
    // A marker's term w|F| is at most w g U/Δt, a slip of the wall speed U = 1 under the
    // forcing F = g (U − u)/Δt of the implicit coupling, g = 1 + Δt/(Re Δx²) (Δt 5e-3,
    // Re 0.1, Δx 1/16: g = 13.8), w = (π/4) d² Δs / 5 (d = 1/8, Δs = 1/16): 2 · 85 · w g/Δt · ε.
    let (dt, re, dx, d, ds) = (5e-3, 0.1, 1.0 / 16.0, 1.0 / 8.0, 1.0 / 16.0);
    let gain = 1.0 + dt / (re * dx * dx);
    let term = std::f64::consts::FRAC_PI_4 * d * d * ds / 5.0 * gain / dt;
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let column = |name: &str| header.iter().position(|h| *h == name).expect(name);
    for line in csv.lines().skip(1) {
        let cells: Vec<f64> = line.split(',').map(|c| c.parse().unwrap()).collect();
        for c in ["x", "y", "z"] {
            let spread = cells[column(&format!("fluid.spread_force_{c}"))];
            let felt = cells[column(&format!("filaments.fluid_force_{c}"))];
            assert!(
                (spread + felt).abs() <= 2.0 * 85.0 * term * f64::EPSILON,
                "{c}: spread {spread:e}, felt {felt:e} ({line})"
            );
        }
    }
    // The cost of a step, split: every part measured, the parts within the step.
    let cost = &r["cost_per_step"];
    let step = cost["step"].as_f64().unwrap();
    for part in [
        "fluid_navier_stokes",
        "ibm_spread",
        "ibm_interpolate",
        "filament_structure_and_coupling",
        "transfer",
        "recording",
    ] {
        let v = cost[part].as_f64().unwrap_or(f64::NAN);
        assert!(
            v >= 0.0 && v < step,
            "{part}: {v} s of a {step} s step ({cost})"
        );
    }
    // Each node's CPU time is measured beside its wall time.
    for (cpu, wall) in [
        ("fluid_compute_cpu", "fluid_compute"),
        ("filament_compute_cpu", "filament_compute"),
    ] {
        let (c, w) = (cost[cpu].as_f64(), cost[wall].as_f64());
        assert!(
            c.is_some_and(|c| c > 0.0) && w.is_some_and(|w| w > 0.0),
            "{cpu}: {c:?}, {wall}: {w:?} ({cost})"
        );
    }
    for png in ["viscosity.png", "shapes.png"] {
        let bytes = std::fs::read(report_dir.join(png)).unwrap();
        assert_eq!(&bytes[1..4], b"PNG", "{png}");
    }
    // The last shapes, co-located in the shear plane: the quickstart's one filament of 17
    // nodes, its centroid at the origin to the file's 1e-5, no segment longer than the
    // inextensible Δs = L/16 (to the inextensibility error and the rounding).
    let shapes = std::fs::read_to_string(report_dir.join("shapes.csv")).unwrap();
    let mut lines = shapes.lines();
    assert_eq!(lines.next(), Some("filament,node,x,y"));
    let points: Vec<[f64; 4]> = lines
        .map(|l| {
            let c: Vec<f64> = l.split(',').map(|c| c.parse().unwrap()).collect();
            [c[0], c[1], c[2], c[3]]
        })
        .collect();
    assert_eq!(points.len(), 17, "{shapes}");
    for (i, p) in points.iter().enumerate() {
        assert_eq!((p[0], p[1]), (0.0, i as f64));
    }
    for k in [2, 3] {
        let mean = points.iter().map(|p| p[k]).sum::<f64>() / 17.0;
        assert!(mean.abs() <= 1e-5, "centroid {mean}");
    }
    for w in points.windows(2) {
        let ds = (w[1][2] - w[0][2]).hypot(w[1][3] - w[0][3]);
        assert!(ds <= 1.0 / 16.0 * (1.0 + 1e-3) + 2e-5, "segment {ds}");
    }
    // From after the end: refused, naming the option.
    let o = cosim()
        .arg("report")
        .arg(out.join("run.mcap"))
        .args(["--from", "99", "--out"])
        .arg(&report_dir)
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("--from 99"));
}

#[test]
fn bad_scenes_are_refused_by_check_and_run_naming_the_field() {
    let good = std::fs::read_to_string(scene("quickstart.toml")).unwrap();
    let cases = [
        (
            good.replace("reynolds = 0.1", "reynolds = 0.1\ncolour = 3"),
            "colour",
        ),
        (good.replace("dt = 0.005", "dt = -0.005"), "run.dt"),
        (
            good.replace("size = [2.0, 2.0, 2.0]", "size = [1.1, 2.0, 2.0]")
                .replace("start = [0.5, 0.65, 1.0]", "start = [0.05, 0.65, 1.0]"),
            "fluid.size[0]",
        ),
        (
            good.replace("start = [0.5, 0.65, 1.0]", "start = [0.5, 1.95, 1.0]"),
            "filaments.placement[0]",
        ),
        // A volume fraction that random sequential addition cannot reach in this box.
        (
            good.replace(
                "[[filaments.placement]]\nstart = [0.5, 0.65, 1.0]\ndirection = [1.0, 0.7, 0.0]\n",
                "[filaments.suspension]\nvolume_fraction = 0.3\n",
            ),
            "could not be reached",
        ),
        // A suspension with contacts at a wall CFL of 2.4: far beyond every measured limit.
        (
            std::fs::read_to_string(scene("suspension-reduced.toml"))
                .unwrap()
                .replace("dt = 0.001", "dt = 0.1"),
            "run.dt = 0.1: the advective CFL at the wall speed 1.5 is 2.40",
        ),
        // A second filament placed across the first (their axes meet at its start).
        (
            good.replace(
                "direction = [1.0, 0.7, 0.0]\n",
                "direction = [1.0, 0.7, 0.0]\n\n[[filaments.placement]]\nstart = [0.5, 0.65, 1.0]\ndirection = [1.0, 0.7, 0.3]\n",
            ),
            "filaments.placement[1]",
        ),
        // An external filament node whose program cannot be started.
        (
            good.replace("[filaments]\n", "[filaments]\ncommand = [\"no-such-node-program\"]\n"),
            "no-such-node-program is not found on PATH",
        ),
        (
            good.replace("[filaments]\n", "[filaments]\ncommand = [\"./node.txt\"]\n"),
            "node.txt is not executable",
        ),
        (
            good.replace("[filaments]\n", "[filaments]\ncommand = [\"./\", \"x\"]\n"),
            "is a directory",
        ),
    ];
    for (k, (text, field)) in cases.iter().enumerate() {
        let dir = out_dir(&format!("bad{k}"));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("scene.toml");
        std::fs::write(&path, text).unwrap();
        std::fs::write(dir.join("node.txt"), "not a program").unwrap();
        for args in [vec!["check"], vec!["run"]] {
            let mut c = cosim();
            c.args(&args).arg(&path);
            if args[0] == "run" {
                c.arg("--out").arg(dir.join("out"));
            }
            let o = c.output().unwrap();
            let err = String::from_utf8_lossy(&o.stderr);
            assert_eq!(
                o.status.code(),
                Some(2),
                "{args:?} accepted a bad scene: {err}"
            );
            assert!(err.contains(field), "{args:?}: {err} does not name {field}");
        }
        // Refused before any work: no output directory was made.
        assert!(
            !dir.join("out").exists(),
            "run started before refusing the scene"
        );
    }
}

#[test]
fn pinned_nodes_run_where_asked_and_bad_pins_are_refused() {
    let out = out_dir("pinned");
    let o = cosim()
        .args(["run", scene("quickstart.toml").to_str().unwrap(), "--out"])
        .arg(&out)
        .args(["--pin", "fluid=0,filament=1"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    if cores >= 2 {
        assert_eq!(
            summary["placement"]["fluid"]["cpus_allowed"], "0",
            "{summary}"
        );
        assert_eq!(
            summary["placement"]["filaments"]["cpus_allowed"], "1",
            "{summary}"
        );
    }
    for bad in ["fluid=999", "solver=0", "fluid:0"] {
        let o = cosim()
            .args(["run", scene("quickstart.toml").to_str().unwrap(), "--out"])
            .arg(out_dir("badpin"))
            .args(["--pin", bad])
            .output()
            .unwrap();
        assert!(!o.status.success(), "--pin {bad} accepted");
        assert!(String::from_utf8_lossy(&o.stderr).contains("--pin"));
    }
}

#[test]
fn check_states_which_models_are_on_and_why() {
    let models = |name: &str| {
        let o = cosim().arg("check").arg(scene(name)).output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8_lossy(&o.stdout).into_owned()
    };
    let one = models("quickstart.toml");
    for line in [
        "fluid: on",
        "coupling: on",
        "gravity: off (neutrally buoyant",
        "interactions: off (a single filament has no partner)",
    ] {
        assert!(one.contains(line), "quickstart: no {line:?} in\n{one}");
    }
    let many = models("suspension-reduced.toml");
    for line in [
        "placement: random suspension of 324 filaments, φ = 0.0530",
        "interactions: on, lubrication below h = 0.25 d",
    ] {
        assert!(many.contains(line), "suspension: no {line:?} in\n{many}");
    }
    let vacuum = models("hanging-filament.toml");
    assert!(vacuum.contains("fluid: off"), "{vacuum}");
    assert!(vacuum.contains("gravity: on"), "{vacuum}");
}

#[test]
fn a_scene_too_large_for_the_machine_is_refused_naming_estimate_and_limit() {
    let good = std::fs::read_to_string(scene("quickstart.toml")).unwrap();
    let cells = good
        .lines()
        .find(|l| l.starts_with("cells = "))
        .expect("the quickstart gives its cells")
        .to_string();
    let text = good.replace(&cells, "cells = [4096, 4096, 4096]");
    let dir = out_dir("huge");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("scene.toml");
    std::fs::write(&path, text).unwrap();
    for args in [vec!["check"], vec!["run"]] {
        let mut c = cosim();
        c.args(&args).arg(&path);
        if args[0] == "run" {
            c.arg("--out").arg(dir.join("out"));
        }
        let o = c.output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(
            err.contains("needs ≈") && err.contains("available") && err.contains("fluid.cells"),
            "{args:?}: {err}"
        );
        if args[0] == "check" {
            // The verdict is the first line of the plan.
            let first = String::from_utf8_lossy(&o.stdout);
            let first = first.lines().next().unwrap_or("");
            assert!(first.contains("): refused: needs ≈"), "{first}");
        }
    }
    assert!(
        !dir.join("out").exists(),
        "the refused run made its directory"
    );
    // `cosim check SCENE | head -1`: the pipe closed after the first line does not turn the
    // refusal into a success.
    let mut c = cosim()
        .arg("check")
        .arg(&path)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let mut line = String::new();
    use std::io::BufRead;
    std::io::BufReader::new(c.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    assert!(line.contains("refused"), "{line}");
    assert_eq!(c.wait().unwrap().code(), Some(2));
}

#[test]
fn inspect_refuses_a_file_that_is_not_mcap() {
    let dir = out_dir("not-mcap");
    std::fs::create_dir_all(&dir).unwrap();
    let cases: [(&str, Vec<u8>); 3] = [
        ("empty.mcap", vec![]),
        (
            "random.mcap",
            (0..4096u32)
                .map(|k| (k.wrapping_mul(2654435761) >> 13) as u8)
                .collect(),
        ),
        ("text.mcap", b"name = \"not a record\"\n".to_vec()),
    ];
    for (name, bytes) in cases {
        let path = dir.join(name);
        std::fs::write(&path, bytes).unwrap();
        for cmd in [vec!["inspect"], vec!["report"]] {
            let mut c = cosim();
            c.args(&cmd).arg(&path);
            if cmd[0] == "report" {
                c.arg("--out").arg(dir.join("report"));
            }
            let o = c.output().unwrap();
            let err = String::from_utf8_lossy(&o.stderr);
            assert_eq!(o.status.code(), Some(2), "{cmd:?} {name}: {err}");
            assert!(
                err.contains("not an MCAP file") && err.contains(name),
                "{err}"
            );
        }
    }
    assert!(!dir.join("report").exists());
}

#[test]
fn a_closed_output_pipe_ends_a_command_quietly() {
    for args in [
        vec!["check", "quickstart.toml"],
        vec!["check", "paper-couette.toml"],
    ] {
        // Standard output is a pipe whose reading end is closed before the command starts
        // (as `| head -0` becomes): every write fails with EPIPE.
        let (reader, writer) = std::io::pipe().unwrap();
        drop(reader);
        let o = cosim()
            .arg(args[0])
            .arg(scene(args[1]))
            .stdout(writer)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(o.status.success(), "{args:?}: {err}");
        assert!(
            !err.contains("panicked") && err.is_empty(),
            "{args:?}: {err}"
        );
    }
}

#[test]
fn every_binary_and_subcommand_prints_its_help() {
    for (bin, args) in [
        ("cosim", vec!["--help"]),
        ("cosim", vec!["run", "--help"]),
        ("cosim", vec!["bench", "transport", "--help"]),
        ("fluid-bench", vec!["step", "--help"]),
        ("fluid-bench", vec!["--help"]),
        ("filament-bench", vec!["cost", "--help"]),
        ("fluid-node", vec!["--help"]),
        ("filament-node", vec!["--help"]),
    ] {
        let o = tests::binary(bin).args(&args).output().unwrap();
        let text = String::from_utf8_lossy(&o.stdout);
        assert!(
            o.status.success(),
            "{bin} {args:?}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        // Help, not the work: a benchmark's output has no usage line.
        assert!(text.contains("Usage:"), "{bin} {args:?}: {text}");
    }
}

/// Every `/diagnostics` path the Foxglove layout plots is a field of the recorded diagnostics.
fn layout_paths_exist(record: &Path) {
    let layout: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../docs/foxglove-layout.json"
        ))
        .unwrap(),
    )
    .unwrap();
    let bytes = std::fs::read(record).unwrap();
    let diagnostics: serde_json::Value = mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| m.unwrap())
        .find(|m| m.channel.topic == "/diagnostics")
        .map(|m| serde_json::from_slice(&m.data).unwrap())
        .expect("a diagnostics message");
    let mut plotted = 0;
    for (id, panel) in layout["configById"].as_object().unwrap() {
        for p in panel["paths"].as_array().into_iter().flatten() {
            let path = p["value"].as_str().unwrap();
            let mut fields = path.split('.');
            assert_eq!(fields.next(), Some("/diagnostics"), "{id}: {path}");
            let mut v = &diagnostics;
            for f in fields {
                v = &v[f];
            }
            assert!(
                v.is_number(),
                "{id} plots {path}, which the record lacks: {diagnostics}"
            );
            plotted += 1;
        }
    }
    assert!(plotted >= 10, "the layout plots {plotted} paths");
    assert!(layout["configById"]["3D!filaments"]["topics"]["/filaments"]["visible"] == true);
}

/// Progress: an updating bar on a terminal (a pseudo-terminal from util-linux `script`),
/// plain lines at most every `--progress-every` seconds otherwise (the first record and the
/// end, for a run shorter than that), nothing with `--quiet`.
#[test]
fn progress_is_a_bar_on_a_terminal_lines_otherwise_and_nothing_when_quiet() {
    let steps = |err: &str| err.lines().filter(|l| l.starts_with("step ")).count();
    let run = |name: &str, extra: &[&str]| {
        let o = cosim()
            .args(["run", scene("quickstart.toml").to_str().unwrap(), "--out"])
            .arg(out_dir(name))
            .args(extra)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8_lossy(&o.stderr).into_owned()
    };
    let quiet = run("progress-quiet", &["--quiet"]);
    assert_eq!(steps(&quiet), 0, "{quiet}");
    let plain = run("progress-plain", &["--progress-every", "60"]);
    assert_eq!(steps(&plain), 2, "the first record and the last: {plain}");
    assert!(plain.contains("step 400/400  t = 2.000000"), "{plain}");
    let every = run("progress-every", &["--progress-every", "0"]);
    assert_eq!(steps(&every), 40, "every record: {every}");
    // On a terminal: one line redrawn in place (carriage returns), ending at the last step.
    let cosim = tests::binary("cosim").get_program().to_owned();
    let command = format!(
        "{} run {} --out {}",
        cosim.to_string_lossy(),
        scene("quickstart.toml").display(),
        out_dir("progress-tty").display()
    );
    let o = std::process::Command::new("script")
        .args(["-qec", &command, "/dev/null"])
        .output()
        .expect("util-linux `script`, for a pseudo-terminal");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let tty = String::from_utf8_lossy(&o.stdout);
    assert!(tty.matches('\r').count() > 5, "not redrawn in place: {tty}");
    assert!(tty.contains("step 400/400  t = 2.000000"), "{tty}");
    assert!(
        !tty.contains("steps/s  ETA"),
        "plain lines on a terminal: {tty}"
    );
}

#[test]
fn every_mistake_in_the_output_path_is_refused_with_status_2_naming_it() {
    let dir = out_dir("out-path");
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("a-file");
    std::fs::write(&file, "x").unwrap();
    let dangling = dir.join("dangling");
    let _ = std::fs::remove_file(&dangling);
    std::os::unix::fs::symlink(dir.join("no/such/target"), &dangling).unwrap();
    let campaign = dir.join("campaign.toml");
    std::fs::write(
        &campaign,
        format!(
            "base = {:?}\n[[case]]\nname = \"a\"\n",
            scene("quickstart.toml").display().to_string()
        ),
    )
    .unwrap();
    let cases = [
        (file.clone(), "not a directory"),
        (
            file.join("below"),
            "is a file, so nothing can be made below it",
        ),
        (dangling.clone(), "a symbolic link to"),
    ];
    for (command, input) in [
        ("run", scene("quickstart.toml")),
        ("sweep", campaign.clone()),
    ] {
        for (out, says) in &cases {
            let o = cosim()
                .arg(command)
                .arg(&input)
                .arg("--out")
                .arg(out)
                .output()
                .unwrap();
            let err = String::from_utf8_lossy(&o.stderr);
            assert_eq!(
                o.status.code(),
                Some(2),
                "{command} {}: {err}",
                out.display()
            );
            assert!(
                err.contains(&out.display().to_string()) && err.contains(says),
                "{command} {}: {err}",
                out.display()
            );
        }
    }
    assert!(!dir.join("no").exists(), "the link's target was made");
}
