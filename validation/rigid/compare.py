"""Rigid against flexible fibres in shear (issue 16): the Jeffery scene of
validation/jeffery/make_scene.py (one fibre, Re 0.1, γ̇ = 1, 30° start, the nominal thickness
rule, implicit coupling at 1e-4) run with `implementation = "rigid"` and with the flexible model
at several bending stiffnesses B, so that the stiffness above which the rigid model does (the
period within 1 %) is measured, not assumed.

    python3 validation/rigid/compare.py OUT R:B[,B...] [R:B ...]

e.g. `8:150,15,5,1.5 16:150`. For each R = L/d: one rigid run, one flexible run per B. Prints
and appends to OUT/compare.txt: the model, B, the stiffness number S = (π/4) d² Re B/(γ̇ L⁴)
(the paper's B̃ for L = 1), the elastoviscous number μ̄ = 8π/(S ln(e (2L/d)²)) (Becker &
Shelley 2001), the period T γ̇, its difference from the rigid one, the smallest end-to-end
distance over L, the wall time and the filament node's compute per step. Runs that exist are not run again.
"""
import json
import math
import os
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
sys.path.insert(0, os.path.join(ROOT, "validation", "jeffery"))
import analyse  # noqa: E402
import make_scene  # noqa: E402

COSIM = os.path.join(ROOT, "target", "release", "cosim")
DX = make_scene.DX


def period(mcap):
    flips = analyse.flips(analyse.angles(mcap))
    return 2 * (flips[1] - flips[0])


def run(out, r, model, b):
    name = f"{model}-{r}-B{b:g}".replace(".", "p")
    d = os.path.join(out, name)
    scene = os.path.join(out, name + ".toml")
    text = make_scene.scene(r, 0.005).replace("bending = 150.0", f"bending = {b!r}")
    if model == "rigid":
        text = text.replace("[filaments]\n", '[filaments]\nimplementation = "rigid"\n')
    text = text.replace(f'name = "jeffery-nominal-{r}"', f'name = "{name}"')
    with open(scene, "w") as f:
        f.write(text)
    summary = os.path.join(d, "summary.json")
    if not os.path.exists(summary):
        subprocess.run([COSIM, "run", scene, "--out", d, "--quiet", "--overwrite"], check=True)
    s = json.load(open(summary))
    t = period(os.path.join(d, "run.mcap"))
    wall = s["wall_seconds"]
    per = s["timings"]["filaments"]["compute_s_per_step"]
    return t, wall, per, s["models"]["filaments"], shortest(os.path.join(d, "run.mcap"))


def shortest(mcap):
    """The smallest end-to-end distance recorded (the bending of the flip)."""
    from mcap.reader import make_reader
    least = float("inf")
    with open(mcap, "rb") as f:
        for _, _, m in make_reader(f).iter_messages(topics=["/diagnostics"]):
            least = min(least, json.loads(m.data)["filaments"]["mean_end_to_end"])
    return least


def main():
    if len(sys.argv) < 3:
        raise SystemExit(__doc__)
    out = sys.argv[1]
    os.makedirs(out, exist_ok=True)
    lines = []
    for spec in sys.argv[2:]:
        r, bs = spec.split(":")
        r = int(r)
        length = r * DX
        rigid = run(out, r, "rigid", 150.0)
        cox = make_scene.cox_period(r)
        rows = [("rigid", float("nan"), rigid)]
        for b in [float(x) for x in bs.split(",")]:
            rows.append(("flexible", b, run(out, r, "flexible", b)))
        for model, b, (t, wall, per, desc, least) in rows:
            s = math.pi / 4 * DX * DX * 0.1 * b / length**4
            # The elastoviscous number of Becker & Shelley (2001), ε = d/(2L).
            mu = 8 * math.pi / (s * (1 + 2 * math.log(2 * r))) if b == b else float("nan")
            diff = (t - rigid[0]) / rigid[0] * 100
            line = (f"L/d {r:2d} {model:8s} B {b:7g} S {s:8.4g} mu {mu:7.1f} T {t:9.4f} "
                    f"(Cox {cox:.2f}) vs rigid {diff:+8.4f} % shortest {least / length:.5f} L "
                    f"wall {wall:7.1f} s filaments {per * 1e3:7.3f} ms/step [{desc}]")
            print(line, flush=True)
            lines.append(line)
    with open(os.path.join(out, "compare.txt"), "a") as f:
        f.write("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
