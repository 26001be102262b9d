"""The hydrodynamics of the model's filament against slender-cylinder theory (issue 15).

A straight rod of L/d = p (d = 1/16, L = p d; Δx = d, or d/CELLS_PER_D; Δs = Δx), clamped at
one end (the other free) and stiff (B = 1e7: the cantilever's elastic relaxation
ξL⁴/(12.4 B w), w = (π/4)d², stays below 1e-3), held in a cubic box of side k L at Re = 0.01
until the force is steady (t = 0.15 + 1.5 Re (k L)²). Five experiments:

- perp: the rod along z in a uniform stream U along x (the walls move with it):
  ξ⊥ = F_x / (μ U), against Tirado's f⊥ / μ = 4πL / (ln p + 0.839 + 0.185/p + 0.233/p²);
- axial: the rod along x in the same stream: ξ∥ = F_x / (μ U), against 2πL / (ln p − 0.207
  + 0.980/p − 0.133/p²);
- rot: the rod along y (the gradient) at the centre of a Couette flow of shear rate γ̇: the
  torque on a held body of revolution is f_rot (Ω + λ p × E·p) = f_rot γ̇ r²/(r² + 1) with
  r the equivalent aspect ratio (Bretherton; Cox's r_e is used for the factor, 2 % at p = 8);
  T_z = S_yx − S_xy with S_ij = Σ f_i r_j the filament's first moment (S_yx ≈ 0 on the axis);
  against πL³ / (3 (ln p − 0.662 + 0.917/p − 0.050/p²)) (Tirado, Martínez & García de la
  Torre, J. Chem. Phys. 81, 2047, 1984);
- align: the rod along x (the flow) at the centre of the Couette flow: T_z = S_yx − S_xy =
  −f_rot γ̇/(r² + 1), so that T_rot/T_align = −r²: the equivalent aspect ratio r_e of the
  aligned state's rotation rate −γ̇/(r_e² + 1), against Cox's r_e = 1.24 p/√ln p;
- stresslet: the rod at 45° in the shear plane, along the extensional axis (E_pp = γ̇/2):
  S_pp = S_xx + S_yy (the perpendicular forces of a line give nothing on the diagonal's trace),
  against Batchelor's slender cylinder in pure straining, S = (4π μ l³ E / 3 ln(2l/b))
  [(1 + 0.64ε)/(1 − 1.5ε) + 1.659ε²], ε = 1/ln(2l/b), l = L/2, b = d/2.

The periodic images and the walls (which hold the stream) change every figure with the box:
ξ(k) = ξ∞ + a/k + b/k² is fitted through the boxes (exact through three) and ξ∞ reported,
with its distance from the largest box (measured: the 1/k² term dominates, the walls'
deficit of the mean stream and the images' O(L/box) largely cancel).
Every figure is also given as the effective diameter: the d at which the formula gives the
measured value.

    cargo build --release --workspace
    python3 validation/thickness/friction.py OUT CASES [KS] [EXTRA]
    # CASES: comma-separated kind:p, e.g. perp:16,axial:16,rot:16,stresslet:16
    # KS: comma-separated box sides in L (default 2,3,4); EXTRA: TOML lines added to the
    # [filaments] table (e.g. a thickness model); environment DT (default 2e-3), TOLERANCE
    # (the coupling's, default 1e-4)
"""
import json
import math
import os
import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "stability"))
from series import run_series  # noqa: E402

# The diameter, and the grid spacing: d = Δx unless CELLS_PER_D (environment) refines the grid
# at fixed d (the nominal rule then needs its constants given explicitly, EXTRA
# `thickness_constants = [...]`: it is calibrated at d = Δx only).
D = 1.0 / 16.0
DX = D / float(os.environ.get("CELLS_PER_D", "1"))
RE = 0.01
MU = 1.0 / RE
U = 0.01
SHEAR = 0.01
# The coupling's tolerance: the aligned torque is a small difference of large forces, and a
# slip error of 1e-3 of the wall speed is 7 % of the ghosts' velocity γ̇ r_g at k = 4. The
# impulsive start's first steps may stall just above it: they are committed (`continue`) and
# counted (the column "unconv."), the steady state is converged.
TOLERANCE = float(os.environ.get("TOLERANCE", "1e-4"))


def tirado(kind, p):
    if kind == "perp":
        return 4 * math.pi * p * D / (math.log(p) + 0.839 + 0.185 / p + 0.233 / p**2)
    if kind == "axial":
        return 2 * math.pi * p * D / (math.log(p) - 0.207 + 0.980 / p - 0.133 / p**2)
    if kind == "rot":
        L = p * D
        return math.pi * L**3 / (3 * (math.log(p) - 0.662 + 0.917 / p - 0.050 / p**2))
    if kind == "align":
        cox = 1.24 * p / math.sqrt(math.log(p))
        return -tirado("rot", p) / (cox * cox + 1)
    if kind == "stresslet":
        l, b = p * D / 2, D / 2
        e = 1 / math.log(2 * l / b)
        return 4 * math.pi * l**3 * (SHEAR / 2) * e / 3 * ((1 + 0.64 * e) / (1 - 1.5 * e) + 1.659 * e * e)
    raise SystemExit(f"unknown kind {kind!r}: perp, axial, rot, align or stresslet")


def formula(kind, p, d):
    """The theory's value for a rod of length p Δx and diameter d (per μ)."""
    # Tirado's and Batchelor's formulas depend on L/d and on L (the scale): scale p Δx / d.
    q = p * D / d
    return tirado(kind, q) * (p / q) ** (1 if kind in ("perp", "axial") else 3)


def effective_diameter(kind, p, value):
    """The diameter at which the formula for a rod of length p d gives `value`."""
    lo, hi = D * 1e-3, p * D / 2.5
    f_lo, f_hi = formula(kind, p, lo), formula(kind, p, hi)
    if not min(f_lo, f_hi) <= value <= max(f_lo, f_hi):
        return float("nan")
    for _ in range(200):
        mid = math.sqrt(lo * hi)
        if (formula(kind, p, mid) - value) * (f_lo - value) > 0:
            lo, f_lo = mid, formula(kind, p, mid)
        else:
            hi = mid
    return math.sqrt(lo * hi)


def scene(kind, p, k, extra, dt):
    L = p * D
    box = k * L
    n = int(round(box / DX))
    box = n * DX
    c = box / 2
    t_end = 0.15 + 1.5 * RE * box * box
    steps = int(math.ceil(t_end / dt))
    if kind == "perp":
        start, direction, shear, frame = [c, c, c - L / 2], [0.0, 0.0, 1.0], 0.0, [U, 0.0]
    elif kind == "axial":
        start, direction, shear, frame = [c - L / 2, c, c], [1.0, 0.0, 0.0], 0.0, [U, 0.0]
    elif kind == "rot":
        start, direction, shear, frame = [c, c - L / 2, c], [0.0, 1.0, 0.0], SHEAR, [0.0, 0.0]
    elif kind == "align":
        start, direction, shear, frame = [c - L / 2, c, c], [1.0, 0.0, 0.0], SHEAR, [0.0, 0.0]
    else:
        h = L / (2 * math.sqrt(2))
        start, direction = [c - h, c - h, c], [1.0, 1.0, 0.0]
        shear, frame = SHEAR, [0.0, 0.0]
    return box, f"""[run]
name = "{kind}-{p}-{k}"
steps = {steps}
dt = {dt!r}

[fluid]
cells = [{n}, {n}, {n}]
size = [{box!r}, {box!r}, {box!r}]
reynolds = {RE!r}
shear_rate = {shear!r}
frame_velocity = {frame!r}
initial = "couette"

[filaments]
model = "neutrally-buoyant"
nodes = {int(round(L / DX)) + 1}
length = {L!r}
bending = 1.0e7
ends = ["clamped", "free"]
diameter = {D!r}
ghost_radius = 0.5
{extra}

[[filaments.placement]]
start = {start!r}
direction = {direction!r}

[record]
interval = {max(1, steps // 20)}

[coupling]
tolerance = {TOLERANCE!r}
on_divergence = "continue"
"""


def measure(out, kind, p, k, extra, dt):
    box, text = scene(kind, p, k, extra, dt)
    rows = run_series(out / f"{kind}-{p}-k{k}", text, f"{kind} p = {p} k = {k}")
    volume = box**3

    def value(r):
        if kind in ("perp", "axial"):
            return float(r["filaments.fluid_force_x"]) / (MU * U)
        if kind == "rot":
            cox = 1.24 * p / math.sqrt(math.log(p))
            # T_z ≈ −S_xy (S_yx vanishes on the axis of a rod along y).
            return float(r["filaments.filament_stress_xy"]) * volume / (
                MU * SHEAR * cox**2 / (cox**2 + 1)
            )
        if kind == "align":
            torque = float(r["filaments.filament_stress_yx"]) - float(r["filaments.filament_stress_xy"])
            return torque * volume / (MU * SHEAR)
        return (
            (float(r["filaments.filament_stress_xx"]) + float(r["filaments.filament_stress_yy"]))
            * volume
            / MU
        )

    last, before = value(rows[-1]), value(rows[-3])
    summary = json.loads((out / f"{kind}-{p}-k{k}" / "run/summary.json").read_text())
    return last, (last - before) / last, summary


def extrapolate(ks, vals):
    """The value at k → ∞ of ξ = ξ∞ + a/k + b/k², by least squares (exact through three
    boxes); with one box, that box's value."""
    if len(ks) < 3:
        return vals[-1], f"(box k = {ks[-1]}, not extrapolated)"
    rows = [[1.0, 1.0 / k, 1.0 / k**2] for k in ks]
    # Normal equations of the 3-parameter fit.
    a = [[sum(r[i] * r[j] for r in rows) for j in range(3)] for i in range(3)]
    y = [sum(r[i] * v for r, v in zip(rows, vals)) for i in range(3)]
    for i in range(3):
        for j in range(i + 1, 3):
            m = a[j][i] / a[i][i]
            a[j] = [x - m * z for x, z in zip(a[j], a[i])]
            y[j] -= m * y[i]
    c = [0.0] * 3
    for i in (2, 1, 0):
        c[i] = (y[i] - sum(a[i][j] * c[j] for j in range(i + 1, 3))) / a[i][i]
    largest = vals[-1]
    return c[0], f"(ξ∞ + a/k + b/k² over k = {ks}: a = {c[1]:.3g}, b = {c[2]:.3g}; " \
        f"{100 * (c[0] / largest - 1):+.2f} % from the largest box)"


def main():
    out = pathlib.Path(sys.argv[1])
    cases = [(c.split(":")[0], int(c.split(":")[1])) for c in sys.argv[2].split(",")]
    ks = [int(k) for k in sys.argv[3].split(",")] if len(sys.argv) > 3 and sys.argv[3] else [2, 3, 4]
    extra = sys.argv[4].replace("\\n", "\n") if len(sys.argv) > 4 else ""
    dt = float(os.environ.get("DT", "2e-3"))
    print(f"Re = {RE}, d = 1/16, Δx = d/{D / DX:g}, ghosts at Δx/2, Δt = {dt}, coupling tolerance "
          f"{TOLERANCE}; extra: {extra!r}")
    print(f"{'case':>14} {'k':>3} {'value/μ':>12} {'drift':>9} {'it/step':>7} {'unconv.':>7} "
          f"{'wall s':>7}")
    found = {}
    for kind, p in cases:
        vals = []
        for k in ks:
            v, drift, s = measure(out, kind, p, k, extra, dt)
            it = s.get("coupling", {}).get("mean_iterations", float("nan"))
            bad = s.get("coupling", {}).get("unconverged_steps", -1)
            print(f"{kind + ':' + str(p):>14} {k:>3} {v:>12.6g} {drift:>9.2e} {it:>7.2f} "
                  f"{bad:>7} {s['wall_seconds']:>7.1f}", flush=True)
            vals.append(v)
        inf, note = extrapolate(ks, vals)
        found[(kind, p)] = inf
        ref = tirado(kind, p)
        if kind == "align":
            print(f"align:{p} extrapolated {inf:.6g} {note}; Cox and Tirado: {ref:.6g}: "
                  f"{100 * (inf / ref - 1):+.2f} %", flush=True)
            continue
        d_eff = effective_diameter(kind, p, inf)
        print(f"{kind}:{p} extrapolated {inf:.6g} {note}; theory {ref:.6g}: "
              f"{100 * (inf / ref - 1):+.2f} %; effective d = {d_eff / D:.3f} d "
              f"(aspect ratio {p * D / d_eff:.2f})", flush=True)
    for (kind, p), v in found.items():
        if kind == "rot" and ("align", p) in found:
            # T_rot / T_align = −r² (Bretherton) on the raw torques: the equivalent aspect
            # ratio, and the period. `rot` holds f_rot, the torque over Cox's r²/(r² + 1).
            cox = 1.24 * p / math.sqrt(math.log(p))
            r = math.sqrt(-v * cox**2 / (cox**2 + 1) / found[("align", p)])
            print(f"p = {p}: r_e = sqrt(−T_rot/T_align) = {r:.3f} (Cox {cox:.3f}: "
                  f"{100 * (r / cox - 1):+.2f} %); Jeffery T γ̇ = 2π(r + 1/r) = "
                  f"{2 * math.pi * (r + 1 / r):.2f} (Cox {2 * math.pi * (cox + 1 / cox):.2f})")


if __name__ == "__main__":
    main()
