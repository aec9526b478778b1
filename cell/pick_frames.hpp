#pragma once
/// \file pick_frames.hpp
/// The cell's frames as the config gives them (hand-eye and reference), and the way back from a
/// pick pose to the detection it came from (the simulated grasp). Included by cell.hpp.

#include <Eigen/Geometry>

#include "cell/cell_config.hpp"
#include "core/pose.hpp"
#include "stages/symmetry.hpp"

namespace binpick {

/// Inverse of eq. 19: the detection T (model -> camera) that a pick pose came from.
Eigen::Isometry3d detectionFromPick(const PickFrames& frames, const Eigen::Isometry3d& T_rob_pick);

/// The pick (eq. 19) for the pose equivalent to T_cam_obj under the part's symmetry whose tool
/// orientation lies closest to the taught one, T_rob_ref: of a symmetric part's equivalent poses
/// the one that turns the wrist least from the teaching (stages/symmetry.hpp nearestEquivalent
/// with R_target = R_obj_frame = R_cam_ref, eq. 17). For a part without symmetry, pickPose.
Eigen::Isometry3d leastTurnPick(const PickFrames& frames, const SymmetryGroup& symmetry,
                                const Eigen::Isometry3d& T_cam_obj);

/// T_rob_cam and T_rob_ref from the config (pose files or xyz + Yaskawa degrees).
/// Throws ConfigError naming the key when a pose file cannot be read.
PickFrames resolvePickFrames(const CellConfig& config);

}  // namespace binpick
