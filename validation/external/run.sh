#!/bin/sh
# PyElastica 1.0 as the filament model, through FMI 3.0 (pythonfmu3) and fmu-node, against the
# native flexible node on the same scenes. validation/external/README.md has the results.
#
#   sh validation/external/run.sh [OUT]     (after cargo build --release --workspace)
#
# Makes a venv of its own (OUT/venv: pyelastica==1.0.0, pythonfmu3==0.3.4), builds the two
# FMUs, runs the hanging filament (5000 steps) and the Jeffery orbit at L/d 16 (t = 100;
# with ghosts at d/2 to t = 60) natively and through the FMUs, and prints the comparison
# (analyse.py).
set -eu
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
out=${1:-$root/out/external}
cosim=$root/target/release/cosim
mkdir -p "$out"
if [ ! -x "$out/venv/bin/python" ]; then
  python3 -m venv "$out/venv"
  "$out/venv/bin/pip" install --quiet pyelastica==1.0.0 pythonfmu3==0.3.4
fi
py=$out/venv/bin/python
site=$("$py" -c "import os, pythonfmu3; print(os.path.dirname(os.path.dirname(pythonfmu3.__file__)))")
libpython=$("$py" -c "import sysconfig, os; print(os.path.join(sysconfig.get_config_var('LIBDIR'), sysconfig.get_config_var('INSTSONAME')))")
cd "$out"
cp "$here"/elastica_filament.py "$here"/hanging_fmu.py "$here"/jeffery_rod.py \
  "$here"/jeffery_fmu.py "$here"/jeffery_centreline_fmu.py .
rm -f Hanging.fmu Jeffery.fmu JefferyCentreline.fmu
"$py" -m pythonfmu3 build -f hanging_fmu.py elastica_filament.py --no-external-tool
for f in jeffery_fmu jeffery_centreline_fmu; do
  "$py" -m pythonfmu3 build -f $f.py jeffery_rod.py elastica_filament.py --no-external-tool
done
# The scenes: the hanging filament as the repository has it (recorded every step); the Jeffery
# orbit of validation/jeffery/jeffery-16.toml, explicit coupling (an FMU without state):
# natively with the ghosts at d/2 (the repository's) and at Δx/4 (the nearest to a
# centreline the scene allows), and through the FMUs with ghosts at d/2 (to t = 60: it costs
# most) and at the centreline (to t = 100).
sed 's/interval = 20/interval = 1/' "$root/scenes/hanging-filament.toml" > hanging-native.toml
sed 's|\[filaments\]|[filaments]\nfmu = "Hanging.fmu"|' hanging-native.toml > hanging-elastica.toml
sed 's/steps = 32000/steps = 20000/; s|\[record\]|[coupling]\nscheme = "explicit"\n\n[record]|' \
  "$root/validation/jeffery/jeffery-16.toml" > jeffery-native.toml
sed 's/ghost_radius = 0.5/ghost_radius = 0.25/' jeffery-native.toml > jeffery-centreline.toml
sed 's|\[filaments\]|[filaments]\nfmu = "JefferyCentreline.fmu"|' jeffery-native.toml \
  > jeffery-elastica-centreline.toml
sed 's|\[filaments\]|[filaments]\nfmu = "Jeffery.fmu"|; s/steps = 20000/steps = 12000/' \
  jeffery-native.toml > jeffery-elastica.toml
for s in hanging-native hanging-elastica jeffery-native jeffery-centreline \
  jeffery-elastica-centreline jeffery-elastica; do
  if [ ! -f "$s/summary.json" ]; then
    COSIM_FMU_PRELOAD=$libpython PYTHONPATH=$site "$cosim" run "$s.toml" --out "$s" --quiet --overwrite
  fi
done
python3 "$here/analyse.py" "$out"
