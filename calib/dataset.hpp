#pragma once
/// \file dataset.hpp
/// What a hand-eye calibration reads: the camera model (intrinsics and distortion), captures of
/// the board (organized clouds or images) and datasets pairing robot pose files with captures.
/// The pose files themselves are read by core/pose_file.hpp. loadDataset and loadCameraModel
/// are defined in dataset.cpp; loadCapture and intrinsicsFromCloud in board.cpp.
///
/// Units: mm inside.

#include <filesystem>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "calib/board.hpp"
#include "cloud/types.hpp"

namespace binpick {

/// Pinhole intrinsics plus OpenCV distortion coefficients (k1 k2 p1 p2 [k3 ...]).
struct CameraModel {
  Intrinsics K;                    ///< pinhole intrinsics, pixels
  std::vector<double> distortion;  ///< empty: none
};

/// One capture of the board: an organized cloud (mm, camera frame) with its grey image taken
/// from the intensity or colour field, or a 2D image alone.
struct Capture {
  std::string name;  ///< file name, for messages
  cv::Mat gray;      ///< 8-bit grey, width x height
  CloudPtr cloud;    ///< organized, mm; null for an image capture
};

/// Loads a PNG/JPG/BMP image, or an organized PCD with an `rgb`/`rgba` or `intensity` field
/// (pcl::PointXYZRGB / XYZI) whose points are scaled by `cloud_scale` to mm. Throws
/// std::runtime_error naming the file (missing, unorganized, no intensity or colour).
Capture loadCapture(const std::filesystem::path& path, double cloud_scale = 1.0);

/// A calibration dataset: robot poses paired with captures.
struct DatasetSample {
  std::string name;  ///< for messages: the pose file's stem
  /// The robot pose file (read with loadPoseFile) and the capture (read with loadCapture).
  std::filesystem::path pose_file, capture_file;
};
/// A whole dataset as loadDataset() reads it.
struct Dataset {
  std::vector<DatasetSample> samples;  ///< in the file's order (a directory: by number)
  std::optional<CameraModel> camera;   ///< needed for image captures (PnP)
  double cloud_scale = 1.0;            ///< PCD unit to mm (1 for mm, 1000 for m)
  std::optional<BoardConfig> board;    ///< from the dataset file, if given there
};
/// Reads a dataset: a YAML file (`samples: [{pose: pos01.yaml, capture: img01.pcd}, ...]`,
/// optional `intrinsics: {fx, fy, cx, cy, width, height, distortion}`, `cloud_units: mm|m`,
/// `board: {...}`), or a directory whose pose files (pos*.yaml, *.txt) and captures (*.pcd,
/// *.png) pair by the number in their names (pos01.yaml <-> img01.png). Throws naming the file.
Dataset loadDataset(const std::filesystem::path& path);

/// Camera intrinsics from YAML keys fx fy cx cy width height [distortion]; throws naming the file.
CameraModel loadCameraModel(const std::filesystem::path& path);

/// Intrinsics of an organized cloud estimated from its points (u = fx x / z + cx, ...; least
/// squares over the finite points). Throws std::runtime_error for too few points.
Intrinsics intrinsicsFromCloud(const Cloud& organized);

}  // namespace binpick
