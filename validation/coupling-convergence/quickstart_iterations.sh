#!/bin/sh
# The first five steps of the quickstart (32³, Re 0.1, Δt 5e-3) with implicit coupling and each
# acceleration, 40 iterations at most, committed unconverged (continue): residual histories.
# Usage: sh validation/coupling-convergence/quickstart_iterations.sh OUT (from the repository root).
set -e
out=${1:-out/coupling-iterations}
mkdir -p "$out"
for acc in none aitken iqn-ils; do
  sed "s/^steps = 400/steps = 5/" scenes/quickstart.toml > "$out/$acc.toml"
  printf '\n[coupling]\nscheme = "implicit"\nacceleration = "%s"\non_divergence = "continue"\nmax_iterations = 40\n' "$acc" >> "$out/$acc.toml"
  target/release/cosim run "$out/$acc.toml" --out "$out/$acc" --overwrite --quiet > /dev/null
  echo "== $acc (step, iterations, residual after each)"
  python3 validation/coupling-convergence/histories.py "$out/$acc/run.mcap" 5
done
