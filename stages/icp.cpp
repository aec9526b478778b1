#include "stages/refine.hpp"

#include "binpick/pose.hpp"

#include <pcl/registration/icp.h>

#include <Eigen/Eigenvalues>

#include <algorithm>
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
/// Model points the camera (at the origin) sees when the model is at T, in the camera frame:
/// front-facing, not seen more obliquely than acos(cos_max), and not hidden behind another part
/// of the model (an orthographic z-buffer along the ray to the part's centre; the inside of an L
/// shades itself, and a shaded point would pull the model onto the face in front of it).
CloudPtr visibleModel(const Cloud& points, const NormalCloud& normals, const Model& model,
                      const Eigen::Isometry3d& T, double cos_max, double cell_mm) {
  auto out = std::make_shared<Cloud>();
  const Eigen::Matrix3d R = T.linear();
  const Eigen::Vector3d view = R.transpose() * (T * model.centroid).normalized();
  for (const int i : visibleFrom(points, normals, view, cell_mm)) {
    const auto k = static_cast<std::size_t>(i);
    const Eigen::Vector3d p = T * points[k].getVector3fMap().cast<double>();
    const Eigen::Vector3d n = R * normals[k].getNormalVector3fMap().cast<double>();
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
  // PCL's default rotation threshold is cos(angle) > 1 - transformation_epsilon, i.e. 0.08 deg
  // per iteration for 1e-6: a slow in-plane crawl would count as converged.
  icp.setTransformationRotationEpsilon(std::cos(deg2rad(config.rotation_epsilon_deg)));
  Cloud aligned;
  icp.align(aligned);
  if (!icp.hasConverged() || !icp.getFinalTransformation().allFinite()) return std::nullopt;
  Eigen::Isometry3d step(icp.getFinalTransformation().cast<double>());
  step.linear() = Eigen::Quaterniond(step.rotation()).normalized().toRotationMatrix();
  if (fitness) *fitness = icp.getFitnessScore(distance);
  return step;
}
/// The scene points within `distance` of the model posed at T, brought into the model frame.
std::vector<Eigen::Vector3d> scenePointsOnModel(const Model& model, const Cloud& scene,
                                                const Eigen::Isometry3d& T, double distance) {
  std::vector<Eigen::Vector3d> out;
  const Eigen::Isometry3d T_obj_cam = T.inverse();
  pcl::Indices nn(1);
  std::vector<float> d2(1);
  const double r2 = distance * distance;
  const Eigen::Vector3d centre = T * model.centroid;
  const double radius = 0.5 * model.diameter + distance;
  for (const auto& p : scene) {
    const Eigen::Vector3d q = p.getVector3fMap().cast<double>();
    if (!q.allFinite() || (q - centre).squaredNorm() > radius * radius) continue;
    const Eigen::Vector3d m = T_obj_cam * q;
    const Point pm(static_cast<float>(m.x()), static_cast<float>(m.y()), static_cast<float>(m.z()));
    if (model.tree->nearestKSearch(pm, 1, nn, d2) == 1 && d2[0] <= r2) out.push_back(m);
  }
  return out;
}

/// Point-to-plane ICP (Chen & Medioni 1992) of scene points, in the model frame, onto the
/// model surface with its exact normals, linearised per iteration as in Low (2004), "Linear
/// least-squares optimization for point-to-plane ICP surface registration", eq. 7-8. Returns
/// the step that maps the points onto the model. Not PCL's TransformationEstimationPointToPlaneLLS:
/// it inverts J^T J outright, which is singular when the points lie on one flat face (sliding
/// in the plane is unobserved), and its NaN pose then trips the kd-tree. Here the normal
/// equations are solved in their observed directions only (eigenvalues below `observed_fraction`
/// of the largest are dropped; rotations scaled by the model radius so both kinds of unknown
/// compare): the in-plane position of a flat face stays as point to point left it.
std::optional<Eigen::Isometry3d> alignToSurface(const std::vector<Eigen::Vector3d>& source,
                                                const Model& model, double distance,
                                                const IcpConfig& config, double* fitness) {
  using Vector6d = Eigen::Matrix<double, 6, 1>;
  using Matrix6d = Eigen::Matrix<double, 6, 6>;
  const double length = std::max(0.5 * model.diameter, 1.0);
  Vector6d scale;
  scale << Eigen::Vector3d::Constant(1.0 / length), Eigen::Vector3d::Ones();
  Eigen::Isometry3d step = Eigen::Isometry3d::Identity();
  pcl::Indices nn(1);
  std::vector<float> d2(1);
  const double r2 = distance * distance;
  for (int it = 0; it < config.fine_iterations; ++it) {
    Matrix6d H = Matrix6d::Zero();
    Vector6d g = Vector6d::Zero();
    double sum = 0;
    int used = 0;
    for (const auto& s : source) {
      const Eigen::Vector3d p = step * s;
      const Point pp(static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(p.z()));
      if (model.tree->nearestKSearch(pp, 1, nn, d2) != 1 || d2[0] > r2) continue;
      const auto idx = static_cast<std::size_t>(nn[0]);
      const Eigen::Vector3d n = (*model.normals)[idx].getNormalVector3fMap().cast<double>();
      const double e = (p - (*model.points)[idx].getVector3fMap().cast<double>()).dot(n);
      Vector6d J;  // d(e)/d(omega, t) with omega scaled by the model radius
      J << p.cross(n) / length, n;
      H.noalias() += J * J.transpose();
      g.noalias() += J * e;
      sum += d2[0];
      ++used;
    }
    if (used < 6) return std::nullopt;
    if (fitness) *fitness = sum / used;
    const Eigen::SelfAdjointEigenSolver<Matrix6d> eig(H);
    const Vector6d lambda = eig.eigenvalues();
    if (!(lambda(5) > 0)) return std::nullopt;
    Vector6d inv = Vector6d::Zero();
    for (int k = 0; k < 6; ++k)
      if (lambda(k) > config.observed_fraction * lambda(5)) inv(k) = 1.0 / lambda(k);
    const Vector6d x =
        -(eig.eigenvectors() * inv.asDiagonal() * eig.eigenvectors().transpose() * g).cwiseProduct(scale);
    if (!x.allFinite()) return std::nullopt;
    Eigen::Isometry3d delta = Eigen::Isometry3d::Identity();
    const double angle = x.head<3>().norm();
    if (angle > 0) delta.linear() = Eigen::AngleAxisd(angle, x.head<3>() / angle).toRotationMatrix();
    delta.translation() = x.tail<3>();
    step = delta * step;
    // Converged when the step moves no point of the part by more than sqrt(epsilon) mm.
    if (std::pow(angle * length, 2) + x.tail<3>().squaredNorm() < config.transformation_epsilon) break;
  }
  return step;
}
/// Fine point-to-point pass (`iterations`) then the final point-to-plane pass, from T.
bool fineAndFinal(const Model& model, const ScenePatch& scene, const IcpConfig& config, int iterations,
                  bool dense, Eigen::Isometry3d& T, IcpResult& r) {
  const double cos_max = std::cos(deg2rad(config.max_incidence_deg));
  // Point to point, model onto scene (full surface, or the subsample). Only the model points the camera
  // sees take part: hidden faces would be pulled onto whatever lies behind the part. Model
  // points beyond the edge of the seen surface pull the part into place in the plane of a flat
  // face, which scene-to-model matching cannot see; that pull is weak (only the edges carry it),
  // so this pass converges slowly in the plane and gets its own iteration count.
  auto source = dense ? visibleModel(*model.points, *model.normals, model, T, cos_max, config.visibility_cell_mm)
                      : visibleModel(*model.verify_points, *model.verify_normals, model, T, cos_max,
                                     config.visibility_cell_mm);
  if (source->size() < 10) return false;
  const auto step = align(source, scene.cloud, scene.tree, config.fine_distance_mm, iterations, config, &r.fitness);
  if (!step) return false;
  T = *step * T;
  r.scene_points = static_cast<int>(source->size());
  if (config.final_distance_mm > 0) {
    // Final, point to plane, scene onto model: every scene point on the part has a true
    // counterpart on the model with an exact normal, so depth and tilt settle precisely where
    // point to point crawls on flat faces.
    const auto on_model = scenePointsOnModel(model, *scene.cloud, T, config.final_distance_mm);
    if (on_model.size() >= 10) {
      const auto fin = alignToSurface(on_model, model, config.final_distance_mm, config, &r.fitness);
      if (fin) T = T * fin->inverse();  // fin maps the scene (model frame) onto the model
      r.scene_points = static_cast<int>(on_model.size());
    }
  }
  return true;
}
}  // namespace

IcpResult refineIcp(const Model& model, const ScenePatch& scene, const Eigen::Isometry3d& T_init,
                    const IcpConfig& config) {
  IcpResult r;
  r.T = T_init;
  if (!scene.cloud || scene.cloud->size() < 10 || !T_init.matrix().allFinite()) return r;
  const double cos_max = std::cos(deg2rad(config.max_incidence_deg));
  Eigen::Isometry3d T = T_init;
  // Coarse, point to point: the visible verification subsample (2 mm voxels) onto the scene,
  // which has the wider basin of convergence.
  auto source = visibleModel(*model.verify_points, *model.verify_normals, model, T, cos_max,
                             config.visibility_cell_mm);
  if (source->size() < 10) return r;
  const auto step = align(source, scene.cloud, scene.tree, config.coarse_distance_mm,
                          config.max_iterations, config, &r.fitness);
  if (!step) return r;
  T = *step * T;
  if (!fineAndFinal(model, scene, config, config.fine_iterations, config.dense_fine_pass, T, r)) return r;
  r.converged = true;
  r.T = T;
  r.T_icp = T * T_init.inverse();  // eq. 18: T = T_icp * T_init
  return r;
}

IcpResult polishIcp(const Model& model, const ScenePatch& scene, const Eigen::Isometry3d& T_init,
                    const IcpConfig& config) {
  IcpResult r;
  r.T = T_init;
  if (!scene.cloud || scene.cloud->size() < 10 || !T_init.matrix().allFinite()) return r;
  Eigen::Isometry3d T = T_init;
  if (!fineAndFinal(model, scene, config, config.polish_iterations, true, T, r)) return r;
  r.converged = true;
  r.T = T;
  r.T_icp = T * T_init.inverse();
  return r;
}

}  // namespace binpick
