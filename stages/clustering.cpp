#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstdint>

#include "stages/point_index.hpp"
#include "stages/preprocess.hpp"

namespace binpick {

namespace {
/// Disjoint sets that threads join concurrently (lock-free linking by compare-and-swap, as in
/// Anderson & Woll 1991, "Wait-free parallel algorithms for the union-find problem"). A root is
/// always linked under the lower of the two roots, so every parent index is at most its child's
/// and each set's root ends up its lowest index, whatever the schedule.
class ConcurrentSets {
 public:
  explicit ConcurrentSets(std::size_t n) : parent_(n) {
    for (std::size_t i = 0; i < n; ++i)
      parent_[i].store(static_cast<int>(i), std::memory_order_relaxed);
  }
  int find(int i) {
    for (;;) {
      int p = parent_[static_cast<std::size_t>(i)].load(std::memory_order_relaxed);
      if (p == i) return i;
      const int g = parent_[static_cast<std::size_t>(p)].load(std::memory_order_relaxed);
      // Path halving: g is in the same set and not above p, so any thread may store it (a
      // failed exchange means another thread moved i up already).
      if (g != p)
        parent_[static_cast<std::size_t>(i)].compare_exchange_weak(p, g, std::memory_order_relaxed);
      i = g;
    }
  }
  void join(int a, int b) {
    for (;;) {
      a = find(a);
      b = find(b);
      if (a == b) return;
      if (a < b) std::swap(a, b);  // link the higher root under the lower one
      int expected = a;
      if (parent_[static_cast<std::size_t>(a)].compare_exchange_strong(expected, b,
                                                                       std::memory_order_relaxed))
        return;
    }
  }

 private:
  std::vector<std::atomic<int>> parent_;
};
}  // namespace

// Euclidean cluster extraction with PCL's result (Rusu 2009, sec. 6.2: the connected components
// of "closer than the tolerance", each grown by PCL from its lowest unvisited index; kept when of
// min..max points, indices sorted, largest cluster first, equal sizes by lowest index), on a
// nanoflann k-d tree. The radius searches, the whole cost, are independent, so they run in
// parallel and join their points' sets as they go (no list of neighbour pairs: at full frame
// that would be gigabytes); the components do not depend on the schedule, and they are listed
// by lowest index, as PCL finds them.
namespace {
/// The radius-graph edges of `in` joined in `sets` by searching pixel windows (see
/// clusterEuclidean). False, with nothing joined, when the grid cannot serve every point.
bool joinOnGrid(const Cloud& in, const Intrinsics& K, double tolerance, ConcurrentSets& sets) {
  const int W = K.width, H = K.height;
  if (W <= 0 || H <= 0 || !(K.fx > 0) || !(K.fy > 0) ||
      in.size() > static_cast<std::size_t>(INT32_MAX))
    return false;
  constexpr int max_half = 48;
  std::vector<int> pixel_of(in.size(), -1);
  std::vector<std::array<int, 2>> half(in.size(), {0, 0});
  std::vector<std::atomic<int>> at(static_cast<std::size_t>(W) * static_cast<std::size_t>(H));
  tbb::parallel_for(std::size_t{0}, at.size(),
                    [&](std::size_t i) { at[i].store(-1, std::memory_order_relaxed); });
  std::atomic<bool> ok{true};
  tbb::parallel_for(
      tbb::blocked_range<std::size_t>(0, in.size(), 4096),
      [&](const tbb::blocked_range<std::size_t>& range) {
        for (std::size_t i = range.begin(); i != range.end() && ok; ++i) {
          const Point& p = in[i];
          if (!pcl::isFinite(p)) continue;
          const double z = p.z;
          if (!(z > tolerance)) {
            ok = false;
            break;
          }
          const double pu = K.fx * p.x / z + K.cx, pv = K.fy * p.y / z + K.cy;
          const double u = std::round(pu), v = std::round(pv);
          if (!(u >= 0 && u < W && v >= 0 && v < H)) {
            ok = false;
            break;
          }
          // Each end of a pair is within 0.5 px of its projection: 1 px in all.
          const double scale = tolerance / (z * (z - tolerance));
          const double hu = K.fx * scale * std::sqrt(double(p.x) * p.x + z * z) + 1.001;
          const double hv = K.fy * scale * std::sqrt(double(p.y) * p.y + z * z) + 1.001;
          if (!(hu <= max_half && hv <= max_half)) {
            ok = false;
            break;
          }
          const int cell = static_cast<int>(v) * W + static_cast<int>(u);
          int expected = -1;
          if (!at[static_cast<std::size_t>(cell)].compare_exchange_strong(
                  expected, static_cast<int>(i), std::memory_order_relaxed)) {
            ok = false;  // two points on one pixel
            break;
          }
          pixel_of[i] = cell;
          half[i] = {static_cast<int>(hu), static_cast<int>(hv)};
        }
      });
  if (!ok) return false;
  const float r2 = static_cast<float>(tolerance * tolerance);
  tbb::parallel_for(
      tbb::blocked_range<std::size_t>(0, in.size(), 2048),
      [&](const tbb::blocked_range<std::size_t>& range) {
        for (std::size_t i = range.begin(); i != range.end(); ++i) {
          if (pixel_of[i] < 0) continue;
          const Point& p = in[i];
          const int u = pixel_of[i] % W, v = pixel_of[i] / W;
          const int u0 = std::max(0, u - half[i][0]), u1 = std::min(W - 1, u + half[i][0]);
          const int v0 = std::max(0, v - half[i][1]), v1 = std::min(H - 1, v + half[i][1]);
          for (int b = v0; b <= v1; ++b)
            for (int a = u0; a <= u1; ++a) {
              const int j = at[static_cast<std::size_t>(b) * W + a].load(std::memory_order_relaxed);
              if (j <= static_cast<int>(i)) continue;  // the relation is symmetric: each pair once
              const Point& q = in[static_cast<std::size_t>(j)];
              // As nanoflann's L2_Simple and its radius test (strictly closer).
              const float dx = p.x - q.x, dy = p.y - q.y, dz = p.z - q.z;
              float d = dx * dx;
              d += dy * dy;
              d += dz * dz;
              if (d < r2) sets.join(static_cast<int>(i), j);
            }
        }
      });
  return true;
}
}  // namespace

std::vector<CloudPtr> clusterEuclidean(const Cloud& in, const ClusterConfig& config,
                                       const std::optional<Intrinsics>& grid, bool* on_grid) {
  if (on_grid) *on_grid = false;
  std::vector<CloudPtr> clusters;
  if (in.empty()) return clusters;
  auto input = std::make_shared<Cloud>(in);
  if (!config.enabled) {
    if (in.size() >= static_cast<std::size_t>(config.min_points)) clusters.push_back(input);
    return clusters;
  }
  ConcurrentSets sets(in.size());
  const bool joined = grid && joinOnGrid(in, *grid, config.tolerance_mm, sets);
  if (on_grid) *on_grid = joined;
  if (!joined) {
    const PointIndex index(input);
    const float r2 = static_cast<float>(config.tolerance_mm * config.tolerance_mm);
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, in.size(), 4096),
                      [&](const tbb::blocked_range<std::size_t>& range) {
                        std::vector<std::pair<std::size_t, float>> found;
                        for (std::size_t i = range.begin(); i != range.end(); ++i) {
                          if (!pcl::isFinite(in[i])) continue;
                          index.within(in[i].getVector3fMap(), r2, found);
                          for (const auto& f : found)  // the relation is symmetric
                            if (f.first > i)
                              sets.join(static_cast<int>(i), static_cast<int>(f.first));
                        }
                      });
  }
  // Members of each root, in index order (so each list is sorted and roots come lowest first).
  std::vector<int> slot(in.size(), -1);
  std::vector<std::vector<int>> components;
  for (std::size_t i = 0; i < in.size(); ++i) {
    if (!pcl::isFinite(in[i])) continue;
    const auto root = static_cast<std::size_t>(sets.find(static_cast<int>(i)));
    if (slot[root] < 0) {
      slot[root] = static_cast<int>(components.size());
      components.emplace_back();
    }
    components[static_cast<std::size_t>(slot[root])].push_back(static_cast<int>(i));
  }
  std::vector<std::vector<int>> kept;
  for (auto& c : components)
    if (c.size() >= static_cast<std::size_t>(config.min_points) &&
        c.size() <= static_cast<std::size_t>(config.max_points))
      kept.push_back(std::move(c));
  // Largest first; equal sizes in the order they were found (by lowest index).
  std::stable_sort(kept.begin(), kept.end(),
                   [](const auto& a, const auto& b) { return a.size() > b.size(); });
  for (const auto& idx : kept) clusters.push_back(std::make_shared<Cloud>(*input, idx));
  return clusters;
}

}  // namespace binpick
