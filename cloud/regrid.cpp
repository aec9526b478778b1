#include "cloud/regrid.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <stdexcept>
#include <vector>

namespace binpick {

void check(const SceneGridConfig& c) {
  const bool any = c.fx > 0 || c.fy > 0 || c.cx > 0 || c.cy > 0 || c.width > 0 || c.height > 0;
  if (!any) return;
  const std::pair<const char*, bool> missing[] = {
      {"fx", c.fx > 0}, {"fy", c.fy > 0}, {"width", c.width > 0}, {"height", c.height > 0}};
  for (const auto& [key, ok] : missing)
    if (!ok)
      throw KeyError(key,
                     "the intrinsics are given together (fx fy cx cy width height) or all "
                     "left 0 (estimated from the points)");
}

std::optional<Intrinsics> givenIntrinsics(const SceneGridConfig& c) {
  if (!(c.fx > 0 && c.fy > 0 && c.width > 0 && c.height > 0)) return std::nullopt;
  Intrinsics k;
  k.fx = c.fx;
  k.fy = c.fy;
  k.cx = c.cx;
  k.cy = c.cy;
  k.width = c.width;
  k.height = c.height;
  return k;
}

namespace {

constexpr int kMaxSide = 20000;  // the largest image a grid is made for (as scene.grid.width)

/// f and c of u = f a + c from sorted viewing directions `a` that lie on a lattice (the columns
/// of a camera image), the smallest lattice index at u = 0 of the sample. False when they do not.
bool latticeAxis(const std::vector<double>& a, double* f, double* c) {
  const std::size_t n = a.size();
  const double range = a.back() - a.front();
  if (!(range > 0)) return false;
  const double eps = range * 1e-5;  // far above float rounding of x/z, far below a pixel
  std::vector<double> centre;
  std::vector<std::size_t> count;
  for (std::size_t i = 0; i < n; ++i) {
    if (i == 0 || a[i] - a[i - 1] > eps) {
      centre.push_back(0);
      count.push_back(0);
    }
    centre.back() += a[i];
    ++count.back();
  }
  if (centre.size() < 8 || centre.size() * 3 > n) return false;  // not three samples a column
  for (std::size_t k = 0; k < centre.size(); ++k) centre[k] /= static_cast<double>(count[k]);
  std::vector<double> gaps(centre.size() - 1);
  for (std::size_t k = 1; k < centre.size(); ++k) gaps[k - 1] = centre[k] - centre[k - 1];
  std::nth_element(gaps.begin(), gaps.begin() + gaps.size() / 2, gaps.end());
  const double step = gaps[gaps.size() / 2];  // missing columns make a few gaps multiples of it
  if (!(step > 10 * eps)) return false;
  // Lattice index of each cluster, gap by gap (each gap a whole number of steps); then the
  // least-squares line index = f a + c through all of them.
  std::vector<double> index(centre.size(), 0.0);
  for (std::size_t k = 1; k < centre.size(); ++k) {
    const double steps = (centre[k] - centre[k - 1]) / step;
    if (std::abs(steps - std::round(steps)) > 0.1) return false;
    index[k] = index[k - 1] + std::round(steps);
  }
  double s0 = 0, s1 = 0, s2 = 0, t1 = 0, t2 = 0;
  for (std::size_t k = 0; k < centre.size(); ++k) {
    s0 += 1;
    s1 += centre[k];
    s2 += centre[k] * centre[k];
    t1 += index[k];
    t2 += centre[k] * index[k];
  }
  const double det = s0 * s2 - s1 * s1;
  if (!(std::abs(det) > 0)) return false;
  *f = (s0 * t2 - s1 * t1) / det;
  *c = (t1 - *f * s1) / s0;
  for (std::size_t k = 0; k < centre.size(); ++k)
    if (std::abs(*f * centre[k] + *c - index[k]) > 0.1) return false;
  return *f > 0;
}

}  // namespace

std::optional<Intrinsics> estimateGridIntrinsics(const Cloud& cloud, GridEstimate* how) {
  std::vector<double> a, b;
  a.reserve(cloud.size());
  b.reserve(cloud.size());
  for (const auto& p : cloud) {
    if (!pcl::isFinite(p)) continue;
    if (!(p.z > 0)) return std::nullopt;
    a.push_back(static_cast<double>(p.x) / p.z);
    b.push_back(static_cast<double>(p.y) / p.z);
  }
  const std::size_t n = a.size();
  if (n < 100) return std::nullopt;
  const auto [amin, amax] = std::minmax_element(a.begin(), a.end());
  const auto [bmin, bmax] = std::minmax_element(b.begin(), b.end());
  const double a0 = *amin, a1 = *amax, b0 = *bmin, b1 = *bmax;

  // A sample of up to 50000 points, evenly spread over the list, finds the lattice.
  const std::size_t stride = std::max<std::size_t>(1, n / 50000);
  std::vector<double> sa, sb;
  for (std::size_t i = 0; i < n; i += stride) {
    sa.push_back(a[i]);
    sb.push_back(b[i]);
  }
  std::sort(sa.begin(), sa.end());
  std::sort(sb.begin(), sb.end());
  Intrinsics k;
  GridEstimate used = GridEstimate::Lattice;
  if (!latticeAxis(sa, &k.fx, &k.cx) || !latticeAxis(sb, &k.fy, &k.cy)) {
    // No lattice: one pixel per mean spacing, sqrt(covered area / points), the area counted
    // in cells of about four points each.
    used = GridEstimate::Spacing;
    const double wa = a1 - a0, wb = b1 - b0;
    if (!(wa > 0) || !(wb > 0)) return std::nullopt;
    const int cells = std::clamp(static_cast<int>(std::sqrt(n / 4.0)), 4, 512);
    std::vector<unsigned char> occupied(static_cast<std::size_t>(cells) * cells, 0);
    for (std::size_t i = 0; i < n; ++i) {
      const int ci = std::min(cells - 1, static_cast<int>((a[i] - a0) / wa * cells));
      const int cj = std::min(cells - 1, static_cast<int>((b[i] - b0) / wb * cells));
      occupied[static_cast<std::size_t>(cj) * cells + ci] = 1;
    }
    std::size_t full = 0;
    for (unsigned char o : occupied) full += o;
    const double area = static_cast<double>(full) * (wa / cells) * (wb / cells);
    k.fx = k.fy = 1.0 / std::sqrt(area / static_cast<double>(n));
    k.cx = -k.fx * a0;
    k.cy = -k.fy * b0;
  }
  // The grid spans the points: the leftmost and topmost pixels are 0.
  const double umin = std::round(k.fx * a0 + k.cx), vmin = std::round(k.fy * b0 + k.cy);
  k.cx -= umin;
  k.cy -= vmin;
  const double w = std::round(k.fx * a1 + k.cx) + 1, h = std::round(k.fy * b1 + k.cy) + 1;
  if (!(w >= 1 && w <= kMaxSide && h >= 1 && h <= kMaxSide)) return std::nullopt;
  k.width = static_cast<int>(w);
  k.height = static_cast<int>(h);
  if (how) *how = used;
  return k;
}

RegridResult regridCloud(const Cloud& cloud, const SceneGridConfig& config,
                         const std::string& name) {
  const std::string refuse = name + ": cannot be placed on a camera grid: ";
  RegridResult r;
  std::size_t behind = 0;
  for (const auto& p : cloud) {
    if (!pcl::isFinite(p)) continue;
    ++r.points;
    behind += !(p.z > 0);
  }
  if (behind > 0)
    throw std::runtime_error(
        refuse + std::to_string(behind) + " of " + std::to_string(r.points) +
        " points lie at or behind the camera plane (z <= 0), which no camera at the origin "
        "sees (points in a robot or world frame, or fused from several viewpoints?); binpick "
        "needs scene points in the frame of the camera that took them");
  const auto given = givenIntrinsics(config);
  if (given) {
    r.intrinsics = *given;
  } else {
    const auto k = estimateGridIntrinsics(cloud, &r.how);
    if (!k)
      throw std::runtime_error(refuse + "its camera's intrinsics cannot be estimated from " +
                               std::to_string(r.points) +
                               " points (100 or more, spanning at most 20000 pixels a side); "
                               "give scene.grid fx fy cx cy width height");
    r.intrinsics = *k;
    r.estimated = true;
  }
  const Intrinsics& K = r.intrinsics;
  const std::size_t pixels = static_cast<std::size_t>(K.width) * K.height;
  constexpr std::size_t kNone = std::numeric_limits<std::size_t>::max();
  std::vector<float> nearest(pixels, std::numeric_limits<float>::infinity());
  std::vector<std::size_t> pixel(cloud.size(), kNone);
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const Point& p = cloud[i];
    if (!pcl::isFinite(p)) continue;
    const double u = std::round(K.fx * p.x / p.z + K.cx), v = std::round(K.fy * p.y / p.z + K.cy);
    if (!(u >= 0 && u < K.width && v >= 0 && v < K.height)) {
      ++r.outside;
      continue;
    }
    const std::size_t at = static_cast<std::size_t>(v) * K.width + static_cast<std::size_t>(u);
    pixel[i] = at;
    nearest[at] = std::min(nearest[at], p.z);
  }
  r.cloud = std::make_shared<Cloud>(K.width, K.height, Point(NAN, NAN, NAN));
  r.cloud->is_dense = false;
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    if (pixel[i] == kNone) continue;
    const Point& p = cloud[i];
    const float z0 = nearest[pixel[i]];
    if (p.z - z0 > config.hidden_mm) {
      ++r.hidden;
    } else if (p.z == z0) {
      Point& q = (*r.cloud)[pixel[i]];
      if (!pcl::isFinite(q)) {
        q = p;
        ++r.placed;
      }
    }
  }
  char share[160];
  if (static_cast<double>(r.hidden) > config.max_hidden_fraction * r.points) {
    std::snprintf(share, sizeof share,
                  "%zu of %zu points (%.1f %%) lie more than %g mm behind a nearer point of their "
                  "pixel",
                  r.hidden, r.points, 100.0 * r.hidden / r.points, config.hidden_mm);
    throw std::runtime_error(refuse + share +
                             ", as points seen from several viewpoints do; one camera cannot "
                             "have seen them (scene.grid.max_hidden_fraction " +
                             std::to_string(config.max_hidden_fraction) + ")");
  }
  if (static_cast<double>(r.outside) > config.max_outside_fraction * r.points) {
    std::snprintf(share, sizeof share, "%zu of %zu points project beyond the %dx%d image of",
                  r.outside, r.points, K.width, K.height);
    throw std::runtime_error(refuse + share +
                             " the intrinsics scene.grid gives (are they its camera's?)");
  }
  r.cloud->sensor_origin_ = cloud.sensor_origin_;
  r.cloud->sensor_orientation_ = cloud.sensor_orientation_;
  return r;
}

}  // namespace binpick
