#!/usr/bin/env bash
# Installs every Debian 12 package GroomLight needs to build, test and run.
# Idempotent and non-interactive; run as root (or through sudo). chromium is for the test that
# opens `groomlight report`'s page in a real browser (headless).
# Usage: bash deploy/install_deps.sh [--build-only]
set -euo pipefail

# What building the two binaries needs (--build-only: the container's build stage).
PACKAGES=(
  build-essential cmake ninja-build ccache pkg-config git
  libembree-dev libtbb-dev
  libopenimageio-dev openimageio-tools libopenexr-dev
  libgrpc++-dev libprotobuf-dev protobuf-compiler protobuf-compiler-grpc
  libeigen3-dev libspdlog-dev libsqlite3-dev libssl-dev openssl libcli11-dev nlohmann-json3-dev
  libassimp-dev
  libopenmpi-dev openmpi-bin
)
# What the tests, benchmarks, fuzzing and checks need on top.
if [ "${1:-}" != "--build-only" ]; then
  PACKAGES+=(
    libgtest-dev libgmock-dev libbenchmark-dev
    python3 python3-matplotlib
    clang-format
    clang-14 libclang-rt-14-dev
    systemd
    slurm-wlm munge libpmix-dev
    chromium
  )
fi

SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi

missing=()
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ "${#missing[@]}" -eq 0 ]; then
  echo "install_deps: all ${#PACKAGES[@]} packages already installed"
  exit 0
fi
echo "install_deps: installing ${missing[*]}"
$SUDO apt-get update
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y --no-install-recommends "${missing[@]}"
