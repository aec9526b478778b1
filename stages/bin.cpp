/// \file bin.cpp
/// Teaching the bin from its empty capture, and the crop and floor of every frame with it.

#include "stages/bin.hpp"

#include <pcl/ModelCoefficients.h>
#include <pcl/kdtree/kdtree_flann.h>
#include <pcl/segmentation/sac_segmentation.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <vector>

#include "core/config_io.hpp"

namespace binpick {

namespace {

constexpr double kPi = 3.14159265358979323846;
double toRad(double deg) { return deg * kPi / 180.0; }

std::string fmt(double v, int digits = 2) {
  std::ostringstream o;
  o.setf(std::ios::fixed);
  o.precision(digits);
  o << v;
  return o.str();
}

void checkUnit(const BinPlane& p, const char* key) {
  const double n = p.normal.norm();
  if (n > 0 && std::abs(n - 1.0) > 1e-3)
    throw KeyError(std::string(key) + "normal",
                   "must be a unit vector (length 1 within 0.001), got length " + configNumber(n));
}

/// The median distance between neighbouring points: of horizontally adjacent pixels on a grid
/// (gridSpacing), else of each point to its nearest neighbour, on up to 2000 points.
double pointSpacing(const Cloud& finite, const Cloud& original) {
  if (const double g = gridSpacing(original); g > 0) return g;
  if (finite.size() < 2) return 0;
  auto cloud = std::make_shared<Cloud>(finite);
  pcl::KdTreeFLANN<Point> tree;
  tree.setInputCloud(cloud);
  const std::size_t stride = std::max<std::size_t>(1, finite.size() / 2000);
  std::vector<float> d;
  pcl::Indices idx(2);
  std::vector<float> sq(2);
  for (std::size_t i = 0; i < finite.size(); i += stride)
    if (tree.nearestKSearch(finite[i], 2, idx, sq) == 2) d.push_back(std::sqrt(sq[1]));
  if (d.empty()) return 0;
  std::nth_element(d.begin(), d.begin() + static_cast<long>(d.size() / 2), d.end());
  return d[d.size() / 2];
}

/// Every stride-th point of `in`, at most `max_points` of them.
CloudPtr strided(const Cloud& in, int max_points) {
  const auto n = static_cast<std::size_t>(std::max(max_points, 1));
  const std::size_t stride = (in.size() + n - 1) / n;
  auto s = std::make_shared<Cloud>();
  s->reserve(in.size() / std::max<std::size_t>(stride, 1) + 1);
  for (std::size_t k = 0; k < in.size(); k += std::max<std::size_t>(stride, 1)) s->push_back(in[k]);
  return s;
}

/// One RANSAC plane of `sample` with PCL's SACSegmentation (model `model`, with `axis` and
/// `eps_rad` for the constrained ones), or nothing.
std::optional<BinPlane> ransacPlane(const CloudConstPtr& sample, int model, double distance,
                                    int iterations, const Eigen::Vector3d& axis = {0, 0, 0},
                                    double eps_rad = 0) {
  if (sample->size() < 3) return std::nullopt;
  pcl::SACSegmentation<Point> seg;
  seg.setOptimizeCoefficients(true);
  seg.setModelType(model);
  seg.setMethodType(pcl::SAC_RANSAC);
  seg.setDistanceThreshold(distance);
  seg.setMaxIterations(iterations);
  if (eps_rad > 0) {
    seg.setAxis(axis.cast<float>());
    seg.setEpsAngle(eps_rad);
  }
  seg.setInputCloud(sample);
  pcl::PointIndices inliers;
  pcl::ModelCoefficients c;
  seg.segment(inliers, c);
  if (c.values.size() != 4 || inliers.indices.size() < 3) return std::nullopt;
  BinPlane p;
  p.normal = Eigen::Vector3d(c.values[0], c.values[1], c.values[2]);
  const double n = p.normal.norm();
  if (!(n > 0) || !std::isfinite(c.values[3])) return std::nullopt;
  p.normal /= n;
  p.d = c.values[3] / n;
  return p;
}

/// The least-squares plane of the points of `in` within `distance` of `plane` (the normal of
/// their scatter's least eigenvalue, through their centroid), oriented as `plane`; with the
/// number of those points and their RMS distance from the result.
struct Fit {
  BinPlane plane;
  std::size_t points = 0;
  double rms = 0;
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
};
Fit refit(const Cloud& in, const BinPlane& plane, double distance) {
  Fit f;
  f.plane = plane;
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  std::vector<Eigen::Vector3d> pts;
  for (const auto& p : in) {
    const Eigen::Vector3d q = p.getVector3fMap().cast<double>();
    if (std::abs(plane.distance(q)) <= distance) {
      pts.push_back(q);
      sum += q;
    }
  }
  f.points = pts.size();
  if (pts.size() < 3) return f;
  const Eigen::Vector3d c = sum / static_cast<double>(pts.size());
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const auto& q : pts) cov += (q - c) * (q - c).transpose();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
  Eigen::Vector3d n = eig.eigenvectors().col(0);
  if (n.dot(plane.normal) < 0) n = -n;
  f.plane.normal = n;
  f.plane.d = -n.dot(c);
  f.centroid = c;
  double ss = 0;
  for (const auto& q : pts) ss += f.plane.distance(q) * f.plane.distance(q);
  f.rms = std::sqrt(ss / static_cast<double>(pts.size()));
  return f;
}

/// The point where three planes meet (they are independent: floor and two crossing walls).
Eigen::Vector3d meet(const BinPlane& a, const BinPlane& b, const BinPlane& c) {
  Eigen::Matrix3d A;
  A.row(0) = a.normal.transpose();
  A.row(1) = b.normal.transpose();
  A.row(2) = c.normal.transpose();
  return A.colPivHouseholderQr().solve(Eigen::Vector3d(-a.d, -b.d, -c.d));
}

BinPlane shifted(BinPlane p, double by) {
  p.d -= by;  // the plane `by` mm along its normal
  return p;
}

}  // namespace

void check(const BinPlane& c) { checkUnit(c, ""); }

void check(const BinModel& c) {
  const auto walls = c.walls();
  const char* const kNames[] = {"wall_1.", "wall_2.", "wall_3.", "wall_4."};
  checkUnit(c.floor, "floor.");
  for (std::size_t i = 0; i < walls.size(); ++i) checkUnit(*walls[i], kNames[i]);
  if (!c.taught()) {
    for (std::size_t i = 0; i < walls.size(); ++i)
      if (walls[i]->normal.squaredNorm() > 0)
        throw KeyError(std::string(kNames[i]) + "normal",
                       "a wall is given but the floor is not (floor.normal is zero)");
    return;
  }
  for (std::size_t i = 0; i < walls.size(); ++i)
    if (walls[i]->normal.squaredNorm() == 0)
      throw KeyError(std::string(kNames[i]) + "normal",
                     "a taught bin needs four walls; this one is not given");
  checkBelow(c.inside_min, c.inside_max, "inside_min", "inside_max");
}

void check(const BinConfig& c) { check(c.model); }

bool BinModel::inside(const Eigen::Vector3d& p) const {
  if ((p.array() < inside_min.array()).any() || (p.array() > inside_max.array()).any())
    return false;
  if (floor.distance(p) < -margin_mm) return false;
  for (const BinPlane* w : walls())
    if (w->distance(p) < margin_mm) return false;
  return true;
}

BinModel teachBin(const Cloud& capture, const TeachBinConfig& config, TeachBinReport* report) {
  checkConfig(config, "teach");
  TeachBinReport rep;
  Cloud finite;
  finite.reserve(capture.size());
  for (const auto& p : capture)
    if (pcl::isFinite(p)) finite.push_back(p);
  rep.points = finite.size();
  if (finite.empty())
    throw std::invalid_argument("the empty-bin capture has no finite point (" +
                                std::to_string(capture.size()) + " points, all NaN or none)");
  rep.spacing_mm = pointSpacing(finite, capture);
  if (!(rep.spacing_mm > 0))
    throw std::invalid_argument("the empty-bin capture's points all coincide: no point spacing");
  const double s = rep.spacing_mm;
  const double dist = config.plane_distance_spacings * s;
  const double total = static_cast<double>(finite.size());

  // The floor: the largest plane facing the camera (the origin), of the largest few planes.
  BinModel bin;
  Fit floor;
  bool found = false;
  {
    Cloud rest = finite;
    for (int k = 0; k < 6 && rest.size() >= 3 && !found; ++k) {
      const auto plane = ransacPlane(strided(rest, config.sample_points), pcl::SACMODEL_PLANE, dist,
                                     config.max_iterations);
      if (!plane) break;
      BinPlane p = *plane;
      if (p.d < 0) p = BinPlane{-p.normal, -p.d};  // the camera on the positive side
      Fit f = refit(rest, p, dist);
      // Twice: the second fit on the inliers of the first.
      f = refit(rest, f.plane, dist);
      const Eigen::Vector3d to_camera = -f.centroid.normalized();
      if (f.points >= 3 && f.plane.normal.dot(to_camera) >= std::cos(toRad(config.facing_deg))) {
        if (static_cast<double>(f.points) < config.min_floor_fraction * total)
          throw std::invalid_argument("no floor found: the largest plane facing the camera holds " +
                                      fmt(100.0 * static_cast<double>(f.points) / total, 1) +
                                      " % of the points (at least " +
                                      fmt(100.0 * config.min_floor_fraction, 1) +
                                      " % expected of an empty bin's floor)");
        floor = f;
        found = true;
        break;
      }
      Cloud next;
      for (const auto& q : rest)
        if (std::abs(p.distance(q.getVector3fMap().cast<double>())) > dist) next.push_back(q);
      rest.swap(next);
    }
  }
  if (!found)
    throw std::invalid_argument(
        "no floor found: no plane of the capture faces the camera (within " +
        fmt(config.facing_deg, 0) + " deg)");
  bin.floor = floor.plane;
  rep.floor_points = floor.points;
  rep.floor_rms_mm = floor.rms;

  // The walls: planes along the floor's normal among the points above the floor.
  Cloud above;
  for (const auto& q : finite)
    if (bin.floor.distance(q.getVector3fMap().cast<double>()) > dist) above.push_back(q);
  struct Wall {
    Fit fit;
    double top = 0;  // height above the floor of its highest inlier
  };
  std::vector<Wall> walls;
  const double wall_eps = toRad(config.wall_angle_deg);
  const auto min_wall = static_cast<std::size_t>(std::max(3.0, config.min_wall_fraction * total));
  for (int k = 0; k < 8 && above.size() >= min_wall; ++k) {
    const auto plane =
        ransacPlane(strided(above, config.sample_points), pcl::SACMODEL_PARALLEL_PLANE, dist,
                    config.max_iterations, bin.floor.normal, wall_eps);
    if (!plane) break;
    BinPlane p = *plane;
    if (p.distance(floor.centroid) < 0) p = BinPlane{-p.normal, -p.d};  // into the bin
    Fit f = refit(above, p, dist);
    if (f.points < min_wall) break;
    // The least-squares fit of a wall seen at a grazing angle may tilt: keep RANSAC's normal
    // when the refit leaves the floor's perpendicular.
    if (std::abs(f.plane.normal.dot(bin.floor.normal)) > std::sin(wall_eps)) f.plane = p;
    Wall w{f, 0};
    Cloud next;
    for (const auto& q : above) {
      const Eigen::Vector3d x = q.getVector3fMap().cast<double>();
      if (std::abs(p.distance(x)) > dist)
        next.push_back(q);
      else
        w.top = std::max(w.top, bin.floor.distance(x));
    }
    above.swap(next);
    walls.push_back(w);
  }
  // Two pairs of opposite walls, the pairs across each other, largest first.
  std::sort(walls.begin(), walls.end(),
            [](const Wall& a, const Wall& b) { return a.fit.points > b.fit.points; });
  const double cos_eps = std::cos(wall_eps), sin_eps = std::sin(wall_eps);
  std::array<int, 4> pick{-1, -1, -1, -1};
  const auto n = [&](int i) { return walls[static_cast<std::size_t>(i)].fit.plane.normal; };
  if (!walls.empty()) pick[0] = 0;
  for (int i = 1; i < static_cast<int>(walls.size()); ++i) {
    if (pick[1] < 0 && n(i).dot(n(pick[0])) < -cos_eps) pick[1] = i;
    if (pick[2] < 0 && std::abs(n(i).dot(n(pick[0]))) < sin_eps) pick[2] = i;
  }
  if (pick[2] >= 0)
    for (int i = 1; i < static_cast<int>(walls.size()); ++i)
      if (pick[3] < 0 && n(i).dot(n(pick[2])) < -cos_eps &&
          std::abs(n(i).dot(n(pick[0]))) < sin_eps)
        pick[3] = i;
  const int have =
      static_cast<int>(std::count_if(pick.begin(), pick.end(), [](int i) { return i >= 0; }));
  if (have < 4)
    throw std::invalid_argument("fewer than 4 walls: found " + std::to_string(walls.size()) +
                                " wall planes perpendicular to the floor (each with at least " +
                                std::to_string(min_wall) + " points), of which " +
                                std::to_string(have) +
                                " form two pairs of opposite walls across each other");
  BinPlane* out[] = {&bin.wall_1, &bin.wall_2, &bin.wall_3, &bin.wall_4};
  for (int k = 0; k < 4; ++k) {
    const Wall& w = walls[static_cast<std::size_t>(pick[k])];
    *out[k] = w.fit.plane;
    rep.wall_points[static_cast<std::size_t>(k)] = w.fit.points;
    bin.wall_height_mm = std::max(bin.wall_height_mm, w.top);
  }

  // The inside box: the corners of the inside, walls moved inwards by the margin, from the margin
  // below the floor to twice the wall height above it (a heap may stand above the rim).
  bin.margin_mm = config.margin_spacings * s;
  const BinPlane bottom = shifted(bin.floor, -bin.margin_mm);
  const BinPlane top = shifted(bin.floor, 2.0 * bin.wall_height_mm);
  Eigen::AlignedBox3d box;
  for (const BinPlane& f : {bottom, top})
    for (const BinPlane* a : {&bin.wall_1, &bin.wall_2})
      for (const BinPlane* b : {&bin.wall_3, &bin.wall_4})
        box.extend(meet(f, shifted(*a, bin.margin_mm), shifted(*b, bin.margin_mm)));
  bin.inside_min = box.min();
  bin.inside_max = box.max();
  if (!box.min().allFinite() || !box.max().allFinite() ||
      (box.min().array() >= box.max().array()).any())
    throw std::invalid_argument(
        "the walls found enclose no inside (the bin is narrower than "
        "twice the margin of " +
        fmt(bin.margin_mm) + " mm)");

  // Parts in the empty bin: points inside the walls raised above the floor.
  rep.parts_height_mm = std::max(config.parts_height_spacings * s, 8.0 * rep.floor_rms_mm);
  for (const auto& q : finite) {
    const Eigen::Vector3d x = q.getVector3fMap().cast<double>();
    if (!bin.inside(x)) continue;
    ++rep.inside_points;
    if (bin.floor.distance(x) > rep.parts_height_mm) ++rep.raised_points;
  }
  if (report) *report = rep;
  if (static_cast<double>(rep.raised_points) >
      config.max_parts_fraction * static_cast<double>(std::max<std::size_t>(rep.inside_points, 1)))
    throw std::invalid_argument(
        "parts in the empty bin: " + std::to_string(rep.raised_points) + " of the " +
        std::to_string(rep.inside_points) + " points inside the walls (" +
        fmt(100.0 * static_cast<double>(rep.raised_points) /
                static_cast<double>(std::max<std::size_t>(rep.inside_points, 1)),
            2) +
        " %, at most " + fmt(100.0 * config.max_parts_fraction, 2) + " % allowed) lie more than " +
        fmt(rep.parts_height_mm) + " mm above the floor");
  return bin;
}

CloudPtr cropToBin(const Cloud& in, const BinModel& bin, const CropBoxConfig& crop,
                   bool keep_organized) {
  const Eigen::Array3d lo = crop.min.array(), hi = crop.max.array();
  const auto keep = [&](const Point& p) {
    if (!pcl::isFinite(p)) return false;
    const Eigen::Vector3d q = p.getVector3fMap().cast<double>();
    if (crop.enabled && ((q.array() < lo).any() || (q.array() > hi).any())) return false;
    return bin.inside(q);
  };
  if (keep_organized && in.isOrganized()) {
    auto out = std::make_shared<Cloud>(in);
    out->is_dense = false;
    const float nan = std::numeric_limits<float>::quiet_NaN();
    for (Point& p : *out)
      if (!keep(p)) p.x = p.y = p.z = nan;
    return out;
  }
  auto out = std::make_shared<Cloud>();
  out->reserve(in.size() / 2);
  for (const Point& p : in)
    if (keep(p)) out->push_back(p);
  out->is_dense = true;
  return out;
}

PlaneRemovalResult removeBinFloor(const Cloud& in, const BinConfig& config,
                                  const PlaneConfig& plane) {
  PlaneRemovalResult result;
  if (!plane.enabled) {
    result.cloud = std::make_shared<Cloud>(in);
    return result;
  }
  const BinPlane& taught = config.model.floor;
  auto near = std::make_shared<Cloud>();
  for (const auto& p : in)
    if (std::abs(taught.distance(p.getVector3fMap().cast<double>())) <= config.refine_distance_mm)
      near->push_back(p);
  BinPlane floor = taught;
  const double eps = toRad(config.refine_angle_deg);
  CloudConstPtr sample = near;
  if (plane.sample_points > 0 && near->size() > static_cast<std::size_t>(plane.sample_points))
    sample = strided(*near, plane.sample_points);
  if (const auto refined = ransacPlane(sample, pcl::SACMODEL_PERPENDICULAR_PLANE, plane.distance_mm,
                                       plane.max_iterations, taught.normal, eps)) {
    BinPlane r = *refined;
    if (r.normal.dot(taught.normal) < 0) r = BinPlane{-r.normal, -r.d};
    std::size_t on = 0;
    for (const auto& p : *near)
      on += std::abs(r.distance(p.getVector3fMap().cast<double>())) <= plane.distance_mm;
    // Below the inside box's centre, the refined floor stays within the refine distance.
    const Eigen::Vector3d box_centre = 0.5 * (config.model.inside_min + config.model.inside_max);
    const Eigen::Vector3d at =
        box_centre - taught.distance(box_centre) * taught.normal;  // on the taught floor
    if (2 * on >= near->size() && r.normal.dot(taught.normal) >= std::cos(eps) &&
        std::abs(r.distance(at)) <= config.refine_distance_mm) {
      floor = r;
      result.floor_refined = true;
    }
  }
  result.planes.push_back(floor.coefficients());
  result.cloud = offPlanes(in, result.planes, plane.distance_mm);
  return result;
}

}  // namespace binpick
