"""The momentum balance of the filament suspension, closed term by term (issue 28, item 7).

The mean of the two walls' stresses, η_wall (× Re/γ̇), against what the fluid's x-momentum
balance gives, from runs recorded with `record.stress_parts`:

- Σ^f_xy: the filaments' stresslets about their own centres. η_stress = 1 + η_Re + Re Σ^f_xy,
  as `cosim report` and the campaigns' results have it.
- M_xy: the moment of each filament's net force on the fluid about the channel's middle
  (`filaments.net_force_moment_xy`). The stresslets leave it out. Without inertia a
  filament's net force is the pair forces', whose moment between the pairs' centres is
  `filaments.contact_stress_xy` (repulsion) + `filaments.lubrication_stress_xy`.
- F_xy: the same moment of the spread x-force over the grid (`fluid.force_moment_xy`). It is
  Σ^f_xy + M_xy except within a cell of a wall, where the renormalised kernel moves the force
  off the wall.
- The discrete balance (fluid-node's component.rs, STRESS_PART_DIAGNOSTICS), summed by parts
  over the rows of cell centres, steady: (L_y − Δy) γ̇ η_wall = Δu + Re L_y (F_xy − ⟨uv⟩), with
  Δu the plane-mean u of the last row of centres less the first's
  (`fluid.inner_velocity_difference`). The continuous identity has L_y γ̇ for both
  L_y − Δy and Δu.

  python3 balance.py --save NAME RUN.mcap    # the run's records → NAME.csv here
  python3 balance.py [--from T]              # every *.csv here: the table of means

The table gives the means over the records (from time T on) with the standard errors of 10
batch means.
"""
import csv
import json
import pathlib
import sys
import tomllib

from mcap.exceptions import EndOfFile, RecordLengthLimitExceeded
from mcap.stream_reader import StreamReader

HERE = pathlib.Path(__file__).parent
sys.path.insert(0, str(HERE.parent))
from figures import batch_mean  # noqa: E402  (the campaigns' batch means)
RAW = (
    "fluid.wall_shear_bottom", "fluid.wall_shear_top", "fluid.mean_uv",
    "fluid.force_moment_xy", "fluid.inner_velocity_difference",
    "filaments.filament_stress_xy", "filaments.net_force_moment_xy",
    "filaments.contact_stress_xy", "filaments.lubrication_stress_xy",
)
COLUMNS = (
    ("eta_wall", "η_wall"),
    ("gap", "η_wall − η_stress"),
    ("moment", "Re M_xy"),
    ("contact", "of it the repulsion"),
    ("lubrication", "the lubrication"),
    ("closed", "η_wall − η_stress − Re M_xy"),
    ("wall_cut", "Re (F_xy − Σ^f_xy − M_xy)"),
    ("discrete", "η_wall − the discrete balance"),
)


def save(name, path):
    """The scene's constants and the raw columns of every /diagnostics record → NAME.csv."""
    scene, rows = None, []
    with open(path, "rb") as f:
        try:
            for rec in StreamReader(f).records:
                kind = type(rec).__name__
                if kind == "Metadata" and rec.name == "scene":
                    scene = tomllib.loads(rec.metadata["toml"])
                elif kind == "Message":
                    try:
                        d = json.loads(rec.data)
                    except (ValueError, UnicodeDecodeError):
                        continue
                    if isinstance(d, dict) and "filaments" in d and "fluid" in d:
                        missing = [c for c in RAW if c.split(".")[1] not in d[c.split(".")[0]]]
                        if missing:
                            sys.exit(f"{path}: no {', '.join(missing)} in the record at t = "
                                     f"{d['time']}: recorded without record.stress_parts?")
                        rows.append([d["time"]] + [d[c.split(".")[0]][c.split(".")[1]]
                                                    for c in RAW])
        except (EndOfFile, RecordLengthLimitExceeded):  # a run still being written
            pass
    if scene is None or not rows:
        sys.exit(f"{path}: no scene or no diagnostics records")
    fluid = scene["fluid"]
    out = HERE / f"{name}.csv"
    with open(out, "w", newline="") as f:
        f.write(f"# {scene['run']['name']}: reynolds {fluid['reynolds']}, shear_rate "
                f"{fluid.get('shear_rate', 1.0)}, ly {fluid['size'][1]}, ny {fluid['cells'][1]}, "
                f"thickness {scene['filaments'].get('thickness', 'nominal')}\n")
        w = csv.writer(f)
        w.writerow(("time",) + RAW)
        w.writerows(rows)
    return out


def load(path):
    with open(path) as f:
        head = f.readline()[2:]
        rows = list(csv.DictReader(f))
    name, rest = head.split(": ", 1)
    words = rest.replace(",", "").split()
    consts = dict(zip(words[0::2], words[1::2]))
    return name, consts, [{k: float(v) for k, v in r.items()} for r in rows]


def derive(r, re, gamma, ly, dy):
    k = re / gamma
    eta_wall = k * 0.5 * (r["fluid.wall_shear_bottom"] + r["fluid.wall_shear_top"])
    eta_stress = 1.0 - k * r["fluid.mean_uv"] + k * r["filaments.filament_stress_xy"]
    moment = k * r["filaments.net_force_moment_xy"]
    return {
        "eta_wall": eta_wall,
        "gap": eta_wall - eta_stress,
        "moment": moment,
        "contact": k * r["filaments.contact_stress_xy"],
        "lubrication": k * r["filaments.lubrication_stress_xy"],
        "closed": eta_wall - eta_stress - moment,
        "wall_cut": k * (r["fluid.force_moment_xy"] - r["filaments.filament_stress_xy"]) - moment,
        "discrete": eta_wall - (r["fluid.inner_velocity_difference"]
                                + re * ly * (r["fluid.force_moment_xy"] - r["fluid.mean_uv"]))
        / ((ly - dy) * gamma),
    }


def table(t0):
    print("| case | rule | t | " + " | ".join(h for _, h in COLUMNS) + " |")
    print("|---" * (3 + len(COLUMNS)) + "|")
    for path in sorted(HERE.glob("*.csv")):
        name, c, rows = load(path)
        re, gamma, ly = float(c["reynolds"]), float(c["shear_rate"]), float(c["ly"])
        dy = ly / float(c["ny"])
        rows = [r for r in rows if r["time"] >= t0]
        values = [derive(r, re, gamma, ly, dy) for r in rows]
        cells = []
        for col, _ in COLUMNS:
            m, e = batch_mean([v[col] for v in values])
            cells.append(f"{m:.4f} ± {e:.4f}")
        print(f"| {name} | `{c['thickness']}` | {rows[0]['time']:g} … {rows[-1]['time']:g} | "
              + " | ".join(cells) + " |")


def main(argv):
    if "--save" in argv:
        k = argv.index("--save")
        print(save(argv[k + 1], argv[k + 2]))
        return
    t0 = 0.0
    if "--from" in argv:
        t0 = float(argv[argv.index("--from") + 1])
    table(t0)


if __name__ == "__main__":
    main(sys.argv[1:])
