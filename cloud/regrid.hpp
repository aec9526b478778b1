#pragma once
/// \file regrid.hpp
/// Puts an unorganized scene cloud back onto the pixel grid of the camera that saw it, so that
/// every organized fast path (pixel-window neighbourhoods, clustering, visibility) applies.
///
/// A camera at the origin looking along +z sees point p in pixel (u, v) = (fx x/z + cx,
/// fy y/z + cy) (pinhole model). Given the intrinsics, each point goes to its pixel, the nearest
/// to the camera where several fall in one, NaN elsewhere. Without them they are estimated from
/// the points (estimateGridIntrinsics). A cloud that no single camera at the origin can have
/// seen (points at or behind the camera plane, or many points hidden behind a nearer surface
/// in their own pixel: a fusion of several views) is refused.

#include <cstddef>
#include <optional>
#include <string>

#include "cloud/types.hpp"
#include "core/describe.hpp"

namespace binpick {

/// The camera that took scene files (`scene.grid`): its intrinsics (all zero: estimated from
/// the points), the depth scale of depth images, and when an unorganized cloud is refused.
struct SceneGridConfig {
  double fx = 0;                        ///< focal length along u, pixels
  double fy = 0;                        ///< focal length along v, pixels
  double cx = 0;                        ///< principal point u, pixels
  double cy = 0;                        ///< principal point v, pixels
  int width = 0;                        ///< image width, pixels
  int height = 0;                       ///< image height, pixels
  double depth_scale_mm = 1.0;          ///< mm per count of a 16-bit depth image
  double hidden_mm = 5.0;               ///< a point this far behind its pixel's nearest is hidden
  double max_hidden_fraction = 0.02;    ///< more hidden points than this: several viewpoints
  double max_outside_fraction = 0.001;  ///< given intrinsics: points beyond the image, at most
};
/// Ranges: focal lengths and image sizes of industrial 3D cameras (a few hundred to 20000 pixels;
/// 0 = unknown); depth scales from 1 um to 1 m per count (Zivid and RealSense write 0.1 to 1 mm);
/// a hidden margin of 0.01 mm to 1 m.
template <class V>
void describe(V& v, SceneGridConfig& c) {
  BINPICK_KEY(v, c, fx, "px", Range{0, 100000},
              "focal length along u of the camera of scene files; all of fx fy cx cy width "
              "height 0 = estimated from the points of an unorganized cloud");
  BINPICK_KEY(v, c, fy, "px", Range{0, 100000}, "focal length along v");
  BINPICK_KEY(v, c, cx, "px", Range{0, 100000}, "principal point u");
  BINPICK_KEY(v, c, cy, "px", Range{0, 100000}, "principal point v");
  BINPICK_KEY(v, c, width, "px", Range{0, 20000}, "image width");
  BINPICK_KEY(v, c, height, "px", Range{0, 20000}, "image height");
  BINPICK_KEY(v, c, depth_scale_mm, "mm", Range{0.001, 1000},
              "millimetres per count of a 16-bit depth image (PNG/TIFF scene); 0 counts are no "
              "return");
  BINPICK_KEY(v, c, hidden_mm, "mm", Range{0.01, 1000},
              "unorganized scene: a point this far behind the nearest point of its pixel is "
              "hidden from the camera");
  BINPICK_KEY(v, c, max_hidden_fraction, "", Range{0, 1},
              "unorganized scene: more hidden points than this share and the cloud is refused "
              "(points from several viewpoints)");
  BINPICK_KEY(v, c, max_outside_fraction, "", Range{0, 1},
              "unorganized scene with given intrinsics: more points beyond the image than this "
              "share and the cloud is refused (the intrinsics are not its camera's)");
}
/// The intrinsics are all given or all zero.
void check(const SceneGridConfig& c);

/// The intrinsics of `c`, or none when they are all zero.
std::optional<Intrinsics> givenIntrinsics(const SceneGridConfig& c);

/// How the intrinsics of a camera grid were estimated.
enum class GridEstimate {
  Lattice,  ///< the viewing directions x/z, y/z lie on a lattice: the camera's own grid
  Spacing,  ///< no lattice: one pixel per mean spacing of the viewing directions
};

/// Intrinsics of a camera at the origin that sees the finite points of `cloud`, from their
/// viewing directions a = x/z, b = y/z. When the a (and b) of a sample of points fall into
/// clusters one lattice step apart (a cloud exported from a camera image: every column of the
/// image shares its a), fx is one over the step and cx puts the leftmost column at u = 0 (a
/// least-squares fit of the lattice index against the cluster centre); else fx = fy = one over
/// the mean spacing of the points (the square root of the area they cover over their count).
/// width and height are those of the points' extent: a border of the image where the camera saw
/// nothing cannot be told from the points, so the grid is the camera's cropped by whole pixels
/// (pixel (u, v) of the camera is (u - u0, v - v0) of it). Returns none for fewer than 100 points
/// or any point at or behind the camera plane.
std::optional<Intrinsics> estimateGridIntrinsics(const Cloud& cloud, GridEstimate* how = nullptr);

struct RegridResult {
  CloudPtr cloud;          ///< organized, width x height of `intrinsics`, NaN where no point
  Intrinsics intrinsics;   ///< given or estimated
  bool estimated = false;  ///< intrinsics estimated from the points
  GridEstimate how = GridEstimate::Lattice;
  std::size_t points = 0;   ///< finite input points
  std::size_t placed = 0;   ///< pixels that got a point
  std::size_t hidden = 0;   ///< points hidden behind a nearer one in their pixel
  std::size_t outside = 0;  ///< points beyond the image (given intrinsics only)
};

/// Puts the finite points of `cloud` onto the camera grid of the intrinsics `config` gives (or
/// estimated ones), one per pixel, the nearest to the camera where several fall in one. Throws
/// std::runtime_error naming `name` when the cloud cannot be placed on a grid: points at or
/// behind the camera plane, more hidden points than max_hidden_fraction, more points beyond
/// the image than max_outside_fraction, or too few points to estimate intrinsics.
RegridResult regridCloud(const Cloud& cloud, const SceneGridConfig& config,
                         const std::string& name);

}  // namespace binpick
