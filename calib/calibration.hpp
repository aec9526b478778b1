#pragma once
/// \file calibration.hpp
/// Eye-to-Hand hand-eye calibration: a fixed camera, a calibration board held by the robot's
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
/// Units: mm and radians inside; degrees only where a person reads or types them.

#include <filesystem>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "binpick/types.hpp"

namespace binpick {

// ---------------------------------------------------------------------------------------------
// Board

/// The calibration board. Checkerboard: `squares_x` x `squares_y` squares (the thesis' Zivid
/// board: 9 x 6 squares of 20 mm, i.e. 8 x 5 inner corners); the square at the printed top-left
/// is black, and an odd + even square count makes the corner order unique. ChArUco: OpenCV 4.6
/// contrib `cv::aruco::CharucoBoard::create(squares_x, squares_y, square, marker, dictionary)`.
/// Board frame: origin at the centre of the inner-corner grid, x along a row of corners, y along
/// a column, z = x cross y (into the board when its printed face looks at the camera).
struct BoardConfig {
  std::string type = "checkerboard";        ///< "checkerboard" or "charuco"
  int squares_x = 9;                        ///< squares along the board's x axis
  int squares_y = 6;                        ///< squares along the board's y axis
  double square_mm = 20.0;                  ///< side of one square
  double marker_mm = 15.0;                  ///< ChArUco: side of one ArUco marker
  std::string dictionary = "DICT_5X5_100";  ///< ChArUco: predefined ArUco dictionary
  double margin_mm = 20.0;                  ///< white border around the squares (rendering)
};
template <class V>
void describe(V& v, BoardConfig& c) {
  v("type", c.type, "", "calibration board: checkerboard | charuco");
  v("squares_x", c.squares_x, "", "squares along the board's x axis (Zivid/thesis board: 9)");
  v("squares_y", c.squares_y, "", "squares along the board's y axis (Zivid/thesis board: 6)");
  v("square_mm", c.square_mm, "mm", "side of one square (thesis: 20)");
  v("marker_mm", c.marker_mm, "mm", "charuco: side of one ArUco marker");
  v("dictionary", c.dictionary, "", "charuco: ArUco dictionary, e.g. DICT_5X5_100, DICT_4X4_50");
  v("margin_mm", c.margin_mm, "mm", "white border around the squares (synthetic renders)");
}
/// Throws std::invalid_argument naming the key for an impossible board (fewer than 3 squares,
/// a checkerboard whose corner order is ambiguous, an unknown dictionary, marker >= square).
void validate(const BoardConfig& board);

/// Inner corners in the board frame (z = 0, mm); a corner's id is its index.
std::vector<Eigen::Vector3d> boardCorners(const BoardConfig& board);

/// Corners found in one image.
struct BoardDetection {
  std::vector<int> ids;                 ///< ids into boardCorners()
  std::vector<Eigen::Vector2d> pixels;  ///< sub-pixel positions, pixel centres at integers
  std::string reason;                   ///< why nothing was found (empty when found)
  bool found() const { return !ids.empty(); }
};

/// Finds the board in an 8-bit grey image: findChessboardCornersSB (fallback: the classic
/// detector + cornerSubPix), the order fixed by the board's colours; or ArUco markers +
/// interpolateCornersCharuco. Never throws for an image without a board.
BoardDetection detectBoard(const cv::Mat& gray, const BoardConfig& board);

/// The printed board as an image (`px_per_mm`), and the map from board-frame mm to its pixels:
/// texture pixel = A * (x, y, 1). Used for synthetic renders.
struct BoardTexture {
  cv::Mat image;  ///< 8-bit grey
  Eigen::Matrix<double, 2, 3> board_to_px = Eigen::Matrix<double, 2, 3>::Zero();
  Eigen::AlignedBox2d extent;  ///< the physical board, board frame, mm
};
BoardTexture boardTexture(const BoardConfig& board, double px_per_mm = 8.0);

// ---------------------------------------------------------------------------------------------
// Captures and robot poses

/// Pinhole intrinsics plus OpenCV distortion coefficients (k1 k2 p1 p2 [k3 ...]).
struct CameraModel {
  Intrinsics K;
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

/// Reads a robot flange pose (T_rob_flange, mm) from a file, the format found from its content:
///  - OpenCV FileStorage YAML (`%YAML:1.0`, `PoseState: !!opencv-matrix` 4x4, mm): the thesis'
///    and Zivid's pos01.yaml;
///  - ROS-style YAML: `position: {x, y, z}` + `orientation: {x, y, z, w}` (or flat x y z qx qy
///    qz qw), with `units: m | mm` (default m, as in ROS);
///  - Yaskawa P-variable: YAML `pvar: [X, Y, Z, Rx, Ry, Rz]` (or a key like `P500`), or a text
///    line of six numbers; integers are controller units (0.001 mm, 0.0001 deg), numbers with a
///    decimal point are mm and degrees (as a pendant or a JBI file shows them);
///  - `T_rob_flange:` / `pose:` as a 4x4 nested list (mm).
/// Throws std::runtime_error naming the file and what is wrong.
Eigen::Isometry3d loadRobotPose(const std::filesystem::path& path);

/// Writes `T` in each supported format (for synthetic datasets and tests).
void writePoseOpenCv(const std::filesystem::path& path, const Eigen::Isometry3d& T);
void writePoseRos(const std::filesystem::path& path, const Eigen::Isometry3d& T, bool metres);
void writePosePVar(const std::filesystem::path& path, const Eigen::Isometry3d& T);

/// A calibration dataset: robot poses paired with captures.
struct DatasetSample {
  std::string name;  ///< for messages: the pose file's stem
  std::filesystem::path pose_file, capture_file;
};
struct Dataset {
  std::vector<DatasetSample> samples;
  std::optional<CameraModel> camera;  ///< needed for image captures (PnP)
  double cloud_scale = 1.0;           ///< PCD unit to mm (1 for mm, 1000 for m)
  std::optional<BoardConfig> board;   ///< from the dataset file, if given there
};
/// Reads a dataset: a YAML file (`samples: [{pose: pos01.yaml, capture: img01.pcd}, ...]`,
/// optional `intrinsics: {fx, fy, cx, cy, width, height, distortion}`, `cloud_units: mm|m`,
/// `board: {...}`), or a directory whose pose files (pos*.yaml, *.txt) and captures (*.pcd,
/// *.png) pair by the number in their names (pos01.yaml <-> img01.png). Throws naming the file.
Dataset loadDataset(const std::filesystem::path& path);

/// Camera intrinsics from YAML keys fx fy cx cy width height [distortion]; throws naming the file.
CameraModel loadCameraModel(const std::filesystem::path& path);

// ---------------------------------------------------------------------------------------------
// Observations and the solve

/// One robot pose with what the camera measured of the board.
struct Observation {
  std::string name;  ///< pose name, used in every message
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
  std::string board_pose = "auto";       ///< cloud | pnp | auto (cloud when there is one)
  std::string residual = "auto";         ///< 3d | reprojection | auto (3d with clouds)
  std::string initial = "park";          ///< OpenCV method of the initial estimate
  double min_pair_rotation_deg = 5.0;    ///< motion pairs rotating less are ill-conditioned
  double max_pair_rotation_deg = 120.0;  ///< ... or more: opencv #24897
  int lift_window = 3;                   ///< corners lifted with a plane over (2r+1)^2 points
  int max_iterations = 100;              ///< Levenberg-Marquardt iterations
  double outlier_mm = 0.5;               ///< per-pose RMS above this (and 3x the median): outlier
  double outlier_px = 1.0;               ///< same for reprojection residuals
  double similar_rotation_deg = 2.0;     ///< two poses closer than this in rotation ...
  double similar_translation_mm = 5.0;   ///< ... and this in translation are too similar
  double min_axis_spread = 0.02;         ///< second/first eigenvalue of the rotation axes
  int min_corners = 6;                   ///< fewer detected corners: the pose is not used
};
template <class V>
void describe(V& v, HandEyeConfig& c) {
  v.section("board", c.board, "the calibration board on the flange");
  v("board_pose", c.board_pose, "",
    "board pose per capture: cloud (corners lifted to 3D, rigid fit) | pnp | auto");
  v("residual", c.residual, "", "refinement residual: 3d (mm) | reprojection (px) | auto");
  v("initial", c.initial, "",
    "initial estimate: tsai | park | horaud | andreff | daniilidis | shah | li");
  v("min_pair_rotation_deg", c.min_pair_rotation_deg, "deg",
    "pose pairs rotating less than this are left out of the initial estimate");
  v("max_pair_rotation_deg", c.max_pair_rotation_deg, "deg",
    "pose pairs rotating more than this are left out (OpenCV 4.6, opencv #24897)");
  v("lift_window", c.lift_window, "px", "corner to 3D: local plane over (2r+1)^2 cloud points");
  v("max_iterations", c.max_iterations, "", "Levenberg-Marquardt iterations of the refinement");
  v("outlier_mm", c.outlier_mm, "mm",
    "a pose whose RMS corner residual exceeds this is an outlier");
  v("outlier_px", c.outlier_px, "px", "same for reprojection residuals");
  v("similar_rotation_deg", c.similar_rotation_deg, "deg",
    "two poses closer than this in rotation ...");
  v("similar_translation_mm", c.similar_translation_mm, "mm",
    "... and this in translation are reported as too similar");
  v("min_axis_spread", c.min_axis_spread, "",
    "rotation axes of the pose pairs must span 2D: 2nd/1st eigenvalue at least this");
  v("min_corners", c.min_corners, "", "a capture with fewer detected corners is not used");
}
/// Throws std::invalid_argument naming the key.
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
  std::string name;
  int corners = 0;
  double rms_mm = 0, max_mm = 0;     ///< 3D corner residuals (when the pose has 3D corners)
  double rms_px = 0, max_px = 0;     ///< reprojection residuals (when it has pixels)
  double pose_mm = 0, pose_deg = 0;  ///< measured T_cam_board against the solved chain
  bool outlier = false;
};

/// Rotation diversity of a pose set.
struct RotationDiversity {
  double max_pair_deg = 0, mean_pair_deg = 0;  ///< relative rotations between all pose pairs
  double axis_spread = 0;      ///< 2nd / 1st eigenvalue of the pair rotation axes' scatter
  int pairs_used = 0;          ///< pairs inside [min, max]_pair_rotation_deg
  int poses_used_initial = 0;  ///< poses kept for OpenCV's initial estimate
};

struct HandEyeResult {
  Eigen::Isometry3d T_rob_cam = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d T_flange_board = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d initial_T_rob_cam = Eigen::Isometry3d::Identity();  ///< OpenCV's
  std::string initial_method;
  std::string residual;  ///< "3d" or "reprojection"
  std::vector<PoseResidual> poses;
  double mean_mm = 0, max_mm = 0, mean_px = 0, max_px = 0;  ///< over poses' RMS / max
  double mean_pose_deg = 0, max_pose_deg = 0, mean_pose_mm = 0, max_pose_mm = 0;
  int iterations = 0;
  RotationDiversity diversity;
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
  Eigen::Isometry3d T_rob_cam = Eigen::Isometry3d::Identity();
  double error_mm = 0, error_deg = 0;  ///< T_rob_cam against the reference
  double rms_mm = 0;                   ///< 3D corner RMS through the method's chain (0: no 3D)
  std::string failure;                 ///< why the method gave no result
};
std::vector<MethodComparison> compareMethods(const std::vector<Observation>& observations,
                                             const HandEyeConfig& config,
                                             const std::optional<CameraModel>& camera,
                                             const std::optional<Eigen::Isometry3d>& truth);
/// The comparison as a Markdown table.
std::string methodsMarkdown(const std::vector<MethodComparison>& rows, bool against_truth);

/// The names accepted by openCvHandEye, in OpenCV's order.
std::vector<std::string> openCvMethods();

/// Rotation diversity and the pose filter of the initial estimate (indices of kept poses).
RotationDiversity rotationDiversity(const std::vector<Observation>& observations,
                                    const HandEyeConfig& config,
                                    std::vector<std::size_t>* kept = nullptr);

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

/// Intrinsics of an organized cloud estimated from its points (u = fx x / z + cx, ...; least
/// squares over the finite points). Throws std::runtime_error for too few points.
Intrinsics intrinsicsFromCloud(const Cloud& organized);

// ---------------------------------------------------------------------------------------------
// Synthetic datasets with known truth

struct SyntheticCalibrationConfig {
  int poses = 15;
  std::uint64_t seed = 1;
  double noise_mm = 0.1;       ///< depth noise of the PCDs along the ray, and of `points`
  double noise_px = 0.0;       ///< noise of `pixels` (corner sets; renders are not blurred)
  double max_tilt_deg = 35.0;  ///< board tilt away from facing the camera
  double max_spin_deg = 60.0;  ///< rotation of the board about the camera's view axis
  int downscale = 1;           ///< render at 1920x1200 / downscale
  BoardConfig board;
  /// Truth: the camera 1 m above the bin floor over robot (800, 0), looking down (the cell's
  /// default), and the board 60 mm in front of the flange.
  Eigen::Isometry3d T_rob_cam = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d T_flange_board = Eigen::Isometry3d::Identity();
  SyntheticCalibrationConfig();
};

struct SyntheticCalibration {
  CameraModel camera;
  std::vector<Observation> observations;  ///< exact T_rob_flange; noisy pixels and points;
                                          ///< T_cam_board fitted from them
  std::vector<Eigen::Isometry3d> T_cam_board_true;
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
