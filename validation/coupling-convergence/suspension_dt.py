"""The reduced suspension (scenes/suspension-reduced.toml: φ = 0.053, Re = 1, B̃ = 0.02, with
contacts) to t = 5 at several Δt under one coupling scheme: η_wall averaged over t = 2 … 5 (the
window of validation/stability), the mean coupling iterations per step and the wall time.

    python3 validation/coupling-convergence/suspension_dt.py OUT [DTS] [SCHEME]
    # DTS default 2e-3,1e-3,5e-4; SCHEME implicit (default) or explicit
    # TOLERANCE (environment) sets [coupling] tolerance (default: the scene's default, 1e-3)
"""
import json
import os
import pathlib
import re
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parents[2]
COSIM = ROOT / "target/release/cosim"
OUT = pathlib.Path(sys.argv[1])
DTS = [float(t) for t in (sys.argv[2] if len(sys.argv) > 2 else "2e-3,1e-3,5e-4").split(",")]
SCHEME = sys.argv[3] if len(sys.argv) > 3 else "implicit"
T_END = 5.0
TOLERANCE = os.environ.get("TOLERANCE")


def main():
    base = (ROOT / "scenes/suspension-reduced.toml").read_text()
    tolerance = f", tolerance {TOLERANCE}" if TOLERANCE else ""
    print(f"reduced suspension, {SCHEME} coupling{tolerance}: η_wall over t = 2 … 5")
    print(f"{'Δt':>8} {'η_wall':>9} {'± stderr':>9} {'iterations':>10} {'max it':>6} {'wall s':>8}")
    for dt in DTS:
        d = OUT / f"dt{dt:g}"
        d.mkdir(parents=True, exist_ok=True)
        steps = int(round(T_END / dt))
        text = re.sub(r"(?m)^steps = .*$", f"steps = {steps}", base)
        text = re.sub(r"(?m)^dt = .*$", f"dt = {dt!r}", text)
        text = re.sub(r"(?m)^interval = .*$", f"interval = {max(1, int(round(0.02 / dt)))}", text)
        text += f'\n[coupling]\nscheme = "{SCHEME}"\n'
        if TOLERANCE:
            text += f"tolerance = {float(TOLERANCE)!r}\n"
        (d / "scene.toml").write_text(text)
        p = subprocess.run(
            [str(COSIM), "run", str(d / "scene.toml"), "--out", str(d / "run"), "--overwrite", "--quiet"],
            capture_output=True,
            text=True,
        )
        if p.returncode != 0:
            print(f"{dt:>8.4g} failed: {p.stderr.strip()}", flush=True)
            continue
        subprocess.run(
            [str(COSIM), "report", str(d / "run/run.mcap"), "--out", str(d / "report"), "--from", "2"],
            check=True,
            capture_output=True,
        )
        r = json.loads((d / "report/report.json").read_text())
        s = json.loads((d / "run/summary.json").read_text())
        eta = r["averages"]["eta_wall"]
        c = s["coupling"]
        print(
            f"{dt:>8.4g} {eta['mean']:>9.4f} {eta['stderr'] or float('nan'):>9.4f} "
            f"{c['mean_iterations']:>10.2f} {c['max_iterations']:>6} {s['wall_seconds']:>8.1f}",
            flush=True,
        )


if __name__ == "__main__":
    main()
