#!/usr/bin/env bash
# hvr developer entry point: installs what the build needs (Debian packages), builds into build/,
# and runs the main jobs.
# Usage: ./dev.sh [build|test|sanitize|fuzz [SECONDS]|demo|bench|peers|peers-gpu|clean]
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")"

# Everything the build and the tests need, by Debian package name.
packages=(cmake g++ make pkg-config
          libglm-dev nlohmann-json3-dev libcli11-dev
          libopenimageio-dev libniftiio-dev libnifti2-dev libznz-dev zlib1g-dev
          libgtest-dev libgmock-dev libbenchmark-dev
          libegl-dev libgl-dev libegl-mesa0 libgl1-mesa-dri
          libvolpack1-dev libtet1.5-dev libpugixml-dev
          python3-matplotlib)  # bench/plot.py, run by hvr bench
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

# The sanitizer and fuzzing builds: clang with its runtimes and OpenMP.
clang_packages=(clang libclang-rt-14-dev libomp-14-dev)
sanitizers="-fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer"

# clang build in $1 with AddressSanitizer and UndefinedBehaviorSanitizer; extra cmake args follow.
clang_build() {
  local dir=$1
  shift
  install_missing "${packages[@]}" "${clang_packages[@]}"
  install_optional "${optional_packages[@]}"
  cmake -S . -B "$dir" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ \
        -DCMAKE_CXX_FLAGS="$sanitizers" -DCMAKE_EXE_LINKER_FLAGS="$sanitizers" "$@" >/dev/null
}

# The suites that run under the sanitizers: core, I/O, raycast, the fuzz replays and the command
# line; the GL suites too (llvmpipe), with Mesa's own allocations suppressed (tests/lsan.supp).
sanitize() {
  clang_build build-asan -DHVR_WERROR=OFF
  cmake --build build-asan -j "$(nproc)"
  # intercept_tls_get_addr=0: clang 14's runtime finds each dynamic-TLS block of a dlopen()ed
  # library (Mesa's) by guessing from the address __tls_get_addr returns; when an ordinary block
  # happens to sit 16 bytes past a page boundary it reads a glibc-2.19 header that is not there,
  # records a range like 0x2da6-0x1800003ea8, and LeakSanitizer's tracer faults scanning it at exit
  # ("Tracer caught signal 11"; google/sanitizers#1322, fixed in LLVM 17). Without the
  # interception dynamic TLS is not scanned; it belongs to Mesa alone, whose allocations
  # tests/lsan.supp suppresses anyway. docs/reliability.md has more.
  export ASAN_OPTIONS="detect_leaks=1:abort_on_error=1:strict_string_checks=1:intercept_tls_get_addr=0"
  export LSAN_OPTIONS="suppressions=$PWD/tests/lsan.supp:print_suppressions=0"
  export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
  ctest --test-dir build-asan --output-on-failure -j "$(nproc)"
}

# Each libFuzzer target for $1 seconds (default 60), from its seeds and its checked-in corpus;
# new inputs go to build-fuzz/corpus/<target>, crashes to build-fuzz/artifacts/.
fuzz() {
  local seconds=${1:-60}
  clang_build build-fuzz -DHVR_FUZZ=ON
  local targets=(nifti nrrd vtk raw scene mesh tetmesh hvrl)
  cmake --build build-fuzz -j "$(nproc)" --target hvr_fuzz_seeds "${targets[@]/#/fuzz_}"
  ./build-fuzz/tests/fuzz/hvr_fuzz_seeds build-fuzz/seeds
  mkdir -p build-fuzz/artifacts
  local failed=()
  for t in "${targets[@]}"; do
    mkdir -p "build-fuzz/corpus/$t" "build-fuzz/seeds/$t"  # libFuzzer exits on a missing folder; not every target has seeds
    echo "dev.sh fuzz: $t for ${seconds}s" >&2
    if ! ASAN_OPTIONS="detect_leaks=1" ./build-fuzz/tests/fuzz/fuzz_$t -max_total_time="$seconds" -timeout=20 \
         -rss_limit_mb=2048 -max_len=4096 -print_final_stats=1 -artifact_prefix="build-fuzz/artifacts/$t-" \
         "build-fuzz/corpus/$t" "build-fuzz/seeds/$t" "tests/fuzz/corpus/$t" > "build-fuzz/$t.log" 2>&1; then
      failed+=("$t")
    fi
    grep -E "^stat::|ERROR|runtime error|SUMMARY|Test unit written" "build-fuzz/$t.log" >&2 || true
  done
  if [ ${#failed[@]} -ne 0 ]; then
    echo "dev.sh fuzz: findings in ${failed[*]} (inputs in build-fuzz/artifacts/)" >&2
    return 1
  fi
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
    ctest --test-dir build --output-on-failure -j "$(nproc)"
    # The quick speed/error suite as a smoke test: it fails on an error or a NaN image, never on a timing.
    ./build/app/hvr bench --quick -o build/bench-quick
    # The hard cases: fails when a row that passed in the checked-in outcomes fails now (a failing
    # row that failed before is information, docs/stress.md), never on a timing.
    ./build/app/hvr stress --quick -o build/stress-quick --expected bench/stress-expected-quick.json | tail -n 3 ;;
  sanitize) sanitize ;;
  fuzz) fuzz "${@:2}" ;;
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
  clean) rm -rf build build-asan build-fuzz demo-out ;;
  *) echo "usage: ./dev.sh [build|test|sanitize|fuzz [SECONDS]|demo|bench|peers|peers-gpu|clean]" >&2; exit 2 ;;
esac
