# The MotoPlus controller application (C89, motoplus/src), its POSIX host shim (motoplus/host),
# the controller simulator (tools/controller_sim), their tests and fuzzers.
find_package(Threads REQUIRED)

set(BINPICK_MP_APP_SOURCES
  src/bp_config.c src/bp_debug.c src/bp_parser.c src/bp_pose.c src/bp_io.c src/bp_session.c
  src/bp_server.c src/mpMain.c)
set(BINPICK_SIM_DIR ${PROJECT_SOURCE_DIR}/tools/controller_sim)

# The application sources must build with the MotoPlus SDK's old compiler: prove C89 here.
set_source_files_properties(${BINPICK_MP_APP_SOURCES} PROPERTIES
  COMPILE_OPTIONS "-std=c89;-pedantic-errors;-Wdeclaration-after-statement;-Werror=declaration-after-statement"
  COMPILE_DEFINITIONS "_DEFAULT_SOURCE")
set_source_files_properties(host/mp_host.c PROPERTIES COMPILE_OPTIONS "-std=gnu99")

add_library(binpick_motoplus_host STATIC ${BINPICK_MP_APP_SOURCES} host/mp_host.c)
target_include_directories(binpick_motoplus_host PUBLIC
  ${CMAKE_CURRENT_SOURCE_DIR}/src ${CMAKE_CURRENT_SOURCE_DIR}/host/include)
target_link_libraries(binpick_motoplus_host PUBLIC Threads::Threads m)
target_compile_options(binpick_motoplus_host PRIVATE -Wall -Wextra)

# Simulator core: HSES codec/handler, the BINPICK job runner, the HSES UDP server.
add_library(binpick_controller_sim_core STATIC
  ${BINPICK_SIM_DIR}/hses.c ${BINPICK_SIM_DIR}/job_runner.cpp ${BINPICK_SIM_DIR}/sim_controller.cpp)
set_source_files_properties(${BINPICK_SIM_DIR}/hses.c PROPERTIES COMPILE_OPTIONS "-std=gnu99")
target_include_directories(binpick_controller_sim_core PUBLIC ${BINPICK_SIM_DIR})
target_link_libraries(binpick_controller_sim_core PUBLIC binpick_motoplus_host)
target_compile_options(binpick_controller_sim_core PRIVATE -Wall -Wextra)

add_executable(binpick-controller-sim ${BINPICK_SIM_DIR}/sim_main.cpp)
target_link_libraries(binpick-controller-sim PRIVATE binpick_controller_sim_core)
target_compile_options(binpick-controller-sim PRIVATE -Wall -Wextra)

if(BINPICK_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
  set(BINPICK_MP_TESTS
    test_motoplus_parser test_motoplus_pose test_motoplus_session test_motoplus_hses
    test_motoplus_jobs test_motoplus_loopback)
  foreach(name ${BINPICK_MP_TESTS})
    add_executable(${name} ${PROJECT_SOURCE_DIR}/tests/${name}.cpp)
    target_link_libraries(${name} PRIVATE binpick_controller_sim_core GTest::gtest GTest::gtest_main)
    target_compile_definitions(${name} PRIVATE
      BINPICK_MP_JOBS_DIR="${CMAKE_CURRENT_SOURCE_DIR}/jobs"
      BINPICK_MP_SRC_DIR="${CMAKE_CURRENT_SOURCE_DIR}/src"
      BINPICK_SIM_BINARY="$<TARGET_FILE:binpick-controller-sim>")
    target_compile_options(${name} PRIVATE -Wall -Wextra -Wno-unused-parameter)
    gtest_discover_tests(${name} TEST_PREFIX "motoplus." DISCOVERY_TIMEOUT 60
      PROPERTIES TIMEOUT 120)
  endforeach()
  add_dependencies(test_motoplus_loopback binpick-controller-sim)
  add_custom_target(binpick_motoplus_tests DEPENDS ${BINPICK_MP_TESTS} binpick-controller-sim)
endif()

option(BINPICK_FUZZ "Build the libFuzzer targets of motoplus/fuzz (clang only)" OFF)
if(BINPICK_FUZZ)
  if(CMAKE_C_COMPILER_ID MATCHES "Clang")
    set(BINPICK_FUZZ_FLAGS -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined -g -O1)
    add_executable(fuzz_line_parser fuzz/fuzz_line_parser.c src/bp_parser.c)
    add_executable(fuzz_hses fuzz/fuzz_hses.c ${BINPICK_SIM_DIR}/hses.c host/mp_host.c)
    foreach(f fuzz_line_parser fuzz_hses)
      target_include_directories(${f} PRIVATE src host/include ${BINPICK_SIM_DIR})
      target_compile_options(${f} PRIVATE ${BINPICK_FUZZ_FLAGS})
      target_link_options(${f} PRIVATE ${BINPICK_FUZZ_FLAGS})
      target_link_libraries(${f} PRIVATE Threads::Threads m)
    endforeach()
  else()
    message(WARNING "BINPICK_FUZZ needs clang (CMAKE_C_COMPILER=clang); fuzzers not built")
  endif()
endif()
