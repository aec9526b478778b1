#pragma once
/// \file features.hpp
/// Local surface description (thesis sec. 6.1, steps 7-9): normals, keypoints, BOARD local
/// reference frames and SHOT descriptors.

#include "cloud/types.hpp"

#include <pcl/point_types.h>

#include <optional>
#include <string>

#include "core/describe.hpp"

namespace binpick {

using DescriptorCloud = pcl::PointCloud<pcl::SHOT352>;
using FrameCloud = pcl::PointCloud<pcl::ReferenceFrame>;

/// Step 7: surface normals by PCA of a neighbourhood (Hoppe et al. 1992), flipped towards the
/// viewpoint (the camera at the origin of the camera frame).
struct NormalConfig {
  int k_neighbors = 0;
  double radius_mm = 3.0;
  int threads = 1;
  Eigen::Vector3d viewpoint{0, 0, 0};
};
template <class V>
void describe(V& v, NormalConfig& c) {
  BINPICK_KEY(v, c, k_neighbors, "", Range{0, 200},
              "k nearest neighbours for PCA; 0 uses radius_mm");
  BINPICK_KEY(v, c, radius_mm, "mm", Range{0.01, 100},
              "neighbourhood radius for PCA when k_neighbors is 0");
  BINPICK_KEY(
      v, c, threads, "", Range{1, 256},
      "unused since normals run on the application's TBB arena; kept so older cell files load");
  BINPICK_KEY(v, c, viewpoint, "mm", Range{-1e5, 1e5},
              "normals are flipped to face this point (camera centre)");
}
/// PCA over 1 or 2 neighbours fits no plane.
inline void check(const NormalConfig& c) {
  if (c.k_neighbors == 1 || c.k_neighbors == 2)
    throw KeyError("k_neighbors",
                   "expected 0 (radius_mm) or at least 3, got " + std::to_string(c.k_neighbors));
}
/// With `grid`, the intrinsics of the camera grid the points came from, the neighbourhoods come
/// from pixel windows (PixelGrid: the k-d tree's neighbourhoods exactly, without building it);
/// the points a window cannot serve, and all of them without a grid, search a k-d tree. The
/// neighbours are summed in index order either way, so both give the same normals.
NormalCloudPtr estimateNormals(const Cloud& cloud, const NormalConfig& config,
                               const std::optional<Intrinsics>& grid = std::nullopt);

/// Step 8: keypoints by uniform sampling (one point per voxel of the given size).
struct KeypointConfig {
  double radius_mm = 4.0;
};
template <class V>
void describe(V& v, KeypointConfig& c) {
  BINPICK_KEY(v, c, radius_mm, "mm", Range{0.01, 200},
              "uniform sampling radius: one keypoint per voxel");
}
CloudPtr sampleKeypoints(const Cloud& cloud, const KeypointConfig& config);

/// Step 9: SHOT descriptors (Tombari, Salti, Di Stefano 2010) on local reference frames, SHOT's
/// own or BOARD (Petrelli & Di Stefano 2011); the same frames later drive Hough voting.
struct ShotConfig {
  double descriptor_radius_mm = 15.0;
  double frame_radius_mm = 12.0;
  std::string frames = "board";
  int threads = 1;
};
template <class V>
void describe(V& v, ShotConfig& c) {
  BINPICK_KEY(v, c, descriptor_radius_mm, "mm", Range{0.01, 500}, "SHOT support radius");
  BINPICK_KEY(v, c, frame_radius_mm, "mm", Range{0.01, 500}, "local reference frame radius");
  BINPICK_KEY(v, c, frames, "", OneOf{"shot", "board"},
              "local reference frames: \"shot\" (repeatable on flat parts) or \"board\"");
  BINPICK_KEY(v, c, threads, "", Range{1, 256},
              "OpenMP threads for SHOT (1 inside parallel nodes)");
}

/// Keypoints with a finite descriptor and frame (others are dropped: SHOT gives NaN where the
/// support has too few points).
struct Features {
  CloudPtr keypoints = std::make_shared<Cloud>();
  std::shared_ptr<DescriptorCloud> descriptors = std::make_shared<DescriptorCloud>();
  std::shared_ptr<FrameCloud> frames = std::make_shared<FrameCloud>();
  std::size_t size() const { return keypoints->size(); }
};
Features describeShot(const CloudConstPtr& keypoints, const CloudConstPtr& surface,
                      const NormalCloudConstPtr& normals, const ShotConfig& config);

}  // namespace binpick
