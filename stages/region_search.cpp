#include "stages/region_search.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "stages/features.hpp"
#include "stages/localize.hpp"
#include "stages/localize_detail.hpp"
#include "stages/matching.hpp"
#include "stages/point_index.hpp"
#include "stages/ppf.hpp"
#include "stages/refine.hpp"

namespace binpick {

using localize_detail::Clock;
using localize_detail::Timings;
using localize_detail::coarseVerifyConfig;
using localize_detail::setRefined;

namespace {
/// A hypothesis that passed the check before ICP, with its support there (0 when unchecked).
struct Candidate {
  const Hypothesis* h;
  int supported;
};

double msSince(Clock::time_point t) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t).count();
}

/// The region's pose hypotheses from its points and `normals` (those of `subset` only when
/// given): point pair features, or keypoints, SHOT, matching and Hough voting, whose keypoint
/// and match counts go to `out`.
std::vector<Hypothesis> regionHypotheses(const CloudPtr& cluster, const NormalCloudPtr& normals,
                                         const SceneView& view, const Model& model,
                                         const LocalizeConfig& config,
                                         const pcl::Indices* subset, Timings& timings,
                                         ClusterSearch& out) {
  const bool ppf = config.matcher.method == "ppf";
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
  return hypotheses;
}

/// Cheap rejection first: a hypothesis far from the surface or through the bin floor never
/// reaches ICP (checked at the coarse distance, with twice its depth tolerance). Returns the
/// hypotheses that pass, in order, with their support there (all of them, unchecked, with
/// verify.precheck_inlier_fraction 0); the others go to `rejected` as detections of region `ci`,
/// with the reason.
std::vector<Candidate> precheckHypotheses(const std::vector<Hypothesis>& hypotheses,
                                          const SceneView& view, std::size_t ci,
                                          const Model& model, const LocalizeConfig& config,
                                          Timings& timings, std::vector<Detection>& rejected) {
  const VerifyConfig coarse = coarseVerifyConfig(config);
  const double max_penetrating = config.verify.max_penetration * static_cast<double>(model.verify_points->size());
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
    rejected.push_back(d);
  }
  return candidates;
}

/// A member of a refinement batch: its coarse pass and, when it gets one, its dense pass and
/// verification, or whose outcome it shares.
struct Refined {
  IcpResult icp;
  Verification ver;
  double icp_ms = 0, verify_ms = 0;
  bool capped = false;  // when the batch began
  int leader = -1;      // the member of this batch whose outcome it shares
  int done = -1;        // the accepted refinement (earlier batch) it duplicates
  std::string settled;  // near a rejected refinement of an earlier batch: how near
};

/// The ICP refinement and verification of a region's candidates, best supported first, into
/// `out`'s detections. A part that already has matcher.max_icp_per_part refined hypotheses
/// (its duplicates and rivals, enough for the ranking's ambiguity test) gets no more.
/// The candidates are refined in order, as if one after another, but a batch at a time in
/// parallel: a batch takes the next candidates the cap does not skip now, and its results are
/// then applied in order, where a candidate that an earlier one of the same batch has capped is
/// skipped after all (its refinement wasted, the result the same as the serial one's).
/// A batch runs in two steps. First the coarse ICP pass of each member. Then, in order, a
/// member whose coarse pose lies within icp.settled_mm / settled_deg of a pose this cluster has
/// already refined gets no dense pass, for from there it would end in the same place:
///  - of a rejected refinement of an earlier batch: rejected (it would be rejected again);
///  - of an accepted one of an earlier batch: a duplicate of that detection;
///  - of the coarse pose of an earlier member of its own batch: a duplicate of that member
///    when its dense pass is accepted, else it gets its own after all.
/// Such a duplicate still counts as a hypothesis refined on the part (matcher.max_icp_per_part)
/// as its dense pass would have. The dense passes run in parallel. Every decision
/// uses earlier batches and earlier members only: the outcome does not depend on the threads.
class Refinement {
 public:
  Refinement(const std::vector<Candidate>& candidates,
             const std::optional<ScenePatch>& coarse_patch, const SceneView& view,
             std::size_t ci, const Model& model, const LocalizeConfig& config, Timings& timings,
             ClusterSearch& out)
      : candidates(candidates),
        coarse_patch(coarse_patch),
        view(view),
        ci(ci),
        model(model),
        config(config),
        timings(timings),
        out(out),
        merge(config.rank.merge_fraction * model.diameter) {}

  /// Refines every candidate, a batch at a time.
  void run() {
    std::size_t next = 0;
    while (next < candidates.size()) {
      const std::vector<std::size_t> batch = nextBatch(next);
      const std::size_t batch_end = batch.back() + 1;
      std::vector<Refined> results = coarsePasses(batch);
      const std::vector<std::size_t> going = settle(results);
      finish(batch, going, results);
      const std::vector<std::size_t> again = unshared(results);
      finish(batch, again, results);
      record(next, batch_end, batch, results);
      next = batch_end;
    }
  }

 private:
  /// The hypotheses already refined on c's part when that reaches matcher.max_icp_per_part,
  /// else 0.
  int fullPart(const Candidate& c) const {
    const Eigen::Vector3d centre = c.h->T_init * model.centroid;
    auto part = std::find_if(parts.begin(), parts.end(),
                             [&](const auto& p) { return (p.first - centre).norm() < merge; });
    return config.matcher.max_icp_per_part > 0 && part != parts.end() &&
                   part->second >= config.matcher.max_icp_per_part
               ? part->second
               : 0;
  }

  /// The batch from candidate `next` on: it, and the following ones the cap does not skip now.
  std::vector<std::size_t> nextBatch(std::size_t next) const {
    const std::size_t batch_size = 4;
    std::vector<std::size_t> batch;
    for (std::size_t k = next; k < candidates.size() && batch.size() < batch_size; ++k)
      if (fullPart(candidates[k]) == 0 || k == next) batch.push_back(k);
    return batch;
  }

  /// The coarse pass of each member of `batch` that the cap does not skip, in parallel.
  std::vector<Refined> coarsePasses(const std::vector<std::size_t>& batch) const {
    std::vector<Refined> results(batch.size());
    for (std::size_t b = 0; b < batch.size(); ++b)
      results[b].capped = fullPart(candidates[batch[b]]) > 0;  // only the first can be
    tbb::parallel_for(std::size_t{0}, batch.size(), [&](std::size_t b) {
      if (results[b].capped) return;
      const auto t0 = Clock::now();
      results[b].icp = coarseIcp(model, coarse_patch ? *coarse_patch : out.patch,
                                 candidates[batch[b]].h->T_init, config.icp, &out.patch, &view);
      results[b].icp_ms = msSince(t0);
    });
    return results;
  }

  /// In order, the members whose coarse pose settled near one already refined (marked in
  /// `results`: settled, done or leader); returns the others, which get their dense pass.
  std::vector<std::size_t> settle(std::vector<Refined>& results) const {
    std::vector<Eigen::Isometry3d> going_poses;
    std::vector<std::size_t> going;
    for (std::size_t b = 0; b < results.size(); ++b) {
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
    return going;
  }

  /// The dense passes and verification of the batch members `members`, in parallel.
  void finish(const std::vector<std::size_t>& batch, const std::vector<std::size_t>& members,
              std::vector<Refined>& results) const {
    tbb::parallel_for(std::size_t{0}, members.size(), [&](std::size_t g) {
      Refined& r = results[members[g]];
      const auto t0 = Clock::now();
      r.icp =
          finishIcp(model, out.patch, r.icp, candidates[batch[members[g]]].h->T_init, config.icp);
      const auto t1 = Clock::now();
      r.ver = verifyHypothesis(model, r.icp.T, view, config.verify);
      r.icp_ms += std::chrono::duration<double, std::milli>(t1 - t0).count();
      r.verify_ms = msSince(t1);
    });
  }

  /// A member whose leader was rejected gets its own dense pass after all: near a verdict's
  /// threshold, two starts 1 mm apart can end on either side of it, so a leader's rejection is
  /// no verdict on its followers. Returns those members, no longer following.
  static std::vector<std::size_t> unshared(std::vector<Refined>& results) {
    std::vector<std::size_t> again;
    for (std::size_t g = 0; g < results.size(); ++g) {
      Refined& r = results[g];
      const Refined* l = r.leader < 0 ? nullptr : &results[static_cast<std::size_t>(r.leader)];
      if (!l || (l->icp.converged && l->ver.accepted)) continue;
      r.leader = -1;
      again.push_back(g);
    }
    return again;
  }

  /// Applies the batch's results in candidate order, candidates next to batch_end: each becomes
  /// a detection of `out` (accepted or rejected), a candidate capped by then is not refined, and
  /// the parts' counts and the poses refined so far are updated.
  void record(std::size_t next, std::size_t batch_end, const std::vector<std::size_t>& batch,
              const std::vector<Refined>& results) {
    std::size_t b = 0;
    for (std::size_t k = next; k < batch_end; ++k) {
      const Candidate& c = candidates[k];
      Detection d;
      d.T_cam_obj = d.T_init = c.h->T_init;
      d.correspondences = c.h->votes;
      d.cluster = static_cast<int>(ci);
      const bool in_batch = b < batch.size() && batch[b] == k;
      const int capped = fullPart(c);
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
  }

  const std::vector<Candidate>& candidates;       // best supported first
  const std::optional<ScenePatch>& coarse_patch;  // the coarse pass's, when thinned
  const SceneView& view;
  std::size_t ci;
  const Model& model;
  const LocalizeConfig& config;
  Timings& timings;
  ClusterSearch& out;  // its patch: the dense passes'
  double merge;
  std::vector<std::pair<Eigen::Vector3d, int>> parts;  // accepted centre, hypotheses refined there
  std::vector<Eigen::Isometry3d> settled;  // where rejected refinements of earlier batches ended
  std::vector<Eigen::Isometry3d> done;     // where accepted ones ended
};
}  // namespace

ClusterSearch searchRegion(const CloudPtr& cluster, const SceneView& view,
                           const std::optional<Intrinsics>& grid, std::size_t ci,
                           const Model& model, const LocalizeConfig& config,
                           const pcl::Indices* subset, NormalCloudPtr given_normals) {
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
  const std::vector<Hypothesis> hypotheses =
      regionHypotheses(cluster, normals, view, model, config, subset, timings, out);
  out.hypotheses = hypotheses.size();
  if (!hypotheses.empty()) out.patch = timings.run("icp", [&] { return makeScenePatch(cluster, normals, grid); });
  // The coarse pass searches the region's grid thinned to icp.coarse_scene_spacing_mm.
  std::optional<ScenePatch> coarse_patch;
  if (!hypotheses.empty() && grid && config.icp.coarse_scene_spacing_mm > 0)
    coarse_patch = timings.run("icp", [&] {
      return makeCoarsePatch(out.patch, *grid,
                             coarseStep(*cluster, *grid, config.icp.coarse_scene_spacing_mm));
    });
  std::vector<Candidate> candidates =
      precheckHypotheses(hypotheses, view, ci, model, config, timings, out.rejected);
  // Best supported first (see Refinement).
  std::stable_sort(candidates.begin(), candidates.end(),
                   [](const Candidate& a, const Candidate& b) { return a.supported > b.supported; });
  Refinement refinement(candidates, coarse_patch, view, ci, model, config, timings, out);
  refinement.run();
  out.timings = timings.take();
  return out;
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

std::optional<ClusterSearch> searchResidual(const PreparedScene& scene,
                                            const std::vector<ClusterSearch>& searches,
                                            const std::vector<Detection>& accepted,
                                            const Model& model, const LocalizeConfig& config,
                                            Timings& timings) {
  if (!(config.matcher.method == "ppf" && config.matcher.residual_hypotheses > 0 &&
        scene.searched && !scene.clusters.empty()))
    return std::nullopt;
  const auto r0 = Clock::now();
  const pcl::Indices residual =
      unexplainedPoints(*scene.searched, accepted, model, config.matcher.explained_mm);
  timings.add("residual", std::chrono::duration<double, std::milli>(Clock::now() - r0).count());
  if (!(residual.size() >= static_cast<std::size_t>(std::max(1, config.clusters.min_points))))
    return std::nullopt;
  LocalizeConfig rc = config;
  rc.ppf.max_hypotheses = config.matcher.residual_hypotheses;
  const auto n0 = Clock::now();
  const NormalCloudPtr normals = searchedNormals(scene, searches, config);
  if (normals)
    timings.add("normals",
                std::chrono::duration<double, std::milli>(Clock::now() - n0).count());
  return searchRegion(scene.searched, scene.view, scene.grid, scene.clusters.size(), model, rc,
                      &residual, normals);
}

}  // namespace binpick
