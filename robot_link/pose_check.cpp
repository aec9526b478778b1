#include "robot_link/pose_check.hpp"

#include <cmath>
#include <cstdio>

namespace binpick {

Eigen::Isometry3d approachPose(const Eigen::Isometry3d& T_rob_pick, double approach_mm) {
  Eigen::Isometry3d T = T_rob_pick;
  T.translation() -= approach_mm * T_rob_pick.linear().col(2);
  return T;
}

namespace {
bool inside(const Eigen::Vector3d& p, const PoseLimits& l) {
  for (int k = 0; k < 3; ++k)
    if (!(p[k] >= l.workspace_min_mm[k] && p[k] <= l.workspace_max_mm[k])) return false;
  return true;
}
std::string fmt(const char* head, const Eigen::Vector3d& p) {
  char buf[128];
  std::snprintf(buf, sizeof(buf), "%s (%.1f, %.1f, %.1f) mm outside the PC workspace box", head,
                p.x(), p.y(), p.z());
  return buf;
}
}  // namespace

std::string checkPickPose(const Eigen::Isometry3d& T, double approach_mm,
                          const PoseLimits& limits) {
  const Eigen::Matrix3d R = T.linear();
  const Eigen::Vector3d p = T.translation();
  if (!R.allFinite() || !p.allFinite() || !std::isfinite(approach_mm))
    return "nan: non-finite pose or approach (PC check)";
  const double err = (R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  if (!(err <= limits.ortho_tol) || !(R.determinant() > 0.0)) {
    char buf[96];
    std::snprintf(buf, sizeof(buf), "not_orthonormal: |R^T R - I| = %.2g, det = %.3f (PC check)",
                  err, R.determinant());
    return buf;
  }
  if (!(approach_mm >= 0.0 && approach_mm <= limits.max_approach_mm))
    return "approach: approach_mm out of range (PC check)";
  if (!inside(p, limits)) return "workspace: grasp point" + fmt("", p) + " (PC check)";
  const Eigen::Vector3d q = approachPose(T, approach_mm).translation();
  if (!inside(q, limits)) return "workspace: approach point" + fmt("", q) + " (PC check)";
  return "";
}

}  // namespace binpick
