"""Writes campaign.toml: the speed-accuracy study of issue 26, the campaign's corners
(Re 0.1 and 10 x B~ 0.005 and 0.5 x phi 0.053 and 0.106) under both thickness rules
(grid, nominal), each at dt = 1e-3, 2e-3, 4e-3, ... 3.2e-2, from the same start to t = T_END,
averaged over t = T_FROM ... T_END by analyse.py.

    python3 validation/speed-accuracy/make_campaign.py
    cosim sweep validation/speed-accuracy/campaign.toml --out validation/speed-accuracy/out --jobs 2
    python3 validation/speed-accuracy/analyse.py OUT

With --remaining, only the cases results.csv does not hold as completed or failed (a case to
rerun is kept): on a new machine the study goes on from its committed rows.
"""
import csv
import math
import pathlib
import sys

T_END = 6.0
T_FROM = 2.0
DTS = (1e-3, 2e-3, 4e-3, 8e-3, 1.6e-2, 3.2e-2)
RULES = ("nominal", "grid")
CORNERS = [(re, bt, phi) for phi in (0.053, 0.106) for re in (10.0, 0.1) for bt in (0.5, 0.005)]


def bending(re, bt):
    """B = B~ / (pi/4 (d/L)^2 Re) with d/L = 1/16, as validation/paper/make_campaign.py."""
    b = bt / (math.pi / 4 / 256 * re)
    return 1629.7 if (re, bt) == (0.1, 0.5) else float(f"{b:.3g}")


def tag(x):
    return f"{x:g}".replace(".", "p").replace("-", "m")


def name(rule, re, bt, phi, dt):
    return f"{rule}-re{tag(re)}-b{tag(bt)}-phi{tag(phi)}-dt{tag(dt)}"


def case(rule, re, bt, phi, dt):
    steps = round(T_END / dt)
    # A record every 0.05 time units (at least every step).
    interval = max(1, round(0.05 / dt))
    s = (f'[[case]]\nname = "{name(rule, re, bt, phi, dt)}"\n'
         f'filaments.thickness = "{rule}"\nfluid.reynolds = {re}\n'
         f"filaments.bending = {bending(re, bt)}\nfilaments.suspension.volume_fraction = {phi}\n"
         f"run.dt = {dt}\nrun.steps = {steps}\nrecord.interval = {interval}\n")
    if phi == 0.106:
        # d/4 apart is out of reach at this phi (random sequential addition stops at 0.1005).
        s += "filaments.suspension.min_gap = 0.1\n"
    return s


HEAD = f'''# The speed-accuracy study of issue 26: the paper campaign's corners (Re 0.1 and 10 x
# B~ 0.005 and 0.5 x phi 0.053 and 0.106) under both thickness rules, each from the same start
# (seed 1) at dt = {", ".join(f"{d:g}" for d in DTS)} to t = {T_END:g}, on the campaign's reduced
# box (scenes/suspension-reduced.toml, one thread a node, filaments at least d/4 apart, 0.1 d at
# phi 0.106), implicit coupling at tolerance 1e-3. analyse.py averages t = {T_FROM:g} ... {T_END:g}.
# Written by make_campaign.py.
#
#   cosim sweep validation/speed-accuracy/campaign.toml --out validation/speed-accuracy/out --jobs 2
base = "../../scenes/suspension-reduced.toml"
checkpoint_every = 2000
steady = "eta_wall"

[set]
fluid.threads = 1
filaments.threads = 1
filaments.suspension.min_gap = 0.25
'''

# Cheapest first within a kind, kinds in the order of CORNERS, and the costly dt = 1e-3 runs
# of every kind after all the others: a failure at large dt and the chosen dt of each kind
# show early; 1e-3 is needed only as the dt/2 run of a kind whose chosen dt is 2e-3.
def done():
    """The cases that results.csv holds as completed or failed."""
    path = pathlib.Path(__file__).with_name("results.csv")
    if not path.exists():
        return set()
    return {r["case"] for r in csv.DictReader(open(path)) if r["status"] in ("completed", "failed")}


if __name__ == "__main__":
    remaining = "--remaining" in sys.argv[1:]
    skip = done() if remaining else set()
    order = [(c, rule, dt) for last in (False, True) for c in CORNERS for rule in RULES
             for dt in reversed(DTS) if (dt == min(DTS)) == last]
    blocks = [case(rule, *c, dt) for c, rule, dt in order if name(rule, *c, dt) not in skip]
    out = "campaign-remaining.toml" if remaining else "campaign.toml"
    pathlib.Path(__file__).with_name(out).write_text(HEAD + "\n" + "\n".join(blocks))
    print(f"{out}: {len(blocks)} cases")
