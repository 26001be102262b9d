"""The paper's figures and trends (its figures named by their LaTeX labels: fig_visc, fig_budg,
e2e, coloc, bendenergy, normal, viscvf, vf_sc, orientation) under both thickness rules, from what the campaigns committed
(validation/paper/{grid,nominal}/cases/<case>/: row.json, report.json, series.csv,
shapes.csv), so that it runs on a fresh clone. Prints, in Markdown: the state of each campaign,
its results table (with the momentum balance, flagged beyond 2 %), the checks (Δt/2, the box
1.5×, the paper's box) and the trends table (trend | the paper | grid | nominal | reproduced
with the paper's thickness | holds for a filament of diameter d). Also the rigid-fibre comparison with and without lubrication
(validation/paper/lubrication/{grid,nominal}/cases), with a second placement of its φ 0.0265
pair under `grid` (validation/paper/seed/grid/cases). Draws figures.png, n1_phi.png, shapes.png (the paper's
figure coloc), rigid.png and transients.png beside this script.

    python3 validation/paper/figures.py

A difference counts when it exceeds twice the combined standard error of the two means (each
the larger of `cosim report`'s batch means and the autocorrelation-time estimate, over each
case's steady window; the paper-dt comparison, over a fixed short window, uses the batch means
alone); a trend whose differences all
have the paper's sign but do not all count is "within errors". A trend is "not established"
while one of its cases has not run or has not reached its steady state (the row's `ended`).
"""
import csv
import json
import math
import pathlib
import re

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

HERE = pathlib.Path(__file__).resolve().parent
RULES = ("grid", "nominal")
RES = (0.1, 1.0, 10.0)
BTS = (0.005, 0.02, 0.05, 0.5)
PHIS = (0.0265, 0.053, 0.0795, 0.106)
CHECKS = ("-dt", "-box", "-paperbox")
BALANCE = 0.02  # |η_stress/η_wall − 1| flagged beyond this


def campaign_cases(rule):
    """The case names of a campaign, in its order."""
    text = (HERE / rule / "campaign.toml").read_text()
    return re.findall(r'^name = "([^"]+)"', text, flags=re.M)


# The row's columns whose errors are checked against the series' autocorrelation, and the
# series.csv column each is the window mean of (bending_energy: of it times a constant).
ERROR_COLUMNS = {
    "eta_wall": "eta_wall", "eta_stress": "eta_stress", "eta_filaments": "eta_filaments",
    "eta_reynolds": "eta_reynolds", "n1": "n1", "n2": "n2",
    "end_to_end": "filaments.mean_end_to_end", "orientation_deg": "filaments.mean_orientation_deg",
    "bending_energy": "filaments.curvature_integral",
}
# (case, column, autocorrelation error / batch-means error) of every row read: the check.
ERROR_RATIOS = []
# (case, the window's length in autocorrelation times of η_wall).
WINDOW_LENGTHS = []
# The quantities whose drift over each steady window is measured (drift_check): the row's
# column and how its record-by-record series is made from series.csv.
DRIFT_COLUMNS = {
    "eta_wall": lambda w: w["eta_wall"],
    "n1": lambda w: w["n1"],
    "share_with_contacts": lambda w: [1 - (1 + r) / e for e, r in zip(w["eta_wall"], w["eta_reynolds"])],
    "filament_share": lambda w: [f / e for e, f in zip(w["eta_wall"], w["eta_filaments"])],
    "end_to_end": lambda w: w["filaments.mean_end_to_end"],
    "bending_energy": lambda w: w["filaments.curvature_integral"],
    "orientation_deg": lambda w: w["filaments.mean_orientation_deg"],
}
# (campaign/case, column, z): the two halves' means apart in combined errors, each half's from
# 5 batch means, as the sweep judges η_wall (coordinator/src/sweep.rs, `judge`).
DRIFTS = []
DRIFT_ERRORS = 3.0  # the sweep's DRIFT_ERRORS


def tau_int(v, c=5.0):
    """The integrated autocorrelation time τ = 1 + 2 Σ_{k ≤ M} ρ(k) of the series `v`, in
    records, with the automatic window: the smallest M ≥ c τ(M) (Madras & Sokal 1988, J. Stat.
    Phys. 50, 109, in emcee's convention: their c = 10). Var(mean) = τ σ² / n. The same as
    `cosim report`'s (coordinator/src/report.rs, autocorrelation_time), for the committed rows
    written before it reported τ."""
    import numpy as np
    x = np.asarray(v, dtype=float)
    x = x - x.mean()
    n = len(x)
    f = np.fft.rfft(x, 2 * n)
    acf = np.fft.irfft(f * np.conj(f))[:n]
    if acf[0] == 0:
        return 1.0
    rho = acf / acf[0]
    tau = 1.0
    for m in range(1, n):
        tau += 2 * rho[m]
        if m >= c * tau:
            break
    return max(tau, 1.0)


def autocorrelation_error(v, tau=None):
    """Standard error of the mean of `v` from its integrated autocorrelation time `tau`
    (tau_int's, when not given)."""
    n = len(v)
    m = sum(v) / n
    var = sum((x - m) ** 2 for x in v) / (n - 1)
    return math.sqrt((tau_int(v) if tau is None else tau) * var / n)


def label(r):
    """campaign/case of a kept row (e.g. lubrication/grid/re0p1-b0p5-phi0p053-nolub)."""
    return f"{r['dir'].parent.parent.relative_to(HERE)}/{r['case']}"


def window_series(r):
    """The records of a row's series.csv within its window, by column."""
    path = r["dir"] / "series.csv"
    if not path.is_file() or not isinstance(r.get("window_from"), (int, float)):
        return None
    rows = [x for x in csv.DictReader(open(path))
            if r["window_from"] <= float(x["time"]) <= r["window_to"]]
    return {k: [float(x[k]) for x in rows] for k in rows[0]} if len(rows) >= 20 else None


def conservative_errors(r):
    """Each mean's error as the larger of two estimates from the same window: `cosim report`'s
    10 batch means (in the row) and the integrated autocorrelation time. Both run low on a
    window of a few tens of correlation times (the τ estimate by 10–45 % at 13–38 τ, on AR(1)
    series; batches of a few τ each likewise), and each scatters by tens of percent, so the
    larger is the safer (errors_check prints their ratio). Also the errors of the shares."""
    w = window_series(r)
    if w is None:
        return
    for col, series_col in ERROR_COLUMNS.items():
        v, batch = w.get(series_col), r.get(col + "_err")
        if v is None or not isinstance(r.get(col), float) or not isinstance(batch, float):
            continue
        scale = 1.0
        if col == "bending_energy":
            mean = sum(v) / len(v)
            scale = r[col] / mean if mean else 0.0
        tau = tau_int(v)
        auto = abs(scale) * autocorrelation_error(v, tau)
        if batch > 0:
            ERROR_RATIOS.append((r["case"], col, auto / batch))
        if col == "eta_wall":
            WINDOW_LENGTHS.append((label(r), len(v) / tau))
        r[col + "_err_batches"] = batch
        r[col + "_err"] = max(batch, auto)
    if settled(r):
        for col, make in DRIFT_COLUMNS.items():
            try:
                v = make(w)
            except KeyError:
                continue
            z = halves_drift(v)
            if math.isfinite(z):
                DRIFTS.append((label(r), col, z))
    if "eta_wall" in w and "eta_reynolds" in w and isinstance(r.get("eta_wall"), float):
        # The share 1 − (1 + η_Re)/η_wall of the two means, linearised about them record by
        # record (δs = (1 + η_Re) δη_wall/η_wall² − δη_Re/η_wall), so that its error keeps the
        # correlation of the two terms.
        ew, er = r["eta_wall"], r["eta_reynolds"]
        q = [(1 + er) * a / ew ** 2 - b / ew for a, b in zip(w["eta_wall"], w["eta_reynolds"])]
        r["share_with_contacts_err"] = max(batch_mean(q)[1], autocorrelation_error(q))
        if "eta_filaments" in w and isinstance(r.get("eta_filaments"), float):
            # The stresslets' share η_f/η_wall linearised likewise: δs = δη_f/η_wall − η_f δη_wall/η_wall².
            ef = r["eta_filaments"]
            q = [f / ew - ef * a / ew ** 2 for a, f in zip(w["eta_wall"], w["eta_filaments"])]
            r["filament_share_err"] = max(batch_mean(q)[1], autocorrelation_error(q))


# folder → its row, read once (so that each case enters ERROR_RATIOS, WINDOW_LENGTHS and
# DRIFTS once, whichever section reads it first).
ROWS = {}
# The folders whose cases the error and drift sections count: the two campaigns (with their
# box checks), the lubrication campaigns and the second placement.
COUNTED = ("grid", "nominal", "lubrication/grid", "lubrication/nominal", "seed/grid")


def load_row(folder):
    """The row of the case kept in `folder` (None if it has none), with its folder, its shares
    and the conservative errors of its means."""
    folder = pathlib.Path(folder)
    if folder not in ROWS:
        ROWS[folder] = read_row(folder) if (folder / "row.json").exists() else None
    return ROWS[folder]


def kept(rule):
    """name → row of every committed case of a campaign, with its folder."""
    rows = {}
    for f in sorted((HERE / rule / "cases").glob("*/row.json")):
        r = load_row(f.parent)
        rows[r["case"]] = r
    return rows


def read_row(folder):
    """A kept case's row.json with its folder, its two shares and their errors (see load_row)."""
    r = json.load(open(folder / "row.json"))
    r["dir"] = folder
    if isinstance(r.get("eta_wall"), float) and isinstance(r.get("eta_reynolds"), float):
        # All of η_wall that is neither viscous nor Reynolds: over a steady window the
        # stresslets plus the contacts' direct stress (balance/README.md), as the paper's
        # filament share counts "lubrication and collision forces". Its error comes from
        # the series (conservative_errors); without one, from η_wall's alone.
        r["share_with_contacts"] = 1 - (1 + r["eta_reynolds"]) / r["eta_wall"]
        r["share_with_contacts_err"] = (1 + r["eta_reynolds"]) * (r.get("eta_wall_err") or 0) / r["eta_wall"] ** 2
    if isinstance(r.get("filament_share"), float) and r.get("eta_filaments") and r.get("eta_wall"):
        # Without a series: the two errors as if independent (an overestimate: the
        # stresslets and the wall stress fluctuate together).
        r["filament_share_err"] = r["filament_share"] * math.hypot(
            (r.get("eta_filaments_err") or 0) / r["eta_filaments"], (r.get("eta_wall_err") or 0) / r["eta_wall"])
    conservative_errors(r)
    return r


def settled(r):
    return isinstance(r.get("ended"), str) and r["ended"].startswith("steady")


def key(r):
    return (float(r["reynolds"]), round(float(r["bending_tilde"]), 3), float(r["volume_fraction"]))


def grid_rows(rows):
    """(Re, B̃, φ) → row of the paper's cases (no checks)."""
    return {key(r): r for n, r in rows.items() if not any(c in n for c in CHECKS) and "-nolub" not in n}


class Rule:
    """One campaign's rows and the cases a trend read (to say whether it is established)."""

    def __init__(self, rule):
        self.rule = rule
        self.all = kept(rule)
        self.rows = grid_rows(self.all)
        self.used, self.missing = set(), set()

    def get(self, re_, bt, phi, col):
        r = self.rows.get((re_, bt, phi))
        if r is None:
            self.missing.add((re_, bt, phi))
            return None
        self.used.add((re_, bt, phi))
        if r.get(col) is None:
            return None
        err = r.get(col + "_err")
        return r[col], (err if isinstance(err, float) else 0.0)

    def series(self, col, fixed, over):
        """(x, mean, err) over `over` ("bt", "re" or "phi") with the other two fixed."""
        out = []
        for x in {"bt": BTS, "re": RES, "phi": PHIS}[over]:
            re_, bt, phi = fixed.get("re"), fixed.get("bt"), fixed.get("phi")
            k = {"bt": (re_, x, phi), "re": (x, bt, phi), "phi": (re_, bt, x)}[over]
            v = self.get(*k, col)
            if v is not None:
                out.append((x, *v))
        return out

    def established(self, verdict):
        """The verdict, or why it is not established yet (cases not run or not steady)."""
        unsteady = [k for k in self.used if not settled(self.rows[k])]
        out = verdict
        if self.missing or unsteady:
            out = (f"not established ({len(self.missing)} case(s) not run, {len(unsteady)} not steady)"
                   + (f"; so far: {verdict}" if verdict != "not run yet" else ""))
        self.used.clear()
        self.missing.clear()
        return out


def judge(pairs, sign=+1):
    """pairs: [(a, b)] of (mean, err) where the paper says b − a has `sign`."""
    if not pairs:
        return "not run yet"
    counts, agrees = [], []
    for (ma, ea), (mb, eb) in pairs:
        agrees.append(sign * (mb - ma) > 0)
        # A difference counts above two combined errors and above 1e-4 of the values (the
        # end-to-end distance of stiff fibres differs by 1e-6 with errors of 1e-7).
        counts.append(abs(mb - ma) > max(2 * math.hypot(ea, eb), 1e-4 * abs(ma)))
    if all(agrees) and all(counts):
        return "yes"
    if all(agrees):
        return "within errors"
    if any((not a) and c for a, c in zip(agrees, counts)):
        return "no"
    return "within errors (some means the other way)"


def fmt(s, digits=3):
    return ", ".join(f"{x:g}: {m:.{digits}f} ± {e:.{digits}f}" for x, m, e in s)


def consecutive(s):
    return [((a[1], a[2]), (b[1], b[2])) for a, b in zip(s, s[1:])]


def across(R, col, each, over, show, minimum):
    """The trend of `col` along `over` for each value of `each` at φ 0.053: the consecutive
    pairs to judge, and the text of the series with at least `minimum` points."""
    pairs, text = [], []
    for v in {"re": RES, "bt": BTS}[each]:
        s = R.series(col, {each: v, "phi": 0.053}, over)
        pairs += consecutive(s)
        if len(s) >= minimum:
            text.append(f"{'Re' if each == 're' else 'B̃'} {v:g}: {show(s)}")
    return pairs, "; ".join(text) or "-"


def share(prefix):
    return lambda s: ", ".join(f"{prefix}{x:g}: {100 * m:.1f} ± {100 * e:.1f} %" for x, m, e in s)


def trends(R):
    """[(trend, the paper, measured, verdict)] of one campaign."""
    table = []

    def add(trend, paper, measured, verdict):
        table.append((trend, paper, measured, R.established(verdict)))

    phi = 0.053
    pairs, text = across(R, "eta_wall", "re", "bt", fmt, 1)
    add("η rises with B̃ (φ 0.053)", "yes (fig_visc a)", text, judge(pairs))
    pairs, text = across(R, "eta_wall", "bt", "re", fmt, 2)
    add("η rises with Re (φ 0.053)", "yes, \"especially for the most stiff cases\" (fig_visc b)", text, judge(pairs))
    rise = {}
    for bt in BTS:
        lo, hi = R.get(0.1, bt, phi, "eta_wall"), R.get(10.0, bt, phi, "eta_wall")
        if lo and hi:
            rise[bt] = (hi[0] - lo[0], math.hypot(hi[1], lo[1]))
    stiff, soft = [b for b in rise if b >= 0.5], [b for b in rise if b <= 0.02]
    add("the rise with Re is strongest for stiff filaments", "yes (\"inertial effects are more evident for rigid rods\")",
        ", ".join(f"B̃ {b:g}: η(Re 10) − η(Re 0.1) = {d:.3f} ± {e:.3f}" for b, (d, e) in sorted(rise.items())) or "-",
        judge([(rise[s], rise[b]) for b in stiff for s in soft]) if stiff and soft else "not run yet")
    n1 = [(k, R.get(*k, "n1")) for re_ in RES for bt in BTS for k in [(re_, bt, phi)]]
    n1 = [(k, v) for k, v in n1 if v]
    neg = [k for k, v in n1 if v[0] < -2 * v[1]]
    weak = [k for k, v in n1 if abs(v[0]) <= 2 * v[1]]
    add("N1 > 0", "yes", "; ".join(f"Re {k[0]:g}, B̃ {k[1]:g}: {v[0]:.3f} ± {v[1]:.3f}" for k, v in n1) or "-",
        ("no" if neg else "within errors" if weak else "yes") if n1 else "not run yet")
    pairs, text = across(R, "n1", "bt", "re", fmt, 2)
    add("N1 grows with Re", "yes (normal)", text, judge(pairs))
    peaks = {}
    for re_ in RES:
        s = R.series("n1", {"re": re_, "phi": phi}, "bt")
        if len(s) == len(BTS):
            peaks[re_] = max(s, key=lambda t: t[1])[0]
    verdict = "not run yet"
    if len(peaks) >= 2:
        order = [peaks[r] for r in sorted(peaks)]
        verdict = "yes" if all(a <= b for a, b in zip(order, order[1:])) and order[0] != order[-1] else "no"
    add("N1 peaks at an intermediate B̃ that moves to stiffer filaments as Re grows",
        "yes: at B̃ ≈ 0.005 (Re 1), ≈ 0.05 (Re 10), below 0.005 at Re 0.1",
        ", ".join(f"Re {r:g}: peak at B̃ {b:g}" for r, b in sorted(peaks.items())) or "needs all four B̃ at a Re",
        verdict)
    pairs, text = across(R, "filament_share", "re", "bt", share(""), 1)
    add("the filament share of the stress grows with B̃", "yes (fig_budg a)", text, judge(pairs))
    pairs, text = across(R, "filament_share", "bt", "re", share("Re "), 2)
    add("… and with Re", "yes (fig_budg b)", text, judge(pairs))
    v = R.get(10.0, 0.5, phi, "filament_share")
    c = R.get(10.0, 0.5, phi, "share_with_contacts")
    add("the filament share at Re 10, B̃ 0.5, φ 0.053", "66 % (fig_budg b; with \"lubrication and collision forces\")",
        f"{100 * c[0]:.1f} ± {100 * c[1]:.1f} %, all of η_wall neither viscous nor Reynolds (the "
        f"stresslets and the contacts' direct stress; {100 * v[0]:.1f} ± {100 * v[1]:.1f} % from the "
        f"stresslets alone; balance/)" if v and c else "-",
        ("yes" if abs(100 * c[0] - 66) < max(5, 200 * c[1]) else "no") if c else "not run yet")
    pairs, text = across(R, "end_to_end", "re", "bt", lambda s: fmt(s, 4), 1)
    add("the end-to-end distance grows with B̃", "yes (e2e; ≈ 1 at B̃ 0.5)", text, judge(pairs))
    pairs, text = across(R, "end_to_end", "bt", "re", lambda s: fmt(s, 4), 2)
    add("… and falls with Re", "yes (e2e)", text, judge(pairs, -1))
    pairs, text = across(R, "bending_energy", "bt", "re", lambda s: ", ".join(f"Re {x:g}: {m:.2e}" for x, m, _ in s), 2)
    add("the bending energy grows with Re at a fixed B̃", "yes, especially from Re 1 to 10 (bendenergy)", text, judge(pairs))
    pairs, text = [], []
    for re_, bt in ((10.0, 0.5), (10.0, 0.02), (0.1, 0.02)):
        s = R.series("eta_wall", {"re": re_, "bt": bt}, "phi")
        pairs += consecutive(s)
        if len(s) > 1:
            text.append(f"Re {re_:g}, B̃ {bt:g}: {fmt(s)}")
    add("η grows with φ (Re 10; Re 0.1 flexible)", "yes (viscvf a)", "; ".join(text) or "-", judge(pairs))
    s = R.series("eta_wall", {"re": 0.1, "bt": 0.5}, "phi")
    top = [t for t in s if t[0] >= 0.0795]
    add("… except stiff filaments at Re 0.1, φ 0.0795 → 0.106", "yes: \"a slight decrease\" (viscvf a)",
        fmt(s) or "-", judge([((top[0][1], top[0][2]), (top[1][1], top[1][2]))], -1) if len(top) == 2 else "not run yet")
    for (re_, bt), paper, sign in (((0.1, 0.5), "flat", 0), ((0.1, 0.02), "flat", 0),
                                   ((10.0, 0.5), "falls with φ", -1)):
        s = [(x, m / x, e / x) for x, m, e in R.series("eta_filaments", {"re": re_, "bt": bt}, "phi")]
        pairs = consecutive(s)
        if sign:
            verdict = judge(pairs, sign)
        elif pairs:
            # Flat: no consecutive difference counts.
            verdict = "yes" if all(abs(b[0] - a[0]) <= 2 * math.hypot(a[1], b[1]) for a, b in pairs) else "no"
        else:
            verdict = "not run yet"
        add(f"Σ^f_xy/φ at Re {re_:g}, B̃ {bt:g}", f"{paper} (vf_sc a)", fmt(s) or "-", verdict)
    s = R.series("orientation_deg", {"re": 10.0, "bt": 0.5}, "phi")
    add("the orientation at Re 10, B̃ 0.5 against φ", "figure orientation (read from it)", fmt(s, 2) or "-",
        "see the numbers" if s else "not run yet")
    return table


def yes_no(verdict):
    if verdict.startswith("not established") or verdict in ("not run yet", "see the numbers"):
        return verdict
    return "yes" if verdict == "yes" else f"no ({verdict})"


def state(rule, rows):
    names = campaign_cases(rule)
    done = [n for n in names if n in rows]
    steady = [n for n in done if settled(rows[n])]
    wall = sum(rows[n].get("wall_seconds") or 0 for n in done) / 3600
    print(f"- `{rule}`: {len(done)} of {len(names)} cases committed ({len(steady)} steady, "
          f"{len(done) - len(steady)} ended at t = 400 not steady), {wall:.1f} wall hours; "
          f"to run: {', '.join(n for n in names if n not in rows) or 'none'}")


def results(rule, rows):
    print(f"\n#### `{rule}`\n")
    print("| case | Re | B̃ | φ | Δt | ended | window | η_wall | η_stress | balance | N1 | filament share | "
          "L_e | Ẽ_b | θ (deg) | it/step | segments (repeated, differing) | wall h |")
    print("|---" * 18 + "|")
    for n in campaign_cases(rule):
        r = rows.get(n)
        if r is None:
            continue
        v = lambda k, d=4: f"{r[k]:.{d}f}" if isinstance(r.get(k), (int, float)) else "-"
        pm = lambda k, d=4: f"{v(k, d)} ± {v(k + '_err', d)}" if r.get(k) is not None else "-"
        bal = r["eta_stress"] / r["eta_wall"] - 1 if r.get("eta_stress") and r.get("eta_wall") else None
        flag = "" if bal is None or abs(bal) <= BALANCE else " **beyond 2 %**"
        ended = (r.get("ended") or r["status"])[:70]
        share_text = f"{100 * r['filament_share']:.1f} %" if r.get("filament_share") is not None else "-"
        print(f"| {n} | {r['reynolds']:g} | {r['bending_tilde']:.4g} | {r['volume_fraction']:g} | {r['dt']:g} | "
              f"{ended} | {v('window_from', 1)}–{v('window_to', 1)} | {pm('eta_wall')} | {pm('eta_stress')} | "
              f"{(f'{100 * bal:+.2f} %' if bal is not None else '-')}{flag} | {pm('n1', 3)} | "
              f"{share_text} | "
              f"{pm('end_to_end')} | {v('bending_energy', 6)} | {pm('orientation_deg', 2)} | "
              f"{v('mean_iterations', 2)} | {r['segments']} ({r['resume_overlap_records']}, "
              f"{r['resume_overlap_differing']}) | {(r.get('wall_seconds') or 0) / 3600:.2f} |")


def checks(rule, rows):
    """Each check case against the case it checks, over each one's own steady window."""
    out = []
    for n, r in rows.items():
        for c in CHECKS:
            if c in n:
                base = rows.get(n[:n.index(c)])
                what = {"-dt": "Δt/2", "-box": "box 1.5×", "-paperbox": "the paper's box"}[c]
                for col in ("eta_wall", "filament_share", "n1"):
                    if base is None or r.get(col) is None or base.get(col) is None:
                        continue
                    e = math.hypot(r.get(col + "_err") or 0, base.get(col + "_err") or 0)
                    out.append((rule, n, what, col, base[col], r[col], e, settled(r) and settled(base)))
    return out


def plot(rules):
    style = {"grid": "-", "nominal": "--"}
    fig, ax = plt.subplots(3, 3, figsize=(16, 14))
    phi = 0.053
    panels = [
        (ax[0, 0], "eta_wall", "bt", "re", "η against B̃ (φ 0.053)", "η"),
        (ax[0, 1], "eta_wall", "re", "bt", "η against Re (φ 0.053)", "η"),
        (ax[0, 2], "n1", "bt", "re", "N1 against B̃ (φ 0.053)", "N1 / μγ̇"),
        (ax[1, 1], "end_to_end", "bt", "re", "mean end-to-end distance", "L_e / L"),
        (ax[1, 2], "bending_energy", "bt", "re", "bending energy per filament", "Ẽ_b"),
        (ax[2, 0], "orientation_deg", "bt", "re", "mean orientation in the shear plane", "θ (deg)"),
    ]
    for a, col, over, each, title, ylabel in panels:
        for k, v in enumerate({"re": RES, "bt": BTS}[each]):
            for R in rules:
                s = R.series(col, {each: v, "phi": phi}, over)
                if s:
                    a.errorbar([t[0] for t in s], [t[1] for t in s], yerr=[t[2] for t in s], marker="o", capsize=3,
                               ls=style[R.rule], color=f"C{k}",
                               label=f"{R.rule}, {'Re' if each == 're' else 'B̃'} {v:g}")
        a.set_xscale("log")
        a.set_xlabel("B̃" if over == "bt" else "Re")
        a.set_title(title + " (grid solid, nominal dashed)", fontsize=9)
        a.set_ylabel(ylabel)
        a.legend(fontsize=6)
    a = ax[1, 0]
    labels, parts = [], []
    for R in rules:
        for re_ in RES:
            for bt in BTS:
                r = R.rows.get((re_, bt, phi))
                if r and r.get("viscous_share") is not None:
                    labels.append(f"{R.rule[0]} {re_:g}/{bt:g}")
                    parts.append((r["viscous_share"], r["filament_share"], r["reynolds_share"]))
    x = range(len(labels))
    vis, fil, rey = ([p[i] for p in parts] for i in range(3))
    a.bar(x, vis, label="viscous")
    a.bar(x, fil, bottom=vis, label="filaments")
    a.bar(x, rey, bottom=[p + q for p, q in zip(vis, fil)], label="Reynolds")
    a.set_xticks(list(x), labels, rotation=70, fontsize=6)
    a.set_title("stress budget (share of η_wall), rule Re/B̃, φ 0.053", fontsize=9)
    a.legend(fontsize=7)
    for a, col, title, ylabel, scale in ((ax[2, 1], "eta_wall", "η against φ", "η", False),
                                         (ax[2, 2], "eta_filaments", "filament stress over φ", "Σ^f_xy / φ", True)):
        for k, (re_, bt) in enumerate(((0.1, 0.02), (0.1, 0.5), (10.0, 0.02), (10.0, 0.5))):
            for R in rules:
                s = R.series(col, {"re": re_, "bt": bt}, "phi")
                if s:
                    d = [t[0] if scale else 1 for t in s]
                    a.errorbar([t[0] for t in s], [t[1] / q for t, q in zip(s, d)],
                               yerr=[t[2] / q for t, q in zip(s, d)], marker="o", capsize=3, ls=style[R.rule],
                               color=f"C{k}", label=f"{R.rule}, Re {re_:g}, B̃ {bt:g}")
        a.set_xlabel("φ")
        a.set_title(title + " (grid solid, nominal dashed)", fontsize=9)
        a.set_ylabel(ylabel)
        a.legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(HERE / "figures.png", dpi=80)
    plt.close(fig)
    fig, a = plt.subplots(figsize=(7, 5))
    for k, (re_, bt) in enumerate(((0.1, 0.02), (0.1, 0.5), (10.0, 0.02), (10.0, 0.5))):
        for R in rules:
            s = R.series("n1", {"re": re_, "bt": bt}, "phi")
            if s:
                a.errorbar([t[0] for t in s], [t[1] for t in s], yerr=[t[2] for t in s], marker="o", capsize=3,
                           ls=style[R.rule], color=f"C{k}", label=f"{R.rule}, Re {re_:g}, B̃ {bt:g}")
    a.set_xlabel("φ")
    a.set_ylabel("N1 / μγ̇")
    a.set_title("N1 against φ (grid solid, nominal dashed)")
    a.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(HERE / "n1_phi.png", dpi=80)
    plt.close(fig)
    # The paper's figure coloc: every filament of the last record co-located, in the shear plane.
    picks = ((0.1, 0.5), (0.1, 0.005), (10.0, 0.005))
    fig, ax = plt.subplots(2, 3, figsize=(13, 9))
    for i, R in enumerate(rules):
        for j, (re_, bt) in enumerate(picks):
            a = ax[i, j]
            r = R.rows.get((re_, bt, phi))
            f = r["dir"] / "shapes.csv" if r else None
            a.set_title(f"{R.rule}, Re {re_:g}, B̃ {bt:g}" + ("" if f and f.exists() else ": not run yet"), fontsize=9)
            a.set_aspect("equal")
            a.set_xlim(-0.55, 0.55)
            a.set_ylim(-0.55, 0.55)
            if not (f and f.exists()):
                continue
            lines = {}
            for row in csv.DictReader(open(f)):
                lines.setdefault(row["filament"], []).append((float(row["x"]), float(row["y"])))
            for pts in lines.values():
                a.plot([p[0] for p in pts], [p[1] for p in pts], lw=0.5, color="k", alpha=0.3)
            a.set_xlabel("x / L")
            a.set_ylabel("y / L")
    fig.tight_layout()
    fig.savefig(HERE / "shapes.png", dpi=80)
    plt.close(fig)
    fig, ax = plt.subplots(3, 2, figsize=(14, 10), sharex=True)
    for i, R in enumerate(rules):
        for n, r in R.all.items():
            f = r["dir"] / "series.csv"
            if not f.exists():
                continue
            rows = list(csv.DictReader(open(f)))
            t = [float(x["time"]) for x in rows]
            for a, col in zip(ax[:, i], ("eta_wall", "n1", "filaments.mean_orientation_deg")):
                a.plot(t, [float(x[col]) for x in rows], lw=0.8, label=n)
        ax[0, i].set_title(R.rule)
        ax[0, i].legend(fontsize=5)
        ax[-1, i].set_xlabel("t γ̇")
    for a, y in zip(ax[:, 0], ("η_wall", "N1 / μγ̇", "mean orientation (deg)")):
        a.set_ylabel(y)
    fig.tight_layout()
    fig.savefig(HERE / "transients.png", dpi=80)
    plt.close(fig)


def batch_mean(v, batches=10):
    """Mean of the values `v` and the standard error of `batches` batch means (as `cosim
    report`); NaN for fewer values than batches."""
    per = len(v) // batches
    if per == 0:
        return float("nan"), float("nan")
    means = [sum(v[b * per:(b + 1) * per]) / per for b in range(batches)]
    m = sum(means) / batches
    return sum(v) / len(v), math.sqrt(sum((x - m) ** 2 for x in means) / (batches - 1) / batches)


def halves_drift(v):
    """How far apart the means of the two halves of `v` lie, in their combined standard error,
    each half's error from 5 batch means: the test the sweep's steadiness rule applies to
    η_wall, applied to any series (signed: second half minus first; non-finite records dropped
    first, as there)."""
    v = [x for x in v if math.isfinite(x)]
    h = len(v) // 2
    (a, ea), (b, eb) = batch_mean(v[:h], 5), batch_mean(v[h:], 5)
    e = math.hypot(ea, eb)
    return (b - a) / e if e > 0 else float("nan")


def window(path, col, t0, t1, batches=10):
    """Mean of `col` over t0 ≤ t ≤ t1 of a series.csv, with the standard error of `batches`
    batch means, and the values."""
    v = [float(r[col]) for r in csv.DictReader(open(path)) if t0 <= float(r["time"]) <= t1]
    if len(v) < 2 * batches:
        return None
    return (*batch_mean(v, batches), v)


D = 1 / 16          # the filaments' diameter (the contact model's gaps are of it, under both rules)
H_A = D / 4         # the gap below which the lubrication correction acts
ASPECT = {"grid": 7.1, "nominal": 16.0}  # each rule's effective L/d (make_campaign.py)


def jeffery_dilute(phi, aspect):
    """η − 1 of a dilute suspension of slender fibres tumbling in Jeffery orbits in the shear
    plane, to leading order in ε = 1/ln 2a: the slender-body stresslet of a cylinder of aspect
    ratio a = `aspect` (Batchelor 1970), σ_xy = μγ̇ (π nL³ ε / 6) ⟨p_x² p_y²⟩, with the orbit's
    time average ⟨p_x² p_y²⟩ = r_J / (2 (r_J + 1)²) (tan θ = r_J tan ωt, Jeffery 1922) at Cox's
    equivalent aspect ratio r_J = 1.24 a / √ln a (the period the campaigns' windows use), for
    nL³ = 4φ (L/d)² / π of the campaigns' fibres (L/d = 16 under both rules: the same fibres,
    of effective aspect ratio 16 or 7.1). A reference, not a prediction: no interactions, no
    walls, the orbit in the shear plane (the largest of Jeffery's orbits), and ε = 0.29 or 0.38,
    where the corrections of higher order in ε are of order one. Not the paper's solid line,
    whose source could not be identified (README, "The rigid-fibre figure")."""
    nl3 = 4 * phi * 16.0 ** 2 / math.pi
    r_j = 1.24 * aspect / math.sqrt(math.log(aspect))
    return math.pi * nl3 / (6 * math.log(2 * aspect)) * r_j / (2 * (r_j + 1) ** 2)


CONTACT_COLUMNS = ("filaments.contact_pairs", "filaments.overlaps") + tuple(
    f"filaments.gap_pairs_q{k}" for k in range(1, 5))


def contacts(path, t0, t1, filaments):
    """Means over t0 ≤ t ≤ t1 of a series.csv's contact statistics (record.contacts): the
    neighbours within h_a a filament (2 × the filament pairs / n), the segment pairs within h_a
    a filament (pairs / n, each pair once), and the share of those by gap (overlapping, then
    the quarters of h_a; None where no pair was within h_a); None when the run did not record
    them."""
    rows = [r for r in csv.DictReader(open(path)) if t0 <= float(r["time"]) <= t1]
    if not rows or CONTACT_COLUMNS[0] not in rows[0]:
        return None
    mean = {c: sum(float(r[c]) for r in rows) / len(rows) for c in CONTACT_COLUMNS}
    close = sum(mean[c] for c in CONTACT_COLUMNS[1:])
    return {
        "neighbours": 2 * mean["filaments.contact_pairs"] / filaments,
        "segment_pairs": close / filaments,
        "shares": [mean[c] / close for c in CONTACT_COLUMNS[1:]] if close else None,
    }


def count_filaments(shapes):
    return len({r["filament"] for r in csv.DictReader(open(shapes))})


# Columns that count what the process did, not what was simulated (a resumed segment starts
# them again).
PROCESS_COLUMNS = ("filaments.pair_list_rebuilds",)


def same_bits(a, b, t1):
    """Whether two series.csv agree in every simulated column they share up to t1 (timings and
    process counters apart): (records compared, records differing, the columns that differ)."""
    ra = {r["time"]: r for r in csv.DictReader(open(a)) if float(r["time"]) <= t1}
    rb = {r["time"]: r for r in csv.DictReader(open(b)) if float(r["time"]) <= t1}
    common = sorted(set(ra) & set(rb), key=float)
    cols = [c for c in next(iter(ra.values())) if c in next(iter(rb.values()))
            and "seconds" not in c and not c.startswith("timing.") and not c.startswith("coordinator.")
            and c not in PROCESS_COLUMNS]
    bad = {c for t in common for c in cols if ra[t][c] != rb[t][c]}
    return len(common), sum(any(ra[t][c] != rb[t][c] for c in cols) for t in common), sorted(bad)


def eta_cell(r, missing):
    """A row's η_wall with its error for a table, `missing` without a row."""
    if not r:
        return missing
    return f"{r['eta_wall']:.4f} ± {r['eta_wall_err']:.4f}" + ("" if settled(r) else " (not steady)")


def eta_apart(a, b):
    """η_wall of row b less a's, with the difference in combined errors; "-" unless both are
    steady."""
    if not (a and b and settled(a) and settled(b)):
        return "-"
    d = b["eta_wall"] - a["eta_wall"]
    return f"{d:+.4f} ({abs(d) / math.hypot(a['eta_wall_err'], b['eta_wall_err']):.1f})"


def lubrication(rules):
    """The rigid-fibre figure (the paper's figure rigid, issue 28 item 5): η − 1 against φ at
    Re 0.1, B̃ 0.5 with lubrication (the campaigns' cases) and without (lubrication/<rule>/),
    each over its own steady window, against the dilute Jeffery-orbit reference at each rule's
    aspect ratio; and how often and how closely the filaments meet, against the correction's
    range h_a, over the same windows; rigid.png."""
    print("\n### Rigid fibres with and without lubrication (Re 0.1, B̃ 0.5, each over its steady window)\n")
    print("| rule | φ | η_wall with | η_wall without | difference (combined errors) | dilute reference η − 1 | "
          "neighbours within h_a a filament (with / without) | segment pairs within h_a a filament (with / without) | "
          "of those: overlapping / h < h_a/4 / < h_a/2 / < 3h_a/4 / < h_a |")
    print("|---|---|---|---|---|---|---|---|---|")
    fig, a = plt.subplots(figsize=(7, 5))
    notes = []
    for k, R in enumerate(rules):
        lub = HERE / "lubrication" / R.rule / "cases"
        pts = {"with": [], "without": []}
        for phi in PHIS:
            n = f"re0p1-b0p5-phi{phi:g}".replace(".", "p")
            runs = {"with": R.rows.get((0.1, 0.5, phi)), "without": None, "again": None}
            for label, folder in (("without", lub / f"{n}-nolub"), ("again", lub / f"{n}-lub")):
                runs[label] = load_row(folder)
            steady = {x: r for x, r in runs.items() if r and settled(r)}
            shapes = next((r["dir"] / "shapes.csv" for r in runs.values()
                           if r and (r["dir"] / "shapes.csv").exists()), None)
            nf = count_filaments(shapes) if shapes else None
            stats = {}
            for label, r in runs.items():
                if r and nf:
                    stats[label] = contacts(r["dir"] / "series.csv", r["window_from"], r["window_to"], nf)
            cw = stats.get("with") or stats.get("again")
            cwo = stats.get("without")
            if runs["with"] and runs["again"]:
                compared, differing, cols = same_bits(runs["with"]["dir"] / "series.csv",
                                                      runs["again"]["dir"] / "series.csv", float("inf"))
                notes.append(f"- {R.rule} φ {phi:g}: the repeat that records the contact statistics against the "
                             f"campaign's case: {differing} of {compared} records differ in a simulated value"
                             + (f" ({', '.join(cols)})" if cols else ""))
            for label in ("with", "without"):
                if label in steady:
                    r = steady[label]
                    pts[label].append((phi, r["eta_wall"] - 1, r["eta_wall_err"]))

            diff = eta_apart(runs["with"], runs["without"])
            pair = lambda key, fmt: " / ".join(fmt(c[key]) if c else "-" for c in (cw, cwo))
            shares = "; ".join(f"{label}: " + (" / ".join(f"{100 * x:.0f} %" for x in c["shares"])
                                               if c["shares"] else "none within h_a")
                               for label, c in (("with", cw), ("without", cwo)) if c) or "-"
            print(f"| {R.rule} | {phi:g} | {eta_cell(runs['with'], 'not run yet')} | {eta_cell(runs['without'], 'not run yet')} | {diff} | "
                  f"{jeffery_dilute(phi, ASPECT[R.rule]):.3f} | "
                  f"{pair('neighbours', lambda x: f'{x:.2f}')} | {pair('segment_pairs', lambda x: f'{x:.2f}')} | {shares} |")
        for label, marker in (("with", "o"), ("without", "s")):
            s = pts[label]
            if s:
                a.errorbar([t[0] for t in s], [t[1] for t in s], yerr=[t[2] for t in s], marker=marker,
                           capsize=3, color=f"C{k}", ls="-" if label == "with" else ":",
                           label=f"{R.rule}, {label} lubrication")
        phis = [0.02 + 0.001 * i for i in range(91)]
        a.plot(phis, [jeffery_dilute(p, ASPECT[R.rule]) for p in phis], color=f"C{k}", lw=0.8, ls="--",
               label=f"dilute Jeffery-orbit reference (leading order), L/d {ASPECT[R.rule]:g}")
    if notes:
        print("\n" + "\n".join(notes))
    a.set_xlabel("φ")
    a.set_ylabel("η − 1")
    a.set_yscale("log")
    a.set_title("rigid fibres (Re 0.1, B̃ 0.5), steady windows")
    a.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(HERE / "rigid.png", dpi=80)
    plt.close(fig)


def seed_check():
    """A second placement of the rigid-fibre pair at φ 0.0265 under `grid` (seed/grid/): each
    case against seed 1's (two samples of one steady state: a test of the error bars) and the
    difference without the correction under each seed."""
    print("\n### A second placement (seed 2) of the rigid-fibre pair at φ 0.0265 (`grid`, Re 0.1, B̃ 0.5)\n")
    base = "re0p1-b0p5-phi0p0265"
    seed1 = {"with": HERE / "grid" / "cases" / base,
             "without": HERE / "lubrication" / "grid" / "cases" / f"{base}-nolub"}
    seed2 = {"with": HERE / "seed" / "grid" / "cases" / f"{base}-seed2",
             "without": HERE / "seed" / "grid" / "cases" / f"{base}-seed2-nolub"}

    runs = {(seed, label): load_row(f) for seed, d in ((1, seed1), (2, seed2)) for label, f in d.items()}
    cell = lambda r: eta_cell(r, "not complete yet")

    print("| lubrication | seed 1 | seed 2 | seed 2 − seed 1 (combined errors) |")
    print("|---|---|---|---|")
    for label in ("with", "without"):
        a, b = runs[(1, label)], runs[(2, label)]
        print(f"| {label} | {cell(a)} | {cell(b)} | {eta_apart(a, b)} |")
    print(f"| without − with | {eta_apart(runs[(1, 'with')], runs[(1, 'without')])} | "
          f"{eta_apart(runs[(2, 'with')], runs[(2, 'without')])} | |")


def paper_dt():
    """Issue 28, item 9: the paper's one-shot forcing at its Δt against the implicit coupling
    under both rules, over t = 0.5 … 1 from the same start (paper-dt/cases)."""
    print("\n### Where the paper's numbers sit (Re 1, B̃ 0.02, φ 0.053, t = 0.5 … 1)\n")
    print("| run | η_wall | η_filaments | N1 |")
    print("|---|---|---|---|")
    got = {}
    for n in ("explicit-grid-dt1e-5", "implicit-grid-dt1e-3", "implicit-nominal-dt1e-3"):
        f = HERE / "paper-dt" / "cases" / n / "series.csv"
        if not f.exists():
            print(f"| {n} | not run yet | | |")
            continue
        cells = []
        for col in ("eta_wall", "eta_filaments", "n1"):
            w = window(f, col, 0.5, 1.0)
            got[(n, col)] = w
            cells.append(f"{w[0]:.4f} ± {w[1]:.4f}" if w else "-")
        print(f"| {n} | " + " | ".join(cells) + " |")
    e, g, m = "explicit-grid-dt1e-5", "implicit-grid-dt1e-3", "implicit-nominal-dt1e-3"
    for col in ("eta_wall", "eta_filaments"):
        a, b, c = (got.get((k, col)) for k in (e, g, m))
        if a and b and c and b[0] != c[0]:
            print(f"\n{col}: the paper's one-shot forcing at Δt 1e-5 is {a[0] / b[0]:.3f} of the "
                  f"converged `grid` value and sits {(a[0] - c[0]) / (b[0] - c[0]):.3f} of the way "
                  f"from `nominal` (0) to `grid` (1)")


def errors_check():
    """The error from the integrated autocorrelation time against `cosim report`'s batch means,
    over every committed case of the folders of COUNTED, column by column."""
    print("\n### Errors (two estimates of each mean's standard error, from the same window)\n")
    print("Each mean's error in the tables above is the larger of the two: `cosim report`'s 10 batch "
          "means and √(τ σ²/n) with τ = 1 + 2 Σ ρ the series' integrated autocorrelation time (the "
          "automatic window M ≥ 5 τ, emcee's convention). Their ratio, autocorrelation over batch means:\n")
    print("| column | cases | smallest | median | largest | cases where the batch means' is the smaller |")
    print("|---|---|---|---|---|---|")
    for col in ERROR_COLUMNS:
        q = sorted(x for _, c, x in ERROR_RATIOS if c == col)
        if q:
            print(f"| {col} | {len(q)} | {q[0]:.2f} | {q[len(q) // 2]:.2f} | {q[-1]:.2f} | "
                  f"{sum(x > 1 for x in q)} |")
    if WINDOW_LENGTHS:
        q = sorted(x for _, x in WINDOW_LENGTHS)
        short = min(WINDOW_LENGTHS, key=lambda c: c[1])
        print(f"\nThe steady windows hold {q[0]:.0f} to {q[-1]:.0f} autocorrelation times of η_wall "
              f"(median {q[len(q) // 2]:.0f}; the shortest: {short[0]}); {sum(x < 50 for x in q)} of "
              f"{len(q)} hold fewer than the 50 above which either estimate is itself accurate. At these "
              "lengths the τ estimate runs low (on AR(1) series by about 15 % at 38 τ and 45 % at 13 τ), "
              "and 10 batch means scatter by ±24 % at one standard deviation: each error is good to "
              "some tens of percent, which is why the larger of the two is used.")


def drift_check():
    """The steadiness rule's test (halves within DRIFT_ERRORS combined errors) on every quantity
    a trend reads, over each steady case's window: the rule judges η_wall alone."""
    print("\n### Drift within the steady windows (the steadiness test applied to every quantity)\n")
    print(f"The sweep calls a case steady when, after MSER-5's truncation, the two halves of its "
          f"window give η_wall means within {DRIFT_ERRORS:g} combined standard errors (5 batch means a half). "
          "The same test on the other quantities the trends read, over the same windows (z: second half "
          "minus first, in combined errors), for every steady case of the campaigns, the lubrication "
          "campaigns and the second placement. The η_wall row only checks that this script reproduces the "
          "sweep's verdicts (the window was chosen by that test), and share_with_contacts ≈ 1 − 1/η_wall is "
          "the same test again. For the others, were the batch means independent, z would follow a Student t "
          f"of 8 degrees of freedom: abs(z) > {DRIFT_ERRORS:g} in 1.7 % of the tests by chance, median abs(z) "
          "0.71. The batches here hold a few autocorrelation times each, which raises that rate (2–4 % on "
          "AR(1) series at 67–13 τ a window), and the quantities are correlated with each other, so the "
          "counts below are not independent trials.\n")
    print(f"| quantity | cases | median abs(z) | cases with abs(z) > {DRIFT_ERRORS:g} | those cases (z) |")
    print("|---|---|---|---|---|")
    note = {"eta_wall": " (the rule itself)", "share_with_contacts": " (≈ 1 − 1/η_wall: η_wall's test)"}
    for col in DRIFT_COLUMNS:
        q = [(c, z) for c, k, z in DRIFTS if k == col]
        if not q:
            continue
        a = sorted(abs(z) for _, z in q)
        out = [f"{c} ({z:+.1f})" for c, z in q if abs(z) > DRIFT_ERRORS]
        print(f"| {col}{note.get(col, '')} | {len(q)} | {a[len(a) // 2]:.2f} | {len(out)} | {', '.join(out) or '—'} |")


def main():
    for c in COUNTED:
        kept(c)
    rules = [Rule(r) for r in RULES]
    print("### State of the campaigns\n")
    for R in rules:
        state(R.rule, R.all)
    print("\n### Results (each case over its steady window)")
    for R in rules:
        results(R.rule, R.all)
    print("\n### Checks (the check case against the case it checks)\n")
    print("| rule | case | check | column | case | check | difference (combined errors) | both steady |")
    print("|---|---|---|---|---|---|---|---|")
    for rule, n, what, col, a, b, e, st in sum((checks(R.rule, R.all) for R in rules), []):
        print(f"| {rule} | {n} | {what} | {col} | {a:.4f} | {b:.4f} | {b - a:+.4f} ({abs(b - a) / e if e else float('inf'):.1f}) | {st} |")
    table = {R.rule: trends(R) for R in rules}
    print("\n### Trends\n")
    print("| trend | the paper | `grid` | `nominal` | reproduced with the paper's thickness | holds for a filament of diameter d |")
    print("|---|---|---|---|---|---|")
    for g, n in zip(table["grid"], table["nominal"]):
        print(f"| {g[0]} | {g[1]} | {g[2]} | {n[2]} | {yes_no(g[3])} | {yes_no(n[3])} |")
    lubrication(rules)
    errors_check()
    drift_check()
    seed_check()
    paper_dt()
    plot(rules)


if __name__ == "__main__":
    main()
