"""The comparison of validation/external/run.sh's runs: the hanging filament's free-end
period against the rod-chain reference, the Jeffery orbit's flips and orientation, and the
cost per step of each node.

    python3 validation/external/analyse.py OUT
"""
import importlib.util
import json
import math
import os
import sys

from mcap.reader import make_reader

# The orientation and flips of validation/jeffery/analyse.py, loaded by path.
_spec = importlib.util.spec_from_file_location(
    "jeffery_analyse", os.path.join(os.path.dirname(__file__), "..", "jeffery", "analyse.py"))
_jeffery = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_jeffery)
angles, flips = _jeffery.angles, _jeffery.flips

# validation/filament/speed_accuracy.md: the rod chain, K = 32 and 64, extrapolated.
REFERENCE = 1.582836


def tip_x(path):
    out = []
    with open(path, "rb") as f:
        for _, _, m in make_reader(f).iter_messages(topics=["/filaments"]):
            p = json.loads(m.data)["entities"][0]["lines"][0]["points"]
            out.append((m.log_time * 1e-9, p[-1]["x"]))
    return out


def period(series, after=0.1):
    """Mean spacing of the maxima (parabolic), as filament_node::reference::period."""
    peaks = []
    for (t0, a), (t1, b), (_, c) in zip(series, series[1:], series[2:]):
        if t1 > after and b > a and b >= c:
            d1, d2 = a - b, c - b
            peaks.append(t1 + 0.5 * (d1 - d2) / (d1 + d2) * (t1 - t0))
    return (peaks[-1] - peaks[0]) / (len(peaks) - 1), peaks


def first_flip_period(t, start=math.radians(30.0)):
    """The Jeffery orbit through a start at `start` from the flow direction that first flips
    (θ = −90°) at t, for γ̇ = 1: tan θ = tan(ψ)/r_e with ψ = atan(r_e tan θ₀) − t r_e/(r_e² + 1),
    so t = (atan(r_e tan θ₀) + π/2)(r_e² + 1)/r_e; returns r_e and T = 2π(r_e + 1/r_e)."""
    lo, hi = 1.0, 1e4
    for _ in range(200):
        r = 0.5 * (lo + hi)
        if (math.atan(r * math.tan(start)) + math.pi / 2) * (r * r + 1) / r < t:
            lo = r
        else:
            hi = r
    return lo, 2 * math.pi * (lo + 1 / lo)


def cost(run):
    s = json.load(open(os.path.join(run, "summary.json")))
    f = s["timings"]["filaments"]
    return s["seconds_per_step"], f["compute_s_per_step"], s["wall_seconds"]


def main():
    out = sys.argv[1]
    print("## Hanging filament (33 nodes, Δt = 1e-3, 5000 steps)\n")
    print(f"Reference period (rod chain, extrapolated): {REFERENCE}\n")
    print("| model | free-end period | relative error | s a step (all) | filaments s a step | wall s |")
    print("|---|---|---|---|---|---|")
    for name in ("hanging-native", "hanging-elastica"):
        run = os.path.join(out, name)
        p, _ = period(tip_x(os.path.join(run, "run.mcap")))
        step, fil, wall = cost(run)
        print(f"| {name} | {p:.5f} | {p / REFERENCE - 1:+.2e} | {step:.2e} | {fil:.2e} | {wall:.1f} |")
    print("\n## Jeffery orbit, L/d = 16 (explicit coupling, Δt = 0.005, t = 0 … 100; with ghosts through the FMU, 0 … 60)\n")
    print("| model | flips (φ = 90°) | period 2 × (flip₂ − flip₁) | r_e, T from the first flip | φ at t = 10, 20, 40 (deg) | s a step (all) | filaments s a step | wall s |")
    print("|---|---|---|---|---|---|---|---|")
    series = {}
    for name in ("jeffery-native", "jeffery-elastica", "jeffery-centreline",
                 "jeffery-elastica-centreline"):
        run = os.path.join(out, name)
        a = angles(os.path.join(run, "run.mcap"))
        series[name] = a
        f = flips(a)
        per = f"{2 * (f[1] - f[0]):.2f}" if len(f) > 1 else "—"
        first = "—"
        if f:
            r, big_t = first_flip_period(f[0])
            first = f"{r:.2f}, {big_t:.2f}"
        at = []
        for t in (10.0, 20.0, 40.0):
            k = min(range(len(a)), key=lambda i: abs(a[i][0] - t))
            at.append(f"{math.degrees(a[k][1]):.2f}")
        step, fil, wall = cost(run)
        print(f"| {name} | {', '.join(f'{x:.2f}' for x in f) or '—'} | {per} | {first} | {', '.join(at)} | {step:.2e} | {fil:.2e} | {wall:.0f} |")
    for native, elastica, until in (("jeffery-native", "jeffery-elastica", 40.0),
                                    ("jeffery-centreline", "jeffery-elastica-centreline", 80.0)):
        a, b = series[native], series[elastica]
        gap = max(abs(math.degrees(((x[1] - y[1] + math.pi / 2) % math.pi) - math.pi / 2))
                  for x, y in zip(a, b) if x[0] <= until)
        print(f"\nLargest |φ({elastica}) − φ({native})| for t ≤ {until:g}: {gap:.3f}°")


if __name__ == "__main__":
    main()
