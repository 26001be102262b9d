//! Build facts recorded in every run's MCAP file: the git commit of the source (with `-dirty`
//! when it had uncommitted changes; `unknown` outside a git checkout) and the versions of the
//! crates that shape the results, from Cargo.lock.

use std::process::Command;

const CRATES: [&str; 8] = [
    "iceoryx2", "mcap", "faer", "nalgebra", "rustfft", "realfft", "rayon", "serde",
];

fn git(args: &[&str]) -> Option<String> {
    let o = Command::new("git").args(args).output().ok()?;
    o.status
        .success()
        .then(|| String::from_utf8_lossy(&o.stdout).trim().to_string())
}

fn main() {
    // Rerun on a new commit (HEAD, the branch it names, packed refs), on staging, and on an
    // edit of any crate's sources (for `-dirty`).
    println!("cargo:rerun-if-changed=../Cargo.lock");
    for p in ["HEAD", "index", "packed-refs"] {
        println!("cargo:rerun-if-changed=../.git/{p}");
    }
    if let Some(r) = std::fs::read_to_string("../.git/HEAD")
        .ok()
        .and_then(|h| h.strip_prefix("ref: ").map(|r| r.trim().to_string()))
    {
        println!("cargo:rerun-if-changed=../.git/{r}");
    }
    for c in ["coordinator", "interfaces", "fluid-node", "filament-node"] {
        println!("cargo:rerun-if-changed=../{c}/src");
    }
    let commit = match git(&["rev-parse", "HEAD"]) {
        Some(c) if !c.is_empty() => {
            let dirty = git(&["status", "--porcelain", "--untracked-files=no"])
                .is_some_and(|s| !s.is_empty());
            if dirty {
                format!("{c}-dirty")
            } else {
                c
            }
        }
        _ => "unknown".to_string(),
    };
    println!("cargo:rustc-env=COSIM_GIT_COMMIT={commit}");
    let lock = std::fs::read_to_string("../Cargo.lock").unwrap_or_default();
    let mut versions = vec![];
    let mut name = None;
    for line in lock.lines() {
        if let Some(n) = line.strip_prefix("name = ") {
            name = Some(n.trim_matches('"').to_string());
        } else if let (Some(v), Some(n)) = (line.strip_prefix("version = "), name.take()) {
            if CRATES.contains(&n.as_str()) {
                versions.push(format!("{n}={}", v.trim_matches('"')));
            }
        }
    }
    versions.sort();
    versions.dedup();
    println!(
        "cargo:rustc-env=COSIM_CRATE_VERSIONS={}",
        versions.join(",")
    );
}
