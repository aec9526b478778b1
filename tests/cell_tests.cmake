# The cell's tests (issue 3), included from tests/CMakeLists.txt.
function(binpick_cell_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE binpick_cell binpick_controller_sim_core
    PkgConfig::HTTPLIB GTest::gtest GTest::gtest_main)
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/tools/controller_sim)
  target_compile_definitions(${name} PRIVATE BINPICK_TEST_DATA_DIR="${BINPICK_DATA_DIR}"
    BINPICK_BINARY="$<TARGET_FILE:binpick>"
    BINPICK_SIM_BINARY="$<TARGET_FILE:binpick-controller-sim>")
  binpick_warnings(${name})
  binpick_use_pch(${name})
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 120)
endfunction()

binpick_cell_test(test_cell test_cell.cpp)
binpick_cell_test(test_cell_run test_cell_run.cpp)
add_dependencies(test_cell_run binpick binpick-controller-sim)

# The status page (issue 7): served content, and a headless Chromium reading it (label
# `browser`; the Chromium test skips itself only when /usr/bin/chromium is absent).
add_executable(test_status_page test_status_page.cpp)
target_link_libraries(test_status_page PRIVATE binpick_app PkgConfig::HTTPLIB GTest::gtest
  GTest::gtest_main)
target_compile_definitions(test_status_page PRIVATE BINPICK_BINARY="$<TARGET_FILE:binpick>")
binpick_warnings(test_status_page)
binpick_use_pch(test_status_page)
add_dependencies(test_status_page binpick)
gtest_discover_tests(test_status_page DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 240 LABELS browser)
