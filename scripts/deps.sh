#!/usr/bin/env bash
# Installs the Debian 12 packages adaptive-rollout needs, and only those that are missing.
# Idempotent: when everything is present it prints one line and touches nothing.
# Needs root (or sudo) only when something is missing.
set -euo pipefail

# Keep this list and the README's "Dependencies" table in sync.
PACKAGES=(
  cmake make g++ pkg-config
  libtorch-dev          # LibTorch 1.13.1, the C++ API (pulls libopenblas-dev headers)
  libopenblas0-pthread  # fast BLAS for torch's small matmuls (reference BLAS is 4-6x slower)
  libeigen3-dev         # env dynamics in double precision
  libspdlog-dev         # logging
  libgtest-dev libgmock-dev  # unit tests
  libcli11-dev          # command-line parsing for the mains
  libbenchmark-dev      # Google Benchmark microbenchmarks (experiments/bench_micro)
  python3               # independent CartPole reference used by one ctest
  gnuplot-nox           # PNG figures of the experiments (pngcairo terminal)
)

# `deps.sh --peer` adds what the PyTorch peer needs for the side-by-side benchmark
# (scripts/bench.sh); no test needs it.
for arg in "$@"; do
  case "$arg" in
    --peer) PACKAGES+=(python3-torch) ;;
    *) echo "deps: option '$arg' is invalid; expected --peer or nothing" >&2; exit 2 ;;
  esac
done

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "deps: all ${#PACKAGES[@]} packages present"
  exit 0
fi

echo "deps: installing ${missing[*]}"
SUDO=""
if [ "$(id -u)" -ne 0 ]; then
  if command -v sudo >/dev/null 2>&1; then SUDO="sudo"; else
    echo "deps: missing packages (${missing[*]}) and not root; rerun as root" >&2
    exit 1
  fi
fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"

# Debian's libtorch links against whatever libblas.so.3 alternative is selected; make sure the
# pthread OpenBLAS is the one in use (the reference BLAS is what Debian picks by default otherwise).
blas=$(update-alternatives --list libblas.so.3-x86_64-linux-gnu 2>/dev/null | grep openblas-pthread | head -n 1 || true)
if [ -n "$blas" ]; then
  $SUDO update-alternatives --set libblas.so.3-x86_64-linux-gnu "$blas" >/dev/null
fi
echo "deps: done"
