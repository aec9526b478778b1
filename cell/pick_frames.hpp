#pragma once
/// \file pick_frames.hpp
/// The cell's frames as the config gives them (hand-eye and reference), and the way back from a
/// pick pose to the detection it came from (the simulated grasp). Included by cell.hpp.

#include <Eigen/Geometry>

#include "cell/cell_config.hpp"
#include "core/pose.hpp"

namespace binpick {

/// Inverse of eq. 19: the detection T (model -> camera) that a pick pose came from.
Eigen::Isometry3d detectionFromPick(const PickFrames& frames, const Eigen::Isometry3d& T_rob_pick);

/// T_rob_cam and T_rob_ref from the config (pose files or xyz + Yaskawa degrees).
/// Throws ConfigError naming the key when a pose file cannot be read.
PickFrames resolvePickFrames(const CellConfig& config);

}  // namespace binpick
