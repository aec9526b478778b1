/// \file grasp.cpp
/// Grasp planning (grasp.hpp): reachability, the tool's sweep against the taught bin and the
/// scene's points, the choice among feasible grasps.

#include "stages/grasp.hpp"

#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <map>
#include <optional>
#include <stdexcept>

#include "cloud/mesh.hpp"
#include "core/pose.hpp"
#include "stages/model.hpp"
#include "stages/part_profile.hpp"
#include "stages/point_index.hpp"

namespace binpick {

namespace {

double deg(double r) { return rad2deg(r); }

std::string fmt(const char* f, double x) {
  char buf[96];
  std::snprintf(buf, sizeof buf, f, x);
  return buf;
}

/// A solid of the tool as the planner sweeps it; `role`: 0 the cup (points in it cover the grasp
/// face), 1 a finger or the body.
struct Solid {
  bool box = false;
  double r = 0, sx = 0, sy = 0, x = 0, y = 0, z0 = 0, z1 = 0;
  int role = 1;
  bool touches = false;     ///< its z1 end sits on the part: the floor may come to 0 mm of it
  bool own_counts = false;  ///< a finger: even at its tip, the target's points are a collision
};

std::vector<Solid> toolSolids(const GripperConfig& g, const GraspConfig& grasp, double clearance,
                              double approach_mm) {
  std::vector<Solid> out;
  if (g.kind == "vacuum") {
    for (const Eigen::Vector2d& at : cupCentres(g)) {
      Solid cup;
      cup.r = g.cup_diameter_mm / 2;
      cup.x = at.x();
      cup.y = at.y();
      cup.z0 = -g.cup_height_mm;
      cup.z1 = 0;
      cup.role = 0;
      cup.touches = true;
      out.push_back(cup);
    }
  } else {
    const double at = grasp.width_mm / 2 + clearance + g.finger_thickness_mm / 2;
    for (const double side : {-1.0, 1.0}) {
      Solid f;
      f.box = true;
      f.sx = g.finger_thickness_mm;
      f.sy = g.finger_width_mm;
      f.x = side * at;
      f.z0 = -g.finger_length_mm;
      f.z1 = 0;
      f.touches = true;
      f.own_counts = true;
      out.push_back(f);
    }
  }
  for (const ToolSolid& b : g.body) {
    Solid s;
    s.box = b.shape == "box";
    s.r = b.radius_mm;
    s.sx = b.size_x_mm;
    s.sy = b.size_y_mm;
    s.x = b.x_mm;
    s.y = b.y_mm;
    s.z0 = b.z_min_mm;
    s.z1 = b.z_max_mm;
    out.push_back(s);
  }
  for (Solid& s : out) s.z0 -= approach_mm;  // the sweep along the approach
  return out;
}

/// The eight corners of the solid's bounding box, TCP frame.
std::array<Eigen::Vector3d, 8> corners(const Solid& s) {
  const double hx = s.box ? s.sx / 2 : s.r, hy = s.box ? s.sy / 2 : s.r;
  std::array<Eigen::Vector3d, 8> c;
  int k = 0;
  for (const double z : {s.z0, s.z1})
    for (const double dx : {-hx, hx})
      for (const double dy : {-hy, hy}) c[static_cast<std::size_t>(k++)] = {s.x + dx, s.y + dy, z};
  return c;
}

/// The offsets from the solid's axis of its rim (a cylinder's, 24 points) or of its corners (a
/// box's), across z.
std::vector<Eigen::Vector2d> rim(const Solid& s) {
  std::vector<Eigen::Vector2d> out;
  if (s.box) {
    out = {
        {-s.sx / 2, -s.sy / 2}, {s.sx / 2, -s.sy / 2}, {s.sx / 2, s.sy / 2}, {-s.sx / 2, s.sy / 2}};
  } else {
    const double r = s.r / std::cos(kPi / 24);  // the polygon about the circle, not within it
    for (int k = 0; k < 24; ++k)
      out.emplace_back(r * std::cos(2 * kPi * k / 24), r * std::sin(2 * kPi * k / 24));
  }
  return out;
}

/// The least signed distance to `plane` of the solid (posed by T_cam_tcp) where it lies at most
/// `top` above the floor (a wall ends at its height; top <= 0: no limit). The solid is a prism:
/// its rim's lines along z (`rim`, in order round it) and its two ends. The part of it below the
/// top is a prism cut by a plane, whose corners are the ends of the lines' parts below the top
/// (both distances are linear along a line) and the points where an end's rim crosses the top;
/// the least distance to a plane is at one of them.
double leastDistance(const Solid& s, const std::vector<Eigen::Vector2d>& rim,
                     const Eigen::Isometry3d& T_cam_tcp, const BinPlane& plane,
                     const BinPlane& floor, double top) {
  const Eigen::Vector3d b = T_cam_tcp.linear().col(2);
  const double hb = floor.normal.dot(b), wb = plane.normal.dot(b);
  double best = 1e18;
  for (const Eigen::Vector2d& d : rim) {
    const Eigen::Vector3d a = T_cam_tcp * Eigen::Vector3d(s.x + d.x(), s.y + d.y(), 0);
    double lo = s.z0, hi = s.z1;
    if (top > 0) {  // h(z) = h0 + z hb <= top
      const double h0 = floor.distance(a);
      if (std::abs(hb) < 1e-12) {
        if (h0 > top) continue;
      } else if (hb > 0) {
        hi = std::min(hi, (top - h0) / hb);
      } else {
        lo = std::max(lo, (top - h0) / hb);
      }
      if (lo > hi) continue;
    }
    const double w0 = plane.distance(a);
    best = std::min({best, w0 + lo * wb, w0 + hi * wb});
  }
  // where an end's rim crosses the top: the corners of the part below it that lie on no line
  if (top > 0)
    for (const double z : {s.z0, s.z1})
      for (std::size_t k = 0; k < rim.size(); ++k) {
        const Eigen::Vector2d& d0 = rim[k];
        const Eigen::Vector2d& d1 = rim[(k + 1) % rim.size()];
        const Eigen::Vector3d p0 = T_cam_tcp * Eigen::Vector3d(s.x + d0.x(), s.y + d0.y(), z);
        const Eigen::Vector3d p1 = T_cam_tcp * Eigen::Vector3d(s.x + d1.x(), s.y + d1.y(), z);
        const double h0 = floor.distance(p0) - top, h1 = floor.distance(p1) - top;
        if (h0 * h1 < 0) best = std::min(best, plane.distance(p0 + (p1 - p0) * (h0 / (h0 - h1))));
      }
  return best;
}

/// The distance of q (TCP frame) from the solid, 0 inside it; beyond a touching solid's lip
/// (the part's side of it) infinite: what lies there is the grasp face's level, not room.
double outside(const Solid& s, const Eigen::Vector3d& q) {
  if (s.touches && q.z() > s.z1) return 1e18;
  const double dz = std::max({s.z0 - q.z(), q.z() - s.z1, 0.0});
  const double dx = q.x() - s.x, dy = q.y() - s.y;
  const double dxy = s.box ? std::hypot(std::max(std::abs(dx) - s.sx / 2, 0.0),
                                        std::max(std::abs(dy) - s.sy / 2, 0.0))
                           : std::max(std::hypot(dx, dy) - s.r, 0.0);
  return std::hypot(dxy, dz);
}

bool inside(const Solid& s, const Eigen::Vector3d& q, double c) {
  const double z_hi = s.touches ? s.z1 : s.z1 + c;  // beyond a lip is the part itself
  if (q.z() < s.z0 - c || q.z() > z_hi) return false;
  const double dx = q.x() - s.x, dy = q.y() - s.y;
  if (s.box) return std::abs(dx) <= s.sx / 2 + c && std::abs(dy) <= s.sy / 2 + c;
  return dx * dx + dy * dy <= (s.r + c) * (s.r + c);
}

/// A box of pixels, inclusive; empty when u0 > u1.
struct PixelBox {
  int u0 = 0, v0 = 0, u1 = -1, v1 = -1;
  bool contains(int u, int v) const { return u >= u0 && u <= u1 && v >= v0 && v <= v1; }
};

/// What the planner knows of every detection for the attribution of scene points: its pose and
/// the box of pixels its points can be seen in (the model's bounding box grown by the own
/// tolerance, projected): a pixel outside it is no point of that part.
struct Posed {
  Eigen::Isometry3d T_obj_cam;
  PixelBox box;
};

/// Whether one detection explains each pixel's point, as asked so far, over that detection's
/// pixel box: 0 not asked, 1 yes, 2 no. One per detection and task: the grasps and turns of one
/// part ask about the same pixels again and again (the cup's footprint, its column).
struct Memo {
  int target = -1;
  PixelBox box;
  std::vector<std::uint8_t> state;
};

/// A gripper's solids for one grasp, swept along the approach and grown by the clearance, and
/// their rims (TCP frame): the same for every pose of the grasp, made once.
struct Tool {
  std::vector<Solid> solids;
  std::vector<std::vector<Eigen::Vector2d>> rims;
  Tool(const GripperConfig& g, const GraspConfig& grasp, double clearance, double approach_mm)
      : solids(toolSolids(g, grasp, clearance, approach_mm)) {
    for (const Solid& s : solids) rims.push_back(rim(s));
  }
};

/// What a check of one tool pose found: "" or why not, and the room it left.
struct Verdict {
  std::string why;
  double room = 1e18;  ///< least distance to a foreign point or a wall, up to the band scanned
};

class Checker {
 public:
  Checker(const std::vector<Detection>& dets, const Model& model, const GraspPlanConfig& c,
          const GraspWorld& w, double own_tol)
      : model_(model), c_(c), w_(w), own_(own_tol), own2_(own_tol * own_tol) {
    Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e18), hi = -lo;
    if (model.points)
      for (const Point& p : model.points->points)
        if (std::isfinite(p.x)) {
          lo = lo.cwiseMin(Eigen::Vector3d(p.x, p.y, p.z));
          hi = hi.cwiseMax(Eigen::Vector3d(p.x, p.y, p.z));
        }
    const bool known = (lo.array() <= hi.array()).all();
    if (w.cloud && !w.cloud->empty())
      nearest_depth_ = tbb::parallel_reduce(
          tbb::blocked_range<std::size_t>(0, w.cloud->size(), 65536), 1e18,
          [&](const tbb::blocked_range<std::size_t>& r, double least) {
            for (std::size_t i = r.begin(); i < r.end(); ++i) {
              const float z = w.cloud->points[i].z;
              if (z < least) least = z;  // false for NaN
            }
            return least;
          },
          [](double a, double b) { return std::min(a, b); });
    lo.array() -= own_tol;
    hi.array() += own_tol;
    for (const Detection& d : dets) {
      Posed p{d.T_cam_obj.inverse(), whole()};
      if (known && w.cloud && w.cloud->isOrganized()) {
        std::array<Eigen::Vector3d, 8> c;
        for (int k = 0; k < 8; ++k)
          c[static_cast<std::size_t>(k)] = {(k & 1) ? hi.x() : lo.x(), (k & 2) ? hi.y() : lo.y(),
                                            (k & 4) ? hi.z() : lo.z()};
        p.box = project(c, d.T_cam_obj);
      }
      posed_.push_back(p);
    }
  }

  /// A memo for checks on detection `target` (one task's).
  Memo memo(int target) const {
    Memo m;
    m.target = target;
    m.box = posed_[static_cast<std::size_t>(target)].box;
    if (m.box.u0 <= m.box.u1 && m.box.v0 <= m.box.v1)
      m.state.assign(static_cast<std::size_t>(m.box.u1 - m.box.u0 + 1) *
                         static_cast<std::size_t>(m.box.v1 - m.box.v0 + 1),
                     0);
    return m;
  }

  /// Why the tool posed at T_cam_tcp cannot take the memo's detection ("" when it can), and the
  /// room it leaves.
  Verdict check(const GripperConfig& g, const GraspConfig& grasp, const Tool& tool, Memo& memo,
                const Eigen::Isometry3d& T_cam_tcp, const Eigen::Isometry3d& T_rob_tcp,
                double tilt) const {
    Verdict out;
    const auto refuse = [&](std::string why) {
      out.why = std::move(why);
      return out;
    };
    if (tilt > c_.max_tilt_deg) return refuse(fmt("unreachable: tilt %.0f deg", tilt));
    const Eigen::Vector3d p = T_rob_tcp.translation();
    const Eigen::Vector3d start = p - w_.approach_mm * T_rob_tcp.linear().col(2);
    for (const Eigen::Vector3d& q : {p, start})
      if ((q.array() < w_.workspace_min.array()).any() ||
          (q.array() > w_.workspace_max.array()).any())
        return refuse("unreachable: workspace");
    if (g.kind == "jaw") {
      const double need = grasp.width_mm + 2 * c_.clearance_mm;
      if (need > g.opening_max_mm || grasp.width_mm < g.opening_min_mm)
        return refuse(fmt("unreachable: opening %.0f mm", need));
    }
    const std::vector<Solid>& solids = tool.solids;
    if (w_.bin.taught()) {
      const BinPlane& floor = w_.bin.floor;
      const double top = w_.bin.wall_height_mm > 0 ? w_.bin.wall_height_mm + c_.clearance_mm : 0;
      for (std::size_t i = 0; i < solids.size(); ++i) {
        const Solid& s = solids[i];
        const auto& r = tool.rims[i];
        if (leastDistance(s, r, T_cam_tcp, floor, floor, 0) < (s.touches ? 0.0 : c_.clearance_mm))
          return refuse("collision: floor");
        int k = 1;
        for (const BinPlane* wall : w_.bin.walls()) {
          const double d = leastDistance(s, r, T_cam_tcp, *wall, floor, top);
          if (d < c_.clearance_mm) return refuse("collision: wall " + std::to_string(k));
          out.room = std::min(out.room, d);
          ++k;
        }
      }
    }
    for (const Solid& s : solids) {
      const std::string why = pointsIn(s, memo, T_cam_tcp, out.room);
      if (!why.empty()) return refuse((s.role == 0 ? "covered: " : "collision: ") + why);
    }
    if (g.kind == "vacuum")
      for (const Eigen::Vector2d& at : cupCentres(g)) {
        const Eigen::Isometry3d T_cam_cup = T_cam_tcp * Eigen::Translation3d(at.x(), at.y(), 0);
        double tilt = 0;
        const double seen = faceSeen(g.cup_diameter_mm / 2, memo, T_cam_cup, &tilt);
        if (seen < c_.min_face_seen) return refuse(fmt("covered: face %.0f %% seen", 100 * seen));
        if (tilt > g.max_seal_tilt_deg) return refuse(fmt("unreachable: seal tilt %.0f deg", tilt));
      }
    return out;
  }

 private:
  PixelBox whole() const {
    if (!w_.cloud) return {};
    return {0, 0, static_cast<int>(w_.cloud->width) - 1, static_cast<int>(w_.cloud->height) - 1};
  }

  /// The pixel box of `corners` posed by T (clipped to the image; a corner behind the camera:
  /// the whole image), and the least depth of them.
  template <std::size_t N>
  PixelBox project(const std::array<Eigen::Vector3d, N>& corners, const Eigen::Isometry3d& T,
                   double* zmin = nullptr) const {
    const Intrinsics& K = w_.intrinsics;
    const PixelBox all = whole();
    PixelBox b{all.u1 + 1, all.v1 + 1, -1, -1};
    double z_least = 1e18;
    for (const auto& corner : corners) {
      const Eigen::Vector3d q = T * corner;
      if (q.z() <= 1e-6) {  // behind the camera: every pixel may see into it
        b = all;
        z_least = std::min(z_least, 1.0);
        continue;
      }
      z_least = std::min(z_least, q.z());
      const double u = K.fx * q.x() / q.z() + K.cx, v = K.fy * q.y() / q.z() + K.cy;
      b.u0 = std::min(b.u0, static_cast<int>(std::floor(u)));
      b.u1 = std::max(b.u1, static_cast<int>(std::ceil(u)));
      b.v0 = std::min(b.v0, static_cast<int>(std::floor(v)));
      b.v1 = std::max(b.v1, static_cast<int>(std::ceil(v)));
    }
    b.u0 = std::max(b.u0, all.u0), b.v0 = std::max(b.v0, all.v0);
    b.u1 = std::min(b.u1, all.u1), b.v1 = std::min(b.v1, all.v1);
    if (zmin) *zmin = z_least;
    return b;
  }

  /// The point at pixel (u, v), or nothing where the camera has no return.
  std::optional<Eigen::Vector3d> pointAt(int u, int v) const {
    const Cloud& cloud = *w_.cloud;
    const Point& pt =
        cloud.at(static_cast<std::size_t>(v) * cloud.width + static_cast<std::size_t>(u));
    if (!std::isfinite(pt.z)) return std::nullopt;
    return Eigen::Vector3d(pt.x, pt.y, pt.z);
  }

  /// The fraction of a cup's footprint (a disc of `radius` at the cup's centre T_cam_cup,
  /// across the approach) on which the camera sees the target's own surface: points of the disc
  /// a pixel apart, projected into the image, seen where the pixel holds a point the target's
  /// pose explains. A pixel without a return may hide a part over the face, since the sensor
  /// loses a neighbour's edge (its shadow, mixed pixels): it counts as unseen when a point that
  /// is not the target's lies over the face's plane (towards the tool) within a cup's radius of
  /// the footprint's rim; else, with only the target and what lies below the face around, the
  /// dark pixel is a dropout or the part's own shadow (a channel's flanges over its base).
  ///
  /// `tilt_deg` takes the angle between the cup's axis and the face as the camera sees it under
  /// the footprint (the normal of the plane through the seen points; 0 with fewer than 6).
  double faceSeen(double radius, Memo& memo, const Eigen::Isometry3d& T_cam_cup,
                  double* tilt_deg) const {
    const Cloud& cloud = *w_.cloud;
    if (!cloud.isOrganized() || cloud.empty()) return 1.0;
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    Eigen::Matrix3d outer = Eigen::Matrix3d::Zero();
    const Intrinsics& K = w_.intrinsics;
    const PixelBox all = whole();
    const double pixel_mm = std::max(T_cam_cup.translation().z(), 1.0) / std::max(K.fx, 1.0);
    const int n = std::max(1, static_cast<int>(std::ceil(radius / pixel_mm)));
    int count = 0, seen = 0, dark = 0;
    const Eigen::Isometry3d T_cup_cam = T_cam_cup.inverse();
    const auto overFace = [&] {  // a foreign point over the face near the footprint
      bool over = false;
      const double far = 2 * radius;
      for (int i = -2 * n; i <= 2 * n && !over; ++i)
        for (int j = -2 * n; j <= 2 * n && !over; ++j) {
          const Eigen::Vector3d d(i * radius / n, j * radius / n, 0);
          if (d.squaredNorm() > far * far) continue;
          const Eigen::Vector3d q = T_cam_cup * d;
          if (q.z() <= 1e-6) continue;
          const long u = std::lround(K.fx * q.x() / q.z() + K.cx);
          const long v = std::lround(K.fy * q.y() / q.z() + K.cy);
          if (!all.contains(static_cast<int>(u), static_cast<int>(v))) continue;
          const auto p = pointAt(static_cast<int>(u), static_cast<int>(v));
          if (p && (T_cup_cam * *p).z() < -own_ &&
              !explains(memo, static_cast<int>(u), static_cast<int>(v), *p))
            over = true;
        }
      return over;
    };
    for (int i = -n; i <= n; ++i)
      for (int j = -n; j <= n; ++j) {
        const Eigen::Vector3d d(i * radius / n, j * radius / n, 0);
        if (d.squaredNorm() > radius * radius) continue;
        const Eigen::Vector3d q = T_cam_cup * d;
        if (q.z() <= 1e-6) continue;
        ++count;
        const long u = std::lround(K.fx * q.x() / q.z() + K.cx);
        const long v = std::lround(K.fy * q.y() / q.z() + K.cy);
        if (!all.contains(static_cast<int>(u), static_cast<int>(v))) continue;
        const auto p = pointAt(static_cast<int>(u), static_cast<int>(v));
        if (!p)
          ++dark;
        else if (explains(memo, static_cast<int>(u), static_cast<int>(v), *p)) {
          ++seen;
          const Eigen::Vector3d c = T_cup_cam * *p;
          sum += c;
          outer += c * c.transpose();
        }
      }
    if (seen >= 6) {  // the seen face's plane: the least principal axis of its points
      const Eigen::Vector3d mean = sum / seen;
      const Eigen::Matrix3d cov = outer / seen - mean * mean.transpose();
      const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
      *tilt_deg = deg(std::acos(std::min(1.0, std::abs(eig.eigenvectors().col(0).z()))));
    }
    if (count == 0) return 1.0;
    if (dark > 0 && seen < c_.min_face_seen * count && !overFace()) seen += dark;
    return static_cast<double>(seen) / count;
  }

  /// "" when fewer than collision_points foreign points lie in the solid (grown by the
  /// clearance), else whose they are; `room` takes the least distance of the foreign points in
  /// the band of clearance_score_mm around it.
  std::string pointsIn(const Solid& s, Memo& memo, const Eigen::Isometry3d& T_cam_tcp,
                       double& room) const {
    const Cloud& cloud = *w_.cloud;
    if (!cloud.isOrganized() || cloud.empty()) return "";
    const Intrinsics& K = w_.intrinsics;
    const double c = c_.clearance_mm, band = c + c_.clearance_score_mm;
    Solid grown = s;
    grown.r += band;
    grown.sx += 2 * band;
    grown.sy += 2 * band;
    grown.z0 -= band;
    if (!s.touches) grown.z1 += band;  // inside() takes that much past a body's end too
    // No scene point is nearer the camera than the scene's nearest: the part of the solid in
    // front of that depth (most of a long body over the bin) holds none and is not scanned. The
    // depth along the solid is linear in the TCP's z; a level's cross-section reaches deeper
    // than its centre by at most its half-width times the tilt's sine.
    {
      const Eigen::Matrix3d& R = T_cam_tcp.linear();
      const double half = grown.box ? std::hypot(grown.sx, grown.sy) / 2 : grown.r;
      const double reach = R(2, 0) * s.x + R(2, 1) * s.y + half * std::hypot(R(2, 0), R(2, 1));
      if (R(2, 2) > 1e-6) {
        const double z_cut = (nearest_depth_ - T_cam_tcp.translation().z() - reach) / R(2, 2);
        if (z_cut > grown.z1) return "";
        grown.z0 = std::max(grown.z0, z_cut);
      }
    }
    double zmin = 1e18;
    const PixelBox b = project(corners(grown), T_cam_tcp, &zmin);
    if (b.u0 > b.u1 || b.v0 > b.v1) return "";
    // the box of the solid grown by the clearance alone: outside it only room is measured, on
    // every other pixel each way (a score term; a foreign part is wider than two pixels)
    Solid tight = grown;
    tight.r = s.r + c;
    tight.sx = s.sx + 2 * c;
    tight.sy = s.sy + 2 * c;
    tight.z0 = std::max(grown.z0, s.z0 - c);
    tight.z1 = s.touches ? s.z1 : s.z1 + c;
    const PixelBox in_c = project(corners(tight), T_cam_tcp);
    // A body solid is scanned at a pixel step that still puts a point in every clearance-wide
    // gap at the nearest depth: whatever the tool itself would hit reaches the clearance deep
    // into the grown solid and is sampled at least once. collision_points counts pixels, not
    // samples, so a coarse pass that finds some but fewer is repeated on every pixel. The solids
    // that touch the part (the cup's column, the fingers) are scanned on every pixel: a
    // neighbour's edge over the cup's rim loses its outer pixels to the sensor (shadow, mixed
    // pixels) and what is left of it in the clearance can be narrower than the step.
    const double pixel_mm = std::max(zmin, 1.0) / std::max(K.fx, 1.0);
    const int step = s.touches ? 1
                               : std::max(1, static_cast<int>(std::floor(std::max(c, 0.5) / pixel_mm)));
    const Eigen::Isometry3d T_tcp_cam = T_cam_tcp.inverse();
    const auto scan = [&](int stride, std::string& who) {
      int count = 0;
      std::map<std::string, int> whose;
      for (int v = b.v0; v <= b.v1; v += stride)
        for (int u = b.u0; u <= b.u1; u += stride) {
          if (((u - b.u0) | (v - b.v0)) & 1 && !in_c.contains(u, v)) continue;
          const auto p = pointAt(u, v);
          if (!p) continue;
          const Eigen::Vector3d q = T_tcp_cam * *p;
          if (!inside(s, q, band)) continue;
          if (!inside(s, q, c)) {  // in the band around it: room, from a foreign point
            // beside a cup, the face's own level takes no room (the tool does not go there)
            if (s.touches && q.z() > -own_) continue;
            const double o = outside(s, q);
            if (o < room && !explains(memo, u, v, *p)) room = o;
            continue;
          }
          if (explains(memo, u, v, *p)) {
            // the tool may touch its part (the cup's lip, a finger's face), not enter it
            if (!inside(s, q, 0) || (s.touches && !s.own_counts && q.z() > -own_)) continue;
            ++whose["own part"];
          } else {
            ++whose[owner(memo.target, u, v, *p)];
          }
          if (++count >= c_.collision_points) {
            who = std::max_element(whose.begin(), whose.end(), [](const auto& a, const auto& b) {
                    return a.second < b.second;
                  })->first;
            return count;
          }
        }
      return count;
    };
    std::string who;
    const int coarse = scan(step, who);
    if (coarse == 0 || !who.empty() || step == 1) return who;
    scan(1, who);
    return who;
  }

  /// Whether detection `det`'s pose explains the point p seen at pixel (u, v).
  bool explains(int det, int u, int v, const Eigen::Vector3d& p) const {
    if (!posed_[static_cast<std::size_t>(det)].box.contains(u, v)) return false;
    std::size_t i;
    double d2;
    return model_.nearest.nearestWithin(posed_[static_cast<std::size_t>(det)].T_obj_cam * p, own2_,
                                        i, d2);
  }
  /// The same for the memo's detection, asked once per pixel.
  bool explains(Memo& memo, int u, int v, const Eigen::Vector3d& p) const {
    if (!memo.box.contains(u, v)) return false;
    std::uint8_t& s = memo.state[static_cast<std::size_t>(v - memo.box.v0) *
                                     static_cast<std::size_t>(memo.box.u1 - memo.box.u0 + 1) +
                                 static_cast<std::size_t>(u - memo.box.u0)];
    if (s == 0) s = explains(memo.target, u, v, p) ? 1 : 2;
    return s == 1;
  }

  /// Whose a foreign point is: another detection's, a taught wall's or the floor's, or the scene's.
  std::string owner(int target, int u, int v, const Eigen::Vector3d& p) const {
    for (std::size_t j = 0; j < posed_.size(); ++j)
      if (static_cast<int>(j) != target && explains(static_cast<int>(j), u, v, p))
        return "part #" + std::to_string(j + 1);  // its rank, as the tools number them
    if (w_.bin.taught()) {
      if (std::abs(w_.bin.floor.distance(p)) <= own_) return "floor";
      int k = 1;
      for (const BinPlane* wall : w_.bin.walls()) {
        if (std::abs(wall->distance(p)) <= own_) return "wall " + std::to_string(k);
        ++k;
      }
    }
    return "scene";
  }

  const Model& model_;
  const GraspPlanConfig& c_;
  const GraspWorld& w_;
  double own_, own2_;
  double nearest_depth_ = 1e18;  ///< the scene point nearest the camera, its depth
  std::vector<Posed> posed_;
};

const GripperConfig* findGripper(const GraspPlanConfig& c, const std::string& name) {
  for (const GripperConfig& g : c.grippers)
    if (g.name == name) return &g;
  return nullptr;
}

}  // namespace

std::string toolCollision(const GripperConfig& gripper, const GraspConfig& grasp,
                          const Eigen::Isometry3d& T_cam_tcp, double approach_mm,
                          const std::vector<Eigen::Vector3d>& obstacles, const BinModel& bin) {
  const std::vector<Solid> solids = toolSolids(gripper, grasp, 0.0, approach_mm);
  if (bin.taught()) {
    const double top = bin.wall_height_mm > 0 ? bin.wall_height_mm : 0;
    for (const Solid& s : solids) {
      const std::vector<Eigen::Vector2d> r = rim(s);
      if (leastDistance(s, r, T_cam_tcp, bin.floor, bin.floor, 0) < 0) return "collision: floor";
      int k = 1;
      for (const BinPlane* wall : bin.walls()) {
        if (leastDistance(s, r, T_cam_tcp, *wall, bin.floor, top) < 0)
          return "collision: wall " + std::to_string(k);
        ++k;
      }
    }
  }
  const Eigen::Isometry3d T_tcp_cam = T_cam_tcp.inverse();
  for (const Eigen::Vector3d& p : obstacles) {
    const Eigen::Vector3d q = T_tcp_cam * p;
    for (const Solid& s : solids)
      if (inside(s, q, 0.0)) return "collision: part";
  }
  return "";
}

namespace {

/// A flat face of a mesh: its coplanar triangles (normals within 0.5 deg, offsets within
/// 0.05 mm), n . x = d, its area and centroid.
struct Face {
  Eigen::Vector3d n;
  double d = 0, area = 0;
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  std::vector<std::array<Eigen::Vector3d, 3>> tris;
};

/// The mesh's flat faces, the largest first.
std::vector<Face> flatFaces(const Mesh& mesh) {
  std::vector<Face> faces;
  const double cos_tol = std::cos(0.5 * kPi / 180.0);
  for (const Eigen::Vector3i& t : mesh.triangles) {
    const Eigen::Vector3d a = mesh.vertices[static_cast<std::size_t>(t[0])].cast<double>();
    const Eigen::Vector3d b = mesh.vertices[static_cast<std::size_t>(t[1])].cast<double>();
    const Eigen::Vector3d c = mesh.vertices[static_cast<std::size_t>(t[2])].cast<double>();
    const Eigen::Vector3d cr = (b - a).cross(c - a);
    const double area = cr.norm() / 2;
    if (area < 1e-9) continue;
    const Eigen::Vector3d n = cr.normalized();
    const double d = n.dot(a);
    Face* f = nullptr;
    for (Face& g : faces)
      if (g.n.dot(n) > cos_tol && std::abs(g.d - d) < 0.05) {
        f = &g;
        break;
      }
    if (!f) {
      faces.push_back(Face{n, d, 0, Eigen::Vector3d::Zero(), {}});
      f = &faces.back();
    }
    f->centroid = (f->centroid * f->area + (a + b + c) / 3 * area) / (f->area + area);
    f->area += area;
    f->tris.push_back({a, b, c});
  }
  std::sort(faces.begin(), faces.end(), [](const Face& a, const Face& b) { return a.area > b.area; });
  return faces;
}

/// Whether p (on the face's plane) lies on one of its triangles.
bool onFace(const Face& f, const Eigen::Vector3d& p) {
  for (const auto& t : f.tris) {
    const Eigen::Vector3d v0 = t[1] - t[0], v1 = t[2] - t[0], v2 = p - t[0];
    const double d00 = v0.dot(v0), d01 = v0.dot(v1), d11 = v1.dot(v1), d20 = v2.dot(v0),
                 d21 = v2.dot(v1), den = d00 * d11 - d01 * d01;
    const double v = (d11 * d20 - d01 * d21) / den, w = (d00 * d21 - d01 * d20) / den;
    if (v >= -1e-9 && w >= -1e-9 && v + w <= 1 + 1e-9) return true;
  }
  return false;
}

/// A sample of the part's own surface (what a cup's column and the fingers must stay out of).
std::vector<Eigen::Vector3d> ownSurface(const Mesh& mesh) {
  const SurfaceSample sample = sampleSurface(mesh, 20000, 3);  // held: the loop reads its cloud
  std::vector<Eigen::Vector3d> surface;
  for (const Point& p : sample.points->points) surface.emplace_back(p.x, p.y, p.z);
  return surface;
}

/// Whether the part's surface blocks a cup of radius r on (c, n): a point of it in the column
/// above the face, from `lip` to cup_height along n.
bool columnBlocked(const std::vector<Eigen::Vector3d>& surface, const Eigen::Vector3d& c,
                   const Eigen::Vector3d& n, double r, double lip, double height) {
  for (const Eigen::Vector3d& p : surface) {
    const Eigen::Vector3d q = p - c;
    const double up = q.dot(n);
    if (up > lip && up < height && (q - up * n).norm() < r) return true;
  }
  return false;
}

/// The cup grasps on gently curved faces (cupGrasps), appended to `out` up to `max_grasps`.
void curvedCupGrasps(const Mesh& mesh, const GripperConfig& cup, std::size_t max_grasps,
                     const std::vector<Eigen::Vector3d>& surface, std::vector<GraspConfig>& out) {
  const double t = cup.seal_tolerance_mm, r = cup.cup_diameter_mm / 2;
  if (t <= 0 || out.size() >= max_grasps) return;
  const SurfaceSample sample = sampleSurface(mesh, 20000, 5);
  const Cloud& pts = *sample.points;
  const NormalCloud& nrm = *sample.normals;
  if (pts.empty() || nrm.size() != pts.size()) return;
  // the sample's spacing: a point of the surface lies this close to every point of it
  const double spacing = std::sqrt(meshArea(mesh) / static_cast<double>(pts.size()));
  const PointIndex index(sample.points, std::max(t + 2 * spacing, 0.5));
  const double reach2 = std::pow(t + 2 * spacing, 2);
  struct Seat {
    Eigen::Vector3d c, n;
    double depth;
  };
  std::vector<Seat> seats;
  const std::size_t stride = std::max<std::size_t>(1, pts.size() / 800);
  for (std::size_t i = 0; i < pts.size(); i += stride) {
    const Eigen::Vector3d c(pts[i].x, pts[i].y, pts[i].z);
    Eigen::Vector3d n(nrm[i].normal_x, nrm[i].normal_y, nrm[i].normal_z);
    if (!(n.squaredNorm() > 0.5)) continue;
    n.normalize();
    GraspConfig probe;
    probe.approach = -n;
    const Eigen::Isometry3d F = graspFrame(probe);
    const Eigen::Vector3d ex = F.linear().col(0), ey = F.linear().col(1);
    double depth = 0;
    bool fits = true;
    for (int ring = 1; fits && ring <= 3; ++ring)
      for (int k = 0; fits && k < 16; ++k) {
        const double a = 2 * kPi * k / 16, rr = r * ring / 3;
        const Eigen::Vector3d x = c + rr * (std::cos(a) * ex + std::sin(a) * ey);
        std::size_t j;
        double d2;
        if (!index.nearestWithin(x, reach2, j, d2)) {
          fits = false;  // no surface under this point of the footprint: an edge or a hole
          break;
        }
        const Eigen::Vector3d p(pts[j].x, pts[j].y, pts[j].z);
        const Eigen::Vector3d m(nrm[j].normal_x, nrm[j].normal_y, nrm[j].normal_z);
        const double off = std::abs(n.dot(p - c));
        fits = off <= t && m.dot(n) > 0;  // within the depth, facing the cup (not a fold)
        depth = std::max(depth, off);
      }
    // flat seats are the flat faces' (above); a curved one needs its column free above the lip
    if (!fits || depth < std::min(0.1, t / 4)) continue;
    if (columnBlocked(surface, c, n, r, t + 0.5, cup.cup_height_mm)) continue;
    seats.push_back({c, n, depth});
  }
  std::stable_sort(seats.begin(), seats.end(),
                   [](const Seat& a, const Seat& b) { return a.depth < b.depth; });
  for (const Seat& s : seats) {
    if (out.size() >= max_grasps) break;
    bool apart = true;
    for (const GraspConfig& g : out) apart = apart && (g.position_mm - s.c).norm() >= 2 * r;
    if (!apart) continue;
    GraspConfig g;
    g.gripper = cup.name;
    g.position_mm = s.c;
    g.approach = -s.n;
    g.free_turn = true;
    g.priority = 0.5 * (1 - s.depth / t);
    out.push_back(g);
  }
}

}  // namespace

GripperConfig cupSizedFor(const Mesh& mesh) {
  const double diameter = measurePart(mesh).diameter_mm;
  GripperConfig g;
  g.name = "cup";
  g.kind = "vacuum";
  g.cup_height_mm = diameter * 3 / 4;
  g.body = {ToolSolid{}};
  g.body[0].radius_mm = diameter / 3;
  g.body[0].z_min_mm = -4 * diameter;
  g.body[0].z_max_mm = -g.cup_height_mm;
  // a flat face first: the largest cup one takes; only a part without one gets a curved seat
  for (const bool curved : {false, true})
    for (double cup = diameter / 4; cup >= diameter / 16; cup *= 0.8) {
      g.cup_diameter_mm = cup;
      g.seal_tolerance_mm = curved ? cup / 10 : 0;
      if (!cupGrasps(mesh, g, 1).empty()) {
        g.seal_tolerance_mm = cup / 10;
        return g;
      }
    }
  return g;
}

std::vector<GraspConfig> cupGrasps(const Mesh& mesh, const GripperConfig& cup,
                                   std::size_t max_grasps) {
  const std::vector<Face> faces = flatFaces(mesh);
  const double r = cup.cup_diameter_mm / 2;
  const std::vector<Eigen::Vector3d> surface = ownSurface(mesh);
  std::vector<GraspConfig> out;
  const double largest = faces.empty() ? 1.0 : faces.front().area;
  for (const Face& f : faces) {
    if (out.size() >= max_grasps) break;
    if (f.area < kPi * r * r) break;  // sorted: no later face is large enough
    GraspConfig g;
    g.gripper = cup.name;
    g.approach = -f.n;
    g.free_turn = true;
    g.priority = f.area / largest;
    const Eigen::Isometry3d probe = graspFrame(g);
    const Eigen::Vector3d ex = probe.linear().col(0), ey = probe.linear().col(1);
    // the centroid (moved onto the plane) first, then the triangles' centroids by distance
    std::vector<Eigen::Vector3d> centres{f.centroid - (f.n.dot(f.centroid) - f.d) * f.n};
    for (const auto& t : f.tris) centres.push_back((t[0] + t[1] + t[2]) / 3);
    std::stable_sort(centres.begin() + 1, centres.end(), [&](const auto& a, const auto& b) {
      return (a - f.centroid).squaredNorm() < (b - f.centroid).squaredNorm();
    });
    if (centres.size() > 400) centres.resize(400);
    // one cup: any turn; a plate: the first of 24 turns (within its pattern's own symmetry) at
    // which every cup lies on the face
    const int pattern = cupPatternOrder(cup);
    const int period_of = std::clamp(pattern, 1, 24);  // the pattern's turns per full turn
    const int turns = pattern == 0 ? 1 : (24 + period_of - 1) / period_of;  // over one period
    bool placed = false;
    for (const Eigen::Vector3d& c : centres) {
      for (int t = 0; t < turns && !placed; ++t) {
        const double turn = 2 * kPi / period_of * t / turns;
        const Eigen::Vector3d tx = std::cos(turn) * ex + std::sin(turn) * ey;
        const Eigen::Vector3d y_axis = (-f.n).cross(tx);  // the TCP frame's y: z x x
        bool fits = true;
        for (const Eigen::Vector2d& at : cupCentres(cup)) {
          const Eigen::Vector3d o = c + at.x() * tx + at.y() * y_axis;
          fits = fits && onFace(f, o);
          for (int ring = 1; fits && ring <= 3; ++ring)
            for (int k = 0; fits && k < 16; ++k) {
              const double a = 2 * kPi * k / 16, rr = r * ring / 3;
              fits = onFace(f, o + rr * (std::cos(a) * ex + std::sin(a) * ey));
            }
          // no surface of the part in the cup's column above the face
          fits = fits && !columnBlocked(surface, o, f.n, r, 0.5, cup.cup_height_mm);
          if (!fits) break;
        }
        if (!fits) continue;
        g.position_mm = c;
        if (pattern != 0) {
          g.closing = tx;
          g.free_turn = false;
        }
        out.push_back(g);
        placed = true;
      }
      if (placed) break;
    }
  }
  if (cupPatternOrder(cup) == 0) curvedCupGrasps(mesh, cup, max_grasps, surface, out);
  return out;
}

std::vector<GraspConfig> jawGrasps(const Mesh& mesh, const GripperConfig& jaw,
                                   std::size_t max_grasps) {
  const std::vector<Face> faces = flatFaces(mesh);
  const std::vector<Eigen::Vector3d> surface = ownSurface(mesh);
  const double cos_tol = std::cos(2.0 * kPi / 180.0);
  const double hy = jaw.finger_width_mm / 2, t = jaw.finger_thickness_mm, L = jaw.finger_length_mm;
  struct Found {
    GraspConfig g;
    double area;
  };
  std::vector<Found> found;
  for (std::size_t i = 0; i < faces.size(); ++i)
    for (std::size_t j = i + 1; j < faces.size(); ++j) {
      const Face &A = faces[i], &B = faces[j];
      if (A.n.dot(B.n) > -cos_tol) continue;  // not opposite
      const double w = A.d + B.d;             // A: n.x = dA, B: n.x = -dB
      if (w <= 0 || w < jaw.opening_min_mm || w > jaw.opening_max_mm) continue;
      const Eigen::Vector3d n = A.n;
      // the contact centre on the mid-plane: A's centroid first, then its triangles' centroids
      std::vector<Eigen::Vector3d> centres{A.centroid};
      for (const auto& tri : A.tris) centres.push_back((tri[0] + tri[1] + tri[2]) / 3);
      if (centres.size() > 200) centres.resize(200);
      const auto onBoth = [&](const Eigen::Vector3d& m) {
        return onFace(A, m + (A.d - n.dot(m)) * n) && onFace(B, m + (A.d - w - n.dot(m)) * n);
      };
      bool done = false;
      for (const Eigen::Vector3d& a0 : centres) {
        const Eigen::Vector3d m = a0 + (A.d - w / 2 - n.dot(a0)) * n;  // on the mid-plane
        if (!onBoth(m)) continue;
        // approaches in the mid-plane, 8 directions: the finger pads (width along y) on both
        // faces, and no surface of the part where a finger goes
        const Eigen::Vector3d e1 = n.unitOrthogonal(), e2 = n.cross(e1);
        for (int k = 0; k < 8 && !done; ++k) {
          const double ang = 2 * kPi * k / 8;
          const Eigen::Vector3d a = std::cos(ang) * e1 + std::sin(ang) * e2;  // into the part
          const Eigen::Vector3d y = a.cross(n);
          if (!onBoth(m + hy * y) || !onBoth(m - hy * y) || !onBoth(m - std::min(L, 2 * hy) * a))
            continue;
          bool free = true;
          for (const Eigen::Vector3d& p : surface) {
            const Eigen::Vector3d q = p - m;
            const double x = std::abs(q.dot(n)), z = q.dot(a), yy = std::abs(q.dot(y));
            if (x > w / 2 + 0.5 && x < w / 2 + t && yy < hy && z > -L && z < 0.5) {
              free = false;
              break;
            }
          }
          if (!free) continue;
          GraspConfig g;
          g.gripper = jaw.name;
          g.position_mm = m;
          g.approach = a;
          g.closing = n;
          g.width_mm = w;
          g.free_turn = false;
          found.push_back({g, std::min(A.area, B.area)});
          done = true;
        }
        if (done) break;
      }
    }
  std::stable_sort(found.begin(), found.end(),
                   [](const Found& a, const Found& b) { return a.area > b.area; });
  std::vector<GraspConfig> out;
  const double largest = found.empty() ? 1.0 : found.front().area;
  for (const Found& f : found) {
    if (out.size() >= max_grasps) break;
    out.push_back(f.g);
    out.back().priority = f.area / largest;
  }
  return out;
}

void check(const ToolSolid& c) {
  if (!(c.z_min_mm < c.z_max_mm))
    throw KeyError("z_min_mm", "must be below z_max_mm (" + configNumber(c.z_max_mm) + "), got " +
                                   configNumber(c.z_min_mm));
}

void check(const GripperConfig& c) {
  checkNotAbove(c.opening_min_mm, c.opening_max_mm, "opening_min_mm", "opening_max_mm");
  if (c.kind != "vacuum" && !c.cups.empty())
    throw KeyError("cups", "a plate of cups is a vacuum gripper's; this one is a " + c.kind);
  for (std::size_t i = 0; i < c.cups.size(); ++i)
    for (std::size_t j = 0; j < i; ++j) {
      const double apart =
          std::hypot(c.cups[i].x_mm - c.cups[j].x_mm, c.cups[i].y_mm - c.cups[j].y_mm);
      if (apart < c.cup_diameter_mm)
        throw KeyError("cups[" + std::to_string(i) + "]",
                       "overlaps cups[" + std::to_string(j) + "]: their axes are " +
                           configNumber(apart) + " mm apart, less than cup_diameter_mm (" +
                           configNumber(c.cup_diameter_mm) + ")");
    }
}

Eigen::Isometry3d flangeToTcp(const GripperConfig& g) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation() = g.tcp_xyz_mm;
  T.linear() = zyxToRotation(g.tcp_rxyz_deg * (kPi / 180));
  return T;
}

std::vector<ToolSolid> boxesFromMesh(const Mesh& mesh, double cell_mm) {
  if (mesh.triangles.empty() || mesh.vertices.empty())
    throw std::invalid_argument("the mesh has no triangles");
  if (!(cell_mm > 0)) throw std::invalid_argument("the cell must be larger than 0 mm");
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e18), hi = -lo;
  for (const auto& v : mesh.vertices) {
    lo = lo.cwiseMin(v.cast<double>());
    hi = hi.cwiseMax(v.cast<double>());
  }
  if (hi.z() > 1e-3)  // a lip exactly at the TCP, turned in floats
    throw std::invalid_argument(
        "it reaches " + fmt("%.1f", hi.z()) +
        " mm past the TCP (z > 0 in the TCP frame): the body lies behind the TCP, towards the "
        "flange");
  const double h = cell_mm;
  const int nx = std::max(1, static_cast<int>(std::ceil((hi.x() - lo.x()) / h)));
  const int ny = std::max(1, static_cast<int>(std::ceil((hi.y() - lo.y()) / h)));
  if (static_cast<double>(nx) * ny > 1e6)
    throw std::invalid_argument(fmt("it needs more than a million cells of %.2f mm", h));
  std::vector<double> zlo(static_cast<std::size_t>(nx * ny), 1e18), zhi(zlo.size(), -1e18);
  const auto add = [&](int i, int j, double z) {
    if (i < 0 || j < 0 || i >= nx || j >= ny) return;
    const auto k = static_cast<std::size_t>(j * nx + i);
    zlo[k] = std::min(zlo[k], z);
    zhi[k] = std::max(zhi[k], z);
  };
  const auto cellOf = [&](double x, double y) {
    return std::pair<int, int>{
        std::clamp(static_cast<int>(std::floor((x - lo.x()) / h)), 0, nx - 1),
        std::clamp(static_cast<int>(std::floor((y - lo.y()) / h)), 0, ny - 1)};
  };
  for (const Eigen::Vector3i& t : mesh.triangles) {
    const Eigen::Vector3d a = mesh.vertices[static_cast<std::size_t>(t[0])].cast<double>();
    const Eigen::Vector3d b = mesh.vertices[static_cast<std::size_t>(t[1])].cast<double>();
    const Eigen::Vector3d c = mesh.vertices[static_cast<std::size_t>(t[2])].cast<double>();
    // its vertices, points along its edges half a cell apart, and where its edges cross the
    // grid's lines (for the cells on both sides): with the corners below, a cell's column holds
    // the least and greatest z of the surface over it
    for (const auto& [p, q] : {std::pair{a, b}, std::pair{b, c}, std::pair{c, a}}) {
      const int n = std::max(1, static_cast<int>(std::ceil((q - p).head<2>().norm() / (h / 2))));
      for (int k = 0; k <= n; ++k) {
        const Eigen::Vector3d x = p + (q - p) * k / n;
        const auto [i, j] = cellOf(x.x(), x.y());
        add(i, j, x.z());
      }
      for (int axis = 0; axis < 2; ++axis) {
        const double from = std::min(p[axis], q[axis]), to = std::max(p[axis], q[axis]);
        if (to - from < 1e-12) continue;
        for (int g = static_cast<int>(std::ceil((from - lo[axis]) / h)); lo[axis] + g * h <= to;
             ++g) {
          const Eigen::Vector3d x =
              p + (q - p) * ((lo[axis] + g * h - p[axis]) / (q[axis] - p[axis]));
          const auto [i, j] = cellOf(x.x(), x.y());
          add(axis == 0 ? g - 1 : i, axis == 0 ? j : g - 1, x.z());
          add(axis == 0 ? g : i, axis == 0 ? j : g, x.z());
        }
      }
    }
    // the grid's corners under it (z on its plane), for the four cells that share each
    const double den = (b.y() - c.y()) * (a.x() - c.x()) + (c.x() - b.x()) * (a.y() - c.y());
    if (std::abs(den) < 1e-12) continue;  // seen edge on: its edges are sampled
    const int i0 = static_cast<int>(std::ceil((std::min({a.x(), b.x(), c.x()}) - lo.x()) / h));
    const int i1 = static_cast<int>(std::floor((std::max({a.x(), b.x(), c.x()}) - lo.x()) / h));
    const int j0 = static_cast<int>(std::ceil((std::min({a.y(), b.y(), c.y()}) - lo.y()) / h));
    const int j1 = static_cast<int>(std::floor((std::max({a.y(), b.y(), c.y()}) - lo.y()) / h));
    for (int j = j0; j <= j1; ++j)
      for (int i = i0; i <= i1; ++i) {
        const double x = lo.x() + i * h, y = lo.y() + j * h;
        const double l1 = ((b.y() - c.y()) * (x - c.x()) + (c.x() - b.x()) * (y - c.y())) / den;
        const double l2 = ((c.y() - a.y()) * (x - c.x()) + (a.x() - c.x()) * (y - c.y())) / den;
        const double l3 = 1 - l1 - l2;
        if (l1 < -1e-9 || l2 < -1e-9 || l3 < -1e-9) continue;
        const double z = l1 * a.z() + l2 * b.z() + l3 * c.z();
        for (int dj = -1; dj <= 0; ++dj)
          for (int di = -1; di <= 0; ++di) add(i + di, j + dj, z);
      }
  }
  // each cell's column rounded out to the grid's step, then runs along x, then along y
  const auto key = [&](std::size_t k) {
    // (a rounding error of the interpolation does not take a whole cell more)
    return std::pair<long, long>{static_cast<long>(std::floor(zlo[k] / h + 1e-6)),
                                 static_cast<long>(std::ceil(zhi[k] / h - 1e-6))};
  };
  struct Open {
    int i0, i1, j0, j1;
    std::pair<long, long> z;
  };
  std::vector<Open> open, done;
  for (int j = 0; j < ny; ++j) {
    std::vector<Open> row;
    for (int i = 0; i < nx; ++i) {
      const auto k = static_cast<std::size_t>(j * nx + i);
      if (zlo[k] > zhi[k]) continue;
      if (!row.empty() && row.back().i1 == i - 1 && row.back().z == key(k))
        row.back().i1 = i;
      else
        row.push_back({i, i, j, j, key(k)});
    }
    std::vector<Open> next;
    for (Open& r : row) {
      const auto it = std::find_if(open.begin(), open.end(), [&](const Open& o) {
        return o.i0 == r.i0 && o.i1 == r.i1 && o.z == r.z && o.j1 == j - 1;
      });
      if (it != open.end()) {
        r.j0 = it->j0;
        open.erase(it);
      }
      next.push_back(r);
    }
    done.insert(done.end(), open.begin(), open.end());
    open = std::move(next);
  }
  done.insert(done.end(), open.begin(), open.end());
  std::vector<ToolSolid> out;
  for (const Open& o : done) {
    ToolSolid b;
    b.shape = "box";
    b.size_x_mm = (o.i1 - o.i0 + 1) * h;
    b.size_y_mm = (o.j1 - o.j0 + 1) * h;
    b.x_mm = lo.x() + (o.i0 + o.i1 + 1) * h / 2;
    b.y_mm = lo.y() + (o.j0 + o.j1 + 1) * h / 2;
    b.z_min_mm = static_cast<double>(o.z.first) * h;
    b.z_max_mm = std::min(static_cast<double>(o.z.second) * h, 0.0);
    if (b.z_max_mm <= b.z_min_mm) b.z_max_mm = std::min(b.z_min_mm + h, 0.0);
    if (b.z_max_mm <= b.z_min_mm) b.z_min_mm = b.z_max_mm - h;
    out.push_back(b);
  }
  return out;
}

std::vector<Eigen::Vector2d> cupCentres(const GripperConfig& g) {
  std::vector<Eigen::Vector2d> out;
  for (const CupOffset& c : g.cups) out.emplace_back(c.x_mm, c.y_mm);
  if (out.empty()) out.emplace_back(0, 0);
  return out;
}

int cupPatternOrder(const GripperConfig& g) {
  const std::vector<Eigen::Vector2d> at = cupCentres(g);
  if (at.size() == 1 && at[0].norm() < 0.1) return 0;
  for (int n = static_cast<int>(2 * at.size()); n >= 2; --n) {
    const Eigen::Rotation2Dd turn(2 * kPi / n);
    const bool maps = std::all_of(at.begin(), at.end(), [&](const Eigen::Vector2d& a) {
      return std::any_of(at.begin(), at.end(),
                         [&](const Eigen::Vector2d& b) { return (turn * a - b).norm() < 0.1; });
    });
    if (maps) return n;
  }
  return 1;
}

void check(const GraspConfig& c) {
  if (std::abs(c.approach.norm() - 1.0) > 1e-3)
    throw KeyError("approach",
                   "must be a unit vector, got length " + configNumber(c.approach.norm()));
  if (std::abs(c.closing.norm() - 1.0) > 1e-3)
    throw KeyError("closing",
                   "must be a unit vector, got length " + configNumber(c.closing.norm()));
}

Eigen::Isometry3d graspFrame(const GraspConfig& g) {
  const Eigen::Vector3d z = g.approach.normalized();
  Eigen::Vector3d x = g.closing - g.closing.dot(z) * z;
  x = x.norm() < 1e-6 ? Eigen::Vector3d(z.unitOrthogonal()) : Eigen::Vector3d(x.normalized());
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear().col(0) = x;
  T.linear().col(1) = z.cross(x);
  T.linear().col(2) = z;
  T.translation() = g.position_mm;
  return T;
}

GraspPlan planGrasps(const std::vector<Detection>& detections, const Model& model,
                     const std::vector<GraspConfig>& grasps, const GraspPlanConfig& config,
                     const GraspWorld& world, double verify_inlier_mm) {
  GraspPlan plan;
  if (detections.empty() || grasps.empty() || !world.cloud) return plan;
  const double own = config.own_tolerance_mm > 0 ? config.own_tolerance_mm : 3 * verify_inlier_mm;
  const Checker checker(detections, model, config, world, own);
  const std::vector<Eigen::Isometry3d> equivalents =
      model.symmetry.trivial() ? std::vector<Eigen::Isometry3d>{Eigen::Isometry3d::Identity()}
                               : model.symmetry.elements(config.turn_steps);
  // Per grasp, its poses on the part (model frame): the symmetric equivalents x the turns about
  // the approach (a jaw: its two sides; a plate of cups: its pattern's own symmetry), made once
  // for all detections.
  struct Pose {
    Eigen::Isometry3d T_obj_tcp;
    std::size_t e;  ///< the equivalent it turns
  };
  std::vector<std::vector<Pose>> poses(grasps.size());
  std::vector<int> patterns(grasps.size(), 0);
  for (std::size_t gi = 0; gi < grasps.size(); ++gi) {
    const GripperConfig* gripper = findGripper(config, grasps[gi].gripper);
    if (!gripper) continue;
    const int pattern = gripper->kind == "vacuum" ? cupPatternOrder(*gripper) : 2;
    patterns[gi] = pattern;
    const int turns = gripper->kind == "jaw"                 ? 2
                      : pattern == 0 && grasps[gi].free_turn ? config.turn_steps
                      : pattern == 0                         ? 1
                                                             : pattern;
    const Eigen::Isometry3d T_obj_grasp = graspFrame(grasps[gi]);
    std::vector<Eigen::Isometry3d> turned;
    for (int t = 0; t < turns; ++t)
      turned.push_back(T_obj_grasp *
                       Eigen::AngleAxisd(2 * kPi * t / turns, Eigen::Vector3d::UnitZ()));
    for (std::size_t e = 0; e < equivalents.size(); ++e)
      for (const Eigen::Isometry3d& T : turned) poses[gi].push_back({equivalents[e] * T, e});
  }
  const std::size_t n = detections.size() * grasps.size();
  std::vector<GraspCandidate> out(n);
  // One task per (detection, grasp), the finer split balancing the threads best (parts under
  // others are refused quickly, free ones checked in full); its turns share one memo.
  tbb::parallel_for(std::size_t{0}, n, [&](std::size_t k) {
    const std::size_t di_ = k / grasps.size(), gi_ = k % grasps.size();
    const int di = static_cast<int>(di_);
    Memo memo = checker.memo(di);
    const Detection& d = detections[di_];
    {
      const int gi = static_cast<int>(gi_);
      const GraspConfig& g = grasps[gi_];
      GraspCandidate& cand = out[di_ * grasps.size() + gi_];
      cand.detection = di;
      cand.grasp = gi;
      const GripperConfig* gripper = findGripper(config, g.gripper);
      if (!gripper) {
        cand.refusal = "unreachable: no gripper '" + g.gripper + "'";
        return;
      }
      const int pattern = patterns[gi_];
      struct Variant {
        Eigen::Isometry3d T_cam_tcp, T_rob_tcp;
        double tilt, wrist;
        std::size_t e;  ///< the equivalent it turns
      };
      std::vector<Variant> variants;
      variants.reserve(poses[gi_].size());
      for (const Pose& p : poses[gi_]) {
        Variant v;
        v.e = p.e;
        v.T_cam_tcp = d.T_cam_obj * p.T_obj_tcp;
        v.T_rob_tcp = world.T_rob_cam * v.T_cam_tcp;
        const double down = -v.T_rob_tcp.linear()(2, 2);  // approach . (0, 0, -1)
        v.tilt = deg(std::acos(std::clamp(down, -1.0, 1.0)));
        // the angle of R_ref^T R: acos((trace - 1) / 2), the trace as an elementwise product
        const double trace = world.R_rob_ref.cwiseProduct(v.T_rob_tcp.linear()).sum();
        v.wrist = deg(std::acos(std::clamp((trace - 1) / 2, -1.0, 1.0)));
        variants.push_back(v);
      }
      std::stable_sort(variants.begin(), variants.end(),
                       [](const Variant& a, const Variant& b) { return a.wrist < b.wrist; });
      // A single cup whose body is round about the approach meets the same things at every turn
      // of it: one check per equivalent (the turns differ in the wrist only).
      const bool round =
          gripper->kind == "vacuum" && pattern == 0 &&
          std::all_of(gripper->body.begin(), gripper->body.end(), [](const ToolSolid& b) {
            return b.shape == "cylinder" && b.x_mm == 0 && b.y_mm == 0;
          });
      const Tool tool(*gripper, g, config.clearance_mm, world.approach_mm);
      std::vector<std::optional<Verdict>> checked(equivalents.size());
      bool set = false;
      for (const Variant& v : variants) {
        // sorted by turn: past the limit, every later variant is too
        Verdict verdict;
        if (v.wrist > config.max_wrist_turn_deg + 1e-9) {
          verdict.why = fmt("unreachable: wrist turn %.0f deg", v.wrist);
        } else if (round && checked[v.e]) {
          verdict = *checked[v.e];
        } else {
          verdict = checker.check(*gripper, g, tool, memo, v.T_cam_tcp, v.T_rob_tcp, v.tilt);
          if (round) checked[v.e] = verdict;
        }
        if (!set || verdict.why.empty()) {
          cand.T_cam_tcp = v.T_cam_tcp;
          cand.T_rob_tcp = v.T_rob_tcp;
          cand.tilt_deg = v.tilt;
          cand.wrist_turn_deg = v.wrist;
          cand.refusal = verdict.why;
          cand.room_mm = std::min(verdict.room, config.clearance_mm + config.clearance_score_mm);
          set = true;
        }
        if (verdict.why.empty()) break;
      }
      cand.height_mm = world.bin.taught() ? world.bin.floor.distance(cand.T_cam_tcp.translation())
                                          : cand.T_rob_tcp.translation().z();
      if (cand.feasible()) {
        const double room =
            config.clearance_score_mm > 0
                ? std::clamp((cand.room_mm - config.clearance_mm) / config.clearance_score_mm, 0.0,
                             1.0)
                : 1.0;
        cand.score = g.priority * d.score *
                     (1.0 - 0.5 * cand.tilt_deg / std::max(config.max_tilt_deg, 1e-9)) *
                     (1.0 - config.clearance_weight * (1.0 - room));
      }
    }
  });
  // the height term, between the frame's lowest and highest feasible grasp
  double lo = 1e18, hi = -1e18;
  for (const GraspCandidate& c : out)
    if (c.feasible()) lo = std::min(lo, c.height_mm), hi = std::max(hi, c.height_mm);
  for (GraspCandidate& c : out)
    if (c.feasible())
      c.score *=
          1.0 - config.height_weight * (hi - lo > 1e-9 ? (hi - c.height_mm) / (hi - lo) : 0.0);
  std::stable_sort(out.begin(), out.end(), [&](const GraspCandidate& a, const GraspCandidate& b) {
    if (a.feasible() != b.feasible()) return a.feasible();
    if (!a.feasible()) return false;  // refused: in detection, grasp order
    if (std::abs(a.score - b.score) > 1e-9) return a.score > b.score;
    return a.T_cam_tcp.translation().z() < b.T_cam_tcp.translation().z();
  });
  plan.candidates = std::move(out);
  return plan;
}

void checkGrasps(const std::vector<GraspConfig>& grasps, const GraspPlanConfig& config,
                 const BinModel& bin) {
  for (std::size_t i = 0; i < config.grippers.size(); ++i)
    for (std::size_t j = 0; j < i; ++j)
      if (config.grippers[i].name == config.grippers[j].name)
        throw KeyError(
            "grippers[" + std::to_string(i) + "].name",
            "'" + config.grippers[i].name + "' names grippers[" + std::to_string(j) + "] already");
  if (bin.taught()) {
    const Eigen::Vector3d size = bin.inside_max - bin.inside_min;
    const double narrowest = std::min(size.x(), size.y());
    for (std::size_t i = 0; i < config.grippers.size(); ++i) {
      const GripperConfig& g = config.grippers[i];
      double span = 0;  // a plate of cups: its cups' outermost extent
      for (const Eigen::Vector2d& a : cupCentres(g))
        for (const Eigen::Vector2d& b : cupCentres(g)) span = std::max(span, (a - b).norm());
      const double wide = g.kind == "vacuum" ? span + g.cup_diameter_mm
                                             : g.opening_max_mm + 2 * g.finger_thickness_mm;
      if (wide > narrowest)
        throw KeyError("grippers[" + std::to_string(i) + "]." +
                           (g.kind != "vacuum"  ? "opening_max_mm"
                            : g.cups.size() > 1 ? "cups"
                                                : "cup_diameter_mm"),
                       "the gripper (" + configNumber(wide) +
                           " mm) is wider than the taught bin's inside (" +
                           configNumber(narrowest) + " mm)");
    }
  }
  for (std::size_t i = 0; i < grasps.size(); ++i) {
    const GraspConfig& g = grasps[i];
    const GripperConfig* gripper = findGripper(config, g.gripper);
    const std::string key = "grasps[" + std::to_string(i) + "]";
    if (!gripper) {
      std::string names;
      for (const GripperConfig& c : config.grippers) names += (names.empty() ? "" : ", ") + c.name;
      throw KeyError(key + ".gripper", "no gripper named '" + g.gripper + "' in grasp.grippers (" +
                                           (names.empty() ? "none" : names) + ")");
    }
    if (gripper->kind == "jaw" &&
        (g.width_mm < gripper->opening_min_mm || g.width_mm > gripper->opening_max_mm))
      throw KeyError(key + ".width_mm", "outside gripper '" + gripper->name + "''s opening (" +
                                            configNumber(gripper->opening_min_mm) + " to " +
                                            configNumber(gripper->opening_max_mm) + " mm), got " +
                                            configNumber(g.width_mm));
    if ((gripper->kind == "jaw" || cupPatternOrder(*gripper) != 0) &&
        std::abs(g.approach.normalized().dot(g.closing.normalized())) > 1e-3)
      throw KeyError(key + ".closing", "must be perpendicular to approach");
  }
}

void checkGraspsOnPart(const std::vector<GraspConfig>& grasps, const Model& model,
                       double tolerance_mm) {
  for (std::size_t i = 0; i < grasps.size(); ++i) {
    std::size_t idx;
    double d2;
    if (!model.nearest.nearest(grasps[i].position_mm, idx, d2)) return;
    const double allowed = tolerance_mm + grasps[i].width_mm / 2;
    if (std::sqrt(d2) > allowed)
      throw KeyError("grasps[" + std::to_string(i) + "].position_mm",
                     "the TCP lies " + configNumber(std::sqrt(d2)) +
                         " mm from the part's surface (at most " + configNumber(allowed) +
                         "): a grasp outside the part");
  }
}

}  // namespace binpick
