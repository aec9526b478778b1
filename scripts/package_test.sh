#!/usr/bin/env bash
# The packaging phase of the test command, as root (or via sudo):
#   1. builds binpick_<version>_amd64.deb and binpick-dev_<version>_amd64.deb from the Release
#      tree in build/ (cpack reuses its objects) and checks their control data: Depends with
#      runtime packages only, /etc/binpick/cell.yaml a conffile, the maintainer scripts;
#   2. installs both with apt-get, checks the files, the service user, that the unit is not
#      enabled, that /etc/binpick/cell.yaml is accepted, runs the installed cell service a few
#      seconds as the binpick user (status page, /healthz), runs a short `binpick demo` from an
#      empty temporary directory against the installed data, and builds a small program
#      against the installed CMake package (find_package(binpick));
#   3. purges both and checks that nothing is left: no file of the packages, no new file under
#      /usr /etc /lib /opt /var (apt's and dpkg's own bookkeeping aside), no binpick user/group.
# It purges only what it installed itself. When it installs, it records that in
# /var/lib/binpick-package-test/installed (version, build tree, and per package dpkg's version,
# status and file-list time after the install) and removes the record after its own purge. A
# binpick or binpick-dev package known to dpkg without a matching record is someone else's (a
# cell PC's: purging it would delete /etc/binpick/cell.yaml and the binpick user), and the
# script refuses to run (exit 3) before building anything; BINPICK_NO_PACKAGE=1 scripts/test.sh
# skips this phase. Packages a crashed earlier run left behind, with their record, are purged
# first; on a failure the script purges what it installed in this run, so the machine is left
# as it was.
#   scripts/package_test.sh                  uses build/ (BINPICK_BUILD_DIR overrides)
#   BINPICK_DEMO_SECONDS=N                   the demo's cell time limit (default 20)
set -euo pipefail
cd "$(dirname "$0")/.."
src=$(pwd)
build="${BINPICK_BUILD_DIR:-build}"
jobs="${BINPICK_JOBS:-$(nproc)}"
SUDO=""
[ "$(id -u)" -eq 0 ] || SUDO="sudo"
export DEBIAN_FRONTEND=noninteractive
t_start=$(date +%s)
say() { echo "package_test: $*"; }
fail() { echo "package_test: FAILED: $*" >&2; exit 1; }

[ -f "$build/CMakeCache.txt" ] || { echo "package_test: no $build/CMakeCache.txt (run scripts/setup.sh)" >&2; exit 1; }
build=$(cd "$build" && pwd)
version=$(sed -n 's/^CMAKE_PROJECT_VERSION:STATIC=//p' "$build/CMakeCache.txt")
[ -n "$version" ] || fail "no CMAKE_PROJECT_VERSION in $build/CMakeCache.txt (configure first)"
deb="$build/binpick_${version}_amd64.deb"
devdeb="$build/binpick-dev_${version}_amd64.deb"

# --- what this script installed: the record ---------------------------------------------------
marker_dir=/var/lib/binpick-package-test
marker="$marker_dir/installed"
# The binpick packages dpkg knows (installed, half-installed or only their conffiles left).
present() {
  local n st
  for n in binpick binpick-dev; do
    st=$(dpkg-query -W -f='${Status}' "$n" 2>/dev/null || true)
    if [ -n "$st" ] && [[ "$st" != *not-installed* ]]; then echo "$n"; fi
  done
}
# What identifies one installation of a package: a reinstall (by anyone) rewrites the file list.
identity() { dpkg-query -W -f='${Version} ${Status} ${db-fsys:Last-Modified}' "$1" 2>/dev/null || true; }
# Writes the record: this run's version and build tree, and the identity of each binpick
# package present now (none yet when written before the install).
record() {
  local n
  {
    echo "# scripts/package_test.sh installed the binpick packages below and purges them itself."
    echo "# Packages without a matching line here are not the script's: it never purges them."
    echo "version=$version"
    echo "build=$build"
    echo "pid=$$"
    echo "date=$(date -Is)"
    for n in $(present); do echo "$n=$(identity "$n")"; done
  } | $SUDO sh -c "mkdir -p '$marker_dir' && cat > '$marker'"
}
unrecord() {
  $SUDO rm -f "$marker"
  $SUDO rmdir "$marker_dir" 2>/dev/null || true
}
# True when every binpick package present is one this script installed (the record names it
# with the identity it has now).
all_ours() {
  local n rec
  [ -f "$marker" ] || return 1
  for n in $(present); do
    rec=$(sed -n "s/^$n=//p" "$marker")
    [ -n "$rec" ] && [ "$rec" = "$(identity "$n")" ] || return 1
  done
}
# Before the install: packages a crashed earlier run of this script left (with their record)
# are purged; any other binpick package is the operator's, and the script stops untouched.
check_preinstalled() {
  local p
  p=$(present | tr '\n' ' ')
  p=${p% }
  if [ -z "$p" ]; then
    if [ -f "$marker" ]; then say "removing a stale $marker (no binpick package installed)"; unrecord; fi
    return 0
  fi
  if all_ours; then
    say "purging $p, left installed by an earlier run of this script ($marker)"
    # shellcheck disable=SC2086
    $SUDO apt-get purge -y -q $p >/dev/null
    unrecord
    return 0
  fi
  local n
  {
    echo "package_test: REFUSED: this machine has binpick packages this script did not install:"
    for n in $p; do echo "package_test:   $n $(dpkg-query -W -f='${Version} (${Status})' "$n")"; done
    if [ -f "$marker" ]; then
      echo "package_test: ($marker exists but does not match them: they were installed or"
      echo "package_test: reinstalled since, or an earlier run stopped during its install)"
    else
      echo "package_test: (no $marker: they were not installed by this script)"
    fi
    echo "package_test: the packaging check installs binpick and binpick-dev and purges them at its end;"
    echo "package_test: purging these would delete /etc/binpick/cell.yaml and the binpick user, so it"
    echo "package_test: does not run here. Skip it: BINPICK_NO_PACKAGE=1 scripts/test.sh (or run it on a"
    echo "package_test: machine without binpick installed)."
  } >&2
  exit 3
}

work=$(mktemp -d /tmp/binpick_package_test.XXXXXX)
run_pid=""
installed_here=0  # 1 from the moment this run starts apt-get install until its own purge
cleanup() {
  local rc=$?
  if [ -n "$run_pid" ]; then kill "$run_pid" 2>/dev/null || true; fi
  if [ $rc -ne 0 ] && [ "$installed_here" = 1 ]; then
    local p
    p=$(present | tr '\n' ' ')
    p=${p% }
    if [ -n "$p" ]; then
      say "cleaning up after the failure: purging $p (installed by this run)"
      record || true  # should the purge fail, the next run knows these are its own
      # shellcheck disable=SC2086
      if $SUDO apt-get purge -y -q $p >/dev/null; then unrecord; else
        echo "package_test: the purge failed; $marker names what this run installed" >&2
      fi
    else
      unrecord
    fi
  fi
  rm -rf "$work"
  exit $rc
}
trap cleanup EXIT

check_preinstalled
getent passwd binpick >/dev/null && fail "a binpick user exists before the install (not made by these packages)"

# --- 1. build the packages -------------------------------------------------------------------
say "building the installed targets and the packages ($build)"
cmake --build "$build" -j "$jobs" --target binpick binpick-controller-sim
rm -f "$build"/binpick_*.deb "$build"/binpick-dev_*.deb
(cd "$build" && cpack -G DEB >"$work/cpack.log" 2>&1) || { cat "$work/cpack.log"; fail "cpack"; }
[ -f "$deb" ] || fail "no $deb"
[ -f "$devdeb" ] || fail "no $devdeb"
ls -l "$deb" "$devdeb"

dpkg-deb -I "$deb" > "$work/info"
depends=$(sed -n 's/^ Depends: //p' "$work/info")
say "Depends: $depends"
[ -n "$depends" ] || fail "the runtime package has no Depends"
if echo "$depends" | tr ',' '\n' | grep -E -- '-dev( |$|\()'; then fail "the runtime package depends on -dev packages"; fi
for need in adduser libpcl libopencv libtbb; do
  [[ "$depends" == *"$need"* ]] || fail "Depends lacks $need"
done
dpkg-deb -e "$deb" "$work/control"
[ "$(cat "$work/control/conffiles")" = "/etc/binpick/cell.yaml" ] ||
  fail "conffiles is '$(cat "$work/control/conffiles")', expected /etc/binpick/cell.yaml"
for s in postinst prerm postrm; do [ -x "$work/control/$s" ] || fail "no executable $s"; done
dpkg-deb -c "$deb" > "$work/contents"
for f in ./usr/bin/binpick ./usr/bin/binpick-controller-sim ./lib/systemd/system/binpick.service \
         ./etc/binpick/cell.yaml ./usr/share/binpick/config/cell_sim.yaml \
         ./usr/share/binpick/data/bin_bracket.pcd ./usr/share/binpick/motoplus/jobs/BINPICK.JBI \
         ./usr/share/binpick/motoplus/src/mpMain.c; do
  grep -q " $f\$" "$work/contents" || fail "$deb lacks $f"
done
if grep -E '\./usr/(include|lib/cmake)' "$work/contents"; then fail "headers or CMake files in the runtime package"; fi
dpkg-deb -c "$devdeb" > "$work/devcontents"
for f in ./usr/lib/cmake/binpick/binpickConfig.cmake ./usr/include/binpick/stages/localize.hpp \
         ./usr/include/binpick/cloud/types.hpp ./usr/lib/libbinpick_stages.a; do
  grep -q " $f\$" "$work/devcontents" || fail "$devdeb lacks $f"
done

# --- 2. install and use -------------------------------------------------------------------
check_preinstalled  # again: the build took a while
snapshot() {
  find /usr /etc /lib /opt /var -xdev \( -path /var/lib/dpkg -o -path /var/lib/apt -o \
    -path /var/cache -o -path /var/log -o -path /var/tmp -o -path /var/backups -o \
    -path /var/lib/systemd/deb-systemd-helper-enabled -o -path /var/lib/systemd/deb-systemd-user-helper-enabled -o \
    -path "$marker_dir" \) \
    -prune -o -print 2>/dev/null | grep -v -E '^/etc/(passwd|group|shadow|gshadow)-$|^/etc/ld\.so\.cache$' | sort
}
snapshot > "$work/before"
getent passwd binpick >/dev/null && fail "a binpick user exists before the install"

say "installing $deb $devdeb (recorded in $marker until the purge)"
record
installed_here=1
$SUDO apt-get install -y -q "$deb" "$devdeb" >"$work/apt.log" 2>&1 || { cat "$work/apt.log"; fail "apt-get install"; }
record  # with the identity of what was installed
dpkg -L binpick > "$work/files"
[ "$(/usr/bin/binpick --version)" = "binpick $version" ] || fail "binpick --version: $(/usr/bin/binpick --version)"
getent passwd binpick >/dev/null || fail "postinst made no binpick user"
[ -z "$(find /etc/systemd/system -name binpick.service 2>/dev/null)" ] || fail "the unit was enabled on install"
[ -f /lib/systemd/system/binpick.service ] || fail "no /lib/systemd/system/binpick.service"
if command -v systemd-analyze >/dev/null; then
  systemd-analyze verify /lib/systemd/system/binpick.service || fail "systemd-analyze verify binpick.service"
fi
/usr/bin/binpick config --check /etc/binpick/cell.yaml >/dev/null || fail "/etc/binpick/cell.yaml is refused"

# The installed service as its user, as systemd would start it (on any free port).
say "binpick run --config /etc/binpick/cell.yaml as user binpick"
cd "$work"
# setpriv execs (no wrapper process that would answer SIGTERM itself)
$SUDO setpriv --reuid=binpick --regid=binpick --init-groups \
  /usr/bin/binpick run --config /etc/binpick/cell.yaml --port 0 2>"$work/run.log" &
run_pid=$!
port=""
for _ in $(seq 100); do
  port=$(sed -n 's|.*status page http://127.0.0.1:\([0-9]*\)/.*|\1|p' "$work/run.log")
  [ -n "$port" ] && break
  sleep 0.1
done
[ -n "$port" ] || { cat "$work/run.log"; fail "the installed service did not start"; }
# (to files, not into grep -q: with pipefail an early-closing grep fails curl)
get() { curl -fsS -o "$work/$2" "http://127.0.0.1:$port/$1" || fail "GET /$1"; }
get healthz healthz.txt
grep -q ok "$work/healthz.txt" || fail "/healthz: $(cat "$work/healthz.txt")"
get "" page.html
grep -q "binpick cell" "$work/page.html" || fail "the status page"
get status status.json
grep -q "\"version\":\"$version\"" "$work/status.json" || fail "/status has no version $version"
kill -TERM "$run_pid"
rc=0
wait "$run_pid" || rc=$?
run_pid=""
[ $rc -eq 0 ] || { cat "$work/run.log"; fail "binpick run exited $rc on SIGTERM"; }

# A short demo from an empty directory: the embedded scenes and a small cell, installed data only.
say "binpick demo (installed data) in $work/demo"
mkdir "$work/demo"
cd "$work/demo"
t_demo=$(date +%s)
/usr/bin/binpick demo --out-dir out --parts 2 --downscale 4 --picks-per-scan 2 --fail-rate 0 \
  --max-seconds "${BINPICK_DEMO_SECONDS:-20}" > "$work/demo.log" 2>&1 || { cat "$work/demo.log"; fail "binpick demo"; }
say "demo took $(( $(date +%s) - t_demo )) s"
grep -q "detections in 2 scenes" "$work/demo.log" || { cat "$work/demo.log"; fail "demo: no scene summary"; }
grep -q "^summary: " "$work/demo.log" || { cat "$work/demo.log"; fail "demo: the cell did not run"; }
for f in out/bin_bracket.png out/milk.png; do [ -s "$f" ] || fail "demo wrote no $f"; done
grep -q '"scene": "/usr/share/binpick/data/bin_bracket.pcd"' out/bin_bracket.json ||
  fail "the demo did not read the installed data: $(grep '"scene"' out/bin_bracket.json)"
grep -E "^(summary|demo):" "$work/demo.log"

# Embedding the stages: a program built against the installed CMake package.
say "find_package(binpick) from the installed binpick-dev"
mkdir -p "$work/consumer"
cat > "$work/consumer/CMakeLists.txt" <<'EOF'
cmake_minimum_required(VERSION 3.22)
project(consumer C CXX)
find_package(binpick 0.1 REQUIRED)
add_executable(consumer main.cpp)
target_compile_features(consumer PRIVATE cxx_std_17)
target_link_libraries(consumer PRIVATE binpick::binpick_stages)
EOF
cat > "$work/consumer/main.cpp" <<'EOF'
#include <core/pose.hpp>
#include <cstdio>
int main() {
  binpick::PVar p;
  p.x = 513422;
  p.rx = -1799952;
  const binpick::PVar q = binpick::poseToPVar(binpick::pvarToPose(p));
  std::printf("P-variable round trip: %d %d\n", static_cast<int>(q.x), static_cast<int>(q.rx));
  return q.x == p.x ? 0 : 1;
}
EOF
(cmake -S "$work/consumer" -B "$work/consumer/build" -G Ninja -DCMAKE_BUILD_TYPE=Release >"$work/consumer.log" 2>&1 &&
 cmake --build "$work/consumer/build" >>"$work/consumer.log" 2>&1 && "$work/consumer/build/consumer" >>"$work/consumer.log") ||
  { cat "$work/consumer.log"; fail "a program built against find_package(binpick)"; }
cd "$src"

# --- 3. purge and look for leftovers ----------------------------------------------------------
say "purging"
$SUDO apt-get purge -y -q binpick binpick-dev >"$work/apt.log" 2>&1 || { cat "$work/apt.log"; fail "apt-get purge"; }
installed_here=0
unrecord
left=0
while read -r f; do
  if [ -e "$f" ] && [ ! -d "$f" ]; then echo "left behind: $f"; left=1; fi
done < "$work/files"
for d in /etc/binpick /usr/share/binpick /var/lib/binpick /usr/share/doc/binpick; do
  if [ -e "$d" ]; then echo "left behind: $d"; left=1; fi
done
getent passwd binpick >/dev/null && { echo "left behind: user binpick"; left=1; }
getent group binpick >/dev/null && { echo "left behind: group binpick"; left=1; }
snapshot > "$work/after"
if ! diff "$work/before" "$work/after" > "$work/diff"; then
  echo "files that differ before the install and after the purge:"; cat "$work/diff"; left=1
fi
[ $left -eq 0 ] || fail "the purge left files behind"
say "ok: packages built, installed, used and purged cleanly in $(( $(date +%s) - t_start )) s"
