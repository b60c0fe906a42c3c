#!/usr/bin/env bash
# Set up, build (incrementally) and run the whole test suite. PRESET=debug for the suite under
# ASan + UBSan (Clang, with the fuzz targets built), PRESET=tsan for the executor, plugin and
# graph tests under ThreadSanitizer.
set -euo pipefail
cd "$(dirname "$0")/.."
preset=${PRESET:-ci}
bash tools/setup.sh "$preset"
cmake --preset "$preset" >/dev/null
cmake --build --preset "$preset"
ctest --preset "$preset"
