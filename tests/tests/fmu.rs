//! The filament solver as an FMI 3.0 FMU (`cosim fmu export`), checked by an independent host:
//! FMPy 0.3.32 validates the FMU, runs it standalone (`simulate_fmu`) and drives it step by
//! step (`FMU3Slave`), in the venv `.ci/run` makes (target/venv-fmi: fmpy, pythonfmu3,
//! numpy < 2.4). The FMU's closed loop in a prescribed shear equals the native component's bit
//! for bit; a step repeated from a Get or a Serialize/Deserialize FMU state gives the same
//! outputs bit for bit.

use filament_fmu::description::Layout;
use filament_node::component::FilamentComponent;
use interfaces::lifecycle::{Component, Io, PortSlice, PortSliceMut};
use interfaces::ports::{Marker, Vec3};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn cosim() -> Command {
    tests::binary("cosim")
}

fn work(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("cosim-fmu-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// The venv's Python with FMPy (COSIM_FMI_PYTHON names another).
fn fmi_python() -> PathBuf {
    let p = std::env::var_os("COSIM_FMI_PYTHON").map_or_else(
        || {
            PathBuf::from(concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/../target/venv-fmi/bin/python"
            ))
        },
        PathBuf::from,
    );
    assert!(
        p.exists(),
        "{}: no FMI venv; make it as .ci/run does: python3 -m venv target/venv-fmi && \
         target/venv-fmi/bin/pip install fmpy==0.3.32 pythonfmu3==0.3.4 'numpy<2.4'",
        p.display()
    );
    p
}

fn export(scene: &Path, fmu: &Path) -> Output {
    cosim()
        .args(["fmu", "export"])
        .arg(scene)
        .arg(fmu)
        .output()
        .unwrap()
}

/// The native filament component, stepped 200 times as fmu_check.py steps the FMU: the marker
/// velocities of the shear u = (y − 1, 0, 0) at the markers of each step.
fn native_closed_loop(scene_text: &str) -> (Vec<f64>, Vec<f64>) {
    let scene = Layout::new(scene_text).unwrap().scene;
    let mut c = FilamentComponent::new(&scene).unwrap();
    let m = scene.marker_count();
    let n = scene.filament_count() * scene.filaments.as_ref().unwrap().nodes;
    let (mut nodes, mut markers, mut forces) = (
        vec![Vec3::default(); n],
        vec![Marker::default(); m],
        vec![Vec3::default(); m],
    );
    c.enter_initialization_mode().unwrap();
    let mut io = Io {
        inputs: vec![],
        outputs: vec![
            ("nodes", PortSliceMut::Vec3(&mut nodes)),
            ("markers", PortSliceMut::Marker(&mut markers)),
        ],
    };
    c.exit_initialization_mode(&mut io).unwrap();
    let angle = |nodes: &[Vec3]| {
        let (a, b) = (nodes[0].v, nodes[nodes.len() - 1].v);
        (b[1] - a[1]).atan2(b[0] - a[0])
    };
    let mut phi = vec![angle(&nodes)];
    let dt = scene.run.dt;
    for step in 0..200u64 {
        let u: Vec<Vec3> = markers
            .iter()
            .map(|k| Vec3 {
                v: [k.position[1] - 1.0, 0.0, 0.0],
            })
            .collect();
        let mut io = Io {
            inputs: vec![("marker-velocities", PortSlice::Vec3(&u))],
            outputs: vec![
                ("nodes", PortSliceMut::Vec3(&mut nodes)),
                ("marker-forces", PortSliceMut::Vec3(&mut forces)),
                ("markers", PortSliceMut::Marker(&mut markers)),
            ],
        };
        c.do_step(step, step as f64 * dt, dt, &mut io).unwrap();
        phi.push(angle(&nodes));
    }
    (phi, Vec3::arrays(&nodes).as_flattened().to_vec())
}

#[test]
fn the_exported_fmu_validates_in_fmpy_runs_as_the_native_component_and_repeats_a_step_bit_for_bit()
{
    let dir = work("check");
    let scene = tests::scenes().join("quickstart.toml");
    let fmu = dir.join("filaments.fmu");
    let o = export(&scene, &fmu);
    assert!(o.status.success(), "{}", text(&o));
    assert!(
        text(&o).contains("FMI 3.0 Co-Simulation FMU"),
        "{}",
        text(&o)
    );
    let o = Command::new(fmi_python())
        .arg(concat!(env!("CARGO_MANIFEST_DIR"), "/python/fmu_check.py"))
        .arg(&fmu)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(r["problems"], serde_json::json!([]), "{r}");
    // A step taken again from its start's FMU state repeats exactly, and it did move the
    // filament (by ≈ Δt |u| ≈ 0.005 × 0.35).
    assert_eq!(r["repeat_max_difference"].as_f64(), Some(0.0), "{r}");
    assert_eq!(r["serialized_max_difference"].as_f64(), Some(0.0), "{r}");
    assert!(r["moved"].as_f64().unwrap() > 1e-4, "{r}");
    // simulate_fmu: 40 steps of 0.005 and the initial row, every value finite.
    let s = &r["simulate"];
    assert_eq!(s["rows"].as_u64(), Some(41), "{s}");
    assert_eq!(s["time_end"].as_f64(), Some(40.0 * 0.005), "{s}");
    assert_eq!(s["finite"], true, "{s}");
    let d = &r["simulate_defaults"];
    assert_eq!(d["rows"].as_u64(), Some(41), "{d}");
    assert_eq!(d["finite"], true, "{d}");
    // The FMU in FMPy and the native component in process, fed the same shear: the same
    // angles at every step and the same nodes at the end, bit for bit.
    let scene_text = std::fs::read_to_string(&scene).unwrap();
    let (phi, nodes) = native_closed_loop(&scene_text);
    let loop_ = &r["closed_loop"];
    let fmu_phi: Vec<f64> = serde_json::from_value(loop_["phi"].clone()).unwrap();
    let fmu_nodes: Vec<f64> = serde_json::from_value(loop_["nodes"].clone()).unwrap();
    assert_eq!(fmu_phi.len(), phi.len());
    for (k, (a, b)) in fmu_phi.iter().zip(&phi).enumerate() {
        assert_eq!(
            a, b,
            "step {k}: the FMU's angle {a}, the native component's {b}"
        );
    }
    assert_eq!(fmu_nodes, nodes);
    // The filament turns towards the flow (φ from 35° down), as a fibre in shear does.
    assert!(phi[200] < phi[0] - 0.1, "{} → {}", phi[0], phi[200]);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn export_refuses_a_nominal_scene_an_existing_file_a_wrong_name_and_a_missing_library() {
    let dir = work("refuse");
    let quick = std::fs::read_to_string(tests::scenes().join("quickstart.toml")).unwrap();
    let nominal = dir.join("nominal.toml");
    std::fs::write(
        &nominal,
        quick
            .replace("[filaments]", "[filaments]\nthickness = \"nominal\"")
            .replace("ghost_radius = 1.0", "ghost_radius = 0.5")
            .replace("diameter = 0.125", "diameter = 0.0625"),
    )
    .unwrap();
    let o = export(&nominal, &dir.join("a.fmu"));
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        text(&o).contains("filaments.thickness = \"nominal\""),
        "{}",
        text(&o)
    );
    let quick_path = tests::scenes().join("quickstart.toml");
    let o = export(&quick_path, &dir.join("a.zip"));
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("ends in .fmu"), "{}", text(&o));
    let there = dir.join("there.fmu");
    std::fs::write(&there, b"x").unwrap();
    let o = export(&quick_path, &there);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("exists"), "{}", text(&o));
    let o = cosim()
        .args(["fmu", "export"])
        .arg(&quick_path)
        .arg(dir.join("b.fmu"))
        .arg("--library")
        .arg(dir.join("missing.so"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("missing.so"), "{}", text(&o));
    // Nothing is left behind by a refused export.
    for f in ["a.fmu", "a.zip", "b.fmu", "b.fmu.partial"] {
        assert!(!dir.join(f).exists(), "{f}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// The quickstart cut to `steps` steps, under explicit coupling, written into `dir`.
fn explicit_quickstart(dir: &Path, steps: u64) -> PathBuf {
    let text = std::fs::read_to_string(tests::scenes().join("quickstart.toml"))
        .unwrap()
        .replace("steps = 400", &format!("steps = {steps}"))
        .replace("[record]", "[coupling]\nscheme = \"explicit\"\n\n[record]");
    let path = dir.join("native.toml");
    std::fs::write(&path, text).unwrap();
    path
}

/// `native` with its filaments replaced by the FMU (or unpacked folder) `fmu`, relative to `dir`.
fn with_fmu(dir: &Path, native: &Path, fmu: &str, name: &str) -> PathBuf {
    let text = std::fs::read_to_string(native)
        .unwrap()
        .replace("[filaments]", &format!("[filaments]\nfmu = \"{fmu}\""));
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

/// Every message of a record by topic, the diagnostics without their wall-clock timings.
fn messages(run: &Path) -> std::collections::BTreeMap<String, Vec<serde_json::Value>> {
    fn strip(v: &mut serde_json::Value) {
        if let Some(m) = v.as_object_mut() {
            m.retain(|k, _| k != "timings" && !k.ends_with("_seconds"));
            m.values_mut().for_each(strip);
        }
    }
    let bytes = std::fs::read(run.join("run.mcap")).unwrap();
    let mut out = std::collections::BTreeMap::<String, Vec<serde_json::Value>>::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let mut v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
        strip(&mut v);
        out.entry(m.channel.topic.clone()).or_default().push(v);
    }
    out
}

/// The filament model a run's summary names.
fn model(run: &Path) -> String {
    let s: serde_json::Value =
        serde_json::from_slice(&std::fs::read(run.join("summary.json")).unwrap()).unwrap();
    s["models"]["filaments"].as_str().unwrap().to_string()
}

#[test]
fn the_exported_fmu_hosted_by_fmu_node_runs_the_quickstart_as_the_native_node_bit_for_bit() {
    let dir = work("roundtrip");
    let native = explicit_quickstart(&dir, 60);
    let o = export(&native, &dir.join("filaments.fmu"));
    assert!(o.status.success(), "{}", text(&o));
    let hosted = with_fmu(&dir, &native, "filaments.fmu", "hosted.toml");
    let o = cosim().arg("check").arg(&hosted).output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("FMU"), "{}", text(&o));
    for (scene, out) in [(&native, "n"), (&hosted, "f")] {
        let o = cosim()
            .arg("run")
            .arg(scene)
            .arg("--out")
            .arg(dir.join(out))
            .arg("--quiet")
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", text(&o));
    }
    // The hosted run's filaments were the FMU's, through fmu-node; the native run's not.
    assert!(model(&dir.join("f")).starts_with("fmu: quickstart (filament_fmu"));
    assert!(model(&dir.join("n")).starts_with("flexible"));
    let (a, b) = (messages(&dir.join("n")), messages(&dir.join("f")));
    for topic in ["/filaments", "/diagnostics", "/coupling"] {
        assert!(!a[topic].is_empty(), "{topic}");
        assert_eq!(a[topic], b[topic], "{topic}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_fmus_are_refused_by_cosim_check_naming_the_file_and_what_is_wrong() {
    let dir = work("bad");
    let native = explicit_quickstart(&dir, 10);
    let fmu = dir.join("filaments.fmu");
    let o = export(&native, &fmu);
    assert!(o.status.success(), "{}", text(&o));
    // An unpacked copy to break in several ways.
    let unpack = |name: &str| {
        let d = dir.join(name);
        let o = Command::new("python3")
            .args([
                "-c",
                "import sys, zipfile; zipfile.ZipFile(sys.argv[1]).extractall(sys.argv[2])",
            ])
            .arg(&fmu)
            .arg(&d)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", text(&o));
        d
    };
    let refused = |scene: &Path, says: &[&str]| {
        let o = cosim().arg("check").arg(scene).output().unwrap();
        assert_eq!(o.status.code(), Some(2), "{}", text(&o));
        for s in says {
            assert!(text(&o).contains(s), "{s:?} not in {}", text(&o));
        }
    };
    let edit = |d: &Path, from: &str, to: &str| {
        let p = d.join("modelDescription.xml");
        let x = std::fs::read_to_string(&p).unwrap();
        assert!(x.contains(from), "{from}");
        std::fs::write(&p, x.replacen(from, to, 1)).unwrap();
    };
    // A zip without modelDescription.xml.
    let o = Command::new("python3")
        .args([
            "-c",
            "import sys, zipfile; zipfile.ZipFile(sys.argv[1], 'w').writestr('resources/x', 'x')",
        ])
        .arg(dir.join("empty.fmu"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    refused(
        &with_fmu(&dir, &native, "empty.fmu", "s1.toml"),
        &["empty.fmu", "modelDescription.xml"],
    );
    // No binary for x86_64-linux.
    let d = unpack("nobinary");
    std::fs::remove_dir_all(d.join("binaries")).unwrap();
    refused(
        &with_fmu(&dir, &native, "nobinary", "s2.toml"),
        &[
            "nobinary",
            "binaries/x86_64-linux/filament_fmu.so is missing",
        ],
    );
    // A library without the fmi3 functions.
    let d = unpack("nosymbol");
    let so = d.join("binaries/x86_64-linux/filament_fmu.so");
    let libm = [
        "/lib/x86_64-linux-gnu/libm.so.6",
        "/usr/lib/x86_64-linux-gnu/libm.so.6",
    ]
    .into_iter()
    .find(|p| Path::new(p).exists())
    .expect("libm");
    std::fs::copy(libm, &so).unwrap();
    refused(
        &with_fmu(&dir, &native, "nosymbol", "s3.toml"),
        &["filament_fmu.so", "exports no fmi3"],
    );
    // A variable the ports need, absent; another of the wrong size.
    let d = unpack("novariable");
    edit(&d, "name=\"marker-forces\"", "name=\"other-forces\"");
    refused(
        &with_fmu(&dir, &native, "novariable", "s4.toml"),
        &["novariable", "no variable marker-forces"],
    );
    let d = unpack("wrongsize");
    edit(&d, "<Dimension start=\"51\"/>", "<Dimension start=\"50\"/>");
    refused(
        &with_fmu(&dir, &native, "wrongsize", "s5.toml"),
        &["wrongsize", "variable nodes holds 50 values", "need 51"],
    );
    // FMI 2.0, and Model Exchange only.
    let d = unpack("fmi2");
    edit(&d, "fmiVersion=\"3.0\"", "fmiVersion=\"2.0\"");
    refused(
        &with_fmu(&dir, &native, "fmi2", "s6.toml"),
        &[d.to_str().unwrap(), "fmiVersion = \"2.0\""],
    );
    let d = unpack("me");
    edit(&d, "<CoSimulation", "<ModelExchange");
    refused(
        &with_fmu(&dir, &native, "me", "s7.toml"),
        &[
            d.to_str().unwrap(),
            "no <CoSimulation> element",
            "ModelExchange",
        ],
    );
    // A variable of the wrong causality; one of another type; another fixed step.
    let d = unpack("causality");
    let x = std::fs::read_to_string(d.join("modelDescription.xml")).unwrap();
    let line = x
        .lines()
        .find(|l| l.contains("name=\"marker-forces\""))
        .unwrap()
        .to_string();
    edit(
        &d,
        &line,
        &line.replace("causality=\"output\"", "causality=\"input\""),
    );
    refused(
        &with_fmu(&dir, &native, "causality", "s9.toml"),
        &[
            "variable marker-forces is a Float64 Input",
            "needs a Float64 output",
        ],
    );
    let d = unpack("type");
    let x = std::fs::read_to_string(d.join("modelDescription.xml")).unwrap();
    let at = x.find("<Float64 name=\"nodes\"").unwrap();
    let end = at + x[at..].find("</Float64>").unwrap();
    let typed = format!(
        "{}{}</Float32>{}",
        &x[..at],
        x[at..end].replacen("<Float64", "<Float32", 1),
        &x[end + "</Float64>".len()..]
    );
    std::fs::write(d.join("modelDescription.xml"), typed).unwrap();
    refused(
        &with_fmu(&dir, &native, "type", "s10.toml"),
        &["variable nodes is a Float32"],
    );
    let d = unpack("step");
    edit(
        &d,
        "fixedInternalStepSize=\"0.005\"",
        "fixedInternalStepSize=\"0.01\"",
    );
    refused(
        &with_fmu(&dir, &native, "step", "s11.toml"),
        &["fixedInternalStepSize = 0.01 but run.dt = 0.005"],
    );
    // An FMU that cannot serialize its state runs, but a checkpoint fails, naming the flag.
    let d = unpack("noserialize");
    edit(
        &d,
        "canSerializeFMUState=\"true\"",
        "canSerializeFMUState=\"false\"",
    );
    let scene = with_fmu(&dir, &native, "noserialize", "s12.toml");
    let o = cosim().arg("check").arg(&scene).output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let o = cosim()
        .arg("run")
        .arg(&scene)
        .arg("--out")
        .arg(dir.join("noserialize-run"))
        .args(["--quiet", "--checkpoint-every", "5"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(
        text(&o).contains("canSerializeFMUState is false"),
        "{}",
        text(&o)
    );
    // Implicit coupling: accepted for the exported FMU; refused, naming what is missing, for
    // an FMU that cannot get and set its state or has no structure velocities.
    let implicit = |fmu: &str, name: &str| {
        let p = dir.join(name);
        std::fs::write(
            &p,
            std::fs::read_to_string(with_fmu(&dir, &native, fmu, "s8.toml"))
                .unwrap()
                .replace("scheme = \"explicit\"", "scheme = \"implicit\""),
        )
        .unwrap();
        p
    };
    let o = cosim()
        .arg("check")
        .arg(implicit("filaments.fmu", "i1.toml"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    assert!(
        text(&o).contains("implicit coupling iterated by the host"),
        "{}",
        text(&o)
    );
    let d = unpack("nogetset");
    edit(
        &d,
        "canGetAndSetFMUState=\"true\"",
        "canGetAndSetFMUState=\"false\"",
    );
    refused(
        &implicit("nogetset", "i2.toml"),
        &[
            "nogetset",
            "coupling.scheme = \"implicit\"",
            "canGetAndSetFMUState is false",
        ],
    );
    let d = unpack("nostructure");
    edit(
        &d,
        "name=\"structure-velocities\"",
        "name=\"other-velocities\"",
    );
    refused(
        &implicit("nostructure", "i3.toml"),
        &["nostructure", "output structure-velocities"],
    );
    let d = unpack("structuresize");
    let x = std::fs::read_to_string(d.join("modelDescription.xml")).unwrap();
    let at = x.find("name=\"structure-velocities\"").unwrap();
    let dim = at + x[at..].find("<Dimension start=\"255\"/>").unwrap();
    std::fs::write(
        d.join("modelDescription.xml"),
        format!(
            "{}<Dimension start=\"254\"/>{}",
            &x[..dim],
            &x[dim + "<Dimension start=\"255\"/>".len()..]
        ),
    )
    .unwrap();
    refused(
        &implicit("structuresize", "i4.toml"),
        &[
            "variable structure-velocities",
            "254 values",
            "needs a Float64 output of 255",
        ],
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_run_through_an_fmu_restarts_from_its_checkpoint_bit_for_bit_explicit_and_implicit() {
    for scheme in ["explicit", "implicit"] {
        restart_through_an_fmu(scheme);
    }
}

fn restart_through_an_fmu(scheme: &str) {
    let dir = work(&format!("restart-{scheme}"));
    let native = explicit_quickstart(&dir, 60);
    let o = export(&native, &dir.join("filaments.fmu"));
    assert!(o.status.success(), "{}", text(&o));
    let whole = with_fmu(&dir, &native, "filaments.fmu", "whole.toml");
    let t = std::fs::read_to_string(&whole).unwrap();
    std::fs::write(
        &whole,
        t.replace("scheme = \"explicit\"", &format!("scheme = \"{scheme}\"")),
    )
    .unwrap();
    let half = dir.join("half.toml");
    std::fs::write(
        &half,
        std::fs::read_to_string(&whole)
            .unwrap()
            .replace("steps = 60", "steps = 30"),
    )
    .unwrap();
    let run = |scene: &Path, out: &str, extra: &[&str]| {
        let o = cosim()
            .arg("run")
            .arg(scene)
            .arg("--out")
            .arg(dir.join(out))
            .arg("--quiet")
            .args(extra)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", text(&o));
    };
    run(&whole, "whole", &[]);
    run(&half, "half", &["--checkpoint-every", "30"]);
    let checkpoint = dir.join("half/checkpoint-30.json");
    run(&whole, "rest", &["--restart", checkpoint.to_str().unwrap()]);
    assert!(model(&dir.join("rest")).starts_with("fmu:"));
    let (a, b) = (messages(&dir.join("whole")), messages(&dir.join("rest")));
    // The restarted run records steps 31 … 60: the uninterrupted run's second half.
    for topic in ["/filaments", "/coupling"] {
        let (x, y) = (&a[topic], &b[topic]);
        assert!(
            !y.is_empty() && y.len() < x.len(),
            "{topic}: {} {}",
            x.len(),
            y.len()
        );
        assert_eq!(&x[x.len() - y.len()..], &y[..], "{scheme} {topic}");
    }
    if scheme == "implicit" {
        let iterated = b["/coupling"]
            .iter()
            .filter(|c| c["iterations"].as_u64().unwrap() > 1)
            .count();
        assert!(iterated > 0, "no step of the restarted run was iterated");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// The quickstart cut to `steps` steps under implicit coupling at `tolerance`, into `dir`.
fn implicit_quickstart(dir: &Path, steps: u64, tolerance: &str) -> PathBuf {
    let text = std::fs::read_to_string(tests::scenes().join("quickstart.toml"))
        .unwrap()
        .replace("steps = 400", &format!("steps = {steps}"))
        .replace(
            "[record]",
            &format!(
                "[coupling]\nscheme = \"implicit\"\ntolerance = {tolerance}\nmax_iterations = 200\n\n[record]"
            ),
        );
    let path = dir.join(format!("native-{tolerance}.toml"));
    std::fs::write(&path, text).unwrap();
    path
}

/// The mean iterations a step, and the recorded filament stress σ_xy, of a run.
fn iterations_and_stress(run: &Path) -> (f64, Vec<f64>) {
    let m = messages(run);
    let it: Vec<f64> = m["/coupling"]
        .iter()
        .map(|c| c["iterations"].as_f64().unwrap())
        .collect();
    let stress = m["/diagnostics"]
        .iter()
        .map(|d| d["filaments"]["filament_stress_xy"].as_f64().unwrap())
        .collect();
    (it.iter().sum::<f64>() / it.len() as f64, stress)
}

/// The mean relative difference of two series.
fn gap(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| ((x - y) / x).abs())
        .sum::<f64>()
        / a.len() as f64
}

/// Implicit coupling through the exported FMU, iterated by fmu-node (Get/SetFMUState, its
/// own IQN-ILS on the marker velocities, the slip against `structure-velocities`), has the
/// native node's fixed point: the two runs differ by the coupling tolerance's error, not by
/// their physics. The native node's own error at tolerance 1e-3 is its change when the
/// tolerance is cut to 1e-4; the hosted run stays within three times it of the native at 1e-3,
/// and the gap closes by more than half when both cut the tolerance to 1e-4. The iterations
/// differ (the host iterates on 3 values a marker, the native node on 6 a node) but by little.
#[test]
fn implicit_coupling_through_the_exported_fmu_converges_to_the_native_nodes_fixed_point() {
    let dir = work("implicit");
    let mut runs = vec![];
    for tolerance in ["1e-3", "1e-4"] {
        let native = implicit_quickstart(&dir, 100, tolerance);
        let fmu = format!("filaments-{tolerance}.fmu");
        let o = export(&native, &dir.join(&fmu));
        assert!(o.status.success(), "{}", text(&o));
        let hosted = with_fmu(&dir, &native, &fmu, &format!("hosted-{tolerance}.toml"));
        let mut pair = vec![];
        for (scene, out) in [(&native, "n"), (&hosted, "f")] {
            let out = dir.join(format!("{out}-{tolerance}"));
            let o = cosim()
                .arg("run")
                .arg(scene)
                .arg("--out")
                .arg(&out)
                .arg("--quiet")
                .output()
                .unwrap();
            assert!(o.status.success(), "{}", text(&o));
            pair.push(iterations_and_stress(&out));
        }
        assert!(model(&dir.join(format!("f-{tolerance}"))).starts_with("fmu:"));
        runs.push(pair);
    }
    let (coarse, fine) = (&runs[0], &runs[1]);
    for pair in &runs {
        let (native, hosted) = (pair[0].0, pair[1].0);
        assert!(native > 1.0 && hosted > 1.0, "{native} {hosted}");
        assert!(
            (hosted / native - 1.0).abs() < 0.25,
            "iterations a step: native {native}, hosted {hosted}"
        );
    }
    let own = gap(&coarse[0].1, &fine[0].1);
    let (at_coarse, at_fine) = (gap(&coarse[0].1, &coarse[1].1), gap(&fine[0].1, &fine[1].1));
    assert!(
        at_coarse < 3.0 * own,
        "hosted vs native at 1e-3: {at_coarse:.3e}; the native's own error {own:.3e}"
    );
    assert!(
        at_fine < 0.5 * at_coarse,
        "hosted vs native: {at_coarse:.3e} at 1e-3, {at_fine:.3e} at 1e-4"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// Ask the FMI venv's Python for one value.
fn venv(code: &str) -> String {
    let o = Command::new(fmi_python())
        .args(["-c", code])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    String::from_utf8(o.stdout).unwrap().trim().to_string()
}

/// Build the FMU of `tests/python/<script>` with pythonfmu3 in `dir` (`flags` added).
fn pythonfmu3_build(dir: &Path, script: &str, flags: &[&str]) {
    std::fs::copy(
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("python")
            .join(script),
        dir.join(script),
    )
    .unwrap();
    let o = Command::new(fmi_python())
        .args([
            "-m",
            "pythonfmu3",
            "build",
            "-f",
            script,
            "--no-external-tool",
        ])
        .args(flags)
        .current_dir(dir)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
}

/// A pythonfmu3 binary expects libpython's symbols in the process, and pythonfmu3 on the path.
fn with_python(c: &mut Command) -> &mut Command {
    let libpython = venv(
        "import sysconfig, os; print(os.path.join(sysconfig.get_config_var('LIBDIR'), \
         sysconfig.get_config_var('INSTSONAME')))",
    );
    let site =
        venv("import os, pythonfmu3; print(os.path.dirname(os.path.dirname(pythonfmu3.__file__)))");
    c.env("COSIM_FMU_PRELOAD", libpython)
        .env("PYTHONPATH", site)
}

/// `cosim conform` passes its eight checks for the exported filament FMU (exported from each of
/// the suite's scenes and hosted by fmu-node) and for a third-party FMU, a free rigid rod built
/// with pythonfmu3 (tests/python/rigid_rod_fmu.py: Get/Set and Serialize FMU state,
/// structure-velocities, implicit coupling iterated by the host); the tracer rod, which has
/// neither FMU state nor structure velocities, fails it (implicit coupling refused by name).
#[test]
fn cosim_conform_passes_its_eight_checks_for_the_exported_fmu_and_a_pythonfmu3_rigid_rod() {
    let dir = work("conform");
    let o = cosim()
        .args(["conform", "--exported-fmu", "--work"])
        .arg(dir.join("exported"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("all 8 checks passed"), "{}", text(&o));
    assert!(
        text(&o).contains("fmu: conform-shear (filament_fmu"),
        "{}",
        text(&o)
    );
    pythonfmu3_build(
        &dir,
        "rigid_rod_fmu.py",
        &["--handle-state", "--serialize-state"],
    );
    // `cosim conform --fmu DIR/<fmu>` into DIR/<work>, with the pythonfmu3 environment.
    let conform = |fmu: &str, work: &str| {
        with_python(
            cosim()
                .args(["conform", "--fmu"])
                .arg(dir.join(fmu))
                .arg("--work")
                .arg(dir.join(work)),
        )
        .output()
        .unwrap()
    };
    let o = conform("RigidRod.fmu", "rigid");
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("all 8 checks passed"), "{}", text(&o));
    assert!(text(&o).contains("fmu: RigidRod"), "{}", text(&o));
    pythonfmu3_build(&dir, "rod_fmu.py", &[]);
    let o = conform("Rod.fmu", "tracer");
    assert!(!o.status.success(), "{}", text(&o));
    assert!(
        text(&o).contains("canGetAndSetFMUState is false"),
        "{}",
        text(&o)
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_third_party_fmu_built_with_pythonfmu3_runs_as_the_filament_node_and_moves_with_the_flow() {
    let dir = work("pythonfmu3");
    pythonfmu3_build(&dir, "rod_fmu.py", &[]);
    let native = explicit_quickstart(&dir, 40);
    let scene = with_fmu(&dir, &native, "Rod.fmu", "rod.toml");
    let o = with_python(
        cosim()
            .arg("run")
            .arg(&scene)
            .arg("--out")
            .arg(dir.join("run")),
    )
    .arg("--quiet")
    .output()
    .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    assert!(model(&dir.join("run")).starts_with("fmu: Rod"));
    // The fluid stays the Couette flow u = (y − 1, 0, 0) (the rod exerts no force), which the
    // interpolation reproduces exactly (a linear field), so the rod moves by 40 Δt u(ȳ), ȳ the
    // mean height of its nodes, to round-off.
    let shapes = &messages(&dir.join("run"))["/filaments"];
    let points = shapes.last().unwrap()["entities"][0]["lines"][0]["points"]
        .as_array()
        .unwrap()
        .clone();
    let t = [1.0f64, 0.7];
    let norm = t[0].hypot(t[1]);
    let y_mean = 0.65 + 0.5 * t[1] / norm;
    let shift = 40.0 * 0.005 * (y_mean - 1.0);
    for (i, p) in points.iter().enumerate() {
        let s = i as f64 / 16.0;
        let x = 0.5 + s * t[0] / norm + shift;
        let y = 0.65 + s * t[1] / norm;
        let (px, py) = (p["x"].as_f64().unwrap(), p["y"].as_f64().unwrap());
        assert!((px - x).abs() < 1e-10, "node {i}: x = {px}, expected {x}");
        assert!((py - y).abs() < 1e-12, "node {i}: y = {py}, expected {y}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// An FMU whose DoStep fails mid-run ends the run as any node fault does: the node, the step,
/// the FMI function and its status named, the FMU's own message in the node's log, and the
/// run's records readable. tests/python/rod_fmu.py fails at step 5 as `ROD_FMU_FAULT` asks:
/// do_step returning False (pythonfmu3 answers fmi3Discard), an exception (fmi3Fatal), a hang
/// (the coordinator's step timeout).
#[test]
fn an_fmu_that_fails_raises_or_hangs_mid_run_ends_the_run_naming_the_node_step_and_call() {
    let dir = work("faults");
    pythonfmu3_build(&dir, "rod_fmu.py", &[]);
    let native = explicit_quickstart(&dir, 20);
    let scene = with_fmu(&dir, &native, "Rod.fmu", "rod.toml");
    for (kind, says, logged) in [
        ("false", "fmi3DoStep returned fmi3Discard", ""),
        (
            "raise",
            "fmi3DoStep returned fmi3Fatal",
            "the rod was asked to fail at step 5",
        ),
        ("hang", "no answer within 5s: hung", ""),
    ] {
        let run = dir.join(kind);
        let o = with_python(cosim().arg("run").arg(&scene).arg("--out").arg(&run))
            .args(["--quiet", "--step-timeout", "5"])
            .env("ROD_FMU_FAULT", format!("{kind}:5"))
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(1), "{kind}: {}", text(&o));
        assert!(
            text(&o).contains("filaments at step 5") && text(&o).contains(says),
            "{kind}: {}",
            text(&o)
        );
        let log = std::fs::read_to_string(run.join("filaments.log")).unwrap();
        assert!(log.contains(logged), "{kind}: {log}");
        let s: serde_json::Value =
            serde_json::from_slice(&std::fs::read(run.join("summary.json")).unwrap()).unwrap();
        assert_eq!(s["steps_completed"].as_u64(), Some(5), "{kind}");
        assert!(s["status"].as_str().unwrap().contains(says), "{kind}");
        assert!(!messages(&run)["/coupling"].is_empty(), "{kind}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// The FMU's binary exports the 75 FMI 3.0 functions and no other symbol (nothing of
/// iceoryx2, which the component's crates link for the native nodes, is left in it).
#[test]
fn the_fmu_library_exports_the_75_fmi3_functions_and_nothing_else() {
    let exe = std::env::current_exe().unwrap();
    let lib = exe
        .parent()
        .and_then(|deps| deps.parent())
        .unwrap()
        .join("libfilament_fmu.so");
    assert!(lib.exists(), "{} is not built", lib.display());
    let o = Command::new("nm")
        .args(["-D", "--defined-only"])
        .arg(&lib)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let names: Vec<String> = String::from_utf8(o.stdout)
        .unwrap()
        .lines()
        .filter_map(|l| l.split_whitespace().nth(2).map(str::to_string))
        .collect();
    let others: Vec<&String> = names.iter().filter(|n| !n.starts_with("fmi3")).collect();
    assert!(others.is_empty(), "{others:?}");
    assert_eq!(names.len(), 75, "{names:?}");
    let o = Command::new("nm").arg("-C").arg(&lib).output().unwrap();
    let iceoryx2 = String::from_utf8_lossy(&o.stdout)
        .matches("iceoryx2")
        .count();
    assert_eq!(iceoryx2, 0);
}

/// An array sized by a structural parameter: fmu-node reads its start from the model
/// description, maps the port by it, and reads it back with GetUInt64 after initialisation;
/// an FMU that then reports another size is refused before the first step, naming the
/// parameter, the port and both values (tests/python/rod_fmu.py: `nodes` sized by
/// `node_values`, value reference 1, start 51).
#[test]
fn a_structural_parameter_is_read_back_after_initialisation_and_a_changed_size_refused() {
    let dir = work("structural");
    pythonfmu3_build(&dir, "rod_fmu.py", &[]);
    let native = explicit_quickstart(&dir, 10);
    let scene = with_fmu(&dir, &native, "Rod.fmu", "rod.toml");
    for (values, ok) in [("51", true), ("50", false)] {
        let o = with_python(
            cosim()
                .arg("run")
                .arg(&scene)
                .arg("--out")
                .arg(dir.join(values)),
        )
        .arg("--quiet")
        .env("ROD_FMU_NODE_VALUES", values)
        .output()
        .unwrap();
        assert_eq!(o.status.success(), ok, "{values}: {}", text(&o));
        if !ok {
            assert!(
                text(&o).contains(
                    "the structural parameter (value reference 1) sizing nodes is 50 after \
                     initialisation, 51 in the model description"
                ),
                "{}",
                text(&o)
            );
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}
