#include "stages/localize.hpp"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstddef>
#include <functional>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "stages/localize_detail.hpp"
#include "stages/pixel_grid.hpp"
#include "stages/polish.hpp"
#include "stages/rank.hpp"
#include "stages/region_search.hpp"

namespace binpick {

using localize_detail::Clock;
using localize_detail::Timings;

namespace {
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
  // Mixed pixels go first: from the search, and from the view that verifies against the scene.
  const CloudConstPtr clean =
      timings.run("mixed_pixels", [&] { return removeMixedPixels(scene, config.mixed_pixels); });
  const CloudConstPtr sampled = timings.run("subsample", [&] { return subsampleGrid(clean, config.subsample); });
  // A camera's grid stays a grid through the crop (NaN outside) unless the voxel filter follows:
  // the outlier filter then searches pixel windows, not a k-d tree over every point.
  const bool keep_grid = sampled->isOrganized() && !(config.voxel.leaf_mm > 0);
  // A taught bin: its inside is the crop, and its floor is refined instead of found.
  const bool taught = config.bin.model.taught();
  auto cropped = timings.run("crop_box", [&] {
    return taught ? cropToBin(*sampled, config.bin.model, config.crop_box, keep_grid)
                  : cropBox(*sampled, config.crop_box, keep_grid);
  });
  auto reduced = timings.run("voxel", [&] { return downsampleVoxel(*cropped, config.voxel); });
  // The polish searches the whole scene (icp.polish_on_scene), and its final pass takes back
  // what the filter drops (icp.polish_unfiltered_final).
  const bool polish_scene = config.icp.polish_iterations > 0 && config.icp.polish_on_scene;
  const bool keep_dropped = polish_scene && config.icp.polish_unfiltered_final &&
                            config.icp.final_distance_mm > 0 && config.outliers.enabled;
  Cloud dropped;
  auto filtered = timings.run("outliers", [&] {
    return removeOutliers(*reduced, config.outliers, config.mixed_pixels.max_incidence_deg,
                          keep_dropped ? &dropped : nullptr);
  });
  auto planes = timings.run("plane", [&] {
    return taught ? removeBinFloor(*filtered, config.bin, config.plane)
                  : removePlanes(*filtered, config.plane);
  });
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
    p.view = timings.run("scene_view", [&] { return makeSceneView(clean, filtered, intrinsics, planes.planes); });
  }
  p.timings = timings.take();
  return p;
}

ClusterSearch searchCluster(const PreparedScene& scene, std::size_t ci, const Model& model,
                            const LocalizeConfig& config) {
  if (ci >= scene.clusters.size()) return {};
  return searchRegion(scene.clusters[ci], scene.view, scene.grid, ci, model, config);
}

std::vector<ClusterSearch> searchClusters(std::size_t n,
                                          const std::function<ClusterSearch(std::size_t)>& search,
                                          const std::atomic<bool>* cancel) {
  std::vector<ClusterSearch> searches(n);
  tbb::parallel_for(std::size_t{0}, n, [&](std::size_t ci) {
    if (!cancel || !cancel->load()) searches[ci] = search(ci);
  });
  return searches;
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
  // The residual (matcher.residual_hypotheses): the points no accepted detection explains,
  // searched as one more region.
  ClusterSearch residual_search;
  if (std::optional<ClusterSearch> found =
          searchResidual(scene, searches, accepted, model, config, timings)) {
    residual_search = std::move(*found);
    for (const auto& t : residual_search.timings) timings.add(t.stage, t.ms);
    r.hypotheses += residual_search.hypotheses;
    patch_of.push_back(&residual_search.patch);
    for (auto& d : residual_search.accepted) accepted.push_back(std::move(d));
    for (auto& d : residual_search.rejected) rejected.push_back(std::move(d));
  }
  const auto t0 = Clock::now();
  rankDetections(accepted, rejected, model, config.rank);
  timings.add("rank", std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
  if (config.icp.polish_iterations > 0)
    polishDetections(scene, searches, residual_search, patch_of, accepted, rejected, model, config,
                     timings);
  // Each pose reported as its symmetry class's representative: the equivalent pose whose model
  // axes lie closest to the camera's (stages/symmetry.hpp nearestEquivalent), so a symmetric
  // part's pose does not depend on where its search began. T = T_icp * T_init (eq. 18) still.
  if (!model.symmetry.trivial())
    for (auto* list : {&accepted, &rejected})
      for (auto& d : *list) {
        d.T_cam_obj = nearestEquivalent(model.symmetry, d.T_cam_obj);
        d.T_icp = d.T_cam_obj * d.T_init.inverse();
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
  // Clusters are independent: searched in parallel in the caller's task arena (the OpenMP
  // classes inside run with config.normals.threads), handed to gatherDetections in cluster order.
  std::vector<ClusterSearch> searches =
      searchClusters(prepared.clusters.size(),
                     [&](std::size_t ci) { return searchCluster(prepared, ci, model, config); });
  LocalizeResult r = gatherDetections(std::move(prepared), std::move(searches), model, config);
  r.wall_ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
  return r;
}

}  // namespace binpick
