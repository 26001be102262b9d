"""Accuracy of the coupled step against Δt: the stresslet of one filament that resists the
strain. A filament of L = 1 (17 nodes, d = Δx = 1/16, ghosts at r_g Δx) in plane Couette flow
(2 × 2 × 2 L, 32³ cells, Re = 1, γ̇ = 1), started straight at 45° in the shear plane (the
extensional axis), B = 6.52 (B̃ = 0.02, the suspension's); the filament stress Σ^f_xy at
t = 0.05 and 0.5 for Δt halving from 4e-3. The direct forcing F = (U − U_ib)/Δt spread with
the weight (π/4) d² per length (the paper's eqs. for F and f) is a penalty of stiffness
(π/4) d² / Δt per unit slip, so the force it transmits depends on Δt until that stiffness is
large against the fluid's resistance.

    cargo build --release --workspace
    python3 validation/stability/stresslet_dt.py [OUT [GHOSTS [DIAMETER [DTS]]]]
    # OUT default: out/stresslet-dt; GHOSTS: ghost radii in Δx, comma-separated (default 0.5);
    # DIAMETER: d (default 0.0625 = Δx); DTS: the Δt, comma-separated (default 4e-3 / 2^k,
    # k = 0 … 9); the ratio column compares each Δt with the one before it in the list
    # COUPLING=implicit (environment) runs the implicit coupling ([coupling] scheme), default
    # explicit; THICKNESS=nominal the nominal thickness rule (default grid); IMPLEMENTATION=rigid
    # the rigid-fibre model (default flexible); the last columns
    # are the mean coupling iterations per step and the run's wall seconds
"""
import json
import os
import pathlib
import sys

from series import at, run_series

OUT = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else "out/stresslet-dt")
GHOSTS = [float(g) for g in (sys.argv[2] if len(sys.argv) > 2 else "0.5").split(",")]
DIAMETER = float(sys.argv[3]) if len(sys.argv) > 3 else 0.0625
DTS = (
    [float(t) for t in sys.argv[4].split(",")]
    if len(sys.argv) > 4
    else [4e-3 / 2**k for k in range(10)]
)
T_END = 0.5
COUPLING = os.environ.get("COUPLING", "explicit")
TOLERANCE = os.environ.get("TOLERANCE")
THICKNESS = os.environ.get("THICKNESS", "grid")
IMPLEMENTATION = os.environ.get("IMPLEMENTATION", "flexible")


def scene(name, dt, ghost):
    steps = int(round(T_END / dt))
    return f"""[run]
name = "{name}"
steps = {steps}
dt = {dt!r}

[fluid]
cells = [32, 32, 32]
size = [2.0, 2.0, 2.0]
reynolds = 1.0
shear_rate = 1.0
initial = "couette"

[filaments]
implementation = "{IMPLEMENTATION}"
model = "neutrally-buoyant"
nodes = 17
length = 1.0
bending = 6.52
diameter = {DIAMETER!r}
ghost_radius = {ghost}
thickness = "{THICKNESS}"

[[filaments.placement]]
start = [0.6464466, 0.6464466, 1.0]
direction = [1.0, 1.0, 0.0]

[record]
interval = {steps // 10}

[coupling]
scheme = "{COUPLING}"
""" + (f"tolerance = {float(TOLERANCE)!r}\n" if TOLERANCE else "")


def run(dt, ghost):
    name = f"g{ghost:g}-dt{dt:.6g}".replace(".", "p").replace("-0", "-m0")
    rows = run_series(OUT / name, scene(name, dt, ghost), f"Δt = {dt}")
    sxy = lambda r: float(r["filaments.filament_stress_xy"])
    end = at(rows, T_END)
    summary = json.loads((OUT / name / "run/summary.json").read_text())
    iterations = summary.get("coupling", {}).get("mean_iterations", 1.0)
    return (
        sxy(at(rows, 0.05)),
        sxy(end),
        float(end["filaments.max_inextensibility_error"]),
        iterations,
        summary["wall_seconds"],
    )


def main():
    print(
        f"one filament at 45° in shear (32³ on 2³, Re = 1, B̃ = 0.02, d = {DIAMETER:g}), "
        f"{COUPLING} coupling: Σ^f_xy against Δt"
    )
    for ghost in GHOSTS:
        print(f"ghosts at {ghost:g} Δx")
        print(
            f"{'Δt':>10} {'Σxy(0.05)':>11} {'Σxy(0.5)':>11} {'ratio to Δt×2':>13} "
            f"{'max strain':>10} {'iterations':>10} {'wall s':>8}"
        )
        previous = None
        for dt in DTS:
            s1, s2, strain, iterations, wall = run(dt, ghost)
            ratio = f"{s2 / previous:13.3f}" if previous else f"{'':13}"
            print(
                f"{dt:>10.4g} {s1:>11.4e} {s2:>11.4e} {ratio} {strain:>10.2e} "
                f"{iterations:>10.2f} {wall:>8.2f}",
                flush=True,
            )
            previous = s2


if __name__ == "__main__":
    main()
