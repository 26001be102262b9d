"""Carries a campaign's cases in progress from one machine to the next.

A completed case is committed under the folder its campaign keeps its cases in (cases/, or for
the box checks the main campaign's) and a fresh clone takes it as done. A case still running when a sitting ends lives only in the ignored out/ folder; at
φ 0.053 under the `grid` rule one case takes 2–10 wall hours, more than a sitting, so without
this it would start over on every new machine and never end. `save` packs, for each case in
progress, what `cosim sweep` needs to resume it (its scene, its segments' records, summaries and
logs, and its newest complete checkpoint with its node states, nothing older) into
<campaign>/carry.tar.xz, to commit (about 7 MB a case: the fluid's state is 5.2 MB, 4.4 MB
compressed); `restore` unpacks it into an out/ folder that does not exist yet, and
`cosim sweep` resumes from there (a moved sweep directory resumes: coordinator/src/checkpoint.rs).

    cd validation/paper
    python3 carry.py save grid nominal lubrication/grid box/grid      # after the sweeps stopped (SIGTERM)
    python3 carry.py restore grid nominal lubrication/grid box/grid   # on a fresh clone, before the sweeps

Each argument is a campaign's folder (holding campaign.toml and out/; its completed cases are
kept where its `committed` says: cases/, or another campaign's for the box checks in box/).

`save` refuses while a sweep holds the folder (its lock), and refuses to replace a carry that
holds a case further along than out/ does (a fresh clone whose sweep started without `restore`:
restore first, or `save --force`). A case whose newest checkpoint is incomplete is carried from
the newest complete one. The resumed records are compared bit for bit
with the ones they replace, as on any resume.
"""
import fcntl
import json
import pathlib
import sys
import tarfile
import tomllib

CARRY = "carry.tar.xz"


class Refused(Exception):
    pass


def locked(path):
    """Whether a live process holds the advisory lock at `path` (`cosim sweep`, `cosim run`)."""
    if not path.exists():
        return False
    with open(path, "r+b") as f:
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            return True
        fcntl.flock(f, fcntl.LOCK_UN)
    return False


def complete_checkpoints(seg):
    """(step, checkpoint file, its state files) of a segment whose states all exist, by step."""
    out = []
    for cp in seg.glob("checkpoint-*.json"):
        try:
            step = int(cp.stem.removeprefix("checkpoint-"))
            states = [seg / s["file"] for s in json.loads(cp.read_text())["states"].values()]
        except (ValueError, KeyError, json.JSONDecodeError):
            continue
        if states and all(s.is_file() for s in states):
            out.append((step, cp, states))
    return sorted(out)


def kept_folder(campaign):
    """The folder the campaign keeps its completed cases in (its `committed`, relative to the
    campaign file; cases/ where it names none: nothing is kept there then)."""
    with open(campaign / "campaign.toml", "rb") as f:
        return campaign / tomllib.load(f).get("committed", "cases")


def in_progress(campaign):
    """The case folders of out/ that have run and are not kept (completed)."""
    out = campaign / "out"
    kept = kept_folder(campaign)
    return sorted(d for d in out.iterdir()
                  if (d / "segments.json").is_file() and not (kept / d.name / "row.json").is_file())


def members(case):
    """The files of a case to carry: all but checkpoints, states, partial files, locks and
    snapshots (VTK files for viewing), and its newest complete checkpoint with its states."""
    newest = max((c for seg in case.glob("seg-*/") for c in complete_checkpoints(seg)),
                 default=None, key=lambda c: c[0])
    files = [f for f in case.rglob("*") if f.is_file()
             and not f.name.startswith(".cosim")
             and not f.name.endswith((".state", ".partial", ".snapshot"))
             and "snapshots" not in f.relative_to(case).parts
             and not (f.name.startswith("checkpoint-") and f.name.endswith(".json"))]
    if newest is not None:
        files += [newest[1], *newest[2]]
    return sorted(files), (newest[0] if newest else None)


def carried_steps(carry):
    """Each case of a carry and the step of the checkpoint it carries (None: none)."""
    steps = {}
    with tarfile.open(carry, "r:xz") as tar:
        for m in tar.getmembers():
            parts = pathlib.PurePosixPath(m.name).parts
            if len(parts) < 2 or parts[0] == "campaign.toml":
                continue
            steps.setdefault(parts[0], None)
            name = parts[-1]
            if name.startswith("checkpoint-") and name.endswith(".json"):
                steps[parts[0]] = max(steps[parts[0]] or 0, int(name[11:-5]))
    return steps


def save(campaign, force=False):
    rule = str(campaign)
    out = campaign / "out"
    target = campaign / CARRY
    if not (out / "campaign.toml").is_file():
        raise Refused(f"{out}: no sweep directory to carry (no {out / 'campaign.toml'})")
    if locked(out / ".cosim-sweep.lock"):
        raise Refused(f"{out}: a sweep is running there (its .cosim-sweep.lock is held): stop it "
                      "first (SIGTERM: its cases checkpoint where they are)")
    cases = in_progress(campaign)
    live = [c.name for c in cases for lock in c.glob("seg-*/.cosim.lock") if locked(lock)]
    if live:
        raise Refused(f"{out}: cases still running: {', '.join(live)}")
    now = {c.name: members(c)[1] for c in cases}
    if target.is_file() and not force:
        kept = kept_folder(campaign)
        for name, step in carried_steps(target).items():
            if (kept / name / "row.json").is_file():
                continue
            mine = now.get(name)
            if step is not None and (mine is None or mine < step):
                raise Refused(
                    f"{target} carries {name} from step {step}, {out} has it "
                    f"{'at step ' + str(mine) if mine is not None else 'not at all'}: run "
                    f"`carry.py restore` into a fresh out/ first, or `save --force` to replace it")
    if not cases:
        target.unlink(missing_ok=True)
        print(f"{rule}: no case in progress; {target} removed")
        return
    tmp = target.with_suffix(".tmp")
    with tarfile.open(tmp, "w:xz") as tar:
        tar.add(out / "campaign.toml", arcname="campaign.toml")
        for case in cases:
            files, step = members(case)
            for f in files:
                tar.add(f, arcname=str(f.relative_to(out)))
            print(f"{rule}: {case.name}: " + (f"from its checkpoint at step {step}"
                                             if step is not None else "no checkpoint: starts over"))
    tmp.replace(target)
    print(f"{rule}: {len(cases)} cases in progress carried in {target} "
          f"({target.stat().st_size / 1e6:.1f} MB)")


def restore(campaign):
    rule = str(campaign)
    out = campaign / "out"
    source = campaign / CARRY
    if not source.is_file():
        print(f"{rule}: nothing carried ({source} does not exist)")
        return
    if out.exists():
        raise Refused(f"{out} exists: a sweep directory is already here (it may be newer than the "
                      f"carry); move it away to restore {source}")
    with tarfile.open(source, "r:xz") as tar:
        bad = [m.name for m in tar.getmembers()
               if not m.isfile() or m.name.startswith("/") or ".." in pathlib.Path(m.name).parts]
        if bad:
            raise Refused(f"{source}: unexpected members {bad[:3]}")
        tar.extractall(out, filter="data")
    print(f"{rule}: {source} restored into {out}")


def main(argv):
    if len(argv) < 2 or argv[0] not in ("save", "restore"):
        print(__doc__)
        return 2
    force = "--force" in argv[1:]
    folders = [pathlib.Path(a) for a in argv[1:] if a != "--force"]
    unknown = [str(f) for f in folders if not (f / "campaign.toml").is_file()]
    if unknown:
        print(f"not a campaign's folder (no campaign.toml): {', '.join(unknown)}", file=sys.stderr)
        return 2
    status = 0
    for folder in folders:
        try:
            if argv[0] == "save":
                save(folder, force)
            else:
                restore(folder)
        except Refused as e:
            print(f"refused: {e}", file=sys.stderr)
            status = 1
    return status


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
