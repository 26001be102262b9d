"""Largest stable Δt of a coupled suspension with contacts: scenes/suspension-reduced.toml
(324 filaments, φ = 0.053, 2.5 × 3 × 2.5 L on Δx = L/16, Re = 1, B̃ = 0.02, lubrication and
Morse repulsion D_e = 1e-2) run to t = 5 γ̇⁻¹ with Δt doubling from 1e-3. A run is stable when
it completes with an inextensibility error below 1 %; the contacts are resolved when the
smallest surface gap recorded (every 1/200 of the run) stays positive. Also given: the wall
time, and the mean wall-stress viscosity over t = 2 … 5 (one short window: an indication of
the change with Δt, not a converged viscosity).

    cargo build --release --workspace
    python3 validation/stability/suspension_dt.py [OUT [DT ...]]
    # OUT default: out/suspension-dt; DT default: 1e-3 doubling to 3.2e-2, until one fails

Given Δt values (e.g. 5e-4 2.5e-4, for the accuracy of η at the smaller steps) are all run.
"""
import csv
import json
import pathlib
import re
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parents[2]
OUT = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else "out/suspension-dt")
COSIM = ROOT / "target/release/cosim"
T_END = 5.0
GIVEN = [float(v) for v in sys.argv[2:]]
DTS = GIVEN or [1e-3, 2e-3, 4e-3, 8e-3, 1.6e-2, 3.2e-2]


def scene(dt):
    text = (ROOT / "scenes/suspension-reduced.toml").read_text()
    steps = int(round(T_END / dt))
    for key, value in [
        ("name", f'"suspension-dt-{dt:g}"'.replace(".", "p")),
        ("steps", str(steps)),
        ("dt", repr(dt)),
        ("interval", str(max(1, steps // 200))),
    ]:
        text, n = re.subn(rf"(?m)^{key} = .*$", f"{key} = {value}", text)
        assert n == 1, key
    return text


def run(dt):
    d = OUT / f"dt-{dt:g}"
    d.mkdir(parents=True, exist_ok=True)
    path = d / "scene.toml"
    path.write_text(scene(dt))
    p = subprocess.run(
        [str(COSIM), "run", str(path), "--out", str(d / "run")],
        capture_output=True,
        text=True,
    )
    summary = d / "run" / "summary.json"
    if not summary.exists():
        return dict(dt=dt, stable=False, why=(p.stderr.strip().splitlines() or ["failed"])[-1])
    s = json.loads(summary.read_text())
    row = dict(dt=dt, wall=s["wall_seconds"], steps=s["steps_completed"])
    rep = d / "report"
    subprocess.run(
        [str(COSIM), "report", str(d / "run/run.mcap"), "--out", str(rep), "--from", "2"],
        capture_output=True,
        text=True,
    )
    series = rep / "series.csv"
    if series.exists():
        rows = list(csv.DictReader(series.open()))
        gaps = [float(r["filaments.min_gap"]) for r in rows]
        row["min_gap_d"] = min(gaps) / 0.0625
        strain = max(float(r["filaments.max_inextensibility_error"]) for r in rows)
        row["strain"] = strain
        report = json.loads((rep / "report.json").read_text())
        eta = report["averages"].get("eta_wall")
        row["eta_wall"] = eta["mean"] if eta else float("nan")
    else:
        row["min_gap_d"] = float("nan")
        row["strain"] = float("nan")
        row["eta_wall"] = float("nan")
    if s["status"] != "completed":
        row["stable"] = False
        row["why"] = s["status"]
    elif not (row["strain"] < 1e-2):
        row["stable"] = False
        row["why"] = f"strain {row['strain']:.2e}"
    else:
        row["stable"] = True
        row["why"] = ""
    return row


def main():
    print(
        "coupled suspension (scenes/suspension-reduced.toml: 324 filaments, φ = 0.053, Re = 1, "
        f"B̃ = 0.02) to t = {T_END:g}"
    )
    print(
        f"{'Δt':>8} {'steps':>6} {'wall s':>7} {'stable':>6} {'max strain':>10} "
        f"{'min gap/d':>9} {'η_wall(2..5)':>12}  failure"
    )
    for dt in DTS:
        r = run(dt)
        print(
            f"{dt:>8g} {r.get('steps', 0):>6} {r.get('wall', float('nan')):>7.1f} "
            f"{'yes' if r['stable'] else 'no':>6} {r.get('strain', float('nan')):>10.2e} "
            f"{r.get('min_gap_d', float('nan')):>9.4f} {r.get('eta_wall', float('nan')):>12.4f}"
            f"  {r['why']}",
            flush=True,
        )
        if not r["stable"] and not GIVEN:
            break


if __name__ == "__main__":
    main()
