#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "stages/point_index.hpp"
#include "stages/preprocess.hpp"

namespace binpick {

// Statistical outlier removal (Rusu et al. 2008, "Towards 3D point cloud based object maps for
// household environments", sec. 4), with exactly the statistic of PCL's
// StatisticalOutlierRemoval: each point's mean distance to its mean_k nearest neighbours, and a
// point is kept when that mean is at most the average over all points plus stddev_mult sample
// standard deviations. Not PCL's class because its k-d tree queries cost 10 s on a 1920x1200
// frame (nanoflann: a fraction of that), and its loop is serial; the neighbour searches here run
// in parallel (each point independent, so the result does not depend on the schedule).
CloudPtr removeOutliers(const Cloud& in, const OutlierConfig& config) {
  if (!config.enabled || in.size() <= static_cast<std::size_t>(config.mean_k))
    return std::make_shared<Cloud>(in);
  const auto input = std::make_shared<const Cloud>(in);
  const PointIndex index(input);
  const auto k = static_cast<std::size_t>(config.mean_k) + 1;  // the query point comes first
  std::vector<float> mean_distance(in.size(), -1.0f);          // -1: not a finite point
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, in.size(), 4096),
                    [&](const tbb::blocked_range<std::size_t>& range) {
                      std::vector<std::size_t> nn(k);
                      std::vector<float> d2(k);
                      for (std::size_t i = range.begin(); i != range.end(); ++i) {
                        const auto q = in[i].getVector3fMap();
                        if (!q.allFinite()) continue;
                        const std::size_t found = index.nearestK(q, k, nn.data(), d2.data());
                        if (found < 2) continue;
                        double sum = 0;
                        for (std::size_t j = 1; j < found; ++j)
                          sum += std::sqrt(static_cast<double>(d2[j]));
                        mean_distance[i] = static_cast<float>(sum / static_cast<double>(found - 1));
                      }
                    });
  double sum = 0, sq_sum = 0;
  std::size_t valid = 0;
  for (const float d : mean_distance) {
    if (d < 0) continue;
    sum += d;
    sq_sum += static_cast<double>(d) * d;
    ++valid;
  }
  auto out = std::make_shared<Cloud>();
  if (valid < 2) return out;
  const double mean = sum / static_cast<double>(valid);
  const double variance =
      (sq_sum - sum * sum / static_cast<double>(valid)) / static_cast<double>(valid - 1);
  const double threshold = mean + config.stddev_mult * std::sqrt(std::max(variance, 0.0));
  out->reserve(valid);
  for (std::size_t i = 0; i < in.size(); ++i)
    if (mean_distance[i] >= 0 && mean_distance[i] <= threshold) out->push_back(in[i]);
  return out;
}

}  // namespace binpick
