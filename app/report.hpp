#pragma once
/// \file report.hpp
/// What `locate` prints and writes: a detection table, JSON, pose files.

#include "binpick/pose.hpp"
#include "stages/localize.hpp"

#include <nlohmann/json.hpp>

#include <optional>
#include <string>

namespace binpick {

/// The transforms that turn a detection into a pick (thesis sec. 6.3).
struct PickFrames {
  Eigen::Isometry3d T_rob_cam = Eigen::Isometry3d::Identity();  ///< hand-eye calibration
  Eigen::Isometry3d T_rob_ref = Eigen::Isometry3d::Identity();  ///< taught reference pose
};

/// A pick pose in the robot base for a detection: eq. 17 then eq. 19.
Eigen::Isometry3d pickPose(const PickFrames& frames, const Detection& d);

/// Reads a pose from YAML: `key:` as a 4x4 nested list or 16 numbers (row-major, mm), or
/// `key_pvar:` / `pvar:` as [X, Y, Z, Rx, Ry, Rz] in Yaskawa units. Throws std::runtime_error
/// naming the file and key.
Eigen::Isometry3d loadPoseFile(const std::string& file, const std::string& key);

/// A pose as 16 numbers, row-major.
nlohmann::json poseJson(const Eigen::Isometry3d& T);

nlohmann::json resultJson(const LocalizeResult& r, const Model& model,
                          const std::optional<PickFrames>& frames);

/// The human table: one line per accepted detection (rank, score, inliers, rmse, position,
/// rotation), then timings; with frames also the pick pose and P-variable values.
std::string formatResult(const LocalizeResult& r, const Model& model,
                         const std::optional<PickFrames>& frames);

}  // namespace binpick
