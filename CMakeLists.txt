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
option(BINPICK_FUZZ "Build the libFuzzer targets (clang only; scripts/fuzz.sh)" OFF)
set(BINPICK_FUZZ_FLAGS -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined -g -O1)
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
# HMAC-SHA256 of the robot link's HELLO, SHA-256 of the model cache (app/model_cache.cpp)
find_package(OpenSSL REQUIRED COMPONENTS Crypto)

function(binpick_warnings target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wno-unused-parameter)
endfunction()

# Precompiled headers. Most translation units see PCL's point types and kd-tree through
# cloud/types.hpp and stages/model.hpp, and parsing <pcl/point_types.h> and
# <pcl/search/kdtree.h> (and CLI11 in tools/) is most of such a file's compile time.
# binpick_cloud compiles the list below once and the C++ targets built on it reuse it (GCC
# takes it only under the same -O/-f/-m flags, which the targets of one build tree share, and
# otherwise falls back to the plain headers). -DBINPICK_PCH=OFF checks that every file includes what it uses.
option(BINPICK_PCH "Precompile the PCL, Eigen and standard headers the C++ targets share" ON)
set(BINPICK_PCH_HEADERS
  <pcl/point_types.h> <pcl/point_cloud.h> <pcl/common/point_tests.h> <pcl/correspondence.h>
  <pcl/kdtree/kdtree_flann.h> <pcl/search/kdtree.h> <Eigen/Core> <Eigen/Geometry>
  <nlohmann/json.hpp> <yaml-cpp/yaml.h> <algorithm> <chrono> <cmath> <cstdint> <filesystem>
  <fstream> <functional> <map> <memory> <optional> <random> <stdexcept> <string> <vector>)
function(binpick_use_pch target)
  if(BINPICK_PCH)
    target_precompile_headers(${target} REUSE_FROM binpick_cloud)
  endif()
endfunction()

# Data shipped with the sources (meshes, the PCL clouds, the demo scene) and config profiles.
set(BINPICK_DATA_DIR "${CMAKE_CURRENT_SOURCE_DIR}/tests/data")
set(BINPICK_CONFIG_DIR "${CMAKE_CURRENT_SOURCE_DIR}/config")

include(GNUInstallDirs)
# One folder is one layer and one static library, binpick_<folder>. A layer's headers are
# included as "<folder>/<file>.hpp" through an include root (in the build tree) that holds a
# link to that folder alone, and a target gets only its own root and, through PUBLIC links, those
# of the layers below it: an #include that climbs a layer does not compile.
#   binpick_layer(NAME SOURCES a.cpp b.cpp PUBLIC lower targets... PRIVATE ...)
function(binpick_layer name)
  cmake_parse_arguments(L "" "" "SOURCES;PUBLIC;PRIVATE" ${ARGN})
  set(root "${PROJECT_BINARY_DIR}/layers/${name}")
  file(MAKE_DIRECTORY "${root}")
  file(CREATE_LINK "${CMAKE_CURRENT_SOURCE_DIR}" "${root}/${name}" SYMBOLIC)
  add_library(binpick_${name} STATIC ${L_SOURCES})
  target_include_directories(binpick_${name} PUBLIC $<BUILD_INTERFACE:${root}>
                             $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/binpick>)
  target_link_libraries(binpick_${name} PUBLIC ${L_PUBLIC} PRIVATE ${L_PRIVATE})
  binpick_warnings(binpick_${name})
endfunction()

# Bottom to top; each folder's CMakeLists.txt says what it holds and what it may use.
foreach(layer core cloud stages sim robot_link cell service app calib)
  add_subdirectory(${layer})
endforeach()
add_subdirectory(motoplus)
add_subdirectory(tools)
include(cmake/install.cmake)
if(BINPICK_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(BINPICK_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()
