# The GoogleTest suite, in folders that mirror the layers (tests/<layer>/test_<unit>.cpp), and the
# doc/help checks (tools/). Tests may use every layer; support/ holds what several tests share.
find_package(GTest REQUIRED)
include(GoogleTest)
# The tests' HTTP client (the server is libmicrohttpd's; a second implementation checks it).
find_package(PkgConfig REQUIRED)
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)

# test_<name> from the given sources, linked to the given layers.
#   binpick_test(NAME SOURCES a.cpp LINK binpick_app ... [PREFIX motoplus.] [TIMEOUT s] [LABELS l]
#                [LOCK resource])   (LOCK: ctest runs no two tests holding it at once)
function(binpick_test name)
  cmake_parse_arguments(T "" "PREFIX;TIMEOUT;LABELS;LOCK" "SOURCES;LINK" ${ARGN})
  if(NOT T_TIMEOUT)
    set(T_TIMEOUT 600)
  endif()
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE ${T_LINK} GTest::gtest GTest::gtest_main)
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_definitions(${name} PRIVATE BINPICK_TEST_DATA_DIR="${BINPICK_DATA_DIR}"
    BINPICK_BINARY="$<TARGET_FILE:binpick>"
    BINPICK_SIM_BINARY="$<TARGET_FILE:binpick-controller-sim>"
    BINPICK_MP_JOBS_DIR="${PROJECT_SOURCE_DIR}/motoplus/jobs"
    BINPICK_MP_SRC_DIR="${PROJECT_SOURCE_DIR}/motoplus/src")
  binpick_warnings(${name})
  set(props TIMEOUT ${T_TIMEOUT})
  if(T_LABELS)
    list(APPEND props LABELS ${T_LABELS})
  endif()
  if(T_LOCK)
    list(APPEND props RESOURCE_LOCK ${T_LOCK})
  endif()
  gtest_discover_tests(${name} TEST_PREFIX "${T_PREFIX}" DISCOVERY_TIMEOUT 60 PROPERTIES ${props})
endfunction()

# Localization, synthesis, config, calibration, the CLI.
binpick_test(test_pose SOURCES core/test_pose.cpp core/test_config.cpp core/test_file_write.cpp
  core/test_memory.cpp
  LINK binpick_app)
binpick_test(test_mesh SOURCES cloud/test_mesh.cpp cloud/test_parts.cpp sim/test_synth.cpp
  sim/test_sensor.cpp
  LINK binpick_app)
binpick_test(test_cloud_formats SOURCES cloud/test_cloud_formats.cpp LINK binpick_app)
binpick_test(test_stages SOURCES stages/test_stages.cpp stages/test_point_index.cpp
  stages/test_symmetry.cpp LINK binpick_app)
binpick_test(test_localize SOURCES stages/test_localize.cpp stages/test_axis_sweep.cpp
  LINK binpick_app)
binpick_test(test_grasp SOURCES stages/test_grasp.cpp LINK binpick_sim binpick_stages)
binpick_test(test_bad_input SOURCES app/test_bad_input.cpp LINK binpick_app)
binpick_test(test_model_cache SOURCES app/test_model_cache.cpp LINK binpick_app)
binpick_test(test_cli SOURCES tools/test_cli.cpp LINK binpick_app)
binpick_test(test_calibration SOURCES calib/test_calibration.cpp LINK binpick_calib)
binpick_test(test_teach SOURCES calib/test_teach.cpp LINK binpick_calib)
binpick_test(test_bin SOURCES stages/test_bin.cpp LINK binpick_calib)
foreach(t test_pose test_mesh test_stages test_localize test_bad_input test_model_cache test_cli
          test_calibration test_teach test_bin)
  binpick_use_pch(${t})
endforeach()
add_dependencies(test_cli binpick)
add_dependencies(test_teach binpick)

# The controller application on its host shim, and the simulator.
set(BINPICK_MP_TESTS
  test_motoplus_parser test_motoplus_pose test_motoplus_session test_motoplus_hses
  test_motoplus_jobs test_motoplus_loopback)
foreach(name ${BINPICK_MP_TESTS})
  binpick_test(${name} SOURCES motoplus/${name}.cpp LINK binpick_controller_sim_core PREFIX "motoplus."
    TIMEOUT 120)
endforeach()
# The controller's HMAC against OpenSSL's, and the PC's HELLO answer.
binpick_test(test_motoplus_hmac SOURCES motoplus/test_motoplus_hmac.cpp
  LINK binpick_controller_sim_core binpick_robot_link OpenSSL::Crypto PREFIX "motoplus." TIMEOUT 120)
list(APPEND BINPICK_MP_TESTS test_motoplus_hmac)
add_custom_target(binpick_motoplus_tests DEPENDS ${BINPICK_MP_TESTS} binpick-controller-sim)

# The PC side of the robot link against the controller application.
set(BINPICK_RL_TESTS test_robot_link_codec test_robot_link_base test_robot_link_motoplus
  test_robot_link_hses)
foreach(name ${BINPICK_RL_TESTS})
  binpick_test(${name} SOURCES robot_link/${name}.cpp LINK binpick_robot_link binpick_controller_sim_core
    PREFIX "robot_link." TIMEOUT 60)
endforeach()
add_custom_target(binpick_robot_link_tests DEPENDS ${BINPICK_RL_TESTS} binpick-controller-sim)

# The cell, and the status page (label `browser`: a headless Chromium reads it; the Chromium
# test skips itself only when /usr/bin/chromium is absent).
binpick_test(test_cell SOURCES cell/test_cell.cpp LINK binpick_app binpick_service
  binpick_controller_sim_core PkgConfig::HTTPLIB TIMEOUT 120)
binpick_test(test_cell_run SOURCES cell/test_cell_run.cpp LINK binpick_app binpick_controller_sim_core PkgConfig::HTTPLIB
  TIMEOUT 120)
# The GenICam camera against Aravis' fake GigE Vision camera: one at a time on a machine (its
# control port, 3956 on 127.0.0.1).
binpick_test(test_genicam SOURCES cell/test_genicam.cpp LINK binpick_app ${BINPICK_ARAVIS_LIBRARIES}
  TIMEOUT 240 LOCK gige_port_3956)
target_include_directories(test_genicam SYSTEM PRIVATE ${BINPICK_ARAVIS_INCLUDE_DIRS})
binpick_test(test_status_server SOURCES service/test_status_server.cpp
  LINK binpick_service PkgConfig::HTTPLIB)
binpick_test(test_status_page SOURCES service/test_status_page.cpp LINK binpick_app PkgConfig::HTTPLIB
  TIMEOUT 240 LABELS browser)
foreach(t test_cell test_cell_run test_status_page test_genicam)
  binpick_use_pch(${t})
endforeach()
foreach(t ${BINPICK_MP_TESTS} ${BINPICK_RL_TESTS})
  add_dependencies(${t} binpick-controller-sim)
endforeach()
foreach(t test_cell test_cell_run test_status_page)
  add_dependencies(${t} binpick binpick-controller-sim)
endforeach()

# The part library (tests/data/parts/) is what scripts/make_parts.py writes: regenerated into the
# build tree and compared byte for byte.
find_package(Python3 COMPONENTS Interpreter)
add_test(NAME Parts.LibraryIsWhatTheScriptWrites
  COMMAND ${CMAKE_COMMAND} -D PYTHON=${Python3_EXECUTABLE}
    -D SCRIPT=${PROJECT_SOURCE_DIR}/scripts/make_parts.py -D OUT=${CMAKE_CURRENT_BINARY_DIR}/parts
    -D REF=${BINPICK_DATA_DIR}/parts -P ${CMAKE_CURRENT_SOURCE_DIR}/cloud/check_parts_library.cmake)

add_test(NAME Docs.ConfigurationReferenceIsCurrent
  COMMAND ${CMAKE_COMMAND} -D BIN=$<TARGET_FILE:binpick>
    -D HEAD=${PROJECT_SOURCE_DIR}/docs/configuration.head.md
    -D DOC=${PROJECT_SOURCE_DIR}/docs/configuration.md -P ${CMAKE_CURRENT_SOURCE_DIR}/tools/check_config_doc.cmake)
add_test(NAME Cli.EverySubcommandHasHelpWithAnExampleAndVersion
  COMMAND ${CMAKE_COMMAND} -D BIN=$<TARGET_FILE:binpick> -D VERSION=${PROJECT_VERSION}
    -P ${CMAKE_CURRENT_SOURCE_DIR}/tools/check_cli_help.cmake)

# The layers point down only: a file of a layer that includes a header of a layer above it does
# not compile. Each probe is a one-line source built (on demand) against one layer; the test
# passes when the compiler says it cannot find the upper layer's header.
foreach(pair "core;cloud/types.hpp" "cloud;stages/localize.hpp" "stages;sim/synth.hpp"
             "stages;cell/cell.hpp" "robot_link;cloud/types.hpp" "cell;app/app_config.hpp"
             "service;cell/cell.hpp" "app;calib/teach.hpp")
  list(GET pair 0 layer)
  list(GET pair 1 header)
  get_filename_component(upper "${header}" DIRECTORY)
  set(id "${layer}_${upper}")
  set(src "${CMAKE_CURRENT_BINARY_DIR}/layer_probes/${id}.cpp")
  file(WRITE "${src}" "#include \"${header}\"\n")
  add_library(layer_probe_${id} OBJECT EXCLUDE_FROM_ALL "${src}")
  target_link_libraries(layer_probe_${id} PRIVATE binpick_${layer})
  add_test(NAME Layers.${layer}_cannot_include_${upper}
    COMMAND ${CMAKE_COMMAND} --build ${PROJECT_BINARY_DIR} --target layer_probe_${id})
  # One build tool at a time in the build tree.
  set_tests_properties(Layers.${layer}_cannot_include_${upper} PROPERTIES
    PASS_REGULAR_EXPRESSION "${header}: No such file or directory" RESOURCE_LOCK build_tree)
endforeach()
