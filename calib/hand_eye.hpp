#pragma once
/// \file hand_eye.hpp
/// The Eye-to-Hand hand-eye solver: a fixed camera, a calibration board held by the robot's
/// flange. For every robot pose i the camera measures the board:
///
///     T_cam_board_i = inverse(T_rob_cam) * T_rob_flange_i * T_flange_board
///
/// and the two constant unknowns T_rob_cam (camera into robot base) and T_flange_board are
/// solved for: an initial estimate from OpenCV (Tsai-Lenz 1989, Park-Martin 1994, Horaud-Dornaika
/// 1995, Andreff 1999, Daniilidis 1999 via calibrateHandEye; Shah 2013, Li 2010 via
/// calibrateRobotWorldHandEye), then a joint Levenberg-Marquardt refinement of both over every
/// corner residual (3D in mm, or reprojection in pixels).
///
/// Holds the observations (a capture turned into board corners and a board pose: observe and
/// fitBoardPose, defined in board.cpp), the solver's configuration, the solve with its per-pose
/// diagnostics, the OpenCV methods alone, the rotation diversity of a pose set and the
/// comparison of the methods (defined in hand_eye.cpp).
///
/// Units: mm and radians inside; degrees only where a person reads or types them.

#include <Eigen/Geometry>
#include <cstddef>
#include <optional>
#include <string>
#include <vector>

#include "calib/board.hpp"
#include "calib/dataset.hpp"
#include "core/describe.hpp"

namespace binpick {

/// One robot pose with what the camera measured of the board.
struct Observation {
  std::string name;  ///< pose name, used in every message
  /// The robot's flange in its base (mm), from the pose file.
  Eigen::Isometry3d T_rob_flange = Eigen::Isometry3d::Identity();
  std::vector<int> ids;                 ///< corner ids (boardCorners index)
  std::vector<Eigen::Vector2d> pixels;  ///< image corners (undistorted); empty: none
  std::vector<Eigen::Vector3d> points;  ///< corners in the camera frame (mm); empty: none
  Eigen::Isometry3d T_cam_board = Eigen::Isometry3d::Identity();  ///< per-capture board pose
  double fit_rms = 0;  ///< of that board pose: mm (cloud) or px (PnP)
};

/// Parameters of `binpick calibrate` (the board included).
struct HandEyeConfig {
  BoardConfig board;
  std::string board_pose = "auto";
  std::string residual = "auto";
  std::string initial = "park";
  double min_pair_rotation_deg = 5.0;
  double max_pair_rotation_deg = 120.0;
  int lift_window = 3;
  int max_iterations = 100;
  double outlier_mm = 0.5;
  double outlier_px = 1.0;
  double similar_rotation_deg = 2.0;
  double similar_translation_mm = 5.0;
  double min_axis_spread = 0.02;
  int min_corners = 6;
};
/// The solver's config keys (the board as the section `board`) with their units and help
/// texts, for the config visitors of core/config_io.hpp.
template <class V>
void describe(V& v, HandEyeConfig& c) {
  BINPICK_SECTION(v, c, board, "the calibration board on the flange");
  BINPICK_KEY(v, c, board_pose, "", OneOf{"cloud", "pnp", "auto"},
              "board pose per capture: cloud (corners lifted to 3D, rigid fit) | pnp | auto");
  BINPICK_KEY(v, c, residual, "", OneOf{"3d", "reprojection", "auto"},
              "refinement residual: 3d (mm) | reprojection (px) | auto");
  // The names of openCvMethods().
  BINPICK_KEY(v, c, initial, "",
              OneOf{"tsai", "park", "horaud", "andreff", "daniilidis", "shah", "li"},
              "initial estimate: tsai | park | horaud | andreff | daniilidis | shah | li");
  BINPICK_KEY(v, c, min_pair_rotation_deg, "deg", Range{0, 180},
              "pose pairs rotating less than this are left out of the initial estimate");
  BINPICK_KEY(v, c, max_pair_rotation_deg, "deg", Range{0, 180},
              "pose pairs rotating more than this are left out (OpenCV 4.6, opencv #24897)");
  BINPICK_KEY(v, c, lift_window, "px", Range{1, 50},
              "corner to 3D: local plane over (2r+1)^2 cloud points");
  BINPICK_KEY(v, c, max_iterations, "", Range{1, 10000},
              "Levenberg-Marquardt iterations of the refinement");
  BINPICK_KEY(v, c, outlier_mm, "mm", Range{0, 100},
              "a pose whose RMS corner residual exceeds this is an outlier");
  BINPICK_KEY(v, c, outlier_px, "px", Range{0, 100}, "same for reprojection residuals");
  BINPICK_KEY(v, c, similar_rotation_deg, "deg", Range{0, 180},
              "two poses closer than this in rotation ...");
  BINPICK_KEY(v, c, similar_translation_mm, "mm", Range{0, 1000},
              "... and this in translation are reported as too similar");
  BINPICK_KEY(v, c, min_axis_spread, "", Range{0, 1},
              "rotation axes of the pose pairs must span 2D: 2nd/1st eigenvalue at least this");
  BINPICK_KEY(v, c, min_corners, "", Range{4, 10000},
              "a capture with fewer detected corners is not used");
}
inline void check(const HandEyeConfig& c) {
  if (!(c.min_pair_rotation_deg < c.max_pair_rotation_deg))
    throw KeyError("min_pair_rotation_deg", "must be below max_pair_rotation_deg (" +
                                                configNumber(c.max_pair_rotation_deg) + "), got " +
                                                configNumber(c.min_pair_rotation_deg));
}
/// The ranges and check() of the settings and their board, for settings built or changed in
/// code (loaded ones have been checked): throws std::invalid_argument naming the key.
void validate(const HandEyeConfig& config);

/// A capture turned into an observation: corners detected, lifted to 3D (organized cloud:
/// bilinear lookup, then the corner's ray intersected with a plane fitted to its neighbours)
/// and the board pose fitted (Umeyama 1991 without scale; a fit showing the board's back is
/// refused) or found by PnP (IPPE, then Levenberg-Marquardt). Returns nullopt and sets
/// `*reason` when the board is not found or the fit fails.
std::optional<Observation> observe(const Capture& capture, const Eigen::Isometry3d& T_rob_flange,
                                   const std::string& name, const HandEyeConfig& config,
                                   const std::optional<CameraModel>& camera, std::string* reason);

/// Board pose from 3D corners (rigid, no scale). Throws std::runtime_error (naming `name`) for
/// fewer than 3 corners, a degenerate (collinear) set, or (`check_facing`, checkerboards) a fit
/// showing the board's back, i.e. a mirrored corner order.
Eigen::Isometry3d fitBoardPose(const std::vector<Eigen::Vector3d>& board_pts,
                               const std::vector<Eigen::Vector3d>& cam_pts, const std::string& name,
                               double* rms = nullptr, bool check_facing = true);

/// Diagnostics of one pose after the solve.
struct PoseResidual {
  std::string name;                  ///< the observation's name
  int corners = 0;                   ///< the observation's corners (ids)
  double rms_mm = 0, max_mm = 0;     ///< 3D corner residuals (when the pose has 3D corners)
  double rms_px = 0, max_px = 0;     ///< reprojection residuals (when it has pixels)
  double pose_mm = 0, pose_deg = 0;  ///< measured T_cam_board against the solved chain
  bool outlier = false;              ///< RMS above outlier_mm/outlier_px and 3x the median
};

/// Rotation diversity of a pose set.
struct RotationDiversity {
  double max_pair_deg = 0, mean_pair_deg = 0;  ///< relative rotations between all pose pairs
  double axis_spread = 0;      ///< 2nd / 1st eigenvalue of the pair rotation axes' scatter
  int pairs_used = 0;          ///< pairs inside [min, max]_pair_rotation_deg
  int poses_used_initial = 0;  ///< poses kept for OpenCV's initial estimate
};

/// The result of calibrateEyeToHand: the solved chain and its diagnostics.
struct HandEyeResult {
  /// The camera in the robot base (mm), refined.
  Eigen::Isometry3d T_rob_cam = Eigen::Isometry3d::Identity();
  /// The board on the flange (mm), refined.
  Eigen::Isometry3d T_flange_board = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d initial_T_rob_cam = Eigen::Isometry3d::Identity();  ///< OpenCV's
  /// OpenCV method of initial_T_rob_cam ("shah" when the configured one failed).
  std::string initial_method;
  std::string residual;                                     ///< "3d" or "reprojection"
  std::vector<PoseResidual> poses;                          ///< one per observation, in order
  double mean_mm = 0, max_mm = 0, mean_px = 0, max_px = 0;  ///< over poses' RMS / max
  /// Over the poses' pose_deg / pose_mm: mean and max.
  double mean_pose_deg = 0, max_pose_deg = 0, mean_pose_mm = 0, max_pose_mm = 0;
  int iterations = 0;                 ///< Levenberg-Marquardt iterations run
  RotationDiversity diversity;        ///< of the observations' robot poses
  std::vector<std::string> warnings;  ///< naming outlier and too-similar poses
};

/// The whole solve. Throws std::runtime_error with a message naming the problem for fewer than
/// 3 observations, rotations all about one axis (or none), or translations in the wrong unit.
/// `camera` is needed for the reprojection residual.
HandEyeResult calibrateEyeToHand(const std::vector<Observation>& observations,
                                 const HandEyeConfig& config,
                                 const std::optional<CameraModel>& camera);

/// One OpenCV method alone on the observations' board poses ("tsai", "park", "horaud",
/// "andreff", "daniilidis" via calibrateHandEye with inverted robot poses, after the pair
/// filter; "shah", "li" via calibrateRobotWorldHandEye). Returns T_rob_cam (and T_flange_board
/// when `T_flange_board` is given). Throws std::runtime_error on fewer than 3 usable poses.
Eigen::Isometry3d openCvHandEye(const std::vector<Observation>& observations,
                                const std::string& method, const HandEyeConfig& config,
                                Eigen::Isometry3d* T_flange_board = nullptr);

/// One method's result on a set of observations, against the truth when known (else against
/// binpick's refined result).
struct MethodComparison {
  std::string method;  ///< "tsai" ... "li", or "binpick" (OpenCV + refinement)
  /// The method's result: the camera in the robot base (mm).
  Eigen::Isometry3d T_rob_cam = Eigen::Isometry3d::Identity();
  double error_mm = 0, error_deg = 0;  ///< T_rob_cam against the reference
  double rms_mm = 0;                   ///< 3D corner RMS through the method's chain (0: no 3D)
  std::string failure;                 ///< why the method gave no result
};
/// Every OpenCV method (openCvMethods) and then binpick's solve on the same observations, one
/// row each; the reference is `truth` when given, else binpick's T_rob_cam. A failing OpenCV
/// method gives a row with `failure` set; calibrateEyeToHand's exceptions pass through.
std::vector<MethodComparison> compareMethods(const std::vector<Observation>& observations,
                                             const HandEyeConfig& config,
                                             const std::optional<CameraModel>& camera,
                                             const std::optional<Eigen::Isometry3d>& truth);

/// The names accepted by openCvHandEye, in OpenCV's order.
std::vector<std::string> openCvMethods();

/// Rotation diversity and the pose filter of the initial estimate (indices of kept poses).
RotationDiversity rotationDiversity(const std::vector<Observation>& observations,
                                    const HandEyeConfig& config,
                                    std::vector<std::size_t>* kept = nullptr);

}  // namespace binpick
