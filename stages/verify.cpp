#include "stages/verify.hpp"

#include <cmath>

#include "stages/pixel_grid.hpp"

namespace binpick {

SceneView makeSceneView(const CloudConstPtr& raw, const CloudConstPtr& preprocessed,
                        std::optional<Intrinsics> intrinsics,
                        const std::vector<Eigen::Vector4d>& planes) {
  SceneView view;
  view.points = preprocessed;
  for (Eigen::Vector4d p : planes) {
    const double norm = p.head<3>().norm();
    if (!(norm > 0)) continue;
    p /= norm;
    if (p.w() < 0) p = -p;  // the camera centre (origin) on the positive side
    view.support_planes.push_back(p);
  }
  if (raw && raw->isOrganized()) {
    if (!intrinsics) intrinsics = estimateIntrinsics(*raw);
    if (intrinsics && intrinsics->width == static_cast<int>(raw->width) &&
        intrinsics->height == static_cast<int>(raw->height)) {
      view.organized = raw;
      view.intrinsics = intrinsics;
      return view;
    }
  }
  if (preprocessed && !preprocessed->empty()) {
    view.tree = std::make_shared<pcl::search::KdTree<Point>>();
    view.tree->setInputCloud(preprocessed);
  }
  return view;
}

Verification verifyHypothesis(const Model& model, const Eigen::Isometry3d& T_cam_obj,
                              const SceneView& scene, const VerifyConfig& config) {
  Verification v;
  if (!T_cam_obj.matrix().allFinite()) {
    v.reason = "pose is not finite";
    return v;
  }
  const double cos_max = std::cos(config.max_incidence_deg * 3.14159265358979323846 / 180.0);
  const Eigen::Matrix3d R = T_cam_obj.linear();
  double sq_sum = 0;
  pcl::Indices nn(1);
  std::vector<float> d2(1);
  const std::size_t total = model.verify_points->size();
  for (std::size_t i = 0; i < total; ++i) {
    const Eigen::Vector3d p = T_cam_obj * (*model.verify_points)[i].getVector3fMap().cast<double>();
    for (const auto& plane : scene.support_planes)
      if (plane.head<3>().dot(p) + plane.w() < -config.depth_tolerance_mm) {
        ++v.penetrating;
        break;
      }
    const Eigen::Vector3d n =
        R * (*model.verify_normals)[i].getNormalVector3fMap().cast<double>();
    if (p.z() <= 0) continue;
    const Eigen::Vector3d ray = p.normalized();
    if (-n.dot(ray) < cos_max) continue;  // facing away or too oblique: the camera can't judge it
    if (scene.organized) {
      const auto& k = *scene.intrinsics;
      const int u = static_cast<int>(std::lround(k.fx * p.x() / p.z() + k.cx));
      const int vv = static_cast<int>(std::lround(k.fy * p.y() / p.z() + k.cy));
      if (u < 0 || vv < 0 || u >= k.width || vv >= k.height) continue;
      const auto& s = scene.organized->at(u, vv);
      if (!pcl::isFinite(s)) continue;  // no return there: no evidence either way
      const double dz = s.z - p.z();
      if (dz < -config.depth_tolerance_mm) {
        ++v.occluded;  // something is in front of the part
        continue;
      }
      ++v.judged;
      // Point-to-plane distance along the model normal, so pixel quantization does not count.
      const double dist = std::abs(n.dot(s.getVector3fMap().cast<double>() - p));
      if (dz > config.depth_tolerance_mm) {
        ++v.violated;  // the camera sees through where the part would be
      } else if (dist <= config.inlier_mm) {
        ++v.supported;
        sq_sum += dist * dist;
      }
    } else if (scene.tree) {
      ++v.judged;
      Point q(static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(p.z()));
      if (scene.tree->nearestKSearch(q, 1, nn, d2) == 1 &&
          d2[0] <= config.inlier_mm * config.inlier_mm) {
        ++v.supported;
        sq_sum += d2[0];
      } else {
        ++v.violated;
      }
    }
  }
  if (scene.organized && config.max_edge_continued < 1.0) {
    // The silhouette test: where the posed model's outline runs along an edge whose one face
    // the camera sees and whose other face it does not (turned away, or beyond
    // max_incidence_deg), the scene just beyond the edge, in the seen face's plane, must lie
    // deeper (the part ends there) or be hidden by something in front; at the face's own depth
    // the surface goes on, and the model sits inside a larger face.
    const auto& k = *scene.intrinsics;
    for (std::size_t e = 0; e < model.edges.size(); ++e) {
      const Eigen::Vector3d p = T_cam_obj * model.edges.points[e];
      if (p.z() <= 0) continue;
      const Eigen::Vector3d ray = p.normalized();
      const Eigen::Vector3d a = R * model.edges.face_a[e], b = R * model.edges.face_b[e];
      // One face seen well (within 60 deg of the ray), the other not at all.
      const double ca = -a.dot(ray), cb = -b.dot(ray);
      const bool a_seen = ca >= 0.5 && cb < cos_max, b_seen = cb >= 0.5 && ca < cos_max;
      if (!a_seen && !b_seen) continue;
      // An edge on the bin floor: the floor goes on beside it where the part stands on it.
      bool on_support = false;
      for (const auto& plane : scene.support_planes)
        on_support |= std::abs(plane.head<3>().dot(p) + plane.w()) < config.depth_tolerance_mm;
      if (on_support) continue;
      const Eigen::Vector3d& seen = a_seen ? a : b;
      const Eigen::Vector3d& unseen = a_seen ? b : a;
      const Eigen::Vector3d out = (unseen - unseen.dot(seen) * seen).normalized();
      const Eigen::Vector3d x = p + config.edge_offset_mm * out;
      if (!(x.z() > 0)) continue;
      const int u = static_cast<int>(std::lround(k.fx * x.x() / x.z() + k.cx));
      const int vv = static_cast<int>(std::lround(k.fy * x.y() / x.z() + k.cy));
      if (u < 0 || vv < 0 || u >= k.width || vv >= k.height) continue;
      const auto& s = scene.organized->at(u, vv);
      if (!pcl::isFinite(s)) {  // no return beyond the edge: an outline
        ++v.edges_judged;
        continue;
      }
      // Depth along the ray through the pixel, against the seen face's plane there.
      const Eigen::Vector3d q = s.getVector3fMap().cast<double>();
      const double denom = seen.dot(q);
      if (std::abs(denom) < 1e-9) continue;
      const double plane = seen.dot(p) / denom;       // the face's plane meets the ray at plane * q
      const double dz = (1.0 - plane) * q.norm();     // > 0: the scene lies behind the plane
      if (dz < -config.depth_tolerance_mm) continue;  // something in front: no evidence
      ++v.edges_judged;
      if (dz <= config.depth_tolerance_mm) ++v.edges_continued;
    }
  }
  const int seen = v.judged;  // supported, violating, and in-band misses
  v.inlier_fraction = seen ? static_cast<double>(v.supported) / seen : 0.0;
  v.coverage = total ? static_cast<double>(v.supported) / static_cast<double>(total) : 0.0;
  v.rmse_mm = v.supported ? std::sqrt(sq_sum / v.supported) : 0.0;
  auto fmt = [](double x) {
    char b[32];
    std::snprintf(b, sizeof b, "%.3f", x);
    return std::string(b);
  };
  if (v.supported == 0)
    v.reason = "no model point is supported by the scene";
  else if (v.penetrating > config.max_penetration * static_cast<double>(total))
    v.reason = "part would pass through the bin floor (" + std::to_string(v.penetrating) + " points)";
  else if (v.coverage < config.min_coverage)
    v.reason = "coverage " + fmt(v.coverage) + " < " + fmt(config.min_coverage);
  else if (v.inlier_fraction < config.min_inlier_fraction)
    v.reason = "inlier fraction " + fmt(v.inlier_fraction) + " < " + fmt(config.min_inlier_fraction);
  else if (v.rmse_mm > config.max_rmse_mm)
    v.reason = "rmse " + fmt(v.rmse_mm) + " mm > " + fmt(config.max_rmse_mm);
  else if (v.edges_judged >= 8 &&
           v.edges_continued > config.max_edge_continued * static_cast<double>(v.edges_judged))
    v.reason = "silhouette: the scene goes on past " + std::to_string(v.edges_continued) + " of " +
               std::to_string(v.edges_judged) + " outline edge points";
  v.accepted = v.reason.empty();
  v.score = v.accepted ? v.coverage : 0.0;
  return v;
}

}  // namespace binpick
