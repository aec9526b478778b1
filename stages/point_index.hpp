#pragma once
/// \file point_index.hpp
/// Nearest-neighbour index over a cloud for the ICP inner loops: a k-d tree from nanoflann
/// (Blanco & Rai 2014), single nearest neighbour in a few hundred nanoseconds without the
/// per-query vector traffic of pcl::search::KdTree. Built once per scene patch and per model,
/// shared read-only by every hypothesis and thread.

#include <Eigen/Core>
#include <cstddef>
#include <memory>
#include <optional>
#include <utility>
#include <vector>

#include "cloud/types.hpp"

namespace binpick {

class PointIndex {
 public:
  /// An empty index: nearest() finds nothing.
  PointIndex() = default;
  /// Indexes the finite points of `cloud`; nearest() answers with indices into `cloud`. With
  /// `grid` (the intrinsics of the camera grid the points came from), nearestWithin() and
  /// nearestKWithin() search pixel windows around the query's projection (PixelGrid) and give
  /// the tree's answer (ties aside); queries the windows cannot answer, and clouds that fit no
  /// pinhole, go to the tree.
  explicit PointIndex(const CloudConstPtr& cloud,
                      const std::optional<Intrinsics>& grid = std::nullopt);
  /// Indexes the finite points of `cloud` in cubic cells of `cell_mm` as well (a uniform grid,
  /// points sorted by cell; for a fixed model, whose ICP queries all have small radii):
  /// nearestWithin() and nearestKWithin() scan the cells that the query's sphere overlaps,
  /// a few contiguous runs of points, and give the tree's answer (ties aside). A radius wider
  /// than about two cells goes to the tree. Cells grow when the box would need more than
  /// 4 M of them; a cell of 0 or less makes it a plain tree.
  PointIndex(const CloudConstPtr& cloud, double cell_mm);

  /// The point of the cloud nearest to q: its index and squared distance (mm^2). False when
  /// the index is empty.
  bool nearest(const Eigen::Vector3d& q, std::size_t& index, double& squared_distance) const;
  /// nearest(), restricted to points within sqrt(squared_radius) of q (the ICP passes'
  /// correspondence distance): the same answer when there is one, false when there is none.
  /// The bound prunes the tree from the start, so a query costs less, most of all one that
  /// finds nothing.
  bool nearestWithin(const Eigen::Vector3d& q, double squared_radius, std::size_t& index,
                     double& squared_distance) const;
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
  /// The k nearest points to q within sqrt(squared_radius), nearest first (of equal distances,
  /// the one nearestWithin gives first): indices into the cloud, squared distances and, when
  /// `points` is given, their coordinates, into caller buffers with room for k. Returns how
  /// many (fewer than k when fewer lie within the radius).
  std::size_t nearestKWithin(const Eigen::Vector3d& q, std::size_t k, double squared_radius,
                             std::size_t* indices, float* squared_distances,
                             Eigen::Vector3f* points = nullptr) const;
  bool empty() const;
  /// The uniform grid's cell edge (mm) after any growth; 0 without one.
  double cellSize() const;

 private:
  struct Impl;
  std::shared_ptr<const Impl> impl_;
};

/// The nearest points of an index to a set of points that moves a little between rounds (the
/// model points of an ICP pass, round after round): for point i at p, find(i, p) gives the
/// same answer as index.nearestWithin(p, radius^2), and searches the tree only when the
/// triangle inequality cannot vouch for a remembered answer. A search from o keeps the point's
/// kCached nearest neighbours and the distance D of the next one: every point not kept is at
/// least D from o, so at least D - |p - o| from p. While the nearest kept point is closer than
/// that, it is the nearest of all and no search is needed. A point with nothing within L is at
/// least L - |p - o| from everything, so it needs no search while that exceeds the radius
/// (occluded and off-surface model points). As the pass converges the points barely move, and
/// most of the rounds search nothing.
class MovingNearest {
 public:
  /// n points, indices 0..n-1; `index` must outlive this.
  MovingNearest(const PointIndex& index, std::size_t n, double radius);
  /// The nearest point of the index to p (point i of the set) when it is within the radius:
  /// its index and squared distance. False when there is none within the radius.
  bool find(std::size_t i, const Eigen::Vector3d& p, std::size_t& index, double& squared_distance);
  /// As find(), and `margin`: how far p may move, in any direction, before the answer might
  /// change (another point becomes the nearest, or one enters or leaves the radius). It may be
  /// negative: no distance is safe.
  bool find(std::size_t i, const Eigen::Vector3d& p, std::size_t& index, double& squared_distance,
            double& margin);
  /// Tree searches so far (for tests and profiling).
  std::size_t searches() const { return searches_; }

 private:
  /// Neighbours kept per point. More of them let an answer serve longer, so the tree is searched
  /// less often, but make each search and each check cost more; 4 weighs the one against the
  /// other.
  static constexpr std::size_t kCached = 4;
  struct State {
    Eigen::Vector3d origin;  ///< where the point was at its last search
    double others = 0;       ///< every point not cached at least this far from `origin`
    std::size_t count = 0;   ///< cached points
    bool known = false;      ///< a search has been made
  };
  const PointIndex& index_;
  double radius_;
  std::vector<State> state_;
  std::vector<Eigen::Vector3f> cached_;    ///< kCached per point, nearest first
  std::vector<std::size_t> cached_index_;  ///< their indices in the cloud
  std::size_t searches_ = 0;
};

}  // namespace binpick
