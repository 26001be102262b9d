"""The crowded case's wall-contact study (issue 28, item 8): for each run folder given (made by
`cosim run X.toml --out OUT/X` for the scenes of this folder), how it ended, when the filaments'
inextensibility error first passed 1 %, its largest value, the smallest surface gap to a
neighbour or a wall (in d) and, for a run that completed, the averages over t = 2 … 6 with the
standard error of 10 batch means (`cosim report --from 2`, as validation/speed-accuracy).

    python3 validation/paper/crowded/analyse.py OUT/base OUT/de1 OUT/w8 OUT/nolub OUT/image ...
"""
import csv
import json
import os
import pathlib
import subprocess
import sys

COSIM = os.environ.get("COSIM", str(pathlib.Path(__file__).parents[3] / "target/release/cosim"))
D = 1 / 16  # the filaments' diameter


def analyse(run):
    summary = json.loads((run / "summary.json").read_text())
    rep = run.parent / (run.name + "-report")
    # A run that failed before t = 2 has no window: its whole series then.
    window = ["--from", "2.0"] if summary["status"] == "completed" else []
    subprocess.run([COSIM, "report", str(run / "run.mcap"), "--out", str(rep), *window],
                   check=True, capture_output=True)
    rows = list(csv.DictReader(open(rep / "series.csv")))
    inext = [(float(r["time"]), float(r["filaments.max_inextensibility_error"])) for r in rows]
    first = next((t for t, e in inext if e > 0.01), None)
    gap = min(float(r["filaments.min_gap"]) for r in rows) / D
    line = (f"| {run.name} | {summary['steps_completed']} of {summary['steps_requested']} | "
            f"{summary['status']} | {'-' if first is None else f'{first:.2f}'} | "
            f"{max(e for _, e in inext):.4f} | {gap:+.3f} |")
    if summary["status"] == "completed":
        a = json.loads((rep / "report.json").read_text())["averages"]
        cell = lambda k: f"{a[k]['mean']:.4f} ± {a[k]['stderr']:.4f}"
        line += f" {cell('eta_wall')} | {cell('eta_filaments')} | {cell('n1')} |"
    else:
        line += " - | - | - |"
    return line


def main():
    print("| run | steps | ended | t when the inextensibility error first passed 1 % | largest "
          "inextensibility error | smallest gap / d | η_wall (t 2 … 6) | η_filaments | N1 |")
    print("|---|---|---|---|---|---|---|---|---|")
    for a in sys.argv[1:]:
        print(analyse(pathlib.Path(a)))


if __name__ == "__main__":
    main()
