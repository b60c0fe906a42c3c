#!/usr/bin/env bash
# Installs the Debian packages marlflow builds with. Idempotent: installs only what is missing.
set -euo pipefail
packages=(build-essential cmake ninja-build git pkg-config
  libeigen3-dev libtbb-dev nlohmann-json3-dev libcli11-dev libxxhash-dev
  libgtest-dev googletest libbenchmark-dev
  gnuplot-nox chromium libpng-dev)
# gnuplot-nox draws the comparison's figures (SVG and cairo PNG terminals); chromium renders
# report.html headless in its test; libpng-dev lets tests decode PNG figures and screenshots.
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
