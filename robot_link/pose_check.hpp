#pragma once
/// \file pose_check.hpp
/// The PC-side refusal of a pick pose, the same checks as the controller's (PROTOCOL.md
/// section 3) with the PC's limits.

#include <Eigen/Geometry>
#include <string>

#include "robot_link/robot_link_config.hpp"

namespace binpick {

/// Returns "" when the pose may be sent, else a reason whose first word is the controller's
/// token (`nan`, `not_orthonormal`, `approach`, `workspace`) followed by details.
/// T_rob_pick: grasp pose in the robot frame (mm); approach_mm along -a (the tool z axis).
std::string checkPickPose(const Eigen::Isometry3d& T_rob_pick, double approach_mm,
                          const PoseLimits& limits);

/// The approach pose: the grasp pose moved back by approach_mm along its -a (tool z) axis.
Eigen::Isometry3d approachPose(const Eigen::Isometry3d& T_rob_pick, double approach_mm);

}  // namespace binpick
