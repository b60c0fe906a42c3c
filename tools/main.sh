#!/usr/bin/env bash
# The README's main job: set up, build, then train the default pipeline (MAPPO in the report's
# setting) into a run directory and report it.
set -euo pipefail
cd "$(dirname "$0")/.."
preset=${PRESET:-release}
bash tools/setup.sh
cmake --preset "$preset" >/dev/null
cmake --build --preset "$preset" --target marlflow mf_plugin_mappo
marlflow="build/$preset/tools/marlflow"
"$marlflow" validate pipelines/demo.json
"$marlflow" run pipelines/demo.json  # a tiny graph: per-node timings
# MAPPO in the report's setting (3 agents, 1500 single-env training episodes of 75 steps, a few
# seconds): run directory runs/mappo-main (metrics.csv, checkpoints, summary.json, eval.csv),
# the greedy evaluation of metrics.md, then its results table.
"$marlflow" validate pipelines/mappo.json
"$marlflow" train pipelines/mappo.json --out runs/mappo-main --force
"$marlflow" report runs/mappo-main --out runs/mappo-main/results.md
