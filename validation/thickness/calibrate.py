"""Calibrate the `nominal` thickness rule's three constants (interfaces/src/thickness.rs) once,
at L/d = 16 (d = Δx = 1/16, ghosts at Δx/2, Re = 0.01), with the held rods of friction.py:

1. d⊥ and d∥ start from the grid model's effective diameters (perpendicular and axial
   friction, boxes 2, 3, 4 L extrapolated) and are corrected by ln d ← ln d + ln(d_eff/d),
   d_eff the diameter the nominal rule's friction gives, until both are within 0.5 % of d
   (the slip acts on the local log of slender-body theory, so one step nearly suffices; the
   layout is also 1.4 Δx longer than L, which the first guess absorbs);
2. k_r by the secant method on the aligned state's r_e = sqrt(−T_rot/T_align) (box 3 L)
   until it is within 0.5 % of Cox's r_e = 1.24 p/√ln p.

    cargo build --release --workspace
    python3 validation/thickness/calibrate.py OUT
"""
import math
import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import friction as F  # noqa: E402

P = 16
KS = [2, 3, 4]


def effective(out, kind, extra):
    vals = [F.measure(out, kind, P, k, extra, 2e-3)[0] for k in KS]
    inf, _ = F.extrapolate(KS, vals)
    return F.effective_diameter(kind, P, inf) / F.D


def nominal(d_perp, d_axial, k_r):
    return ('thickness = "nominal"\n'
            f"thickness_constants = [{d_perp!r}, {d_axial!r}, {k_r!r}]")


def r_e(out, extra):
    # friction.py's rot is f_rot (the torque over Cox's r²/(r² + 1)); T_rot/T_align = −r².
    rot = F.measure(out, "rot", P, 3, extra, 2e-3)[0]
    align = F.measure(out, "align", P, 3, extra, 2e-3)[0]
    cox = 1.24 * P / math.sqrt(math.log(P))
    return math.sqrt(-rot * cox**2 / (cox**2 + 1) / align)


def main():
    out = pathlib.Path(sys.argv[1])
    d = [effective(out / "grid", kind, "") for kind in ("perp", "axial")]
    print(f"grid model at L/d = {P}: effective d⊥ = {d[0]:.4f} Δx, d∥ = {d[1]:.4f} Δx", flush=True)
    k_r = 2.0
    for step in range(6):
        got = [effective(out / f"step{step}", kind, nominal(d[0], d[1], k_r))
               for kind in ("perp", "axial")]
        print(f"d⊥ = {d[0]:.4f}, d∥ = {d[1]:.4f}: the nominal rule gives d = {got[0]:.4f}, "
              f"{got[1]:.4f} Δx (target 1)", flush=True)
        if max(abs(g - 1) for g in got) < 5e-3:
            break
        d = [round(x * g, 3) for x, g in zip(d, got)]
    cox = 1.24 * P / math.sqrt(math.log(P))
    ks = [2.0, 3.0]
    rs = [r_e(out / f"kr{k}", nominal(d[0], d[1], k)) for k in ks]
    for step in range(6):
        print(f"k_r = {ks[-2]}, {ks[-1]}: r_e = {rs[-2]:.4f}, {rs[-1]:.4f} (Cox {cox:.4f})",
              flush=True)
        if abs(rs[-1] / cox - 1) < 5e-3:
            break
        k = ks[-1] + (cox - rs[-1]) * (ks[-1] - ks[-2]) / (rs[-1] - rs[-2])
        ks.append(round(k, 3))
        rs.append(r_e(out / f"kr{ks[-1]}", nominal(d[0], d[1], ks[-1])))
    print(f"constants: d⊥ = {d[0]} Δx, d∥ = {d[1]} Δx, k_r = {ks[-1]}")


if __name__ == "__main__":
    main()
