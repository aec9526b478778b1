#pragma once
/// \file refine.hpp
/// Step 12: ICP refinement of a hypothesis (Besl & McKay 1992), coarse to fine.

#include <optional>
#include <string>
#include <vector>

#include "stages/model.hpp"
#include "stages/point_index.hpp"
#include "stages/verify.hpp"
#include "core/describe.hpp"

namespace binpick {

struct IcpConfig {
  int max_iterations = 30;
  int fine_iterations = 15;
  double coarse_distance_mm = 5.0;
  double fine_distance_mm = 1.5;
  double final_distance_mm = 1.0;
  double transformation_epsilon = 1e-6;
  double rotation_epsilon_deg = 0.001;
  double max_incidence_deg = 75.0;
  bool dense_fine_pass = true;
  int polish_iterations = 0;
  double rescue_inlier_fraction = 0;
  double rival_coverage_ratio = 0;
  double rival_inlier_fraction = 1;
  bool near_miss_rivals = true;
  bool polish_on_scene = true;
  bool polish_unfiltered_final = true;
  bool axis_sweep = false;
  double visibility_cell_mm = 3.0;
  double visibility_pixel_mm = 0.35;
  double observed_fraction = 0.1;
  double normal_compat_deg = 45.0;
  double coarse_fit_fraction = 0.0;
  double coarse_fit_hidden_mm = 0;
  double coarse_scene_spacing_mm = 0;
  double settled_mm = 1.0;
  double settled_deg = 3.0;
};
template <class V>
void describe(V& v, IcpConfig& c) {
  BINPICK_KEY(v, c, max_iterations, "", Range{1, 10000},
              "ICP iterations of the coarse pass (model subsample)");
  BINPICK_KEY(v, c, fine_iterations, "", Range{1, 10000},
              "ICP iterations of the fine and final passes");
  BINPICK_KEY(v, c, coarse_distance_mm, "mm", Range{0.01, 200},
              "max correspondence distance, first pass");
  BINPICK_KEY(v, c, fine_distance_mm, "mm", Range{0.01, 200},
              "max correspondence distance, second pass");
  BINPICK_KEY(v, c, final_distance_mm, "mm", Range{0, 200},
              "third pass (scene to model, point to plane); 0 skips it");
  BINPICK_KEY(v, c, transformation_epsilon, "mm^2", Range{0, 1},
              "converged when the squared translation step is below this ...");
  BINPICK_KEY(v, c, rotation_epsilon_deg, "deg", Range{0, 10},
              "... and the rotation step below this");
  BINPICK_KEY(v, c, max_incidence_deg, "deg", Range{0, 90},
              "model points seen more obliquely are left out");
  BINPICK_KEY(v, c, dense_fine_pass, "", Any{},
              "fine pass of every hypothesis on the full model surface; false: on the verification "
              "subsample "
              "(4x fewer points; the polish is always dense)");
  BINPICK_KEY(
      v, c, polish_iterations, "", Range{0, 10000},
      "after ranking, the accepted detections get a fine pass this long (in-plane convergence on "
      "flat faces is slow); 0 skips it");
  BINPICK_KEY(
      v, c, rescue_inlier_fraction, "", Range{0, 1},
      "a refined hypothesis that failed verification with at least this inlier fraction, on a "
      "part without a verified detection, gets the polish as well and is verified again (a pose "
      "near the part that the fine pass left short in the plane of a face); 0: none");
  BINPICK_KEY(
      v, c, rival_coverage_ratio, "", Range{0, 10},
      "the rivals of an accepted detection: hypotheses on the same part (centres within "
      "rank.merge_fraction of the diameter), turned more than rank.ambiguity_deg from it, that "
      "failed verification (refined: covering at least this fraction of the detection's coverage, "
      "or supported at the coarse distance at least this fraction of the detection's support "
      "there; stopped after the coarse pass: the latter); the best of each kind gets the polish "
      "and is verified again, and the ranking then keeps the better of the detection and a rival "
      "that passes (a pose flipped onto one face of the part can pass verification); 0: none");
  BINPICK_KEY(
      v, c, rival_inlier_fraction, "", Range{0, 1},
      "a polished rival that still fails verification, but with at least this inlier fraction and "
      "more coverage than the detection it rivals, makes that part ambiguous: no pick (1: never)");
  BINPICK_KEY(
      v, c, near_miss_rivals, "", Any{},
      "with rival_coverage_ratio > 0: a near miss (icp.rescue_inlier_fraction) has its rivals "
      "found, polished and judged as an accepted detection's, for the polish can make a flipped "
      "pose pass too (false: only the detections accepted before the polish)");
  BINPICK_KEY(
      v, c, polish_on_scene, "", Any{},
      "the polish refines a detection on every point left after plane removal, not only on the "
      "region (cluster) it was found in: a part whose faces fall into separate clusters (one "
      "standing on end shows a top and a base that do not touch) is polished on all of them; "
      "false: "
      "on its region");
  BINPICK_KEY(
      v, c, polish_unfiltered_final, "", Any{},
      "with polish_on_scene: the polish's final pass (scene to model, point to plane) also takes "
      "the "
      "points that outlier removal dropped, except those on a removed plane. A face seen obliquely "
      "is sampled sparsely, and the filter's threshold, set by the faces seen head on, drops most "
      "of it: the part's turn about that face's edge then rests on a few points. A dropped point "
      "takes part only within final_distance_mm of the posed model (on the part, or on something "
      "touching it, as any scene point there); the point-to-point passes keep the filtered points, "
      "whose outlines the filter erodes evenly. No effect with outliers disabled or "
      "final_distance_mm 0");
  BINPICK_KEY(
      v, c, axis_sweep, "", Any{},
      "a part with an n-fold axis (n >= 2): each accepted pose is also verified turned about that "
      "axis over one n-th of a turn, in steps that move its outermost point by half of "
      "model.verify_spacing_mm; with a continuous axis, slid along it up to half its length "
      "either way, in steps of model.verify_spacing_mm. A round part whose turn only its holes "
      "tell (a flange), a flat part whose turn only its outline tells, or a pipe whose place "
      "along its axis only its ends tell, fits the scene almost as well moved, and ICP stops "
      "where the pull of those few points fades. A move that explains the scene better is "
      "polished and taken; one as good, away from the pose, leaves the part ambiguous: no pick");
  BINPICK_KEY(
      v, c, visibility_cell_mm, "mm", Range{0.01, 100},
      "cloud models (and mesh models with visibility_pixel_mm 0): z-buffer cell of the model's "
      "self-occlusion test; larger than the model's sample spacing");
  BINPICK_KEY(
      v, c, visibility_pixel_mm, "mm", Range{0, 100},
      "mesh models: the model points the ICP passes use are those a render of the mesh at the "
      "pose shows (pixels this wide at the part's depth; a point within half a pixel of an "
      "occluding edge may count either way); 0: the z-buffer of visibility_cell_mm, as for cloud "
      "models");
  BINPICK_KEY(v, c, observed_fraction, "", Range{0, 1},
              "final pass: pose directions observed less than this fraction of the best one are "
              "left as they "
              "are");
  BINPICK_KEY(
      v, c, normal_compat_deg, "deg", Range{0, 180},
      "point-to-point passes: a model point and its nearest scene point whose normals differ more "
      "than this are no pair (a side face seen in one view only pulls an edge); 180 disables");
  BINPICK_KEY(
      v, c, coarse_fit_fraction, "", Range{0, 1},
      "after the coarse pass, the visible subsample's fraction within fine_distance_mm of the "
      "scene; a hypothesis below it gets no fine pass (a pose verification would refuse); 0 "
      "refines every one");
  BINPICK_KEY(
      v, c, coarse_fit_hidden_mm, "mm", Range{0, 100},
      "the fit test leaves out the model points that the scene hides (a scene point in front of "
      "them by more than this, on their pixel of the camera's grid) or has no return for: a part "
      "half under another one fits on what the camera sees of it; 0 counts every point");
  BINPICK_KEY(
      v, c, coarse_scene_spacing_mm, "mm", Range{0, 10},
      "the coarse pass searches every n-th pixel of the scene grid along each axis, n the nearest "
      "whole multiple of the grid's spacing (at the region's median depth) to this: its 5 mm "
      "pairs need no 0.7 mm surface (1.4 mm there: four times fewer points to scan). The fine "
      "passes, the coarse fit test and verification see every point; 0: every pixel, as for "
      "clouds without a grid");
  BINPICK_KEY(
      v, c, settled_mm, "mm", Range{0, 100},
      "after the coarse pass, a hypothesis whose part centre lies this close to where an earlier, "
      "rejected hypothesis of the same cluster ended ...");
  BINPICK_KEY(v, c, settled_deg, "deg", Range{0, 180},
              "... and whose rotation is this close gets no fine pass: it would end there too (its "
              "verdict would be the same); 0 refines every one");
}

struct IcpResult {
  Eigen::Isometry3d T_icp = Eigen::Isometry3d::Identity();  ///< eq. 18: T = T_icp * T_init
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();      ///< refined model -> scene
  bool converged = false;
  std::string reason;    ///< why not, when not
  double fitness = 0;    ///< mean squared correspondence distance, mm^2
  int scene_points = 0;  ///< scene points used
  double fit = -1;  ///< coarse pass: the fraction that fits (icp.coarse_fit_fraction; -1: none)
};
/// A scene region (a cluster, or the whole scene after plane removal) with its kd-tree, built
/// once and shared by every hypothesis on it.
struct ScenePatch {
  CloudConstPtr cloud;
  NormalCloudConstPtr normals;  ///< per point of `cloud`, towards the camera; may be null
  PointIndex index;             ///< nearest neighbours in `cloud`
  CloudConstPtr surface;        ///< the final pass's scene points when not null (else `cloud`)
};
/// `normals` (same size as `cloud`, or null: no normal compatibility test); `grid`: the
/// intrinsics of the camera grid the points came from, for searches in pixel windows.
ScenePatch makeScenePatch(const CloudConstPtr& cloud, NormalCloudConstPtr normals = nullptr,
                          const std::optional<Intrinsics>& grid = std::nullopt);
/// The points of `patch` (from the camera grid `grid`) on every `step`-th pixel of it along
/// both axes, with their normals, searched through the intrinsics of that coarser grid (grid's
/// scaled by 1 / step: pixel (s u, s v) becomes (u, v)). The coarse ICP pass, whose pairs
/// reach 5 mm, scans a quarter of the points at step 2 and a quarter of the pixels per window.
ScenePatch makeCoarsePatch(const ScenePatch& patch, const Intrinsics& grid, int step);
/// The step of makeCoarsePatch for a point spacing of about `spacing_mm` on `cloud` (from the
/// grid `grid`): spacing_mm over the grid's spacing at the cloud's median depth (depth / fx),
/// rounded, at least 1 (also for no finite point, or a spacing of 0).
int coarseStep(const Cloud& cloud, const Intrinsics& grid, double spacing_mm);

/// Three ICP passes. Coarse and fine, point to point: the model points that face the camera at
/// the current pose (2 mm subsample, then full surface) onto the scene patch; hidden faces would
/// be pulled onto whatever lies behind the part. Final, point to plane (Chen & Medioni 1992):
/// the scene points within final_distance_mm of the posed model onto the whole model with its
/// exact normals; every such point has a true counterpart, so grazing-angle dropouts bias
/// nothing, and depth and tilt settle where point to point crawls on flat faces.
/// `settled`: where earlier hypotheses on this patch ended (searchRegion passes the rejected
/// ones). A hypothesis whose coarse pose lies within settled_mm / settled_deg of one of them
/// stops there, not converged: from that close, its dense passes would end where the earlier
/// one's did, with the same verdict, so they are spared.
IcpResult refineIcp(const Model& model, const ScenePatch& scene, const Eigen::Isometry3d& T_init,
                    const IcpConfig& config, const std::vector<Eigen::Isometry3d>& settled = {});

/// The coarse pass of refineIcp alone: r.T the coarse pose, never converged. A non-empty
/// r.reason says why the hypothesis stops here (too few points, or icp.coarse_fit_fraction not
/// reached); otherwise finishIcp goes on from it. With `fit_scene` (the full patch when `scene`
/// is its makeCoarsePatch), the fit test reads that one.
/// With `view` (an organized one) and icp.coarse_fit_hidden_mm, the fit is over the points the
/// camera could see.
IcpResult coarseIcp(const Model& model, const ScenePatch& scene, const Eigen::Isometry3d& T_init,
                    const IcpConfig& config, const ScenePatch* fit_scene = nullptr,
                    const SceneView* view = nullptr);
/// The fine and final passes of refineIcp from `coarse` (coarseIcp's result for T_init).
IcpResult finishIcp(const Model& model, const ScenePatch& scene, const IcpResult& coarse,
                    const Eigen::Isometry3d& T_init, const IcpConfig& config);
/// Whether pose T lies within icp.settled_mm (part centre) and settled_deg of one of `poses`:
/// then how far ("0.31 mm and 1.2 deg"), and its index in `which`; nullopt when none is, or
/// when settled_mm or settled_deg is 0.
std::optional<std::string> settledNear(const Model& model, const Eigen::Isometry3d& T,
                                       const std::vector<Eigen::Isometry3d>& poses,
                                       const IcpConfig& config, std::size_t* which = nullptr);

/// The fine and final passes again from an accepted pose, with polish_iterations point-to-point
/// iterations: only the few accepted detections pay for the slow in-plane convergence. The
/// point-to-point pass uses model.polish_points when the model has them (an even 0.5 mm sample
/// of the mesh: the in-plane pose of a face seen head on rests on the points at its edges).
IcpResult polishIcp(const Model& model, const ScenePatch& scene, const Eigen::Isometry3d& T_init,
                    const IcpConfig& config);

}  // namespace binpick
