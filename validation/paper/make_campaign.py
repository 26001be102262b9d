"""Writes campaign.toml: the paper's 24 cases (its table 1) and the box and resolution checks,
in the order that establishes the most trends first.

    python3 validation/paper/make_campaign.py
"""
import math
import pathlib

RE = (0.1, 1.0, 10.0)
# B = B̃ / (π/4 (d/L)² Re) with d/L = 1/16, to three figures (0.5 at Re 0.1: the 1629.7 of
# validation/rigid-suspension; 0.02 at Re 1: the 6.52 of scenes/suspension-reduced.toml).
def bending(re, bt):
    b = bt / (math.pi / 4 / 256 * re)
    return 1629.7 if (re, bt) == (0.1, 0.5) else float(f"{b:.3g}")

def name(re, bt, phi, extra=""):
    f = lambda x: f"{x:g}".replace(".", "p")
    return f"re{f(re)}-b{f(bt)}-phi{f(phi)}{extra}"

GRID = [  # φ = 0.053: η, N1, budget, shapes against B̃ and Re
    (0.1, 0.5), (10.0, 0.5), (0.1, 0.02), (10.0, 0.02),
    (1.0, 0.5), (1.0, 0.02), (10.0, 0.05), (1.0, 0.005),
    (10.0, 0.005), (1.0, 0.05), (0.1, 0.005), (0.1, 0.05),
]
PHI = [(re, bt, phi) for phi in (0.106, 0.0265, 0.0795) for bt in (0.5, 0.02) for re in (10.0, 0.1)]

def case(re, bt, phi, extra="", more=""):
    s = (f'[[case]]\nname = "{name(re, bt, phi, extra)}"\nfluid.reynolds = {re}\n'
         f'filaments.bending = {bending(re, bt)}\nfilaments.suspension.volume_fraction = {phi}\n')
    if phi == 0.106:
        # d/4 apart is out of reach at this φ (random sequential addition stops at 0.1005).
        s += "run.dt = 0.001\nrun.steps = 100000\nrecord.interval = 100\nfilaments.suspension.min_gap = 0.1\n"
    return s + more

DT = ("# Resolution check in time: Δt halved, to t = 20 (compared over a common window). Not in space: the nominal thickness rule is\n"
      "# calibrated at d = Δx only, so Δx cannot change with d = L/16 kept (validation/thickness;\n"
      "# the grid check of validation/rheology used the grid rule).\n")
BOX = "# Box check: 1.5× the box in every direction (3.75 × 4.5 × 3.75 L, 3.4× the filaments).\n"

HEAD = '''# The paper's 24 cases (its table 1: Re 0.1, 1, 10; B̃ 0.005, 0.02, 0.05, 0.5 at φ = 0.053;
# φ = 0.0265 … 0.106 at Re 0.1 and 10 for B̃ 0.02 and 0.5) on the reduced box of
# scenes/suspension-reduced.toml (2.5 × 3 × 2.5 L, the paper's Δx = L/16, 17 nodes, d = L/16,
# ghosts at d/2, lubrication and repulsion on), filaments placed at least d/4 apart and from the
# walls (out of the Morse repulsion's reach: touching neighbours at t = 0 tore filaments apart at
# the first step at Re 10, README), with the nominal thickness rule and the implicit
# coupling (tolerance 1e-3), Δt = 2e-3 to t = 100 (Δt = 1e-3 at φ = 0.106, as
# validation/rigid-suspension found it needs). B = B̃ / (π/4 (d/L)² Re) to three figures (the
# results table gives the B̃ each case ran). In the order that establishes the most trends
# first: the corners of the (Re, B̃) grid at φ = 0.053, the time-resolution checks of two of them
# at Re 10, the rest of the grid, the box checks, then φ. Written by make_campaign.py.
#
#   cosim sweep validation/paper/campaign.toml --out validation/paper/out
#
# (run again on the same --out to resume; validation/paper/README.md has the results.)
base = "../../scenes/suspension-reduced.toml"
checkpoint_every = 1000
# Each completed case is kept here (row, scene, report.json, series.csv), to commit: a sweep on
# a fresh clone takes the kept cases as done.
committed = "cases"
steady = "eta_wall"

[set]
# One core a case, two cases at once (the base scene computes each node on two threads).
fluid.threads = 1
filaments.threads = 1
run.steps = 50000
run.dt = 0.002
filaments.thickness = "nominal"
filaments.suspension.min_gap = 0.25
record.interval = 50
'''

blocks = [case(re, bt, 0.053) for re, bt in GRID[:4]]
blocks += [DT + case(10.0, bt, 0.053, "-dt1e-3", "run.dt = 0.001\nrun.steps = 20000\nrecord.interval = 50\n")
           for bt in (0.5, 0.02)]
blocks += [case(re, bt, 0.053) for re, bt in GRID[4:]]
blocks += [BOX + case(10.0, bt, 0.053, "-box", "fluid.cells = [60, 72, 60]\nfluid.size = [3.75, 4.5, 3.75]\n")
           for bt in (0.5, 0.02)]
blocks += [case(*c) for c in PHI]
assert len(GRID) + len(PHI) == 24
pathlib.Path(__file__).with_name("campaign.toml").write_text(HEAD + "\n" + "\n".join(blocks))
