#pragma once
/// \file point_index.hpp
/// Nearest-neighbour index over a cloud for the ICP inner loops: a k-d tree from nanoflann
/// (Blanco & Rai 2014), single nearest neighbour in a few hundred nanoseconds without the
/// per-query vector traffic of pcl::search::KdTree. Built once per scene patch and per model,
/// shared read-only by every hypothesis and thread.

#include <Eigen/Core>
#include <cstddef>
#include <memory>
#include <utility>
#include <vector>

#include "binpick/types.hpp"

namespace binpick {

class PointIndex {
 public:
  /// An empty index: nearest() finds nothing.
  PointIndex() = default;
  /// Indexes the finite points of `cloud`; nearest() answers with indices into `cloud`.
  explicit PointIndex(const CloudConstPtr& cloud);

  /// The point of the cloud nearest to q: its index and squared distance (mm^2). False when
  /// the index is empty.
  bool nearest(const Eigen::Vector3d& q, std::size_t& index, double& squared_distance) const;
  /// The k nearest points of the cloud to q, nearest first: their indices into the cloud and
  /// squared distances (mm^2), into caller buffers with room for k (no allocation per query).
  /// Returns how many were found (fewer than k when the cloud is smaller).
  std::size_t nearestK(const Eigen::Vector3f& q, std::size_t k, std::size_t* indices,
                       float* squared_distances) const;
  /// Every point closer to q than sqrt(squared_radius): (index into the cloud, squared
  /// distance), in no particular order, into `found` (cleared first; a buffer the caller
  /// reuses across queries). Returns how many.
  std::size_t within(const Eigen::Vector3f& q, float squared_radius,
                     std::vector<std::pair<std::size_t, float>>& found) const;
  bool empty() const;

 private:
  struct Impl;
  std::shared_ptr<const Impl> impl_;
};

}  // namespace binpick
