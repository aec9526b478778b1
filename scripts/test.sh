#!/usr/bin/env bash
# Runs binpick's test suite: the whole GoogleTest suite (ctest) on the Release build in build/,
# then the packaging phase (scripts/package_test.sh: build the .deb from build/, install it,
# run the installed demo, purge, check for leftovers), then the pose, config, bad-input, mesh,
# synthesis, controller-application and robot-link tests again under AddressSanitizer +
# UndefinedBehaviorSanitizer in build-asan/, then the fuzzers.
# Sets up dependencies and builds first when needed.
#   scripts/test.sh            everything
#   BINPICK_NO_PACKAGE=1 scripts/test.sh   skip the packaging phase
#   BINPICK_NO_ASAN=1 scripts/test.sh   skip the sanitizer pass (quicker while developing)
#   BINPICK_FUZZ_SECONDS=N              run each libFuzzer target N s (default 60; 0 skips them)
set -euo pipefail
cd "$(dirname "$0")/.."
jobs=$(nproc)

if [ ! -f build/CMakeCache.txt ]; then
  scripts/setup.sh
else
  BINPICK_SKIP_BUILD=1 scripts/setup.sh
  cmake --build build -j "$jobs"
fi
(cd build && ctest --output-on-failure -j "$jobs")

if [ "${BINPICK_NO_PACKAGE:-0}" != "1" ]; then
  BINPICK_JOBS="$jobs" scripts/package_test.sh
fi

if [ "${BINPICK_NO_ASAN:-0}" != "1" ]; then
  cmake -S . -B build-asan -G Ninja -DCMAKE_BUILD_TYPE=Release -DCMAKE_CXX_FLAGS_RELEASE="-O1 -g1 -DNDEBUG" \
    -DCMAKE_C_FLAGS_RELEASE="-O1 -g1 -DNDEBUG" -DBINPICK_SANITIZE=ON \
    -DBINPICK_BUILD_BENCH=OFF "-DCMAKE_CXX_COMPILER_LAUNCHER=env;CCACHE_SLOPPINESS=pch_defines,time_macros;ccache" \
    >/dev/null
  # Not the CLI or the cell: the functions behind them are what these tests feed bad input.
  cmake --build build-asan -j "$jobs" --target test_bad_input test_pose test_mesh \
    binpick_motoplus_tests binpick_robot_link_tests
  # PCL's STL reader frees with a mismatched operator (a PCL bug, not ours); OpenMP's and
  # VTK's one-time allocations are reported as leaks at exit.
  export ASAN_OPTIONS=alloc_dealloc_mismatch=0:detect_leaks=0:abort_on_error=1
  export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
  # Two synthesis tests run in the Release pass only: FullResolutionRenderIsFast times the
  # render of an optimized build, which the sanitizers make 3-5x slower (2.6 s against its 2 s
  # on a 2-core Xeon); CrowdedBinHasNoInterpenetration stacks 12 brackets, then 12 bushings, in
  # a small bin: 115 s of the pass's 119 s there (the other Synth tests drop parts under the
  # sanitizers too).
  (cd build-asan && ctest --output-on-failure -j "$jobs" -R '^(BadInput|PVar|Chain|Rotation|Config|Mesh|Synth|PoseFiles|motoplus\.|robot_link\.)' \
    -E '^Synth\.(FullResolutionRenderIsFast|CrowdedBinHasNoInterpenetration)$')
fi

# libFuzzer targets of the controller's line parser and the HSES decoder (clang, from setup.sh):
# a crash, sanitizer report or failed round-trip property fails the run.
fuzz_seconds="${BINPICK_FUZZ_SECONDS:-60}"
if [ "$fuzz_seconds" != "0" ]; then
  FUZZ_BUILD_JOBS="$jobs" scripts/fuzz.sh "$fuzz_seconds"
fi
