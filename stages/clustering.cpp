#include <algorithm>

#include "stages/point_index.hpp"
#include "stages/preprocess.hpp"

namespace binpick {

// Euclidean cluster extraction as PCL does it (Rusu 2009, sec. 6.2: grow each cluster from its
// lowest unvisited index through every point within the tolerance, keep those of min..max
// points, indices sorted, largest cluster first), on a nanoflann k-d tree.
std::vector<CloudPtr> clusterEuclidean(const Cloud& in, const ClusterConfig& config) {
  std::vector<CloudPtr> clusters;
  if (in.empty()) return clusters;
  auto input = std::make_shared<Cloud>(in);
  if (!config.enabled) {
    if (in.size() >= static_cast<std::size_t>(config.min_points)) clusters.push_back(input);
    return clusters;
  }
  const PointIndex index(input);
  const float r2 = static_cast<float>(config.tolerance_mm * config.tolerance_mm);
  std::vector<bool> done(in.size(), false);
  std::vector<std::pair<std::size_t, float>> found;
  std::vector<std::vector<int>> kept;
  std::vector<int> queue;
  for (std::size_t seed = 0; seed < in.size(); ++seed) {
    if (done[seed] || !pcl::isFinite(in[seed])) continue;
    queue.assign(1, static_cast<int>(seed));
    done[seed] = true;
    for (std::size_t q = 0; q < queue.size(); ++q) {
      index.within(in[static_cast<std::size_t>(queue[q])].getVector3fMap(), r2, found);
      for (const auto& f : found) {
        if (done[f.first]) continue;
        done[f.first] = true;
        queue.push_back(static_cast<int>(f.first));
      }
    }
    if (queue.size() < static_cast<std::size_t>(config.min_points) ||
        queue.size() > static_cast<std::size_t>(config.max_points))
      continue;
    std::sort(queue.begin(), queue.end());
    kept.push_back(queue);
  }
  // Largest first; equal sizes in the order they were found (by lowest index).
  std::stable_sort(kept.begin(), kept.end(),
                   [](const auto& a, const auto& b) { return a.size() > b.size(); });
  for (const auto& idx : kept) clusters.push_back(std::make_shared<Cloud>(*input, idx));
  return clusters;
}

}  // namespace binpick
