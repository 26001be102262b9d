//! The fluid on several ranks in a coupled run (`[fluid] ranks = N`), the quickstart and a
//! suspension, records what the serial run records: the filaments, the coupling's iterations and residuals and every diagnostic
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

/// Scene `from` with each `(old, new)` replaced, written as `d/NAME.toml`.
fn edited(from: &Path, d: &Path, name: &str, edits: &[(&str, &str)]) -> PathBuf {
    let mut text = std::fs::read_to_string(from).unwrap();
    for (old, new) in edits {
        assert!(text.contains(old), "{}: no {old:?}", from.display());
        text = text.replace(old, new);
    }
    let p = d.join(format!("{name}.toml"));
    std::fs::write(&p, text).unwrap();
    p
}

/// The `[fluid]` line after which a scene's rank count goes, and with it `ranks`.
fn with_ranks(ranks: usize) -> (&'static str, String) {
    (
        "initial = \"couette\"",
        format!("initial = \"couette\"\nranks = {ranks}"),
    )
}

/// The quickstart scene (32³, one filament of 17 nodes), 40 steps, the fluid on `ranks` ranks,
/// the filament turned to cross the periodic end of the box in z (its markers beyond it: the
/// filaments do not wrap them) and every slab seam of 2 and 3 ranks.
fn scene(d: &Path, ranks: usize) -> PathBuf {
    let (at, ranked) = with_ranks(ranks);
    edited(
        &tests::scenes().join("quickstart.toml"),
        d,
        &format!("scene-{ranks}"),
        &[
            ("steps = 400", "steps = 40"),
            ("start = [0.5, 0.65, 1.0]", "start = [0.5, 0.65, 1.3]"),
            ("direction = [1.0, 0.7, 0.0]", "direction = [0.3, 0.2, 1.0]"),
            (at, &ranked),
        ],
    )
}

/// The reduced suspension of scenes/ (324 filaments, 27 540 markers, contacts and lubrication,
/// 40 × 48 × 40), 16 steps recorded every 2, the fluid on `ranks` ranks.
fn suspension(d: &Path, ranks: usize) -> PathBuf {
    let (at, ranked) = with_ranks(ranks);
    edited(
        &tests::scenes().join("suspension-reduced.toml"),
        d,
        &format!("suspension-{ranks}"),
        &[
            ("steps = 1000", "steps = 16"),
            ("interval = 20", "interval = 2"),
            (at, &ranked),
        ],
    )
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
    // A clean end takes the ranks' standings with it.
    assert!(!out.join("fluid.ranks").exists(), "{}", out.display());
    records(&out.join("run.mcap"))
}

/// The run of `scene(d, ranks)` with `transport` on 2 and 3 ranks against its run on one,
/// record for record.
fn same_as_serial(name: &str, scene: fn(&Path, usize) -> PathBuf, transport: &str) {
    let d = dir(name);
    let serial = run(&scene(&d, 1), &d.join("serial"), transport);
    assert!(serial.len() >= 30, "{} records", serial.len());
    for ranks in [2, 3] {
        let got = run(
            &scene(&d, ranks),
            &d.join(format!("ranks-{ranks}")),
            transport,
        );
        let what = format!("{name} on {ranks} ranks ({transport})");
        assert_eq!(got.len(), serial.len(), "{what}: the number of records");
        if let Some(k) = (0..got.len()).find(|&k| got[k] != serial[k]) {
            panic!(
                "{what}: record {k} differs:\n{}\nagainst the serial run's\n{}",
                got[k], serial[k]
            );
        }
    }
}

#[test]
fn the_fluid_on_two_and_three_thread_ranks_records_what_the_serial_fluid_records() {
    same_as_serial("quickstart-threads", scene, "in-process");
}

#[test]
fn a_suspension_on_two_and_three_thread_ranks_records_what_the_serial_fluid_records() {
    same_as_serial("suspension-threads", suspension, "in-process");
}

#[test]
fn check_states_the_split_and_what_a_rank_holds_and_refuses_a_count_the_grid_cannot_take() {
    let d = dir("check");
    let o = tests::binary("cosim")
        .args(["check", scene(&d, 3).to_str().unwrap()])
        .output()
        .unwrap();
    let said = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{said}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    // 32 z-planes and 17 x-wavenumbers over 3 ranks: 11, 11, 10 and 6, 6, 5.
    assert!(
        said.contains("fluid ranks: 3 (mpirun -np 3")
            && said.contains("z-slabs of 11, 11, 10 planes, x-wavenumbers 6, 6, 5"),
        "{said}"
    );
    let o = tests::binary("cosim")
        .args(["check", scene(&d, 17).to_str().unwrap()])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(
        err.contains("fluid.ranks = 17") && err.contains("1 … 16"),
        "{err}"
    );
}

#[cfg(feature = "mpi")]
#[test]
fn a_suspension_on_two_and_three_mpi_ranks_records_what_the_serial_fluid_records() {
    same_as_serial("suspension-mpi", suspension, "iceoryx2");
}

#[cfg(feature = "mpi")]
#[test]
fn the_fluid_on_two_and_three_mpi_ranks_records_what_the_serial_fluid_records() {
    same_as_serial("quickstart-mpi", scene, "iceoryx2");
}

/// The ranks of the MPI job started for `scene`: (rank, pid), from /proc (Open MPI's mpirun
/// gives each rank OMPI_COMM_WORLD_RANK, SLURM's srun PMIX_RANK; neither launcher has them).
#[cfg(feature = "mpi")]
fn ranks_of(scene: &Path) -> Vec<(usize, u32)> {
    let mut out = vec![];
    for e in std::fs::read_dir("/proc").unwrap().flatten() {
        let Ok(pid) = e.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        let cmd = std::fs::read(format!("/proc/{pid}/cmdline")).unwrap_or_default();
        let env = std::fs::read(format!("/proc/{pid}/environ")).unwrap_or_default();
        let (cmd, env) = (String::from_utf8_lossy(&cmd), String::from_utf8_lossy(&env));
        if !cmd.contains("fluid-node") || !cmd.contains(scene.to_str().unwrap()) {
            continue;
        }
        if let Some(r) = env.split('\0').find_map(|v| {
            v.strip_prefix("OMPI_COMM_WORLD_RANK=")
                .or_else(|| v.strip_prefix("PMIX_RANK="))
        }) {
            out.push((r.parse().unwrap(), pid));
        }
    }
    out.sort();
    out
}

/// A run of `scene` in the background.
#[cfg(feature = "mpi")]
fn spawn_run(
    scene: &Path,
    out: &Path,
    extra: &[&str],
    env: &[(&str, &str)],
) -> std::process::Child {
    tests::binary("cosim")
        .args([
            "run",
            scene.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .args(extra)
        .env("OMPI_ALLOW_RUN_AS_ROOT", "1")
        .env("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1")
        .env("OMPI_MCA_rmaps_base_oversubscribe", "1")
        .envs(env.iter().copied())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap()
}

/// The ranks of the run `child` of `scene` once all `ranks` are up and the run is past its
/// start (its record begun); the run is killed if they are not within a minute.
#[cfg(feature = "mpi")]
fn wait_ranks(
    child: &mut std::process::Child,
    scene: &Path,
    out: &Path,
    ranks: usize,
) -> Vec<(usize, u32)> {
    let t0 = std::time::Instant::now();
    loop {
        let found = ranks_of(scene);
        if found.len() == ranks && out.join("run.mcap").exists() {
            std::thread::sleep(std::time::Duration::from_secs(2));
            return found;
        }
        if t0.elapsed().as_secs() > 60 {
            let _ = child.kill();
            let _ = child.wait();
            panic!("the ranks did not start: {found:?}");
        }
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
}

#[cfg(feature = "mpi")]
/// The failure of run `child`: its stderr, once it has ended (killed, and the test failed, if
/// it has not within 5 minutes).
fn failure(mut child: std::process::Child) -> String {
    let t0 = std::time::Instant::now();
    while child.try_wait().unwrap().is_none() {
        if t0.elapsed().as_secs() > 300 {
            let _ = child.kill();
            let _ = child.wait();
            panic!("the run did not end within 5 minutes");
        }
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    let o = child.wait_with_output().unwrap();
    assert!(!o.status.success(), "the run did not fail");
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[cfg(feature = "mpi")]
#[test]
fn a_fluid_rank_killed_or_hung_ends_the_run_named_and_leaves_no_rank_running() {
    let d = dir("mpi-faults");
    let long = |name: &str| edited(&scene(&d, 2), &d, name, &[("steps = 40", "steps = 100000")]);
    let signal = |pid: u32, sig: &str| {
        assert!(std::process::Command::new("kill")
            .args([sig, &pid.to_string()])
            .status()
            .unwrap()
            .success());
    };
    // Killed: the launcher's report names the rank; the coordinator the node and the step.
    let s = long("killed");
    let mut child = spawn_run(&s, &d.join("killed"), &[], &[]);
    let ranks = wait_ranks(&mut child, &s, &d.join("killed"), 2);
    signal(ranks[1].1, "-KILL");
    let err = failure(child);
    assert!(
        err.contains("fluid at step") && err.contains("rank 1") && err.contains("signal 9"),
        "{err}"
    );
    assert!(ranks_of(&s).is_empty(), "a rank was left running");
    let summary = std::fs::read_to_string(d.join("killed/summary.json")).unwrap();
    assert!(summary.contains("\"records\""), "{summary}");
    // Hung (stopped): the node is named hung within the step timeout, with the rank seen
    // stopped, and every rank goes.
    let s = long("hung");
    let mut child = spawn_run(&s, &d.join("hung"), &["--step-timeout", "5"], &[]);
    let ranks = wait_ranks(&mut child, &s, &d.join("hung"), 2);
    signal(ranks[1].1, "-STOP");
    let err = failure(child);
    assert!(
        err.contains("fluid at step")
            && err.contains("hung")
            && err.contains("rank 1 is stopped")
            && !err.contains("MPI"),
        "{err}"
    );
    assert!(ranks_of(&s).is_empty(), "a rank was left running");
    // Hung (rank 1 computing forever at its 20th step command, rank 0 waiting for it in a
    // collective call): the ranks' standings name it, and stay for the post-mortem. A
    // standing left in the folder by an earlier run (of 3 ranks) is not taken for one.
    let s = long("busy");
    let stale = d.join("busy/fluid.ranks");
    std::fs::create_dir_all(&stale).unwrap();
    std::fs::write(stale.join("2"), "7 - 1000\n").unwrap();
    let child = spawn_run(
        &s,
        &d.join("busy"),
        &["--step-timeout", "5", "--overwrite"],
        &[("COSIM_FAULT", "fluid-rank-1:hang:20")],
    );
    let err = failure(child);
    assert!(
        err.contains("fluid at step")
            && err.contains("hung")
            && err.contains("rank 1 is outside MPI")
            && err.contains("while rank 0 waits in its call")
            && !err.contains("rank 2"),
        "{err}"
    );
    assert!(ranks_of(&s).is_empty(), "a rank was left running");
    assert_eq!(
        interfaces::standing::read_all(&d.join("busy"), "fluid")
            .iter()
            .map(|(r, _)| *r)
            .collect::<Vec<_>>(),
        [0, 1],
        "where the ranks stood"
    );
    // The coordinator killed (SIGKILL: nothing of it runs on): rank 0 sees the process it
    // was given gone within a second (its parent, mpirun, lives on) and ends the MPI job, long
    // before its idle timeout of 120 s.
    let s = long("orphaned");
    let mut child = spawn_run(&s, &d.join("orphaned"), &[], &[]);
    wait_ranks(&mut child, &s, &d.join("orphaned"), 2);
    child.kill().unwrap();
    child.wait().unwrap();
    let t0 = std::time::Instant::now();
    while !ranks_of(&s).is_empty() {
        if t0.elapsed().as_secs() > 30 {
            let left = ranks_of(&s);
            for (_, pid) in &left {
                signal(*pid, "-KILL");
            }
            panic!("ranks run on 30 s after their coordinator died: {left:?}");
        }
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    // And a run after all four works (the dead nodes' shared memory cleaned).
    let again = run(&scene(&d, 2), &d.join("after"), "iceoryx2");
    assert!(again.len() > 40);
}

/// `scene(d, ranks)` with `steps` steps, its ranks started by srun with PMIx as the MPI
/// wiring (`launcher_args`; a cluster's MpiDefault often says so itself).
#[cfg(feature = "mpi")]
fn srun_scene(d: &Path, ranks: usize, name: &str, steps: u64) -> PathBuf {
    let (ranked, srun) = (
        format!("ranks = {ranks}"),
        format!("ranks = {ranks}\nlauncher = \"srun\"\nlauncher_args = [\"--mpi=pmix\"]"),
    );
    edited(
        &scene(d, ranks),
        d,
        name,
        &[
            ("steps = 40", &format!("steps = {steps}")),
            (&ranked, &srun),
        ],
    )
}

/// `cosim run SCENE --out OUT EXTRA` as a batch job of `ranks` tasks (overcommitted: the test
/// cluster has 2 CPUs) with `env`, the job kept alive a while after cosim returns (SLURM ends
/// whatever a job left at its end: the test looks before); its job id and the file of its
/// output.
#[cfg(feature = "mpi")]
fn sbatch(
    slurm: &tests::slurm::Slurm,
    scene: &Path,
    out: &Path,
    ranks: usize,
    extra: &[&str],
    env: &[(&str, &str)],
) -> (String, PathBuf) {
    let cosim = tests::binary("cosim").get_program().to_owned();
    let output = out.with_extension("out");
    let mut line = vec![
        cosim.to_string_lossy().into_owned(),
        "run".into(),
        scene.display().to_string(),
        "--out".into(),
        out.display().to_string(),
    ];
    line.extend(extra.iter().map(|s| s.to_string()));
    let o = slurm
        .command("sbatch")
        .args(["--parsable", "--overcommit", "--ntasks", &ranks.to_string()])
        .arg("--output")
        .arg(&output)
        .arg("--wrap")
        .arg(format!(
            "{}; echo cosim-returned; sleep 300",
            line.join(" ")
        ))
        .envs(env.iter().copied())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let job = String::from_utf8_lossy(&o.stdout)
        .trim()
        .split(';')
        .next()
        .unwrap()
        .to_string();
    (job, output)
}

/// What job `job` of [`sbatch`] said, once its cosim has returned: no rank of `scene` is left
/// then, while the job still runs; the job is then cancelled.
#[cfg(feature = "mpi")]
fn returned(slurm: &tests::slurm::Slurm, job: &str, output: &Path, scene: &Path) -> String {
    let said = || std::fs::read_to_string(output).unwrap_or_default();
    slurm.wait_for("cosim to return", || said().contains("cosim-returned"));
    assert!(
        slurm.any_left(&[job]),
        "the job ended before the test looked"
    );
    assert!(ranks_of(scene).is_empty(), "a rank was left running");
    let text = said();
    assert!(slurm
        .command("scancel")
        .arg(job)
        .status()
        .unwrap()
        .success());
    slurm.wait_for("the job's end", || !slurm.any_left(&[job]));
    text
}

#[cfg(feature = "mpi")]
#[test]
fn the_fluid_on_srun_ranks_in_a_slurm_job_records_what_the_serial_fluid_records_and_its_faults_are_named(
) {
    let d = dir("srun");
    let slurm = tests::slurm::Slurm::start(&d.join("cluster"), 5);
    let serial = run(&scene(&d, 1), &d.join("serial"), "iceoryx2");
    for ranks in [2, 3] {
        let s = srun_scene(&d, ranks, &format!("srun-{ranks}"), 40);
        let out = d.join(format!("srun-{ranks}"));
        let (job, said) = sbatch(&slurm, &s, &out, ranks, &[], &[]);
        let said = returned(&slurm, &job, &said, &s);
        let log = std::fs::read_to_string(out.join("fluid.log")).unwrap_or_default();
        assert!(
            said.contains("completed (40 steps"),
            "{said}\nfluid.log: {log}"
        );
        assert!(!out.join("fluid.ranks").exists());
        let got = records(&out.join("run.mcap"));
        assert_eq!(
            got.len(),
            serial.len(),
            "{ranks} srun ranks: the number of records"
        );
        if let Some(k) = (0..got.len()).find(|&k| got[k] != serial[k]) {
            panic!(
                "{ranks} srun ranks: record {k} differs:\n{}\nagainst the serial run's\n{}",
                got[k], serial[k]
            );
        }
    }
    // Rank 1 killed: srun names its task, the coordinator the node and the step; SLURM ends
    // rank 0 (which waits for rank 1 inside MPI) after its KillWait, and nothing is left.
    let s = srun_scene(&d, 2, "killed", 100_000);
    let out = d.join("killed");
    let (job, said) = sbatch(&slurm, &s, &out, 2, &[], &[]);
    let t0 = std::time::Instant::now();
    let ranks = loop {
        let found = ranks_of(&s);
        if found.len() == 2 && out.join("run.mcap").exists() {
            std::thread::sleep(std::time::Duration::from_secs(2));
            break found;
        }
        assert!(
            t0.elapsed().as_secs() < 120,
            "the ranks did not start: {found:?}"
        );
        std::thread::sleep(std::time::Duration::from_millis(100));
    };
    assert!(std::process::Command::new("kill")
        .args(["-KILL", &ranks[1].1.to_string()])
        .status()
        .unwrap()
        .success());
    let said = returned(&slurm, &job, &said, &s);
    assert!(
        said.contains("fluid at step") && said.contains("task 1: Killed"),
        "{said}"
    );
    // Rank 1 computing forever: named from the ranks' standings within the step timeout.
    let s = srun_scene(&d, 2, "busy", 100_000);
    let out = d.join("busy");
    let (job, said) = sbatch(
        &slurm,
        &s,
        &out,
        2,
        &["--step-timeout", "5"],
        &[("COSIM_FAULT", "fluid-rank-1:hang:20")],
    );
    let said = returned(&slurm, &job, &said, &s);
    assert!(
        said.contains("fluid at step")
            && said.contains("hung")
            && said.contains("rank 1 is outside MPI"),
        "{said}"
    );
    drop(slurm);
    let _ = std::fs::remove_dir_all(&d);
}
