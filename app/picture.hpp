#pragma once
/// \file picture.hpp
/// A picture a person reads at a glance: the scene as the camera saw it (depth shading for
/// organized clouds, a top-down projection otherwise), every accepted detection's model drawn
/// in its own colour and labelled with rank and score, rejected hypotheses faint.

#include "stages/grasp.hpp"
#include "stages/localize.hpp"

#include <opencv2/core/mat.hpp>

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace binpick {

struct PictureOptions {
  int max_width = 1280;       ///< the picture is scaled down to at most this width
  bool draw_rejected = true;
  std::string title;          ///< drawn in the top-left corner
  int highlight = -1;         ///< index into result.detections drawn as the chosen pick; -1: none
  /// With a grasp plan of result.detections (not owned; null: none): the chosen grasp's cup
  /// footprint or jaws in yellow (the highlighted detection's best grasp, when one is
  /// highlighted), and each detection without a grasp marked with the reason.
  const GraspPlan* plan = nullptr;
  const std::vector<GraspConfig>* grasps = nullptr;  ///< the plan's grasps
  const GraspPlanConfig* grippers = nullptr;         ///< the plan's grippers
};

/// Writes `img` in the format its name's extension says (.png, .jpg, ...), encoded in memory and
/// written through core/file_write.hpp writeFileWhole. Throws std::runtime_error naming the file
/// when the name has no extension OpenCV can write, or the file cannot be written.
void writeImage(const std::filesystem::path& path, const cv::Mat& img);

/// Writes the picture with writeImage. Throws std::runtime_error naming the file.
void writeDetectionPicture(const std::string& path, const Cloud& scene,
                           const std::optional<Intrinsics>& intrinsics, const Model& model,
                           const LocalizeResult& result, const PictureOptions& options = {});

/// The same picture encoded as PNG in memory (the status page's /frame.png).
/// Throws std::runtime_error when it cannot be encoded.
std::vector<unsigned char> encodeDetectionPicture(const Cloud& scene,
                                                  const std::optional<Intrinsics>& intrinsics,
                                                  const Model& model, const LocalizeResult& result,
                                                  const PictureOptions& options = {});

}  // namespace binpick
