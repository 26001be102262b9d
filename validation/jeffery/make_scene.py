"""Write the Jeffery scene for aspect ratio R = L/d (issue 15): one rigid filament (B = 150, the
paper's), neutrally buoyant, Re = 0.1, γ̇ = 1, started straight at 30° in the shear plane, with
the `nominal` thickness rule (validation/thickness), implicit coupling at tolerance 1e-4 (the
aligned state's torque is small: see validation/thickness/README.md).

Grid and box by the rule: d = Δx = 1/16 (the grid density the rule is calibrated at, and the
paper's), Δs = Δx (R + 1 nodes, L = R/16), a cubic box of side 2.5 L rounded to whole cells
(walls 1.25 L from the filament's centre; the period moved by 1e-5 between 3 and 9 L at
L/d = 8 in validation/jeffery), Δt = 0.005, run for 1.25 Cox periods (two flips).

    python3 validation/jeffery/make_scene.py R OUT.toml [DT]
    target/release/cosim run OUT.toml --out out/jeffery-R
    python3 validation/jeffery/analyse.py out/jeffery-R/run.mcap
"""
import math
import sys

DX = 1.0 / 16.0


def cox_period(r):
    re = 1.24 * r / math.sqrt(math.log(r))
    return 2 * math.pi * (re + 1 / re)


def scene(r, dt):
    if r < 4:
        raise SystemExit(f"R = {r}: the rule is validated for L/d between 8 and 24; R ≥ 4 needed")
    length = r * DX
    nodes = int(round(r)) + 1
    if abs((nodes - 1) - r) > 1e-9:
        raise SystemExit(f"R = {r}: must be a whole number (Δs = Δx = d, R + 1 nodes)")
    cells = int(math.ceil(2.5 * r))
    box = cells * DX
    steps = int(math.ceil(1.25 * cox_period(r) / dt))
    c = box / 2
    phi = math.radians(30.0)
    start = [c - 0.5 * length * math.cos(phi), c - 0.5 * length * math.sin(phi), c]
    direction = [math.cos(phi), math.sin(phi), 0.0]
    return f"""# Jeffery orbit at L/d = {r}: validation/jeffery/make_scene.py {r}
[run]
name = "jeffery-nominal-{r}"
steps = {steps}
dt = {dt!r}

[fluid]
cells = [{cells}, {cells}, {cells}]
size = [{box!r}, {box!r}, {box!r}]
reynolds = 0.1
shear_rate = 1.0
initial = "couette"

[filaments]
model = "neutrally-buoyant"
nodes = {nodes}
length = {length!r}
bending = 150.0
diameter = {DX!r}
ghost_radius = 0.5
thickness = "nominal"

[[filaments.placement]]
start = [{start[0]:.9f}, {start[1]:.9f}, {start[2]:.9f}]
direction = [{direction[0]:.9f}, {direction[1]:.9f}, 0.0]

[record]
interval = 20

[coupling]
tolerance = 1e-4
on_divergence = "continue"
"""


def main():
    if len(sys.argv) < 3:
        raise SystemExit(__doc__)
    r = float(sys.argv[1])
    dt = float(sys.argv[3]) if len(sys.argv) > 3 else 0.005
    text = scene(int(r) if r == int(r) else r, dt)
    with open(sys.argv[2], "w") as f:
        f.write(text)
    print(f"wrote {sys.argv[2]}: L/d = {r}, Cox's T γ̇ = {cox_period(r):.2f}")


if __name__ == "__main__":
    main()
