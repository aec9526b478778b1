#include <tbb/parallel_for.h>
#include <tbb/parallel_invoke.h>

#include <algorithm>
#include <cmath>
#include <limits>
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
// A large cloud is split at the median x into two halves whose k-d trees are built at the same
// time (nanoflann builds one tree on one thread). A point searches its own half, and the other
// one too when its k-th distance reaches across the split; the two sorted lists then merge into
// the k nearest of the whole cloud, so the distances are exactly those of one tree over every
// point.
std::vector<float> meanNeighbourDistances(const Cloud& in, std::size_t k, std::size_t split_above) {
  std::vector<float> mean_distance(in.size(), -1.0f);
  if (k < 2) return mean_distance;
  std::vector<float> xs;
  for (const Point& p : in)
    if (pcl::isFinite(p)) xs.push_back(p.x);
  const bool split = xs.size() > split_above && xs.size() >= 2;
  float cut = std::numeric_limits<float>::infinity();  // every point left of it: one tree
  if (split) {
    std::nth_element(xs.begin(), xs.begin() + static_cast<std::ptrdiff_t>(xs.size() / 2), xs.end());
    cut = xs[xs.size() / 2];
  }
  auto left = std::make_shared<Cloud>(), right = std::make_shared<Cloud>();
  left->reserve(split ? xs.size() / 2 + 1 : xs.size());
  right->reserve(split ? xs.size() / 2 + 1 : 0);
  for (const Point& p : in)
    if (pcl::isFinite(p)) (p.x < cut ? left : right)->push_back(p);
  PointIndex left_index, right_index;
  tbb::parallel_invoke([&] { left_index = PointIndex(left); },
                       [&] { right_index = PointIndex(right); });
  tbb::parallel_for(
      tbb::blocked_range<std::size_t>(0, in.size(), 4096),
      [&](const tbb::blocked_range<std::size_t>& range) {
        std::vector<std::size_t> nn(k);
        std::vector<float> own(k), other(k), merged(2 * k);
        for (std::size_t i = range.begin(); i != range.end(); ++i) {
          const Eigen::Vector3f q = in[i].getVector3fMap();
          if (!q.allFinite()) continue;
          const bool is_left = q.x() < cut;
          std::size_t found = (is_left ? left_index : right_index).nearestK(q, k, nn.data(), own.data());
          const float* d2 = own.data();
          const float gap = is_left ? cut - q.x() : q.x() - cut;
          if (split && (found < k || gap * gap <= own[found - 1])) {
            const std::size_t more =
                (is_left ? right_index : left_index).nearestK(q, k, nn.data(), other.data());
            std::merge(own.begin(), own.begin() + static_cast<std::ptrdiff_t>(found), other.begin(),
                       other.begin() + static_cast<std::ptrdiff_t>(more), merged.begin());
            found = std::min(k, found + more);
            d2 = merged.data();
          }
          if (found < 2) continue;
          double sum = 0;
          for (std::size_t j = 1; j < found; ++j) sum += std::sqrt(static_cast<double>(d2[j]));
          mean_distance[i] = static_cast<float>(sum / static_cast<double>(found - 1));
        }
      });
  return mean_distance;
}

CloudPtr removeOutliers(const Cloud& in, const OutlierConfig& config) {
  if (!config.enabled || in.size() <= static_cast<std::size_t>(config.mean_k))
    return std::make_shared<Cloud>(in);
  const auto k = static_cast<std::size_t>(config.mean_k) + 1;  // the query point comes first
  const std::vector<float> mean_distance = meanNeighbourDistances(in, k, 100000);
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
