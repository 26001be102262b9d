//! Snapshots for ParaView (`[record] fields_every`): the VTK files a run writes read back with
//! the `vtk` Python package (installed by `.ci/run`) hold exactly the fields recorded in
//! run.mcap (decoded by Python's `mcap` and numpy), at the right times; the .pvd lists every
//! one; `cosim export` writes the same files from the record; `cosim check` sizes them.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn cosim() -> Command {
    tests::binary("cosim")
}

fn work(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("cosim-snapshots-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The quickstart cut to `steps` steps of 0.005, with `fields_every`.
fn scene(dir: &Path, steps: u64, fields_every: u64) -> PathBuf {
    let text = std::fs::read_to_string(tests::scenes().join("quickstart.toml"))
        .unwrap()
        .replace("steps = 400", &format!("steps = {steps}"))
        .replace(
            "interval = 10",
            &format!("interval = 10\nfields_every = {fields_every}"),
        );
    let path = dir.join("scene.toml");
    std::fs::write(&path, text).unwrap();
    path
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

fn run(scene: &Path, out: &Path) -> Output {
    cosim()
        .arg("run")
        .arg(scene)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap()
}

fn read_back(dir: &Path) -> serde_json::Value {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("python/read_snapshots.py");
    let o = Command::new("python3")
        .arg(script)
        .arg(dir)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    serde_json::from_slice(&o.stdout).unwrap()
}

#[test]
fn the_snapshots_read_back_in_vtk_as_recorded_and_the_series_lists_each_with_its_time() {
    let dir = work("run");
    let s = scene(&dir, 200, 100);
    // `cosim check` states the snapshots' size before the run.
    let o = cosim().arg("check").arg(&s).output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let plan = text(&o);
    let line = plan
        .lines()
        .find(|l| l.trim_start().starts_with("snapshots:"))
        .unwrap_or_else(|| panic!("{plan}"));
    assert!(line.contains("2 (every 100 steps)"), "{line}");
    let each: f64 = line
        .split("≈ ")
        .nth(1)
        .unwrap()
        .split(' ')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    let out = dir.join("out");
    let o = run(&s, &out);
    assert!(o.status.success(), "{}", text(&o));
    assert!(
        text(&o).contains("4 snapshots, for ParaView"),
        "{}",
        text(&o)
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["snapshots"], 4);
    let r = read_back(&out);
    let snaps = r["snapshots"].as_array().unwrap();
    assert!(r["missing"].as_array().unwrap().is_empty(), "{r}");
    // Both nodes at steps 100 and 200, t = 0.5 and 1 (Δt 0.005), in the record and the files.
    let mut seen: Vec<(String, u64, f64, f64)> = snaps
        .iter()
        .map(|x| {
            (
                x["node"].as_str().unwrap().to_string(),
                x["step"].as_u64().unwrap(),
                x["time"].as_f64().unwrap(),
                x["file_time"].as_f64().unwrap(),
            )
        })
        .collect();
    seen.sort_by(|a, b| (a.1, &a.0).cmp(&(b.1, &b.0)));
    let want = [
        ("filaments", 100),
        ("fluid", 100),
        ("filaments", 200),
        ("fluid", 200),
    ];
    assert_eq!(seen.len(), 4, "{r}");
    for ((node, step, time, file_time), (n, st)) in seen.iter().zip(want) {
        assert_eq!((node.as_str(), *step), (n, st));
        assert!(
            (time - st as f64 * 0.005).abs() < 1e-12 && time == file_time,
            "{r}"
        );
    }
    // The files hold the recorded values to the bit, none of them NaN.
    assert_eq!(r["max_difference"].as_f64().unwrap(), 0.0, "{r}");
    assert_eq!(r["nan"], false, "{r}");
    // Where VTK places the cells: each of the 32 rows of the last snapshot, averaged over x and
    // z, moves with the Couette flow u = γ̇ (y − 1) at the row's height, to within the one
    // filament's effect on the mean profile (0.015 measured; a wrong cell order mixes rows 1/16
    // to 2 L apart, errors of 0.06 to 2).
    let heights = r["row_heights"].as_array().unwrap();
    assert_eq!(heights.len(), 32, "{r}");
    for (y, u) in heights.iter().zip(r["row_mean_u"].as_array().unwrap()) {
        let (y, u) = (y.as_f64().unwrap(), u.as_f64().unwrap());
        assert!((u - (y - 1.0)).abs() < 0.03, "row at y = {y}: ⟨u⟩ = {u}");
    }
    // The fluid's first cell (y = Δy/2 = 1/32 above the bottom wall, far from the filament)
    // moves with the Couette flow u = γ̇ (y − 1) to within the filament's disturbance.
    for x in snaps.iter().filter(|x| x["node"] == "fluid") {
        let u = x["first_velocity"][0].as_f64().unwrap();
        assert!((u - (1.0 / 32.0 - 1.0)).abs() < 0.01, "{u}");
    }
    // The series: every snapshot, with its time, one part per node.
    let pvd = r["pvd"].as_array().unwrap();
    assert_eq!(pvd.len(), 4, "{r}");
    for x in snaps {
        assert!(
            pvd.iter()
                .any(|e| e["file"] == x["file"] && e["time"] == x["time"]),
            "{x} not in {pvd:?}"
        );
    }
    // The plan's size per step is the files' (to 1 %).
    let files: f64 = snaps
        .iter()
        .filter(|x| x["step"] == 100)
        .map(|x| x["bytes"].as_f64().unwrap())
        .sum();
    assert!(
        (each * 1e6 - files).abs() < 0.01 * files,
        "{each} MB against {files} B"
    );
    // The report draws the suspension over the fluid's last snapshot.
    let report = dir.join("report");
    let o = cosim()
        .arg("report")
        .arg(out.join("run.mcap"))
        .arg("--out")
        .arg(&report)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let png = std::fs::read(report.join("snapshot.png")).unwrap();
    assert!(
        png.starts_with(b"\x89PNG") && png.len() > 10_000,
        "{}",
        png.len()
    );
    // `cosim export` writes the same files from the record alone.
    let exported = dir.join("exported");
    let o = cosim()
        .arg("export")
        .arg(out.join("run.mcap"))
        .arg("--vtk")
        .arg(&exported)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    for x in snaps {
        let f = x["file"].as_str().unwrap();
        assert_eq!(
            std::fs::read(out.join(f)).unwrap(),
            std::fs::read(exported.join(f)).unwrap(),
            "{f}"
        );
    }
    assert_eq!(
        std::fs::read(out.join("run.pvd")).unwrap(),
        std::fs::read(exported.join("run.pvd")).unwrap()
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_run_without_snapshots_says_so_and_export_and_check_refuse_what_cannot_be() {
    let dir = work("none");
    // fields_every beyond the run: none written, and the run says so.
    let s = scene(&dir, 40, 500);
    let o = cosim().arg("check").arg(&s).output().unwrap();
    assert!(
        text(&o)
            .contains("snapshots: none (record.fields_every = 500 is beyond the run's 40 steps)"),
        "{}",
        text(&o)
    );
    let out = dir.join("out");
    let o = run(&s, &out);
    assert!(o.status.success(), "{}", text(&o));
    assert!(
        text(&o).contains("no snapshot: record.fields_every = 500 is beyond the 40 steps run"),
        "{}",
        text(&o)
    );
    assert!(!out.join("snapshots").exists() && !out.join("run.pvd").exists());
    // Export of a record without snapshots: exit 2, nothing written.
    let target = dir.join("vtk");
    let o = cosim()
        .arg("export")
        .arg(out.join("run.mcap"))
        .arg("--vtk")
        .arg(&target)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("no snapshots recorded"), "{}", text(&o));
    assert!(!target.exists());
    // fields_every = 0 is refused by name, before anything runs.
    let zero = scene(&dir, 40, 0);
    for args in [vec!["check"], vec!["run"]] {
        let mut c = cosim();
        c.args(&args).arg(&zero);
        if args[0] == "run" {
            c.arg("--out").arg(dir.join("zero"));
        }
        let o = c.output().unwrap();
        assert_eq!(o.status.code(), Some(2), "{}", text(&o));
        assert!(
            text(&o).contains("record.fields_every = 0: must be in [1,"),
            "{}",
            text(&o)
        );
    }
    assert!(!dir.join("zero").exists());
    // A series larger than the free disk: a snapshot of every step for 10⁸ steps (≈ 2.6 MB
    // each) is refused by check and run, naming the size and the free space.
    let huge = scene(&dir, 100_000_000, 1);
    for args in [vec!["check"], vec!["run"]] {
        let mut c = cosim();
        c.args(&args).arg(&huge);
        if args[0] == "run" {
            c.arg("--out").arg(dir.join("huge"));
        }
        let o = c.output().unwrap();
        assert_eq!(o.status.code(), Some(2), "{}", text(&o));
        let t = text(&o);
        assert!(
            t.contains("its snapshots (record.fields_every = 1: 100000000 of ≈ 2.6 MB")
                && t.contains("GB is free where the run writes"),
            "{t}"
        );
    }
    assert!(!dir.join("huge").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_analysis_example_recomputes_the_reports_viscosity_and_end_to_end_distance() {
    let dir = work("analyse");
    let out = dir.join("out");
    let o = run(&tests::scenes().join("quickstart.toml"), &out);
    assert!(o.status.success(), "{}", text(&o));
    let report = dir.join("report");
    let o = cosim()
        .arg("report")
        .arg(out.join("run.mcap"))
        .arg("--out")
        .arg(&report)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(report.join("report.json")).unwrap())
            .unwrap();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/analyse_run.py");
    let o = Command::new("python3")
        .arg(script)
        .arg(out.join("run.mcap"))
        .arg("--json")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let mine: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(mine["from"], r["window"]["from"]);
    assert_eq!(mine["records"], r["window"]["records"]);
    // From the raw wall stresses and the recorded points, against the report's averages (the
    // sums in another order: round-off).
    for (k, theirs) in [
        ("eta_wall", &r["averages"]["eta_wall"]["mean"]),
        (
            "mean_end_to_end",
            &r["averages"]["filaments.mean_end_to_end"]["mean"],
        ),
    ] {
        let (a, b) = (mine[k].as_f64().unwrap(), theirs.as_f64().unwrap());
        assert!((a - b).abs() <= 1e-12 * b.abs(), "{k}: {a} against {b}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
