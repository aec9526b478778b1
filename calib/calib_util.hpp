#pragma once
/// \file calib_util.hpp
/// Internal to the calib layer (not included by calibration.hpp): small helpers that more than
/// one of hand_eye.cpp, hand_eye_report.cpp and synthetic_dataset.cpp need.

#include <Eigen/Geometry>
#include <iomanip>
#include <opencv2/core.hpp>
#include <sstream>
#include <string>

#include "core/pose.hpp"

namespace binpick {

/// A rigid transform from OpenCV's 3x3 rotation and 3x1 translation (CV_64F), the rotation
/// projected onto SO(3).
inline Eigen::Isometry3d fromCv(const cv::Mat& R, const cv::Mat& t) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) T.linear()(r, c) = R.at<double>(r, c);
    T.translation()(r) = t.at<double>(r);
  }
  T.linear() = nearestRotation(T.linear());
  return T;
}

/// The 4x4 matrix of `T` as a YAML block list, one row per line ("\n<indent>- [a, b, c, d]"),
/// 10 significant digits; to follow a key such as "T_rob_cam:".
inline std::string yamlMatrix(const Eigen::Isometry3d& T, const std::string& indent = "  ") {
  std::ostringstream os;
  os << std::setprecision(10);
  for (int r = 0; r < 4; ++r) {
    os << "\n" << indent << "- [";
    for (int c = 0; c < 4; ++c) os << (c ? ", " : "") << T.matrix()(r, c);
    os << "]";
  }
  return os.str();
}

}  // namespace binpick
