/// \file pick_frames.cpp
/// Pose-config resolution (pose file or xyz + Yaskawa degrees) and the inverse of eq. 19.

#include "cell/pick_frames.hpp"

#include <exception>
#include <string>

#include "core/config_io.hpp"
#include "core/pose_file.hpp"

namespace binpick {

Eigen::Isometry3d detectionFromPick(const PickFrames& f, const Eigen::Isometry3d& T_rob_pick) {
  // eq. 19: T_rob_pick = T_rob_cam * T * inverse(T_rob_cam) * T_rob_ref
  return f.T_rob_cam.inverse() * T_rob_pick * f.T_rob_ref.inverse() * f.T_rob_cam;
}

Eigen::Isometry3d leastTurnPick(const PickFrames& f, const SymmetryGroup& symmetry,
                                const Eigen::Isometry3d& T_cam_obj) {
  if (symmetry.trivial()) return pickPose(f, T_cam_obj);
  // The tool's rotation for T' = T g is R_rob_cam R_T' R_cam_ref; its turn from R_rob_ref is
  // least where trace(R_rob_ref^T R_rob_cam R_T' R_cam_ref) = trace(R_cam_ref^T R_T' R_cam_ref)
  // is largest.
  const Eigen::Matrix3d R_cam_ref = cameraFromReference(f.T_rob_cam, f.T_rob_ref).linear();
  return pickPose(f, nearestEquivalent(symmetry, T_cam_obj, R_cam_ref, R_cam_ref));
}

namespace {
/// The pose of `p`: its file when given (a read error names `key`.file), else xyz + degrees.
Eigen::Isometry3d poseFrom(const PoseConfig& p, const std::string& key, const char* file_key) {
  if (!p.file.empty()) {
    try {
      return loadPoseFile(p.file, file_key);
    } catch (const std::exception& e) {
      throw ConfigError("config key '" + key + ".file': " + e.what());
    }
  }
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = zyxToRotation(p.rxyz_deg * (kPi / 180.0));
  T.translation() = p.xyz_mm;
  return T;
}
}  // namespace

PickFrames resolvePickFrames(const CellConfig& c) {
  return {poseFrom(c.hand_eye, "cell.hand_eye", "T_rob_cam"),
          poseFrom(c.reference, "cell.reference", "T_rob_ref")};
}

}  // namespace binpick
