#!/usr/bin/env bash
# Runs binpick's test suite: the whole GoogleTest suite (ctest) on the Release build in build/,
# then the packaging phase (scripts/package_test.sh: build the .deb from build/, install it,
# run the installed demo, purge, check for leftovers), then the pose, config, bad-input, mesh,
# synthesis, controller-application and robot-link tests again under AddressSanitizer +
# UndefinedBehaviorSanitizer in build-asan/, then a ten-minute soak of the cell under faults
# (scripts/soak.sh), then the fuzzers.
# Sets up dependencies and builds first when needed. The packaging phase installs and purges
# system packages: it says so before it starts, and refuses to run (scripts/package_test.sh
# exits 3) on a machine with binpick packages it did not install itself, such as a cell PC.
# The last line is the verdict: the phases that ran and whether they all passed, or the phase
# that failed.
#   scripts/test.sh            everything
#   BINPICK_NO_PACKAGE=1 scripts/test.sh   skip the packaging phase
#   BINPICK_NO_ASAN=1 scripts/test.sh   skip the sanitizer pass (quicker while developing)
#   BINPICK_FUZZ_SECONDS=N              run each libFuzzer target N s (default 60; 0 skips them)
#   BINPICK_SOAK_MINUTES=N              the cell's soak under faults (default 10; 0 skips it)
set -euo pipefail
cd "$(dirname "$0")/.."
jobs=$(nproc)

# The verdict, printed last whatever happens: `set -e` ends the script at the first failing
# phase, and this trap names it.
phase=build     # the phase running
passed=()       # the phases that passed, in order
skipped=()      # the phases left out on request
list() {
  local out="" p
  for p in "$@"; do out+="${out:+, }$p"; done
  printf '%s' "${out:-none}"
}
verdict() {
  local rc=$?
  trap - EXIT
  if [ $rc -eq 0 ]; then
    echo "test.sh: $(list "${passed[@]}"): all passed${skipped[0]+ (skipped: $(list "${skipped[@]}"))}"
  else
    local why=""
    if [ "$phase" = package ] && [ $rc -eq 3 ]; then
      why="; package_test.sh refused: binpick packages it did not install are on this machine (BINPICK_NO_PACKAGE=1 skips the phase)"
    fi
    echo "test.sh: FAILED in $phase (exit $rc)$why; passed before it: $(list "${passed[@]}")"
  fi
  exit $rc
}
trap verdict EXIT

if [ ! -f build/CMakeCache.txt ]; then
  scripts/setup.sh
else
  BINPICK_SKIP_BUILD=1 scripts/setup.sh
  cmake --build build -j "$jobs"
fi
phase=ctest
(cd build && ctest --output-on-failure -j "$jobs")
passed+=(ctest)

if [ "${BINPICK_NO_PACKAGE:-0}" != "1" ]; then
  phase=package
  version=$(sed -n 's/^CMAKE_PROJECT_VERSION:STATIC=//p' build/CMakeCache.txt)
  echo "package check: installs binpick_${version:-<version>}_amd64.deb and binpick-dev_${version:-<version>}_amd64.deb," \
    "creates the system user binpick, runs the installed service and demo, then purges both" \
    "(refuses if binpick is installed and not by this check); BINPICK_NO_PACKAGE=1 skips this"
  BINPICK_JOBS="$jobs" scripts/package_test.sh
  passed+=(package)
else
  echo "package check: skipped (BINPICK_NO_PACKAGE=1): no package is installed or purged"
  skipped+=(package)
fi

if [ "${BINPICK_NO_ASAN:-0}" != "1" ]; then
  phase=sanitizers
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
  # Two synthesis tests run in the Release pass only, for the time they would take under the
  # sanitizers: FullResolutionRenderShowsEveryPart renders two full 1920x1200 frames;
  # CrowdedBinHasNoInterpenetration stacks 12 brackets, then 12 bushings, in a small bin (the
  # other Synth tests drop parts under the sanitizers too).
  (cd build-asan && ctest --output-on-failure -j "$jobs" -R '^(BadInput|PVar|Chain|Rotation|Config|Mesh|Synth|PoseFiles|motoplus\.|robot_link\.)' \
    -E '^Synth\.(FullResolutionRenderShowsEveryPart|CrowdedBinHasNoInterpenetration)$')
  passed+=(sanitizers)
else
  skipped+=(sanitizers)
fi

# Ten minutes of the whole cell against the controller simulator, one fault a minute (the
# controller killed, the connection reset, the camera stalled, idle HTTP clients, ...): no pick
# lost or run twice, a pick every minute, memory, threads and descriptors flat after minute 6.
# scripts/soak.sh --minutes 60 is the hour's run (bench/RESULTS.md).
soak_minutes="${BINPICK_SOAK_MINUTES:-10}"
if [ "$soak_minutes" != "0" ]; then
  phase=soak
  scripts/soak.sh --minutes "$soak_minutes" --out build/soak
  passed+=(soak)
else
  skipped+=(soak)
fi

# libFuzzer targets of the controller's line parser and the HSES decoder (clang, from setup.sh):
# a crash, sanitizer report or failed round-trip property fails the run.
fuzz_seconds="${BINPICK_FUZZ_SECONDS:-60}"
if [ "$fuzz_seconds" != "0" ]; then
  phase=fuzz
  FUZZ_BUILD_JOBS="$jobs" scripts/fuzz.sh "$fuzz_seconds"
  passed+=(fuzz)
else
  skipped+=(fuzz)
fi
