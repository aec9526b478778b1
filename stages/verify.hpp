#pragma once
/// \file verify.hpp
/// Step 13: hypothesis verification. The thesis had a person look at a viewer; a robot must
/// never be sent a wrong part, so every refined hypothesis is scored against the scene and
/// rejected below thresholds. With an organized scene the test is a visible-surface one
/// (in the spirit of Aldoma et al. 2012, "A global hypotheses verification method"): a model
/// point facing the camera is either supported by the scene surface, occluded by something in
/// front of it, or a free-space violation (the camera sees through where the part would be).

#include "stages/model.hpp"
#include "stages/pixel_grid.hpp"  // estimateIntrinsics, for makeSceneView and verify.hpp's users

#include <pcl/search/kdtree.h>

#include <optional>

#include "core/describe.hpp"

namespace binpick {

struct VerifyConfig {
  double inlier_mm = 1.0;
  double depth_tolerance_mm = 3.0;
  double min_inlier_fraction = 0.75;
  double min_coverage = 0.10;
  double max_rmse_mm = 0.8;
  double max_incidence_deg = 80.0;
  double max_penetration = 0.02;
  double precheck_inlier_fraction = 0.4;
  double max_edge_continued = 1.0;
  double edge_offset_mm = 2.0;
};
template <class V>
void describe(V& v, VerifyConfig& c) {
  BINPICK_KEY(v, c, inlier_mm, "mm", Range{0.01, 100},
              "a model point within this distance of the scene is supported");
  BINPICK_KEY(v, c, depth_tolerance_mm, "mm", Range{0, 200},
              "depth band: beyond it occluded or violating");
  BINPICK_KEY(v, c, min_inlier_fraction, "", Range{0, 1},
              "reject below: supported / judged (visible) model points");
  BINPICK_KEY(v, c, min_coverage, "", Range{0, 1},
              "reject below: supported / all model verification points");
  BINPICK_KEY(v, c, max_rmse_mm, "mm", Range{0, 100},
              "reject above: RMS distance of supported points");
  BINPICK_KEY(v, c, max_incidence_deg, "deg", Range{0, 90},
              "model points seen more obliquely are not judged");
  BINPICK_KEY(v, c, precheck_inlier_fraction, "", Range{0, 1},
              "before ICP: reject below this inlier fraction at the coarse ICP distance (0: off)");
  BINPICK_KEY(
      v, c, max_penetration, "", Range{0, 1},
      "reject above: fraction of the model behind the bin floor (beyond depth_tolerance_mm)");
  BINPICK_KEY(
      v, c, max_edge_continued, "", Range{0, 1},
      "silhouette test: reject when, beyond more than this fraction of the posed model's outline "
      "edges, the scene surface goes on at the depth of the face that ends there (a pose inside a "
      "larger face, which every other test passes); 1 disables");
  BINPICK_KEY(v, c, edge_offset_mm, "mm", Range{0.01, 100},
              "silhouette test: the scene is looked at this far beyond an outline edge, in the "
              "plane of its "
              "visible face");
}

/// What verification compares against, built once per frame.
struct SceneView {
  CloudConstPtr organized;                 ///< raw organized scene (mm) or null
  std::optional<Intrinsics> intrinsics;    ///< of `organized`
  CloudConstPtr points;                    ///< preprocessed scene points (unorganized fallback)
  std::shared_ptr<pcl::search::KdTree<Point>> tree;  ///< over `points`, only when unorganized
  /// Support planes (the bin floor, a table) as ax + by + cz + d = 0 with the camera on the
  /// positive side: no part can lie behind them.
  std::vector<Eigen::Vector4d> support_planes;
};
/// `intrinsics` may be empty: for an organized cloud they are then estimated from the grid.
SceneView makeSceneView(const CloudConstPtr& raw, const CloudConstPtr& preprocessed,
                        std::optional<Intrinsics> intrinsics,
                        const std::vector<Eigen::Vector4d>& planes = {});

struct Verification {
  bool accepted = false;
  double score = 0;            ///< = coverage when accepted
  double inlier_fraction = 0;
  double coverage = 0;
  double rmse_mm = 0;
  int supported = 0, violated = 0, occluded = 0, judged = 0;
  int penetrating = 0;         ///< model points behind a support plane
  int edges_judged = 0;        ///< silhouette edge points with the scene beyond them seen
  int edges_continued = 0;     ///< ... where the scene surface goes on past the edge
  std::string reason;          ///< why rejected (empty when accepted)
};
Verification verifyHypothesis(const Model& model, const Eigen::Isometry3d& T_cam_obj,
                              const SceneView& scene, const VerifyConfig& config);

}  // namespace binpick
