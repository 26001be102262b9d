"""A starting point for your own analysis of a run: reads run.mcap with the `mcap` package and
numpy only (matplotlib for the plot, if installed), recomputes two of `cosim report`'s numbers
from the raw messages, and plots their time series.

    python3 examples/analyse_run.py RUN_DIR/run.mcap [--from T] [--plot OUT.png] [--json]

What the record holds (docs/ports.md has every channel):
- `/diagnostics` (JSON, one a record): each node's diagnostics, e.g. fluid.wall_shear_bottom
  and fluid.wall_shear_top (the mean wall shear stresses τ, in ρU²), filaments.* (stresslet,
  gaps, energies), timings;
- `/filaments` (JSON, foxglove.SceneUpdate): the filaments' nodes as line strips;
- `/snapshot` (binary, with `[record] fields_every`): the fields (interfaces/src/snapshot.rs);
- the metadata record `scene` (the scene's TOML: Re, γ̇, Δt, ...).

Computed here, over the window t ≥ T (default: half the recorded time, as `cosim report`):
- η_wall = Re (τ_bottom + τ_top) / (2 γ̇), the relative viscosity from the walls' momentum;
- the mean end-to-end distance |X(L) − X(0)| of the filaments, from their recorded points (over
  the records that hold the shapes: all of them unless `[record] shapes_interval` is set).
"""
import argparse
import json
import sys
import tomllib

import numpy as np
from mcap.reader import make_reader


def read(path):
    """The scene (a dict), the diagnostics records [(t, dict)] and the shapes [(t, [lines])]."""
    scene, diagnostics, shapes = None, [], []
    with open(path, "rb") as f:
        reader = make_reader(f)
        for m in reader.iter_metadata():
            if m.name == "scene":
                scene = tomllib.loads(m.metadata["toml"])
    with open(path, "rb") as f:
        for _, channel, message in make_reader(f).iter_messages(topics=["/diagnostics", "/filaments"]):
            t = message.log_time * 1e-9
            data = json.loads(message.data)
            if channel.topic == "/diagnostics":
                diagnostics.append((t, data))
            else:
                lines = [np.array([[p["x"], p["y"], p["z"]] for p in line["points"]])
                         for e in data["entities"] for line in e["lines"]]
                shapes.append((t, lines))
    if scene is None:
        sys.exit(f"{path}: no scene recorded")
    return scene, diagnostics, shapes


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("mcap")
    ap.add_argument("--from", dest="start", type=float, default=None)
    ap.add_argument("--plot", default=None)
    ap.add_argument("--json", action="store_true", help="print the results as JSON")
    a = ap.parse_args()
    scene, diagnostics, shapes = read(a.mcap)
    re, rate = scene["fluid"]["reynolds"], scene["fluid"].get("shear_rate", 0.0)  # the scene's default
    if rate == 0.0:
        sys.exit(f"{a.mcap}: fluid.shear_rate = 0: no shear, η_wall is not defined")

    t = np.array([d[0] for d in diagnostics])
    tau = np.array([0.5 * (d[1]["fluid"]["wall_shear_bottom"] + d[1]["fluid"]["wall_shear_top"])
                    for d in diagnostics])
    eta_wall = re * tau / rate
    ts = np.array([s[0] for s in shapes])
    end_to_end = np.array([np.mean([np.linalg.norm(line[-1] - line[0]) for line in lines])
                           for _, lines in shapes])

    start = 0.5 * t[-1] if a.start is None else a.start
    out = {
        "from": start,
        "records": int(np.sum(t >= start)),
        "eta_wall": float(np.mean(eta_wall[t >= start])),
        "mean_end_to_end": float(np.mean(end_to_end[ts >= start])) if len(ts) else None,
    }
    if a.json:
        print(json.dumps(out))
    else:
        print(f"{a.mcap}: Re {re}, γ̇ {rate}; over t ≥ {start:g} ({out['records']} records):")
        print(f"  η_wall = {out['eta_wall']:.6f}")
        if out["mean_end_to_end"] is not None:
            print(f"  mean end-to-end distance = {out['mean_end_to_end']:.6f} L")
    if a.plot:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=(6, 5))
        ax1.plot(t, eta_wall)
        ax1.axvline(start, color="grey", ls=":")
        ax1.set_ylabel("η_wall")
        ax2.plot(ts, end_to_end)
        ax2.set_ylabel("⟨|X(L) − X(0)|⟩ / L")
        ax2.set_xlabel("t γ̇")
        fig.tight_layout()
        fig.savefig(a.plot, dpi=120)


if __name__ == "__main__":
    main()
