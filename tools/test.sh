#!/usr/bin/env bash
# Set up, build (incrementally) and run the whole test suite. PRESET=debug for the sanitiser build.
set -euo pipefail
cd "$(dirname "$0")/.."
preset=${PRESET:-ci}
bash tools/setup.sh
cmake --preset "$preset" >/dev/null
cmake --build --preset "$preset"
ctest --preset "$preset"
