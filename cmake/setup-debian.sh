#!/usr/bin/env bash
# Installs the Debian 12 packages this project needs, only those missing.
# Idempotent: a second run installs nothing. apt-get as root, sudo otherwise.
set -euo pipefail

packages=(
  # build
  build-essential cmake ninja-build
  # libraries (Debian's versions: Eigen 3.4, SUNDIALS 6.4.1, ...)
  libeigen3-dev libsundials-dev libgtest-dev libgmock-dev libbenchmark-dev
  libcli11-dev libtomlplusplus-dev nlohmann-json3-dev
  # Boost.Math (header-only): Student's t quantiles of ballwheel-sim identify
  libboost-dev
  # plots
  gnuplot-nox
  # STM32F4 image (cross build, tests/target/): compiler, newlib, libstdc++,
  # the emulator, and Python 3 for the size report and the test driver
  gcc-arm-none-eabi libnewlib-arm-none-eabi libstdc++-arm-none-eabi-newlib qemu-system-arm
  python3
  # static analysis (.ci/run: cmake/static-analysis.py), the SciPy peer comparison,
  # instruction counts of the benchmarks
  clang-tidy cppcheck python3-scipy valgrind
  # the dashboard's browser tests (headless) and ballwheel-sim animate's video
  chromium ffmpeg
)

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ "$(id -u)" -eq 0 ]; then sudo=(); else sudo=(sudo); fi
export DEBIAN_FRONTEND=noninteractive
updated=0
if [ ${#missing[@]} -eq 0 ]; then
  echo "setup-debian: all ${#packages[@]} packages present"
else
  echo "setup-debian: installing ${missing[*]}"
  "${sudo[@]}" apt-get update -qq
  updated=1
  "${sudo[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

# The dashboard's page and its browser tests take uPlot and playwright-core
# from npm, at the versions of host_sim/web/package-lock.json (no CDN: the
# tool serves them; nothing is fetched at build or run time). Node.js and npm
# come from Debian unless the machine has them already.
if ! command -v npm > /dev/null 2>&1; then
  echo "setup-debian: installing nodejs npm"
  [ "$updated" -eq 1 ] || "${sudo[@]}" apt-get update -qq
  "${sudo[@]}" apt-get install -y -qq --no-install-recommends nodejs npm
fi
web="$(cd "$(dirname "$0")/.." && pwd)/host_sim/web"
if ! npm ls --prefix "$web" > /dev/null 2>&1; then
  echo "setup-debian: npm ci in host_sim/web (uPlot, playwright-core)"
  npm ci --prefix "$web" --no-audit --no-fund --loglevel=error
fi
