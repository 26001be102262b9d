//! The fluid on several ranks in a coupled run (`[fluid] ranks = N`) records what the serial
//! run records: the filaments, the coupling's iterations and residuals and every diagnostic
//! (timers apart), value for value. In-process (the ranks as threads) always; under `mpirun`
//! with the feature `mpi` of this crate, which needs fluid-node built `--features mpi` and Open
//! MPI (`.ci/run` installs it).

use std::path::{Path, PathBuf};

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("cosim-ranks-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The quickstart scene (32³, one filament of 17 nodes), 40 steps, the fluid on `ranks` ranks.
fn scene(d: &Path, ranks: usize) -> PathBuf {
    let text = std::fs::read_to_string(tests::scenes().join("quickstart.toml"))
        .unwrap()
        .replace("steps = 400", "steps = 40")
        .replace(
            "initial = \"couette\"",
            &format!("initial = \"couette\"\nranks = {ranks}"),
        );
    let p = d.join(format!("scene-{ranks}.toml"));
    std::fs::write(&p, text).unwrap();
    p
}

/// Every record of a run but its timers: the JSON of each message of /filaments, /coupling and
/// /diagnostics in order, with the clocks dropped (`timings`, and the keys ending in
/// `_seconds`; shortest round-trip floats: equal text, equal bits).
fn records(file: &Path) -> Vec<String> {
    fn strip(v: &mut serde_json::Value) {
        if let Some(m) = v.as_object_mut() {
            m.retain(|k, _| !k.ends_with("_seconds") && k != "timings");
            m.values_mut().for_each(strip);
        }
    }
    let bytes = std::fs::read(file).unwrap();
    mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| m.unwrap())
        .filter(|m| ["/filaments", "/coupling", "/diagnostics"].contains(&m.channel.topic.as_str()))
        .map(|m| {
            let mut v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
            strip(&mut v);
            format!("{} {v}", m.channel.topic)
        })
        .collect()
}

/// Run `scene` with `transport` into `out`; its records.
fn run(scene: &Path, out: &Path, transport: &str) -> Vec<String> {
    let o = tests::binary("cosim")
        .args([
            "run",
            scene.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .args(["--transport", transport])
        // Open MPI refuses root unless told, and more ranks than cores unless told.
        .env("OMPI_ALLOW_RUN_AS_ROOT", "1")
        .env("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1")
        .env("OMPI_MCA_rmaps_base_oversubscribe", "1")
        .output()
        .unwrap();
    let log = std::fs::read_to_string(out.join("fluid.log")).unwrap_or_default();
    assert!(
        o.status.success(),
        "{}: {}\nfluid.log: {log}",
        scene.display(),
        String::from_utf8_lossy(&o.stderr)
    );
    records(&out.join("run.mcap"))
}

fn compare(serial: &[String], got: &[String], what: &str) {
    assert!(serial.len() > 40, "{} records", serial.len());
    assert_eq!(got.len(), serial.len(), "{what}: the number of records");
    if let Some(k) = (0..got.len()).find(|&k| got[k] != serial[k]) {
        panic!(
            "{what}: record {k} differs:\n{}\nagainst the serial run's\n{}",
            got[k], serial[k]
        );
    }
}

#[test]
fn the_fluid_on_two_and_three_thread_ranks_records_what_the_serial_fluid_records() {
    let d = dir("threads");
    let serial = run(&scene(&d, 1), &d.join("serial"), "in-process");
    for ranks in [2, 3] {
        let got = run(
            &scene(&d, ranks),
            &d.join(format!("ranks-{ranks}")),
            "in-process",
        );
        compare(&serial, &got, &format!("{ranks} thread ranks"));
    }
}

#[cfg(feature = "mpi")]
#[test]
fn the_fluid_on_two_and_three_mpi_ranks_records_what_the_serial_fluid_records() {
    let d = dir("mpi");
    let serial = run(&scene(&d, 1), &d.join("serial"), "iceoryx2");
    for ranks in [2, 3] {
        let got = run(
            &scene(&d, ranks),
            &d.join(format!("ranks-{ranks}")),
            "iceoryx2",
        );
        compare(&serial, &got, &format!("{ranks} MPI ranks"));
    }
}
