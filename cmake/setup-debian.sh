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
)

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "setup-debian: all ${#packages[@]} packages present"
  exit 0
fi

echo "setup-debian: installing ${missing[*]}"
if [ "$(id -u)" -eq 0 ]; then sudo=(); else sudo=(sudo); fi
export DEBIAN_FRONTEND=noninteractive
"${sudo[@]}" apt-get update -qq
"${sudo[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}"
