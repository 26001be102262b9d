"""Largest stable Δt of the coupled scheme: one filament of L = 1 (17 nodes, d = Δx = 1/16,
ghosts at d/2) in plane Couette flow (2 × 2 × 2 L, 32³ cells, γ̇ = 1), started at 30° in the
shear plane, for the paper's rigid (B̃ = 0.5) and flexible (B̃ = 0.005) filaments at Re = 0.1
and 10, B = B̃ / (π/4 r_p² Re). Δt doubles from 1/1024 until a run to t = 2 fails (a non-finite
or refused state) or ends with an inextensibility error above 1 % (the scheme has lost the
constraint); the largest Δt that passes is reported (runs last to t = 2 and at least 50
steps).

    cargo build --release --workspace
    python3 validation/stability/coupled_dt.py [OUT]     # OUT default: out/stability
"""
import json
import math
import pathlib
import subprocess
import sys

OUT = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else "out/stability")
COSIM = pathlib.Path(__file__).resolve().parents[2] / "target/release/cosim"
R_P = 1.0 / 16.0


def scene(name, re, bending, dt):
    # To t = 2, and at least 50 steps.
    steps = max(int(round(2.0 / dt)), 50)
    e = (math.cos(math.radians(30)), math.sin(math.radians(30)))
    start = (1.0 - 0.5 * e[0], 1.0 - 0.5 * e[1], 1.0)
    return f"""[run]
name = "{name}"
steps = {steps}
dt = {dt}

[fluid]
cells = [32, 32, 32]
size = [2.0, 2.0, 2.0]
reynolds = {re}
shear_rate = 1.0
initial = "couette"

[filaments]
model = "neutrally-buoyant"
nodes = 17
length = 1.0
bending = {bending}
diameter = 0.0625
ghost_radius = 0.5

[[filaments.placement]]
start = [{start[0]:.7f}, {start[1]:.7f}, {start[2]:.7f}]
direction = [{e[0]:.7f}, {e[1]:.7f}, 0.0]

[record]
interval = {max(1, steps // 20)}
"""


def stable(name, re, bending, dt):
    name = name.replace(".", "p")
    d = OUT / name
    d.mkdir(parents=True, exist_ok=True)
    path = d / "scene.toml"
    path.write_text(scene(name, re, bending, dt))
    p = subprocess.run(
        [str(COSIM), "run", str(path), "--out", str(d / "run"), "--no-record"],
        capture_output=True,
        text=True,
    )
    summary = d / "run" / "summary.json"
    if p.returncode != 0 or not summary.exists():
        return False, (p.stderr.strip().splitlines() or ["failed"])[-1]
    s = json.loads(summary.read_text())
    strain = s["last_step"]["filaments"]["max_inextensibility_error"]
    if s["status"] != "completed" or not (strain < 1e-2):
        return False, f"status {s['status']}, strain {strain:.2e}"
    return True, f"strain {strain:.2e}"


def main():
    print("largest stable Δt of the coupled scheme (one filament, 32³ on 2³, to t = 2 and ≥ 50 steps)")
    print(f"{'B̃':>6} {'Re':>5} {'B':>10} {'largest stable Δt':>18}  first failure")
    for bt in (0.5, 0.005):
        for re in (0.1, 10.0):
            b = bt / (math.pi / 4 * R_P**2 * re)
            dt, last_ok, why = 1.0 / 1024, None, ""
            while dt <= 0.5:
                ok, why = stable(f"bt{bt}-re{re}-dt{dt:g}", re, b, dt)
                if not ok:
                    break
                last_ok = dt
                dt *= 2
            first_bad = f"Δt = {dt:g}: {why}" if dt <= 0.5 else "none up to 1/2"
            shown = f"{last_ok:g}" if last_ok else "< 1/1024"
            print(f"{bt:>6} {re:>5} {b:>10.4g} {shown:>18}  {first_bad}")


if __name__ == "__main__":
    main()
