#include "stages/pixel_grid.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#if defined(__SSE2__)
#include <emmintrin.h>
#endif

namespace binpick {

std::optional<Intrinsics> estimateIntrinsics(const Cloud& organized) {
  if (!organized.isOrganized() || organized.width < 8 || organized.height < 8 ||
      organized.size() != static_cast<std::size_t>(organized.width) * organized.height)
    return std::nullopt;  // too small, or its point list does not fill the grid
  // Least squares for u = fx * (x/z) + cx and v = fy * (y/z) + cy over a grid of valid pixels.
  const int step = std::max(1, static_cast<int>(std::sqrt(organized.size() / 20000.0)));
  double su[5] = {0, 0, 0, 0, 0}, sv[5] = {0, 0, 0, 0, 0};  // n, sum a, sum a^2, sum b, sum ab
  std::vector<Eigen::Vector4d> samples;
  for (int v = 0; v < static_cast<int>(organized.height); v += step)
    for (int u = 0; u < static_cast<int>(organized.width); u += step) {
      const auto& p = organized.at(u, v);
      if (!pcl::isFinite(p) || p.z <= 0) continue;
      const double a = p.x / p.z, b = p.y / p.z;
      su[0] += 1; su[1] += a; su[2] += a * a; su[3] += u; su[4] += a * u;
      sv[0] += 1; sv[1] += b; sv[2] += b * b; sv[3] += v; sv[4] += b * v;
      samples.emplace_back(a, b, u, v);
    }
  if (samples.size() < 100) return std::nullopt;
  auto fit = [](const double* s, double& f, double& c) {
    const double det = s[0] * s[2] - s[1] * s[1];
    if (std::abs(det) < 1e-12) return false;
    f = (s[0] * s[4] - s[1] * s[3]) / det;
    c = (s[3] - f * s[1]) / s[0];
    return std::isfinite(f) && f > 0;
  };
  Intrinsics k;
  if (!fit(su, k.fx, k.cx) || !fit(sv, k.fy, k.cy)) return std::nullopt;
  k.width = static_cast<int>(organized.width);
  k.height = static_cast<int>(organized.height);
  double worst = 0;
  for (const auto& s : samples)
    worst = std::max({worst, std::abs(k.fx * s[0] + k.cx - s[2]), std::abs(k.fy * s[1] + k.cy - s[3])});
  if (worst > 0.5) return std::nullopt;  // not a pinhole grid: verification falls back to 3D
  return k;
}

PixelGrid::PixelGrid(const Cloud& cloud, const Intrinsics& K)
    : cloud_(&cloud), K_(K), pixel_(cloud.size(), {-1, -1}) {
  if (!(K.fx > 0) || !(K.fy > 0) || K.width <= 0 || K.height <= 0 ||
      cloud.size() > static_cast<std::size_t>(std::numeric_limits<int>::max()))
    return;
  int umin = K.width, umax = -1, vmin = K.height, vmax = -1;
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const Point& p = cloud[i];
    if (!pcl::isFinite(p)) continue;
    if (!(p.z > 0)) return;
    const double pu = K.fx * p.x / p.z + K.cx, pv = K.fy * p.y / p.z + K.cy;
    const double u = std::round(pu), v = std::round(pv);
    if (!(u >= 0 && u < K.width && v >= 0 && v < K.height)) return;
    rounding_ = std::max({rounding_, std::abs(pu - u), std::abs(pv - v)});
    pixel_[i] = {static_cast<int>(u), static_cast<int>(v)};
    umin = std::min(umin, pixel_[i][0]), umax = std::max(umax, pixel_[i][0]);
    vmin = std::min(vmin, pixel_[i][1]), vmax = std::max(vmax, pixel_[i][1]);
  }
  if (umax < 0) {  // no finite point: an empty grid, nothing to find
    ok_ = true;
    return;
  }
  u0_ = umin, v0_ = vmin, w_ = umax - umin + 1, h_ = vmax - vmin + 1;
  image_.assign(static_cast<std::size_t>(w_) * static_cast<std::size_t>(h_), -1);
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    if (pixel_[i][0] < 0) continue;
    pixel_[i][0] -= u0_, pixel_[i][1] -= v0_;
    int& cell = image_[static_cast<std::size_t>(pixel_[i][1]) * static_cast<std::size_t>(w_) +
                       static_cast<std::size_t>(pixel_[i][0])];
    if (cell >= 0) return;  // two points on one pixel
    cell = static_cast<int>(i);
  }
  margin_ = 2.0 * rounding_ + 1e-3;
  block_w_ = (w_ + kBlock - 1) / kBlock;
  const int block_h = (h_ + kBlock - 1) / kBlock;
  block_depth_.assign(
      static_cast<std::size_t>(block_w_) * static_cast<std::size_t>(block_h),
      {std::numeric_limits<float>::infinity(), -std::numeric_limits<float>::infinity()});
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    if (pixel_[i][0] < 0) continue;
    auto& b = block_depth_[static_cast<std::size_t>(pixel_[i][1] / kBlock) *
                               static_cast<std::size_t>(block_w_) +
                           static_cast<std::size_t>(pixel_[i][0] / kBlock)];
    b[0] = std::min(b[0], cloud[i].z);
    b[1] = std::max(b[1], cloud[i].z);
  }
  ok_ = true;
}

bool PixelGrid::window(std::size_t i, double r, int max_half, std::array<int, 2>& half) const {
  const Point& p = (*cloud_)[i];
  const double z = p.z;
  if (!(z > r)) return false;
  const double scale = r / (z * (z - r));
  const double x = p.x, y = p.y;
  const double hu = K_.fx * scale * std::sqrt(x * x + z * z) + margin_;
  const double hv = K_.fy * scale * std::sqrt(y * y + z * z) + margin_;
  if (!(hu <= max_half && hv <= max_half)) return false;
  half = {static_cast<int>(hu), static_cast<int>(hv)};
  return true;
}

namespace {
/// The ring search behind PixelGrid::nearestK and nearestKOnOrganized: `at(a, b)` is the index
/// of the point at pixel (a, b) of a w x h grid (-1, or a NaN point, for none); the point
/// searched for sits at (u, v).
template <bool WithIndices, class At>
int ringSearch(const Cloud& cloud, const Intrinsics& K, double margin, const Point& p, int u, int v,
               int w, int h, std::size_t k, int max_half, double radius, At&& at,
               std::size_t* best_i, float* best_d, std::size_t& n) {
  n = 0;
  if (k == 0) return 0;
  // The k smallest so far, ascending, by insertion (most offers fail the first comparison).
  // Within the radius, as a k-d tree searches: below the float just above radius^2.
  float worst = std::isfinite(radius) ? std::nextafter(static_cast<float>(radius * radius),
                                                       std::numeric_limits<float>::infinity())
                                      : std::numeric_limits<float>::infinity();
  const auto offer = [&](int j) {
    if (j < 0) return;
    const float d = PixelGrid::squaredDistance(p, cloud[static_cast<std::size_t>(j)]);
    if (!(d < worst)) return;  // also a NaN: no point there
    std::size_t s = n < k ? n++ : k - 1;
    for (; s > 0 && best_d[s - 1] > d; --s) {
      best_d[s] = best_d[s - 1];
      if constexpr (WithIndices) best_i[s] = best_i[s - 1];
    }
    best_d[s] = d;
    if constexpr (WithIndices) best_i[s] = static_cast<std::size_t>(j);
    if (n == k) worst = best_d[k - 1];
  };
  if (u >= 0 && u < w && v >= 0 && v < h) offer(at(u, v));
  const double z = p.z, x = p.x, y = p.y;
  const double reach =
      std::max(K.fx * std::sqrt(x * x + z * z), K.fy * std::sqrt(y * y + z * z)) / z;
  for (int r = 1; r <= max_half; ++r) {
    // The ring's pixels inside the grid (the centre may lie outside it).
    const int a0 = std::max(0, u - r), a1 = std::min(w - 1, u + r);
    if (v - r >= 0 && v - r < h)
      for (int a = a0; a <= a1; ++a) offer(at(a, v - r));
    if (v + r < h && v + r >= 0)
      for (int a = a0; a <= a1; ++a) offer(at(a, v + r));
    const bool left = u - r >= 0 && u - r < w, right = u + r < w && u + r >= 0;
    if (left || right)
      for (int b = std::max(0, v - r + 1); b <= std::min(h - 1, v + r - 1); ++b) {
        if (left) offer(at(u - r, b));
        if (right) offer(at(u + r, b));
      }
    if (u - r <= 0 && v - r <= 0 && u + r >= w - 1 && v + r >= h - 1) return r;  // all seen
    if (n < k && !std::isfinite(radius)) continue;
    // Every point this close has been seen once the window for it fits in r rings.
    const double dist = n < k ? radius : std::sqrt(static_cast<double>(worst));
    if (!(z - dist > 0)) return 0;
    if (reach * dist / (z - dist) + margin < static_cast<double>(r) + 1.0) return r;
  }
  return 0;
}
}  // namespace

template <bool WithIndices>
int PixelGrid::rings(std::size_t i, std::size_t k, int max_half, std::size_t* best_i, float* best_d,
                     std::size_t& n) const {
  const auto at = [this](int a, int b) {
    return image_[static_cast<std::size_t>(b) * static_cast<std::size_t>(w_) +
                  static_cast<std::size_t>(a)];
  };
  return ringSearch<WithIndices>(*cloud_, K_, margin_, (*cloud_)[i], pixel_[i][0], pixel_[i][1], w_,
                                 h_, k, max_half, std::numeric_limits<double>::infinity(), at,
                                 best_i, best_d, n);
}

int PixelGrid::nearestKWithin(const Eigen::Vector3f& q, std::size_t k, double squared_radius,
                              int max_half, std::size_t* indices, float* squared_distances,
                              std::size_t& n) const {
  n = 0;
  if (!ok_ || image_.empty() || !q.allFinite() || !(squared_radius >= 0) || !(q.z() > 0)) return 0;
  const double pu = K_.fx * q.x() / q.z() + K_.cx - u0_, pv = K_.fy * q.y() / q.z() + K_.cy - v0_;
  // Far outside the box: no window of max_half pixels reaches it anyway.
  if (!(std::abs(pu) < 1e6 && std::abs(pv) < 1e6)) return 0;
  const auto at = [this](int a, int b) {
    return image_[static_cast<std::size_t>(b) * static_cast<std::size_t>(w_) +
                  static_cast<std::size_t>(a)];
  };
  // The centre is the pixel nearest q's projection (at most half a pixel from it), and each
  // point's pixel is within rounding() of its own projection.
  const double margin = rounding_ + 0.5 + 1e-3, radius = std::sqrt(squared_radius);
  const int u = static_cast<int>(std::lround(pu)), v = static_cast<int>(std::lround(pv));
  const double z = q.z(), x = q.x(), y = q.y();
  if (z - radius > 0) {
    // The rings that hold every point within the radius (ringSearch's own bound), and whether
    // any block they touch has a point at a depth within the radius of q's (with a slack for
    // the float rounding of the distance test).
    const double reach =
        std::max(K_.fx * std::sqrt(x * x + z * z), K_.fy * std::sqrt(y * y + z * z)) / z;
    const double rings = reach * radius / (z - radius) + margin;
    if (rings <= max_half) {
      const int r = std::max(1, static_cast<int>(std::ceil(rings)));
      const int a0 = std::max(0, u - r), a1 = std::min(w_ - 1, u + r);
      const int b0 = std::max(0, v - r), b1 = std::min(h_ - 1, v + r);
      const float lo = static_cast<float>(z - radius - 1e-3),
                  hi = static_cast<float>(z + radius + 1e-3);
      bool any = false;
      for (int b = b0 / kBlock; b <= b1 / kBlock && !any && a0 <= a1; ++b)
        for (int a = a0 / kBlock; a <= a1 / kBlock; ++a) {
          const auto& d =
              block_depth_[static_cast<std::size_t>(b) * static_cast<std::size_t>(block_w_) +
                           static_cast<std::size_t>(a)];
          if (d[0] <= hi && d[1] >= lo) {
            any = true;
            break;
          }
        }
      if (!any) return r;  // answered: nothing within the radius (n = 0)
    }
  }
  return ringSearch<true>(*cloud_, K_, margin, Point(q.x(), q.y(), q.z()), u, v, w_, h_, k,
                          max_half, radius, at, indices, squared_distances, n);
}

namespace {
/// ringSearch's answer for a point whose k nearest (10 <= k <= 16) lie in its 5 x 5 window,
/// computed without its branches: every pixel of the window goes into a sorted array of the 16
/// smallest squared distances by the branch-free insertion b'[s] = min(b[s], max(b[s-1], d)),
/// in SSE min / max (g++ 12 left the scalar form unvectorized). The insertion sort's data-dependent
/// branches mispredicted on most offers, and this is where the outlier filter spent its time. The
/// result is ringSearch's exactly: after its second ring it holds the k smallest of the same window
/// (ties are equal values), and it stops there under the same bound. False when it would not
/// (fewer than k points in the window, or the k-th too far for the window to vouch for it):
/// the caller then runs ringSearch itself.
bool nearestKInWindow5(const Cloud& organized, const Intrinsics& K, double margin, std::size_t i,
                       std::size_t k, float* squared_distances) {
  constexpr int kSlots = 16;
  const int w = static_cast<int>(organized.width), h = static_cast<int>(organized.height);
  const int u = static_cast<int>(i % static_cast<std::size_t>(w));
  const int v = static_cast<int>(i / static_cast<std::size_t>(w));
  const Point& p = organized[i];
  alignas(16) float best[kSlots];
  const float inf = std::numeric_limits<float>::infinity();
  std::size_t finite = 0;
#if defined(__SSE2__)
  // The 16 slots in four registers; `prev` is each register's slots moved up by one, slot 0
  // taking -inf (its b[-1]).
  __m128 b0 = _mm_set1_ps(inf), b1 = b0, b2 = b0, b3 = b0;
  const __m128 below = _mm_set1_ps(-inf);
  const auto up = [](__m128 lower, __m128 x) {  // (lower[3], x[0], x[1], x[2])
    const __m128 t = _mm_shuffle_ps(lower, x, _MM_SHUFFLE(0, 0, 3, 3));
    return _mm_shuffle_ps(t, x, _MM_SHUFFLE(2, 1, 2, 0));
  };
#else
  std::fill(best, best + kSlots, inf);
  float next[kSlots];
#endif
  for (int b = std::max(0, v - 2); b <= std::min(h - 1, v + 2); ++b)
    for (int a = std::max(0, u - 2); a <= std::min(w - 1, u + 2); ++a) {
      float d = PixelGrid::squaredDistance(p, organized[static_cast<std::size_t>(b * w + a)]);
      const bool ok = d == d;  // NaN: no point there
      finite += ok ? 1 : 0;
      d = ok ? d : inf;
#if defined(__SSE2__)
      const __m128 dd = _mm_set1_ps(d);
      const __m128 p0 = up(below, b0), p1 = up(b0, b1), p2 = up(b1, b2), p3 = up(b2, b3);
      b0 = _mm_min_ps(b0, _mm_max_ps(p0, dd));
      b1 = _mm_min_ps(b1, _mm_max_ps(p1, dd));
      b2 = _mm_min_ps(b2, _mm_max_ps(p2, dd));
      b3 = _mm_min_ps(b3, _mm_max_ps(p3, dd));
#else
      next[0] = std::min(best[0], d);
      for (int s = 1; s < kSlots; ++s) next[s] = std::min(best[s], std::max(best[s - 1], d));
      std::copy(next, next + kSlots, best);
#endif
    }
#if defined(__SSE2__)
  _mm_store_ps(best, b0);
  _mm_store_ps(best + 4, b1);
  _mm_store_ps(best + 8, b2);
  _mm_store_ps(best + 12, b3);
#endif
  if (finite < k) return false;
  // ringSearch's stopping rule after ring 2.
  const double z = p.z, x = p.x, y = p.y;
  const double dist = std::sqrt(static_cast<double>(best[k - 1]));
  if (!(z - dist > 0)) return false;
  const double reach =
      std::max(K.fx * std::sqrt(x * x + z * z), K.fy * std::sqrt(y * y + z * z)) / z;
  if (!(reach * dist / (z - dist) + margin < 3.0)) return false;
  std::copy(best, best + k, squared_distances);
  return true;
}
}  // namespace

int nearestKOnOrganized(const Cloud& organized, const Intrinsics& K, double rounding, std::size_t i,
                        std::size_t k, int max_half, std::vector<float>& squared_distances) {
  const int w = static_cast<int>(organized.width), h = static_cast<int>(organized.height);
  squared_distances.resize(k);
  if (k >= 10 && k <= 16 && max_half >= 2 &&
      nearestKInWindow5(organized, K, 2.0 * rounding + 1e-3, i, k, squared_distances.data()))
    return 2;
  std::size_t n = 0;
  const auto at = [w](int a, int b) { return b * w + a; };
  const int rings = ringSearch<false>(organized, K, 2.0 * rounding + 1e-3, organized[i],
                                      static_cast<int>(i % static_cast<std::size_t>(w)),
                                      static_cast<int>(i / static_cast<std::size_t>(w)), w, h, k,
                                      max_half, std::numeric_limits<double>::infinity(), at,
                                      nullptr, squared_distances.data(), n);
  squared_distances.resize(n);
  return rings;
}

int PixelGrid::nearestK(std::size_t i, std::size_t k, int max_half,
                        std::vector<std::size_t>& indices,
                        std::vector<float>& squared_distances) const {
  indices.resize(k);
  squared_distances.resize(k);
  std::size_t n = 0;
  const int h = rings<true>(i, k, max_half, indices.data(), squared_distances.data(), n);
  indices.resize(n);
  squared_distances.resize(n);
  return h;
}

}  // namespace binpick
