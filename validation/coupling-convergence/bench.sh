#!/bin/sh
# The cost of a step of the reduced suspension at Δt = 1e-3: explicit, implicit (the default
# tolerance 1e-3) and implicit with tolerance 3e-3, run one after the other on an otherwise idle
# machine: 600 steps (t = 0.6), the cost table of `cosim report --from 0.2` (after the
# start-up's long iterations), seconds per step.
# Usage: sh validation/coupling-convergence/bench.sh OUT (from the repository root)
set -e
out=${1:-out/coupling-bench}
mkdir -p "$out"
for case in explicit implicit implicit-3e-3; do
  sed -e 's/^steps = 1000/steps = 600/' -e 's/^interval = 20/interval = 5/' scenes/suspension-reduced.toml > "$out/$case.toml"
  case $case in
    explicit) printf '\n[coupling]\nscheme = "explicit"\n' >> "$out/$case.toml" ;;
    implicit) printf '\n[coupling]\nscheme = "implicit"\n' >> "$out/$case.toml" ;;
    implicit-3e-3) printf '\n[coupling]\nscheme = "implicit"\ntolerance = 3e-3\n' >> "$out/$case.toml" ;;
  esac
  target/release/cosim run "$out/$case.toml" --out "$out/$case" --overwrite --quiet > /dev/null
  target/release/cosim report "$out/$case/run.mcap" --out "$out/$case/report" --from 0.2 > /dev/null
  python3 - "$out/$case" "$case" <<'PY'
import json, sys
d, case = sys.argv[1], sys.argv[2]
r = json.load(open(d + "/report/report.json"))
s = json.load(open(d + "/summary.json"))
c = r["cost_per_step"]
it = (r.get("coupling") or {}).get("window") or {}
print(f"{case}: step {c['step']*1e3:.2f} ms = fluid {c['fluid_compute']*1e3:.2f} "
      f"(Navier–Stokes {c['fluid_navier_stokes']*1e3:.2f}, spread {c['ibm_spread']*1e3:.2f}, "
      f"interpolate {c['ibm_interpolate']*1e3:.2f}) + filaments {c['filament_compute']*1e3:.2f} "
      f"+ transfer {c.get('transfer', 0)*1e3:.2f} + coordination {c['coordination']*1e3:.2f} ms; "
      f"iterations {it.get('mean_iterations', 1):.2f}; {s['seconds_per_step']*1e3:.2f} ms per step over the whole run")
PY
done
