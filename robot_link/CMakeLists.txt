# The PC side of the robot link (robot_link/PROTOCOL.md): line-protocol client of the MotoPlus
# application and HSES client. No PCL: only Eigen and threads.
find_package(Threads REQUIRED)

add_library(binpick_robot_link STATIC
  robot.cpp pose_check.cpp line_protocol.cpp motoplus_link.cpp hses_codec.cpp hses_link.cpp)
target_include_directories(binpick_robot_link PUBLIC
  ${PROJECT_SOURCE_DIR}/include ${PROJECT_SOURCE_DIR})
target_link_libraries(binpick_robot_link PUBLIC Eigen3::Eigen Threads::Threads)
binpick_warnings(binpick_robot_link)

if(BINPICK_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
  set(BINPICK_RL_TESTS test_robot_link_codec test_robot_link_motoplus test_robot_link_hses)
  foreach(name ${BINPICK_RL_TESTS})
    add_executable(${name} ${PROJECT_SOURCE_DIR}/tests/${name}.cpp)
    target_link_libraries(${name} PRIVATE binpick_robot_link binpick_controller_sim_core
      yaml-cpp GTest::gtest GTest::gtest_main)
    target_compile_definitions(${name} PRIVATE
      BINPICK_SIM_BINARY="$<TARGET_FILE:binpick-controller-sim>")
    binpick_warnings(${name})
    gtest_discover_tests(${name} TEST_PREFIX "robot_link." DISCOVERY_TIMEOUT 60
      PROPERTIES TIMEOUT 60)
  endforeach()
  add_dependencies(test_robot_link_motoplus binpick-controller-sim)
  add_custom_target(binpick_robot_link_tests DEPENDS ${BINPICK_RL_TESTS} binpick-controller-sim)
endif()
