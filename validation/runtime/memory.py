#!/usr/bin/env python3
"""Memory estimate of `cosim check` against the measured peak resident memory (VmHWM) of each
node process, for three scenes run for a few steps (enough for every shared-memory sample of
each port to be used: a port's segment holds 11 samples).

    python3 validation/runtime/memory.py [STEPS]   (default 30; writes validation/runtime/memory.md)
"""
import json, os, re, subprocess, sys, tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
COSIM = os.path.join(ROOT, "target/release/cosim")
SCENES = ["quickstart.toml", "suspension-reduced.toml", "paper-couette.toml"]
steps = int(sys.argv[1]) if len(sys.argv) > 1 else 30
rows = []
with tempfile.TemporaryDirectory() as tmp:
    for name in SCENES:
        text = open(os.path.join(ROOT, "scenes", name)).read()
        text = re.sub(r"(?m)^steps = \d+", f"steps = {steps}", text, count=1)
        text = re.sub(r"(?m)^interval = \d+", "interval = 1", text, count=1)
        scene = os.path.join(tmp, name)
        open(scene, "w").write(text)
        out = os.path.join(tmp, name + ".out")
        subprocess.run([COSIM, "run", scene, "--out", out, "--quiet"], check=True,
                       stdout=subprocess.DEVNULL)
        s = json.load(open(os.path.join(out, "summary.json")))
        for node, est in s["memory_estimate_bytes"].items():
            peak = s["peak_memory_bytes"][node]
            rows.append((name, node, est, peak, (est - peak) / peak))
lines = ["| scene | node | estimate MB | peak RSS MB | estimate − peak |", "|---|---|---|---|---|"]
for name, node, est, peak, rel in rows:
    lines.append(f"| {name} | {node} | {est / 1e6:.1f} | {peak / 1e6:.1f} | {100 * rel:+.1f} % |")
table = "\n".join(lines)
print(table)
open(os.path.join(ROOT, "validation/runtime/memory.md"), "w").write(
    f"Measured by `python3 validation/runtime/memory.py {steps}` ({steps} steps, a record every "
    "step; peak RSS = VmHWM of the node process before it is stopped, shared memory it touched "
    "included).\n\n" + table + "\n")
worst = max(abs(r[4]) for r in rows)
print(f"largest deviation {100 * worst:.1f} % (target: within 25 %)")
sys.exit(0 if worst <= 0.25 else 1)
