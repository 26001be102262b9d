"""The box-size, resolution and realisation checks of the reduced suspension: `cosim report` on
each run over two windows (t = 10 … 60 and 30 … 60), one table row per run and window.

    python3 validation/rheology/compare.py out/suspension-t60 out/box-5x3x5 out/box-h6 ...
    python3 validation/rheology/compare.py --from 50,75 out/t150-seed1 out/t150-seed2
"""
import json
import pathlib
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parents[2]
COSIM = ROOT / "target/release/cosim"
QUANTITIES = [
    ("eta_wall", "η_wall"),
    ("eta_stress", "η_stress"),
    ("eta_filaments", "η_f"),
    ("n1", "N1"),
    ("filaments.mean_orientation_deg", "θ (°)"),
    ("filaments.curvature_integral", "∫κ²"),
]


def main():
    header = "| run | window | " + " | ".join(q for _, q in QUANTITIES) + " | balance | wall h |"
    print(header)
    print("|" + "---|" * (header.count("|") - 1))
    args = sys.argv[1:]
    starts = (10, 30)
    if args[:1] == ["--from"]:
        starts = tuple(float(v) for v in args[1].split(","))
        args = args[2:]
    for run in args:
        run = pathlib.Path(run)
        summary = json.loads((run / "summary.json").read_text())
        for start in starts:
            out = run / f"report-from-{start:g}"
            subprocess.run(
                [str(COSIM), "report", str(run / "run.mcap"), "--out", str(out), "--from", str(start)],
                check=True,
                capture_output=True,
            )
            r = json.loads((out / "report.json").read_text())
            a = r["averages"]
            cells = []
            for key, _ in QUANTITIES:
                m, e = a[key]["mean"], a[key]["stderr"]
                cells.append(f"{m:.4f} ± {e:.4f}" if e is not None else f"{m:.4f}")
            balance = r["viscosity_balance"]["relative_difference"]
            print(
                f"| {run.name} | {start:g}–{r['window']['to']:g} | " + " | ".join(cells)
                + f" | {100 * balance:+.2f} % | {summary['wall_seconds'] / 3600:.2f} |"
            )


if __name__ == "__main__":
    main()
