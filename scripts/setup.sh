#!/usr/bin/env bash
# Fresh machine to first results: installs everything, installs pas, then runs the main job on a
# small default (a short evaluation of both ORCA baselines and one rendered episode) into out/.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install_deps.sh
python3 -m pip install -q --no-build-isolation .
mkdir -p out
python3 -m pas.evaluate --method gt-orca --episodes 100 --out out/gt_orca.json
python3 -m pas.evaluate --method obs-orca --episodes 100 --out out/obs_orca.json
python3 -m pas.table out/gt_orca.json out/obs_orca.json
python3 -m pas.render --method obs-orca --seed 1000 --out out/episode
echo "results in out/: gt_orca.json obs_orca.json episode/"
