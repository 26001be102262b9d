"""Jeffery period of one filament from a cosim run: the orientation angle φ of the end-to-end
vector in the shear plane (x, y) against time, from the /filaments records of run.mcap.

    python3 validation/jeffery/analyse.py OUT/run.mcap [more.mcap ...]

Prints, per run: the times at which the filament passes the normal to the flow (φ = 90°,
the flips), the period 2 × the time between successive flips, for γ̇ = 1. A run that has not flipped twice reports the rate dφ/dt it reached instead.
"""
import json
import math
import sys

from mcap.reader import make_reader


def angles(path):
    out = []
    with open(path, "rb") as f:
        reader = make_reader(f)
        for _, _, message in reader.iter_messages(topics=["/filaments"]):
            scene = json.loads(message.data)
            points = scene["entities"][0]["lines"][0]["points"]
            a, b = points[0], points[-1]
            dx, dy = b["x"] - a["x"], b["y"] - a["y"]
            # Orientation modulo π (a rod has no head), in (0, π): φ = 90° normal to the flow.
            phi = math.atan2(dy, dx) % math.pi
            out.append((message.log_time * 1e-9, phi))
    return out


def flips(series):
    """Times at which φ crosses 90° going down (the filament turns clockwise in u = γ̇ y)."""
    times = []
    for (t0, p0), (t1, p1) in zip(series, series[1:]):
        if p0 > math.pi / 2 >= p1 and p0 - p1 < math.pi / 2:
            times.append(t0 + (t1 - t0) * (p0 - math.pi / 2) / (p0 - p1))
    return times


def main():
    for path in sys.argv[1:]:
        series = angles(path)
        crossings = flips(series)
        print(f"{path}: {len(series)} records, t = {series[0][0]:.3f} .. {series[-1][0]:.3f}")
        print(f"  flips (φ = 90°) at t = {[round(t, 3) for t in crossings]}")
        if len(crossings) >= 2:
            periods = [2 * (b - a) for a, b in zip(crossings, crossings[1:])]
            print(f"  period T (γ̇ = 1) = {periods}")
        else:
            (t0, p0), (t1, p1) = series[-2], series[-1]
            print(f"  φ = {math.degrees(p1):.2f}° at t = {t1:.3f}, dφ/dt = {(p1 - p0) / (t1 - t0):.4f}")


if __name__ == "__main__":
    main()
