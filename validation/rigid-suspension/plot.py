"""η − 1 against φ for the rigid-fibre suspensions of run.py, with and without the lubrication
correction, from OUT/results.csv (the last row of each case), into viscosity.png beside this
script, and the table printed in Markdown.

    python3 validation/rigid-suspension/plot.py OUT/results.csv [more.csv ...]
"""
import csv
import pathlib
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def main():
    rows = {}
    for path in sys.argv[1:]:
        for r in csv.DictReader(open(path)):
            rows[(r["phi"], r["lubrication"], r["box"], r["t_end"])] = r
    print("| φ | lubrication | box | Δt | t | η_wall | η_stress | N1/μγ̇ | orientation | it/step "
          "| wall s |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for (phi, lub, box, t), r in sorted(rows.items(), key=lambda kv: (kv[0][1], float(kv[0][0]))):
        print(f"| {phi} | {lub} | {box} | {r.get('dt', '0.002')} | {r['t_from']}–{t} | {float(r['eta_wall']):.4f} ± "
              f"{float(r['eta_wall_err']):.4f} | {float(r['eta_stress']):.4f} ± "
              f"{float(r['eta_stress_err']):.4f} | {float(r['n1']):.3f} ± {float(r['n1_err']):.3f} | "
              f"{float(r['orientation_deg']):.1f}° | {float(r['mean_iterations']):.2f} | "
              f"{float(r['wall_s']):.0f} |")
    fig, ax = plt.subplots(figsize=(5, 4))
    for lub, colour, label in (("lub", "tab:red", "with lubrication"),
                               ("nolub", "tab:blue", "without lubrication")):
        pts = sorted((float(k[0]), float(r["eta_wall"]) - 1, float(r["eta_wall_err"]))
                     for k, r in rows.items() if k[1] == lub and k[2] == "reduced")
        if pts:
            ax.errorbar([p[0] for p in pts], [p[1] for p in pts], yerr=[p[2] for p in pts],
                        fmt="o-", color=colour, label=label, capsize=3)
    ax.set_xlabel("φ")
    ax.set_ylabel("η − 1 (wall stress)")
    ax.set_title("rigid fibres, L/d = 16, Re = 0.1, B̃ = 0.5, nominal thickness", fontsize=9)
    ax.legend()
    fig.tight_layout()
    out = pathlib.Path(__file__).resolve().parent / "viscosity.png"
    fig.savefig(out, dpi=120)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
