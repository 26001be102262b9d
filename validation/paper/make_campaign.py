"""Writes the paper's study twice, from one list of cases: grid/campaign.toml (the `grid`
thickness rule: the paper's numerics, converged) and nominal/campaign.toml (a filament of
diameter d). Each holds the paper's 24 cases (its table 1), the Δt check and the box check at
the two Re 10 corners, and (grid only) the four φ = 0.053 corners in the paper's own box; each
case at the Δt the speed study chose for its kind (validation/speed-accuracy), run until steady.

    python3 validation/paper/make_campaign.py            # writes both campaigns
    python3 validation/paper/make_campaign.py --costs    # and prints the projected cost
"""
import math
import pathlib
import sys

HERE = pathlib.Path(__file__).parent
RULES = ("grid", "nominal")
T_MAX = 400.0
CHECK_EVERY = 20.0
RECORD_EVERY = 0.2   # time between records (MSER-5's batch: 1 time unit)
SHAPES_EVERY = 20.0  # time between records of the filaments' shapes (a few hundred kB each)


def cox_period(aspect):
    """Jeffery's period T γ̇ = 2π(r_e + 1/r_e), Cox's r_e = 1.24 (L/d)/√ln(L/d)."""
    r = 1.24 * aspect / math.sqrt(math.log(aspect))
    return 2 * math.pi * (r + 1 / r)


# The effective aspect ratio of each rule (validation/thickness): the grid rule's line of
# markers is a cylinder ≈ 2.2 Δx across (L/d 7.1); the nominal rule's has the diameter d
# (L/d 16, whose Jeffery period it reproduces to 0.2 %). The steady window spans two periods.
ASPECT = {"grid": 7.1, "nominal": 16.0}
WINDOW = {rule: round(2 * cox_period(a), 1) for rule, a in ASPECT.items()}

# The chosen Δt of each corner (rule, Re, B̃, φ): validation/speed-accuracy/table.md, the
# cheapest Δt within 1 % of the Δt/2 run and 2× below the first failure. The grid rule at
# Re 0.1, φ 0.106 fails at 2e-3 and has no admissible Δt in the study: it runs at 1e-3, the
# largest that ran. With the wall crossing removed (WALL_IMAGE) it still fails at 2e-3: the
# coupling stops converging at t = 3.47 after the filaments' inextensibility error has grown to
# 2–12 % in their contacts (issue 28, item 8; README, "The crowded cases"). The study's runs end at t = 20:
# the campaign's first case at 8e-3 (nominal, Re 10, B̃ 0.5, φ 0.053) failed at t = 154.08
# (step 19260: a marker thrown to y = 70 after a close contact), so the Re 10, φ 0.053 kinds
# chosen at 8e-3 run at 4e-3 (validation/speed-accuracy/long_runs.md).
CHOSEN = {
    ("nominal", 10.0, 0.5, 0.053): 4e-3, ("nominal", 10.0, 0.005, 0.053): 4e-3,
    ("nominal", 0.1, 0.5, 0.053): 2e-3, ("nominal", 0.1, 0.005, 0.053): 2e-3,
    ("nominal", 10.0, 0.5, 0.106): 4e-3, ("nominal", 10.0, 0.005, 0.106): 4e-3,
    ("nominal", 0.1, 0.5, 0.106): 2e-3, ("nominal", 0.1, 0.005, 0.106): 4e-3,
    ("grid", 10.0, 0.5, 0.053): 4e-3, ("grid", 10.0, 0.005, 0.053): 4e-3,
    ("grid", 0.1, 0.5, 0.053): 2e-3, ("grid", 0.1, 0.005, 0.053): 2e-3,
    ("grid", 10.0, 0.5, 0.106): 4e-3, ("grid", 10.0, 0.005, 0.106): 2e-3,
    ("grid", 0.1, 0.5, 0.106): 1e-3, ("grid", 0.1, 0.005, 0.106): 1e-3,
}
# Wall seconds a strain unit there (the same table, a loaded machine: good to a factor 1.5),
# for the projection only.
# (The three kinds moved from 8e-3 to 4e-3 take twice their cost at 8e-3.)
COST = {
    ("nominal", 10.0, 0.5, 0.053): 6.6, ("nominal", 10.0, 0.005, 0.053): 12.0,
    ("nominal", 0.1, 0.5, 0.053): 15.6, ("nominal", 0.1, 0.005, 0.053): 20.1,
    ("nominal", 10.0, 0.5, 0.106): 11.7, ("nominal", 10.0, 0.005, 0.106): 22.6,
    ("nominal", 0.1, 0.5, 0.106): 94.3, ("nominal", 0.1, 0.005, 0.106): 33.4,
    ("grid", 10.0, 0.5, 0.053): 29.0, ("grid", 10.0, 0.005, 0.053): 25.6,
    ("grid", 0.1, 0.5, 0.053): 85.7, ("grid", 0.1, 0.005, 0.053): 51.6,
    ("grid", 10.0, 0.5, 0.106): 102.9, ("grid", 10.0, 0.005, 0.106): 138.9,
    # 1e-3, never measured to a cost: twice the 2e-3 runs' 85.7 and 51.6 at φ 0.053, scaled
    # by the twice as many filaments.
    ("grid", 0.1, 0.5, 0.106): 4 * 85.7, ("grid", 0.1, 0.005, 0.106): 4 * 51.6,
}


# The kinds whose chosen Δt has no margin below a marker carried through a wall (the grid rule
# at Re 0.1, φ 0.106: through the top wall at step 1307 at Δt 2e-3, whatever the repulsion or
# lubrication): v's stencil at the walls with odd images, under which v vanishes on a wall and
# no marker crossed (fluid.wall_stencil; crowded/README.md). At Δt 1e-3 over t = 2 … 6 it moves
# η_wall by +0.33 % (0.16 combined errors) from the renormalised stencil's.
WALL_IMAGE = {("grid", 0.1, 0.106)}


# The cases of the rigid-fibre figure (Re 0.1, B̃ 0.5, issue 28 item 5) record the contact
# statistics (record.contacts): how often and how closely the filaments meet, against the range
# h_a = d/4 of the lubrication correction. Not the one case completed before the option existed
# (`nominal`, φ 0.053): the lubrication campaign runs its start again to t = 40 with them
# (`nominal-re0p1-b0p5-phi0p053-lub`, whose other records must be the kept case's bit for bit).
CONTACTS_BEFORE = {("nominal", 0.1, 0.5, 0.053)}


def records_contacts(rule, re, bt, phi, extra=""):
    return (re, bt) == (0.1, 0.5) and extra == "" and (rule, re, bt, phi) not in CONTACTS_BEFORE


def kind(re, bt, phi):
    """The corners whose Δt bound a case's: every combination of the corners that bracket its
    Re, B̃ and φ (φ below 0.053 takes φ 0.053's, the less crowded being no less stable)."""
    res = [re] if re in (0.1, 10.0) else [0.1, 10.0]
    bts = [bt] if bt in (0.005, 0.5) else [0.005, 0.5]
    phis = [0.053] if phi <= 0.053 else ([0.106] if phi == 0.106 else [0.053, 0.106])
    return [(r, b, p) for r in res for b in bts for p in phis]


def chosen_dt(rule, re, bt, phi):
    """The smallest chosen Δt of the corners bracketing the case (conservative)."""
    return min(CHOSEN[(rule, *k)] for k in kind(re, bt, phi))


def cost(rule, re, bt, phi):
    """The largest cost a strain unit of those corners, scaled to the chosen Δt."""
    dt = chosen_dt(rule, re, bt, phi)
    return max(COST[(rule, *k)] * CHOSEN[(rule, *k)] / dt for k in kind(re, bt, phi))


# B = B̃ / (π/4 (d/L)² Re) with d/L = 1/16, to three figures (0.5 at Re 0.1: the 1629.7 of
# validation/rigid-suspension; 0.02 at Re 1: the 6.52 of scenes/suspension-reduced.toml).
def bending(re, bt):
    b = bt / (math.pi / 4 / 256 * re)
    return 1629.7 if (re, bt) == (0.1, 0.5) else float(f"{b:.3g}")


def name(re, bt, phi, extra=""):
    f = lambda x: f"{x:g}".replace(".", "p")
    return f"re{f(re)}-b{f(bt)}-phi{f(phi)}{extra}"


GRID = [  # φ = 0.053: η, N1, budget, shapes against B̃ and Re; the corners first
    (0.1, 0.5), (10.0, 0.5), (0.1, 0.02), (10.0, 0.02),
    (1.0, 0.5), (1.0, 0.02), (10.0, 0.05), (1.0, 0.005),
    (10.0, 0.005), (1.0, 0.05), (0.1, 0.005), (0.1, 0.05),
]
PHI = [(re, bt, phi) for phi in (0.0265, 0.0795, 0.106) for bt in (0.5, 0.02)
       for re in (10.0, 0.1)]
assert len(GRID) + len(PHI) == 24
PHIS_ALL = (0.0265, 0.053, 0.0795, 0.106)

BOX = {"-box": ([60, 72, 60], [3.75, 4.5, 3.75]), "-paperbox": ([80, 128, 80], [5.0, 8.0, 5.0])}


def case_dt(rule, re, bt, phi, extra=""):
    """The case's Δt and the suffix its name takes: the Δt check runs at half the chosen Δt
    and is named by it (re10-b0p5-phi0p053-dt0p002)."""
    dt = chosen_dt(rule, re, bt, phi)
    if extra == "-dt":
        dt /= 2
        extra = "-dt" + f"{dt:g}".replace(".", "p")
    return dt, extra


def case(rule, re, bt, phi, extra=""):
    """The campaign's case block under `rule` (its name, parameters, Δt and records)."""
    dt, extra = case_dt(rule, re, bt, phi, extra)
    every = round(RECORD_EVERY / dt)
    s = (f'[[case]]\nname = "{name(re, bt, phi, extra)}"\nfluid.reynolds = {re}\n'
         f'filaments.bending = {bending(re, bt)}\nfilaments.suspension.volume_fraction = {phi}\n'
         f'run.dt = {dt:g}\nrun.steps = {round(T_MAX / dt)}\n'
         f'record.interval = {every}\nrecord.shapes_interval = {every * round(SHAPES_EVERY / RECORD_EVERY)}\n')
    if phi == 0.106:
        # d/4 apart is out of reach at this φ (random sequential addition stops at 0.1005).
        s += "filaments.suspension.min_gap = 0.1\n"
    if (rule, re, phi) in WALL_IMAGE:
        s += 'fluid.wall_stencil = "image"\n'
    if extra in BOX:
        cells, size = BOX[extra]
        s += f"fluid.cells = {cells}\nfluid.size = {size}\n"
    if records_contacts(rule, re, bt, phi, extra):
        s += "record.contacts = true\n"
    return s


def cases(rule):
    """(comment, re, bt, phi, extra): the cases at φ ≤ 0.0795 cheapest first (so that each
    sitting completes as many as it can: a case in progress is carried from one machine to the
    next only as its last checkpoint), then the checks; the costliest (φ 0.106, the paper's box)
    last."""
    main = [(re, bt, 0.053) for re, bt in GRID] + [c for c in PHI if c[2] != 0.106]
    main.sort(key=lambda c: cost(rule, *c))
    out = [("", re, bt, phi, "") for re, bt, phi in main]
    out += [("# Δt check: Δt/2 (a case of its own, to its own steady state).\n", 10.0, bt, 0.053, "-dt")
            for bt in (0.5, 0.02)]
    out += [("# Box check: 1.5× the box in every direction (3.75 × 4.5 × 3.75 L, 3.4× the filaments).\n",
             10.0, bt, 0.053, "-box") for bt in (0.5, 0.02)]
    out += [("", re, bt, phi, "") for re, bt, phi in PHI if phi == 0.106]
    if rule == "grid":
        out += [("# The paper's own box (5 × 8 × 5 L, 80 × 128 × 80, 3455 filaments).\n",
                 re, bt, 0.053, "-paperbox") for re, bt in GRID[:4]]
    return out


HEAD = '''# The paper's 24 cases (its table 1: Re 0.1, 1, 10; B̃ 0.005, 0.02, 0.05, 0.5 at φ = 0.053;
# φ = 0.0265 … 0.106 at Re 0.1 and 10 for B̃ 0.02 and 0.5) under the `{rule}` thickness rule,
# {why}, on the reduced box of
# scenes/suspension-reduced.toml (2.5 × 3 × 2.5 L, the paper's Δx = L/16, 17 nodes, d = L/16,
# ghosts at d/2, lubrication and repulsion on), filaments placed at least d/4 apart and from the
# walls (0.1 d at φ 0.106), implicit coupling (tolerance 1e-3), one core a node. Each case runs
# at the Δt validation/speed-accuracy chose for its kind (the smallest of the corners around
# it), until it is steady over two Jeffery periods of L/d {aspect} (2 × {period:.1f} = {window})
# by the rule of `cosim sweep` (coordinator/src/sweep.rs), judged every {check:g} time units,
# at most to t = {tmax:g}. B = B̃ / (π/4 (d/L)² Re) to three figures. Then the Δt and box checks
# at the two Re 10 corners{extra}. Written by make_campaign.py.
#
#   cosim sweep validation/paper/{rule}/campaign.toml --out validation/paper/{rule}/out --jobs 1
#
# (run again on the same --out to resume; a fresh clone takes the committed cases as done.)
base = "../../../scenes/suspension-reduced.toml"
checkpoint_every = 1000
# Each completed case is kept here (row, scene, report.json, series.csv), to commit.
committed = "cases"
steady = "eta_wall"

[until_steady]
window = {window}
check_every = {check:.1f}

[set]
fluid.threads = 1
filaments.threads = 1
filaments.thickness = "{rule}"
filaments.suspension.min_gap = 0.25
'''

WHY = {"grid": "the paper's numerics converged (its one-shot forcing tends to it)",
       "nominal": "the filament of diameter d (its friction and Jeffery period)"}


def write(rule):
    text = HEAD.format(rule=rule, why=WHY[rule], aspect=ASPECT[rule],
                       period=cox_period(ASPECT[rule]), window=WINDOW[rule],
                       check=CHECK_EVERY, tmax=T_MAX,
                       extra=", the costliest (φ 0.106) last, and the four φ 0.053 corners in "
                       "the paper's own box" if rule == "grid" else ", the costliest (φ 0.106) last")
    blocks = [comment + case(rule, re, bt, phi, extra) for comment, re, bt, phi, extra in cases(rule)]
    path = HERE / rule / "campaign.toml"
    path.parent.mkdir(exist_ok=True)
    path.write_text(text + "\n" + "\n".join(blocks))
    return path


LUB_HEAD = """# The rigid-fibre figure's other half (the paper's figure rigid, issue 28 item 5) under the
# `{rule}` rule: Re 0.1, B̃ 0.5 at the four φ without the lubrication correction, each from the
# same start (seed, placement, Δt) as its campaign's case with it ({rule}/campaign.toml), run as
# those are, until steady over {window} (the same rule, window and checks), at most to t = {tmax:g}.
# figures.py compares the steady means with and without. Every case records the contact
# statistics (record.contacts).{repeat} Written by make_campaign.py.
#
#   cosim sweep validation/paper/lubrication/{rule}/campaign.toml --out validation/paper/lubrication/{rule}/out --jobs 1
base = "../../../../scenes/suspension-reduced.toml"
checkpoint_every = 1000
committed = "cases"
steady = "eta_wall"

[until_steady]
window = {window}
check_every = {check:.1f}

[set]
fluid.threads = 1
filaments.threads = 1
filaments.thickness = "{rule}"
filaments.suspension.min_gap = 0.25
filaments.interactions.lubrication = false
"""
LUB_REPEAT = """ The one case with lubrication,
# `re0p1-b0p5-phi0p053-lub`, repeats the campaign's case of that name, completed before the
# statistics existed, to give them (figures.py checks that its other records are the kept
# case's, bit for bit)."""


# The order the lubrication cases run in: first φ 0.053, whose cases with lubrication completed
# first under both rules, so that the first pair to compare lands first.
LUB_ORDER = (0.053, 0.0265, 0.0795, 0.106)
assert sorted(LUB_ORDER) == sorted(PHIS_ALL)


def write_lubrication(rule):
    blocks = []
    for phi in LUB_ORDER:
        c = case(rule, 0.1, 0.5, phi).replace(f'name = "{name(0.1, 0.5, phi)}"',
                                               f'name = "{name(0.1, 0.5, phi)}-nolub"')
        if "record.contacts" not in c:
            c += "record.contacts = true\n"
        blocks.append(c)
        if (rule, 0.1, 0.5, phi) in CONTACTS_BEFORE:
            blocks.append(c.replace("-nolub", "-lub") + "filaments.interactions.lubrication = true\n")
    repeat = any(r == rule for r, *_ in CONTACTS_BEFORE)
    path = HERE / "lubrication" / rule / "campaign.toml"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(LUB_HEAD.format(rule=rule, window=WINDOW[rule], check=CHECK_EVERY, tmax=T_MAX,
                                    repeat=LUB_REPEAT if repeat else "") + "\n" + "\n".join(blocks))
    return path


BOX_HEAD = """# The box check of the `{rule}` campaign ({rule}/campaign.toml, issue 28 item 7) run beside it:
# its two cases (Re 10, B̃ 0.5 and 0.02, φ 0.053 in 1.5× the box: 3.75 × 4.5 × 3.75 L, 4.5 L high
# against 3 L, 3.4× the filaments), the same blocks, the same base and settings, so the same
# scenes. Each completed case is kept in the campaign's own cases/ folder, where its sweep takes
# it as done (a case's scene is checked there, also by a sweep already running when it is kept);
# the campaign queues them late, and what sets the stress budget waits for them. Written by
# make_campaign.py.
#
#   cosim sweep validation/paper/box/{rule}/campaign.toml --out validation/paper/box/{rule}/out --jobs 1
#
"""


RIGID_HEAD = """# The rigid-fibre figure's cases with the lubrication correction (issue 28 item 5) from the
# `{rule}` campaign ({rule}/campaign.toml), run beside it: Re 0.1, B̃ 0.5 at the φ whose cases
# have not yet run there ({phis}), in the order the lubrication campaign runs
# their partners without it (lubrication/{rule}/), so that each pair lands together instead of
# late in the campaign's queue. The same blocks, base and settings, so the same scenes; each
# completed case is kept in the campaign's own cases/ folder, where its sweep takes it as done
# (a case's scene is checked there, also by a sweep already running when it is kept). Written
# by make_campaign.py.
#
#   cosim sweep validation/paper/rigid/{rule}/campaign.toml --out validation/paper/rigid/{rule}/out --jobs 1
#
"""

# The φ of the rigid-fibre cases with lubrication that each rule's campaign had not run when
# their side campaign started (the rest are in {rule}/cases).
RIGID_PHIS = {"grid": (0.0265, 0.0795, 0.106), "nominal": (0.0795, 0.106)}


def side_body(rule, committed):
    """`rule`'s campaign settings (HEAD without its comment) for a campaign one folder deeper,
    keeping its cases in `committed`."""
    text = HEAD.format(rule=rule, why=WHY[rule], aspect=ASPECT[rule],
                       period=cox_period(ASPECT[rule]), window=WINDOW[rule],
                       check=CHECK_EVERY, tmax=T_MAX, extra="")
    body = text[text.index("base = "):]
    for old, new in (('base = "../../../', 'base = "../../../../'),
                     ('committed = "cases"', f'committed = "{committed}"')):
        assert old in body
        body = body.replace(old, new)
    return body


def write_side(rule, folder, head, keep):
    """The cases of `rule`'s campaign for which `keep(re, bt, phi, extra)` returns a sort key
    (None: left out), in the order of the keys, as a campaign of their own in `folder`/`rule`,
    kept in the same cases/ folder as the campaign's."""
    body = side_body(rule, f"../../{rule}/cases")
    chosen = [(keep(re, bt, phi, extra), comment + case(rule, re, bt, phi, extra))
              for comment, re, bt, phi, extra in cases(rule)]
    blocks = [b for k, b in sorted((k, b) for k, b in chosen if k is not None)]
    path = HERE / folder / rule / "campaign.toml"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(head + body + "\n" + "\n".join(blocks))
    return path, len(blocks)


def write_box(rule):
    """The box cases of `rule`'s campaign as a campaign of their own, kept in the same folder."""
    path, n = write_side(rule, "box", BOX_HEAD.format(rule=rule),
                         lambda re, bt, phi, extra: (-bt,) if extra == "-box" else None)
    assert n == 2
    return path


def write_rigid(rule):
    """The rigid-fibre cases with lubrication not yet run by `rule`'s campaign, beside it, in
    the lubrication campaign's order."""
    phis = RIGID_PHIS[rule]
    order = [phi for phi in LUB_ORDER if phi in phis]
    path, n = write_side(rule, "rigid", RIGID_HEAD.format(rule=rule, phis=", ".join(f"φ {p:g}" for p in order)),
                         lambda re, bt, phi, extra: (order.index(phi),)
                         if (re, bt, extra) == (0.1, 0.5, "") and phi in order else None)
    assert n == len(phis)
    return path


SEED_HEAD = """# A second placement (seed 2) of the one rigid-fibre pair whose steady means disagree by more
# than their errors: `grid`, Re 0.1, B̃ 0.5, φ 0.0265, with the lubrication correction
# (grid/cases/re0p1-b0p5-phi0p0265, η_wall 1.5567 ± 0.0092) and without it
# (lubrication/grid/cases/re0p1-b0p5-phi0p0265-nolub, 1.5921 ± 0.0092): 2.7 combined errors,
# of the opposite sign to the paper's, with the same gap distributions. The same two cases from
# another random placement, run as the campaign's (same blocks, rule, window and checks, until
# steady). The case with the correction against seed 1's tests the error bars themselves (two
# samples of one steady state); the pair tells whether the difference follows the correction or
# the sample. Written by make_campaign.py.
#
#   cosim sweep validation/paper/seed/grid/campaign.toml --out validation/paper/seed/grid/out --jobs 1
#
"""
SEED = 2


def write_seed():
    """The `grid` campaign's Re 0.1, B̃ 0.5, φ 0.0265 case (SEED_HEAD's) from placement seed
    SEED, with and without the lubrication correction, as a campaign of its own (its own
    cases/ folder)."""
    rule, phi = "grid", 0.0265
    body = side_body(rule, "cases")
    c = case(rule, 0.1, 0.5, phi)
    own = f'name = "{name(0.1, 0.5, phi)}"'
    assert own in c
    blocks = []
    for suffix, lubrication in (("", None), ("-nolub", "false")):
        b = c.replace(own, f'name = "{name(0.1, 0.5, phi)}-seed{SEED}{suffix}"')
        b += f"filaments.suspension.seed = {SEED}\n"
        if lubrication:
            b += f"filaments.interactions.lubrication = {lubrication}\n"
        blocks.append(b)
    path = HERE / "seed" / rule / "campaign.toml"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(SEED_HEAD + body + "\n" + "\n".join(blocks))
    return path


PAPER_DT_HEAD = """# Where the paper's own numbers sit (issue 28, item 9): the corner Re 1, B̃ 0.02, φ 0.053 (the base
# scene) from the same start to t = 1, with the paper's one-shot forcing at its Δt = 1e-5
# (`grid` rule: the markers' own thickness, as the paper's) against the implicit coupling under
# `grid` and `nominal` at Δt 1e-3; figures.py compares them over t = 0.5 … 1. Written by
# make_campaign.py.
#
#   cosim sweep validation/paper/paper-dt/campaign.toml --out validation/paper/paper-dt/out --jobs 1
base = "../../../scenes/suspension-reduced.toml"
checkpoint_every = 10000
committed = "cases"
steady = "eta_wall"

[set]
fluid.threads = 1
filaments.threads = 1
filaments.suspension.min_gap = 0.25
"""
PAPER_DT = [  # name, scheme, thickness, Δt
    ("explicit-grid-dt1e-5", "explicit", "grid", 1e-5),
    ("implicit-grid-dt1e-3", "implicit", "grid", 1e-3),
    ("implicit-nominal-dt1e-3", "implicit", "nominal", 1e-3),
]


def write_paper_dt():
    blocks = [f'[[case]]\nname = "{n}"\ncoupling.scheme = "{scheme}"\nfilaments.thickness = "{rule}"\n'
              f"run.dt = {dt:g}\nrun.steps = {round(1.0 / dt)}\nrecord.interval = {round(0.01 / dt)}\n"
              f"record.shapes_interval = {round(0.5 / dt)}\n"
              for n, scheme, rule, dt in PAPER_DT]
    path = HERE / "paper-dt" / "campaign.toml"
    path.parent.mkdir(exist_ok=True)
    path.write_text(PAPER_DT_HEAD + "\n" + "\n".join(blocks))
    return path


def projection(rule):
    """Wall hours of each case at the first check and at t = 400, one core a node, and whether
    its result is kept in the campaign's cases/ (done): (name, first, t_max, done). A case
    costs its corners' cost a strain unit scaled to the Δt it runs at."""
    rows = []
    first = math.ceil(WINDOW[rule] / CHECK_EVERY) * CHECK_EVERY
    for _, re, bt, phi, extra in cases(rule):
        dt, suffix = case_dt(rule, re, bt, phi, extra)
        c = cost(rule, re, bt, phi) * chosen_dt(rule, re, bt, phi) / dt
        if extra == "-box":
            c *= 3.4
        if extra == "-paperbox":
            c *= 3455 / 324
        n = name(re, bt, phi, suffix)
        done = (HERE / rule / "cases" / n / "row.json").is_file()  # committed, as figures.py's kept()
        rows.append((n, c * first / 3600, c * T_MAX / 3600, done))
    return rows


if __name__ == "__main__":
    for rule in RULES:
        print(write(rule))
    for rule in RULES:
        print(write_lubrication(rule))
    print(write_paper_dt())
    for rule in RULES:
        print(write_box(rule))
    for rule in RULES:
        print(write_rigid(rule))
    print(write_seed())
    if "--costs" in sys.argv:
        for rule in RULES:
            rows = projection(rule)
            print(f"{rule}: window {WINDOW[rule]}; wall hours a case, at its first check … at t = {T_MAX:g}")
            for n, lo, hi, done in rows:
                print(f"  {n:32s} {lo:7.1f} … {hi:7.1f}{'  (done)' if done else ''}")
            for label, keep in (("", lambda r: True), ("left ", lambda r: not r[3])):
                box = [r for r in rows if keep(r) and "paperbox" not in r[0]]
                print(f"  {label}total (without the paper's box, {len(box)} cases) "
                      f"{sum(r[1] for r in box):.0f} … {sum(r[2] for r in box):.0f}")
