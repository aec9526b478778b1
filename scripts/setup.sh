#!/usr/bin/env bash
# Installs binpick's build dependencies from Debian 12 packages (idempotent, as root or via sudo),
# then configures and builds a Release tree in build/.
#   scripts/setup.sh            install + build
#   BINPICK_SKIP_BUILD=1 scripts/setup.sh   install only
set -euo pipefail
cd "$(dirname "$0")/.."

packages=(
  build-essential cmake pkg-config ccache ninja-build clang
  libpcl-dev libeigen3-dev libflann-dev libtbb-dev
  libopencv-dev libopencv-contrib-dev
  libbenchmark-dev libgtest-dev
  libyaml-cpp-dev libspdlog-dev libcli11-dev nlohmann-json3-dev
  libmicrohttpd-dev libcpp-httplib-dev libsystemd-dev libnanoflann-dev libssl-dev
  # GigE Vision cameras (camera.kind: genicam) and the fake camera of its tests
  libaravis-dev
  # the packaging phase (scripts/package_test.sh) and the status page's browser test
  dpkg-dev adduser curl chromium
  # scripts/soak.sh: the connection reset (ss, from iproute2) and the plot
  iproute2 gnuplot-nox
  # scripts/make_meshes.py, make_parts.py and the test that the part library is what it writes
  python3
)

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  SUDO=""
  [ "$(id -u)" -eq 0 ] || SUDO="sudo"
  echo "setup: installing ${missing[*]}"
  $SUDO apt-get update -q
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
fi

if [ "${BINPICK_SKIP_BUILD:-0}" = "1" ]; then exit 0; fi

BUILD_DIR="${BINPICK_BUILD_DIR:-build}"
# ccache caches files compiled with the precompiled header only when told to ignore the
# header's macros and timestamps (its manual, "Precompiled headers").
cmake -S . -B "$BUILD_DIR" -G Ninja -DCMAKE_BUILD_TYPE="${BINPICK_BUILD_TYPE:-Release}" \
  "-DCMAKE_CXX_COMPILER_LAUNCHER=env;CCACHE_SLOPPINESS=pch_defines,time_macros;ccache" \
  ${BINPICK_CMAKE_ARGS:-}
cmake --build "$BUILD_DIR" -j "$(nproc)"
