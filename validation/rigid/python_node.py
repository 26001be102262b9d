"""The Python filament node (nodes/python, force-free rigid fibres of zero inertia) against the
Rust nodes (issue 16): the cost of a step at equal work, and the Jeffery period.

    python3 validation/rigid/python_node.py OUT

1. Cost: scenes/python-rigid-fibre.toml (one fibre, 17 nodes, 32³, Re 0.1, 200 steps) run with
   the Python node, the rigid-fibre node and the flexible node; the filament node's compute per
   step and per coupling iteration (summary.json), in one run each, one after the other.
2. Jeffery: the L/d = 8 scene of validation/jeffery/make_scene.py with the grid thickness rule
   (the Python node has no thickness rule) and the coupling tolerance 1e-3, Python against the
   Rust rigid node: the period.
Prints and appends to OUT/python_node.txt. SKIP_COST=1 or SKIP_JEFFERY=1 (environment) leave
out one part.
"""
import json
import os
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
sys.path.insert(0, os.path.join(ROOT, "validation", "jeffery"))
import make_scene  # noqa: E402
from compare import period  # noqa: E402

COSIM = os.path.join(ROOT, "target", "release", "cosim")
PYTHON_NODE = os.path.join(ROOT, "nodes", "python", "rigid_fibres.py")


def run(out, name, text):
    scene = os.path.join(out, name + ".toml")
    with open(scene, "w") as f:
        f.write(text)
    d = os.path.join(out, name)
    subprocess.run([COSIM, "run", scene, "--out", d, "--quiet", "--overwrite"], check=True)
    return json.load(open(os.path.join(d, "summary.json"))), os.path.join(d, "run.mcap")


def with_model(text, model):
    if model == "python":
        return text.replace("[filaments]\n", f'[filaments]\ncommand = ["python3", "{PYTHON_NODE}"]\n')
    return text.replace("[filaments]\n", f'[filaments]\nimplementation = "{model}"\n')


def main():
    out = sys.argv[1]
    os.makedirs(out, exist_ok=True)
    lines = []
    base = open(os.path.join(ROOT, "scenes", "python-rigid-fibre.toml")).read()
    base = "\n".join(l for l in base.splitlines() if not l.startswith("command")) + "\n"
    for model in [] if os.environ.get("SKIP_COST") else ["python", "rigid", "flexible"]:
        s, _ = run(out, f"cost-{model}", with_model(base, model))
        per = s["timings"]["filaments"]["compute_s_per_step"]
        its = s["coupling"]["mean_iterations"]
        fluid = s["timings"]["fluid"]["compute_s_per_step"]
        lines.append(f"cost {model:8s}: filaments {per * 1e3:7.3f} ms/step ({its:.2f} iterations, "
                     f"{per / its * 1e3:6.3f} ms/iteration), fluid {fluid * 1e3:6.3f} ms/step, "
                     f"wall {s['wall_seconds']:.1f} s")
        print(lines[-1], flush=True)
    # The grid rule, and the coupling tolerance at its default 1e-3 (at the Jeffery scene's
    # 1e-4 the Python node's fixed point on the forces takes tens of iterations a step).
    jeffery = (make_scene.scene(8, 0.005).replace('thickness = "nominal"\n', "")
               .replace("tolerance = 1e-4", "tolerance = 1e-3"))
    periods = {}
    for model in [] if os.environ.get("SKIP_JEFFERY") else ["python", "rigid"]:
        s, mcap = run(out, f"jeffery-8-grid-{model}", with_model(jeffery, model))
        periods[model] = period(mcap)
        lines.append(f"Jeffery L/d 8, grid rule, {model:8s}: T γ̇ = {periods[model]:.4f}, wall "
                     f"{s['wall_seconds']:.1f} s, {s['coupling']['mean_iterations']:.2f} it/step")
        print(lines[-1], flush=True)
    if periods:
        d = (periods["python"] - periods["rigid"]) / periods["rigid"] * 100
        lines.append(f"Python against Rust rigid: {d:+.3f} %")
        print(lines[-1])
    with open(os.path.join(out, "python_node.txt"), "a") as f:
        f.write("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
