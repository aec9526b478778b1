#include <tbb/parallel_for.h>
#include <tbb/parallel_invoke.h>
#include <tbb/parallel_reduce.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "core/pose.hpp"
#include "stages/pixel_grid.hpp"
#include "stages/point_index.hpp"
#include "stages/preprocess.hpp"
#include "stages/verify.hpp"

namespace binpick {

// Statistical outlier removal (Rusu et al. 2008, "Towards 3D point cloud based object maps for
// household environments", sec. 4), with exactly the statistic of PCL's
// StatisticalOutlierRemoval: each point's mean distance to its mean_k nearest neighbours, and a
// point is kept when that mean is at most the average over all points plus stddev_mult sample
// standard deviations. Not PCL's class: its k-d tree queries are far slower than nanoflann's
// on a full camera frame, and its loop is serial; the neighbour searches here run in parallel
// (each point independent, so the result does not depend on the schedule).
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
          std::size_t found =
              (is_left ? left_index : right_index).nearestK(q, k, nn.data(), own.data());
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

namespace {
/// The mean of the first `n` of the ascending squared distances `d2` (their square roots), as
/// the k-d tree path sums them.
float meanOfRoots(const float* d2, std::size_t n) {
  double sum = 0;
  for (std::size_t j = 0; j < n; ++j) sum += std::sqrt(static_cast<double>(d2[j]));
  return static_cast<float>(sum / static_cast<double>(n));
}
/// The `size` smallest squared distances from p offered so far, ascending: insertion into a
/// short sorted array, most offers rejected by one comparison.
class Smallest {
 public:
  explicit Smallest(std::size_t size) : best_(size) {}
  void reset() {
    n_ = 0;
    worst_ = std::numeric_limits<float>::infinity();
  }
  void offer(const Point& p, const Point& q) {
    const float d = PixelGrid::squaredDistance(p, q);  // NaN (no point) fails the test below
    if (!(d < worst_)) return;
    const std::size_t size = best_.size();
    std::size_t j = n_ < size ? n_++ : size - 1;
    for (; j > 0 && best_[j - 1] > d; --j) best_[j] = best_[j - 1];
    best_[j] = d;
    if (n_ == size) worst_ = best_[size - 1];
  }
  std::size_t count() const { return n_; }
  const float* data() const { return best_.data(); }

 private:
  std::vector<float> best_;
  std::size_t n_ = 0;
  float worst_ = std::numeric_limits<float>::infinity();
};
}  // namespace

std::vector<float> meanNeighbourDistancesOnGrid(const Cloud& in, std::size_t k, int max_half,
                                                GridSearchStats* stats) {
  GridSearchStats local;
  GridSearchStats& st = stats ? *stats : local;
  st = GridSearchStats{};
  const auto fallback = [&] {
    for (const Point& p : in) st.points += pcl::isFinite(p) ? 1 : 0;
    st.beyond = st.points;
    return meanNeighbourDistances(in, k, 100000);
  };
  const bool organized =
      in.isOrganized() && in.size() == static_cast<std::size_t>(in.width) * in.height;  // whole
  const std::optional<Intrinsics> K = organized ? estimateIntrinsics(in) : std::nullopt;
  if (k < 2 || !K) return fallback();
  // The worst residual of a point against the pinhole: a neighbour's pixel is within the
  // projected bound plus twice this. Every depth must be positive for the bound to hold.
  const int W = static_cast<int>(in.width);
  const double rounding = tbb::parallel_reduce(
      tbb::blocked_range<std::size_t>(0, in.size(), 16384), 0.0,
      [&](const tbb::blocked_range<std::size_t>& range, double worst) {
        for (std::size_t i = range.begin(); i != range.end(); ++i) {
          const Point& p = in[i];
          if (!pcl::isFinite(p)) continue;
          if (!(p.z > 0)) return std::numeric_limits<double>::infinity();
          const double u = static_cast<double>(i % static_cast<std::size_t>(W));
          const double v = static_cast<double>(i / static_cast<std::size_t>(W));
          worst = std::max({worst, std::abs(K->fx * p.x / p.z + K->cx - u),
                            std::abs(K->fy * p.y / p.z + K->cy - v)});
        }
        return worst;
      },
      [](double a, double b) { return std::max(a, b); });
  if (!(rounding <= 4.0)) return fallback();
  st.on_grid = true;
  st.residual_px = rounding;
  const std::size_t others = k - 1;  // the tree's k counts the point itself
  std::vector<float> mean_distance(in.size(), -1.0f);
  std::vector<std::size_t> beyond;
  std::mutex beyond_mutex;
  std::atomic<std::size_t> finite{0}, grown{0};
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, in.size(), 4096),
                    [&](const tbb::blocked_range<std::size_t>& range) {
                      std::vector<float> d2;
                      std::vector<std::size_t> late;
                      std::size_t n_finite = 0, n_grown = 0;
                      for (std::size_t i = range.begin(); i != range.end(); ++i) {
                        if (!pcl::isFinite(in[i])) continue;
                        ++n_finite;
                        const int rings = nearestKOnOrganized(in, *K, rounding, i, k, max_half, d2);
                        if (rings == 0) {
                          late.push_back(i);
                          continue;
                        }
                        n_grown += rings > 2 ? 1 : 0;
                        if (d2.size() >= 2)  // the first is the point itself (or its double)
                          mean_distance[i] = meanOfRoots(d2.data() + 1, d2.size() - 1);
                      }
                      finite += n_finite;
                      grown += n_grown;
                      if (!late.empty()) {
                        const std::lock_guard<std::mutex> lock(beyond_mutex);
                        beyond.insert(beyond.end(), late.begin(), late.end());
                      }
                    });
  st.points = finite;
  st.grown = grown;
  st.beyond = beyond.size();
  if (!beyond.empty() && beyond.size() <= 100) {
    // A few sparse points (flying pixels, a lone speck): each against every pixel, which costs
    // less than building a k-d tree (a pair compared here is far cheaper than a point's share of
    // building one).
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, beyond.size(), 1),
                      [&](const tbb::blocked_range<std::size_t>& range) {
                        Smallest best(others);
                        for (std::size_t j = range.begin(); j != range.end(); ++j) {
                          const std::size_t i = beyond[j];
                          best.reset();
                          for (std::size_t o = 0; o < in.size(); ++o)
                            if (o != i) best.offer(in[i], in[o]);
                          if (best.count() > 0)
                            mean_distance[i] = meanOfRoots(best.data(), best.count());
                        }
                      });
  } else if (!beyond.empty()) {
    // Many: one k-d tree over every finite point.
    const PointIndex index(CloudConstPtr(std::shared_ptr<const Cloud>(), &in));
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, beyond.size(), 64),
                      [&](const tbb::blocked_range<std::size_t>& range) {
                        std::vector<std::size_t> nn(k);
                        std::vector<float> dist(k);
                        for (std::size_t j = range.begin(); j != range.end(); ++j) {
                          const std::size_t i = beyond[j];
                          const std::size_t found =
                              index.nearestK(in[i].getVector3fMap(), k, nn.data(), dist.data());
                          if (found >= 2)
                            mean_distance[i] = meanOfRoots(dist.data() + 1, found - 1);
                        }
                      });
  }
  return mean_distance;
}

double grazingMeanDistance(std::size_t others, double incidence_deg) {
  // The lattice points (i, j / cos) nearest the origin: |i| and |j| up to `others` hold every one
  // of them (a row alone already has `others` points within others / 2 + 1).
  const double stretch = 1.0 / std::cos(deg2rad(incidence_deg));
  const auto reach = static_cast<long>(others);
  std::vector<double> d;
  for (long i = -reach; i <= reach; ++i)
    for (long j = -reach; j <= reach; ++j)
      if (i != 0 || j != 0)
        d.push_back(std::hypot(static_cast<double>(i), static_cast<double>(j) * stretch));
  const std::size_t n = std::min(others, d.size());
  std::partial_sort(d.begin(), d.begin() + static_cast<std::ptrdiff_t>(n), d.end());
  double sum = 0;
  for (std::size_t j = 0; j < n; ++j) sum += d[j];
  return n > 0 ? sum / static_cast<double>(n) : 0.0;
}

CloudPtr removeOutliers(const Cloud& in, const OutlierConfig& config, double grazing_limit_deg,
                        Cloud* rejected) {
  const bool grazing = config.threshold == "grazing";
  if (grazing && !(grazing_limit_deg > 0 && grazing_limit_deg < 90))
    throw std::invalid_argument(
        "outliers.threshold: grazing needs the camera's grazing limit in "
        "(0, 90) deg, not " +
        std::to_string(grazing_limit_deg));
  std::size_t finite = 0;
  for (const Point& p : in) finite += pcl::isFinite(p) ? 1 : 0;
  const auto finite_points = [&] {
    auto out = std::make_shared<Cloud>();
    out->reserve(finite);
    for (const Point& p : in)
      if (pcl::isFinite(p)) out->push_back(p);
    return out;
  };
  if (!config.enabled || finite <= static_cast<std::size_t>(config.mean_k)) return finite_points();
  const auto k = static_cast<std::size_t>(config.mean_k) + 1;  // the query point comes first
  const std::vector<float> mean_distance = in.isOrganized() ? meanNeighbourDistancesOnGrid(in, k)
                                                            : meanNeighbourDistances(in, k, 100000);
  double sum = 0, sq_sum = 0;
  std::size_t valid = 0;
  for (const float d : mean_distance) {
    if (d < 0) continue;
    sum += d;
    sq_sum += static_cast<double>(d) * d;
    ++valid;
  }
  auto out = std::make_shared<Cloud>();
  if (valid < 2) {  // no statistic: every point goes
    if (rejected)
      for (const Point& p : in)
        if (pcl::isFinite(p)) rejected->push_back(p);
    return out;
  }
  const double mean = sum / static_cast<double>(valid);
  const double variance =
      (sq_sum - sum * sum / static_cast<double>(valid)) / static_cast<double>(valid - 1);
  const double threshold = mean + config.stddev_mult * std::sqrt(std::max(variance, 0.0));
  // threshold: grazing, per point: the grazing surface's mean distance at the point's depth,
  // in the grid's pixel spacing there (z / f of the grid, subsampled and cropped as it is).
  const std::optional<Intrinsics> K =
      grazing && in.isOrganized() ? estimateIntrinsics(in) : std::nullopt;
  const double per_mm_depth =
      K ? grazingMeanDistance(k - 1, grazing_limit_deg) / std::sqrt(K->fx * K->fy) : 0.0;
  const auto limit = [&](std::size_t i) {
    return K ? per_mm_depth * static_cast<double>(in[i].z) : threshold;
  };
  out->reserve(valid);
  for (std::size_t i = 0; i < in.size(); ++i)
    if (mean_distance[i] >= 0 && mean_distance[i] <= limit(i))
      out->push_back(in[i]);
    else if (rejected && pcl::isFinite(in[i]))
      rejected->push_back(in[i]);
  return out;
}

}  // namespace binpick
