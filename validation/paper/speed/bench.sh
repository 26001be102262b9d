#!/bin/sh
# Simulated time per wall hour and the cost of a step from `cosim report` (over t ≥ 0.2), for
# each BIN:SCENE in turn: BIN a folder holding cosim and the node binaries (e.g. a build of
# another commit), SCENE a scene of this folder without .toml (reduced-1thread,
# reduced-2threads: the reduced φ = 0.053 scene, nominal rule, implicit coupling, 1500 steps of
# 2e-3, records every 50). Runs go to /tmp/cosim-speed.
#   validation/paper/speed/bench.sh /path/to/old:reduced-1thread target/release:reduced-2threads
here=$(cd "$(dirname "$0")" && pwd)
mkdir -p /tmp/cosim-speed && cd /tmp/cosim-speed
for cfg in "$@"; do
  bin=${cfg%%:*}; scene=${cfg#*:}
  out=run-$(basename $bin)-$scene
  $bin/cosim run "$here/$scene.toml" --out $out --overwrite --quiet > /dev/null 2>&1
  $bin/cosim report $out/run.mcap --out $out/report --from 0.2 > /dev/null 2>&1
  python3 - "$out" "$bin" "$scene" <<'PY'
import json, sys
c = json.load(open(sys.argv[1] + "/report/report.json"))["cost_per_step"]
s = json.load(open(sys.argv[1] + "/summary.json"))
f = lambda k: f"{1e3 * c[k]:.2f}" if c.get(k) is not None else "-"
print(f"{sys.argv[2]:>24} {sys.argv[3]:>12}  T/h {c['simulated_time_per_wall_hour']:7.1f}  step {f('step')} ms: "
      f"fluid {f('fluid_compute')} (NS {f('fluid_navier_stokes')}, spread {f('ibm_spread')}, interp {f('ibm_interpolate')}), "
      f"filaments {f('filament_compute')}, coord {f('coordination')}, rec {f('recording')}; it/step {s['coupling']['mean_iterations']:.3f}")
PY
done
