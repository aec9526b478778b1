find_package(GTest REQUIRED)
include(GoogleTest)

function(binpick_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE binpick_app GTest::gtest GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE BINPICK_TEST_DATA_DIR="${BINPICK_DATA_DIR}"
    BINPICK_BINARY="$<TARGET_FILE:binpick>")
  binpick_warnings(${name})
  binpick_use_pch(${name})
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
endfunction()

binpick_test(test_pose test_pose.cpp test_config.cpp)
binpick_test(test_mesh test_mesh.cpp test_synth.cpp)
binpick_test(test_stages test_stages.cpp test_point_index.cpp)
binpick_test(test_localize test_localize.cpp)
binpick_test(test_bad_input test_bad_input.cpp)
binpick_test(test_cli test_cli.cpp)
add_dependencies(test_cli binpick)
binpick_test(test_calibration test_calibration.cpp)
target_link_libraries(test_calibration PRIVATE binpick_calib)
binpick_test(test_teach test_teach.cpp)
target_link_libraries(test_teach PRIVATE binpick_calib)
add_dependencies(test_teach binpick)
include(${CMAKE_CURRENT_SOURCE_DIR}/cell_tests.cmake)
add_test(NAME Docs.ConfigurationReferenceIsCurrent
  COMMAND ${CMAKE_COMMAND} -D BIN=$<TARGET_FILE:binpick>
    -D HEAD=${PROJECT_SOURCE_DIR}/docs/configuration.head.md
    -D DOC=${PROJECT_SOURCE_DIR}/docs/configuration.md -P ${CMAKE_CURRENT_SOURCE_DIR}/check_config_doc.cmake)
add_test(NAME Cli.EverySubcommandHasHelpWithAnExampleAndVersion
  COMMAND ${CMAKE_COMMAND} -D BIN=$<TARGET_FILE:binpick> -D VERSION=${PROJECT_VERSION}
    -P ${CMAKE_CURRENT_SOURCE_DIR}/check_cli_help.cmake)
