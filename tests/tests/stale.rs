//! `stale_nodes_cleaned` counts what a run cleaned: a node process killed outright leaves its
//! iceoryx2 node dead in shared memory, and the next run removes it and says so. (Its own test
//! binary: no other run of this binary can clean the dead node first.)

use std::process::Stdio;
use std::time::Duration;

const SCENE: &str = r#"
[run]
name = "stale"
steps = 5
dt = 0.01

[fluid]
cells = [16, 16, 16]
size = [2.0, 2.0, 2.0]
reynolds = 0.1
shear_rate = 1.0
"#;

fn run(dir: &std::path::Path, name: &str) -> serde_json::Value {
    let out = dir.join(name);
    let o = tests::binary("cosim")
        .arg("run")
        .arg(dir.join("scene.toml"))
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap()
}

#[test]
fn a_dead_node_is_cleaned_by_the_next_run_and_counted() {
    let dir = std::env::temp_dir().join(format!("cosim-stale-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("scene.toml"), SCENE).unwrap();
    // Whatever earlier crashes left is cleaned first, so that the count below is this test's.
    run(&dir, "before");
    // A fluid node started by hand joins a run that never comes: it holds an iceoryx2 node
    // until it is killed outright.
    let mut node = tests::binary("fluid-node")
        .arg("--scene")
        .arg(dir.join("scene.toml"))
        .args(["--attach", "5e1f", "--idle-timeout", "60"])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // A second is ample for it to create its node (it does so before waiting for commands).
    std::thread::sleep(Duration::from_secs(1));
    assert!(node.try_wait().unwrap().is_none(), "the node exited early");
    node.kill().unwrap();
    node.wait().unwrap();
    let after = run(&dir, "after");
    assert!(
        after["stale_nodes_cleaned"].as_u64().unwrap() >= 1,
        "the killed node's iceoryx2 node was not counted: {after}"
    );
    // Cleaned once: the next run finds nothing of it.
    let again = run(&dir, "again");
    assert_eq!(again["stale_nodes_cleaned"], 0, "{again}");
    let _ = std::fs::remove_dir_all(&dir);
}
