//! The campaigns committed under validation/ are campaigns `cosim sweep` accepts: each file
//! parses, its base scene is found, and every case's scene (the base with its overrides) is
//! valid. A campaign file written wrong (a key set twice, a field out of range) is otherwise
//! found only when a sweep starts on it, hours into a sitting.

use coordinator::sweep::{case_scene, Campaign};
use std::path::{Path, PathBuf};

/// Every campaign.toml under `dir`, at any depth (outputs apart).
fn campaigns(dir: &Path, found: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            if path.file_name().is_some_and(|n| n != "out") {
                campaigns(&path, found);
            }
        } else if path.file_name().is_some_and(|n| n == "campaign.toml") {
            found.push(path);
        }
    }
}

/// `dir` joined with the relative `path`, its `.` and `..` resolved.
fn resolved(dir: &Path, path: &str) -> PathBuf {
    dir.join(path)
        .components()
        .fold(PathBuf::new(), |mut p, c| {
            match c {
                std::path::Component::ParentDir => {
                    p.pop();
                }
                std::path::Component::CurDir => {}
                c => p.push(c),
            }
            p
        })
}

#[test]
fn every_committed_campaign_builds_every_case_scene() {
    let root = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../validation"));
    let mut found = vec![];
    campaigns(root, &mut found);
    found.sort();
    let paper = root.join("paper");
    for name in [
        "grid",
        "nominal",
        "lubrication/grid",
        "lubrication/nominal",
        "box/grid",
        "box/nominal",
        "rigid/grid",
        "rigid/nominal",
        "seed/grid",
    ] {
        assert!(
            found.contains(&paper.join(name).join("campaign.toml")),
            "validation/paper/{name}/campaign.toml not found among {found:?}"
        );
    }
    let mut cases = 0;
    // Each campaign that keeps its results: its file, its own folder, its settings, the folder
    // it keeps them in (resolved) and its cases' scenes by name.
    let mut keeping = vec![];
    for path in &found {
        let text = std::fs::read_to_string(path).unwrap();
        let campaign =
            Campaign::from_toml(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let base_path = path.parent().unwrap().join(&campaign.base);
        let base = std::fs::read_to_string(&base_path)
            .unwrap_or_else(|e| panic!("{}: base {}: {e}", path.display(), base_path.display()));
        assert!(!campaign.cases.is_empty(), "{}: no case", path.display());
        let mut scenes = std::collections::BTreeMap::new();
        for case in &campaign.cases {
            let (scene, _) = case_scene(&base, case)
                .unwrap_or_else(|e| panic!("{}: case {}: {e}", path.display(), case.name));
            scenes.insert(case.name.clone(), scene);
            cases += 1;
        }
        if let Some(k) = &campaign.committed {
            let own = std::fs::canonicalize(path.parent().unwrap()).unwrap();
            let folder = resolved(&own, k);
            keeping.push((path.clone(), own, campaign, folder, scenes));
        }
    }
    // Two campaigns that keep their cases in one folder (the box checks and the
    // rigid-fibre cases run beside their campaign) judge them alike, and a case both hold has one scene: a sweep takes a kept
    // case as done only when its scene is the case's.
    for (i, (p, own, c, folder, scenes)) in keeping.iter().enumerate() {
        for (q, _, d, other, theirs) in &keeping[i + 1..] {
            if folder != other {
                continue;
            }
            let settings = |c: &Campaign| (c.checkpoint_every, c.steady.clone(), c.until_steady);
            assert_eq!(
                settings(c),
                settings(d),
                "{} and {} keep their cases in {} but judge them differently",
                p.display(),
                q.display(),
                folder.display()
            );
            for (name, scene) in scenes {
                if let Some(s) = theirs.get(name) {
                    assert!(
                        s == scene,
                        "case {name} of {} and of {} is kept in {} with two scenes",
                        p.display(),
                        q.display(),
                        folder.display()
                    );
                }
            }
        }
        // A campaign keeping its cases outside its own folder keeps them with the campaign
        // whose folder holds them, and each of its cases is one of that campaign's.
        if !folder.starts_with(own) {
            let (q, _, _, _, theirs) = keeping
                .iter()
                .find(|(_, theirs_own, _, f, _)| f == folder && folder.starts_with(theirs_own))
                .unwrap_or_else(|| {
                    panic!(
                        "{} keeps its cases in {}, which no campaign keeps its own in",
                        p.display(),
                        folder.display()
                    )
                });
            for name in scenes.keys() {
                assert!(
                    theirs.contains_key(name),
                    "{}: case {name} is kept in {} but is not a case of {}",
                    p.display(),
                    folder.display(),
                    q.display()
                );
            }
        }
    }
    assert!(
        cases >= 60,
        "only {cases} cases in {} campaigns",
        found.len()
    );
}

/// The scene of case `name` in the committed campaign `campaign` (under validation/paper).
fn paper_case(campaign: &str, name: &str) -> interfaces::scene::Scene {
    let dir = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../validation/paper")).join(campaign);
    let text = std::fs::read_to_string(dir.join("campaign.toml")).unwrap();
    let c = Campaign::from_toml(&text).unwrap();
    let base = std::fs::read_to_string(dir.join(&c.base)).unwrap();
    let case = c.cases.iter().find(|k| k.name == name).unwrap_or_else(|| {
        panic!("{campaign}: no case {name}");
    });
    case_scene(&base, case).unwrap().0
}

#[test]
fn the_second_placement_is_the_campaigns_case_but_for_the_seed_and_the_correction() {
    let base = "re0p1-b0p5-phi0p0265";
    // The second placement against seed 1's pair: the `grid` campaign's case (with the
    // correction) and the lubrication campaign's (without).
    for (ours, theirs) in [
        (format!("{base}-seed2"), paper_case("grid", base)),
        (
            format!("{base}-seed2-nolub"),
            paper_case("lubrication/grid", &format!("{base}-nolub")),
        ),
    ] {
        let mut scene = paper_case("seed/grid", &ours);
        let s = scene
            .filaments
            .as_mut()
            .unwrap()
            .suspension
            .as_mut()
            .unwrap();
        assert_eq!(s.seed, 2, "{ours}");
        assert_eq!(
            theirs
                .filaments
                .as_ref()
                .unwrap()
                .suspension
                .as_ref()
                .unwrap()
                .seed,
            1
        );
        s.seed = 1;
        scene.run.name = theirs.run.name.clone();
        assert!(scene == theirs, "{ours}: more than the seed differs");
    }
}
