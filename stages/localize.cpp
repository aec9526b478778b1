#include "stages/localize.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>

namespace binpick {

namespace {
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
  void add(const char* stage, double ms) {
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

std::size_t finiteCount(const Cloud& c) {
  return static_cast<std::size_t>(
      std::count_if(c.begin(), c.end(), [](const Point& p) { return pcl::isFinite(p); }));
}
}  // namespace

double LocalizeResult::total_ms() const {
  double s = 0;
  for (const auto& t : timings) s += t.ms;
  return s;
}

void rankDetections(std::vector<Detection>& accepted, std::vector<Detection>& rejected,
                    const Model& model, const RankConfig& config) {
  std::stable_sort(accepted.begin(), accepted.end(),
                   [](const Detection& a, const Detection& b) { return a.score > b.score; });
  std::vector<Detection> kept;
  std::vector<bool> ambiguous;
  const double merge = config.merge_fraction * model.diameter;
  for (auto& d : accepted) {
    const Eigen::Vector3d c = d.T_cam_obj * model.centroid;
    int same = -1;
    for (std::size_t k = 0; k < kept.size() && same < 0; ++k)
      if ((kept[k].T_cam_obj * model.centroid - c).norm() < merge) same = static_cast<int>(k);
    if (same >= 0) {
      const auto& best = kept[static_cast<std::size_t>(same)];
      if (d.score >= config.ambiguity_ratio * best.score &&
          poseError(model, best.T_cam_obj, d.T_cam_obj).second > config.ambiguity_deg * 3.14159265358979323846 / 180.0)
        ambiguous[static_cast<std::size_t>(same)] = true;
      d.accepted = false;
      d.reason = "duplicate of a better detection";
      rejected.push_back(d);
    } else {
      kept.push_back(d);
      ambiguous.push_back(false);
    }
  }
  accepted.clear();
  for (std::size_t k = 0; k < kept.size(); ++k) {
    if (ambiguous[k]) {
      kept[k].accepted = false;
      kept[k].reason = "ambiguous: a rival pose on the same part scores nearly as well";
      rejected.push_back(kept[k]);
    } else if (static_cast<int>(accepted.size()) >= config.max_detections) {
      kept[k].accepted = false;
      kept[k].reason = "beyond max_detections";
      rejected.push_back(kept[k]);
    } else {
      accepted.push_back(kept[k]);
    }
  }
}

LocalizeResult localize(const CloudConstPtr& scene, const Model& model,
                        const LocalizeConfig& config, std::optional<Intrinsics> intrinsics) {
  LocalizeResult r;
  Timings timings;
  if (!scene || scene->empty()) {
    r.reason = "scene is empty";
    return r;
  }
  r.input_points = finiteCount(*scene);
  if (r.input_points == 0) {
    r.reason = "scene has no finite points";
    return r;
  }
  const bool ppf = config.matcher.method == "ppf";
  if (ppf ? !model.ppf : (!model.index || model.features.size() == 0)) {
    r.reason = ppf ? "model has no point pair table (prepare it with matcher.method: ppf)"
                   : "model has no descriptors";
    return r;
  }

  auto cropped = timings.run("crop_box", [&] { return cropBox(*scene, config.crop_box); });
  auto reduced = timings.run("voxel", [&] { return downsampleVoxel(*cropped, config.voxel); });
  auto filtered = timings.run("outliers", [&] { return removeOutliers(*reduced, config.outliers); });
  auto planes = timings.run("plane", [&] { return removePlanes(*filtered, config.plane); });
  auto clusters = timings.run("clusters", [&] { return clusterEuclidean(*planes.cloud, config.clusters); });
  r.preprocessed_points = planes.cloud->size();
  r.clusters = clusters.size();
  if (filtered->empty()) {
    r.reason = "no points left after crop box and outlier removal";
    r.timings = timings.take();
    return r;
  }
  if (clusters.empty()) {
    r.reason = "no cluster of at least " + std::to_string(config.clusters.min_points) + " points";
    r.timings = timings.take();
    return r;
  }
  const SceneView view = timings.run("scene_view", [&] {
    return makeSceneView(scene, filtered, intrinsics, planes.planes);
  });

  std::vector<Detection> accepted, rejected;
  for (std::size_t ci = 0; ci < clusters.size(); ++ci) {
    const auto& cluster = clusters[ci];
    auto normals = timings.run("normals", [&] { return estimateNormals(*cluster, config.normals); });
    std::vector<Hypothesis> hypotheses;
    if (ppf) {
      hypotheses = timings.run("ppf", [&] { return matchPpf(*model.ppf, *cluster, *normals, config.ppf); });
    } else {
      auto keypoints = timings.run("keypoints", [&] { return sampleKeypoints(*cluster, config.scene_keypoints); });
      auto features = timings.run("shot", [&] { return describeShot(keypoints, cluster, normals, config.shot); });
      auto matches = timings.run("match", [&] { return matchDescriptors(*model.index, features, config.match); });
      hypotheses = timings.run("hough", [&] { return houghVote(model.features, features, matches, config.hough); });
      r.scene_keypoints += features.size();
      r.matches += matches.size();
    }
    r.hypotheses += hypotheses.size();
    const ScenePatch patch =
        hypotheses.empty() ? ScenePatch{} : timings.run("icp", [&] { return makeScenePatch(cluster); });
    // Cheap rejection first: a hypothesis far from the surface never reaches ICP.
    VerifyConfig coarse = config.verify;
    coarse.inlier_mm = config.icp.coarse_distance_mm;
    coarse.depth_tolerance_mm = std::max(coarse.depth_tolerance_mm, 2.0 * config.icp.coarse_distance_mm);
    for (const auto& h : hypotheses) {
      if (config.verify.precheck_inlier_fraction > 0) {
        const auto pre = timings.run("verify", [&] { return verifyHypothesis(model, h.T_init, view, coarse); });
        if (pre.inlier_fraction < config.verify.precheck_inlier_fraction) {
          Detection d;
          d.T_cam_obj = d.T_init = h.T_init;
          d.correspondences = h.votes;
          d.cluster = static_cast<int>(ci);
          d.inlier_fraction = pre.inlier_fraction;
          d.reason = "coarse check before ICP: inlier fraction " + std::to_string(pre.inlier_fraction);
          rejected.push_back(d);
          continue;
        }
      }
      auto icp = timings.run("icp", [&] { return refineIcp(model, patch, h.T_init, config.icp); });
      auto ver = timings.run("verify", [&] { return verifyHypothesis(model, icp.T, view, config.verify); });
      Detection d;
      d.T_cam_obj = icp.T;
      d.T_init = h.T_init;
      d.T_icp = icp.T_icp;
      d.score = ver.score;
      d.inlier_fraction = ver.inlier_fraction;
      d.coverage = ver.coverage;
      d.rmse_mm = ver.rmse_mm;
      d.correspondences = h.votes;
      d.supported = ver.supported;
      d.violated = ver.violated;
      d.occluded = ver.occluded;
      d.judged = ver.judged;
      d.cluster = static_cast<int>(ci);
      d.accepted = ver.accepted && icp.converged;
      d.reason = icp.converged ? ver.reason : "ICP did not converge";
      (d.accepted ? accepted : rejected).push_back(d);
    }
  }
  const auto t0 = Clock::now();
  rankDetections(accepted, rejected, model, config.rank);
  timings.add("rank", std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
  r.detections = std::move(accepted);
  r.rejected = std::move(rejected);
  if (r.detections.empty())
    r.reason = r.hypotheses ? "no hypothesis passed verification" : "no hypothesis from Hough voting";
  r.timings = timings.take();
  return r;
}

}  // namespace binpick
