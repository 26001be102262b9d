//! Where each rank of a node on several processes stands, so that the coordinator of a run
//! that hangs can say which rank the others wait for. A rank busy in its own computation
//! cannot be told apart from the others by what the kernel shows (all run, the waiting ones
//! polling inside MPI), and it cannot answer anything sent to it: so each rank keeps, in a
//! file of its own that it rewrites in place, the number of collective calls it has entered,
//! the one it is inside (if any), and since when.
//!
//! The file is `<dir>/<node>.ranks/<rank>`, one line of [`LINE`] bytes:
//! `<calls> <operation or -> <unix milliseconds>`, padded with spaces. A rank that ends
//! cleanly removes its file (and the folder, once empty): what is left after a run is where
//! its ranks last stood.

use std::fs::File;
use std::os::unix::fs::FileExt;
use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

/// The length of a rank's line, newline included.
pub const LINE: usize = 64;

/// Where one rank stands.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Standing {
    /// Collective calls entered so far (the one it is inside included).
    pub calls: u64,
    /// The operation it is inside (`alltoallv`, `bcast`, ...), or None between calls.
    pub inside: Option<String>,
    /// When it entered that call or left the last one (Unix time, milliseconds).
    pub since_ms: u64,
}

/// The folder of `node`'s rank files in the node's `dir`.
pub fn folder(dir: &Path, node: &str) -> PathBuf {
    dir.join(format!("{node}.ranks"))
}

/// Now, in Unix milliseconds.
pub fn now_ms() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_millis() as u64)
}

impl Standing {
    fn line(&self) -> [u8; LINE] {
        let text = format!(
            "{} {} {}",
            self.calls,
            self.inside.as_deref().unwrap_or("-"),
            self.since_ms
        );
        let mut out = [b' '; LINE];
        let n = text.len().min(LINE - 1);
        out[..n].copy_from_slice(&text.as_bytes()[..n]);
        out[LINE - 1] = b'\n';
        out
    }

    /// A line as a rank wrote it; None if it is not one.
    pub fn parse(text: &str) -> Option<Standing> {
        let mut w = text.split_whitespace();
        let calls = w.next()?.parse().ok()?;
        let inside = match w.next()? {
            "-" => None,
            op => Some(op.to_string()),
        };
        let since_ms = w.next()?.parse().ok()?;
        w.next().is_none().then_some(Standing {
            calls,
            inside,
            since_ms,
        })
    }
}

/// One rank's file, rewritten in place at every change.
pub struct Keeper {
    file: File,
    path: PathBuf,
}

impl Keeper {
    /// Rank `rank` of `node`, in `dir` (the folder made if missing).
    pub fn create(dir: &Path, node: &str, rank: usize) -> std::io::Result<Keeper> {
        let folder = folder(dir, node);
        std::fs::create_dir_all(&folder)?;
        let path = folder.join(rank.to_string());
        let file = File::create(&path)?;
        let k = Keeper { file, path };
        k.write(&Standing {
            calls: 0,
            inside: None,
            since_ms: now_ms(),
        });
        Ok(k)
    }

    /// Write where the rank stands (a failed write is not the computation's concern: the file
    /// is for a diagnosis, and the next write tries again).
    pub fn write(&self, s: &Standing) {
        let _ = self.file.write_at(&s.line(), 0);
    }

    /// A clean end: the file goes, and the folder with the last of them.
    pub fn remove(self) {
        let _ = std::fs::remove_file(&self.path);
        if let Some(folder) = self.path.parent() {
            let _ = std::fs::remove_dir(folder);
        }
    }
}

/// Every rank file of `node` in `dir`: (rank, where it stands), by rank.
pub fn read_all(dir: &Path, node: &str) -> Vec<(usize, Standing)> {
    let mut out: Vec<(usize, Standing)> = std::fs::read_dir(folder(dir, node))
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| {
            let rank = e.file_name().to_str()?.parse().ok()?;
            let text = std::fs::read_to_string(e.path()).ok()?;
            Some((rank, Standing::parse(&text)?))
        })
        .collect();
    out.sort_by_key(|(r, _)| *r);
    out
}

fn seconds(now_ms: u64, since_ms: u64) -> String {
    format!("{:.1} s", now_ms.saturating_sub(since_ms) as f64 / 1e3)
}

/// "rank 2", "ranks 0 and 2", "ranks 0, 2 and 3".
fn names(ranks: &[usize]) -> String {
    let list: Vec<String> = ranks.iter().map(|r| r.to_string()).collect();
    match list.as_slice() {
        [one] => format!("rank {one}"),
        [init @ .., last] => format!("ranks {} and {last}", init.join(", ")),
        [] => "no rank".into(),
    }
}

/// What the ranks' standings say of a hang, at time `now_ms`: the ranks outside any
/// collective call while others wait inside one are the ones waited for (computing, or
/// blocked elsewhere); all inside the same call is a hang inside MPI; inside different calls,
/// ranks that disagree on the sequence of calls. None without standings.
pub fn account(ranks: &[(usize, Standing)], now_ms: u64) -> Option<String> {
    if ranks.is_empty() {
        return None;
    }
    let (waiting, outside): (Vec<_>, Vec<_>) = ranks.iter().partition(|(_, s)| s.inside.is_some());
    let ids = |v: &[&(usize, Standing)]| v.iter().map(|(r, _)| *r).collect::<Vec<_>>();
    let longest = |v: &[&(usize, Standing)]| {
        let since = v.iter().map(|(_, s)| s.since_ms).min().unwrap_or(now_ms);
        seconds(now_ms, since)
    };
    let op = |s: &Standing| s.inside.clone().unwrap_or_default();
    let is = |n: usize| if n == 1 { "is" } else { "are" };
    if waiting.is_empty() {
        return Some(match outside.as_slice() {
            [(r, s)] => format!(
                "rank {r} is outside MPI for {}",
                seconds(now_ms, s.since_ms)
            ),
            _ => format!(
                "every rank is outside MPI (the longest for {})",
                longest(&outside)
            ),
        });
    }
    let first = &waiting[0].1;
    let same = waiting
        .iter()
        .all(|(_, s)| s.calls == first.calls && s.inside == first.inside);
    let each = || {
        waiting
            .iter()
            .map(|(r, s)| format!("rank {r} in its call {} ({})", s.calls, op(s)))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let inside = if same {
        format!(
            "{} {} in {} call {} ({}) for {}",
            names(&ids(&waiting)),
            if waiting.len() == 1 { "waits" } else { "wait" },
            if waiting.len() == 1 { "its" } else { "their" },
            first.calls,
            op(first),
            longest(&waiting)
        )
    } else {
        format!("the ranks wait inside different MPI calls: {}", each())
    };
    if outside.is_empty() {
        return Some(if same {
            format!(
                "every rank waits inside MPI, in its call {} ({}), for {}",
                first.calls,
                op(first),
                longest(&waiting)
            )
        } else {
            inside
        });
    }
    let after = match outside.as_slice() {
        [(_, s)] => format!("after its call {}", s.calls),
        _ => outside
            .iter()
            .map(|(r, s)| format!("rank {r} after its call {}", s.calls))
            .collect::<Vec<_>>()
            .join(", "),
    };
    Some(format!(
        "{} {} outside MPI for {} ({after}), while {inside}",
        names(&ids(&outside)),
        is(outside.len()),
        longest(&outside),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(calls: u64, inside: Option<&str>, since_ms: u64) -> Standing {
        Standing {
            calls,
            inside: inside.map(str::to_string),
            since_ms,
        }
    }

    #[test]
    fn a_line_reads_back_as_written_and_a_torn_or_foreign_one_does_not() {
        for s in [
            at(0, None, 1_766_000_000_000),
            at(u64::MAX, Some("alltoallv"), u64::MAX),
        ] {
            let line = s.line();
            assert_eq!(line.len(), LINE);
            assert_eq!(line[LINE - 1], b'\n');
            assert_eq!(
                Standing::parse(std::str::from_utf8(&line).unwrap()),
                Some(s)
            );
        }
        for bad in ["", "12", "12 bcast", "x bcast 3", "12 bcast 3 4", "12 - y"] {
            assert_eq!(Standing::parse(bad), None, "{bad:?}");
        }
    }

    #[test]
    fn the_files_of_a_node_read_back_by_rank_and_go_at_a_clean_end() {
        let dir = std::env::temp_dir().join(format!("standing-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let k: Vec<Keeper> = [2, 0, 1]
            .iter()
            .map(|&r| Keeper::create(&dir, "fluid", r).unwrap())
            .collect();
        k[1].write(&at(7, Some("bcast"), 5));
        // A longer line first, a shorter one over it: the first one's tail must not remain.
        k[0].write(&at(123_456, Some("allgatherv"), 99_999));
        k[0].write(&at(8, None, 6));
        let got = read_all(&dir, "fluid");
        assert_eq!(got.iter().map(|(r, _)| *r).collect::<Vec<_>>(), [0, 1, 2]);
        assert_eq!(got[0].1, at(7, Some("bcast"), 5));
        assert_eq!(got[2].1, at(8, None, 6));
        assert_eq!(got[1].1.calls, 0);
        for keeper in k {
            keeper.remove();
        }
        assert!(
            !folder(&dir, "fluid").exists(),
            "the last rank removes the folder"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn the_rank_outside_mpi_is_the_one_waited_for() {
        let now = 10_000;
        let s = account(
            &[
                (0, at(41, Some("bcast"), 4_000)),
                (1, at(40, None, 3_800)),
                (2, at(41, Some("bcast"), 4_100)),
            ],
            now,
        )
        .unwrap();
        assert_eq!(
            s,
            "rank 1 is outside MPI for 6.2 s (after its call 40), while ranks 0 and 2 wait in \
             their call 41 (bcast) for 6.0 s"
        );
        let s = account(
            &[(0, at(5, None, 9_000)), (1, at(6, Some("sendrecv"), 9_500))],
            now,
        )
        .unwrap();
        assert_eq!(
            s,
            "rank 0 is outside MPI for 1.0 s (after its call 5), while rank 1 waits in its call \
             6 (sendrecv) for 0.5 s"
        );
        // Two outside, and the waiting ones out of step with each other.
        let s = account(
            &[
                (0, at(7, Some("max"), 9_000)),
                (1, at(6, None, 8_000)),
                (2, at(8, Some("bcast"), 9_900)),
                (3, at(6, None, 8_500)),
            ],
            now,
        )
        .unwrap();
        assert_eq!(
            s,
            "ranks 1 and 3 are outside MPI for 2.0 s (rank 1 after its call 6, rank 3 after its \
             call 6), while the ranks wait inside different MPI calls: rank 0 in its call 7 \
             (max), rank 2 in its call 8 (bcast)"
        );
    }

    #[test]
    fn all_inside_one_call_all_outside_and_calls_out_of_step_are_told_apart() {
        let now = 2_000;
        let one = account(
            &[
                (0, at(9, Some("alltoallv"), 1_000)),
                (1, at(9, Some("alltoallv"), 1_500)),
            ],
            now,
        )
        .unwrap();
        assert_eq!(
            one,
            "every rank waits inside MPI, in its call 9 (alltoallv), for 1.0 s"
        );
        let apart = account(
            &[
                (0, at(9, Some("alltoallv"), 1_000)),
                (1, at(10, Some("bcast"), 1_500)),
            ],
            now,
        )
        .unwrap();
        assert_eq!(
            apart,
            "the ranks wait inside different MPI calls: rank 0 in its call 9 (alltoallv), rank 1 \
             in its call 10 (bcast)"
        );
        // The same number, another operation: out of step too.
        let ops = account(
            &[
                (0, at(9, Some("alltoallv"), 1_000)),
                (1, at(9, Some("bcast"), 1_500)),
                (2, at(9, Some("alltoallv"), 1_500)),
            ],
            now,
        )
        .unwrap();
        assert!(
            ops.starts_with("the ranks wait inside different MPI calls")
                && ops.contains("rank 1 in its call 9 (bcast)"),
            "{ops}"
        );
        let out = account(&[(0, at(3, None, 500)), (1, at(3, None, 1_900))], now).unwrap();
        assert_eq!(out, "every rank is outside MPI (the longest for 1.5 s)");
        let one = account(&[(0, at(3, None, 500))], now).unwrap();
        assert_eq!(one, "rank 0 is outside MPI for 1.5 s");
        assert_eq!(account(&[], now), None);
    }
}
