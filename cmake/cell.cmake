# The cell (issue 3): cameras, simulated robot, the oneTBB flow graph, the status endpoint and
# `binpick run`. Included from the top-level CMakeLists.txt after the binpick executable and
# robot_link/ are defined.
find_package(PkgConfig REQUIRED)
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
pkg_check_modules(SYSTEMD IMPORTED_TARGET libsystemd)
option(BINPICK_WITH_ZIVID "Build the Zivid camera adapter when the Zivid SDK is found" ON)
if(BINPICK_WITH_ZIVID)
  find_package(Zivid QUIET COMPONENTS Core)
endif()

add_library(binpick_cell
  src/camera.cpp src/sim_robot.cpp src/metrics.cpp src/cell.cpp src/cell_rig.cpp src/service.cpp
  src/status_page.cpp)
target_link_libraries(binpick_cell PUBLIC binpick_app binpick_robot_link TBB::tbb spdlog::spdlog
  PRIVATE PkgConfig::HTTPLIB)
if(SYSTEMD_FOUND)
  message(STATUS "libsystemd found: sd_notify READY/WATCHDOG enabled")
  target_compile_definitions(binpick_cell PRIVATE BINPICK_HAVE_SYSTEMD=1)
  target_link_libraries(binpick_cell PRIVATE PkgConfig::SYSTEMD)
endif()
if(Zivid_FOUND)
  message(STATUS "Zivid SDK found: building the Zivid camera adapter")
  target_sources(binpick_cell PRIVATE src/zivid_camera.cpp)
  target_compile_definitions(binpick_cell PUBLIC BINPICK_HAVE_ZIVID=1)
  target_link_libraries(binpick_cell PRIVATE Zivid::Core)
endif()
binpick_warnings(binpick_cell)
binpick_use_pch(binpick_cell)

target_sources(binpick PRIVATE tools/cmd_run.cpp)
target_link_libraries(binpick PRIVATE binpick_cell)
add_dependencies(binpick binpick-controller-sim)
