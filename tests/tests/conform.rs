//! `cosim conform`: the built-in filament models pass the conformance suite, coupled to the
//! real fluid node through `cosim run`, and a node that breaks the protocol fails it by name.

fn conform(args: &[&str]) -> (bool, String) {
    let work = std::env::temp_dir().join(format!(
        "cosim-conform-test-{}-{}",
        args.join("_").replace('/', "_"),
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&work);
    let o = tests::binary("cosim")
        .arg("conform")
        .arg("--work")
        .arg(&work)
        .args(args)
        .output()
        .unwrap();
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    (o.status.success(), text)
}

fn passes(args: &[&str]) {
    let (ok, text) = conform(args);
    assert!(ok, "{text}");
    assert_eq!(text.matches("  ok  ").count(), 8, "{text}");
    assert!(!text.contains("FAILED"), "{text}");
}

#[test]
fn the_flexible_filament_node_passes_the_conformance_suite() {
    passes(&["--implementation", "flexible"]);
}

#[test]
fn the_rigid_fibre_node_passes_the_conformance_suite() {
    passes(&["--implementation", "rigid"]);
}

#[test]
fn the_python_filament_node_passes_the_conformance_suite() {
    // nodes/python over the iceoryx2 Python bindings (`.ci/run` installs iceoryx2 0.10.0 and
    // numpy).
    let node = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../nodes/python/rigid_fibres.py"
    );
    let probe = std::process::Command::new("python3")
        .args(["-c", "import iceoryx2, numpy"])
        .status()
        .expect("python3");
    assert!(
        probe.success(),
        "the Python node needs `pip install iceoryx2==0.10.0 numpy` (.ci/run installs them)"
    );
    passes(&["--", "python3", node]);
}

#[test]
fn a_node_that_breaks_the_protocol_fails_the_suite_by_name() {
    // A program that exits at once fails at start-up.
    let (ok, text) = conform(&["--", "/bin/false"]);
    assert!(!ok, "{text}");
    assert!(
        text.contains("FAILED  start-up: model description and ports"),
        "{text}"
    );
    assert!(text.contains("conformance checks failed"), "{text}");
    // The flexible node dying at its third step: the steps are not all answered, and the
    // verdict names the node and the step.
    let node = tests::binary("filament-node");
    let node = node.get_program().to_str().unwrap().to_string();
    let script = format!("COSIM_FAULT=filaments:exit:2 exec {node} \"$@\"");
    let (ok, text) = conform(&["--", "sh", "-c", &script, "sh"]);
    assert!(!ok, "{text}");
    assert!(
        text.contains("FAILED  steps answered in order, every record written"),
        "{text}"
    );
    assert!(text.contains("filaments at step 2"), "{text}");
}
