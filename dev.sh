#!/usr/bin/env bash
# hvr developer entry point: installs what the build needs (Debian packages), builds into build/,
# and runs the main jobs.  Usage: ./dev.sh [build|test|demo|bench|peers|peers-gpu|clean]
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")"

# Everything the build and the tests need, by Debian package name.
packages=(cmake g++ make pkg-config
          libglm-dev nlohmann-json3-dev libcli11-dev
          libopenimageio-dev libniftiio-dev libnifti2-dev libznz-dev zlib1g-dev
          libgtest-dev libgmock-dev libbenchmark-dev
          libegl-dev libgl-dev libegl-mesa0 libgl1-mesa-dri)
# Installed when the distribution still has it (Mesa 25.1 dropped OSMesa); hvr opens it at run time.
optional_packages=(libosmesa6)

install_missing() {
  local missing=()
  for p in "$@"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q 'install ok installed' || missing+=("$p")
  done
  [ ${#missing[@]} -eq 0 ] && return 0
  echo "dev.sh: installing ${missing[*]}" >&2
  local sudo=""
  [ "$(id -u)" -ne 0 ] && sudo="sudo"
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
}

install_optional() {
  for p in "$@"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q 'install ok installed' && continue
    apt-cache show "$p" >/dev/null 2>&1 && install_missing "$p" || echo "dev.sh: $p is not available; skipping it" >&2
  done
}

build() {
  install_missing "${packages[@]}"
  install_optional "${optional_packages[@]}"
  local werror=OFF
  [ "${CI:-}" = "true" ] && werror=ON
  cmake -S . -B build -DCMAKE_BUILD_TYPE=Release -DHVR_WERROR=$werror >/dev/null
  cmake --build build -j "$(nproc)"
}

case "${1:-build}" in
  build) build ;;
  test)
    build
    ctest --test-dir build --output-on-failure -j "$(nproc)" ;;
  demo)
    build
    ./build/app/hvr demo -o demo-out ;;
  bench)
    build
    ./build/bench/hvr_bench --benchmark_repetitions=5 --benchmark_report_aggregates_only=true ;;
  peers)
    build
    install_missing python3 python3-vtk9 python3-numpy xvfb xauth
    xvfb-run -a python3 bench/peers/vtk_raycast_peer.py --hvr ./build/app/hvr "${@:2}" ;;
  peers-gpu)
    build
    install_missing python3 python3-vtk9 python3-numpy xvfb xauth
    xvfb-run -a python3 bench/peers/vtk_gpu_peer.py --hvr ./build/app/hvr "${@:2}" ;;
  clean) rm -rf build demo-out ;;
  *) echo "usage: ./dev.sh [build|test|demo|bench|peers|peers-gpu|clean]" >&2; exit 2 ;;
esac
