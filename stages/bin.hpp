#pragma once
/// \file bin.hpp
/// The bin taught once from a capture of the empty bin: its floor, its four walls and the box
/// inside them, in the camera frame. A taught bin replaces two guesses the localization makes
/// on every frame without one: the crop box follows from the bin's inside, and plane removal
/// (step 5) only refines the taught floor instead of taking the largest RANSAC plane of the frame
/// for it. Without a taught bin, parts that show large coplanar faces (plates, rings on end,
/// brackets side by side) hold the largest plane, which is then removed as the floor, and every
/// true pose "lies through the floor" (verify.max_penetration) and is rejected.

#include <array>
#include <string>

#include "cloud/types.hpp"
#include "core/describe.hpp"
#include "stages/preprocess.hpp"

namespace binpick {

/// A plane n . p + d = 0 in the camera frame (mm) with a unit normal n. Its signed distance
/// n . p + d is positive on the side n points to: for the floor, towards the camera (up out of
/// the bin); for a wall, into the bin.
struct BinPlane {
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();
  double d = 0;
  /// Signed distance of `p` (mm).
  double distance(const Eigen::Vector3d& p) const { return normal.dot(p) + d; }
  /// The plane as PCL's and removePlanes' (a, b, c, d).
  Eigen::Vector4d coefficients() const { return {normal.x(), normal.y(), normal.z(), d}; }
};
template <class V>
void describe(V& v, BinPlane& c) {
  BINPICK_KEY(v, c, normal, "", Range{-1, 1},
              "unit normal, camera frame: the floor's towards the camera, a wall's into the bin");
  // A bin within 100 m of the camera: the cloud ranges of cloud/types.hpp.
  BINPICK_KEY(v, c, d, "mm", Range{-1e5, 1e5}, "offset: normal . p + d = 0 on the plane");
}
/// A given normal is unit length (within 1e-3): the distances are in mm.
void check(const BinPlane& c);

/// The taught bin. Walls 1 and 2 face each other, as do walls 3 and 4; 1 and 3 are the walls
/// with the most points of the capture. `inside_min`/`inside_max` is the crop box: the bounding
/// box, in the camera frame, of the bin's inside from `margin_mm` below the floor up to twice the
/// wall height above it, the walls moved `margin_mm` inwards. The bin is taught when the floor's
/// normal is not zero.
struct BinModel {
  BinPlane floor, wall_1, wall_2, wall_3, wall_4;
  Eigen::Vector3d inside_min = Eigen::Vector3d::Zero();
  Eigen::Vector3d inside_max = Eigen::Vector3d::Zero();
  double margin_mm = 0;
  double wall_height_mm = 0;

  bool taught() const { return floor.normal.squaredNorm() > 0; }
  std::array<const BinPlane*, 4> walls() const { return {&wall_1, &wall_2, &wall_3, &wall_4}; }
  /// Whether `p` lies inside the walls (each at least margin_mm away), no more than margin_mm
  /// below the floor and inside the crop box.
  bool inside(const Eigen::Vector3d& p) const;
};
template <class V>
void describe(V& v, BinModel& c) {
  BINPICK_SECTION(v, c, floor, "the bin floor (taught: normal not zero)");
  BINPICK_SECTION(v, c, wall_1, "a wall, normal into the bin");
  BINPICK_SECTION(v, c, wall_2, "the wall opposite wall_1");
  BINPICK_SECTION(v, c, wall_3, "a wall across wall_1");
  BINPICK_SECTION(v, c, wall_4, "the wall opposite wall_3");
  BINPICK_KEY(v, c, inside_min, "mm", Range{-1e5, 1e5},
              "crop box of the bin's inside, lower corner, camera frame");
  BINPICK_KEY(v, c, inside_max, "mm", Range{-1e5, 1e5},
              "crop box of the bin's inside, upper corner, camera frame");
  // Up to a metre: a bin of a few metres seen from a few metres.
  BINPICK_KEY(v, c, margin_mm, "mm", Range{0, 1000},
              "points closer than this to a wall, or farther below the floor, are cropped");
  BINPICK_KEY(v, c, wall_height_mm, "mm", Range{0, 10000},
              "the walls' height above the floor (their highest points in the capture)");
}
/// A taught bin has unit normals, four walls and a box that is not empty; an untaught one
/// gives no walls.
void check(const BinModel& c);

/// The `localize.bin` section: the taught bin (from a file `binpick teach --empty-bin` wrote, or
/// its keys inline) and how each frame refines its floor.
struct BinConfig {
  std::string file;
  BinModel model;
  double refine_distance_mm = 3.0;
  double refine_angle_deg = 3.0;
};
template <class V>
void describe(V& v, BinConfig& c) {
  BINPICK_KEY(v, c, file, "", Path{Path::File, Path::Optional},
              "YAML with a `bin:` section (binpick teach --empty-bin); its keys replace the "
              "taught bin's keys given here");
  describe(v, c.model);  // the taught bin's keys sit in this section itself
  // A few mm: the floor does not move by more between frames; a part thinner than this would
  // be taken for the floor.
  BINPICK_KEY(v, c, refine_distance_mm, "mm", Range{0.01, 100},
              "each frame refines the floor on the points this close to the taught one (keep it "
              "below the thinnest part)");
  BINPICK_KEY(v, c, refine_angle_deg, "deg", Range{0.01, 90},
              "... with a normal this close to the taught one");
}
/// The taught bin's rules (check(const BinModel&)).
void check(const BinConfig& c);

/// What a cell or a tool says once when its localization has no taught bin.
inline std::string untaughtBinWarning() {
  return "localize.bin: no taught bin, so each frame's largest plane is taken for the bin floor; "
         "parts with large coplanar faces can be taken for it and then every pose is rejected "
         "(teach the bin once: binpick teach --empty-bin CAPTURE --out bin.yaml, then "
         "localize.bin.file: bin.yaml)";
}

/// How teachBin() judges a capture. Every distance is a multiple of the capture's own point
/// spacing s (the median distance of neighbouring pixels, or of nearest neighbours in an
/// unorganized cloud): at 1 m a Zivid One+ samples 0.36 mm, the same grid at a third of the
/// resolution 1.1 mm, and a tolerance in mm that suits one would be wrong for the other.
struct TeachBinConfig {
  double plane_distance_spacings = 2.0;
  double facing_deg = 45.0;
  double min_floor_fraction = 0.3;
  double wall_angle_deg = 5.0;
  double min_wall_fraction = 0.002;
  double margin_spacings = 5.0;
  double parts_height_spacings = 4.0;
  double max_parts_fraction = 0.001;
  int max_iterations = 1000;
  int sample_points = 50000;
};
template <class V>
void describe(V& v, TeachBinConfig& c) {
  BINPICK_KEY(v, c, plane_distance_spacings, "spacings", Range{0.5, 100},
              "RANSAC inlier distance of the floor and the walls (with 0.15 mm noise, 2 s is "
              "more than 4 sigma at full resolution)");
  BINPICK_KEY(v, c, facing_deg, "deg", Range{0, 90},
              "the floor's normal within this of the line of sight to its centre");
  BINPICK_KEY(v, c, min_floor_fraction, "", Range{0, 1},
              "the floor holds at least this fraction of the finite points");
  BINPICK_KEY(v, c, wall_angle_deg, "deg", Range{0.1, 45},
              "walls within this of perpendicular to the floor, opposite walls of parallel");
  BINPICK_KEY(v, c, min_wall_fraction, "", Range{0, 1},
              "a wall holds at least this fraction of the finite points (seen at a grazing "
              "angle, walls hold few)");
  BINPICK_KEY(v, c, margin_spacings, "spacings", Range{0, 1000},
              "the inside box stays this far from the walls and reaches this far below the floor");
  BINPICK_KEY(v, c, parts_height_spacings, "spacings", Range{0.5, 1000},
              "a point inside the walls this high above the floor (or 8 times the floor's RMS "
              "residual, if more) is not floor");
  BINPICK_KEY(v, c, max_parts_fraction, "", Range{0, 1},
              "more such points than this fraction of the inside: parts in the empty bin (a "
              "60 x 30 mm part covers 0.9 % of a 560 x 360 mm floor)");
  BINPICK_KEY(v, c, max_iterations, "", Range{1, 100000}, "RANSAC iterations per plane");
  BINPICK_KEY(v, c, sample_points, "", Range{100, 1e8},
              "RANSAC runs on every n-th point, at most this many; inliers are counted on all");
}

/// What teachBin() measured, for the report.
struct TeachBinReport {
  double spacing_mm = 0;                     ///< the capture's point spacing s
  std::size_t points = 0;                    ///< finite points
  std::size_t floor_points = 0;              ///< within the plane distance of the floor
  double floor_rms_mm = 0;                   ///< RMS distance of those from the fitted floor
  std::array<std::size_t, 4> wall_points{};  ///< of wall_1 .. wall_4
  std::size_t inside_points = 0;             ///< inside the walls and the box
  std::size_t raised_points = 0;             ///< of those, above the parts height
  double parts_height_mm = 0;
};

/// Teaches the bin from a capture of it empty (mm, camera frame): the floor is the largest
/// RANSAC plane (Fischler & Bolles 1981; PCL's SACMODEL_PLANE) whose normal faces the camera,
/// refitted by least squares on its inliers; the walls are RANSAC planes parallel to the floor's
/// normal (SACMODEL_PARALLEL_PLANE) among the points above it, the largest two pairs of opposite
/// ones, perpendicular to each other. Throws std::invalid_argument naming what is wrong: no
/// finite point, no floor, fewer than four walls, or parts in the bin (more than
/// max_parts_fraction of the points inside lie above the floor).
BinModel teachBin(const Cloud& empty_bin, const TeachBinConfig& config = {},
                  TeachBinReport* report = nullptr);

/// Step 3 with a taught bin: the finite points inside it (BinModel::inside) and inside `crop`
/// (when enabled). `keep_organized` as cropBox.
CloudPtr cropToBin(const Cloud& in, const BinModel& bin, const CropBoxConfig& crop,
                   bool keep_organized = false);

/// Step 5 with a taught bin: the floor is refined by RANSAC (SACMODEL_PERPENDICULAR_PLANE, axis
/// the taught normal, eps_angle refine_angle_deg) on the points within refine_distance_mm of
/// the taught floor only, so that no part face farther from it can be taken for the floor. The
/// refined plane is used when most (half) of those points lie on it and it stays within the two
/// tolerances, else the taught one. Its points (within plane.distance_mm) are removed; the walls
/// are left to the crop. Nothing is removed when plane.enabled is false.
PlaneRemovalResult removeBinFloor(const Cloud& in, const BinConfig& bin, const PlaneConfig& plane);

}  // namespace binpick
