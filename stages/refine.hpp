#pragma once
/// \file refine.hpp
/// Step 12: ICP refinement of a hypothesis (Besl & McKay 1992), coarse to fine.

#include "stages/model.hpp"

#include <optional>

namespace binpick {

struct IcpConfig {
  int max_iterations = 30;            ///< coarse pass (on the 2 mm model subsample)
  int fine_iterations = 15;           ///< fine and final passes (full model)
  double coarse_distance_mm = 5.0;    ///< first pass: correspondences closer than this
  double fine_distance_mm = 1.5;      ///< second pass
  double final_distance_mm = 1.0;     ///< third pass (scene to model)
  double transformation_epsilon = 1e-6;
  double max_incidence_deg = 75.0;    ///< model points seen more obliquely are left out
};
template <class V>
void describe(V& v, IcpConfig& c) {
  v("max_iterations", c.max_iterations, "", "ICP iterations of the coarse pass (model subsample)");
  v("fine_iterations", c.fine_iterations, "", "ICP iterations of the fine and final passes");
  v("coarse_distance_mm", c.coarse_distance_mm, "mm", "max correspondence distance, first pass");
  v("fine_distance_mm", c.fine_distance_mm, "mm", "max correspondence distance, second pass");
  v("final_distance_mm", c.final_distance_mm, "mm", "third pass, scene to model; 0 skips it");
  v("transformation_epsilon", c.transformation_epsilon, "", "convergence: change of transform");
  v("max_incidence_deg", c.max_incidence_deg, "deg", "model points seen more obliquely are left out");
}

struct IcpResult {
  Eigen::Isometry3d T_icp = Eigen::Isometry3d::Identity();  ///< eq. 18: T = T_icp * T_init
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();      ///< refined model -> scene
  bool converged = false;
  double fitness = 0;      ///< mean squared correspondence distance, mm^2
  int scene_points = 0;    ///< scene points used
};
/// A scene cluster with its kd-tree, built once and shared by every hypothesis on it.
struct ScenePatch {
  CloudConstPtr cloud;
  std::shared_ptr<pcl::search::KdTree<Point>> tree;
};
ScenePatch makeScenePatch(const CloudConstPtr& cloud);

/// Three passes of point-to-point ICP. Coarse and fine: the model points that face the camera
/// at the current pose onto the scene patch (hidden faces would be pulled onto whatever lies
/// behind the part; visibility is re-evaluated between passes). Final: the scene points within
/// final_distance_mm of the posed model onto the whole model, which has a true counterpart for
/// every one of them, so grazing-angle dropouts on the scene side bias nothing.
IcpResult refineIcp(const Model& model, const ScenePatch& scene, const Eigen::Isometry3d& T_init,
                    const IcpConfig& config);

}  // namespace binpick
