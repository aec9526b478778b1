#pragma once
/// \file pixel_grid.hpp
/// Neighbour searches in pixel windows for points that came from one camera grid, in any order
/// and any subset (a cluster, the scene after plane removal). Each point is put back at the
/// pixel nearest its projection through the grid's intrinsics; e, the worst distance of a
/// projection from its pixel, is measured (at most half a pixel, next to nothing for points of
/// that grid). A point q within r of p = (x, y, z) then lies within
/// fx r sqrt(x^2 + z^2) / (z (z - r)) + 2e columns of p's pixel (rows likewise with fy, y):
/// x_q/z_q - x/z = ((x_q - x) z - x (z_q - z)) / (z z_q), whose numerator is at most
/// r sqrt(x^2 + z^2) (Cauchy-Schwarz), and z_q >= z - r. A window of that size holds every
/// neighbour, so the searches give exactly what a k-d tree gives, without building one.
/// Also the grid's own intrinsics, estimated from an organized cloud (estimateIntrinsics).

#include <algorithm>
#include <array>
#include <cstddef>
#include <optional>
#include <vector>

#include "cloud/types.hpp"

namespace binpick {

class PixelGrid {
 public:
  /// Places the finite points of `cloud` (which must outlive this). ok() is false when two
  /// points fall on one pixel, a depth is not positive or a point projects outside the grid.
  PixelGrid(const Cloud& cloud, const Intrinsics& K);
  bool ok() const { return ok_; }
  /// The worst distance of a point's projection from the centre of its pixel.
  double rounding() const { return rounding_; }
  /// The half sizes (columns, rows) of the window around point i that holds every point
  /// within r of it; false when no window of at most `max_half` pixels can (depth <= r).
  bool window(std::size_t i, double r, int max_half, std::array<int, 2>& half) const;
  /// Calls f(j) for every point j of the window of half sizes `half` around point i (i too).
  template <class F>
  void visit(std::size_t i, const std::array<int, 2>& half, F&& f) const {
    const int u = pixel_[i][0], v = pixel_[i][1];
    const int a0 = std::max(u - half[0], 0), a1 = std::min(u + half[0], w_ - 1);
    const int b0 = std::max(v - half[1], 0), b1 = std::min(v + half[1], h_ - 1);
    for (int b = b0; b <= b1; ++b) {
      const int* row = image_.data() + static_cast<std::size_t>(b) * static_cast<std::size_t>(w_);
      for (int a = a0; a <= a1; ++a)
        if (row[a] >= 0) f(static_cast<std::size_t>(row[a]));
    }
  }
  /// The k nearest points to point i (itself among them), nearest first, as a k-d tree's
  /// k-nearest search gives them (ties in any order): rings of pixels around i until the bound
  /// of the k-th distance fits. Returns the rings visited, 0 when `max_half` rings are not
  /// enough (the buffers then hold nothing useful).
  int nearestK(std::size_t i, std::size_t k, int max_half, std::vector<std::size_t>& indices,
               std::vector<float>& squared_distances) const;

  /// The k nearest points to any point q (not one of the grid's) within sqrt(squared_radius),
  /// nearest first, as PointIndex::nearestKWithin gives them (ties in any order): rings around
  /// the pixel of q's projection until the bound of the k-th distance, or of the radius, fits.
  /// Indices into the cloud and squared distances go to caller buffers with room for k, their
  /// number to n. Returns the rings visited (the window's rings when its blocks' depths show
  /// that no point lies within the radius), 0 when the grid cannot answer (q not in front of
  /// the camera, or more than `max_half` rings needed): ask a k-d tree then.
  int nearestKWithin(const Eigen::Vector3f& q, std::size_t k, double squared_radius, int max_half,
                     std::size_t* indices, float* squared_distances, std::size_t& n) const;

  /// Squared distance as nanoflann's L2_Simple computes it: ((0 + dx^2) + dy^2) + dz^2 in
  /// float, so that comparisons with a tree's radius decide alike.
  static float squaredDistance(const Point& p, const Point& q) {
    const float dx = p.x - q.x, dy = p.y - q.y, dz = p.z - q.z;
    float d = dx * dx;
    d += dy * dy;
    d += dz * dz;
    return d;
  }

 private:
  template <bool WithIndices>
  int rings(std::size_t i, std::size_t k, int max_half, std::size_t* indices, float* distances,
            std::size_t& n) const;
  const Cloud* cloud_;
  Intrinsics K_;
  int u0_ = 0, v0_ = 0, w_ = 0, h_ = 0;    ///< the occupied pixels' bounding box
  std::vector<int> image_;                 ///< point index per pixel of the box, -1 for none
  std::vector<std::array<int, 2>> pixel_;  ///< each point's pixel in the box (-1 when not finite)
  /// Blocks of kBlock x kBlock pixels of the box: the nearest and farthest depth of their
  /// points (+inf / -inf for none). A point within r of q has a depth within r of q's, so a
  /// window whose blocks all lie deeper or nearer than that holds no such point: a search that
  /// would find nothing (a model point over a hole or off the part) reads a few blocks, not
  /// every pixel of its window.
  static constexpr int kBlock = 8;
  int block_w_ = 0;
  std::vector<std::array<float, 2>> block_depth_;
  double rounding_ = 0;
  double margin_ = 1.001;  ///< 2 rounding() + 1e-3 (for the rounding of the bound itself)
  bool ok_ = false;
};

/// Pinhole intrinsics of an organized cloud by least squares on u = fx * x/z + cx (and v), or
/// nothing when the cloud is unorganized, too sparse, or not a pinhole image (residual > 0.5 px).
std::optional<Intrinsics> estimateIntrinsics(const Cloud& organized);

/// PixelGrid::nearestK's distances for point i of an organized cloud, which is its own grid
/// (point (a, b) at index b * width + a, NaN for none), without building a PixelGrid:
/// `rounding` is the grid's worst distance of a point's projection through K from its pixel.
int nearestKOnOrganized(const Cloud& organized, const Intrinsics& K, double rounding, std::size_t i,
                        std::size_t k, int max_half, std::vector<float>& squared_distances);

}  // namespace binpick
