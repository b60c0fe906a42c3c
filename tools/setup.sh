#!/usr/bin/env bash
# Installs the Debian packages marlflow builds with (for preset $1, default ci). Idempotent:
# installs only what is missing.
set -euo pipefail
packages=(build-essential cmake ninja-build git pkg-config
  libeigen3-dev libtbb-dev nlohmann-json3-dev libcli11-dev libxxhash-dev libhwy-dev
  libgtest-dev googletest libbenchmark-dev
  gnuplot-nox chromium libpng-dev
  libopenmpi-dev openmpi-bin)
# libhwy-dev (Google Highway) holds the nn kernels' SIMD targets, chosen at run time.
# gnuplot-nox draws the comparison's figures (SVG and cairo PNG terminals); chromium renders
# report.html headless in its test; libpng-dev lets tests decode PNG figures and screenshots.
# Open MPI (libopenmpi-dev, and openmpi-bin for mpirun) spreads `marlflow compare` over processes
# and machines (tools/dist/); the build works without it (MF_MPI=AUTO), the ci preset requires it.
# The sanitizer and fuzzing builds (`setup.sh debug` or `setup.sh tsan`, as tools/test.sh passes
# its preset) use Clang: libFuzzer and Clang's sanitizer runtimes are in libclang-rt-14-dev.
case "${1:-}" in
  debug | tsan) packages+=(clang libclang-rt-14-dev) ;;
esac
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q 'install ok installed' || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing ${missing[*]}"
  if [ "$(id -u)" -ne 0 ]; then sudo=sudo; else sudo=; fi
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi
