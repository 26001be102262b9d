"""The comparison of validation/external/run.sh's runs: the hanging filament's free-end
period against the rod-chain reference, the Jeffery orbit's flips and orientation, and the
cost per step of each node.

    python3 validation/external/analyse.py OUT

Needs the `mcap` package (pip install mcap) in the Python that runs it (run.sh uses the
system's python3).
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


def unwrapped(series):
    """θ from the flow direction, continuous (it decreases by π a flip), from φ in (0, π)."""
    out, prev = [], None
    for t, p in series:
        x = p if p <= math.pi / 2 else p - math.pi
        if prev is not None:
            while x - prev > math.pi / 2:
                x -= math.pi
            while x - prev < -math.pi / 2:
                x += math.pi
        out.append((t, x))
        prev = x
    return out


def fitted_aspect_ratio(series, until, start=math.radians(30.0)):
    """r_e of Jeffery's orbit from `start` nearest (least squares in θ) to the run's θ(t) for
    t ≤ until (golden section on log r_e in [2, 1e4])."""
    data = [(t, x) for t, x in unwrapped(series) if t <= until]

    def theta(r, t):
        psi = math.atan(r * math.tan(start)) - t * r / (r * r + 1)
        return math.atan(math.tan(psi) / r) + math.floor((psi + math.pi / 2) / math.pi) * math.pi

    def error(r):
        return sum((theta(r, t) - x) ** 2 for t, x in data)

    a, b = math.log(2.0), math.log(1e4)
    for _ in range(100):
        c, d = b - (b - a) / 1.618, a + (b - a) / 1.618
        if error(math.exp(c)) < error(math.exp(d)):
            b = d
        else:
            a = c
    r = math.exp(0.5 * (a + b))
    return r, math.degrees(math.sqrt(error(r) / len(data)))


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
    print("| run | model | flips (φ = 90°) | period 2 × (flip₂ − flip₁) | r_e, T from the first flip | r_e fitted to θ(t), t ≤ 20 / whole run (rms) | φ at t = 10, 20, 40 (deg) | s a step (all) | filaments s a step | wall s |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    series = {}
    models = {
        "jeffery-native": "native, ghosts at d/2",
        "jeffery-elastica": "PyElastica, ghosts at d/2",
        "jeffery-centreline": "native, ghosts at Δx/4",
        "jeffery-elastica-centreline": "PyElastica, no ghosts",
    }
    for name, model in models.items():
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
        (r20, e20), (rall, eall) = fitted_aspect_ratio(a, 20.0), fitted_aspect_ratio(a, 1e9)
        fit = f"{r20:.1f} ({e20:.3f}°) / {rall:.1f} ({eall:.3f}°)"
        print(f"| {name} | {model} | {', '.join(f'{x:.2f}' for x in f) or '—'} | {per} | {first} | {fit} | {', '.join(at)} | {step:.2e} | {fil:.2e} | {wall:.0f} |")
    a, b = series["jeffery-native"], series["jeffery-elastica"]
    gap = max(abs(math.degrees(((x[1] - y[1] + math.pi / 2) % math.pi) - math.pi / 2))
              for x, y in zip(a, b) if x[0] <= 40.0)
    print(f"\nWith ghosts at d/2, largest |φ(PyElastica) − φ(native)| for t ≤ 40: {gap:.3f}°")


if __name__ == "__main__":
    main()
