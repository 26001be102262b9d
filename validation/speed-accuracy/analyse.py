"""The speed-accuracy table of issue 26 from a `cosim sweep` of campaign.toml.

    python3 validation/speed-accuracy/analyse.py OUT [COSIM]

For every case of OUT that completed, `cosim report` (COSIM, default target/release/cosim) of
its record over t = T_FROM ... T_END gives eta_wall, the filament part of eta and N1 with the
standard error of 10 batch means; the cost is the step's wall time (mean over the run, from the
report) and the wall seconds per strain unit. A failed case keeps its cause. Writes, beside
this script: results.csv (one row a case, committed as cases complete; a case OUT has not run keeps its
committed row, so OUT may hold the remaining cases only), table.md (each kind of
case against dt, the differences to the dt/2 run, the chosen dt) and chart.png (the relative
difference of eta_wall to the dt/2 run against the wall seconds per strain unit).
"""
import csv
import json
import pathlib
import subprocess
import sys

import make_campaign as mc

HERE = pathlib.Path(__file__).resolve().parent
OUT = pathlib.Path(sys.argv[1])
COSIM = sys.argv[2] if len(sys.argv) > 2 else str(HERE.parents[1] / "target/release/cosim")
TOLERANCE = 0.01  # eta_wall and the filament share within 1 % of the dt/2 run
MARGIN = 2.0  # the chosen dt at least this far below the first failure

COLUMNS = ["case", "rule", "reynolds", "bending_tilde", "volume_fraction", "dt", "status",
           "eta_wall", "eta_wall_err", "eta_filaments", "eta_filaments_err", "filament_share",
           "n1", "n1_err", "max_inextensibility", "mean_iterations", "step_ms",
           "wall_s_per_strain", "cause"]


def window_report(case_dir):
    """The report over the window of a one-segment case (None if it has several)."""
    segments = json.loads((case_dir / "segments.json").read_text())
    if len(segments) != 1:
        return None, f"{len(segments)} segments: join them with the sweep's report first"
    rec = case_dir / segments[0]["dir"] / "run.mcap"
    out = case_dir / "window"
    subprocess.run([COSIM, "report", str(rec), "--out", str(out), "--from", str(mc.T_FROM)],
                   check=True, capture_output=True)
    return json.loads((out / "report.json").read_text()), None


def rows():
    sweep = {r["case"]: r for r in csv.DictReader(open(OUT / "results.csv"))}
    for rule, (re, bt, phi), dt in ((r, c, d) for c in mc.CORNERS for r in mc.RULES
                                    for d in mc.DTS):
        name = mc.name(rule, re, bt, phi, dt)
        row = {"case": name, "rule": rule, "reynolds": re, "bending_tilde": bt,
               "volume_fraction": phi, "dt": dt}
        r = sweep.get(name)
        if r is None or r["status"] in ("", "pending", "running"):
            row["status"] = "not run"
            yield row
            continue
        if r["status"] != "completed":
            cause = r["status"].removeprefix("failed: ")
            # A case stopped for over the step timeout (60 s) by a benchmark's pause of the
            # sweep is declared hung: it says nothing of the method and is run again.
            row["status"] = "to rerun" if "no answer within" in cause else "failed"
            row["cause"] = cause
            yield row
            continue
        rep, why = window_report(OUT / name)
        if rep is None:
            row.update(status="completed", cause=why)
            yield row
            continue
        a = rep["averages"]
        m = lambda k: a[k]["mean"]
        e = lambda k: a[k]["stderr"]
        row.update(
            status="completed",
            eta_wall=m("eta_wall"), eta_wall_err=e("eta_wall"),
            eta_filaments=m("eta_filaments"), eta_filaments_err=e("eta_filaments"),
            filament_share=m("eta_filaments") / m("eta_wall"),
            n1=m("n1"), n1_err=e("n1"),
            max_inextensibility=a["filaments.max_inextensibility_error"]["mean"],
            mean_iterations=float(r["mean_iterations"]),
            step_ms=1e3 * float(r["wall_seconds"]) / (mc.T_END / dt),
            wall_s_per_strain=float(r["wall_seconds"]) / mc.T_END,
        )
        yield row


def committed():
    """The rows of the committed results.csv, by case, as numbers where they are numbers."""
    path = HERE / "results.csv"
    if not path.exists():
        return {}
    def value(v):
        try:
            return float(v)
        except ValueError:
            return v
    return {r["case"]: {k: value(v) for k, v in r.items() if v != ""}
            for r in csv.DictReader(open(path))}


def main():
    # A case OUT has not run keeps its committed row (a study resumed on another machine).
    kept = committed()
    table = [kept.get(r["case"], r) if r["status"] == "not run" else r for r in rows()]
    with open(HERE / "results.csv", "w", newline="") as f:
        w = csv.DictWriter(f, COLUMNS)
        w.writeheader()
        for r in table:
            w.writerow({k: r.get(k, "") for k in COLUMNS})
    by = {}
    for r in table:
        by.setdefault((r["rule"], r["reynolds"], r["bending_tilde"], r["volume_fraction"]),
                      {})[r["dt"]] = r
    lines = ["| rule | Re | B̃ | φ | Δt | η_wall | Δη vs Δt/2 | share | Δshare vs Δt/2 | N1 | "
             "iterations | ms a step | wall s a strain unit | |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    choice = ["| rule | Re | B̃ | φ | first failure | largest Δt within 1 % of Δt/2 and 2× below "
              "the failure | wall s a strain unit there | cheapest such Δt (wall s a strain unit) |",
              "|---|---|---|---|---|---|---|---|"]
    points = []
    for kind, runs in by.items():
        failed = [dt for dt, r in runs.items() if r["status"] == "failed"]
        first = min(failed) if failed else None
        best = None
        admissible = []
        for dt in sorted(runs):
            r = runs[dt]
            half = runs.get(dt / 2)
            de = ds = None
            if r["status"] == "completed" and "eta_wall" in r and half and "eta_wall" in half:
                de = r["eta_wall"] / half["eta_wall"] - 1
                ds = r["filament_share"] / half["filament_share"] - 1
                points.append((kind, r["wall_s_per_strain"], abs(de)))
                ok = abs(de) <= TOLERANCE and abs(ds) <= TOLERANCE
                below = first is None or dt * MARGIN <= first
                if ok and below and all(runs[d]["status"] == "completed" for d in runs if d < dt):
                    best = dt
                    admissible.append(dt)
            f = lambda v, p=4: "" if v is None else f"{v:.{p}f}"
            if r["status"] == "completed" and "eta_wall" in r:
                lines.append(
                    f"| {kind[0]} | {kind[1]:g} | {kind[2]:g} | {kind[3]:g} | {dt:g} | "
                    f"{r['eta_wall']:.4f} ± {r['eta_wall_err']:.4f} | "
                    f"{'' if de is None else f'{100 * de:+.2f} %'} | {r['filament_share']:.4f} | "
                    f"{'' if ds is None else f'{100 * ds:+.2f} %'} | {r['n1']:.3f} ± {r['n1_err']:.3f} | "
                    f"{r['mean_iterations']:.2f} | {r['step_ms']:.1f} | {r['wall_s_per_strain']:.1f} | |")
            else:
                lines.append(f"| {kind[0]} | {kind[1]:g} | {kind[2]:g} | {kind[3]:g} | {dt:g} | "
                             f"| | | | | | | | {r['status']}: {r.get('cause', '')} |")
        done = all(r["status"] in ("completed", "failed") for r in runs.values())
        cost = runs[best]["wall_s_per_strain"] if best else None
        # The iterations a step grow with dt (the grid rule's most): a smaller admissible dt
        # can cost less a strain unit. The costs are of a loaded machine (good to ~1.5x).
        cheap = min(admissible, key=lambda d: runs[d]["wall_s_per_strain"], default=None)
        cheap_text = "" if cheap is None else f"{cheap:g} ({runs[cheap]['wall_s_per_strain']:.1f})"
        choice.append(
            f"| {kind[0]} | {kind[1]:g} | {kind[2]:g} | {kind[3]:g} | "
            f"{'none' if first is None else f'{first:g}'} | "
            f"{(f'{best:g}' if best else 'none') + ('' if done else ' (cases remain)')} | "
            f"{'' if cost is None else f'{cost:.1f}'} | "
            f"{cheap_text} |")
    (HERE / "table.md").write_text("\n".join(lines) + "\n\n" + "\n".join(choice) + "\n")
    print("\n".join(choice))
    chart(points)


def chart(points):
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib missing: no chart")
        return
    fig, ax = plt.subplots(figsize=(7, 5))
    kinds = sorted({p[0] for p in points})
    for k in kinds:
        xs = [p[1] for p in points if p[0] == k]
        ys = [max(p[2], 1e-6) for p in points if p[0] == k]
        ax.loglog(xs, ys, "o-", label=f"{k[0]} Re {k[1]:g} B̃ {k[2]:g} φ {k[3]:g}")
    ax.axhline(TOLERANCE, color="k", lw=0.8, ls="--")
    ax.set_xlabel("wall seconds per strain unit (one core a node, two cases at once)")
    ax.set_ylabel("|η_wall(Δt) / η_wall(Δt/2) − 1| over t = 2 … 6")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(HERE / "chart.png", dpi=120)


main()
