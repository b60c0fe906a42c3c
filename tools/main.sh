#!/usr/bin/env bash
# The README's main job: set up, build, validate and run the default pipeline (per-node timings).
set -euo pipefail
cd "$(dirname "$0")/.."
preset=${PRESET:-release}
bash tools/setup.sh
cmake --preset "$preset" >/dev/null
cmake --build --preset "$preset" --target marlflow mf_plugin_mappo
marlflow="build/$preset/tools/marlflow"
"$marlflow" validate pipelines/demo.json
"$marlflow" run pipelines/demo.json
# MAPPO in the report's setting (1500 training episodes, ~10 s): per-node timings and metric table.
"$marlflow" validate pipelines/mappo.json
"$marlflow" run pipelines/mappo.json
