#!/usr/bin/env bash
# Build the libFuzzer targets (the controller's line parser, motoplus/fuzz; the simulator's HSES
# decoder, tools/controller_sim) with clang in build-fuzz/ and run each for N
# seconds (default 60). A crash, leak, sanitizer report or failed property exits non-zero.
#   scripts/fuzz.sh [seconds]
set -euo pipefail
seconds="${1:-60}"
root="$(cd "$(dirname "$0")/.." && pwd)"
build="$root/build-fuzz"
jobs="${FUZZ_BUILD_JOBS:-1}"

cmake -S "$root" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ \
  -DBINPICK_FUZZ=ON -DBINPICK_BUILD_TESTS=OFF -DBINPICK_BUILD_BENCH=OFF >/dev/null
cmake --build "$build" -j"$jobs" --target fuzz_line_parser fuzz_hses

status=0
passed=()
failed=()
for target in fuzz_line_parser fuzz_hses; do
  corpus="$build/corpus/$target"
  mkdir -p "$corpus"
  case "$target" in
    fuzz_line_parser)
      printf 'PICK 7 1 0 0 500 0 1 0 0 0 0 1 -400 50\n' >"$corpus/seed_pick"
      printf '1,0,0,500,0,1,0,0,0,0,1,-400' >"$corpus/seed_thesis"
      printf 'HELLO 1 1 pc-a' >"$corpus/seed_hello"
      printf 'PICK 9 -0.69344 -0.633349 0.343557 647.683288574 -0.715602 0.661083 -0.225637 -0.54523468 -0.084212 -0.402307 -0.911632 -444.563415527' >"$corpus/seed_icp"
      ;;
    fuzz_hses)
      # status read (0x72), P501 read (0x7F): the YERC header of docs/yaskawa.md
      printf 'YERC\x20\x00\x00\x00\x03\x01\x00\x01\x00\x00\x00\x0099999999\x72\x00\x01\x00\x00\x01\x00\x00' >"$corpus/seed_status"
      printf 'YERC\x20\x00\x00\x00\x03\x01\x00\x02\x00\x00\x00\x0099999999\x7f\x00\xf5\x01\x00\x01\x00\x00' >"$corpus/seed_pvar"
      ;;
  esac
  echo "== $target for ${seconds}s"
  case "$target" in
    fuzz_line_parser) dict="$root/motoplus/fuzz/line.dict"; bin="$build/motoplus/$target" ;;
    fuzz_hses) dict="$root/tools/controller_sim/hses.dict"; bin="$build/tools/controller_sim/$target" ;;
  esac
  if ! "$bin" -max_total_time="$seconds" -print_final_stats=1 -dict="$dict" \
      -artifact_prefix="$build/$target-" "$corpus"; then
    echo "!! $target failed (artifacts in $build)" >&2
    status=1
    failed+=("$target")
  else
    passed+=("$target")
  fi
done
echo "fuzz: ${seconds} s each; passed: ${passed[*]:-none}; failed: ${failed[*]:-none}"
echo "fuzz: ${#passed[@]} passed, ${#failed[@]} failed"
exit $status
