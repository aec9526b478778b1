#pragma once
/// \file report.hpp
/// What `locate` prints and writes: a detection table, JSON, pose files.

#include "core/pose.hpp"
#include "cell/pick_frames.hpp"
#include "core/pose_file.hpp"
#include "stages/localize.hpp"

#include <nlohmann/json.hpp>

#include "stages/grasp.hpp"

#include <optional>
#include <string>

namespace binpick {

nlohmann::json resultJson(const LocalizeResult& r, const Model& model,
                          const std::optional<PickFrames>& frames);

/// A grasp plan (stages/grasp.hpp) as JSON: per candidate its detection's rank (from 1, as in
/// "detections"), the index of its grasp in part.grasps, "status"
/// ("chosen", "feasible" or the refusal: "collision: wall 2", "covered: part #3", "unreachable:
/// tilt 52 deg", ...), the TCP in the robot base (mm, and the Yaskawa position variable), the
/// approach tilt, the wrist turn and the score.
nlohmann::json graspPlanJson(const GraspPlan& plan);
/// The same for people: the chosen grasp, then one line per detection without a grasp.
std::string formatGraspPlan(const GraspPlan& plan);

/// The human table: one line per accepted detection (rank, score, inliers, rmse, position,
/// rotation), then timings; with frames also the pick pose and P-variable values.
std::string formatResult(const LocalizeResult& r, const Model& model,
                         const std::optional<PickFrames>& frames);

}  // namespace binpick
