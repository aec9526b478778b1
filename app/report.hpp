#pragma once
/// \file report.hpp
/// What `locate` prints and writes: a detection table, JSON, pose files.

#include "core/pose.hpp"
#include "cell/pick_frames.hpp"
#include "core/pose_file.hpp"
#include "stages/localize.hpp"

#include <nlohmann/json.hpp>

#include <optional>
#include <string>

namespace binpick {

nlohmann::json resultJson(const LocalizeResult& r, const Model& model,
                          const std::optional<PickFrames>& frames);

/// The human table: one line per accepted detection (rank, score, inliers, rmse, position,
/// rotation), then timings; with frames also the pick pose and P-variable values.
std::string formatResult(const LocalizeResult& r, const Model& model,
                         const std::optional<PickFrames>& frames);

}  // namespace binpick
