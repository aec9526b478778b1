#pragma once
/// \file localize.hpp
/// The whole localization (thesis sec. 6.1, steps 3-13) as one call over the stages, plus the
/// ranking step: detections best first, duplicates (two hypotheses on one part) merged.

#include "stages/features.hpp"
#include "stages/matching.hpp"
#include "stages/model.hpp"
#include "stages/preprocess.hpp"
#include "stages/refine.hpp"
#include "stages/verify.hpp"

#include <optional>
#include <string>
#include <vector>

namespace binpick {

/// Optional voxel-grid downsampling after the crop (not in the thesis: 0 disables it).
struct VoxelConfig {
  double leaf_mm = 0.0;
};
template <class V>
void describe(V& v, VoxelConfig& c) {
  v("leaf_mm", c.leaf_mm, "mm", "voxel grid leaf after cropping; 0 keeps every point (thesis)");
}
CloudPtr downsampleVoxel(const Cloud& in, const VoxelConfig& config);

/// Step 14 (ranking): best score first; a detection whose model centre lies within
/// merge_fraction * diameter of a better one is the same part and is merged into it. When a
/// merged rival scores nearly as well with a clearly different rotation (an L seen from the
/// side it shares with its mirror pose, say), the part is ambiguous and rejected: better no
/// pick than a wrong one.
struct RankConfig {
  double merge_fraction = 0.3;
  int max_detections = 50;
  double ambiguity_ratio = 0.8;     ///< a rival pose on the same part scoring this close ...
  double ambiguity_deg = 10.0;      ///< ... and this far off in rotation makes a part ambiguous
  double max_interpenetration = 1.0;  ///< of a detection's surface inside another's; 1: no test
  double interpenetration_mm = 1.5;   ///< inside: deeper than this below the other's surface
};
template <class V>
void describe(V& v, RankConfig& c) {
  v("merge_fraction", c.merge_fraction, "", "duplicates: centres closer than this x diameter");
  v("max_detections", c.max_detections, "", "report at most this many accepted detections");
  v("ambiguity_ratio", c.ambiguity_ratio, "",
    "reject a part when a rival pose on it scores at least this fraction of the best");
  v("ambiguity_deg", c.ambiguity_deg, "deg", "rival poses closer than this in rotation agree");
  v("max_interpenetration", c.max_interpenetration, "",
    "two accepted detections whose parts would overlap, one with more than this fraction of its "
    "surface inside the other (rigid parts cannot): the weaker one is rejected, or both when it "
    "scores at least ambiguity_ratio of the other; 1 disables");
  v("interpenetration_mm", c.interpenetration_mm, "mm",
    "a surface point counts as inside another part when it lies deeper than this below its "
    "surface");
}

/// Which matcher produces the pose hypotheses of a cluster.
struct MatcherConfig {
  std::string method = "shot_hough";  ///< "shot_hough" (thesis) or "ppf" (Drost 2010)
  int max_icp_per_part = 0;           ///< refine at most this many hypotheses per found part (0: all)
  int residual_hypotheses = 0;        ///< ppf: > 0 searches the unexplained points once more
  double explained_mm = 3.0;          ///< a point this close to an accepted pose is explained
};
template <class V>
void describe(V& v, MatcherConfig& c) {
  v("method", c.method, "", "hypotheses from \"shot_hough\" (keypoints, SHOT, Hough) or \"ppf\"");
  v("max_icp_per_part", c.max_icp_per_part, "",
    "ICP at most this many hypotheses near an accepted part, best supported first (0: every hypothesis, thesis)");
  v("residual_hypotheses", c.residual_hypotheses, "",
    "ppf: after the clusters, the points that no accepted detection explains (from every cluster, "
    "and the fragments too small for one) are searched together once more, with at most this many "
    "hypotheses: a part standing on end shows two faces that do not touch, which clusters split; "
    "0: clusters only (thesis)");
  v("explained_mm", c.explained_mm, "mm",
    "a scene point closer than this to the model surface of an accepted detection is explained");
}

/// Every parameter of the localization, one section per stage.
struct LocalizeConfig {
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
};
template <class V>
void describe(V& v, LocalizeConfig& c) {
  v.section("subsample", c.subsample, "before step 3: one pixel per block of a fine organized grid");
  v.section("crop_box", c.crop_box, "step 3: region of interest in the camera frame");
  v.section("voxel", c.voxel, "optional downsampling after the crop");
  v.section("outliers", c.outliers, "step 4: statistical outlier removal");
  v.section("plane", c.plane, "step 5: RANSAC plane removal");
  v.section("clusters", c.clusters, "step 6: Euclidean clustering");
  v.section("normals", c.normals, "step 7: surface normals (model and scene)");
  v.section("model_keypoints", c.model_keypoints, "step 8: keypoints on the model");
  v.section("scene_keypoints", c.scene_keypoints, "step 8: keypoints on each scene cluster");
  v.section("shot", c.shot, "step 9: SHOT descriptors and BOARD frames");
  v.section("match", c.match, "step 10: descriptor matching");
  v.section("hough", c.hough, "step 11: Hough 3D voting");
  v.section("matcher", c.matcher, "steps 8-11 or point pair features");
  v.section("ppf", c.ppf, "point pair features (matcher.method: ppf)");
  v.section("icp", c.icp, "step 12: ICP refinement");
  v.section("verify", c.verify, "step 13: hypothesis verification");
  v.section("rank", c.rank, "step 14: ranking and duplicate merging");
  v.section("model", c.model, "model preparation");
}

struct Detection {
  Eigen::Isometry3d T_cam_obj = Eigen::Isometry3d::Identity();  ///< T (eq. 18), model -> camera
  Eigen::Isometry3d T_init = Eigen::Isometry3d::Identity();     ///< Hough hypothesis
  Eigen::Isometry3d T_icp = Eigen::Isometry3d::Identity();      ///< ICP correction
  double score = 0, inlier_fraction = 0, coverage = 0, rmse_mm = 0;
  int supported = 0, violated = 0, occluded = 0, judged = 0;  ///< verification counts
  int correspondences = 0;   ///< votes of the Hough bin
  int cluster = -1;
  bool accepted = false;
  bool refined = false;      ///< its own ICP converged (not a duplicate of another's result)
  bool verified = false;     ///< ... and passed verification (ranking may still reject it)
  bool rescued = false;      ///< passed only after the polish (a near miss or a rival)
  bool coarse_only = false;  ///< stopped after the coarse ICP pass (T_cam_obj: where it ended)
  std::string reason;        ///< why rejected / merged
};

struct StageTiming {
  std::string stage;
  double ms = 0;
};

struct LocalizeResult {
  std::vector<Detection> detections;   ///< accepted, best first, duplicates merged
  std::vector<Detection> rejected;     ///< failed verification or merged
  std::vector<StageTiming> timings;    ///< in pipeline order, summed over clusters
  std::string reason;                  ///< why there is nothing (empty input, no clusters...)
  std::size_t input_points = 0, preprocessed_points = 0, clusters = 0, hypotheses = 0;
  std::size_t scene_keypoints = 0;   ///< with a finite descriptor, over all clusters
  std::size_t matches = 0;           ///< descriptor correspondences, over all clusters
  double wall_ms = 0;                ///< elapsed, start to end (stages of parallel clusters overlap)
  double total_ms() const;           ///< sum of the stage timings (CPU-side work; >= wall_ms when parallel)
};

/// Steps 3-6 of one scene, shared read-only by the searches of its clusters.
struct PreparedScene {
  std::vector<CloudPtr> clusters;   ///< step 6, each searched on its own
  SceneView view;                   ///< for verification (whole filtered scene)
  CloudPtr searched;                ///< after plane removal (clusters' source): the residual
                                    ///< search and the polish (icp.polish_on_scene)
  CloudPtr dropped;                 ///< what outlier removal dropped, off the removed planes
                                    ///< (icp.polish_unfiltered_final; null when unused)
  std::vector<pcl::Indices> cluster_indices;  ///< each cluster's points in `searched`
  std::optional<Intrinsics> grid;   ///< of the camera grid the points came from (subsampled):
                                    ///< clusters and normals search its pixel windows
  std::vector<StageTiming> timings;
  std::string reason;               ///< non-empty when there is nothing to search
  std::size_t input_points = 0, preprocessed_points = 0;
};
/// Crop, voxel, outliers, planes, clusters and the verification view (and, for the polish,
/// what the outlier filter dropped off the planes: icp.polish_unfiltered_final). Never throws on
/// bad clouds: empty or all-NaN input gives no clusters and a reason.
PreparedScene prepareScene(const CloudConstPtr& scene, const LocalizeConfig& config,
                           std::optional<Intrinsics> intrinsics = std::nullopt);

/// Steps 7-13 on one cluster: normals, hypotheses (SHOT + Hough or PPF), ICP, verification.
/// Independent per cluster: the cell runs the clusters of a frame in parallel.
struct ClusterSearch {
  std::vector<Detection> accepted, rejected;
  ScenePatch patch;                 ///< the cluster's kd-tree, reused by the polish when it
                                    ///< searches the region (icp.polish_on_scene: false)
  NormalCloudPtr normals;           ///< the cluster's normals, reused by the residual search
  std::vector<StageTiming> timings;
  std::size_t hypotheses = 0, scene_keypoints = 0, matches = 0;
};
ClusterSearch searchCluster(const PreparedScene& scene, std::size_t cluster, const Model& model,
                            const LocalizeConfig& config);
/// The normals of every point of `scene.searched` (the residual search's region, and the
/// polish's with icp.polish_on_scene) from those the
/// cluster searches computed, the points in no cluster (fragments, parts too large) estimated on
/// their own; nullptr when that would not give the normals of the whole cloud. It does when the
/// normals' neighbourhood (a radius) is no wider than the clusters' tolerance: a point's
/// neighbours then lie in its own cluster, are summed in the same (index) order, and so give
/// the same normal.
NormalCloudPtr searchedNormals(const PreparedScene& scene,
                               const std::vector<ClusterSearch>& searches,
                               const LocalizeConfig& config);

/// The indices of the points of `scene` farther than radius_mm from the model surface
/// (model.verify_points) of every detection in `accepted`: what they leave unexplained, in
/// order. Non-finite points are left out.
pcl::Indices unexplainedPoints(const Cloud& scene, const std::vector<Detection>& accepted,
                               const Model& model, double radius_mm);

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
/// and its rival is kept.
LocalizeResult gatherDetections(PreparedScene scene, std::vector<ClusterSearch> searches,
                                const Model& model, const LocalizeConfig& config);

/// The three above in sequence: localizes every instance of `model` in `scene` (mm, camera
/// frame). Never throws on bad clouds: empty, all-NaN or degenerate input gives an empty result
/// with a reason.
LocalizeResult localize(const CloudConstPtr& scene, const Model& model,
                        const LocalizeConfig& config,
                        std::optional<Intrinsics> intrinsics = std::nullopt);

/// The ranking step alone (sorted, merged), exposed for tests and the cell's pick choice.
void rankDetections(std::vector<Detection>& accepted, std::vector<Detection>& rejected,
                    const Model& model, const RankConfig& config);

}  // namespace binpick
