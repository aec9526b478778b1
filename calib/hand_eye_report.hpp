#pragma once
/// \file hand_eye_report.hpp
/// The report of a hand-eye calibration: the result as YAML (the file `binpick locate
/// --hand-eye` reads), the summary `binpick calibrate` prints, the comparison of the methods as
/// Markdown, and a picture of each capture with the board reprojected through the solved chain
/// (defined in hand_eye_report.cpp).

#include <filesystem>
#include <string>
#include <vector>

#include "calib/board.hpp"
#include "calib/dataset.hpp"
#include "calib/hand_eye.hpp"
#include "cloud/types.hpp"

namespace binpick {

/// The comparison as a Markdown table.
std::string methodsMarkdown(const std::vector<MethodComparison>& rows, bool against_truth);

/// Writes the result as YAML: T_rob_cam (4x4, mm, the key `binpick locate --hand-eye` reads),
/// T_rob_cam_pvar, T_flange_board, the residuals, diversity and warnings.
void writeHandEyeYaml(const std::filesystem::path& path, const HandEyeResult& result,
                      const HandEyeConfig& config, const std::string& source);

/// A person's summary of the result (the table `binpick calibrate` prints).
std::string formatHandEye(const HandEyeResult& result);

/// Draws the detected corners (green crosses) and the board reprojected through the solved
/// chain (red circles, id 0 marked) on a capture and writes a PNG.
void writeCalibrationPicture(const std::filesystem::path& path, const Capture& capture,
                             const Observation& obs, const HandEyeResult& result,
                             const BoardConfig& board, const Intrinsics& K);

}  // namespace binpick
