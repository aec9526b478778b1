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

# Precompiled headers. Most translation units see PCL's point types and kd-tree through
# binpick/types.hpp and stages/model.hpp: on a 2-core Xeon (2.0 GHz) a file that only includes
# <pcl/point_types.h> takes 14 s to compile, <pcl/search/kdtree.h> 7 s, CLI11 9 s. binpick_core
# compiles the list below once and the C++ targets built on it reuse it (GCC takes it only
# under the same -O/-f/-m flags, which the targets of one build tree share, and otherwise
# falls back to the plain headers). A cold Release build there: 2,150 CPU-s without,
# 1,205-1,603 with (520-706 s on 2 cores). -DBINPICK_PCH=OFF checks that every file includes what it uses.
option(BINPICK_PCH "Precompile the PCL, Eigen and standard headers the C++ targets share" ON)
set(BINPICK_PCH_HEADERS
  <pcl/point_types.h> <pcl/point_cloud.h> <pcl/common/point_tests.h> <pcl/correspondence.h>
  <pcl/kdtree/kdtree_flann.h> <pcl/search/kdtree.h> <Eigen/Core> <Eigen/Geometry>
  <nlohmann/json.hpp> <yaml-cpp/yaml.h> <algorithm> <chrono> <cmath> <cstdint> <filesystem>
  <fstream> <functional> <map> <memory> <optional> <random> <stdexcept> <string> <vector>)
function(binpick_use_pch target)
  if(BINPICK_PCH)
    target_precompile_headers(${target} REUSE_FROM binpick_core)
  endif()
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
if(BINPICK_PCH)
  target_precompile_headers(binpick_core PRIVATE ${BINPICK_PCH_HEADERS})
endif()

# Stages: pure localization functions and scene synthesis.
add_library(binpick_stages
  stages/subsample.cpp stages/crop_box.cpp stages/voxel.cpp stages/outlier_removal.cpp stages/plane_removal.cpp
  stages/clustering.cpp stages/normals.cpp stages/keypoints.cpp stages/shot.cpp
  stages/matching.cpp stages/hough.cpp stages/icp.cpp stages/verify.cpp stages/model.cpp
  stages/localize.cpp stages/ppf.cpp stages/synth.cpp stages/point_index.cpp
  stages/pixel_grid.cpp)
target_link_libraries(binpick_stages PUBLIC binpick_core nlohmann_json::nlohmann_json TBB::tbb)
binpick_warnings(binpick_stages)
binpick_use_pch(binpick_stages)

# Application layer: config files, model loading, pictures, reports.
add_library(binpick_app
  src/app_config.cpp
  src/model_io.cpp
  src/picture.cpp
  src/report.cpp)
target_link_libraries(binpick_app PUBLIC binpick_stages ${OpenCV_LIBS} yaml-cpp
  nlohmann_json::nlohmann_json spdlog::spdlog)
target_compile_definitions(binpick_app PUBLIC
  BINPICK_DATA_DIR="${BINPICK_DATA_DIR}" BINPICK_CONFIG_DIR="${BINPICK_CONFIG_DIR}"
  BINPICK_VERSION="${PROJECT_VERSION}")
binpick_warnings(binpick_app)
binpick_use_pch(binpick_app)

# Eye-to-Hand calibration, the board detector and teaching (the calibrate and teach commands).
add_library(binpick_calib src/board.cpp src/calibration.cpp src/teach.cpp)
target_link_libraries(binpick_calib PUBLIC binpick_app)
binpick_warnings(binpick_calib)
binpick_use_pch(binpick_calib)

add_executable(binpick
  tools/main.cpp tools/cmd_locate.cpp tools/cmd_pose.cpp tools/cmd_synth.cpp tools/cmd_demo.cpp
  tools/cmd_config.cpp
  tools/cmd_calibrate.cpp tools/cmd_teach.cpp)
target_link_libraries(binpick PRIVATE binpick_calib CLI11::CLI11)
binpick_warnings(binpick)
if(BINPICK_PCH)
  # CLI11 is header-only and takes 9 s per file; the subcommands get their own header.
  target_precompile_headers(binpick PRIVATE ${BINPICK_PCH_HEADERS} <CLI/CLI.hpp> <spdlog/spdlog.h>)
endif()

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
