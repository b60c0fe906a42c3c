#!/usr/bin/env bash
# The README's main job: set up, build, then run the report's comparison (experiments/report.json:
# GACRL, QMIX, MAPPO and IPPO in the report's setting, and MAPPO, IPPO and QMIX with GACRL's entity
# encoder, 3 seeds each, random and oracle policies as references), print its results table and
# the path of report.html. Repeating it reuses the finished runs (and resumes an interrupted one);
# SEEDS=5 bash tools/main.sh for 5 seeds.
set -euo pipefail
cd "$(dirname "$0")/.."
preset=${PRESET:-release}
seeds=${SEEDS:-3}
bash tools/setup.sh
cmake --preset "$preset" >/dev/null
cmake --build --preset "$preset" --target marlflow mf_plugin_mappo mf_plugin_ippo \
  mf_plugin_qmix mf_plugin_gacrl
marlflow="build/$preset/tools/marlflow"
"$marlflow" compare experiments/report.json --validate
# Trainings two side by side (one core each); results.md, figures/ and report.html in runs/report.
"$marlflow" compare experiments/report.json --seeds "$seeds" --jobs 2 --out runs/report
