//! `cosim report` on a record with a known answer, through the `cosim` binary with the nodes
//! as threads (`--transport in-process`: no node binaries needed, so cargo-mutants' runs of this
//! package's tests exercise it).

use std::path::Path;
use std::process::Command;

fn cosim() -> Command {
    Command::new(env!("CARGO_BIN_EXE_cosim"))
}

/// `cosim report RUN --out DIR` (it must succeed) and the report.json it wrote.
fn report(run: &Path, dir: &Path) -> serde_json::Value {
    let o = cosim()
        .arg("report")
        .arg(run)
        .arg("--out")
        .arg(dir)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap()
}

#[test]
fn a_fluid_only_couette_record_reports_the_fluids_own_viscosity() {
    // Steady plane Couette flow, no filaments, Re = 2, γ̇ = 1.5: the wall stress is μγ̇ exactly
    // (the one-sided gradient is exact for a linear profile), so η_wall = 1; there is no
    // filament stress and no Reynolds stress (v = 0), so η_stress = 1 and N1 = N2 = 0. Round-off:
    // the wall gradient of an O(1) profile over Δy = 1/16, 1e-12 bounds it.
    let d = std::env::temp_dir().join(format!("cosim-report-couette-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    let scene_path = d.join("couette.toml");
    std::fs::write(
        &scene_path,
        r#"[run]
name = "couette-steady"
steps = 40
dt = 0.01

[fluid]
cells = [16, 16, 16]
size = [1.0, 1.0, 1.0]
reynolds = 2.0
shear_rate = 1.5
initial = "couette"

[record]
interval = 4
"#,
    )
    .unwrap();
    let out = d.join("run");
    let o = cosim()
        .arg("run")
        .arg(&scene_path)
        .arg("--out")
        .arg(&out)
        .args(["--transport", "in-process"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r = report(&out.join("run.mcap"), &d.join("report"));
    for (name, want) in [
        ("eta_wall", 1.0),
        ("eta_stress", 1.0),
        ("eta_filaments", 0.0),
        ("eta_reynolds", 0.0),
        ("eta_particle", 0.0),
        ("n1", 0.0),
        ("n2", 0.0),
    ] {
        let a = &r["averages"][name];
        let mean = a["mean"].as_f64().unwrap_or(f64::NAN);
        assert!((mean - want).abs() < 1e-12, "{name}: {a} against {want}");
    }
    let balance = &r["viscosity_balance"];
    assert!(
        balance["relative_difference"]
            .as_f64()
            .is_some_and(|x| x.abs() < 1e-12),
        "{balance}"
    );
}

#[test]
fn the_report_reads_the_last_shapes_and_refuses_a_window_too_short_or_outside_the_record() {
    // The quickstart (one filament, 400 steps, a record every 10) with the nodes as threads:
    // the shapes `cosim report` reads back from the record's last SceneUpdate are the nodes of
    // the same scene stepped 400 times in this process, to round-off (this process's rayon
    // pool has another size than the run's one thread per node, and the fluid's sums over
    // threads go in another order: last-bit differences, ≈ 1e-16).
    let d = std::env::temp_dir().join(format!("cosim-report-shapes-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    let scene_path = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenes/quickstart.toml");
    let out = d.join("run");
    let o = cosim()
        .args(["run", scene_path, "--out"])
        .arg(&out)
        .args(["--transport", "in-process"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let recorded = coordinator::report::read(&out.join("run.mcap")).unwrap();
    assert!(recorded.complete);
    let scene =
        interfaces::scene::Scene::from_toml(&std::fs::read_to_string(scene_path).unwrap()).unwrap();
    let mut run = coordinator::Run::new(&scene).unwrap();
    for _ in 0..scene.run.steps {
        run.step().unwrap();
    }
    let nodes: Vec<[f64; 3]> = run.nodes().iter().map(|n| n.v).collect();
    assert_eq!(recorded.last_shapes.len(), 1, "one filament");
    assert_eq!(recorded.last_shapes[0].len(), nodes.len());
    let off = recorded.last_shapes[0]
        .iter()
        .zip(&nodes)
        .flat_map(|(a, b)| (0..3).map(move |k| (a[k] - b[k]).abs()))
        .fold(0.0, f64::max);
    assert!(off < 1e-12, "the recorded shape is {off:e} from the nodes");
    // The averaging window: it needs two batch means of two records (refused with fewer,
    // naming the count); below twenty records it says how many batches it used, and warns.
    // A --from after the record, or not a number, is refused by name.
    let t_end = *recorded.series.times.last().unwrap();
    let dt_record = t_end - recorded.series.times[recorded.series.times.len() - 2];
    let report = |from: &str| {
        cosim()
            .arg("report")
            .arg(out.join("run.mcap"))
            .arg(format!("--from={from}"))
            .arg("--out")
            .arg(d.join("report"))
            .output()
            .unwrap()
    };
    let text = |o: &std::process::Output| {
        format!(
            "{}{}",
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        )
    };
    let three = report(&format!("{}", t_end - 2.5 * dt_record));
    assert_eq!(three.status.code(), Some(2), "{}", text(&three));
    assert!(
        text(&three).contains("holds 3 record(s)"),
        "{}",
        text(&three)
    );
    let eight = report(&format!("{}", t_end - 7.5 * dt_record));
    assert!(eight.status.success(), "{}", text(&eight));
    assert!(
        text(&eight).contains("(8 records, 4 batch means)")
            && text(&eight).contains("warning: only 8 records"),
        "{}",
        text(&eight)
    );
    let whole = report("0");
    assert!(whole.status.success(), "{}", text(&whole));
    assert!(
        text(&whole).contains("10 batch means") && !text(&whole).contains("warning: only"),
        "{}",
        text(&whole)
    );
    // 40 records are fewer than 50 autocorrelation times whatever τ (≥ 1): the errors come with
    // the second warning.
    assert!(
        text(&whole).contains("autocorrelation times of eta_wall"),
        "{}",
        text(&whole)
    );
    for bad in [format!("{}", t_end + 1.0), "nan".into(), "-1".into()] {
        let o = report(&bad);
        assert_eq!(o.status.code(), Some(2), "--from {bad}: {}", text(&o));
        assert!(
            text(&o).to_lowercase().contains(&format!("--from {bad}")),
            "{}",
            text(&o)
        );
    }
}
