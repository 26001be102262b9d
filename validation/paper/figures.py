"""The paper's figures and trends from the results table of `cosim sweep` (validation/paper/
campaign.toml): writes the figures beside this script and prints the trends table in Markdown
(trend | the paper | measured here | reproduced), each trend judged from the cases that have
completed (a trend whose cases have not run yet says so).

    python3 validation/paper/figures.py [RESULTS.csv [OUT]]
    # default validation/paper/results.csv; with OUT also the cost table, the Δt check and
    # transients.png, from each case's report.json and series.csv: OUT the sweep's folder
    # (OUT/<case>/report/) or the committed validation/paper/cases (cases/<case>/)

A difference counts when it exceeds twice the combined standard error of the two means
(`cosim report`'s batch-means errors); a trend whose differences all have the paper's sign but
do not all count is "within errors".
"""
import csv
import math
import pathlib
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

HERE = pathlib.Path(__file__).resolve().parent
RES = (0.1, 1.0, 10.0)
BTS = (0.005, 0.02, 0.05, 0.5)
PHIS = (0.0265, 0.053, 0.0795, 0.106)


def load(path):
    rows = {}
    for r in csv.DictReader(open(path)):
        if r["status"] != "completed" or r["case"].endswith(("-box", "-dt1e-3")):
            continue
        key = (float(r["reynolds"]), round(float(r["bending_tilde"]), 3), float(r["volume_fraction"]))
        row = {k: (float(v) if v not in ("", "true", "false") and k not in ("case", "status", "implementation") else v)
               for k, v in r.items()}
        # The share's error from those of its two means (taken as independent).
        if isinstance(row.get("filament_share"), float) and row["eta_filaments"] and row["eta_wall"]:
            row["filament_share_err"] = row["filament_share"] * math.hypot(
                row["eta_filaments_err"] / row["eta_filaments"], row["eta_wall_err"] / row["eta_wall"])
        rows[key] = row
    return rows


USED = set()


def get(rows, re, bt, phi, col):
    r = rows.get((re, bt, phi))
    if r is not None:
        USED.add((re, bt, phi))
    if r is None or r.get(col) in ("", None):
        return None
    err = r.get(col + "_err")
    return r[col], (err if isinstance(err, float) else 0.0)


def series(rows, col, fixed, over):
    """(x, mean, err) over `over` ("bt", "re" or "phi") with the other two fixed."""
    out = []
    for x in {"bt": BTS, "re": RES, "phi": PHIS}[over]:
        re, bt, phi = fixed.get("re"), fixed.get("bt"), fixed.get("phi")
        key = {"bt": (re, x, phi), "re": (x, bt, phi), "phi": (re, bt, x)}[over]
        v = get(rows, *key, col)
        if v is not None:
            out.append((x, *v))
    return out


def report_file(out, case, name):
    """A case's report file in the sweep's layout (OUT/<case>/report/) or the committed one."""
    for f in (out / case / "report" / name, out / case / name):
        if f.exists():
            return f
    return None


def judge(pairs, sign=+1):
    """pairs: [(a, b)] of (mean, err) where the paper says b − a has `sign`."""
    if not pairs:
        return "not run yet"
    counts, agrees = [], []
    for (ma, ea), (mb, eb) in pairs:
        d = sign * (mb - ma)
        agrees.append(d > 0)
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


def fmt(s, col="", digits=3):
    return ", ".join(f"{x:g}: {m:.{digits}f} ± {e:.{digits}f}" for x, m, e in s)


def consecutive(s):
    return [((a[1], a[2]), (b[1], b[2])) for a, b in zip(s, s[1:])]


def across(rows, col, each, over, show, minimum):
    """The trend of `col` along `over` for each value of `each` at φ 0.053: the consecutive
    pairs to judge, and the cells ("Re 0.1: …; Re 10: …") of the series with at least
    `minimum` points, each shown by `show`."""
    pairs, text = [], []
    for v in {"re": RES, "bt": BTS}[each]:
        s = series(rows, col, {each: v, "phi": 0.053}, over)
        pairs += consecutive(s)
        if len(s) >= minimum:
            text.append(f"{'Re' if each == 're' else 'B̃'} {v:g}: {show(s)}")
    return pairs, "; ".join(text) or "-"


def share(prefix):
    return lambda s: ", ".join(f"{prefix}{x:g}: {100 * m:.1f} ± {100 * e:.1f} %" for x, m, e in s)


def trends(rows):
    table = []

    def add(trend, paper, measured, verdict):
        # A trend read from averages of cases that have not settled is not established.
        unsettled = sorted(k for k in USED if rows[k]["steady"] != "true")
        if unsettled and verdict != "not run yet":
            verdict += f" (not established: {len(unsettled)} of its {len(USED)} cases not steady)"
        table.append((trend, paper, measured, verdict))
        USED.clear()

    phi = 0.053
    # η with B̃, each Re.
    pairs, text = across(rows, "eta_wall", "re", "bt", fmt, 1)
    add("η rises with B̃ (φ 0.053)", "yes (Fig. 8a; no values in the text)", text,
        judge(pairs))
    pairs, text = across(rows, "eta_wall", "bt", "re", fmt, 2)
    add("η rises with Re (φ 0.053)", "yes, \"especially for the most stiff cases\" (Fig. 8b)",
        text, judge(pairs))
    rise = {}
    for bt in BTS:
        lo, hi = get(rows, 0.1, bt, phi, "eta_wall"), get(rows, 10.0, bt, phi, "eta_wall")
        if lo and hi:
            rise[bt] = (hi[0] - lo[0], math.hypot(hi[1], lo[1]))
    stiff = [b for b in rise if b >= 0.5]
    soft = [b for b in rise if b <= 0.02]
    add("the rise with Re is strongest for stiff filaments",
        "yes (L352: \"inertial effects are more evident for rigid rods\")",
        ", ".join(f"B̃ {b:g}: η(Re 10) − η(Re 0.1) = {d:.3f} ± {e:.3f}" for b, (d, e) in sorted(rise.items())) or "-",
        judge([(rise[s], rise[b]) for b in stiff for s in soft]) if stiff and soft else "not run yet")
    # N1.
    n1 = [(k, get(rows, *k, "n1")) for k in rows if k[2] == phi]
    neg = [k for k, v in n1 if v and v[0] < -2 * v[1]]
    weak = [k for k, v in n1 if v and abs(v[0]) <= 2 * v[1]]
    add("N1 > 0", "yes (L427)", "; ".join(f"Re {k[0]:g}, B̃ {k[1]:g}: {v[0]:.3f} ± {v[1]:.3f}" for k, v in n1) or "-",
        ("no" if neg else "within errors" if weak else "yes") if n1 else "not run yet")
    pairs, text = across(rows, "n1", "bt", "re", fmt, 2)
    add("N1 grows with Re", "yes (Fig. 13)", text, judge(pairs))
    peaks = {}
    for re in RES:
        s = series(rows, "n1", {"re": re, "phi": phi}, "bt")
        if len(s) == len(BTS):
            peaks[re] = max(s, key=lambda t: t[1])[0]
    verdict = "not run yet"
    if len(peaks) >= 2:
        order = [peaks[r] for r in sorted(peaks)]
        verdict = "yes" if all(a <= b for a, b in zip(order, order[1:])) and order[0] != order[-1] else "no"
    add("N1 peaks at an intermediate B̃ that moves to stiffer filaments as Re grows",
        "yes: peak at B̃ ≈ 0.005 (Re 1), ≈ 0.05 (Re 10), below 0.005 at Re 0.1 (L427)",
        ", ".join(f"Re {r:g}: peak at B̃ {b:g}" for r, b in sorted(peaks.items())) or "needs all four B̃ at a Re",
        verdict)
    # Filament share.
    pairs, text = across(rows, "filament_share", "re", "bt", share(""), 1)
    add("the filament share of the stress grows with B̃", "yes (Fig. 9a)", text,
        judge(pairs))
    pairs, text = across(rows, "filament_share", "bt", "re", share("Re "), 2)
    add("… and with Re", "yes (Fig. 9b)", text, judge(pairs))
    v = get(rows, 10.0, 0.5, phi, "filament_share")
    add("the filament share at Re 10, B̃ 0.5, φ 0.053", "66 % (L377)",
        f"{100 * v[0]:.1f} %" if v else "-",
        ("yes" if abs(100 * v[0] - 66) < 5 else "no") if v else "not run yet")
    # End-to-end distance.
    pairs, text = across(rows, "end_to_end", "re", "bt", lambda s: fmt(s, digits=4), 1)
    add("the end-to-end distance grows with B̃", "yes (Fig. 10; ≈ 1 at B̃ 0.5)", text,
        judge(pairs))
    pairs, text = across(rows, "end_to_end", "bt", "re", lambda s: fmt(s, digits=4), 2)
    add("… and falls with Re", "yes (Fig. 10)", text, judge(pairs, -1))
    # Bending energy.
    pairs, text = across(rows, "bending_energy", "bt", "re", lambda s: ", ".join(f"Re {x:g}: {m:.2e}" for x, m, _ in s), 2)
    add("the bending energy grows with Re at a fixed B̃", "yes, especially from Re 1 to 10 (L417)",
        text, judge(pairs))
    # φ.
    pairs, text = [], []
    for re, bt in ((10.0, 0.5), (10.0, 0.02), (0.1, 0.02)):
        s = series(rows, "eta_wall", {"re": re, "bt": bt}, "phi")
        pairs += consecutive(s)
        if len(s) > 1:
            text.append(f"Re {re:g}, B̃ {bt:g}: {fmt(s)}")
    add("η grows with φ (Re 10; Re 0.1 flexible)", "yes (Fig. 15a)", "; ".join(text) or "-", judge(pairs))
    s = series(rows, "eta_wall", {"re": 0.1, "bt": 0.5}, "phi")
    top = [t for t in s if t[0] >= 0.0795]
    add("… but saturates for stiff filaments at Re 0.1", "yes: \"a slight decrease\" from φ 0.0795 to 0.106 (L483)",
        fmt(s) or "-", (judge([((top[0][1], top[0][2]), (top[1][1], top[1][2]))], -1)
                        if len(top) == 2 else "not run yet"))
    text = []
    for re, bt in ((0.1, 0.5), (0.1, 0.02), (10.0, 0.02), (10.0, 0.5)):
        s = series(rows, "eta_filaments", {"re": re, "bt": bt}, "phi")
        if len(s) > 1:
            text.append(f"Re {re:g}, B̃ {bt:g}: " + ", ".join(f"{x:g}: {m / x:.2f}" for x, m, _ in s))
    add("the filament stress over φ, Σ^f_xy/φ", "flat at Re 0.1 and at Re 10 for B̃ 0.02; falls with φ at Re 10, B̃ 0.5 (Fig. 17a)",
        "; ".join(text) or "-", "see the numbers" if text else "not run yet")
    return table


def plot(rows, out):
    fig, ax = plt.subplots(3, 3, figsize=(15, 13))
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
        for v in {"re": RES, "bt": BTS}[each]:
            s = series(rows, col, {each: v, "phi": phi}, over)
            if s:
                a.errorbar([t[0] for t in s], [t[1] for t in s], yerr=[t[2] for t in s], marker="o",
                           capsize=3, label=f"{'Re' if each == 're' else 'B̃'} {v:g}")
        a.set_xscale("log")
        a.set_xlabel("B̃" if over == "bt" else "Re")
        a.set_title(title)
        a.set_ylabel(ylabel)
        a.legend(fontsize=8)
    # The stress budget: viscous, filament (stresslet) and Reynolds shares.
    a = ax[1, 0]
    labels, vis, fil, rey = [], [], [], []
    for re in RES:
        for bt in BTS:
            r = rows.get((re, bt, phi))
            if r:
                labels.append(f"{re:g}/{bt:g}")
                vis.append(r["viscous_share"])
                fil.append(r["filament_share"])
                rey.append(r["reynolds_share"])
    x = range(len(labels))
    a.bar(x, vis, label="viscous")
    a.bar(x, fil, bottom=vis, label="filaments")
    a.bar(x, rey, bottom=[p + q for p, q in zip(vis, fil)], label="Reynolds")
    a.set_xticks(list(x), labels, rotation=60, fontsize=7)
    a.set_title("stress budget (share of η_wall), Re/B̃, φ 0.053")
    a.legend(fontsize=8)
    for a, col, title, ylabel, scale in ((ax[2, 1], "eta_wall", "η against φ", "η", False),
                                         (ax[2, 2], "eta_filaments", "filament stress over φ", "Σ^f_xy / φ", True)):
        for re in (0.1, 10.0):
            for bt in (0.02, 0.5):
                s = series(rows, col, {"re": re, "bt": bt}, "phi")
                if s:
                    a.errorbar([t[0] for t in s], [t[1] / (t[0] if scale else 1) for t in s],
                               yerr=[t[2] / (t[0] if scale else 1) for t in s], marker="o", capsize=3,
                               label=f"Re {re:g}, B̃ {bt:g}")
        a.set_xlabel("φ")
        a.set_title(title)
        a.set_ylabel(ylabel)
        a.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "figures.png", dpi=90)
    # N1 against φ on its own.
    fig, a = plt.subplots(figsize=(6, 4.5))
    for re in (0.1, 10.0):
        for bt in (0.02, 0.5):
            s = series(rows, "n1", {"re": re, "bt": bt}, "phi")
            if s:
                a.errorbar([t[0] for t in s], [t[1] for t in s], yerr=[t[2] for t in s], marker="o",
                           capsize=3, label=f"Re {re:g}, B̃ {bt:g}")
    a.set_xlabel("φ")
    a.set_ylabel("N1 / μγ̇")
    a.set_title("N1 against φ")
    a.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "n1_phi.png", dpi=90)


def costs(path, out):
    """`cosim report`'s cost per step (ms) of every completed case."""
    import json
    cols = [("step", "step"), ("fluid_navier_stokes", "Navier–Stokes"), ("ibm_spread", "spread"),
            ("ibm_interpolate", "interpolate"), ("filament_structure_and_coupling", "filaments"),
            ("interaction_search", "search"), ("interaction_forces", "contacts"),
            ("coordination", "coordination"), ("recording", "recording")]
    print("| case | it/step | " + " | ".join(c[1] for c in cols) + " | simulated time per wall hour | wall s |")
    print("|---" * (len(cols) + 4) + "|")
    for r in csv.DictReader(open(path)):
        f = report_file(out, r["case"], "report.json")
        if r["status"] != "completed" or f is None:
            continue
        c = json.load(open(f))["cost_per_step"]
        cells = [f"{1e3 * c[k]:.2f}" if c.get(k) is not None else "-" for k, _ in cols]
        print(f"| {r['case']} | {float(r['mean_iterations']):.3f} | " + " | ".join(cells) +
              f" | {c['simulated_time_per_wall_hour']:.1f} | {float(r['wall_seconds']):.0f} |")


def results(path):
    """Every case of the table, its state and its averages."""
    print("| case | Re | B̃ | φ | status | steady, window | η_wall | η_stress | N1 | filament share | "
          "L_e | Ẽ_b | θ (deg) | resumed (differing) |")
    print("|---" * 14 + "|")
    for r in csv.DictReader(open(path)):
        v = lambda k, d=4: f"{float(r[k]):.{d}f}" if r[k] else "-"
        pm = lambda k, d=4: f"{v(k, d)} ± {v(k + '_err', d)}" if r[k] else "-"
        done = r["status"] == "completed"
        print(f"| {r['case']} | {float(r['reynolds']):g} | {float(r['bending_tilde']):.4g} | "
              f"{float(r['volume_fraction']):g} | {r['status'][:60]} | "
              + (f"{r['steady']}, {float(r['window_from']):.1f}–{float(r['window_to']):.1f} | " if done else "- | ")
              + f"{pm('eta_wall')} | {pm('eta_stress')} | {pm('n1', 3)} | "
              + (f"{100 * float(r['filament_share']):.1f} % | " if done else "- | ")
              + f"{pm('end_to_end')} | {v('bending_energy', 6) if done else '-'} | {pm('orientation_deg', 2)} | "
              + (f"{r['segments']} segments, {r['resume_overlap_records']} repeated ({r['resume_overlap_differing']}) |" if done else "- |"))


def window_mean(csv_path, col, t0, t1, batches=10):
    """Mean of `col` over t0 ≤ t ≤ t1 of a report's series.csv, with the standard error of
    `batches` batch means (as `cosim report`)."""
    v = [float(r[col]) for r in csv.DictReader(open(csv_path)) if t0 <= float(r["time"]) <= t1]
    per = len(v) // batches
    means = [sum(v[b * per:(b + 1) * per]) / per for b in range(batches)]
    m = sum(means) / batches
    return sum(v) / len(v), math.sqrt(sum((x - m) ** 2 for x in means) / (batches - 1) / batches)


def dt_check(out, t0=10.0, t1=20.0):
    """The time-resolution check: each `-dt1e-3` case against its Δt = 2e-3 case over t0..t1."""
    print(f"| case | Δt | η_wall, t = {t0:g}–{t1:g} | η_stress | N1 | momentum (η_stress/η_wall − 1) |")
    print("|---|---|---|---|---|---|")
    for half in sorted(p.name for p in out.glob("*-dt1e-3")):
        for dt, case in (("2e-3", half.replace("-dt1e-3", "")), ("1e-3", half)):
            f = report_file(out, case, "series.csv")
            if f is None:
                print(f"| {case} | {dt} | not run yet | | | |")
                continue
            w, s, n = (window_mean(f, c, t0, t1) for c in ("eta_wall", "eta_stress", "n1"))
            print(f"| {case} | {dt} | {w[0]:.4f} ± {w[1]:.4f} | {s[0]:.4f} ± {s[1]:.4f} | "
                  f"{n[0]:.3f} ± {n[1]:.3f} | {s[0] / w[0] - 1:+.2e} |")


def transients(out, dest):
    """η_wall, N1 and the mean orientation against t of every case with a report."""
    files = sorted(f for f in out.glob("*/report/series.csv")) or sorted(out.glob("*/series.csv"))
    if not files:
        return
    fig, ax = plt.subplots(3, 1, figsize=(9, 10), sharex=True)
    for f in files:
        rows = list(csv.DictReader(open(f)))
        t = [float(r["time"]) for r in rows]
        for a, col in zip(ax, ("eta_wall", "n1", "filaments.mean_orientation_deg")):
            a.plot(t, [float(r[col]) for r in rows], lw=1,
                   label=f.parent.parent.name if f.parent.name == "report" else f.parent.name)
    for a, y in zip(ax, ("η_wall", "N1 / μγ̇", "mean orientation (deg)")):
        a.set_ylabel(y)
    ax[0].legend(fontsize=7)
    ax[-1].set_xlabel("t γ̇")
    fig.tight_layout()
    fig.savefig(dest / "transients.png", dpi=90)


def main():
    path = pathlib.Path(sys.argv[1]) if len(sys.argv) > 1 else HERE / "results.csv"
    rows = load(path)
    plot(rows, HERE)
    results(path)
    print()
    print("| trend | the paper | measured here | reproduced |")
    print("|---|---|---|---|")
    for t in trends(rows):
        print("| " + " | ".join(t) + " |")
    if len(sys.argv) > 2:
        out = pathlib.Path(sys.argv[2])
        print()
        costs(path, out)
        print()
        dt_check(out)
        transients(out, HERE)


if __name__ == "__main__":
    main()
