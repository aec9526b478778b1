#pragma once
/// \file pose_file.hpp
/// The one reader and writer of pose files: hand-eye results, taught references and robot
/// flange poses, in every format binpick accepts.

#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

#include <filesystem>
#include <string>

namespace binpick {

/// Reads a pose (mm) from `file`. With a `key`, only a YAML map's `key:` (a 4x4 nested list or 16
/// numbers, row-major) or `key_pvar:` (a position variable) is taken. Without one, the format is
/// found from the content:
///  - OpenCV FileStorage YAML (`%YAML:1.0`, `PoseState: !!opencv-matrix` 4x4, mm): the thesis'
///    and Zivid's pos01.yaml;
///  - ROS-style YAML: `position: {x, y, z}` + `orientation: {x, y, z, w}` (or flat x y z qx qy
///    qz qw), with `units: m | mm` (default m, as in ROS);
///  - a Yaskawa position variable: YAML `pvar: [X, Y, Z, Rx, Ry, Rz]` (or a key like `P500`), or
///    a text line of six numbers; integers are controller units (0.001 mm, 0.0001 deg), numbers
///    with a decimal point are mm and degrees (as a pendant or a JBI file shows them);
///  - `T_rob_flange:`, `pose:` or `matrix:` as a 4x4 nested list (mm).
/// A matrix must be rigid (its rotation is then projected onto SO(3)). Throws
/// std::runtime_error naming the file (and the key) and what is wrong.
Eigen::Isometry3d loadPoseFile(const std::filesystem::path& file, const std::string& key = "");

/// Writes `T` as OpenCV FileStorage YAML (`PoseState`, mm), as OpenCV itself writes it.
void writePoseOpenCv(const std::filesystem::path& path, const Eigen::Isometry3d& T);
/// Writes `T` as ROS-style YAML (position + orientation quaternion), in m or mm.
void writePoseRos(const std::filesystem::path& path, const Eigen::Isometry3d& T, bool metres);
/// Writes `T` as a text line of the six position-variable integers.
void writePosePVar(const std::filesystem::path& path, const Eigen::Isometry3d& T);

/// A pose as JSON: 16 numbers, row-major (mm).
nlohmann::json poseJson(const Eigen::Isometry3d& T);

}  // namespace binpick
