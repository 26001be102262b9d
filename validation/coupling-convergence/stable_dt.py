"""The largest stable Δt with the implicit coupling for one filament at 45° in Couette flow (32³
on 2³, L = 1, d = Δx, ghosts at Δx/2) at Re = 0.1 and 10, B̃ = 0.5 (rigid) and 0.005
(flexible), B = B̃ / ((π/4) d² Re): each Δt runs to t = 1; stable = completes, every step
converged, inextensibility error below 1 %.

    python3 validation/coupling-convergence/stable_dt.py OUT [DTS]   # DTS default 4e-3 … 6.4e-2
    IMPLEMENTATION=rigid python3 validation/coupling-convergence/stable_dt.py OUT [DTS]
    # the rigid fibre model (validation/rigid): B̃ 0.5 only, its bending does not enter
"""
import os
import json
import math
import pathlib
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parents[2]
COSIM = ROOT / "target/release/cosim"
OUT = pathlib.Path(sys.argv[1])
DTS = [float(t) for t in (sys.argv[2] if len(sys.argv) > 2 else "4e-3,8e-3,1.6e-2,3.2e-2,6.4e-2").split(",")]
D = 0.0625
MODEL = os.environ.get("IMPLEMENTATION", "")
IMPLEMENTATION = f'implementation = "{MODEL}"\n' if MODEL else ""


def scene(name, dt, re, bt):
    b = bt / (math.pi / 4 * D * D * re)
    return f"""[run]
name = "{name}"
steps = {int(round(1.0 / dt))}
dt = {dt!r}
[fluid]
cells = [32, 32, 32]
size = [2.0, 2.0, 2.0]
reynolds = {re!r}
shear_rate = 1.0
initial = "couette"
[filaments]
{IMPLEMENTATION}model = "neutrally-buoyant"
nodes = 17
length = 1.0
bending = {b!r}
diameter = {D!r}
ghost_radius = 0.5
[[filaments.placement]]
start = [0.6464466, 0.6464466, 1.0]
direction = [1.0, 1.0, 0.0]
[record]
interval = 1000000
"""


def main():
    print(f"{'Re':>5} {'B̃':>6} {'Δt':>8} {'result':<60}")
    for re in [0.1, 10.0]:
        for bt in [0.5] if MODEL == "rigid" else [0.5, 0.005]:
            for dt in DTS:
                name = f"{MODEL or 'flexible'}-re{re:g}-b{bt:g}-dt{dt:g}".replace(".", "p")
                d = OUT / name
                d.mkdir(parents=True, exist_ok=True)
                (d / "scene.toml").write_text(scene(name, dt, re, bt))
                p = subprocess.run(
                    [str(COSIM), "run", str(d / "scene.toml"), "--out", str(d / "run"), "--overwrite", "--quiet"],
                    capture_output=True, text=True,
                )
                if p.returncode != 0:
                    why = p.stderr.strip().splitlines()[-1][:120] if p.stderr.strip() else f"exit {p.returncode}"
                    print(f"{re:>5g} {bt:>6g} {dt:>8g} unstable: {why}", flush=True)
                    continue
                s = json.loads((d / "run/summary.json").read_text())
                strain = s["last_step"]["filaments"]["max_inextensibility_error"]
                c = s["coupling"]
                ok = strain < 0.01 and c["unconverged_steps"] == 0
                print(
                    f"{re:>5g} {bt:>6g} {dt:>8g} {'stable' if ok else 'unstable'}: strain {strain:.1e}, "
                    f"iterations {c['mean_iterations']:.2f} (max {c['max_iterations']})",
                    flush=True,
                )


if __name__ == "__main__":
    main()
