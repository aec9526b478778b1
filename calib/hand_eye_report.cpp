// The report of a hand-eye calibration: the result as YAML and as a person's summary, the
// comparison of the methods as Markdown, and the picture of a capture with the solved chain.
#include "calib/hand_eye_report.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "calib/board.hpp"
#include "calib/calib_util.hpp"
#include "calib/dataset.hpp"
#include "calib/hand_eye.hpp"
#include "app/picture.hpp"
#include "cloud/types.hpp"
#include "core/file_write.hpp"
#include "core/pose.hpp"

namespace binpick {

namespace fs = std::filesystem;

std::string methodsMarkdown(const std::vector<MethodComparison>& rows, bool against_truth) {
  std::ostringstream os;
  os << "| method | T_rob_cam error " << (against_truth ? "vs truth" : "vs binpick")
     << " (mm) | (deg) | 3D corner RMS (mm) |\n|---|---|---|---|\n";
  char line[256];
  for (const auto& r : rows) {
    if (!r.failure.empty()) {
      os << "| " << r.method << " | failed: " << r.failure << " | | |\n";
      continue;
    }
    std::snprintf(line, sizeof line, "| %s | %.4g | %.4g | %s |\n", r.method.c_str(), r.error_mm,
                  r.error_deg, r.rms_mm > 0 ? std::to_string(r.rms_mm).substr(0, 7).c_str() : "-");
    os << line;
  }
  return os.str();
}

namespace {
std::string quoted(const std::string& s) {
  std::string o = "\"";
  for (char c : s) o += (c == '"' || c == '\\') ? std::string("\\") + c : std::string(1, c);
  return o + "\"";
}
}  // namespace

void writeHandEyeYaml(const fs::path& path, const HandEyeResult& r, const HandEyeConfig& cfg,
                      const std::string& source) {
  std::ostringstream out;
  out << std::setprecision(6) << std::fixed;
  out << "# binpick calibrate: Eye-to-Hand hand-eye calibration (camera fixed, board on the "
         "flange)\n"
      << "# source: " << source << "\n"
      << "# T_rob_cam maps camera points (mm) into the robot base: `binpick locate --hand-eye` "
         "reads it.\n";
  out << "T_rob_cam:" << yamlMatrix(r.T_rob_cam) << "\n";
  try {
    const PVar p = poseToPVar(r.T_rob_cam);
    out << "T_rob_cam_pvar: [" << p.x << ", " << p.y << ", " << p.z << ", " << p.rx << ", " << p.ry
        << ", " << p.rz << "]  # Yaskawa units: 0.001 mm, 0.0001 deg, R = Rz*Ry*Rx\n";
  } catch (const std::exception&) {
  }
  out << "T_flange_board:" << yamlMatrix(r.T_flange_board) << "\n";
  out << "board: {type: " << cfg.board.type << ", squares_x: " << cfg.board.squares_x
      << ", squares_y: " << cfg.board.squares_y << ", square_mm: " << cfg.board.square_mm << "}\n";
  out << "initial: {method: " << r.initial_method
      << ", translation_diff_mm: " << translationDistance(r.initial_T_rob_cam, r.T_rob_cam)
      << ", rotation_diff_deg: " << rad2deg(rotationDistance(r.initial_T_rob_cam, r.T_rob_cam))
      << "}\n";
  out << "refinement: {residual: " << r.residual << ", iterations: " << r.iterations << "}\n";
  out << "residuals:  # per pose: RMS corner residual; the board pose measured vs the solved "
         "chain\n"
      << "  mean_rms_mm: " << r.mean_mm << "\n  max_mm: " << r.max_mm << "\n"
      << "  mean_rms_px: " << r.mean_px << "\n  max_px: " << r.max_px << "\n"
      << "  mean_pose_mm: " << r.mean_pose_mm << "\n  max_pose_mm: " << r.max_pose_mm << "\n"
      << "  mean_pose_deg: " << r.mean_pose_deg << "\n  max_pose_deg: " << r.max_pose_deg << "\n";
  out << "poses:\n";
  for (const auto& p : r.poses)
    out << "  - {name: " << quoted(p.name) << ", corners: " << p.corners << ", rms_mm: " << p.rms_mm
        << ", max_mm: " << p.max_mm << ", rms_px: " << p.rms_px << ", pose_mm: " << p.pose_mm
        << ", pose_deg: " << p.pose_deg << ", outlier: " << (p.outlier ? "true" : "false") << "}\n";
  out << "rotation_diversity: {max_pair_deg: " << r.diversity.max_pair_deg
      << ", mean_pair_deg: " << r.diversity.mean_pair_deg
      << ", axis_spread: " << r.diversity.axis_spread << ", pairs_used: " << r.diversity.pairs_used
      << ", poses_used_initial: " << r.diversity.poses_used_initial << "}\n";
  out << "warnings:" << (r.warnings.empty() ? " []" : "") << "\n";
  for (const auto& w : r.warnings) out << "  - " << quoted(w) << "\n";
  writeFileWhole(path, out.str());
}

std::string formatHandEye(const HandEyeResult& r) {
  std::ostringstream os;
  char line[256];
  os << "T_rob_cam (camera in the robot base, mm):\n" << formatMatrix(r.T_rob_cam, 6) << "\n";
  try {
    const PVar p = poseToPVar(r.T_rob_cam);
    std::snprintf(line, sizeof line, "  as P-variable: X=%d Y=%d Z=%d Rx=%d Ry=%d Rz=%d\n", p.x,
                  p.y, p.z, p.rx, p.ry, p.rz);
    os << line;
  } catch (const std::exception&) {
  }
  os << "T_flange_board:\n" << formatMatrix(r.T_flange_board, 6) << "\n";
  std::snprintf(line, sizeof line,
                "initial (%s) differs from the refined result by %.3f mm / %.4f deg; %s residual, "
                "%d iterations\n",
                r.initial_method.c_str(), translationDistance(r.initial_T_rob_cam, r.T_rob_cam),
                rad2deg(rotationDistance(r.initial_T_rob_cam, r.T_rob_cam)), r.residual.c_str(),
                r.iterations);
  os << line;
  os << "pose          corners  rms_mm   max_mm   rms_px   pose_mm  pose_deg\n";
  for (const auto& p : r.poses) {
    std::snprintf(line, sizeof line, "%-12s  %-7d  %-7.3f  %-7.3f  %-7.3f  %-7.3f  %-7.4f%s\n",
                  p.name.c_str(), p.corners, p.rms_mm, p.max_mm, p.rms_px, p.pose_mm, p.pose_deg,
                  p.outlier ? "  OUTLIER" : "");
    os << line;
  }
  std::snprintf(line, sizeof line,
                "mean          %-7s  %-7.3f  %-7.3f  %-7.3f  %-7.3f  %-7.4f\n"
                "max                    %-7s  %-7.3f  %-7.3f  %-7.3f  %-7.4f\n",
                "", r.mean_mm, r.max_mm, r.mean_px, r.mean_pose_mm, r.mean_pose_deg, "", r.max_mm,
                r.max_px, r.max_pose_mm, r.max_pose_deg);
  os << line;
  std::snprintf(line, sizeof line,
                "rotation diversity: pairs up to %.1f deg (mean %.1f), axis spread %.2f, %d pose "
                "pairs usable, %d poses in the initial estimate\n",
                r.diversity.max_pair_deg, r.diversity.mean_pair_deg, r.diversity.axis_spread,
                r.diversity.pairs_used, r.diversity.poses_used_initial);
  os << line;
  for (const auto& w : r.warnings) os << "warning: " << w << "\n";
  return os.str();
}

void writeCalibrationPicture(const fs::path& path, const Capture& cap, const Observation& o,
                             const HandEyeResult& r, const BoardConfig& board,
                             const Intrinsics& K) {
  cv::Mat img;
  cv::cvtColor(cap.gray, img, cv::COLOR_GRAY2BGR);
  const auto model = boardCorners(board);
  const Eigen::Isometry3d M = r.T_rob_cam.inverse() * o.T_rob_flange * r.T_flange_board;
  const auto project = [&](const Eigen::Vector3d& p) {
    const Eigen::Vector3d q = M * p;
    return cv::Point2d(K.fx * q.x() / q.z() + K.cx, K.fy * q.y() / q.z() + K.cy);
  };
  const int s = std::max(1, img.cols / 400);
  // The reprojected board outline and corners (red), the detected corners (green).
  const double hx = board.squares_x * board.square_mm / 2,
               hy = board.squares_y * board.square_mm / 2;
  const std::vector<Eigen::Vector3d> outline{
      {-hx, -hy, 0}, {hx, -hy, 0}, {hx, hy, 0}, {-hx, hy, 0}};
  for (std::size_t i = 0; i < 4; ++i)
    cv::line(img, project(outline[i]), project(outline[(i + 1) % 4]), cv::Scalar(0, 0, 255), s,
             cv::LINE_AA);
  for (std::size_t k = 0; k < model.size(); ++k)
    cv::circle(img, project(model[k]), 3 * s, cv::Scalar(0, 0, 255), 1, cv::LINE_AA);
  cv::circle(img, project(model[0]), 6 * s, cv::Scalar(0, 0, 255), s, cv::LINE_AA);
  for (const auto& p : o.pixels)
    cv::drawMarker(img, cv::Point2d(p.x(), p.y()), cv::Scalar(0, 200, 0), cv::MARKER_CROSS, 6 * s,
                   1);
  std::string text = o.name;
  for (const auto& pr : r.poses)
    if (pr.name == o.name) {
      char b[160];
      std::snprintf(b, sizeof b, "%s: rms %.3f mm / %.3f px, board pose off %.3f mm %.3f deg%s",
                    o.name.c_str(), pr.rms_mm, pr.rms_px, pr.pose_mm, pr.pose_deg,
                    pr.outlier ? " OUTLIER" : "");
      text = b;
    }
  cv::putText(img, text, cv::Point(10, 20 * s), cv::FONT_HERSHEY_SIMPLEX, 0.5 * s,
              cv::Scalar(0, 255, 255), s);
  writeImage(path, img);
}

}  // namespace binpick
