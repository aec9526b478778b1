#pragma once
/// \file types.hpp
/// Core types shared by every layer of binpick. Units: millimetres and radians.

#include <pcl/point_cloud.h>
#include <pcl/common/point_tests.h>
#include <pcl/point_types.h>

#include <Eigen/Geometry>

#include <optional>
#include <string>
#include <vector>

namespace binpick {

/// A point in millimetres. PCL's precompiled XYZ type keeps compile times and binaries small.
using Point = pcl::PointXYZ;
/// A point cloud in millimetres; organized (width x height) when it comes from a camera,
/// with NaN coordinates where the camera had no return.
using Cloud = pcl::PointCloud<Point>;
using CloudPtr = Cloud::Ptr;
using CloudConstPtr = Cloud::ConstPtr;
using NormalCloud = pcl::PointCloud<pcl::Normal>;
using NormalCloudPtr = NormalCloud::Ptr;
using NormalCloudConstPtr = NormalCloud::ConstPtr;

/// Pinhole intrinsics of an organized cloud: pixel (u, v) sees the ray ((u-cx)/fx, (v-cy)/fy, 1).
struct Intrinsics {
  double fx = 2760.0;  ///< focal length in pixels along u
  double fy = 2760.0;  ///< focal length in pixels along v
  double cx = 959.5;   ///< principal point u in pixels
  double cy = 599.5;   ///< principal point v in pixels
  int width = 1920;    ///< image width in pixels
  int height = 1200;   ///< image height in pixels
};

/// A triangle mesh in millimetres (CAD model of a part).
struct Mesh {
  std::vector<Eigen::Vector3f> vertices;
  std::vector<Eigen::Vector3i> triangles;  ///< vertex indices, counter-clockwise seen from outside
};

}  // namespace binpick
