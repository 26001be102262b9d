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
    ] {
        assert!(
            found.contains(&paper.join(name).join("campaign.toml")),
            "validation/paper/{name}/campaign.toml not found among {found:?}"
        );
    }
    let mut cases = 0;
    // Each case's scene by the folder its result is kept in and its name.
    let mut kept: std::collections::BTreeMap<
        (PathBuf, String),
        (PathBuf, interfaces::scene::Scene),
    > = Default::default();
    for path in &found {
        let text = std::fs::read_to_string(path).unwrap();
        let campaign =
            Campaign::from_toml(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let base_path = path.parent().unwrap().join(&campaign.base);
        let base = std::fs::read_to_string(&base_path)
            .unwrap_or_else(|e| panic!("{}: base {}: {e}", path.display(), base_path.display()));
        assert!(!campaign.cases.is_empty(), "{}: no case", path.display());
        let folder = campaign.committed.as_ref().map(|k| {
            std::fs::canonicalize(path.parent().unwrap())
                .unwrap()
                .join(k)
                .components()
                .fold(PathBuf::new(), |mut p, c| {
                    match c {
                        std::path::Component::ParentDir => {
                            p.pop();
                        }
                        c => p.push(c),
                    }
                    p
                })
        });
        for case in &campaign.cases {
            let (scene, _) = case_scene(&base, case)
                .unwrap_or_else(|e| panic!("{}: case {}: {e}", path.display(), case.name));
            cases += 1;
            // A case kept in a folder another campaign keeps its cases in (the box check run
            // beside its campaign) is that campaign's case: the same scene, or its result would be
            // refused there.
            if let Some(folder) = &folder {
                match kept.entry((folder.clone(), case.name.clone())) {
                    std::collections::btree_map::Entry::Occupied(o) => assert!(
                        o.get().1 == scene,
                        "case {} of {} and of {} is kept in {} with two scenes",
                        case.name,
                        o.get().0.display(),
                        path.display(),
                        folder.display()
                    ),
                    std::collections::btree_map::Entry::Vacant(v) => {
                        v.insert((path.clone(), scene));
                    }
                }
            }
        }
    }
    assert!(
        cases >= 60,
        "only {cases} cases in {} campaigns",
        found.len()
    );
}
