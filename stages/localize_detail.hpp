#pragma once
/// \file localize_detail.hpp
/// Internal to the localization's own files (localize.cpp, region_search.cpp, polish.cpp,
/// rank.cpp): the helpers they share, inline. Not for other layers; nothing here is part of the
/// localization's interface.

#include <algorithm>
#include <chrono>
#include <cstddef>
#include <string>
#include <utility>
#include <vector>

#include "stages/localize.hpp"

namespace binpick::localize_detail {

using Clock = std::chrono::steady_clock;

/// Accumulates wall time per stage name, in first-seen order.
class Timings {
 public:
  template <class F>
  auto run(const char* stage, F&& f) {
    const auto t0 = Clock::now();
    auto result = f();
    add(stage, std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
    return result;
  }
  void add(const std::string& stage, double ms) {
    for (auto& t : list_)
      if (t.stage == stage) {
        t.ms += ms;
        return;
      }
    list_.push_back({stage, ms});
  }
  std::vector<StageTiming> take() { return std::move(list_); }

 private:
  std::vector<StageTiming> list_;
};

/// Copies the refined pose and its verification into `d`.
inline void setRefined(Detection& d, const IcpResult& icp, const Verification& ver) {
  d.T_cam_obj = icp.T;
  d.T_icp = icp.T_icp;
  d.score = ver.score;
  d.inlier_fraction = ver.inlier_fraction;
  d.coverage = ver.coverage;
  d.rmse_mm = ver.rmse_mm;
  d.supported = ver.supported;
  d.violated = ver.violated;
  d.occluded = ver.occluded;
  d.judged = ver.judged;
  d.accepted = ver.accepted && icp.converged;
  d.refined = icp.converged;
  d.verified = d.accepted;
  d.reason = icp.converged ? ver.reason : icp.reason.empty() ? "ICP did not converge" : icp.reason;
}

/// Verification at the coarse ICP distance, with twice its depth tolerance and no silhouette
/// test: the check before ICP, and the rivals' support. Only its counts are read.
inline VerifyConfig coarseVerifyConfig(const LocalizeConfig& config) {
  VerifyConfig coarse = config.verify;
  coarse.inlier_mm = config.icp.coarse_distance_mm;
  coarse.depth_tolerance_mm =
      std::max(coarse.depth_tolerance_mm, 2.0 * config.icp.coarse_distance_mm);
  coarse.max_edge_continued = 1.0;
  return coarse;
}

/// The fraction of the model's verification points, posed at T_b, that lie more than `depth`
/// inside the part posed at T_a. Inside: below the nearest surface point of A, against its
/// outward normal. A point more than half the diameter from A's centre, or with no surface
/// point of A within 4 depth + 2 mm, counts as outside: the test sees the overlap near A's
/// surface, where two crossing surfaces put it (the bracket's 8 mm walls hold no point deeper
/// than 4 mm).
inline double insideFraction(const Model& model, const Eigen::Isometry3d& T_a,
                             const Eigen::Isometry3d& T_b, double depth) {
  const Cloud& points = *model.verify_points;
  if (points.empty() || !model.normals) return 0;
  const Eigen::Isometry3d T_ab = T_a.inverse() * T_b;  // B's model frame into A's
  const double reach = 0.5 * model.diameter;
  const double search = 4.0 * depth + 2.0;
  std::size_t inside = 0;
  for (const auto& p : points) {
    const Eigen::Vector3d q = T_ab * p.getVector3fMap().cast<double>();
    if ((q - model.centroid).squaredNorm() > reach * reach) continue;
    std::size_t j = 0;
    double d2 = 0;
    if (!model.nearest.nearestWithin(q, search * search, j, d2)) continue;
    const Eigen::Vector3d s = (*model.points)[j].getVector3fMap().cast<double>();
    const Eigen::Vector3d n = (*model.normals)[j].getNormalVector3fMap().cast<double>();
    if ((q - s).dot(n) < -depth) ++inside;
  }
  return static_cast<double>(inside) / static_cast<double>(points.size());
}

/// How far two posed parts overlap: the larger of the fractions of each inside the other
/// (insideFraction both ways), 0 when their centres are more than a diameter apart. The
/// ranking's interpenetration test, and the polish's test of a rival that would crowd another
/// accepted part.
inline double overlapFraction(const Model& model, const Eigen::Isometry3d& T_a,
                              const Eigen::Isometry3d& T_b, double depth) {
  if ((T_a * model.centroid - T_b * model.centroid).norm() > model.diameter) return 0;
  return std::max(insideFraction(model, T_a, T_b, depth), insideFraction(model, T_b, T_a, depth));
}

}  // namespace binpick::localize_detail
