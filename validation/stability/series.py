"""Run one scene with `cosim run`, report it from t = 0 and return the rows of its series.csv
(every record): the shared step of the Δt scripts in this folder."""
import csv
import pathlib
import subprocess

ROOT = pathlib.Path(__file__).resolve().parents[2]
COSIM = ROOT / "target/release/cosim"


def run_series(d, scene_text, what):
    """Write `scene_text` to d/scene.toml, run it into d/run and report it into d/report; a
    failed run stops the script naming `what` and the coordinator's message."""
    d.mkdir(parents=True, exist_ok=True)
    (d / "scene.toml").write_text(scene_text)
    p = subprocess.run(
        [str(COSIM), "run", str(d / "scene.toml"), "--out", str(d / "run"), "--overwrite"],
        capture_output=True,
        text=True,
    )
    if p.returncode != 0:
        raise SystemExit(f"{what}: {p.stderr.strip()}")
    subprocess.run(
        [str(COSIM), "report", str(d / "run/run.mcap"), "--out", str(d / "report"), "--from", "0"],
        check=True,
        capture_output=True,
    )
    return list(csv.DictReader((d / "report/series.csv").open()))


def at(rows, t):
    """The record nearest to time t."""
    return min(rows, key=lambda r: abs(float(r["time"]) - t))
