#pragma once
/// \file localize.hpp
/// The whole localization (thesis sec. 6.1, steps 3-13) as one call over the stages, plus the
/// ranking step: detections best first, duplicates (two hypotheses on one part) merged. Its
/// configuration, and the steps a caller may run one by one (prepareScene, searchCluster or
/// searchClusters, gatherDetections). The result types are in detection.hpp, the region search in
/// region_search.hpp, the ranking in rank.hpp; all three are included here.

#include "stages/bin.hpp"
#include "stages/detection.hpp"
#include "stages/features.hpp"
#include "stages/matching.hpp"
#include "stages/model.hpp"
#include "stages/preprocess.hpp"
#include "stages/rank.hpp"
#include "stages/refine.hpp"
#include "stages/region_search.hpp"
#include "stages/verify.hpp"

#include <atomic>
#include <cstddef>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "core/describe.hpp"

namespace binpick {

/// Optional voxel-grid downsampling after the crop (not in the thesis: 0 disables it).
struct VoxelConfig {
  double leaf_mm = 0.0;
};
template <class V>
void describe(V& v, VoxelConfig& c) {
  BINPICK_KEY(v, c, leaf_mm, "mm", Range{0, 50},
              "voxel grid leaf after cropping; 0 keeps every point (thesis)");
}
CloudPtr downsampleVoxel(const Cloud& in, const VoxelConfig& config);

/// Which matcher produces the pose hypotheses of a cluster.
struct MatcherConfig {
  std::string method = "shot_hough";
  int max_icp_per_part = 0;
  int residual_hypotheses = 0;
  double explained_mm = 3.0;
};
template <class V>
void describe(V& v, MatcherConfig& c) {
  BINPICK_KEY(v, c, method, "", OneOf{"shot_hough", "ppf"},
              "hypotheses from \"shot_hough\" (keypoints, SHOT, Hough) or \"ppf\"");
  BINPICK_KEY(v, c, max_icp_per_part, "", Range{0, 10000},
              "ICP at most this many hypotheses near an accepted part, best supported first (0: "
              "every hypothesis, thesis)");
  BINPICK_KEY(
      v, c, residual_hypotheses, "", Range{0, 10000},
      "ppf: after the clusters, the points that no accepted detection explains (from every "
      "cluster, "
      "and the fragments too small for one) are searched together once more, with at most this "
      "many "
      "hypotheses: a part standing on end shows two faces that do not touch, which clusters split; "
      "0: clusters only (thesis)");
  BINPICK_KEY(
      v, c, explained_mm, "mm", Range{0, 100},
      "a scene point closer than this to the model surface of an accepted detection is explained");
}

/// Every parameter of the localization, one section per stage. The ranges of the stages' keys
/// follow from the parts and scenes (rigid parts of about 10 to 500 mm, 0.3 to 3 m from the
/// camera): lengths from 0.01 mm to a few hundred, fractions 0 to 1, angles 0 to 180 deg (90 for
/// an incidence), counts from what a 2-megapixel frame holds.
struct LocalizeConfig {
  MixedPixelConfig mixed_pixels;
  SubsampleConfig subsample;
  CropBoxConfig crop_box;
  VoxelConfig voxel;
  OutlierConfig outliers;
  PlaneConfig plane;
  ClusterConfig clusters;
  NormalConfig normals;
  KeypointConfig model_keypoints{3.0};
  KeypointConfig scene_keypoints{4.0};
  ShotConfig shot;
  MatchConfig match;
  HoughConfig hough;
  MatcherConfig matcher;
  PpfConfig ppf;
  IcpConfig icp;
  VerifyConfig verify;
  RankConfig rank;
  ModelConfig model;
  BinConfig bin;
};
template <class V>
void describe(V& v, LocalizeConfig& c) {
  BINPICK_SECTION(v, c, mixed_pixels,
                  "before everything: mixed pixels along depth edges (structured light)");
  BINPICK_SECTION(v, c, subsample, "before step 3: one pixel per block of a fine organized grid");
  BINPICK_SECTION(v, c, crop_box, "step 3: region of interest in the camera frame");
  BINPICK_SECTION(v, c, voxel, "optional downsampling after the crop");
  BINPICK_SECTION(v, c, outliers, "step 4: statistical outlier removal");
  BINPICK_SECTION(v, c, plane, "step 5: RANSAC plane removal");
  BINPICK_SECTION(v, c, clusters, "step 6: Euclidean clustering");
  BINPICK_SECTION(v, c, normals, "step 7: surface normals (model and scene)");
  BINPICK_SECTION(v, c, model_keypoints, "step 8: keypoints on the model");
  BINPICK_SECTION(v, c, scene_keypoints, "step 8: keypoints on each scene cluster");
  BINPICK_SECTION(v, c, shot, "step 9: SHOT descriptors and BOARD frames");
  BINPICK_SECTION(v, c, match, "step 10: descriptor matching");
  BINPICK_SECTION(v, c, hough, "step 11: Hough 3D voting");
  BINPICK_SECTION(v, c, matcher, "steps 8-11 or point pair features");
  BINPICK_SECTION(v, c, ppf, "point pair features (matcher.method: ppf)");
  BINPICK_SECTION(v, c, icp, "step 12: ICP refinement");
  BINPICK_SECTION(v, c, verify, "step 13: hypothesis verification");
  BINPICK_SECTION(v, c, rank, "step 14: ranking and duplicate merging");
  BINPICK_SECTION(v, c, model, "model preparation");
  BINPICK_SECTION(v, c, bin,
                  "the bin taught from its empty capture (binpick teach --empty-bin): with it, "
                  "steps 3 and 5 crop to its inside and refine its floor; without, the floor is "
                  "each frame's largest plane");
}

/// Crop, voxel, outliers, planes, clusters and the verification view. With a taught bin
/// (bin.floor.normal given) the crop is cropToBin and the plane removal removeBinFloor
/// (stages/bin.hpp) (and, for the polish,
/// what the outlier filter dropped off the planes: icp.polish_unfiltered_final). Never throws on
/// bad clouds: empty or all-NaN input gives no clusters and a reason.
PreparedScene prepareScene(const CloudConstPtr& scene, const LocalizeConfig& config,
                           std::optional<Intrinsics> intrinsics = std::nullopt);

/// Steps 7-13 on one cluster: normals, hypotheses (SHOT + Hough or PPF), ICP, verification.
/// Independent per cluster: searchClusters runs the clusters of a frame in parallel.
ClusterSearch searchCluster(const PreparedScene& scene, std::size_t cluster, const Model& model,
                            const LocalizeConfig& config);

/// `search(i)` for every cluster i < n, in parallel (tbb::parallel_for) in the caller's task
/// arena; the results in cluster order, whatever the schedule, so what follows does not depend
/// on it. localize() and the cell's search node both run their clusters through it. Once
/// `*cancel` is set, the clusters not yet begun are skipped (their results stay empty). An
/// exception from `search` cancels the clusters not yet begun and reaches the caller.
std::vector<ClusterSearch> searchClusters(std::size_t n,
                                          const std::function<ClusterSearch(std::size_t)>& search,
                                          const std::atomic<bool>* cancel = nullptr);

/// Step 14 and the polish: with matcher.residual_hypotheses, first searches the points the
/// clusters' detections leave unexplained as one more region; then ranks and merges the
/// detections of all regions, refines the accepted ones further (icp.polish_iterations) and
/// re-verifies them. The polish searches `scene.searched` whole (icp.polish_on_scene), its final
/// pass with `scene.dropped` added (icp.polish_unfiltered_final), or else each detection's region.
/// With icp.rescue_inlier_fraction, the best near miss of each part that has no verified detection
/// (refined, failed verification, inlier fraction at least that) is polished and verified too; with
/// icp.rival_coverage_ratio, so is the best rival of each accepted detection (on the same part,
/// turned more than rank.ambiguity_deg, failed verification, covering at least that ratio of the
/// detection's coverage). Those that pass are ranked with the others, so the better of a detection
/// and its rival is kept. The steps: searchResidual (region_search.hpp), rankDetections
/// (rank.hpp), polishDetections (polish.hpp).
LocalizeResult gatherDetections(PreparedScene scene, std::vector<ClusterSearch> searches,
                                const Model& model, const LocalizeConfig& config);

/// The three above in sequence: localizes every instance of `model` in `scene` (mm, camera
/// frame). Never throws on bad clouds: empty, all-NaN or degenerate input gives an empty result
/// with a reason.
LocalizeResult localize(const CloudConstPtr& scene, const Model& model,
                        const LocalizeConfig& config,
                        std::optional<Intrinsics> intrinsics = std::nullopt);

}  // namespace binpick
