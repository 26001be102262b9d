"""The paper's first results figure: the relative viscosity of rigid-fibre suspensions against φ
(issue 15). The reduced suspension of scenes/suspension-reduced.toml (2.5 × 3 × 2.5 L, the
paper's Δx = L/16, 17 nodes, d = L/16, ghosts at d/2, random non-overlapping placement, seed 1)
at the paper's Re = 0.1 and B̃ = π/4 r_p² Re B = 0.5 (B = 1629.7), with the `nominal`
thickness rule (validation/thickness), implicit coupling, Δt = 2e-3, to t = T_END (20); η_wall and
η_stress = 1 + η_filaments + η_reynolds averaged over t ≥ T_FROM (5) (`cosim report`, errors the
standard error of 10 batch means), with and without the lubrication correction (the Morse
repulsion stays on in both, as the scene has it).

    cargo build --release --workspace
    python3 validation/rigid-suspension/run.py OUT [CASES] [T_END] [T_FROM] [BOX]
    # CASES: comma-separated φ:lub|nolub (default the 8 of the figure, in the order that shows
    # the most first); a case whose run completed is not run again (its report is redone);
    # BOX: "reduced" (default) or "wide" (3.75 × 3 × 3.75 L: the box check)
    # appends one row per case to OUT/results.csv; DT (environment) sets Δt (default 2e-3),
    # REPULSION the Morse strength (default the scene's 0.1), IMPLEMENTATION the filament
    # model (default the scene's, flexible; "rigid": rigid-fibre-node), RE and BENDING the
    # Reynolds number and B (default 0.1 and 1629.7, B̃ = 0.5)
"""
import json
import os
import pathlib
import re
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parents[2]
COSIM = ROOT / "target/release/cosim"
DT = float(os.environ.get("DT", "2e-3"))
RE = float(os.environ.get("RE", "0.1"))
# B̃ = π/4 r_p² Re B = 0.5 at Re 0.1 by default.
BENDING = float(os.environ.get("BENDING", "1629.7"))
DEFAULT = "0.053:lub,0.053:nolub,0.106:lub,0.0265:lub,0.106:nolub,0.0795:lub,0.0265:nolub,0.0795:nolub"


def scene(phi, lubrication, t_end, box):
    text = (ROOT / "scenes/suspension-reduced.toml").read_text()
    steps = int(round(t_end / DT))
    subs = [
        (r"(?m)^name = .*$", f'name = "rigid-{str(phi).replace(".", "p")}-{"lub" if lubrication else "nolub"}"'),
        (r"(?m)^steps = .*$", f"steps = {steps}"),
        (r"(?m)^dt = .*$", f"dt = {DT!r}"),
        (r"(?m)^reynolds = .*$", f"reynolds = {RE!r}"),
        (r"(?m)^bending = .*$", f"bending = {BENDING!r}"),
        (r"(?m)^ghost_radius = 0.5$", 'ghost_radius = 0.5\nthickness = "nominal"'),
        (r"(?m)^volume_fraction = .*$", f"volume_fraction = {phi!r}"),
        (r"(?m)^interval = .*$", "interval = 50"),
        (r"(?m)^\[filaments.interactions\]$",
         f"[filaments.interactions]\nlubrication = {'true' if lubrication else 'false'}"),
    ]
    if os.environ.get("IMPLEMENTATION"):
        model = os.environ["IMPLEMENTATION"]
        subs.append((r"(?m)^\[filaments\]$", f'[filaments]\nimplementation = "{model}"'))
        subs[0] = (subs[0][0], subs[0][1][:-1] + f'-{model}"')
    if os.environ.get("REPULSION"):
        subs.append((r"(?m)^repulsion_strength = .*$",
                     f"repulsion_strength = {float(os.environ['REPULSION'])!r}"))
    if box == "wide":
        subs += [
            (r"(?m)^cells = .*$", "cells = [60, 48, 60]"),
            (r"(?m)^size = .*$", "size = [3.75, 3.0, 3.75]"),
        ]
    for pattern, value in subs:
        text, n = re.subn(pattern, value, text)
        if n != 1:
            raise SystemExit(f"the base scene has no unique match for {pattern}")
    return text


def main():
    out = pathlib.Path(sys.argv[1])
    cases = (sys.argv[2] if len(sys.argv) > 2 and sys.argv[2] else DEFAULT).split(",")
    t_end = float(sys.argv[3]) if len(sys.argv) > 3 else 20.0
    t_from = float(sys.argv[4]) if len(sys.argv) > 4 else 5.0
    box = sys.argv[5] if len(sys.argv) > 5 else "reduced"
    out.mkdir(parents=True, exist_ok=True)
    table = out / "results.csv"
    if not table.exists():
        table.write_text("phi,lubrication,box,t_end,t_from,eta_wall,eta_wall_err,eta_stress,"
                         "eta_stress_err,n1,n1_err,orientation_deg,mean_iterations,wall_s,dt\n")
    for case in cases:
        phi_text, lub = case.split(":")
        phi, lubrication = float(phi_text), lub == "lub"
        d = out / f"{box}-{phi_text}-{lub}"
        d.mkdir(parents=True, exist_ok=True)
        (d / "scene.toml").write_text(scene(phi, lubrication, t_end, box))
        summary = d / "run/summary.json"
        done = summary.exists() and json.loads(summary.read_text())["status"] == "completed"
        if not done:
            p = subprocess.run(
                [str(COSIM), "run", str(d / "scene.toml"), "--out", str(d / "run"),
                 "--overwrite", "--quiet"],
                capture_output=True, text=True,
            )
            if p.returncode != 0:
                print(f"{case}: failed: {p.stderr.strip()}", flush=True)
                continue
        subprocess.run(
            [str(COSIM), "report", str(d / "run/run.mcap"), "--out", str(d / "report"),
             "--from", str(t_from)],
            check=True, capture_output=True,
        )
        r = json.loads((d / "report/report.json").read_text())["averages"]
        s = json.loads(summary.read_text())

        def mean(k):
            return r[k]["mean"], r[k]["stderr"] if r[k]["stderr"] is not None else float("nan")

        row = [phi, lub, box, t_end, t_from, *mean("eta_wall"), *mean("eta_stress"),
               *mean("n1"), r["filaments.mean_orientation_deg"]["mean"],
               s["coupling"]["mean_iterations"], s["wall_seconds"], DT]
        with table.open("a") as f:
            f.write(",".join(f"{x:.6g}" if isinstance(x, float) else str(x) for x in row) + "\n")
        print(f"{case} ({box}): η_wall = {row[5]:.4f} ± {row[6]:.4f}, η_stress = {row[7]:.4f} ± "
              f"{row[8]:.4f}, N1 = {row[9]:.4f}, {row[12]:.2f} it/step, {row[13]:.0f} s",
              flush=True)


if __name__ == "__main__":
    main()
