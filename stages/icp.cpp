#include "stages/refine.hpp"

#include <pcl/registration/icp.h>

#include <cmath>

namespace binpick {

ScenePatch makeScenePatch(const CloudConstPtr& cloud) {
  ScenePatch p;
  p.cloud = cloud;
  p.tree = std::make_shared<pcl::search::KdTree<Point>>();
  if (cloud && !cloud->empty()) p.tree->setInputCloud(cloud);
  return p;
}

namespace {
/// Model points facing the camera (at the origin) when the model is at T, in the camera frame.
CloudPtr visibleModel(const Cloud& points, const NormalCloud& normals, const Eigen::Isometry3d& T,
                      double cos_max) {
  auto out = std::make_shared<Cloud>();
  const Eigen::Matrix3d R = T.linear();
  for (std::size_t i = 0; i < points.size(); ++i) {
    const Eigen::Vector3d p = T * points[i].getVector3fMap().cast<double>();
    const Eigen::Vector3d n = R * normals[i].getNormalVector3fMap().cast<double>();
    if (-n.dot(p.normalized()) < cos_max) continue;
    out->push_back(Point(static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(p.z())));
  }
  return out;
}

/// One ICP run of `source` onto `target`; returns the correction (identity on failure).
std::optional<Eigen::Isometry3d> align(const CloudPtr& source, const CloudConstPtr& target,
                                       const std::shared_ptr<pcl::search::KdTree<Point>>& tree,
                                       double distance, int iterations, const IcpConfig& config,
                                       double* fitness) {
  pcl::IterativeClosestPoint<Point, Point> icp;
  icp.setInputSource(source);
  icp.setInputTarget(target);
  icp.setSearchMethodTarget(tree, true);  // built once, shared by every hypothesis
  icp.setMaxCorrespondenceDistance(distance);
  icp.setMaximumIterations(iterations);
  icp.setTransformationEpsilon(config.transformation_epsilon);
  Cloud aligned;
  icp.align(aligned);
  if (!icp.hasConverged() || !icp.getFinalTransformation().allFinite()) return std::nullopt;
  Eigen::Isometry3d step(icp.getFinalTransformation().cast<double>());
  step.linear() = Eigen::Quaterniond(step.rotation()).normalized().toRotationMatrix();
  if (fitness) *fitness = icp.getFitnessScore(distance);
  return step;
}
}  // namespace

IcpResult refineIcp(const Model& model, const ScenePatch& scene, const Eigen::Isometry3d& T_init,
                    const IcpConfig& config) {
  IcpResult r;
  r.T = T_init;
  if (!scene.cloud || scene.cloud->size() < 10 || !T_init.matrix().allFinite()) return r;
  const double cos_max = std::cos(config.max_incidence_deg * 3.14159265358979323846 / 180.0);
  Eigen::Isometry3d T = T_init;
  for (const bool coarse : {true, false}) {
    // Coarse on the verification subsample (2 mm voxels), fine on the full surface.
    auto source = coarse ? visibleModel(*model.verify_points, *model.verify_normals, T, cos_max)
                         : visibleModel(*model.points, *model.normals, T, cos_max);
    if (source->size() < 10) return r;
    const auto step = align(source, scene.cloud, scene.tree,
                            coarse ? config.coarse_distance_mm : config.fine_distance_mm,
                            coarse ? config.max_iterations : config.fine_iterations, config, &r.fitness);
    if (!step) return r;
    T = *step * T;
    r.scene_points = static_cast<int>(source->size());
  }
  if (config.final_distance_mm > 0) {
    // Scene points on the posed model, brought into the model frame.
    const Eigen::Isometry3d T_obj_cam = T.inverse();
    auto source = std::make_shared<Cloud>();
    pcl::Indices nn(1);
    std::vector<float> d2(1);
    const double r2 = config.final_distance_mm * config.final_distance_mm;
    const Eigen::Vector3d centre = T * model.centroid;
    const double radius = 0.5 * model.diameter + config.final_distance_mm;
    for (const auto& p : *scene.cloud) {
      const Eigen::Vector3d q = p.getVector3fMap().cast<double>();
      if ((q - centre).squaredNorm() > radius * radius) continue;
      const Eigen::Vector3f m = (T_obj_cam * q).cast<float>();
      const Point pm(m.x(), m.y(), m.z());
      if (model.tree->nearestKSearch(pm, 1, nn, d2) == 1 && d2[0] <= r2) source->push_back(pm);
    }
    if (source->size() >= 10) {
      // step maps scene (model frame) onto the model: T_new = T * step^-1.
      const auto step = align(source, model.points, model.tree, config.final_distance_mm,
                              config.fine_iterations, config, &r.fitness);
      if (step) T = T * step->inverse();
      r.scene_points = static_cast<int>(source->size());
    }
  }
  r.converged = true;
  r.T = T;
  r.T_icp = T * T_init.inverse();  // eq. 18: T = T_icp * T_init
  return r;
}

}  // namespace binpick
