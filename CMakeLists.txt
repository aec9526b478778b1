cmake_minimum_required(VERSION 3.22)
# C is needed: Debian's PCL config looks for VTK, whose MPI lookup asks for the C compiler.
project(binpick VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(BINPICK_BUILD_TESTS "Build the GoogleTest suite" ON)
option(BINPICK_BUILD_BENCH "Build the Google Benchmark suite" ON)
option(BINPICK_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)

if(BINPICK_SANITIZE)
  # Eigen stops trusting malloc's alignment under __SANITIZE_ADDRESS__ and frees with its own
  # offset scheme; PCL's libraries (built without ASan) allocate with plain malloc. Clouds cross
  # that boundary, so keep both sides on glibc's 16-byte-aligned malloc.
  add_compile_definitions(EIGEN_MALLOC_ALREADY_ALIGNED=1)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

find_package(PCL 1.13 REQUIRED COMPONENTS common io kdtree search features filters segmentation
             sample_consensus keypoints recognition registration surface)
find_package(Eigen3 REQUIRED)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs calib3d aruco)
find_package(TBB REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(spdlog REQUIRED)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json REQUIRED)

function(binpick_warnings target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wno-unused-parameter)
endfunction()

# Data shipped with the sources (meshes, the PCL clouds, the demo scene) and config profiles.
set(BINPICK_DATA_DIR "${CMAKE_CURRENT_SOURCE_DIR}/tests/data")
set(BINPICK_CONFIG_DIR "${CMAKE_CURRENT_SOURCE_DIR}/config")

# Core: types, pose math, mesh and cloud I/O.
add_library(binpick_core
  src/pose.cpp
  src/mesh.cpp
  src/cloud_io.cpp
  src/memory.cpp)
target_include_directories(binpick_core PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}>
  $<INSTALL_INTERFACE:include> ${PCL_INCLUDE_DIRS})
target_compile_definitions(binpick_core PUBLIC ${PCL_DEFINITIONS})
target_link_libraries(binpick_core PUBLIC Eigen3::Eigen ${PCL_LIBRARIES} yaml-cpp)
binpick_warnings(binpick_core)

# Stages: pure localization functions and scene synthesis.
add_library(binpick_stages
  stages/subsample.cpp stages/crop_box.cpp stages/voxel.cpp stages/outlier_removal.cpp stages/plane_removal.cpp
  stages/clustering.cpp stages/normals.cpp stages/keypoints.cpp stages/shot.cpp
  stages/matching.cpp stages/hough.cpp stages/icp.cpp stages/verify.cpp stages/model.cpp
  stages/localize.cpp stages/ppf.cpp stages/synth.cpp stages/point_index.cpp
  stages/pixel_grid.cpp)
target_link_libraries(binpick_stages PUBLIC binpick_core nlohmann_json::nlohmann_json TBB::tbb)
binpick_warnings(binpick_stages)

# Application layer: config files, model loading, pictures, reports.
add_library(binpick_app
  src/app_config.cpp
  src/model_io.cpp
  src/picture.cpp
  src/report.cpp
  src/board.cpp src/calibration.cpp src/teach.cpp)
target_link_libraries(binpick_app PUBLIC binpick_stages ${OpenCV_LIBS} yaml-cpp
  nlohmann_json::nlohmann_json spdlog::spdlog)
target_compile_definitions(binpick_app PUBLIC
  BINPICK_DATA_DIR="${BINPICK_DATA_DIR}" BINPICK_CONFIG_DIR="${BINPICK_CONFIG_DIR}"
  BINPICK_VERSION="${PROJECT_VERSION}")
binpick_warnings(binpick_app)

add_executable(binpick
  tools/main.cpp tools/cmd_locate.cpp tools/cmd_pose.cpp tools/cmd_synth.cpp tools/cmd_demo.cpp
  tools/cmd_config.cpp
  tools/cmd_calibrate.cpp tools/cmd_teach.cpp)
target_link_libraries(binpick PRIVATE binpick_app CLI11::CLI11)
binpick_warnings(binpick)

add_subdirectory(motoplus)
add_subdirectory(robot_link)
include(cmake/cell.cmake)
include(cmake/install.cmake)
if(BINPICK_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(BINPICK_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()
