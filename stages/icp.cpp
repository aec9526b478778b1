#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <limits>

#include "core/pose.hpp"
#include "stages/refine.hpp"

namespace binpick {

ScenePatch makeScenePatch(const CloudConstPtr& cloud, NormalCloudConstPtr normals,
                          const std::optional<Intrinsics>& grid) {
  ScenePatch p;
  p.cloud = cloud;
  if (normals && cloud && normals->size() == cloud->size()) p.normals = std::move(normals);
  p.index = PointIndex(cloud, grid);
  return p;
}

ScenePatch makeCoarsePatch(const ScenePatch& patch, const Intrinsics& grid, int step) {
  if (!patch.cloud || step <= 1) return patch;
  auto points = std::make_shared<Cloud>();
  auto normals = patch.normals ? std::make_shared<NormalCloud>() : nullptr;
  for (std::size_t i = 0; i < patch.cloud->size(); ++i) {
    const Point& p = (*patch.cloud)[i];
    if (!pcl::isFinite(p) || !(p.z > 0)) continue;
    const long u = std::lround(grid.fx * p.x / p.z + grid.cx);
    const long v = std::lround(grid.fy * p.y / p.z + grid.cy);
    if (u % step != 0 || v % step != 0) continue;
    points->push_back(p);
    if (normals) normals->push_back((*patch.normals)[i]);
  }
  Intrinsics coarse = grid;
  coarse.fx /= step;
  coarse.fy /= step;
  coarse.cx /= step;
  coarse.cy /= step;
  coarse.width = (grid.width + step - 1) / step;
  coarse.height = (grid.height + step - 1) / step;
  return makeScenePatch(points, normals, coarse);
}

int coarseStep(const Cloud& cloud, const Intrinsics& grid, double spacing_mm) {
  if (!(spacing_mm > 0) || !(grid.fx > 0)) return 1;
  std::vector<float> depth;
  depth.reserve(cloud.size());
  for (const Point& p : cloud)
    if (pcl::isFinite(p) && p.z > 0) depth.push_back(p.z);
  if (depth.empty()) return 1;
  const auto mid = depth.begin() + static_cast<std::ptrdiff_t>(depth.size() / 2);
  std::nth_element(depth.begin(), mid, depth.end());
  const double spacing = static_cast<double>(*mid) / grid.fx;
  return static_cast<int>(std::clamp(std::lround(spacing_mm / spacing), 1L, 16L));
}

namespace {
/// Model points the camera (at the origin) sees when the model is at T, with their normals, in
/// the model frame: front-facing, not seen more obliquely than acos(cos_max), and not hidden
/// behind another part of the model (the inside of an L shades itself, and a shaded point would
/// pull the model onto the face in front of it): for a mesh model the mesh rendered at T
/// (visibleOnMesh), otherwise an orthographic z-buffer along the ray to the part's centre. The
/// z-buffer's cells (icp.visibility_cell_mm) hide a band of up to a cell beside each occluding
/// edge, and the deeper points of each cell on a steep face, whose pull the pose then lacks; the
/// render, exact to half a pixel, keeps them, and so settles the pose more precisely.
struct Oriented {
  std::vector<Eigen::Vector3d> p, n;
  std::size_t size() const { return p.size(); }
};
Oriented visibleModel(const Cloud& points, const NormalCloud& normals, const Model& model,
                      const Eigen::Isometry3d& T, double cos_max, const IcpConfig& config) {
  Oriented out;
  const Eigen::Matrix3d R = T.linear();
  const pcl::Indices seen =
      model.mesh && config.visibility_pixel_mm > 0
          ? visibleOnMesh(points, normals, *model.mesh, T, config.visibility_pixel_mm)
          : visibleFrom(points, normals, R.transpose() * (T * model.centroid).normalized(),
                        config.visibility_cell_mm);
  for (const int i : seen) {
    const auto k = static_cast<std::size_t>(i);
    const Eigen::Vector3d q = points[k].getVector3fMap().cast<double>();
    const Eigen::Vector3d n = normals[k].getNormalVector3fMap().cast<double>();
    if (-(R * n).dot((T * q).normalized()) < cos_max) continue;
    out.p.push_back(q);
    out.n.push_back(n);
  }
  return out;
}

/// The least-squares rigid motion X (no scale) of `m` pairs (p, q), q ~ X p, from their sums:
/// sum p, sum q and sum q p^T. Umeyama (1991) eq. 38-41, as Eigen::umeyama computes it (SVD of
/// the cross-covariance, the last singular direction flipped for a reflection), without the
/// 3 x m matrices it takes.
Eigen::Isometry3d rigidStep(const Eigen::Vector3d& sum_p, const Eigen::Vector3d& sum_q,
                            const Eigen::Matrix3d& sum_qp, Eigen::Index m) {
  const double inv = 1.0 / static_cast<double>(m);
  const Eigen::Vector3d mean_p = sum_p * inv, mean_q = sum_q * inv;
  const Eigen::Matrix3d sigma = sum_qp * inv - mean_q * mean_p.transpose();
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(sigma, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Vector3d s = Eigen::Vector3d::Ones();
  if (svd.matrixU().determinant() * svd.matrixV().determinant() < 0) s(2) = -1;
  Eigen::Isometry3d step = Eigen::Isometry3d::Identity();
  step.linear() = svd.matrixU() * s.asDiagonal() * svd.matrixV().transpose();
  step.translation() = mean_q - step.linear() * mean_p;
  return step;
}

/// Point-to-point ICP (Besl & McKay 1992) of model points (model frame) onto the scene patch
/// from T: nearest scene point within `distance`, and, when the patch has normals, only pairs
/// whose normals agree within `normal_compat_deg` (the orientation test of Zhang 1994; a side
/// face that only one of the two views shows would otherwise drag the edge of the face next to
/// it). Each step is the closed-form least-squares rigid motion (Umeyama 1991, no scale).
///
/// A pair changes only when its model point has moved far enough: every check of a point
/// records how far it may move before its nearest scene point, its being within `distance`, or
/// its normal test could change (MovingNearest's margin, and the angle to the normal test's
/// limit), and each step adds a bound on how far any point moved and turned. A point is checked
/// again only when the motion since its last check could exceed its margin; the pairs' sums are
/// kept in the model and scene frames, so a pair that stays costs nothing. The pairs are those a
/// fresh search every iteration would give; as the pose settles, few points need a look.
/// Returns the refined pose, or nullopt when fewer than 10 pairs remain at the start.
std::optional<Eigen::Isometry3d> align(const Oriented& source, const ScenePatch& scene,
                                       const Eigen::Isometry3d& T_init, double distance,
                                       int iterations, const IcpConfig& config, double* fitness,
                                       const Model& model) {
  const bool check_normals = scene.normals && config.normal_compat_deg < 180.0;
  const double cos_n = std::cos(deg2rad(std::min(config.normal_compat_deg, 180.0)));
  const double rot_eps = deg2rad(config.rotation_epsilon_deg);
  constexpr double cos_slack = 1e-6;  // the normals are floats
  const std::size_t n = source.size();
  // The sums of the pairs, about fixed anchors (small numbers, no cancellation): model points
  // about the model's centroid, scene points about the part's centre at T_init. Umeyama (1991)
  // eq. 38-40 needs only these.
  const Eigen::Vector3d cm = model.centroid;
  const Eigen::Vector3d c0 = T_init * model.centroid;
  std::vector<Eigen::Vector3d> rel(n);
  std::vector<double> radius(n);  // each model point's distance from the centroid
  for (std::size_t i = 0; i < n; ++i) {
    rel[i] = source.p[i] - cm;
    radius[i] = rel[i].norm();
  }
  Eigen::Index m = 0;
  Eigen::Vector3d sum_p = Eigen::Vector3d::Zero(), sum_q = Eigen::Vector3d::Zero();
  Eigen::Matrix3d sum_qp = Eigen::Matrix3d::Zero();
  std::vector<long> pair(n, -1);  // the scene point of each model point, -1: none
  // Each point is checked again once its path bound, radius * turned + shifted (the turn about
  // the part's centre, summed over the steps, times its distance from the centre, plus the
  // centre's own path), or the turn alone, passes these.
  std::vector<double> due_mm(n, -1.0), due_rad(n, -1.0);
  double shifted = 0, turned = 0;
  const auto add = [&](std::size_t i, long j, double sign) {
    const Eigen::Vector3d q =
        (*scene.cloud)[static_cast<std::size_t>(j)].getVector3fMap().cast<double>() - c0;
    sum_p += sign * rel[i];
    sum_q += sign * q;
    sum_qp.noalias() += (sign * q) * rel[i].transpose();
    m += sign > 0 ? 1 : -1;
  };
  Eigen::Isometry3d T = T_init;
  bool moved = false;
  using Vector6 = Eigen::Matrix<double, 6, 1>;
  Vector6 prev_twist = Vector6::Zero();
  double prev_norm = 0;
  int boost = 1;
  const double length = std::max(0.5 * model.diameter, 1.0);
  MovingNearest nearest(scene.index, n, distance);
  Eigen::Isometry3d T_pairs = T;  // where the pairs were last made
  for (int it = 0; it < iterations; ++it) {
    const Eigen::Matrix3d R = T.linear();
    for (std::size_t i = 0; i < n; ++i) {
      const double moved_mm = radius[i] * turned + shifted;
      if (moved_mm < due_mm[i] && turned < due_rad[i]) continue;  // its pair cannot have changed
      const Eigen::Vector3d p = T * source.p[i];
      std::size_t j = 0;
      double d2 = 0, margin = 0, room = std::numeric_limits<double>::infinity();
      long now = -1;
      if (nearest.find(i, p, j, d2, margin)) {
        now = static_cast<long>(j);
        if (check_normals) {
          const Eigen::Vector3d ns = (*scene.normals)[j].getNormalVector3fMap().cast<double>();
          if (ns.allFinite()) {
            const double c = (R * source.n[i]).dot(ns);
            if (c < cos_n) now = -1;
            // A turn by less than the gap to the test's limit cannot change its verdict; the gap
            // in cosine is smaller than the gap in angle (|d cos / d angle| <= 1).
            room = std::abs(c - cos_n) - cos_slack;
          }
        }
      }
      if (now != pair[i]) {
        if (pair[i] >= 0) add(i, pair[i], -1.0);
        if (now >= 0) add(i, now, 1.0);
        pair[i] = now;
      }
      due_mm[i] = moved_mm + margin;
      due_rad[i] = turned + room;
    }
    T_pairs = T;
    if (m < 10) {
      if (!moved) return std::nullopt;
      break;
    }
    const Eigen::Isometry3d fit = rigidStep(sum_p, sum_q, sum_qp, m);
    const Eigen::Isometry3d T_fit = Eigen::Translation3d(c0) * fit * Eigen::Translation3d(-cm);
    const Eigen::Isometry3d step = T_fit * T.inverse();
    if (!step.matrix().allFinite()) return std::nullopt;
    const Eigen::AngleAxisd aa(step.linear());
    // The step as a twist about the part's centre (rotation scaled by its radius), to compare
    // the directions of successive steps.
    const Eigen::Vector3d c = T * model.centroid;
    Vector6 twist;
    twist << aa.angle() * aa.axis() * length, step * c - c;
    // Accelerated ICP (Besl & McKay 1992, sec. IV-C, here as a doubling step length): while
    // successive steps point the same way, as in the slow crawl of a flat face along its own
    // plane, the step is repeated up to 16 times; a turn resets it.
    const double norm = twist.norm();
    if (norm > 0 && prev_norm > 0 && twist.dot(prev_twist) > 0.95 * norm * prev_norm)
      boost = std::min(2 * boost, 16);
    else
      boost = 1;
    prev_twist = twist;
    prev_norm = norm;
    Eigen::Isometry3d scaled = Eigen::Isometry3d::Identity();
    scaled.linear() = Eigen::AngleAxisd(boost * aa.angle(), aa.axis()).toRotationMatrix();
    scaled.translation() = c + boost * (step * c - c) - scaled.linear() * c;
    T = scaled * T;
    // No point moved farther than the turn times its distance from the centre plus the
    // centre's own move (a chord is no longer than its arc).
    shifted += boost * (step * c - c).norm();
    turned += boost * aa.angle();
    moved = true;
    if (step.translation().squaredNorm() < config.transformation_epsilon && aa.angle() < rot_eps)
      break;
  }
  if (fitness && m > 0) {
    double sum = 0;
    for (std::size_t i = 0; i < n; ++i)
      if (pair[i] >= 0)
        sum += (T_pairs * source.p[i] -
                (*scene.cloud)[static_cast<std::size_t>(pair[i])].getVector3fMap().cast<double>())
                   .squaredNorm();
    *fitness = sum / static_cast<double>(m);
  }
  T.linear() = Eigen::Quaterniond(T.rotation()).normalized().toRotationMatrix();
  return T;
}
/// The fraction of `source` (model frame) that lies within `distance` of the scene at T; with
/// `view` and hidden_mm > 0, of those points that the camera could see there.
double fitFraction(const Oriented& source, const ScenePatch& scene, const Eigen::Isometry3d& T,
                   double distance, const SceneView* view, double hidden_mm) {
  if (source.size() == 0) return 0;
  const double r2 = distance * distance;
  const bool judge = view && view->organized && view->intrinsics && hidden_mm > 0;
  std::size_t near = 0, seen = 0;
  for (const auto& q : source.p) {
    const Eigen::Vector3d p = T * q;
    std::size_t j = 0;
    double d2 = 0;
    if (scene.index.nearestWithin(p, r2, j, d2)) {
      ++near;
      ++seen;
      continue;
    }
    if (judge && p.z() > 0) {
      // As verification judges a point: hidden behind the scene, or no return, is no evidence.
      const auto& k = *view->intrinsics;
      const long u = std::lround(k.fx * p.x() / p.z() + k.cx);
      const long v = std::lround(k.fy * p.y() / p.z() + k.cy);
      if (u >= 0 && v >= 0 && u < k.width && v < k.height) {
        const Point& s = view->organized->at(static_cast<int>(u), static_cast<int>(v));
        if (!pcl::isFinite(s) || s.z < p.z() - hidden_mm) continue;
      }
    }
    ++seen;
  }
  return seen ? static_cast<double>(near) / static_cast<double>(seen) : 0.0;
}

/// The scene points within `distance` of the model posed at T, brought into the model frame.
std::vector<Eigen::Vector3d> scenePointsOnModel(const Model& model, const Cloud& scene,
                                                const Eigen::Isometry3d& T, double distance) {
  std::vector<Eigen::Vector3d> out;
  const Eigen::Isometry3d T_obj_cam = T.inverse();
  const double r2 = distance * distance;
  const Eigen::Vector3d centre = T * model.centroid;
  const double radius = 0.5 * model.diameter + distance;
  for (const auto& p : scene) {
    const Eigen::Vector3d q = p.getVector3fMap().cast<double>();
    if (!q.allFinite() || (q - centre).squaredNorm() > radius * radius) continue;
    const Eigen::Vector3d m = T_obj_cam * q;
    std::size_t j = 0;
    double d2 = 0;
    if (model.nearest.nearestWithin(m, r2, j, d2)) out.push_back(m);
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
  MovingNearest nearest(model.nearest, source.size(), distance);
  for (int it = 0; it < config.fine_iterations; ++it) {
    Matrix6d H = Matrix6d::Zero();
    Vector6d g = Vector6d::Zero();
    double sum = 0;
    int used = 0;
    for (std::size_t i = 0; i < source.size(); ++i) {
      const Eigen::Vector3d p = step * source[i];
      std::size_t idx = 0;
      double d2 = 0;
      if (!nearest.find(i, p, idx, d2)) continue;
      const Eigen::Vector3d n = (*model.normals)[idx].getNormalVector3fMap().cast<double>();
      const double e = (p - (*model.points)[idx].getVector3fMap().cast<double>()).dot(n);
      Vector6d J;  // d(e)/d(omega, t) with omega scaled by the model radius
      J << p.cross(n) / length, n;
      H.noalias() += J * J.transpose();
      g.noalias() += J * e;
      sum += d2;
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
    const Vector6d x = -(eig.eigenvectors() * inv.asDiagonal() * eig.eigenvectors().transpose() * g)
                            .cwiseProduct(scale);
    if (!x.allFinite()) return std::nullopt;
    Eigen::Isometry3d delta = Eigen::Isometry3d::Identity();
    const double angle = x.head<3>().norm();
    if (angle > 0)
      delta.linear() = Eigen::AngleAxisd(angle, x.head<3>() / angle).toRotationMatrix();
    delta.translation() = x.tail<3>();
    step = delta * step;
    // Converged when the step moves no point of the part by more than sqrt(epsilon) mm.
    if (std::pow(angle * length, 2) + x.tail<3>().squaredNorm() < config.transformation_epsilon)
      break;
  }
  return step;
}
/// Fine point-to-point pass (`iterations`, with the model sample `points` / `normals`) then the
/// final point-to-plane pass, from T.
bool fineAndFinal(const Model& model, const ScenePatch& scene, const IcpConfig& config,
                  int iterations, const Cloud& points, const NormalCloud& normals,
                  Eigen::Isometry3d& T, IcpResult& r) {
  const double cos_max = std::cos(deg2rad(config.max_incidence_deg));
  // Point to point, model onto scene (full surface, or the subsample). Only the model points the
  // camera sees take part: hidden faces would be pulled onto whatever lies behind the part. Model
  // points beyond the edge of the seen surface pull the part into place in the plane of a flat
  // face, which scene-to-model matching cannot see; that pull is weak (only the edges carry it),
  // so this pass converges slowly in the plane and gets its own iteration count.
  auto source = visibleModel(points, normals, model, T, cos_max, config);
  if (source.size() < 10) return false;
  const auto fine =
      align(source, scene, T, config.fine_distance_mm, iterations, config, &r.fitness, model);
  if (!fine) return false;
  T = *fine;
  r.scene_points = static_cast<int>(source.size());
  if (config.final_distance_mm > 0) {
    // Final, point to plane, scene onto model: every scene point on the part has a true
    // counterpart on the model with an exact normal, so depth and tilt settle precisely where
    // point to point crawls on flat faces.
    const auto on_model = scenePointsOnModel(model, scene.surface ? *scene.surface : *scene.cloud,
                                             T, config.final_distance_mm);
    if (on_model.size() >= 10) {
      const auto fin =
          alignToSurface(on_model, model, config.final_distance_mm, config, &r.fitness);
      if (fin) T = T * fin->inverse();  // fin maps the scene (model frame) onto the model
      r.scene_points = static_cast<int>(on_model.size());
    }
  }
  return true;
}
}  // namespace

IcpResult coarseIcp(const Model& model, const ScenePatch& scene, const Eigen::Isometry3d& T_init,
                    const IcpConfig& config, const ScenePatch* fit_scene, const SceneView* view) {
  IcpResult r;
  r.T = T_init;
  if (!scene.cloud || scene.cloud->size() < 10 || !T_init.matrix().allFinite()) {
    r.reason = "ICP: no scene patch or no finite starting pose";
    return r;
  }
  const double cos_max = std::cos(deg2rad(config.max_incidence_deg));
  // Coarse, point to point: the visible verification subsample (2 mm voxels) onto the scene,
  // which has the wider basin of convergence.
  auto source =
      visibleModel(*model.verify_points, *model.verify_normals, model, T_init, cos_max, config);
  if (source.size() < 10) {
    r.reason = "ICP: fewer than 10 model points face the camera at this pose";
    return r;
  }
  const auto coarse = align(source, scene, T_init, config.coarse_distance_mm, config.max_iterations,
                            config, &r.fitness, model);
  if (!coarse) {
    r.reason = "ICP: fewer than 10 pairs within the coarse distance";
    return r;
  }
  r.T = *coarse;
  // Cheap rejection in the middle: a pose that the coarse pass could not bring onto the
  // surface would not pass verification, so it gets no dense pass.
  if (config.coarse_fit_fraction > 0) {
    const double f = r.fit =
        fitFraction(source, fit_scene ? *fit_scene : scene, r.T, config.fine_distance_mm, view,
                    config.coarse_fit_hidden_mm);
    if (f < config.coarse_fit_fraction)
      r.reason = "after the coarse ICP pass only " + std::to_string(f) + " of the part fits";
  }
  return r;
}

std::optional<std::string> settledNear(const Model& model, const Eigen::Isometry3d& T,
                                       const std::vector<Eigen::Isometry3d>& poses,
                                       const IcpConfig& config, std::size_t* which) {
  if (!(config.settled_mm > 0 && config.settled_deg > 0)) return std::nullopt;
  const Eigen::Vector3d centre = T * model.centroid;
  for (std::size_t k = 0; k < poses.size(); ++k) {
    const auto& S = poses[k];
    const double mm = (S * model.centroid - centre).norm();
    if (!(mm < config.settled_mm)) continue;
    const double deg = rad2deg(poseError(model, S, T).second);  // modulo the symmetry
    if (!(deg < config.settled_deg)) continue;
    if (which) *which = k;
    return std::to_string(mm) + " mm and " + std::to_string(deg) + " deg";
  }
  return std::nullopt;
}

IcpResult finishIcp(const Model& model, const ScenePatch& scene, const IcpResult& coarse,
                    const Eigen::Isometry3d& T_init, const IcpConfig& config) {
  IcpResult r = coarse;
  r.converged = false;
  if (!r.reason.empty()) return r;
  Eigen::Isometry3d T = coarse.T;
  const bool dense = config.dense_fine_pass;
  if (!fineAndFinal(model, scene, config, config.fine_iterations,
                    dense ? *model.points : *model.verify_points,
                    dense ? *model.normals : *model.verify_normals, T, r))
    return r;
  r.converged = true;
  r.T = T;
  r.T_icp = T * T_init.inverse();  // eq. 18: T = T_icp * T_init
  return r;
}

IcpResult refineIcp(const Model& model, const ScenePatch& scene, const Eigen::Isometry3d& T_init,
                    const IcpConfig& config, const std::vector<Eigen::Isometry3d>& settled) {
  IcpResult r = coarseIcp(model, scene, T_init, config);
  if (!r.reason.empty()) return r;
  // Refined once is enough: from the same spot the dense passes end at the same pose.
  if (const auto near = settledNear(model, r.T, settled, config)) {
    r.reason =
        "after the coarse ICP pass it lies " + *near + " from where an earlier hypothesis ended";
    return r;
  }
  return finishIcp(model, scene, r, T_init, config);
}

IcpResult polishIcp(const Model& model, const ScenePatch& scene, const Eigen::Isometry3d& T_init,
                    const IcpConfig& config) {
  IcpResult r;
  r.T = T_init;
  if (!scene.cloud || scene.cloud->size() < 10 || !T_init.matrix().allFinite()) return r;
  Eigen::Isometry3d T = T_init;
  // The polish's own, denser and even sample when the model has one (model.polish_spacing_mm).
  const bool own = model.polish_points && model.polish_normals;
  if (!fineAndFinal(model, scene, config, config.polish_iterations,
                    own ? *model.polish_points : *model.points,
                    own ? *model.polish_normals : *model.normals, T, r))
    return r;
  r.converged = true;
  r.T = T;
  r.T_icp = T * T_init.inverse();
  return r;
}

}  // namespace binpick
