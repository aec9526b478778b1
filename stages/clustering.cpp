#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <numeric>

#include "stages/pixel_grid.hpp"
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
  const PixelGrid grid(in, K);
  if (!grid.ok()) return false;
  constexpr int max_half = 48;
  std::vector<std::array<int, 2>> half(in.size(), {-1, -1});
  for (std::size_t i = 0; i < in.size(); ++i)
    if (pcl::isFinite(in[i]) && !grid.window(i, tolerance, max_half, half[i])) return false;
  const float r2 = static_cast<float>(tolerance * tolerance);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, in.size(), 2048),
                    [&](const tbb::blocked_range<std::size_t>& range) {
                      for (std::size_t i = range.begin(); i != range.end(); ++i) {
                        if (half[i][0] < 0) continue;
                        grid.visit(i, half[i], [&](std::size_t j) {
                          // Each pair once (the relation is symmetric), closer than the
                          // tolerance as nanoflann's radius search decides it.
                          if (j > i && PixelGrid::squaredDistance(in[i], in[j]) < r2)
                            sets.join(static_cast<int>(i), static_cast<int>(j));
                        });
                      }
                    });
  return true;
}
}  // namespace

std::vector<CloudPtr> clusterEuclidean(const Cloud& in, const ClusterConfig& config,
                                       const std::optional<Intrinsics>& grid, bool* on_grid,
                                       std::vector<pcl::Indices>* indices) {
  if (on_grid) *on_grid = false;
  if (indices) indices->clear();
  std::vector<CloudPtr> clusters;
  if (in.empty()) return clusters;
  auto input = std::make_shared<Cloud>(in);
  if (!config.enabled) {
    if (in.size() >= static_cast<std::size_t>(config.min_points)) {
      clusters.push_back(input);
      if (indices) {
        indices->emplace_back(in.size());
        std::iota(indices->back().begin(), indices->back().end(), 0);
      }
    }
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
  if (indices)
    for (auto& idx : kept) indices->emplace_back(idx.begin(), idx.end());
  return clusters;
}

}  // namespace binpick
