#pragma once
/// \file board.hpp
/// The calibration board: its configuration and checks, the corner model in the board frame,
/// corner detection in a grey image, and the printed board as a texture for synthetic renders
/// (defined in board.cpp).
///
/// Units: mm inside; pixel centres at integer coordinates.

#include <Eigen/Geometry>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "core/describe.hpp"

namespace binpick {

/// The calibration board. Checkerboard: `squares_x` x `squares_y` squares (the thesis' Zivid
/// board: 9 x 6 squares of 20 mm, i.e. 8 x 5 inner corners); the square at the printed top-left
/// is black, and an odd + even square count makes the corner order unique. ChArUco: OpenCV 4.6
/// contrib `cv::aruco::CharucoBoard::create(squares_x, squares_y, square, marker, dictionary)`.
/// Board frame: origin at the centre of the inner-corner grid, x along a row of corners, y along
/// a column, z = x cross y (into the board when its printed face looks at the camera).
struct BoardConfig {
  std::string type = "checkerboard";
  int squares_x = 9;
  int squares_y = 6;
  double square_mm = 20.0;
  double marker_mm = 15.0;
  std::string dictionary = "DICT_5X5_100";
  double margin_mm = 20.0;
};
/// The board's config keys with their units and help texts, for the config visitors of
/// core/config_io.hpp (YamlLoader, YamlWriter, MarkdownWriter).
/// Ranges: 3 squares make the smallest board with an inner corner grid; a printed board's
/// squares are 1 mm to 1 m; the dictionaries are OpenCV's (board.cpp).
template <class V>
void describe(V& v, BoardConfig& c) {
  BINPICK_KEY(v, c, type, "", OneOf{"checkerboard", "charuco"},
              "calibration board: checkerboard | charuco");
  BINPICK_KEY(v, c, squares_x, "", Range{3, 100},
              "squares along the board's x axis (Zivid/thesis board: 9)");
  BINPICK_KEY(v, c, squares_y, "", Range{3, 100},
              "squares along the board's y axis (Zivid/thesis board: 6)");
  BINPICK_KEY(v, c, square_mm, "mm", Range{1, 1000}, "side of one square (thesis: 20)");
  BINPICK_KEY(v, c, marker_mm, "mm", Range{0.5, 1000}, "charuco: side of one ArUco marker");
  BINPICK_KEY(v, c, dictionary, "",
              OneOf{"DICT_4X4_50", "DICT_4X4_100", "DICT_4X4_250", "DICT_4X4_1000", "DICT_5X5_50",
                    "DICT_5X5_100", "DICT_5X5_250", "DICT_5X5_1000", "DICT_6X6_50", "DICT_6X6_100",
                    "DICT_6X6_250", "DICT_6X6_1000", "DICT_7X7_50", "DICT_7X7_100", "DICT_7X7_250",
                    "DICT_7X7_1000", "DICT_ARUCO_ORIGINAL"},
              "charuco: ArUco dictionary, e.g. DICT_5X5_100, DICT_4X4_50");
  BINPICK_KEY(v, c, margin_mm, "mm", Range{0, 1000},
              "white border around the squares (synthetic renders)");
}
/// A checkerboard whose corner order is ambiguous (the same turned by 180 degrees, or square),
/// a ChArUco marker not smaller than its square: KeyError naming the key.
void check(const BoardConfig& board);
/// The ranges and check() for a board built or changed in code (a loaded one has been checked):
/// throws std::invalid_argument naming the key.
void validate(const BoardConfig& board);

/// Inner corners in the board frame (z = 0, mm); a corner's id is its index.
std::vector<Eigen::Vector3d> boardCorners(const BoardConfig& board);

/// Corners found in one image.
struct BoardDetection {
  std::vector<int> ids;                 ///< ids into boardCorners()
  std::vector<Eigen::Vector2d> pixels;  ///< sub-pixel positions, pixel centres at integers
  std::string reason;                   ///< why nothing was found (empty when found)
  /// True when at least one corner was found.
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
  /// A above: texture pixel = board_to_px * (x, y, 1), board frame in mm.
  Eigen::Matrix<double, 2, 3> board_to_px = Eigen::Matrix<double, 2, 3>::Zero();
  Eigen::AlignedBox2d extent;  ///< the physical board, board frame, mm
};
/// Draws the board (squares and margin) at `px_per_mm` pixels per mm. Validates the board first
/// (std::invalid_argument); throws std::runtime_error when a ChArUco drawing is not detected
/// again in itself.
BoardTexture boardTexture(const BoardConfig& board, double px_per_mm = 8.0);

}  // namespace binpick
