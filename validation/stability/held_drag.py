"""The drag on a filament held still against Δt: a stiff filament (B = 150, 17 nodes, L = 1,
d = Δx = 1/16, ghosts at Δx/2) clamped at its lower end at (1, 0.5, 1) and standing along y
in a uniform stream of 0.3 (the channel's frame moves with its walls, no shear: scene field
`frame_velocity`), 32³ cells on 2 × 2 × 2 L, Re = 1. The total force the fluid exerts on it,
`fluid_force_x`, at t = 0.5, for Δt = 1e-3, 2.5e-4, 6.25e-5. A converged coupling would give
one drag; the paper's one-shot direct forcing is a penalty whose stiffness grows as 1/Δt.

    cargo build --release --workspace
    python3 validation/stability/held_drag.py [OUT [DTS]]  # OUT default: out/held-drag
    # DTS: comma-separated (default 1e-3,2.5e-4,6.25e-5); COUPLING=implicit (environment) runs
    # the implicit coupling, default explicit; the last columns are the mean coupling
    # iterations per step and the run's wall seconds
"""
import json
import os
import pathlib
import sys

from series import at, run_series

OUT = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else "out/held-drag")
DTS = (
    [float(t) for t in sys.argv[2].split(",")]
    if len(sys.argv) > 2
    else [1e-3, 2.5e-4, 6.25e-5]
)
T_END = 0.5
COUPLING = os.environ.get("COUPLING", "explicit")


def scene(name, dt):
    steps = int(round(T_END / dt))
    return f"""[run]
name = "{name}"
steps = {steps}
dt = {dt!r}

[fluid]
cells = [32, 32, 32]
size = [2.0, 2.0, 2.0]
reynolds = 1.0
shear_rate = 0.0
frame_velocity = [0.3, 0.0]
initial = "couette"

[filaments]
model = "neutrally-buoyant"
nodes = 17
length = 1.0
bending = 150.0
ends = ["clamped", "free"]
diameter = 0.0625
ghost_radius = 0.5

[[filaments.placement]]
start = [1.0, 0.5, 1.0]
direction = [0.0, 1.0, 0.0]

[record]
interval = {steps // 10}

[coupling]
scheme = "{COUPLING}"
"""


def run(dt):
    name = f"dt{dt:.6g}".replace(".", "p").replace("-0", "-m0")
    rows = run_series(OUT / name, scene(name, dt), f"Δt = {dt}")
    summary = json.loads((OUT / name / "run/summary.json").read_text())
    iterations = summary.get("coupling", {}).get("mean_iterations", 1.0)
    return float(at(rows, T_END)["filaments.fluid_force_x"]), iterations, summary["wall_seconds"]


def main():
    print(
        "a clamped filament across a uniform stream of 0.3 (32³ on 2³, Re = 1), "
        f"{COUPLING} coupling: drag at t = 0.5"
    )
    print(f"{'Δt':>10} {'fluid_force_x':>14} {'iterations':>10} {'wall s':>8}")
    for dt in DTS:
        drag, iterations, wall = run(dt)
        print(f"{dt:>10.4g} {drag:>14.4e} {iterations:>10.2f} {wall:>8.2f}", flush=True)


if __name__ == "__main__":
    main()
