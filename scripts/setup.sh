#!/usr/bin/env bash
# Fresh machine to first results: installs everything (Debian packages, the virtual environment
# .venv with the Python packages), installs pas into .venv, then runs the main job on a small
# default (a short evaluation of both ORCA baselines and one rendered episode) into out/.
# Afterwards, in a new shell:  source .venv/bin/activate
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install_deps.sh
source scripts/venv.sh
echo "== pip: building and installing pas into $VIRTUAL_ENV (compiles the C++ core, 1-3 min)"
python -m pip install --no-build-isolation --progress-bar on .
mkdir -p out
echo "== main job: both ORCA baselines on 100 test episodes, one rendered episode"
python -m pas.evaluate --method gt-orca --episodes 100 --out out/gt_orca.json
python -m pas.evaluate --method obs-orca --episodes 100 --out out/obs_orca.json
python -m pas.table out/gt_orca.json out/obs_orca.json
python -m pas.render --method obs-orca --seed 1000 --out out/episode
echo "results in out/: gt_orca.json obs_orca.json episode/"
echo "the environment: source .venv/bin/activate   (then python -m pas.... from any folder)"
