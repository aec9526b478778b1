#!/usr/bin/env bash
# A soak of the whole cell: `binpick run` on a synthetic bin that refills when it is empty, the
# MotoPlus line protocol to the controller simulator (a time-scaled robot), and one fault every
# minute, in turn:
#   1 the controller killed (SIGKILL) and restarted 2 s later (it loses its RAM and journal)
#   2 the TCP connection reset on both ends (ss -K)
#   3 the camera stalled for 6 s (longer than camera.timeout_ms)
#   4 40 idle and 40 slowloris HTTP clients on the status port for 30 s, /healthz asked meanwhile
#   5 the controller frozen (SIGSTOP) for 4 s, longer than both heartbeat timeouts
#   6 the controller stopped (SIGTERM) and restarted
# Every minute it records picks, failures, RSS, threads, descriptors and the heap in use of
# `binpick run` into soak.csv, and plots them into soak.png (gnuplot). The heap is read with the
# camera stalled at the minute's end, when no frame is in flight: what is then still
# allocated is what the process keeps, and a leak adds to it. The RSS is a high-water mark
# (core/memory.hpp keeps freed memory for the next frame): it steps up when frames in flight
# reach a new peak together, at any time, and only its size is bounded. It fails (exit 1, the
# reason last) when:
#   - a pick ran twice: the controller's job took one sequence number twice;
#   - a pick was lost: the cell's placed count differs from the picks the controller reported
#     PLACED (less those a killed controller forgot before it could send PLACED: the cell counts
#     them lost_in_controller_restart, and they are reported), or a grasp reached a part the
#     synthetic bin no longer had (planned from a frame older than the part's leaving; a grasp
#     where no part has been since its frame is a wrong pose, reported, not failed on);
#   - the cell stopped picking: a minute with no pick;
#   - memory leaked: the idle heap in use more than 1 MB above its value at the baseline minute
#     (10; a run shorter than 30 minutes takes minute 6, when each kind of fault has happened
#     once), or the RSS more than 10 % above it, or descriptors or threads grew;
#   - /healthz did not answer while the HTTP clients were connected, or binpick run did not exit 0.
#   scripts/soak.sh [--minutes N] [--out DIR]     (default 60 minutes, build/soak)
# Uses build/ (BINPICK_BUILD_DIR): tools/binpick and tools/controller_sim/binpick-controller-sim.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)
minutes=60
out=build/soak
while [ $# -gt 0 ]; do
  case "$1" in
    --minutes) minutes="$2"; shift 2 ;;
    --out) out="$2"; shift 2 ;;
    *) echo "soak.sh: unknown option $1 (--minutes N, --out DIR)" >&2; exit 2 ;;
  esac
done
[[ "$minutes" =~ ^[0-9]+$ ]] && [ "$minutes" -ge 3 ] || { echo "soak.sh: --minutes needs a whole number >= 3, got '$minutes'" >&2; exit 2; }
build="${BINPICK_BUILD_DIR:-build}"
binpick="$build/tools/binpick"
sim="$build/tools/controller_sim/binpick-controller-sim"
for b in "$binpick" "$sim"; do
  [ -x "$b" ] || { echo "soak.sh: $b not built (scripts/setup.sh)" >&2; exit 2; }
done
mkdir -p "$out"
out=$(cd "$out" && pwd)
rm -f "$out"/soak.csv "$out"/soak.png "$out"/sim.log "$out"/cell.log "$out"/faults.log

free_port() { python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])'; }
sim_port=$(free_port)
hses_port=$(free_port)
stall="$out/camera.stall"
rm -f "$stall"
# the shared secret of the HELLO challenge, readable by its owner only (both ends insist)
secret="$out/sim.secret"
install -m 600 config/sim.secret "$secret"

# 960x600: the resolution the bracket's suites hold at (no accepted pose off by 5 mm in 616
# parts, bench/RESULTS.md); at 480x300 one pose in a few hundred is, and its grasp misses.
cat > "$out/cell.yaml" <<EOF
# written by scripts/soak.sh
base: $root/config/cell_motoplus.yaml
camera:
  timeout_ms: 3000
  synthetic: {parts: 8, downscale: 2, seed: 11, refill: true, stall_file: $stall}
robot:
  port: $sim_port
  motoplus: {heartbeat_ms: 200, heartbeat_timeout_ms: 1000, secret_file: $secret}
cell:
  empty_poll_ms: 300
service:
  port: 0
  log_cycles: false
EOF
"$binpick" config --check "$out/cell.yaml" >/dev/null

sim_pid=""
start_sim() {
  # line-buffered, so that a SIGKILL loses no line of what it did
  stdbuf -oL -eL "$sim" --port "$sim_port" --hses-port "$hses_port" --secret-file "$secret" \
    --pick-ms 100 --clear-ms 75 --place-ms 100 --return-ms 75 --fail-rate 0.03 \
    --seed "$RANDOM" --pc-timeout-ms 1500 --verbose 1 >> "$out/sim.log" 2>&1 &
  sim_pid=$!
}
cell_pid=""
cleanup() {
  [ -n "$cell_pid" ] && kill -TERM "$cell_pid" 2>/dev/null || true
  [ -n "$sim_pid" ] && kill -CONT "$sim_pid" 2>/dev/null || true
  [ -n "$sim_pid" ] && kill -TERM "$sim_pid" 2>/dev/null || true
  rm -f "$stall"
  wait 2>/dev/null || true
}
trap cleanup EXIT

start_sim
"$binpick" run --config "$out/cell.yaml" > "$out/cell.log" 2>&1 &
cell_pid=$!
port=""
for _ in $(seq 1 600); do
  port=$(sed -n 's|.*status endpoint http://127.0.0.1:\([0-9]*\)/status.*|\1|p' "$out/cell.log" | head -1)
  [ -n "$port" ] && break
  kill -0 "$cell_pid" 2>/dev/null || { echo "soak.sh: binpick run exited at start:"; tail -5 "$out/cell.log"; exit 1; }
  sleep 0.2
done
[ -n "$port" ] || { echo "soak.sh: binpick run never announced its status port"; exit 1; }
status() { curl -s --max-time 10 "http://127.0.0.1:$port/status"; }
field() { python3 -c 'import json,sys; j=json.load(sys.stdin); print(eval(sys.argv[1], {}, {"j": j}))' "$1"; }

failures=()
fail() { failures+=("$*"); echo "soak.sh: $*"; }

# 40 idle connections and 40 requests that never finish, for $1 seconds; /healthz meanwhile.
http_clients() {
  python3 - "$port" "$1" <<'EOF'
import socket, sys, time
port, secs = int(sys.argv[1]), float(sys.argv[2])
held = []
for i in range(80):
    s = socket.socket()
    s.bind((f"127.0.0.{100 + i // 10}", 0))
    s.connect(("127.0.0.1", port))
    if i % 2: s.sendall(b"GET /status HTTP/1.1\r\nHost: x\r\nX-Slow: ")
    held.append(s)
end = time.time() + secs
while time.time() < end:
    for s in held[1::2]:
        try: s.send(b"a")
        except OSError: pass
    time.sleep(0.5)
EOF
}

fault() {
  local m=$1 what
  case $(( (m - 1) % 6 )) in
    0) what="controller killed (SIGKILL), restarted after 2 s"
       kill -KILL "$sim_pid"; wait "$sim_pid" 2>/dev/null || true; sleep 2; start_sim ;;
    1) what="connection reset on both ends (ss -K)"
       ss -K "( dport = :$sim_port or sport = :$sim_port )" >/dev/null 2>&1 || what="$what: ss -K refused here, not injected" ;;
    2) what="camera stalled 6 s"
       touch "$stall"; sleep 6; rm -f "$stall" ;;
    3) what="80 idle/slow HTTP clients for 30 s"
       http_clients 30 &
       local clients=$!
       sleep 3
       curl -s --max-time 10 -o /dev/null -w '%{http_code}' "http://127.0.0.1:$port/healthz" > "$out/healthz.code" || true
       local code; code=$(cat "$out/healthz.code")
       # 200, or 503 while an earlier fault's recovery is still reported: an answer either way
       [ "$code" = 200 ] || [ "$code" = 503 ] || fail "minute $m: /healthz gave '$code' with the HTTP clients connected"
       wait "$clients" || true ;;
    4) what="controller frozen 4 s (SIGSTOP)"
       kill -STOP "$sim_pid"; sleep 4; kill -CONT "$sim_pid" ;;
    5) what="controller stopped (SIGTERM) and restarted"
       kill -TERM "$sim_pid"; wait "$sim_pid" 2>/dev/null || true; start_sim ;;
  esac
  echo "minute $m: $what" >> "$out/faults.log"
}

echo "minute,picks,picks_in_minute,failures,rss_kb,threads,fds,refills,state,heap_in_use_kb" > "$out/soak.csv"
echo "soak.sh: $minutes minutes, status http://127.0.0.1:$port/, results in $out"
start=$(date +%s)
last_picks=0
for m in $(seq 1 "$minutes"); do
  # the fault happens early in the minute; the sample is taken at its end
  sleep 5
  fault "$m"
  while [ $(( $(date +%s) - start )) -lt $(( m * 60 )) ]; do sleep 1; done
  kill -0 "$cell_pid" 2>/dev/null || { fail "binpick run died in minute $m"; break; }
  # idle for the sample: the camera stalled for about 2 s (below camera.timeout_ms); the heap is the
  # least of three reads from 1 s on, when the frames in flight are done even on a slow machine
  touch "$stall"; sleep 1
  s=$(status) || { rm -f "$stall"; fail "minute $m: /status did not answer"; continue; }
  heap=$(echo "$s" | field 'j["memory"]["heap_in_use_kb"]')
  for _ in 1 2; do
    sleep 0.4
    h=$(status | field 'j["memory"]["heap_in_use_kb"]') || continue
    if [ "$h" -lt "$heap" ]; then heap=$h; fi
  done
  rm -f "$stall"
  picks=$(echo "$s" | field 'j["counters"]["picks"]')
  fails=$(echo "$s" | field 'j["counters"]["failures"]')
  refills=$(echo "$s" | field 'j["synthetic_bin"]["refills"]')
  state=$(echo "$s" | field 'j["state"]')
  rss=$(awk '/^VmRSS/ {print $2}' "/proc/$cell_pid/status")
  threads=$(awk '/^Threads/ {print $2}' "/proc/$cell_pid/status")
  fds=$(ls "/proc/$cell_pid/fd" | wc -l)
  echo "$m,$picks,$((picks - last_picks)),$fails,$rss,$threads,$fds,$refills,$state,$heap" >> "$out/soak.csv"
  [ "$picks" -gt "$last_picks" ] || fail "minute $m: no pick"
  last_picks=$picks
done

# The end: the controller frozen first, so that no pick is placed once the cell has stopped
# counting; then the cell stopped (SIGTERM: it must exit 0), then the controller killed.
kill -STOP "$sim_pid" 2>/dev/null || true
sleep 1
final=$(status || echo '{}')
kill -TERM "$cell_pid"
rc=0
wait "$cell_pid" || rc=$?
cell_pid=""
[ "$rc" -eq 0 ] || fail "binpick run exited $rc on SIGTERM"
kill -KILL "$sim_pid" 2>/dev/null || true
wait "$sim_pid" 2>/dev/null || true
sim_pid=""

# the controller's own record, over all its lives
twice=$(sed -n 's/.*job took pick \([0-9]*\).*/\1/p' "$out/sim.log" | sort -n | uniq -d | head -5 | tr '\n' ' ')
[ -z "$twice" ] || fail "picks run twice by the controller: $twice"
placed_ctrl=$(sed -n 's/.*event PLACED \([0-9]*\).*/\1/p' "$out/sim.log" | sort -un | wc -l)
placed_cell=$(echo "$final" | field 'j["counters"]["picks"]')
misses=$(echo "$final" | field 'j["synthetic_bin"]["misses"]')
stale=$(echo "$final" | field 'j["synthetic_bin"]["stale_misses"]')
# A controller killed between its PLACED and sending it forgets the pick with its RAM: the cell
# then counts it lost_in_controller_restart (its journal says unknown). Those are told apart; a
# PLACED pick the cell counted failed for any other reason, or not at all, is lost.
sed -n 's/.*event PLACED \([0-9]*\).*/\1/p' "$out/sim.log" | sort -u > "$out/placed.txt"
sed -n 's/.*info pick \([0-9]*\) .* failed: lost_in_controller_restart.*/\1/p' "$out/cell.log" | sort -u > "$out/forgotten.txt"
sed -n 's/.*info pick \([0-9]*\) .* failed: .*/\1/p' "$out/cell.log" | sort -u > "$out/failed.txt"
forgotten=$(comm -12 "$out/placed.txt" "$out/forgotten.txt" | wc -l)
miscounted=$(comm -12 "$out/placed.txt" "$out/failed.txt" | comm -23 - "$out/forgotten.txt" | wc -l)
[ "$miscounted" -eq 0 ] || fail "picks lost: $miscounted the controller placed were counted failed"
[ "$placed_cell" -eq $(( placed_ctrl - forgotten )) ] || fail "picks lost: the cell counted $placed_cell placed, the controller placed $placed_ctrl ($forgotten of them forgotten by a killed controller)"
[ "$stale" -eq 0 ] || fail "$stale grasps reached a part the bin no longer had (planned from a view older than its leaving)"
# A grasp where no part has been since its frame is a wrong pose: the localization's (its
# suites in bench/RESULTS.md), reported here with the rate, not a fault of the cell.
wrong=$(( misses - stale ))
[ "$wrong" -eq 0 ] || echo "soak.sh: $wrong grasps reached no part that was there (wrong poses; cell.log names each)"

# memory, threads and descriptors after the baseline minute: 10, or for a short run 6, when every
# kind of fault has happened once
base=10
[ "$minutes" -ge 30 ] || base=6
[ "$minutes" -gt "$base" ] || base=$(( minutes - 1 ))
read -r rss0 thr0 fd0 heap0 <<< "$(awk -F, -v b="$base" 'NR == b + 1 {print $5, $6, $7, $10}' "$out/soak.csv")"
read -r rss_max thr_max fd_max heap_max <<< "$(awk -F, -v b="$base" 'NR > b + 1 {if ($5 > r) r = $5; if ($6 > t) t = $6; if ($7 > f) f = $7; if ($10 > h) h = $10} END {print r + 0, t + 0, f + 0, h + 0}' "$out/soak.csv")"
rss_end=$(tail -1 "$out/soak.csv" | cut -d, -f5)
heap_end=$(tail -1 "$out/soak.csv" | cut -d, -f10)
if [ -n "$rss0" ]; then
  [ "$heap_max" -le $(( heap0 + 1024 )) ] || fail "memory leaked: heap in use (idle) $heap0 kB at minute $base, up to $heap_max kB after"
  [ "$rss_max" -le $(( rss0 + rss0 / 10 )) ] || fail "memory grew: RSS $rss0 kB at minute $base, up to $rss_max kB after (more than 10 %)"
  [ "$thr_max" -le "$thr0" ] || fail "threads grew: $thr0 at minute $base, up to $thr_max after"
  [ "$fd_max" -le "$fd0" ] || fail "descriptors grew: $fd0 at minute $base, up to $fd_max after"
fi

if command -v gnuplot >/dev/null; then
  gnuplot <<EOF || echo "soak.sh: gnuplot failed, no plot"
set terminal pngcairo size 1000,700 noenhanced
set output "$out/soak.png"
set datafile separator ","
set multiplot layout 2,1 title "binpick soak: $minutes minutes, one fault a minute"
set xlabel "minute"
set ylabel "picks per minute"
set y2label "threads, descriptors"
set y2tics
set y2range [0:*]
set yrange [0:*]
plot "$out/soak.csv" every ::1 using 1:3 with linespoints title "picks/min", \
     "" every ::1 using 1:6 axes x1y2 with lines title "threads", \
     "" every ::1 using 1:7 axes x1y2 with lines title "descriptors"
set ylabel "MB"
unset y2label
unset y2tics
set yrange [*:*]
plot "$out/soak.csv" every ::1 using 1:(\$5/1024) with linespoints title "RSS", \
     "" every ::1 using 1:(\$10/1024) with linespoints title "heap in use, idle"
unset multiplot
EOF
fi

faults=$(wc -l < "$out/faults.log")
echo "soak.sh: $minutes minutes, $placed_cell picks placed ($placed_ctrl by the controller, $forgotten of them forgotten by a killed controller), $(echo "$final" | field 'j["counters"]["failures"]') failed, ${wrong:-?} wrong poses, $faults faults injected, RSS ${rss0:-?} kB at minute $base and $rss_end kB at the end, heap in use (idle) ${heap0:-?} kB and ${heap_end:-?} kB; $out/soak.csv, $out/soak.png"
if [ ${#failures[@]} -gt 0 ]; then
  echo "soak.sh: FAILED: ${failures[*]}"
  exit 1
fi
echo "soak.sh: passed"
