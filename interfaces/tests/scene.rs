//! The scene schema: the shipped scenes validate, and every kind of bad input is refused with
//! the field named.

use interfaces::scene::{Scene, SceneError};
use std::path::Path;

fn scenes_dir() -> &'static Path {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../scenes"))
}

fn quickstart() -> String {
    std::fs::read_to_string(scenes_dir().join("quickstart.toml")).unwrap()
}

/// The error for `text`, which must be refused.
fn refused(text: &str) -> SceneError {
    Scene::from_toml(text).expect_err("this scene must be refused")
}

fn assert_names(e: &SceneError, path: &str) {
    match e {
        SceneError::Invalid { path: p, .. } => assert_eq!(p, path, "{e}"),
        other => assert!(
            other.to_string().contains(path),
            "{other} does not name {path}"
        ),
    }
}

#[test]
fn every_shipped_scene_validates_and_round_trips() {
    let mut n = 0;
    for entry in std::fs::read_dir(scenes_dir()).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().and_then(|e| e.to_str()) != Some("toml") {
            continue;
        }
        let text = std::fs::read_to_string(&path).unwrap();
        let scene = Scene::from_toml(&text).unwrap_or_else(|e| panic!("{path:?}: {e}"));
        assert_eq!(Scene::from_toml(&scene.to_toml()).unwrap(), scene);
        n += 1;
    }
    assert!(n >= 4, "only {n} scenes found");
}

#[test]
fn unknown_fields_are_refused_by_name() {
    let text = quickstart().replace("reynolds = 0.1", "reynolds = 0.1\nviscosity = 2.0");
    let e = refused(&text);
    assert!(e.to_string().contains("viscosity"), "{e}");
    let text = quickstart().replace("[record]", "[recording]");
    assert!(refused(&text).to_string().contains("recording"));
}

#[test]
fn bad_values_name_the_field_value_and_range() {
    let cases = [
        ("dt = 0.005", "dt = -0.005", "run.dt"),
        ("steps = 400", "steps = 0", "run.steps"),
        (
            "name = \"quickstart\"",
            "name = \"quick start\"",
            "run.name",
        ),
        (
            "cells = [32, 32, 32]",
            "cells = [32, 2, 32]",
            "fluid.cells[1]",
        ),
        ("reynolds = 0.1", "reynolds = 0.0", "fluid.reynolds"),
        ("bending = 0.05", "bending = -1.0", "filaments.bending"),
        ("nodes = 17", "nodes = 3", "filaments.nodes"),
        ("diameter = 0.125", "diameter = nan", "filaments.diameter"),
        (
            "ghost_radius = 1.0",
            "ghost_radius = 5.0",
            "filaments.ghost_radius",
        ),
        ("interval = 10", "interval = 0", "record.interval"),
        (
            "interval = 10",
            "interval = 10\nshapes_interval = 15",
            "record.shapes_interval",
        ),
        (
            "interval = 10",
            "interval = 10\nshapes_interval = 0",
            "record.shapes_interval",
        ),
        (
            "interval = 10",
            "interval = 10\ncontacts = true",
            "record.contacts",
        ),
        (
            "ghost_radius = 1.0",
            "ghost_radius = 1.0\nends = [\"hinged\", \"clamped\"]",
            "filaments.ends",
        ),
        (
            "shear_rate = 1.0",
            "shear_rate = 1.0\nframe_velocity = [0.0, inf]",
            "fluid.frame_velocity[1]",
        ),
        (
            "ghost_radius = 1.0",
            "ghost_radius = 1.0\ninitial_velocity = [nan, 0.0, 0.0]",
            "filaments.initial_velocity[0]",
        ),
        (
            "direction = [1.0, 0.7, 0.0]",
            "direction = [0.0, 0.0, 0.0]",
            "filaments.placement[0].direction",
        ),
    ];
    for (from, to, path) in cases {
        let text = quickstart().replace(from, to);
        assert_ne!(text, quickstart(), "{from} not in the quickstart scene");
        let e = refused(&text);
        assert_names(&e, path);
        let msg = e.to_string();
        assert!(msg.contains("must"), "no allowed range in: {msg}");
    }
}

#[test]
fn shapes_are_recorded_every_shapes_interval_and_at_the_last_step() {
    let every = |k: Option<u64>| {
        let mut text = quickstart();
        if let Some(k) = k {
            text = text.replace(
                "interval = 10",
                &format!("interval = 10\nshapes_interval = {k}"),
            );
        }
        let s = Scene::from_toml(&text).unwrap();
        let last = s.run.steps;
        (1..=last)
            .filter(|&n| n % s.record.interval == 0 || n == last)
            .filter(|&n| s.record.shapes_at(n, last))
            .collect::<Vec<u64>>()
    };
    // The quickstart scene: 400 steps, a record every 10.
    assert_eq!(every(None).len(), 40);
    assert_eq!(every(Some(10)), every(None));
    assert_eq!(every(Some(100)), vec![100, 200, 300, 400]);
    assert_eq!(every(Some(150)), vec![150, 300, 400]);
    // Left out, it is not written back: the scenes of earlier runs keep their text and hash.
    assert!(!Scene::from_toml(&quickstart())
        .unwrap()
        .to_toml()
        .contains("shapes_interval"));
}

#[test]
fn a_grid_too_small_for_the_markers_is_refused() {
    // Box of 1.1 for a filament of 1 and a kernel support of 3 Δx = 0.1: too small.
    let text = quickstart()
        .replace("size = [2.0, 2.0, 2.0]", "size = [1.1, 2.0, 2.0]")
        .replace("start = [0.5, 0.65, 1.0]", "start = [0.05, 0.65, 1.0]");
    let e = refused(&text);
    assert_names(&e, "fluid.size[0]");
    assert!(e.to_string().contains("too small for the markers"), "{e}");
}

#[test]
fn a_filament_outside_the_domain_is_refused() {
    for (start, why) in [
        ("start = [0.5, 1.9, 1.0]", "between the walls"),
        ("start = [0.5, -0.2, 1.0]", "between the walls"),
        ("start = [7.5, 0.65, 1.0]", "outside the domain"),
    ] {
        let text = quickstart().replace("start = [0.5, 0.65, 1.0]", start);
        let e = refused(&text);
        assert!(e.to_string().contains("filaments.placement[0]"), "{e}");
        assert!(e.to_string().contains(why), "{e}");
    }
}

#[test]
fn models_need_what_they_use() {
    // Neutrally buoyant without a fluid.
    let alone = quickstart();
    let start = alone.find("[fluid]").unwrap();
    let end = alone.find("[filaments]").unwrap();
    let text = format!("{}{}", &alone[..start], &alone[end..]).replace("diameter = 0.125\n", "");
    assert_names(&refused(&text), "filaments.model");
    // Inertial without its coefficient.
    let text = quickstart().replace("\"neutrally-buoyant\"", "\"inertial\"");
    assert!(refused(&text)
        .to_string()
        .contains("filaments.inertia_coefficient"));
    // Coupled without a diameter.
    let text = quickstart().replace("diameter = 0.125\n", "");
    assert!(refused(&text).to_string().contains("filaments.diameter"));
    // Nothing at all to run.
    let e = refused("[run]\nname = \"x\"\nsteps = 1\ndt = 0.1\n");
    assert!(e.to_string().contains("nothing to run"), "{e}");
}

#[test]
fn a_random_suspension_is_counted_and_its_bad_input_refused() {
    let explicit =
        "[[filaments.placement]]\nstart = [0.5, 0.65, 1.0]\ndirection = [1.0, 0.7, 0.0]\n";
    let random =
        |body: &str| quickstart().replace(explicit, &format!("[filaments.suspension]\n{body}\n"));
    // φ = n π d² L / (4 V): d = 1/8, L = 1, V = 8 → n = 0.01 · 32 / (π/64) ≈ 6.52 → 7.
    let scene = Scene::from_toml(&random("volume_fraction = 0.01\nseed = 3")).unwrap();
    assert_eq!(scene.filament_count(), 7);
    assert_eq!(scene.marker_count(), 7 * 17 * 5);
    let scene = Scene::from_toml(&random("count = 4")).unwrap();
    assert_eq!(scene.filament_count(), 4);
    for (body, path) in [
        ("count = 4\nvolume_fraction = 0.01", "filaments.suspension"),
        ("seed = 2", "filaments.suspension"),
        ("count = 0", "filaments.suspension.count"),
        (
            "volume_fraction = 0.5",
            "filaments.suspension.volume_fraction",
        ),
        (
            "volume_fraction = -0.1",
            "filaments.suspension.volume_fraction",
        ),
        ("count = 3\nmin_gap = -1.0", "filaments.suspension.min_gap"),
    ] {
        assert_names(&refused(&random(body)), path);
    }
    // Both explicit placements and a suspension.
    let both = quickstart().replace(
        explicit,
        &format!("{explicit}\n[filaments.suspension]\ncount = 3\n"),
    );
    assert_names(&refused(&both), "filaments.suspension");
    // Neither.
    let neither = quickstart().replace(explicit, "");
    assert!(refused(&neither)
        .to_string()
        .contains("filaments.placement"));
}

#[test]
fn a_diameter_the_thickness_rule_cannot_represent_is_refused_naming_what_it_needs() {
    // The quickstart's d = 0.125 on Δx = 1/16 is 2 Δx: the rule is calibrated at d = Δx only.
    let nominal = quickstart().replace(
        "ghost_radius = 1.0",
        "ghost_radius = 0.5\nthickness = \"nominal\"",
    );
    let e = refused(&nominal).to_string();
    for part in [
        "filaments.diameter = 0.125",
        "Δx = 0.0625",
        "(d = 2 Δx)",
        "needs Δx = d = 0.125",
    ] {
        assert!(e.contains(part), "{e} does not say {part}");
    }
    // At d = Δx it runs; with the ghosts elsewhere than calibrated, or with the explicit
    // forcing, it is refused by name.
    let thin = nominal.replace("diameter = 0.125", "diameter = 0.0625");
    let scene = Scene::from_toml(&thin).unwrap();
    assert_eq!(
        scene.filaments.unwrap().thickness,
        interfaces::thickness::Thickness::Nominal
    );
    let e = refused(&thin.replace("ghost_radius = 0.5", "ghost_radius = 1.0")).to_string();
    assert!(e.contains("filaments.ghost_radius = 1"), "{e}");
    let explicit = format!("{thin}\n[coupling]\nscheme = \"explicit\"\n");
    assert_names(&refused(&explicit), "filaments.thickness");
    // Calibrated on cubic cells: other cells are refused by name.
    let flat = thin.replace("cells = [32, 32, 32]", "cells = [32, 40, 32]");
    assert_names(&refused(&flat), "fluid.cells");
    // Constants without the rule they belong to are refused.
    let stray = quickstart().replace(
        "ghost_radius = 1.0",
        "ghost_radius = 1.0\nthickness_constants = [1.85, 1.66, 2.21]",
    );
    assert_names(&refused(&stray), "filaments.thickness_constants");
}

#[test]
fn the_filament_node_a_scene_names_is_checked_by_name() {
    let with = |lines: &str| quickstart().replace("[filaments]", &format!("[filaments]\n{lines}"));
    // The rigid model: a free body, moved by a fluid.
    let s = Scene::from_toml(&with("implementation = \"rigid\"")).unwrap();
    let fs = s.filaments.as_ref().unwrap();
    assert_eq!(fs.implementation.binary(), "rigid-fibre-node");
    assert_names(
        &refused(&with(
            "implementation = \"rigid\"\nends = [\"hinged\", \"free\"]",
        )),
        "filaments.ends",
    );
    let alone = "[run]\nname = \"x\"\nsteps = 1\ndt = 0.01\n[filaments]\nimplementation = \
                 \"rigid\"\nmodel = \"inertial\"\ninertia_coefficient = 1.0\nnodes = 9\nlength \
                 = 1.0\nbending = 1.0\n[[filaments.placement]]\nstart = [0.0, 0.0, 0.0]\n\
                 direction = [1.0, 0.0, 0.0]\n";
    assert_names(&refused(alone), "filaments.implementation");
    assert!(Scene::from_toml(&alone.replace("implementation = \"rigid\"\n", "")).is_ok());
    // An external program: it must name one, and it is the implementation.
    let s = Scene::from_toml(&with("command = [\"python3\", \"node.py\"]")).unwrap();
    assert_eq!(
        s.filaments.as_ref().unwrap().command.as_deref(),
        Some(&["python3".to_string(), "node.py".to_string()][..])
    );
    assert_eq!(Scene::from_toml(&s.to_toml()).unwrap(), s);
    assert_names(&refused(&with("command = []")), "filaments.command");
    assert_names(&refused(&with("command = [\" \"]")), "filaments.command");
    assert_names(
        &refused(&with("command = [\"node\"]\nimplementation = \"rigid\"")),
        "filaments.implementation",
    );
    assert!(refused(&with("implementation = \"stiff\""))
        .to_string()
        .contains("implementation"));
}

#[test]
fn contact_statistics_are_asked_for_only_where_a_filament_node_has_interactions() {
    let reduced = std::fs::read_to_string(scenes_dir().join("suspension-reduced.toml")).unwrap();
    let asked = reduced.replace("[record]\n", "[record]\ncontacts = true\n");
    assert_ne!(asked, reduced, "no [record] in suspension-reduced.toml");
    let s = Scene::from_toml(&asked).unwrap();
    assert!(s.record.contacts);
    assert_eq!(Scene::from_toml(&s.to_toml()).unwrap(), s);
    // Off by default, and then not written: the scene text of a run without it is unchanged.
    let plain = Scene::from_toml(&reduced).unwrap();
    assert!(!plain.record.contacts);
    assert!(!plain.to_toml().contains("contacts"), "{}", plain.to_toml());
    // Lubrication off: counted only while the repulsion's search still reaches h_a.
    let off = asked.replace(
        "[filaments.interactions]\n",
        "[filaments.interactions]\nlubrication = false\n",
    );
    assert_ne!(off, asked);
    assert!(
        Scene::from_toml(&off).is_ok(),
        "the default cut-off 1.25 d reaches h_a = d/4"
    );
    let short = off.replace(
        "lubrication = false\n",
        "lubrication = false\nrepulsion_cutoff = 1.2\n",
    );
    let e = refused(&short);
    assert_names(&e, "record.contacts");
    assert!(e.to_string().contains("h_a"), "{e}");
    // Without interactions (the quickstart has none) or with an external filament node.
    let e = refused(&quickstart().replace("[record]\n", "[record]\ncontacts = true\n"));
    assert_names(&e, "record.contacts");
    assert!(e.to_string().contains("[filaments.interactions]"), "{e}");
    let e = refused(&asked.replace(
        "[filaments]\n",
        "[filaments]\ncommand = [\"python3\", \"node.py\"]\n",
    ));
    assert_names(&e, "record.contacts");
    assert!(e.to_string().contains("filaments.command"), "{e}");
}

#[test]
fn the_stress_parts_are_asked_for_only_of_coupled_filaments_of_this_projects_node() {
    let reduced = std::fs::read_to_string(scenes_dir().join("suspension-reduced.toml")).unwrap();
    let asked = reduced.replace("[record]\n", "[record]\nstress_parts = true\n");
    assert_ne!(asked, reduced, "no [record] in suspension-reduced.toml");
    let s = Scene::from_toml(&asked).unwrap();
    assert!(s.record.stress_parts);
    assert_eq!(Scene::from_toml(&s.to_toml()).unwrap(), s);
    // Off by default, and then not written: the scene text of a run without it is unchanged.
    let plain = Scene::from_toml(&reduced).unwrap();
    assert!(!plain.record.stress_parts);
    assert!(
        !plain.to_toml().contains("stress_parts"),
        "{}",
        plain.to_toml()
    );
    // Filaments alone: nothing to balance.
    let alone = std::fs::read_to_string(scenes_dir().join("hanging-filament.toml")).unwrap();
    assert!(!alone.contains("[fluid]"));
    let e = refused(&alone.replace("[record]\n", "[record]\nstress_parts = true\n"));
    assert_names(&e, "record.stress_parts");
    assert!(e.to_string().contains("[fluid]"), "{e}");
    for (node, named) in [
        ("command = [\"python3\", \"node.py\"]", "filaments.command"),
        ("fmu = \"model.fmu\"", "filaments.fmu"),
    ] {
        let e = refused(&asked.replace("[filaments]\n", &format!("[filaments]\n{node}\n")));
        assert_names(&e, "record.stress_parts");
        assert!(e.to_string().contains(named), "{e}");
    }
}

#[test]
fn a_fluid_on_more_ranks_than_its_grid_splits_into_is_refused_by_name() {
    // 32 z-planes: slabs of 2 planes at least (the IBM's halo) on at most 16 ranks.
    let q = quickstart();
    let with = |ranks: &str| {
        q.replace(
            "initial = \"couette\"",
            &format!("initial = \"couette\"\n{ranks}"),
        )
    };
    for ok in ["ranks = 1", "ranks = 16", "ranks = 3\nlauncher = \"srun\""] {
        Scene::from_toml(&with(ok)).unwrap_or_else(|e| panic!("{ok}: {e}"));
    }
    for bad in ["ranks = 17", "ranks = 0"] {
        let e = refused(&with(bad));
        assert_names(&e, "fluid.ranks");
        assert!(e.to_string().contains("1 … 16"), "{e}");
    }
    // A narrow x limits the ranks too: nx = 8 has 5 x-wavenumbers.
    let narrow = with("ranks = 6").replace("cells = [32, 32, 32]", "cells = [8, 32, 32]");
    assert!(refused(&narrow).to_string().contains("1 … 5"));
    assert_names(
        &refused(&with("launcher_args = [\"\"]")),
        "fluid.launcher_args[0]",
    );
    assert_names(&refused(&with("launcher = \"qsub\"")), "launcher");
}

#[test]
fn the_launchers_start_the_program_on_the_ranks_asked_for() {
    use interfaces::scene::Launcher;
    let extra = vec!["--bind-to".to_string(), "core".to_string()];
    assert_eq!(
        Launcher::Mpirun.command(4, &extra, "fluid-node"),
        ["mpirun", "-np", "4", "--bind-to", "core", "fluid-node"]
    );
    assert_eq!(
        Launcher::Srun.command(3, &[], "fluid-node"),
        [
            "srun",
            "--ntasks",
            "3",
            "--kill-on-bad-exit=1",
            "fluid-node"
        ]
    );
}
