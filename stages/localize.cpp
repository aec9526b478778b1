#include "stages/localize.hpp"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>

#include "binpick/pose.hpp"
#include "stages/point_index.hpp"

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
void setRefined(Detection& d, const IcpResult& icp, const Verification& ver) {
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

namespace {
/// The fraction of the model's verification points, posed at T_b, that lie more than `depth`
/// inside the part posed at T_a. Inside: below the nearest surface point of A, against its
/// outward normal. A point more than half the diameter from A's centre, or with no surface
/// point of A within 4 depth + 2 mm, counts as outside: the test sees the overlap near A's
/// surface, where two crossing surfaces put it (the bracket's 8 mm walls hold no point deeper
/// than 4 mm).
double insideFraction(const Model& model, const Eigen::Isometry3d& T_a,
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
/// (insideFraction both ways), 0 when their centres are more than a diameter apart.
double overlapFraction(const Model& model, const Eigen::Isometry3d& T_a,
                       const Eigen::Isometry3d& T_b, double depth) {
  if ((T_a * model.centroid - T_b * model.centroid).norm() > model.diameter) return 0;
  return std::max(insideFraction(model, T_a, T_b, depth), insideFraction(model, T_b, T_a, depth));
}
}  // namespace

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
          poseError(model, best.T_cam_obj, d.T_cam_obj).second > deg2rad(config.ambiguity_deg))
        ambiguous[static_cast<std::size_t>(same)] = true;
      d.accepted = false;
      d.reason = "duplicate of a better detection";
      rejected.push_back(d);
    } else {
      kept.push_back(d);
      ambiguous.push_back(false);
    }
  }
  // Rigid parts do not overlap: of two that would, at least one pose is wrong.
  std::vector<std::string> conflict(kept.size());
  if (config.max_interpenetration < 1.0)
    for (std::size_t j = 1; j < kept.size(); ++j)
      for (std::size_t i = 0; i < j; ++i) {
        if (ambiguous[i] || !conflict[i].empty()) continue;
        const double overlap = overlapFraction(model, kept[i].T_cam_obj, kept[j].T_cam_obj,
                                               config.interpenetration_mm);
        if (overlap <= config.max_interpenetration) continue;
        char why[160];
        std::snprintf(why, sizeof why, "would overlap %s detection (%.0f %% of a surface inside)",
                      kept[j].score >= config.ambiguity_ratio * kept[i].score
                          ? "another, nearly as good,"
                          : "a better",
                      100.0 * overlap);
        conflict[j] = why;
        if (kept[j].score >= config.ambiguity_ratio * kept[i].score) conflict[i] = why;
        break;
      }
  accepted.clear();
  for (std::size_t k = 0; k < kept.size(); ++k) {
    if (!conflict[k].empty()) {
      kept[k].accepted = false;
      kept[k].reason = conflict[k];
      rejected.push_back(kept[k]);
    } else if (ambiguous[k]) {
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

PreparedScene prepareScene(const CloudConstPtr& scene, const LocalizeConfig& config,
                           std::optional<Intrinsics> intrinsics) {
  PreparedScene p;
  Timings timings;
  if (!scene || scene->empty()) {
    p.reason = "scene is empty";
    return p;
  }
  if (scene->isOrganized() &&
      scene->size() != static_cast<std::size_t>(scene->width) * scene->height) {
    p.reason = "scene is a " + std::to_string(scene->width) + "x" + std::to_string(scene->height) +
               " grid but holds " + std::to_string(scene->size()) + " points (truncated?)";
    return p;
  }
  p.input_points = finiteCount(*scene);
  if (p.input_points == 0) {
    p.reason = "scene has no finite points";
    return p;
  }
  const CloudConstPtr sampled = timings.run("subsample", [&] { return subsampleGrid(scene, config.subsample); });
  // A camera's grid stays a grid through the crop (NaN outside) unless the voxel filter follows:
  // the outlier filter then searches pixel windows, not a k-d tree over every point.
  const bool keep_grid = sampled->isOrganized() && !(config.voxel.leaf_mm > 0);
  auto cropped =
      timings.run("crop_box", [&] { return cropBox(*sampled, config.crop_box, keep_grid); });
  auto reduced = timings.run("voxel", [&] { return downsampleVoxel(*cropped, config.voxel); });
  // The polish searches the whole scene (icp.polish_on_scene), and its final pass takes back
  // what the filter drops (icp.polish_unfiltered_final).
  const bool polish_scene = config.icp.polish_iterations > 0 && config.icp.polish_on_scene;
  const bool keep_dropped = polish_scene && config.icp.polish_unfiltered_final &&
                            config.icp.final_distance_mm > 0 && config.outliers.enabled;
  Cloud dropped;
  auto filtered = timings.run("outliers", [&] {
    return removeOutliers(*reduced, config.outliers, keep_dropped ? &dropped : nullptr);
  });
  auto planes = timings.run("plane", [&] { return removePlanes(*filtered, config.plane); });
  // The grid's intrinsics (of the subsampled grid, not the camera's): clustering and normals
  // search pixel windows.
  if (keep_grid) p.grid = estimateIntrinsics(*sampled);
  p.clusters = timings.run("clusters", [&] {
    return clusterEuclidean(*planes.cloud, config.clusters, p.grid, nullptr, &p.cluster_indices);
  });
  if (config.matcher.residual_hypotheses > 0 || polish_scene) p.searched = planes.cloud;
  if (keep_dropped)
    p.dropped = timings.run(
        "plane", [&] { return offPlanes(dropped, planes.planes, config.plane.distance_mm); });
  p.preprocessed_points = planes.cloud->size();
  if (filtered->empty()) {
    p.reason = "no points left after crop box and outlier removal";
    p.clusters.clear();
  } else if (p.clusters.empty()) {
    p.reason = "no cluster of at least " + std::to_string(config.clusters.min_points) + " points";
  } else {
    p.view = timings.run("scene_view", [&] { return makeSceneView(scene, filtered, intrinsics, planes.planes); });
  }
  p.timings = timings.take();
  return p;
}

namespace {
/// Verification at the coarse ICP distance, with twice its depth tolerance and no silhouette
/// test: the check before ICP, and the rivals' support. Only its counts are read.
VerifyConfig coarseVerifyConfig(const LocalizeConfig& config) {
  VerifyConfig coarse = config.verify;
  coarse.inlier_mm = config.icp.coarse_distance_mm;
  coarse.depth_tolerance_mm =
      std::max(coarse.depth_tolerance_mm, 2.0 * config.icp.coarse_distance_mm);
  coarse.max_edge_continued = 1.0;
  return coarse;
}

/// Steps 7-13 on one region of the scene (a cluster, or the residual), `ci` its number. With
/// `subset`, the hypotheses come from those points of `cluster` only, and ICP still sees all of
/// it (the residual: a part's points next to a found one are explained, but still its surface).
ClusterSearch searchRegion(const CloudPtr& cluster, const SceneView& view,
                           const std::optional<Intrinsics>& grid, std::size_t ci,
                           const Model& model, const LocalizeConfig& config,
                           const pcl::Indices* subset = nullptr,
                           NormalCloudPtr given_normals = nullptr) {
  ClusterSearch out;
  Timings timings;
  const bool ppf = config.matcher.method == "ppf";
  if (!cluster || cluster->empty() ||
      (ppf ? !model.ppf : (!model.index || model.features.size() == 0)))
    return out;
  const NormalCloudPtr normals =
      given_normals && given_normals->size() == cluster->size()
          ? given_normals
          : timings.run("normals", [&] { return estimateNormals(*cluster, config.normals, grid); });
  out.normals = normals;
  std::vector<Hypothesis> hypotheses;
  if (ppf) {
    // The region's silhouette in the raw scene, for the surface-to-boundary pairs. Only in the
    // residual by default (ppf.boundary_regions): in the clusters their votes also reorder the
    // hypotheses of parts that the surface pairs alone find (bench/RESULTS.md).
    PpfLines boundary;
    const bool boundary_here = config.ppf.boundary_regions == "all" ||
                               (subset && config.ppf.boundary_regions == "residual");
    if (boundary_here && config.ppf.boundary_weight > 0 && !model.ppf->edge_entries.empty() &&
        view.organized && view.intrinsics)
      boundary = timings.run("boundary", [&] {
        return sceneBoundary(subset ? Cloud(*cluster, *subset) : *cluster, *view.organized,
                             *view.intrinsics, model.ppf->distance_step,
                             config.ppf.boundary_jump_mm);
      });
    hypotheses = timings.run("ppf", [&] {
      if (!subset) return matchPpf(*model.ppf, *cluster, *normals, config.ppf, &boundary);
      return matchPpf(*model.ppf, Cloud(*cluster, *subset), NormalCloud(*normals, *subset),
                      config.ppf, &boundary);
    });
  } else {
    auto keypoints = timings.run("keypoints", [&] { return sampleKeypoints(*cluster, config.scene_keypoints); });
    auto features = timings.run("shot", [&] { return describeShot(keypoints, cluster, normals, config.shot); });
    auto matches = timings.run("match", [&] { return matchDescriptors(*model.index, features, config.match); });
    hypotheses = timings.run("hough", [&] { return houghVote(model.features, features, matches, config.hough); });
    out.scene_keypoints = features.size();
    out.matches = matches.size();
  }
  out.hypotheses = hypotheses.size();
  if (!hypotheses.empty()) out.patch = timings.run("icp", [&] { return makeScenePatch(cluster, normals, grid); });
  // The coarse pass searches the region's grid thinned to icp.coarse_scene_spacing_mm.
  std::optional<ScenePatch> coarse_patch;
  if (!hypotheses.empty() && grid && config.icp.coarse_scene_spacing_mm > 0)
    coarse_patch = timings.run("icp", [&] {
      return makeCoarsePatch(out.patch, *grid,
                             coarseStep(*cluster, *grid, config.icp.coarse_scene_spacing_mm));
    });
  // Cheap rejection first: a hypothesis far from the surface or through the bin floor never
  // reaches ICP (checked at the coarse distance, with twice its depth tolerance).
  const VerifyConfig coarse = coarseVerifyConfig(config);
  const double max_penetrating = config.verify.max_penetration * static_cast<double>(model.verify_points->size());
  struct Candidate {
    const Hypothesis* h;
    int supported;
  };
  std::vector<Candidate> candidates;
  for (const auto& h : hypotheses) {
    if (config.verify.precheck_inlier_fraction <= 0) {
      candidates.push_back({&h, 0});
      continue;
    }
    const auto pre = timings.run("verify", [&] { return verifyHypothesis(model, h.T_init, view, coarse); });
    std::string why;
    if (pre.penetrating > max_penetrating)
      why = "coarse check before ICP: through the bin floor (" + std::to_string(pre.penetrating) + " points)";
    else if (pre.inlier_fraction < config.verify.precheck_inlier_fraction)
      why = "coarse check before ICP: inlier fraction " + std::to_string(pre.inlier_fraction);
    if (why.empty()) {
      candidates.push_back({&h, pre.supported});
      continue;
    }
    Detection d;
    d.T_cam_obj = d.T_init = h.T_init;
    d.correspondences = h.votes;
    d.cluster = static_cast<int>(ci);
    d.inlier_fraction = pre.inlier_fraction;
    d.reason = why;
    out.rejected.push_back(d);
  }
  // Best supported first; a part that already has max_icp_per_part refined hypotheses (its
  // duplicates and rivals, enough for the ranking's ambiguity test) gets no more.
  std::stable_sort(candidates.begin(), candidates.end(),
                   [](const Candidate& a, const Candidate& b) { return a.supported > b.supported; });
  const double merge = config.rank.merge_fraction * model.diameter;
  std::vector<std::pair<Eigen::Vector3d, int>> parts;  // accepted centre, hypotheses refined there
  const auto full_part = [&](const Candidate& c) {
    const Eigen::Vector3d centre = c.h->T_init * model.centroid;
    auto part = std::find_if(parts.begin(), parts.end(),
                             [&](const auto& p) { return (p.first - centre).norm() < merge; });
    return config.matcher.max_icp_per_part > 0 && part != parts.end() &&
                   part->second >= config.matcher.max_icp_per_part
               ? part->second
               : 0;
  };
  // The candidates are refined in order, as if one after another, but a batch at a time in
  // parallel: a batch takes the next candidates the cap does not skip now, and its results are
  // then applied in order, where a candidate that an earlier one of the same batch has capped is
  // skipped after all (its refinement wasted, the result the same as the serial one's).
  // A batch runs in two steps. First the coarse ICP pass of each member. Then, in order, a
  // member whose coarse pose lies within icp.settled_mm / settled_deg of a pose this cluster has
  // already refined gets no dense pass, for from there it would end in the same place:
  //  - of a rejected refinement of an earlier batch: rejected (it would be rejected again);
  //  - of an accepted one of an earlier batch: a duplicate of that detection;
  //  - of the coarse pose of an earlier member of its own batch: a duplicate of that member
  //    when its dense pass is accepted, else it gets its own after all.
  // Such a duplicate still counts as a hypothesis refined on the part (matcher.max_icp_per_part)
  // as its dense pass would have. The dense passes run in parallel. Every decision
  // uses earlier batches and earlier members only: the outcome does not depend on the threads.
  struct Refined {
    IcpResult icp;
    Verification ver;
    double icp_ms = 0, verify_ms = 0;
    bool capped = false;  // when the batch began
    int leader = -1;      // the member of this batch whose outcome it shares
    int done = -1;        // the accepted refinement (earlier batch) it duplicates
    std::string settled;  // near a rejected refinement of an earlier batch: how near
  };
  const std::size_t batch_size = 4;
  std::vector<Eigen::Isometry3d> settled;  // where rejected refinements of earlier batches ended
  std::vector<Eigen::Isometry3d> done;     // where accepted ones ended
  const auto ms_since = [](Clock::time_point t) {
    return std::chrono::duration<double, std::milli>(Clock::now() - t).count();
  };
  std::size_t next = 0;
  while (next < candidates.size()) {
    std::vector<std::size_t> batch;
    for (std::size_t k = next; k < candidates.size() && batch.size() < batch_size; ++k)
      if (full_part(candidates[k]) == 0 || k == next) batch.push_back(k);
    const std::size_t batch_end = batch.back() + 1;
    std::vector<Refined> results(batch.size());
    for (std::size_t b = 0; b < batch.size(); ++b)
      results[b].capped = full_part(candidates[batch[b]]) > 0;  // only the first can be
    tbb::parallel_for(std::size_t{0}, batch.size(), [&](std::size_t b) {
      if (results[b].capped) return;
      const auto t0 = Clock::now();
      results[b].icp = coarseIcp(model, coarse_patch ? *coarse_patch : out.patch,
                                 candidates[batch[b]].h->T_init, config.icp, &out.patch, &view);
      results[b].icp_ms = ms_since(t0);
    });
    std::vector<Eigen::Isometry3d> going_poses;
    std::vector<std::size_t> going;
    for (std::size_t b = 0; b < batch.size(); ++b) {
      Refined& r = results[b];
      if (r.capped || !r.icp.reason.empty()) continue;
      std::size_t which = 0;
      if (const auto near = settledNear(model, r.icp.T, settled, config.icp)) {
        r.settled = *near;
      } else if (settledNear(model, r.icp.T, done, config.icp, &which)) {
        r.done = static_cast<int>(which);
      } else if (settledNear(model, r.icp.T, going_poses, config.icp, &which)) {
        r.leader = static_cast<int>(going[which]);
      } else {
        going_poses.push_back(r.icp.T);
        going.push_back(b);
      }
    }
    const auto finish = [&](const std::vector<std::size_t>& members) {
      tbb::parallel_for(std::size_t{0}, members.size(), [&](std::size_t g) {
        Refined& r = results[members[g]];
        const auto t0 = Clock::now();
        r.icp =
            finishIcp(model, out.patch, r.icp, candidates[batch[members[g]]].h->T_init, config.icp);
        const auto t1 = Clock::now();
        r.ver = verifyHypothesis(model, r.icp.T, view, config.verify);
        r.icp_ms += std::chrono::duration<double, std::milli>(t1 - t0).count();
        r.verify_ms = ms_since(t1);
      });
    };
    finish(going);
    // A member whose leader was rejected gets its own dense pass after all: near a verdict's
    // threshold, two starts 1 mm apart can end on either side of it (sharing the rejection lost
    // 2 of 144 parts on 201-220).
    std::vector<std::size_t> again;
    for (std::size_t g = 0; g < batch.size(); ++g) {
      Refined& r = results[g];
      const Refined* l = r.leader < 0 ? nullptr : &results[static_cast<std::size_t>(r.leader)];
      if (!l || (l->icp.converged && l->ver.accepted)) continue;
      r.leader = -1;
      again.push_back(g);
    }
    finish(again);
    std::size_t b = 0;
    for (std::size_t k = next; k < batch_end; ++k) {
      const Candidate& c = candidates[k];
      Detection d;
      d.T_cam_obj = d.T_init = c.h->T_init;
      d.correspondences = c.h->votes;
      d.cluster = static_cast<int>(ci);
      const bool in_batch = b < batch.size() && batch[b] == k;
      const int capped = full_part(c);
      if (capped > 0) {
        d.reason = "not refined: " + std::to_string(capped) + " hypotheses already refined on this part";
        out.rejected.push_back(d);
        b += in_batch;
        continue;
      }
      const Refined& r = results[b++];  // not capped: it was in the batch
      timings.add("icp", r.icp_ms);
      timings.add("verify", r.verify_ms);
      bool duplicate = false;
      if (r.leader >= 0) {  // its leader was accepted
        const Refined& l = results[static_cast<std::size_t>(r.leader)];
        setRefined(d, l.icp, l.ver);
        duplicate = true;
      } else if (r.done >= 0) {
        setRefined(d, r.icp, Verification{});
        duplicate = true;
      } else if (!r.settled.empty()) {
        setRefined(d, r.icp, Verification{});
        d.reason = "after the coarse ICP pass it lies " + r.settled +
                   " from where an earlier hypothesis ended";
      } else {
        setRefined(d, r.icp, r.ver);
        d.coarse_only = !r.icp.converged;
      }
      if (duplicate) {
        d.accepted = d.refined = d.verified = false;
        d.reason =
            "duplicate: after the coarse ICP pass it lies where an accepted detection of this "
            "part began or ended";
      }
      const Eigen::Vector3d refined = d.T_cam_obj * model.centroid;
      auto part = std::find_if(parts.begin(), parts.end(),
                               [&](const auto& p) { return (p.first - refined).norm() < merge; });
      if (part != parts.end()) ++part->second;
      else if (d.accepted) parts.push_back({refined, 1});
      (d.accepted ? out.accepted : out.rejected).push_back(d);
      const bool dense = r.leader < 0 && r.done < 0 && r.settled.empty() && r.icp.converged;
      if (dense) (d.accepted ? done : settled).push_back(r.icp.T);
    }
    next = batch_end;
  }
  out.timings = timings.take();
  return out;
}
}  // namespace

ClusterSearch searchCluster(const PreparedScene& scene, std::size_t ci, const Model& model,
                            const LocalizeConfig& config) {
  if (ci >= scene.clusters.size()) return {};
  return searchRegion(scene.clusters[ci], scene.view, scene.grid, ci, model, config);
}

pcl::Indices unexplainedPoints(const Cloud& scene, const std::vector<Detection>& accepted,
                               const Model& model, double radius_mm) {
  CloudPtr posed(new Cloud);
  const Cloud& surface = model.verify_points ? *model.verify_points : *model.points;
  posed->reserve(accepted.size() * surface.size());
  for (const auto& d : accepted) {
    const Eigen::Affine3f T = d.T_cam_obj.cast<float>();
    for (const auto& p : surface) {
      const Eigen::Vector3f q = T * p.getVector3fMap();
      posed->push_back(Point(q.x(), q.y(), q.z()));
    }
  }
  const PointIndex index(posed);
  const double r2 = radius_mm * radius_mm;
  std::vector<char> keep(scene.size(), 0);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, scene.size(), 4096),
                    [&](const tbb::blocked_range<std::size_t>& range) {
                      std::size_t idx;
                      double d2;
                      for (std::size_t i = range.begin(); i != range.end(); ++i)
                        keep[i] = pcl::isFinite(scene[i]) &&
                                  !index.nearestWithin(scene[i].getVector3fMap().cast<double>(),
                                                       r2, idx, d2);
                    });
  pcl::Indices out;
  out.reserve(static_cast<std::size_t>(std::count(keep.begin(), keep.end(), 1)));
  for (std::size_t i = 0; i < scene.size(); ++i)
    if (keep[i]) out.push_back(static_cast<pcl::index_t>(i));
  return out;
}

NormalCloudPtr searchedNormals(const PreparedScene& scene,
                               const std::vector<ClusterSearch>& searches,
                               const LocalizeConfig& config) {
  const Cloud* all = scene.searched.get();
  if (!all || !config.clusters.enabled || config.normals.k_neighbors > 0 ||
      !(config.normals.radius_mm > 0) ||
      !(static_cast<float>(config.normals.radius_mm * config.normals.radius_mm) <=
        static_cast<float>(config.clusters.tolerance_mm * config.clusters.tolerance_mm)) ||
      scene.cluster_indices.size() != searches.size())
    return nullptr;
  const float nan = std::numeric_limits<float>::quiet_NaN();
  auto out = std::make_shared<NormalCloud>();
  out->resize(all->size(), pcl::Normal(nan, nan, nan, nan));
  std::vector<char> covered(all->size(), 0);
  for (std::size_t c = 0; c < searches.size(); ++c) {
    const pcl::Indices& idx = scene.cluster_indices[c];
    const NormalCloudPtr& n = searches[c].normals;
    if (!n || n->size() != idx.size()) return nullptr;
    for (std::size_t k = 0; k < idx.size(); ++k) {
      const auto i = static_cast<std::size_t>(idx[k]);
      (*out)[i] = (*n)[k];
      covered[i] = 1;
    }
  }
  pcl::Indices rest;
  for (std::size_t i = 0; i < all->size(); ++i)
    if (!covered[i] && pcl::isFinite((*all)[i])) rest.push_back(static_cast<pcl::index_t>(i));
  if (!rest.empty()) {
    const NormalCloudPtr n = estimateNormals(Cloud(*all, rest), config.normals, scene.grid);
    for (std::size_t k = 0; k < rest.size(); ++k)
      (*out)[static_cast<std::size_t>(rest[k])] = (*n)[k];
  }
  return out;
}

LocalizeResult gatherDetections(PreparedScene scene, std::vector<ClusterSearch> searches,
                                const Model& model, const LocalizeConfig& config) {
  LocalizeResult r;
  Timings timings;
  for (const auto& t : scene.timings) timings.add(t.stage, t.ms);
  r.input_points = scene.input_points;
  r.preprocessed_points = scene.preprocessed_points;
  r.clusters = scene.clusters.size();
  r.reason = scene.reason;
  std::vector<Detection> accepted, rejected;
  std::vector<const ScenePatch*> patch_of(scene.clusters.size(), nullptr);
  for (auto& c : searches) {
    for (const auto& t : c.timings) timings.add(t.stage, t.ms);
    r.hypotheses += c.hypotheses;
    r.scene_keypoints += c.scene_keypoints;
    r.matches += c.matches;
    for (auto* list : {&c.accepted, &c.rejected})
      for (const auto& d : *list)
        if (d.cluster >= 0 && static_cast<std::size_t>(d.cluster) < patch_of.size() &&
            c.patch.cloud)
          patch_of[static_cast<std::size_t>(d.cluster)] = &c.patch;
    for (auto& d : c.accepted) accepted.push_back(std::move(d));
    for (auto& d : c.rejected) rejected.push_back(std::move(d));
  }
  // The residual: every point after plane removal that no accepted detection explains, the
  // fragments too small for a cluster included, searched as one region. A part that the
  // clusters split (standing on end: its top and its base do not touch) is whole again here,
  // and the parts already found no longer crowd its point pairs.
  ClusterSearch residual_search;
  if (config.matcher.method == "ppf" && config.matcher.residual_hypotheses > 0 && scene.searched &&
      !scene.clusters.empty()) {
    const auto r0 = Clock::now();
    const pcl::Indices residual =
        unexplainedPoints(*scene.searched, accepted, model, config.matcher.explained_mm);
    timings.add("residual", std::chrono::duration<double, std::milli>(Clock::now() - r0).count());
    if (residual.size() >= static_cast<std::size_t>(std::max(1, config.clusters.min_points))) {
      LocalizeConfig rc = config;
      rc.ppf.max_hypotheses = config.matcher.residual_hypotheses;
      const auto n0 = Clock::now();
      const NormalCloudPtr normals = searchedNormals(scene, searches, config);
      if (normals)
        timings.add("normals",
                    std::chrono::duration<double, std::milli>(Clock::now() - n0).count());
      residual_search = searchRegion(scene.searched, scene.view, scene.grid, scene.clusters.size(),
                                     model, rc, &residual, normals);
      for (const auto& t : residual_search.timings) timings.add(t.stage, t.ms);
      r.hypotheses += residual_search.hypotheses;
      patch_of.push_back(&residual_search.patch);
      for (auto& d : residual_search.accepted) accepted.push_back(std::move(d));
      for (auto& d : residual_search.rejected) rejected.push_back(std::move(d));
    }
  }
  const auto t0 = Clock::now();
  rankDetections(accepted, rejected, model, config.rank);
  timings.add("rank", std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
  if (config.icp.polish_iterations > 0) {
    // Near misses: refined hypotheses that failed verification with at least
    // rescue_inlier_fraction, on parts with no verified detection (accepted, or rejected by the
    // ranking: ambiguous, overlapping or merged); the best of each part.
    std::vector<std::size_t> rescue;  // into `rejected`
    if (config.icp.rescue_inlier_fraction > 0) {
      const double merge = config.rank.merge_fraction * model.diameter;
      std::vector<Eigen::Vector3d> taken;
      for (const auto& d : accepted) taken.push_back(d.T_cam_obj * model.centroid);
      std::vector<std::size_t> near_misses;
      for (std::size_t k = 0; k < rejected.size(); ++k) {
        const Detection& d = rejected[k];
        if (d.verified)
          taken.push_back(d.T_cam_obj * model.centroid);
        else if (d.refined && d.inlier_fraction >= config.icp.rescue_inlier_fraction)
          near_misses.push_back(k);
      }
      std::stable_sort(near_misses.begin(), near_misses.end(), [&](std::size_t a, std::size_t b) {
        return rejected[a].inlier_fraction > rejected[b].inlier_fraction;
      });
      for (const std::size_t k : near_misses) {
        const Eigen::Vector3d c = rejected[k].T_cam_obj * model.centroid;
        if (std::any_of(taken.begin(), taken.end(),
                        [&](const Eigen::Vector3d& t) { return (t - c).norm() < merge; }))
          continue;
        rescue.push_back(k);
        taken.push_back(c);
      }
    }
    // Per entry of `rescue`: what it rivals, -1 for none: an accepted detection (its index), or
    // a near miss (the number of accepted detections plus its index in `rescue`).
    std::vector<int> rival_of;
    // Rivals: a pose flipped onto one face of a part can pass verification while the part's
    // true pose failed short of the polish: refined and rejected, or stopped after the coarse
    // pass. The best rivals of each accepted detection, and of each near miss (which the polish
    // can make pass), are polished too; the ranking keeps the better. A refined rival competes
    // with its coverage, or with its support at the coarse pass's distance against the
    // detection's at the same; one stopped after the coarse pass with that support.
    if (config.icp.rival_coverage_ratio > 0) {
      const auto v0 = Clock::now();
      const double merge = config.rank.merge_fraction * model.diameter;
      const double turned = deg2rad(config.rank.ambiguity_deg);
      const VerifyConfig loose = coarseVerifyConfig(config);  // as the check before ICP
      // (A near miss is no rival of itself: it is not turned from its own pose.)
      const auto rivals_a = [&](const Detection& a, const Detection& d) {
        return !d.verified && (d.refined || d.coarse_only) &&
               (d.T_cam_obj * model.centroid - a.T_cam_obj * model.centroid).norm() < merge &&
               poseError(model, a.T_cam_obj, d.T_cam_obj).second > turned;
      };
      // Of each accepted detection (and each near miss: the polish can make a flipped pose pass
      // as well): the best refined rival by coverage, the best refined one by support at the
      // coarse distance (a refinement that ended a little off covers little, but its support
      // there is the part's), and the best stopped after the coarse pass by that support
      // (coverage and support do not compare).
      const std::size_t near_misses = config.icp.near_miss_rivals ? rescue.size() : 0;
      const std::size_t targets = accepted.size() + near_misses;
      std::vector<std::array<std::size_t, 3>> rivals(
          targets, {rejected.size(), rejected.size(), rejected.size()});
      tbb::parallel_for(std::size_t{0}, targets, [&](std::size_t i) {
        const Detection& a =
            i < accepted.size() ? accepted[i] : rejected[rescue[i - accepted.size()]];
        std::size_t& refined = rivals[i][0];
        for (std::size_t k = 0; k < rejected.size(); ++k) {
          const Detection& d = rejected[k];
          if (d.refined && rivals_a(a, d) &&
              d.coverage >= config.icp.rival_coverage_ratio * a.coverage &&
              (refined == rejected.size() || d.coverage > rejected[refined].coverage))
            refined = k;
        }
        std::size_t& coarse = rivals[i][1];
        std::size_t& supported = rivals[i][2];
        int a_support = -1, best_support = 0, best_refined_support = 0;
        for (std::size_t k = 0; k < rejected.size(); ++k) {
          const Detection& d = rejected[k];
          if (!rivals_a(a, d)) continue;  // refined or stopped after the coarse pass
          if (a_support < 0)
            a_support = verifyHypothesis(model, a.T_cam_obj, scene.view, loose).supported;
          const int support = verifyHypothesis(model, d.T_cam_obj, scene.view, loose).supported;
          if (support < config.icp.rival_coverage_ratio * a_support) continue;
          if (d.coarse_only && support > best_support) {
            coarse = k;
            best_support = support;
          } else if (d.refined && support > best_refined_support) {
            supported = k;
            best_refined_support = support;
          }
        }
      });
      rival_of.assign(rescue.size(), -1);
      for (std::size_t i = 0; i < rivals.size(); ++i)
        for (const std::size_t best : rivals[i])
          if (best < rejected.size() &&
              std::find(rescue.begin(), rescue.end(), best) == rescue.end()) {
            rescue.push_back(best);
            rival_of.push_back(static_cast<int>(i));
          }
      timings.add("rivals", std::chrono::duration<double, std::milli>(Clock::now() - v0).count());
    }
    std::vector<Detection> rescued;
    for (const std::size_t k : rescue) rescued.push_back(rejected[k]);  // none verified yet
    // Each detection is polished on its own: in parallel (the stage's time is its wall time,
    // not a sum).
    const auto p0 = Clock::now();
    // On the whole scene (icp.polish_on_scene): the residual search's patch when it had one,
    // else one with the normals the searches computed.
    ScenePatch whole;
    if (config.icp.polish_on_scene && scene.searched && !scene.searched->empty() &&
        !(accepted.empty() && rescue.empty())) {
      if (residual_search.patch.cloud == scene.searched) {
        whole = residual_search.patch;
      } else {
        NormalCloudPtr normals = residual_search.normals;  // the residual search's, if it ran
        if (!normals || normals->size() != scene.searched->size())
          normals = searchedNormals(scene, searches, config);
        if (!normals) {
          const auto n0 = Clock::now();
          normals = estimateNormals(*scene.searched, config.normals, scene.grid);
          timings.add("normals",
                      std::chrono::duration<double, std::milli>(Clock::now() - n0).count());
        }
        whole = makeScenePatch(scene.searched, normals, scene.grid);
      }
      if (scene.dropped && !scene.dropped->empty()) {
        auto surface = std::make_shared<Cloud>(*scene.searched);
        *surface += *scene.dropped;
        whole.surface = surface;
      }
    }
    const std::size_t n_accepted = accepted.size();
    std::vector<Verification> failed(rescued.size());  // of a rescue the polish did not pass
    std::vector<std::optional<Eigen::Isometry3d>> failed_pose(rescued.size());  // ... its pose
    tbb::parallel_for(std::size_t{0}, n_accepted + rescued.size(), [&](std::size_t k) {
      Detection& d = k < n_accepted ? accepted[k] : rescued[k - n_accepted];
      const ScenePatch* patch =
          whole.cloud ? &whole : patch_of[static_cast<std::size_t>(d.cluster)];
      if (!patch) return;
      auto icp = polishIcp(model, *patch, d.T_cam_obj, config.icp);
      const auto ver = verifyHypothesis(model, icp.T, scene.view, config.verify);
      if (!icp.converged || !ver.accepted) {  // keep the pose that passed
        if (k >= n_accepted && icp.converged) {
          failed[k - n_accepted] = ver;
          failed_pose[k - n_accepted] = icp.T;
        }
        return;
      }
      icp.T_icp = icp.T * d.T_init.inverse();       // eq. 18 from the hypothesis
      setRefined(d, icp, ver);
    });
    timings.add("polish", std::chrono::duration<double, std::milli>(Clock::now() - p0).count());
    // A rival that still fails, but comes within icp.rival_inlier_fraction of passing and
    // covers more of the scene than the detection it rivals, leaves that part ambiguous.
    std::vector<std::string> vetoed(n_accepted);
    std::vector<std::string> vetoed_rescue(rescued.size());
    const auto crowds = [&](std::size_t k, std::size_t target) {
      if (!(config.rank.max_interpenetration < 1.0) || !failed_pose[k]) return false;
      const Eigen::Isometry3d& T = *failed_pose[k];
      for (std::size_t o = 0; o < n_accepted; ++o)
        if (o != target && vetoed[o].empty() &&
            overlapFraction(model, T, accepted[o].T_cam_obj, config.rank.interpenetration_mm) >
                config.rank.max_interpenetration)
          return true;
      return false;
    };
    for (std::size_t k = 0; k < rival_of.size() && k < rescued.size(); ++k) {
      if (rival_of[k] < 0 || rescued[k].verified) continue;
      const Verification& v = failed[k];
      const auto i = static_cast<std::size_t>(rival_of[k]);
      // The rival of a near miss (its index past the accepted ones): the near miss, rescued
      // by the polish, is what it would leave ambiguous.
      const Detection& target = i < n_accepted ? accepted[i] : rescued[i - n_accepted];
      if (v.judged == 0 || v.inlier_fraction < config.icp.rival_inlier_fraction ||
          !(v.coverage > target.coverage))
        continue;
      if (i >= n_accepted && !target.verified) continue;  // nothing passed that it could veto
      // A rival that would overlap another accepted part is no pose of this one: rigid parts
      // do not interpenetrate (rank.max_interpenetration).
      if (crowds(k, i)) continue;
      char why[200];
      std::snprintf(why, sizeof why,
                    "ambiguous: a rival pose on the same part covers more of the scene (%.3f > "
                    "%.3f) at inlier fraction %.3f",
                    v.coverage, target.coverage, v.inlier_fraction);
      (i < n_accepted ? vetoed[i] : vetoed_rescue[i - n_accepted]) = why;
    }
    std::vector<std::size_t> gone;  // rescued: out of `rejected`
    for (std::size_t k = 0; k < rescued.size(); ++k) {
      if (!vetoed_rescue[k].empty()) {  // polished and verified, but ambiguous
        Detection& d = rejected[rescue[k]];
        d = rescued[k];
        d.accepted = false;
        d.reason = vetoed_rescue[k];
        continue;
      }
      if (!rescued[k].verified) continue;  // the polish did not make it pass
      rescued[k].rescued = true;
      accepted.push_back(rescued[k]);
      gone.push_back(rescue[k]);
    }
    std::sort(gone.rbegin(), gone.rend());
    for (const std::size_t k : gone)
      rejected.erase(rejected.begin() + static_cast<std::ptrdiff_t>(k));
    bool any_vetoed = false;
    for (std::size_t i = n_accepted; i-- > 0;) {
      if (vetoed[i].empty()) continue;
      accepted[i].accepted = false;
      accepted[i].reason = vetoed[i];
      rejected.push_back(accepted[i]);
      accepted.erase(accepted.begin() + static_cast<std::ptrdiff_t>(i));
      any_vetoed = true;
    }
    if (!gone.empty() || any_vetoed) {
      // The rescued lie on parts without another detection, but may overlap one.
      rankDetections(accepted, rejected, model, config.rank);
    } else {
      std::stable_sort(accepted.begin(), accepted.end(),
                       [](const Detection& a, const Detection& b) { return a.score > b.score; });
    }
  }
  r.detections = std::move(accepted);
  r.rejected = std::move(rejected);
  if (r.detections.empty() && r.reason.empty())
    r.reason = r.hypotheses ? "no hypothesis passed verification" : "no pose hypothesis";
  r.timings = timings.take();
  return r;
}

LocalizeResult localize(const CloudConstPtr& scene, const Model& model,
                        const LocalizeConfig& config, std::optional<Intrinsics> intrinsics) {
  const auto t0 = Clock::now();
  const bool ppf = config.matcher.method == "ppf";
  if (ppf ? !model.ppf : (!model.index || model.features.size() == 0)) {
    LocalizeResult r;
    r.reason = ppf ? "model has no point pair table (prepare it with matcher.method: ppf)"
                   : "model has no descriptors";
    return r;
  }
  PreparedScene prepared = prepareScene(scene, config, intrinsics);
  // Clusters are independent: searched in parallel in the caller's task arena (one thread per
  // cluster at a time; the OpenMP classes inside run with config.normals.threads). The result
  // does not depend on the schedule: gatherDetections sees them in cluster order.
  std::vector<ClusterSearch> searches(prepared.clusters.size());
  tbb::parallel_for(std::size_t{0}, prepared.clusters.size(), [&](std::size_t ci) {
    searches[ci] = searchCluster(prepared, ci, model, config);
  });
  LocalizeResult r = gatherDetections(std::move(prepared), std::move(searches), model, config);
  r.wall_ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
  return r;
}

}  // namespace binpick
