/// \file structured_light.cpp
/// The structured-light sensor model over a z-buffer: a second z-buffer from the projector for
/// the shadows, then per pixel the dropouts, mixed pixels, multipath, noise and quantization
/// (the rules are in structured_light.hpp).

#include "sim/structured_light.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "sim/random.hpp"

namespace binpick {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;

/// Lobe half-angle (rad) of the surface a triangle of `owner` belongs to: parts are of
/// sensor.part_material, the bin (owner -1) is matte.
double lobeRad(const SensorModel& s, int owner) {
  const std::string& m = owner >= 0 ? s.part_material : std::string("matte");
  if (m == "matte") return s.specular_lobe_matte_deg * kDeg;
  if (m == "machined") return s.specular_lobe_machined_deg * kDeg;
  if (m == "polished") return s.specular_lobe_polished_deg * kDeg;
  throw std::invalid_argument(
      "sensor model: part_material must be matte, machined or polished, got '" + m + "'");
}

/// Seeds of the independent streams of the passes (any fixed odd constants).
constexpr std::uint64_t kDropStream = 0xD1B54A32D192ED03ull;
constexpr std::uint64_t kMixStream = 0xAEF17502108EF2D9ull;
constexpr std::uint64_t kPathStream = 0x9E6C63D0676A9A99ull;
constexpr std::uint64_t kNoiseStream = 0xE7037ED1A0B428DBull;

}  // namespace

Eigen::Isometry3d projectorPose(const SensorModel& sensor) {
  const double toe = sensor.projector_toe_in_deg * kDeg;
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  // AngleAxis(phi, y) turns z to (sin phi, 0, cos phi): phi = -toe points a projector on +x
  // towards the camera's axis, +toe one on -x.
  T.linear() =
      Eigen::AngleAxisd(sensor.projector_baseline_mm >= 0 ? -toe : toe, Eigen::Vector3d::UnitY())
          .toRotationMatrix();
  T.translation() = Eigen::Vector3d(sensor.projector_baseline_mm, 0, 0);
  return T;
}

void structuredLightReturns(const ZBuffer& render, const SensorModel& s,
                            const GrazingDropout& grazing, std::uint64_t seed, Cloud& cloud) {
  const Intrinsics& K = render.K;
  const int W = K.width, H = K.height;
  const std::size_t npix = static_cast<std::size_t>(W) * H;
  const auto& tris = render.triangles;
  const auto& depth = render.depth;
  const auto& winner = render.winner;
  const Eigen::Isometry3d T_cam_proj = projectorPose(s);
  const Eigen::Isometry3d T_proj_cam = T_cam_proj.inverse();
  const Eigen::Vector3d projector = T_cam_proj.translation();
  const auto ray = [&K, W](std::size_t px) {
    const int u = static_cast<int>(px % static_cast<std::size_t>(W));
    const int v = static_cast<int>(px / static_cast<std::size_t>(W));
    return Eigen::Vector3d((u - K.cx) / K.fx, (v - K.cy) / K.fy, 1.0);
  };

  // 1. The projector's z-buffer: the camera's focal length over a 1.25x larger image centred on
  // its axis, so that it covers what the camera sees at the toe-in's crossing distance with a
  // margin and one projector pixel is about one camera pixel.
  Intrinsics Kp = K;
  Kp.width = static_cast<int>(std::ceil(1.25 * W));
  Kp.height = static_cast<int>(std::ceil(1.25 * H));
  Kp.cx = (Kp.width - 1) / 2.0;
  Kp.cy = (Kp.height - 1) / 2.0;
  std::vector<double> pdepth;
  if (s.shadows) {
    pdepth.assign(static_cast<std::size_t>(Kp.width) * Kp.height,
                  std::numeric_limits<double>::infinity());
    for (const CamTriangle& t : tris) {
      const CamTriangle tp{T_proj_cam * t.a, T_proj_cam * t.b, T_proj_cam * t.c,
                           T_proj_cam.linear() * t.n, t.owner};
      rasterize(tp, Kp, [&pdepth](std::size_t px, double z) {
        if (z < pdepth[px]) pdepth[px] = z;
      });
    }
  }
  // Whether the projector lights camera point p of normal n (towards the camera). The depth of
  // a plane is never above the largest of the four projector pixels around the point (1/z is
  // linear in the image), so a lit point is not shadowed by sampling; a shadow's edge may
  // shrink by one projector pixel.
  const auto litByProjector = [&](const Eigen::Vector3d& p, const Eigen::Vector3d& n) {
    if (!s.shadows) return true;
    if (n.dot(projector - p) <= 0) return false;  // faces away from the projector
    const Eigen::Vector3d q = T_proj_cam * p;
    if (q.z() <= 1e-6) return false;
    const double up = Kp.fx * q.x() / q.z() + Kp.cx, vp = Kp.fy * q.y() / q.z() + Kp.cy;
    if (!(up >= 0 && vp >= 0 && up <= Kp.width - 1 && vp <= Kp.height - 1)) return false;
    const int i0 = static_cast<int>(up), j0 = static_cast<int>(vp);
    const int i1 = std::min(i0 + 1, Kp.width - 1), j1 = std::min(j0 + 1, Kp.height - 1);
    const auto at = [&](int i, int j) {
      return pdepth[static_cast<std::size_t>(j) * Kp.width + i];
    };
    const double far = std::max({at(i0, j0), at(i1, j0), at(i0, j1), at(i1, j1)});
    return q.z() <= far + 0.05 + 1e-4 * q.z();
  };

  // 2-3. Shadows, grazing and specular dropouts: which pixels return at all.
  std::vector<unsigned char> lit(npix, 0), ret(npix, 0);
  std::vector<double> incidence(npix, 0.0);
  SynthRandom dropRng(seed ^ kDropStream);
  for (std::size_t px = 0; px < npix; ++px) {
    if (winner[px] < 0) continue;
    const double draw = dropRng.uniform();  // drawn for every surface pixel: same stream layout
    const CamTriangle& tri = tris[static_cast<std::size_t>(winner[px])];
    const Eigen::Vector3d d = ray(px), dhat = d.normalized();
    const Eigen::Vector3d p = depth[px] * d;
    const Eigen::Vector3d& n = tri.n;
    incidence[px] = std::acos(std::min(1.0, std::abs(n.dot(dhat))));
    lit[px] = litByProjector(p, n);
    if (!lit[px]) continue;
    const Eigen::Vector3d l = (p - projector).normalized();  // projector -> point
    const double projIncidence = std::acos(std::min(1.0, std::abs(n.dot(l))));
    const double inc = std::max(incidence[px], projIncidence);
    const double dropProb =
        grazing.full_rad > grazing.start_rad
            ? std::clamp((inc - grazing.start_rad) / (grazing.full_rad - grazing.start_rad), 0.0,
                         1.0)
            : (inc >= grazing.full_rad ? 1.0 : 0.0);
    if (draw < dropProb) continue;
    const double lobe = lobeRad(s, tri.owner);
    if (lobe > 0) {
      const Eigen::Vector3d mirror = l - 2.0 * l.dot(n) * n;
      const double off = std::acos(std::clamp(mirror.dot(-dhat), -1.0, 1.0));
      if (off < lobe) continue;  // saturated by the highlight
    }
    ret[px] = 1;
  }

  // 4. Mixed pixels, from the z-buffer's depths of both sides.
  std::vector<double> z(npix, std::numeric_limits<double>::quiet_NaN());
  SynthRandom mixRng(seed ^ kMixStream);
  for (std::size_t px = 0; px < npix; ++px) {
    if (winner[px] < 0) continue;
    const double pick = mixRng.uniform(), w = 0.05 + 0.9 * mixRng.uniform();
    if (!ret[px]) continue;
    z[px] = depth[px];
    if (s.mixed_pixel_fraction <= 0 || pick >= s.mixed_pixel_fraction) continue;
    const int u = static_cast<int>(px % static_cast<std::size_t>(W));
    const int v = static_cast<int>(px / static_cast<std::size_t>(W));
    // A jump: the neighbour's point lies more than mixed_pixel_jump_mm off this pixel's
    // surface plane (a steep but continuous face, a bin wall seen from above, has none).
    const Eigen::Vector3d& n = tris[static_cast<std::size_t>(winner[px])].n;
    const Eigen::Vector3d p = depth[px] * ray(px);
    double jump = 0;
    const int du[4] = {1, -1, 0, 0}, dv[4] = {0, 0, 1, -1};
    for (int k = 0; k < 4; ++k) {
      const int qu = u + du[k], qv = v + dv[k];
      if (qu < 0 || qv < 0 || qu >= W || qv >= H) continue;
      const std::size_t q = static_cast<std::size_t>(qv) * W + qu;
      if (!ret[q]) continue;
      if (std::abs(n.dot(depth[q] * ray(q) - p)) <= s.mixed_pixel_jump_mm) continue;
      const double dz = depth[q] - depth[px];
      if (std::abs(dz) > std::abs(jump)) jump = dz;
    }
    if (jump != 0) z[px] = depth[px] + w * jump;
  }

  // 5. Multipath: strength from the surfaces around the point that face it and that it faces.
  SynthRandom pathRng(seed ^ kPathStream);
  const bool multipath = s.multipath_bias_mm > 0 || s.multipath_spurious_fraction > 0;
  const double r = s.multipath_radius_mm;
  constexpr int kDirections = 8;
  constexpr double kRings[] = {1.0 / 6, 2.0 / 6, 3.0 / 6, 4.0 / 6, 5.0 / 6, 1.0};
  for (std::size_t px = 0; px < npix; ++px) {
    if (winner[px] < 0) continue;
    const double pick = pathRng.uniform(), behind = pathRng.uniform();
    if (!ret[px] || !multipath) continue;
    const Eigen::Vector3d d = ray(px);
    const Eigen::Vector3d p = depth[px] * d;
    const Eigen::Vector3d& np = tris[static_cast<std::size_t>(winner[px])].n;
    const int u = static_cast<int>(px % static_cast<std::size_t>(W));
    const int v = static_cast<int>(px / static_cast<std::size_t>(W));
    const double rpx = r * K.fx / depth[px];  // the radius in pixels at the point's depth
    double strength = 0;
    for (const double ring : kRings) {
      for (int k = 0; k < kDirections; ++k) {
        const double a = 2.0 * kPi * k / kDirections;
        const int qu = u + static_cast<int>(std::lround(ring * rpx * std::cos(a)));
        const int qv = v + static_cast<int>(std::lround(ring * rpx * std::sin(a)));
        if (qu < 0 || qv < 0 || qu >= W || qv >= H) continue;
        const std::size_t q = static_cast<std::size_t>(qv) * W + qu;
        if (q == px || winner[q] < 0 || !lit[q]) continue;  // an unlit surface reflects nothing
        const Eigen::Vector3d w = depth[q] * ray(q) - p;
        const double dist = w.norm();
        if (dist < 1e-9 || dist >= r) continue;
        const double cp = np.dot(w) / dist;
        const double cq = -tris[static_cast<std::size_t>(winner[q])].n.dot(w) / dist;
        if (cp <= 0 || cq <= 0) continue;
        strength = std::max(strength, std::min(1.0, 2.0 * cp * cq) * (1.0 - dist / r));
      }
    }
    if (strength <= 0) continue;
    // A shift along the ray by x mm moves the camera z by x / |d| (d.z = 1).
    const double perMm = 1.0 / d.norm();
    z[px] += strength * s.multipath_bias_mm * perMm;
    if (pick < strength * s.multipath_spurious_fraction)
      z[px] += behind * s.multipath_spurious_mm * perMm;
  }

  // 6-7. Noise along the ray, then quantization of z.
  SynthRandom noiseRng(seed ^ kNoiseStream);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  cloud = Cloud(static_cast<std::uint32_t>(W), static_cast<std::uint32_t>(H), Point(nan, nan, nan));
  cloud.is_dense = false;
  for (std::size_t px = 0; px < npix; ++px) {
    if (winner[px] < 0) continue;
    const double g = noiseRng.normal();
    if (!ret[px]) continue;
    const Eigen::Vector3d d = ray(px);
    const double th = std::min(incidence[px], kPi / 2 - 1e-3);
    const double x = th / (kPi / 2 - th);
    const double zk = depth[px] / 1000.0;
    const double sigma = s.noise_at_1m_mm * zk * zk * (1.0 + s.noise_incidence_gain * x * x);
    double zz = z[px] + sigma * g / d.norm();
    if (s.quantization_mm > 0) zz = std::round(zz / s.quantization_mm) * s.quantization_mm;
    const Eigen::Vector3d p = zz * d;
    cloud[px] =
        Point(static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(p.z()));
  }
}

}  // namespace binpick
