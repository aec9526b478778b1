/// \file mixed_pixels.cpp
/// removeMixedPixels (preprocess.hpp): the steepness of each pixel's row and column neighbours
/// seen along its own ray.

#include <cmath>

#include "stages/preprocess.hpp"

namespace binpick {

namespace {

/// Depth along the ray `r` (unit) from p to q, and the spacing across it.
struct Step {
  double along = 0;
  double lateral = 0;
};

Step step(const Eigen::Vector3d& p, const Eigen::Vector3d& r, const Point& q) {
  const Eigen::Vector3d d = Eigen::Vector3d(q.x, q.y, q.z) - p;
  Step s;
  s.along = d.dot(r);
  s.lateral = (d - s.along * r).norm();
  return s;
}

bool finite(const Point& q) { return std::isfinite(q.x) && std::isfinite(q.y) && std::isfinite(q.z); }

}  // namespace

CloudConstPtr removeMixedPixels(const CloudConstPtr& organized, const MixedPixelConfig& config,
                                std::size_t* removed) {
  if (removed) *removed = 0;
  if (!config.enabled || !organized || !organized->isOrganized() || organized->width < 3 ||
      organized->height < 3 ||
      organized->size() != static_cast<std::size_t>(organized->width) * organized->height)
    return organized;
  const double steep = std::tan(config.max_incidence_deg * M_PI / 180.0);
  const Cloud& c = *organized;
  const int w = static_cast<int>(c.width), h = static_cast<int>(c.height);
  // Both neighbours steeper than the camera can see: between the two sides of an edge, or
  // beside another mixed pixel (both sides of an edge can be mixed, in either order), or a
  // lone spike.
  const auto between = [&](const Eigen::Vector3d& p, const Eigen::Vector3d& r, const Point& a,
                           const Point& b) {
    if (!finite(a) || !finite(b)) return false;
    const Step sa = step(p, r, a), sb = step(p, r, b);
    return std::abs(sa.along) > steep * sa.lateral && std::abs(sb.along) > steep * sb.lateral;
  };
  std::vector<std::size_t> mixed;
  for (int v = 0; v < h; ++v)
    for (int u = 0; u < w; ++u) {
      const Point& q = c.at(u, v);
      if (!finite(q)) continue;
      const Eigen::Vector3d p(q.x, q.y, q.z);
      const double n = p.norm();
      if (n <= 0) continue;
      const Eigen::Vector3d r = p / n;
      const bool row = u > 0 && u + 1 < w && between(p, r, c.at(u - 1, v), c.at(u + 1, v));
      const bool col = !row && v > 0 && v + 1 < h && between(p, r, c.at(u, v - 1), c.at(u, v + 1));
      if (row || col) mixed.push_back(static_cast<std::size_t>(v) * w + u);
    }
  if (removed) *removed = mixed.size();
  if (mixed.empty()) return organized;
  auto out = std::make_shared<Cloud>(c);
  out->is_dense = false;
  for (const std::size_t i : mixed) (*out)[i] = Point(NAN, NAN, NAN);
  return out;
}

}  // namespace binpick
