#pragma once
/// \file synthetic_dataset.hpp
/// Synthetic hand-eye calibration data with known truth: corner sets without images, renders
/// of the board (grey image and organized cloud), and whole dataset directories as
/// loadDataset() reads them (defined in synthetic_dataset.cpp; renderBoardCapture in board.cpp).
///
/// Units: mm and radians inside; degrees where a person types them.

#include <Eigen/Geometry>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "calib/board.hpp"
#include "calib/dataset.hpp"
#include "calib/hand_eye.hpp"
#include "cloud/types.hpp"

namespace binpick {

/// Parameters of a synthetic calibration set (synthesizeCalibration, writeSyntheticDataset).
struct SyntheticCalibrationConfig {
  int poses = 15;              ///< robot poses, i.e. views of the board
  std::uint64_t seed = 1;      ///< seeds the board poses and the noise
  double noise_mm = 0.1;       ///< depth noise of the PCDs along the ray, and of `points`
  double noise_px = 0.0;       ///< noise of `pixels` (corner sets; renders are not blurred)
  double max_tilt_deg = 35.0;  ///< board tilt away from facing the camera
  double max_spin_deg = 60.0;  ///< rotation of the board about the camera's view axis
  int downscale = 1;           ///< render at 1920x1200 / downscale
  BoardConfig board;           ///< the board on the flange
  /// Truth: the camera 1 m above the bin floor over robot (800, 0), looking down (the cell's
  /// default), and the board 60 mm in front of the flange.
  Eigen::Isometry3d T_rob_cam = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d T_flange_board = Eigen::Isometry3d::Identity();  ///< truth, see above
  /// Sets the truth T_rob_cam and T_flange_board described above.
  SyntheticCalibrationConfig();
};

/// A synthetic set of observations with the truth they were made from.
struct SyntheticCalibration {
  CameraModel camera;                     ///< the synthetic camera (no distortion)
  std::vector<Observation> observations;  ///< exact T_rob_flange; noisy pixels and points;
                                          ///< T_cam_board fitted from them
  std::vector<Eigen::Isometry3d> T_cam_board_true;  ///< the true board pose of each observation
};

/// Corner sets with known truth (no images): `points` with noise_mm isotropic Gaussian noise,
/// `pixels` with noise_px. Deterministic for the seed.
SyntheticCalibration synthesizeCalibration(const SyntheticCalibrationConfig& config,
                                           bool pnp_board_pose = false);

/// Renders a capture of the board at T_cam_board: a grey image (2x2 supersampled) and an
/// organized XYZRGB-equivalent cloud (board where it is seen, a floor 1000 mm away elsewhere,
/// depth noise along the ray).
Capture renderBoardCapture(const BoardTexture& texture, const Intrinsics& K,
                           const Eigen::Isometry3d& T_cam_board, double noise_mm,
                           std::uint64_t seed, const std::string& name);

/// Writes a dataset directory: posNN.yaml (OpenCV PoseState, mm), ros/posNN.yaml (x y z +
/// quaternion, metres), pvar/posNN.txt (Yaskawa units), imgNN.png and imgNN.pcd (organized
/// XYZRGB, mm), camera.yaml, dataset.yaml (PCD captures, OpenCV poses), dataset_png.yaml (PNG +
/// intrinsics, ROS poses), dataset_pvar.yaml (PCD, P-variables) and truth.yaml.
void writeSyntheticDataset(const std::filesystem::path& dir,
                           const SyntheticCalibrationConfig& config);

}  // namespace binpick
