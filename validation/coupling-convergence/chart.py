"""Charts from the tables that stresslet_dt.py and held_drag.py print (saved in this folder):
the stresslet and the drag against Δt for both schemes, and the stresslet's error against the
wall time per simulated time unit.

    python3 validation/coupling-convergence/chart.py   # needs matplotlib
"""
import pathlib

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

HERE = pathlib.Path(__file__).parent
T_END = 0.5


def table(name, value_column):
    """Rows (Δt, value, iterations, wall s) of a saved table; rows that failed are skipped."""
    rows = []
    for line in (HERE / name).read_text().splitlines():
        parts = line.split()
        try:
            dt = float(parts[0])
        except (ValueError, IndexError):
            continue
        rows.append((dt, float(parts[value_column]), float(parts[-2]), float(parts[-1])))
    return rows


def main():
    imp = table("stresslet_implicit.txt", 2)
    exp = table("stresslet_explicit.txt", 2)
    reference = imp[-1][1]
    fig, ax = plt.subplots(1, 3, figsize=(15, 4.5))
    for rows, label, m in [(exp, "explicit (one-shot)", "o-"), (imp, "implicit", "s-")]:
        ax[0].semilogx([r[0] for r in rows], [r[1] for r in rows], m, label=label)
    ax[0].axhline(reference, color="gray", lw=0.5)
    ax[0].set_xlabel("Δt")
    ax[0].set_ylabel("Σ^f_xy at t = 0.5")
    ax[0].set_title("one filament at 45° in shear (32³, Re 1)")
    ax[0].legend()
    for rows, label, m in [(exp, "explicit", "o-"), (imp, "implicit", "s-")]:
        err = [abs(r[1] - reference) / reference for r in rows]
        cost = [r[3] / T_END for r in rows]
        ax[1].loglog(cost, err, m, label=label)
        for r, c, e in zip(rows, cost, err):
            ax[1].annotate(f"{r[0]:g}", (c, e), fontsize=7)
    ax[1].axhline(0.01, color="red", lw=0.5)
    ax[1].set_xlabel("wall seconds per simulated time unit (2-core VM)")
    ax[1].set_ylabel("relative error of Σ^f_xy(0.5)")
    ax[1].set_title(f"error against cost (labels: Δt; reference: implicit, Δt = {imp[-1][0]:g})", fontsize=9)
    ax[1].legend()
    drag_files = [("held_drag_explicit.txt", "explicit", "o-"), ("held_drag_implicit.txt", "implicit", "s-")]
    for name, label, m in drag_files:
        if (HERE / name).exists():
            rows = table(name, 1)
            ax[2].semilogx([r[0] for r in rows], [r[1] for r in rows], m, label=label)
    ax[2].set_xlabel("Δt")
    ax[2].set_ylabel("fluid_force_x at t = 0.5")
    ax[2].set_title("clamped filament in a uniform stream of 0.3")
    ax[2].legend()
    fig.tight_layout()
    fig.savefig(HERE / "convergence.png", dpi=110)


if __name__ == "__main__":
    main()
