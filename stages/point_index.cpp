/// \file point_index.cpp
#include "stages/point_index.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>
#include <mutex>
#include <nanoflann.hpp>
#include <optional>
#include <vector>

#include "stages/pixel_grid.hpp"

namespace binpick {
namespace {
/// The grid answers a query when at most this many rings of pixels hold its answer (at 0.7 mm
/// per pixel, a radius of 20 mm); beyond, the k-d tree does.
constexpr int kGridRings = 28;
/// A uniform grid answers a query whose sphere overlaps at most this many cells per axis.
constexpr int kMaxCellsPerAxis = 4;
/// At most this many cells in the uniform grid's box (their offsets: 16 MB).
constexpr double kMaxCells = 4.0 * 1024 * 1024;

/// The same squared distance as nanoflann's L2_Simple_Adaptor, in the same order, in float.
inline float squaredDistance(const Eigen::Vector3f& a, const Eigen::Vector3f& b) {
  const float dx = a.x() - b.x(), dy = a.y() - b.y(), dz = a.z() - b.z();
  float d = dx * dx;
  d += dy * dy;
  d += dz * dz;
  return d;
}

/// The k smallest squared distances offered, ascending, below a starting bound; of equal
/// distances the first offered stays ahead, as in nanoflann's KNNResultSet.
struct KSmallest {
  float bound;
  std::size_t k;
  float* d;
  std::size_t* i;
  std::size_t count = 0;
  float worst() const { return count == k ? d[k - 1] : bound; }
  void offer(float d2, std::size_t index) {
    if (!(d2 < worst())) return;
    std::size_t j = count < k ? count++ : k - 1;
    for (; j > 0 && d2 < d[j - 1]; --j) {
      d[j] = d[j - 1];
      i[j] = i[j - 1];
    }
    d[j] = d2;
    i[j] = index;
  }
};

/// Points sorted by the cubic cell they lie in, with each cell's first point (CSR): the cells
/// of one row along x hold consecutive points, so a query scans one run per (y, z).
class UniformGrid {
 public:
  UniformGrid(const std::vector<Eigen::Vector3f>& points, double cell) {
    if (points.empty() || !(cell > 0)) return;
    Eigen::Vector3d lo = points[0].cast<double>(), hi = lo;
    for (const auto& p : points) {
      lo = lo.cwiseMin(p.cast<double>());
      hi = hi.cwiseMax(p.cast<double>());
    }
    const Eigen::Vector3d extent = hi - lo;
    auto cells = [&](double h) { return ((extent / h).array().floor() + 1.0).matrix().eval(); };
    double h = cell;
    if (cells(h).prod() > kMaxCells) h *= std::cbrt(cells(h).prod() / kMaxCells) * 1.01;
    const Eigen::Vector3d n = cells(h);
    origin_ = lo;
    h_ = h;
    inv_h_ = 1.0 / h;
    n_ = n.cast<int>();
    const std::size_t total = static_cast<std::size_t>(n_.x()) * n_.y() * n_.z();
    std::vector<std::uint32_t> cell_of(points.size());
    start_.assign(total + 1, 0);
    for (std::size_t i = 0; i < points.size(); ++i) {
      const Eigen::Vector3i c = cellOf(points[i].cast<double>());
      cell_of[i] = static_cast<std::uint32_t>(linear(c.x(), c.y(), c.z()));
      ++start_[cell_of[i] + 1];
    }
    for (std::size_t c = 0; c < total; ++c) start_[c + 1] += start_[c];
    p_.resize(points.size());
    id_.resize(points.size());
    std::vector<std::uint32_t> next(start_.begin(), start_.end() - 1);
    for (std::size_t i = 0; i < points.size(); ++i) {  // stable: index order within a cell
      const std::uint32_t at = next[cell_of[i]]++;
      p_[at] = points[i];
      id_[at] = static_cast<std::uint32_t>(i);
    }
  }
  bool ok() const { return !p_.empty(); }
  double cell() const { return h_; }

  /// The k nearest points within the bound (squared, float) into `result`, ids being
  /// indices into the points given to the constructor. False when the query's sphere
  /// overlaps too many cells (the caller asks the tree); true with nothing found when it lies
  /// off the grid.
  bool search(const Eigen::Vector3d& q, double radius, KSmallest& result) const {
    if (!q.allFinite() || !(radius >= 0)) return false;
    // A point within the radius lies within radius of q along every axis; the slack covers
    // the float rounding of the distances the caller compares against the radius.
    const double reach = radius + 1e-3;
    Eigen::Vector3i a, b;
    for (int k = 0; k < 3; ++k) {
      const double from = std::floor((q[k] - reach - origin_[k]) * inv_h_);
      const double to = std::floor((q[k] + reach - origin_[k]) * inv_h_);
      if (to < 0 || from > n_[k] - 1) return true;  // off the grid: no point within reach
      a[k] = static_cast<int>(std::max(from, 0.0));
      b[k] = static_cast<int>(std::min(to, static_cast<double>(n_[k] - 1)));
      if (b[k] - a[k] + 1 > kMaxCellsPerAxis) return false;
    }
    const Eigen::Vector3f qf = q.cast<float>();
    for (int z = a.z(); z <= b.z(); ++z)
      for (int y = a.y(); y <= b.y(); ++y) {
        const std::size_t row = linear(0, y, z);
        const std::uint32_t end = start_[row + static_cast<std::size_t>(b.x()) + 1];
        for (std::uint32_t j = start_[row + static_cast<std::size_t>(a.x())]; j < end; ++j)
          result.offer(squaredDistance(qf, p_[j]), id_[j]);
      }
    return true;
  }

 private:
  Eigen::Vector3i cellOf(const Eigen::Vector3d& p) const {
    Eigen::Vector3i c;
    for (int k = 0; k < 3; ++k)
      c[k] = std::clamp(static_cast<int>(std::floor((p[k] - origin_[k]) * inv_h_)), 0, n_[k] - 1);
    return c;
  }
  std::size_t linear(int x, int y, int z) const {
    return (static_cast<std::size_t>(z) * static_cast<std::size_t>(n_.y()) +
            static_cast<std::size_t>(y)) *
               static_cast<std::size_t>(n_.x()) +
           static_cast<std::size_t>(x);
  }
  Eigen::Vector3d origin_ = Eigen::Vector3d::Zero();
  double h_ = 0, inv_h_ = 0;
  Eigen::Vector3i n_ = Eigen::Vector3i::Zero();
  std::vector<std::uint32_t> start_;
  std::vector<Eigen::Vector3f> p_;
  std::vector<std::uint32_t> id_;
};
}  // namespace

struct PointIndex::Impl {
  CloudConstPtr cloud;
  std::optional<PixelGrid> grid;  ///< answers first when the cloud is one camera grid
  std::optional<UniformGrid> cells;  ///< or this, for small radii
  /// nanoflann's dataset interface over the finite points.
  struct Points {
    std::vector<Eigen::Vector3f> p;
    std::size_t kdtree_get_point_count() const { return p.size(); }
    float kdtree_get_pt(std::size_t i, std::size_t dim) const {
      return p[i][static_cast<Eigen::Index>(dim)];
    }
    template <class Box>
    bool kdtree_get_bbox(Box&) const {
      return false;  // let nanoflann compute it
    }
  };
  using Tree = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<float, Points>,
                                                   Points, 3, std::size_t>;
  Points points;
  std::vector<std::size_t> original;  ///< index in the source cloud of each finite point
  /// The tree, built at the first query that needs it (with a grid, most indexes never do).
  const Tree& tree() const {
    std::call_once(built, [this] {
      // nanoflann's constructor builds the index.
      tree_ = std::make_unique<Tree>(3, points, nanoflann::KDTreeSingleIndexAdaptorParams(10));
    });
    return *tree_;
  }

 private:
  mutable std::once_flag built;
  mutable std::unique_ptr<Tree> tree_;
};

PointIndex::PointIndex(const CloudConstPtr& cloud, const std::optional<Intrinsics>& grid) {
  if (!cloud || cloud->empty()) return;
  auto impl = std::make_shared<Impl>();
  impl->cloud = cloud;
  if (grid) {
    impl->grid.emplace(*cloud, *grid);
    if (!impl->grid->ok()) impl->grid.reset();
  }
  impl->points.p.reserve(cloud->size());
  impl->original.reserve(cloud->size());
  for (std::size_t i = 0; i < cloud->size(); ++i) {
    const auto v = (*cloud)[i].getVector3fMap();
    if (!v.allFinite()) continue;
    impl->points.p.emplace_back(v);
    impl->original.push_back(i);
  }
  if (impl->points.p.empty()) return;
  if (!impl->grid) impl->tree();
  impl_ = std::move(impl);
}

PointIndex::PointIndex(const CloudConstPtr& cloud, double cell_mm) : PointIndex(cloud) {
  if (!impl_ || !(cell_mm > 0)) return;
  auto impl = std::const_pointer_cast<Impl>(impl_);  // not shared yet: this object made it
  impl->cells.emplace(impl->points.p, cell_mm);
  if (!impl->cells->ok()) impl->cells.reset();
}

bool PointIndex::nearest(const Eigen::Vector3d& q, std::size_t& index,
                         double& squared_distance) const {
  if (!impl_) return false;
  const float query[3] = {static_cast<float>(q.x()), static_cast<float>(q.y()),
                          static_cast<float>(q.z())};
  std::size_t i = 0;
  float d2 = 0;
  if (impl_->tree().knnSearch(query, 1, &i, &d2) != 1) return false;
  index = impl_->original[i];
  squared_distance = d2;
  return true;
}

bool PointIndex::nearestWithin(const Eigen::Vector3d& q, double squared_radius,
                               std::size_t& index, double& squared_distance) const {
  float d2 = 0;
  if (nearestKWithin(q, 1, squared_radius, &index, &d2) == 0) return false;
  squared_distance = d2;
  return true;
}

namespace {
/// KSmallest as a nanoflann result set: the k nearest points within a bound, nearest first.
/// nanoflann offers only points nearer than worstDist(), which is KSmallest's own test.
struct KWithin : KSmallest {
  bool full() const { return count == k; }
  float worstDist() const { return worst(); }
  bool addPoint(float d2, std::size_t index) {
    offer(d2, index);
    return true;
  }
};
}  // namespace

std::size_t PointIndex::nearestKWithin(const Eigen::Vector3d& q, std::size_t k,
                                       double squared_radius, std::size_t* indices,
                                       float* squared_distances, Eigen::Vector3f* points) const {
  if (!impl_ || k == 0 || !(squared_radius >= 0)) return 0;
  if (impl_->grid) {
    std::size_t n = 0;
    if (impl_->grid->nearestKWithin(q.cast<float>(), k, squared_radius, kGridRings, indices,
                                    squared_distances, n) > 0) {
      std::size_t m = 0;
      for (; m < n && static_cast<double>(squared_distances[m]) <= squared_radius; ++m)
        if (points) points[m] = (*impl_->cloud)[indices[m]].getVector3fMap();
      return m;
    }
  }
  // Just above the bound in float, so a point at exactly the radius is seen; the test in
  // double below then decides as it would after nearest().
  const float bound =
      std::nextafter(static_cast<float>(squared_radius), std::numeric_limits<float>::infinity());
  KWithin result{{bound, k, squared_distances, indices}};
  if (!impl_->cells || !impl_->cells->search(q, std::sqrt(squared_radius), result)) {
    const float query[3] = {static_cast<float>(q.x()), static_cast<float>(q.y()),
                            static_cast<float>(q.z())};
    impl_->tree().findNeighbors(result, query, nanoflann::SearchParams());
  }
  std::size_t n = 0;
  for (; n < result.count; ++n) {
    if (static_cast<double>(squared_distances[n]) > squared_radius) break;
    if (points) points[n] = impl_->points.p[indices[n]];
    indices[n] = impl_->original[indices[n]];
  }
  return n;
}

MovingNearest::MovingNearest(const PointIndex& index, std::size_t n, double radius)
    : index_(index), radius_(radius), state_(n), cached_(n * kCached), cached_index_(n * kCached) {}

bool MovingNearest::find(std::size_t i, const Eigen::Vector3d& p, std::size_t& index,
                         double& squared_distance) {
  double margin = 0;
  return find(i, p, index, squared_distance, margin);
}

bool MovingNearest::find(std::size_t i, const Eigen::Vector3d& p, std::size_t& index,
                         double& squared_distance, double& margin) {
  // Slack for float rounding: the tree's distances are in float, on coordinates up to 2 m.
  constexpr double slack = 1e-3;
  State& s = state_[i];
  Eigen::Vector3f* c = &cached_[i * kCached];
  std::size_t* ci = &cached_index_[i * kCached];
  const double r2 = radius_ * radius_;
  const Eigen::Vector3f pf = p.cast<float>();
  // The margin from the nearest distance d1 (of all points) and a lower bound `rest` on the
  // distance of every other point: the answer holds while p moves less than half the gap to
  // the next point and, with a pair, less than its room inside the radius; without one, while
  // the nearest stays outside.
  const auto paired = [&](double d1, double rest) {
    margin = std::min(0.5 * (rest - d1), radius_ - d1) - slack;
  };
  const auto unpaired = [&](double d1) { margin = d1 - radius_ - slack; };
  float best = std::numeric_limits<float>::infinity();
  float second = std::numeric_limits<float>::infinity();
  std::size_t best_j = 0;
  if (s.known) {
    // Every point not cached was at least `others` from the search origin, so it is at least
    // others - |p - origin| from p (triangle inequality).
    const double others = s.others - (p - s.origin).norm();
    if (s.count == 0) {
      if (others - slack > radius_) {  // still nothing within the radius
        unpaired(others);
        return false;
      }
    } else {
      for (std::size_t j = 0; j < s.count; ++j) {
        const float d2 = (pf - c[j]).squaredNorm();  // in float, as the tree
        if (d2 < best) {
          second = best;
          best = d2;
          best_j = j;
        } else if (d2 < second) {
          second = d2;
        }
      }
      const double d1 = std::sqrt(static_cast<double>(best));
      if (d1 + slack < others) {  // the nearest cached one is the nearest
        if (best > r2) {
          unpaired(d1);
          return false;
        }
        paired(d1, std::min(std::sqrt(static_cast<double>(second)), others));
        index = ci[best_j];
        squared_distance = best;
        return true;
      }
    }
  }
  // Search: within 1.5 times the radius, or where the nearest cached point now is when farther.
  // A wider search lets an answer serve more rounds, but costs more each time, above all for
  // the points with nothing near (the pixel windows grow with the square of the bound): 1.5
  // weighs the one against the other.
  double bound = 1.5 * radius_;
  if (s.known && s.count > 0) bound = std::max(bound, std::sqrt(static_cast<double>(best)) + slack);
  std::size_t found_index[kCached + 1];
  float found_d2[kCached + 1];
  Eigen::Vector3f found_point[kCached + 1];
  const std::size_t n =
      index_.nearestKWithin(p, kCached + 1, bound * bound, found_index, found_d2, found_point);
  ++searches_;
  s.known = true;
  s.origin = p;
  s.count = std::min(n, kCached);
  s.others = n > kCached ? std::sqrt(static_cast<double>(found_d2[kCached])) : bound;
  for (std::size_t j = 0; j < s.count; ++j) {
    c[j] = found_point[j];
    ci[j] = found_index[j];
  }
  if (n == 0) {
    unpaired(bound);
    return false;
  }
  const double d1 = std::sqrt(static_cast<double>(found_d2[0]));
  if (found_d2[0] > r2) {
    unpaired(d1);
    return false;
  }
  paired(d1, n > 1 ? std::sqrt(static_cast<double>(found_d2[1])) : s.others);
  index = found_index[0];
  squared_distance = found_d2[0];
  return true;
}

std::size_t PointIndex::nearestK(const Eigen::Vector3f& q, std::size_t k, std::size_t* indices,
                                 float* squared_distances) const {
  if (!impl_ || k == 0) return 0;
  const std::size_t n = impl_->tree().knnSearch(q.data(), k, indices, squared_distances);
  for (std::size_t i = 0; i < n; ++i) indices[i] = impl_->original[indices[i]];
  return n;
}

std::size_t PointIndex::within(const Eigen::Vector3f& q, float squared_radius,
                               std::vector<std::pair<std::size_t, float>>& found) const {
  found.clear();
  if (!impl_) return 0;
  // L2_Simple works on squared distances: the radius it takes is squared too.
  impl_->tree().radiusSearch(q.data(), squared_radius, found,
                             nanoflann::SearchParams(32, 0, false));
  for (auto& f : found) f.first = impl_->original[f.first];
  return found.size();
}

bool PointIndex::empty() const { return !impl_; }

double PointIndex::cellSize() const { return impl_ && impl_->cells ? impl_->cells->cell() : 0.0; }

}  // namespace binpick
