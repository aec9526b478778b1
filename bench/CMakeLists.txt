add_executable(binpick_bench bench_localize.cpp)
target_link_libraries(binpick_bench PRIVATE binpick_app benchmark::benchmark)
target_compile_definitions(binpick_bench PRIVATE BINPICK_TEST_DATA_DIR="${BINPICK_DATA_DIR}")
binpick_warnings(binpick_bench)
binpick_use_pch(binpick_bench)

# Robot link round trips on loopback (robot_link/, against the in-process controller simulator).
add_executable(binpick_bench_robot bench_robot_link.cpp)
target_link_libraries(binpick_bench_robot PRIVATE binpick_robot_link binpick_controller_sim_core
  benchmark::benchmark)
binpick_warnings(binpick_bench_robot)

# The cell's flow graph: pipelined vs sequential cycle with sleep-based stand-ins.
add_executable(binpick_bench_cycle bench_cycle.cpp)
target_link_libraries(binpick_bench_cycle PRIVATE binpick_cell benchmark::benchmark)
target_include_directories(binpick_bench_cycle PRIVATE ${PROJECT_SOURCE_DIR}/tests)  # support/
binpick_warnings(binpick_bench_cycle)
binpick_use_pch(binpick_bench_cycle)

# The status endpoint under slowloris clients (service/).
find_package(PkgConfig REQUIRED)
pkg_check_modules(BENCH_HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
add_executable(binpick_bench_service bench_service.cpp)
target_link_libraries(binpick_bench_service PRIVATE binpick_service PkgConfig::BENCH_HTTPLIB
  benchmark::benchmark)
target_include_directories(binpick_bench_service PRIVATE ${PROJECT_SOURCE_DIR}/tests)  # support/
binpick_warnings(binpick_bench_service)

# Grasp planning: one frame of 12 parts x 8 grasps, and the part library's grasp suites.
add_executable(binpick_bench_grasp bench_grasp.cpp)
target_link_libraries(binpick_bench_grasp PRIVATE binpick_app benchmark::benchmark)
target_include_directories(binpick_bench_grasp PRIVATE ${PROJECT_SOURCE_DIR}/tests)  # support/
target_compile_definitions(binpick_bench_grasp PRIVATE BINPICK_TEST_DATA_DIR="${BINPICK_DATA_DIR}")
binpick_warnings(binpick_bench_grasp)

# GenICam capture over loopback against Aravis' fake GigE Vision camera (cell/genicam_camera).
add_executable(binpick_bench_genicam bench_genicam.cpp)
target_link_libraries(binpick_bench_genicam PRIVATE binpick_cell ${BINPICK_ARAVIS_LIBRARIES}
  benchmark::benchmark)
target_include_directories(binpick_bench_genicam SYSTEM PRIVATE ${BINPICK_ARAVIS_INCLUDE_DIRS})
target_include_directories(binpick_bench_genicam PRIVATE ${PROJECT_SOURCE_DIR}/tests)  # support/
target_compile_definitions(binpick_bench_genicam PRIVATE BINPICK_TEST_DATA_DIR="${BINPICK_DATA_DIR}")
binpick_warnings(binpick_bench_genicam)
