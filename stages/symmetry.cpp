#include "stages/symmetry.hpp"

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>
#include <stdexcept>

#include "cloud/mesh.hpp"
#include "stages/point_index.hpp"

namespace binpick {

namespace {

constexpr double kPi = 3.14159265358979323846;

Eigen::Isometry3d turnAbout(const Eigen::Vector3d& center, const Eigen::Vector3d& axis,
                            double angle) {
  Eigen::Isometry3d g = Eigen::Isometry3d::Identity();
  g.linear() = Eigen::AngleAxisd(angle, axis).toRotationMatrix();
  g.translation() = center - g.linear() * center;
  return g;
}

double rotationAngle(const Eigen::Matrix3d& R) {
  return std::acos(std::clamp((R.trace() - 1) / 2, -1.0, 1.0));
}

// Any unit vector perpendicular to `u`.
Eigen::Vector3d perpendicular(const Eigen::Vector3d& u) {
  const Eigen::Vector3d a = std::abs(u.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
  return (a - a.dot(u) * u).normalized();
}

std::string vec(const Eigen::Vector3d& v) {
  char b[96];
  std::snprintf(b, sizeof b, "[%.4g %.4g %.4g]", v.x() + 0.0, v.y() + 0.0, v.z() + 0.0);
  return b;
}

}  // namespace

std::vector<Eigen::Isometry3d> SymmetryGroup::elements(int steps) const {
  const int n = order == 0 ? std::max(1, steps) : std::max(1, order);
  std::vector<Eigen::Isometry3d> out;
  for (int k = 0; k < n; ++k) out.push_back(turnAbout(center, axis, 2 * kPi * k / n));
  if (flip) {
    const Eigen::Isometry3d f = turnAbout(center, flip_axis, kPi);
    for (int k = 0; k < n; ++k) out.push_back(out[static_cast<std::size_t>(k)] * f);
  }
  return out;
}

std::string SymmetryGroup::name() const {
  if (trivial()) return "none";
  std::string s = flip ? "D" : "C";
  s += order == 0 ? "inf" : std::to_string(order);
  return s + " about " + vec(axis);
}

void check(const SymmetryKeys& c) {
  if (c.axis.norm() < 1e-6) throw KeyError("axis", "must not be zero");
  if (c.flip) {
    if (c.flip_axis.norm() < 1e-6) throw KeyError("flip_axis", "must not be zero");
    if (c.flip_axis.normalized().cross(c.axis.normalized()).norm() < 1e-3)
      throw KeyError("flip_axis", "must not be parallel to axis");
  }
}

SymmetryGroup symmetryFromKeys(const SymmetryKeys& keys) {
  check(keys);
  SymmetryGroup g;
  g.center = keys.center;
  g.axis = keys.axis.normalized();
  g.order = keys.order;
  g.flip = keys.flip;
  const Eigen::Vector3d f = keys.flip_axis - keys.flip_axis.dot(g.axis) * g.axis;
  g.flip_axis = f.norm() > 1e-6 ? f.normalized() : perpendicular(g.axis);
  return g;
}

SymmetryKeys keysFromSymmetry(const SymmetryGroup& g) {
  SymmetryKeys k;
  k.axis = g.axis;
  k.center = g.center;
  k.order = g.order;
  k.flip = g.flip;
  k.flip_axis = g.flip_axis;
  return k;
}

std::pair<double, double> poseError(const SymmetryGroup& g, const Eigen::Isometry3d& a,
                                    const Eigen::Isometry3d& b) {
  const double t = (a * g.center - b * g.center).norm();
  if (g.trivial()) return {t, rotationAngle(a.linear().transpose() * b.linear())};
  if (g.continuous()) {
    // min over turns about u of angle(Ra^T Rb R_u): the angle between Ra u and Rb u (a rotation
    // moves u by at most its angle, and the geodesic one that takes Rb u onto Ra u does it).
    const double c = std::clamp((a.linear() * g.axis).dot(b.linear() * g.axis), -1.0, 1.0);
    const double r = std::acos(c);
    return {t, g.flip ? std::min(r, kPi - r) : r};
  }
  double best = kPi;
  for (const auto& e : g.elements())
    best = std::min(best, rotationAngle(a.linear().transpose() * b.linear() * e.linear()));
  return {t, best};
}

Eigen::Isometry3d nearestEquivalent(const SymmetryGroup& g, const Eigen::Isometry3d& T,
                                    const Eigen::Matrix3d& R_target,
                                    const Eigen::Matrix3d& R_obj_frame) {
  if (g.trivial()) return T;
  // trace(R_target^T R_T E R_f) = trace(M E) with M = R_f R_target^T R_T.
  const Eigen::Matrix3d M = R_obj_frame * R_target.transpose() * T.linear();
  if (g.continuous()) {
    // E = F R_u(theta) (F: identity or the flip): trace(M F R_u) =
    // cos(theta) (tr(MF) - u^T MF u) + sin(theta) tr(MF [u]x) + u^T MF u.
    const Eigen::Vector3d& u = g.axis;
    Eigen::Matrix3d ux;
    ux << 0, -u.z(), u.y(), u.z(), 0, -u.x(), -u.y(), u.x(), 0;
    Eigen::Isometry3d best = T;
    double best_trace = -1e300;
    for (int branch = 0; branch < (g.flip ? 2 : 1); ++branch) {
      const Eigen::Isometry3d F =
          branch == 0 ? Eigen::Isometry3d::Identity() : turnAbout(g.center, g.flip_axis, kPi);
      // E = R_u(theta) F applied to model points: T * R_u * F; trace(M R_u F) = trace(F M R_u).
      const Eigen::Matrix3d N = F.linear() * M;
      const double a = N.trace() - u.dot(N * u), b = (N * ux).trace(), c = u.dot(N * u);
      const double theta = std::atan2(b, a);
      const double tr = std::hypot(a, b) + c;
      if (tr > best_trace) {
        best_trace = tr;
        best = T * turnAbout(g.center, u, theta) * F;
      }
    }
    return best;
  }
  Eigen::Isometry3d best = T;
  double best_trace = -1e300;
  for (const auto& e : g.elements()) {
    const double tr = (M * e.linear()).trace();
    if (tr > best_trace + 1e-12) {
      best_trace = tr;
      best = T * e;
    }
  }
  return best;
}

std::pair<Eigen::Vector3d, Eigen::Matrix3d> surfaceMoments(const Mesh& mesh) {
  double area = 0;
  Eigen::Vector3d first = Eigen::Vector3d::Zero();
  Eigen::Matrix3d second = Eigen::Matrix3d::Zero();
  for (const auto& t : mesh.triangles) {
    const Eigen::Vector3d a = mesh.vertices[static_cast<std::size_t>(t[0])].cast<double>();
    const Eigen::Vector3d b = mesh.vertices[static_cast<std::size_t>(t[1])].cast<double>();
    const Eigen::Vector3d c = mesh.vertices[static_cast<std::size_t>(t[2])].cast<double>();
    const double A = 0.5 * (b - a).cross(c - a).norm();
    if (!(A > 0)) continue;
    const Eigen::Vector3d s = a + b + c;
    area += A;
    first += A * s / 3;
    second += A / 12 * (a * a.transpose() + b * b.transpose() + c * c.transpose() + s * s.transpose());
  }
  if (!(area > 0)) throw std::invalid_argument("the mesh has no area");
  const Eigen::Vector3d centroid = first / area;
  return {centroid, second / area - centroid * centroid.transpose()};
}

namespace {

// One candidate test: maps the test sample by g and counts the points that find no surface.
class Tester {
 public:
  Tester(const Mesh& mesh, const SymmetrySearchConfig& config, double diameter) {
    const SurfaceSample ref = sampleSurface(mesh, static_cast<std::size_t>(config.reference_points), 7);
    const SurfaceSample test = sampleSurface(mesh, static_cast<std::size_t>(config.test_points), 11);
    ref_points_ = ref.points;
    ref_normals_ = ref.normals;
    index_ = PointIndex(ref_points_);
    for (std::size_t i = 0; i < test.points->size(); ++i) {
      points_.push_back((*test.points)[i].getVector3fMap().cast<double>());
      normals_.push_back((*test.normals)[i].getNormalVector3fMap().cast<double>());
    }
    tol_ = config.tolerance_mm > 0 ? config.tolerance_mm : std::max(0.1, 0.002 * diameter);
    const double spacing = std::sqrt(meshArea(mesh) / config.reference_points);
    reach2_ = std::pow(2 * spacing + tol_, 2);
  }
  double tolerance() const { return tol_; }

  /// Fraction of the sample that misses under g, using every `stride`th point; `dev` gets the
  /// 99th percentile of the tangent-plane distances of those that find a surface point.
  double miss(const Eigen::Isometry3d& g, std::size_t stride = 1, double* dev = nullptr) const {
    std::size_t k_idx[8];
    float k_d2[8];
    std::size_t missed = 0, total = 0;
    std::vector<double> d;
    for (std::size_t i = 0; i < points_.size(); i += stride) {
      ++total;
      const Eigen::Vector3d q = g * points_[i];
      const Eigen::Vector3d nq = g.linear() * normals_[i];
      const std::size_t k = index_.nearestK(q.cast<float>(), 8, k_idx, k_d2);
      double best = 1e300;
      for (std::size_t j = 0; j < k; ++j) {
        if (k_d2[j] > reach2_) break;
        const Eigen::Vector3d nr = (*ref_normals_)[k_idx[j]].getNormalVector3fMap().cast<double>();
        if (nr.dot(nq) < 0.85) continue;  // facing another way (the other side of a thin wall)
        const Eigen::Vector3d r = (*ref_points_)[k_idx[j]].getVector3fMap().cast<double>();
        best = std::min(best, std::abs((q - r).dot(nr)));
      }
      if (best > tol_) ++missed;
      else if (dev) d.push_back(best);
    }
    if (dev) {
      std::sort(d.begin(), d.end());
      *dev = d.empty() ? 0 : d[static_cast<std::size_t>(0.99 * static_cast<double>(d.size() - 1))];
    }
    return static_cast<double>(missed) / static_cast<double>(std::max<std::size_t>(1, total));
  }
  bool holds(const Eigen::Isometry3d& g, double max_miss, double* dev = nullptr) const {
    // A quick look at a tenth of the sample first: most candidates fail by far.
    if (miss(g, 10) > 10 * max_miss + 0.02) return false;
    return miss(g, 1, dev) <= max_miss;
  }

 private:
  CloudPtr ref_points_;
  NormalCloudPtr ref_normals_;
  PointIndex index_;
  std::vector<Eigen::Vector3d> points_, normals_;
  double tol_ = 0.1, reach2_ = 1;
};

}  // namespace

namespace {

/// The principal axes and moments of a mesh's surface.
struct SymmetryGeometry {
  SymmetryGeometry(const Mesh& mesh, const SymmetrySearchConfig& config) {
    const auto mc = surfaceMoments(mesh);
    c = mc.first;
    const Eigen::AlignedBox3f box = meshBounds(mesh);
    diameter = static_cast<double>((box.max() - box.min()).norm());
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(mc.second);
    lam = es.eigenvalues();  // ascending
    E = es.eigenvectors();
    const double scale = std::max(lam(2), 1e-12);
    eq01 = (lam(1) - lam(0)) / scale < config.equal_moments;
    eq12 = (lam(2) - lam(1)) / scale < config.equal_moments;
  }
  Eigen::Vector3d c, lam;
  Eigen::Matrix3d E;
  double diameter = 0;
  bool eq01 = false, eq12 = false;
};

/// The group of the candidate turns that hold with at most `max_miss` of the sample missing.
SymmetryFound searchGroup(const SymmetryGeometry& geo, const Tester& tester,
                          const SymmetrySearchConfig& config, double max_miss) {
  const Eigen::Vector3d& c = geo.c;
  const Eigen::Matrix3d& E = geo.E;
  const bool eq01 = geo.eq01, eq12 = geo.eq12;
  SymmetryFound found;
  found.group.center = c;
  double worst = 0;
  auto holds = [&](const Eigen::Isometry3d& g) {
    double dev = 0;
    const bool ok = tester.holds(g, max_miss, &dev);
    if (ok) worst = std::max(worst, dev);
    return ok;
  };

  if (eq01 != eq12) {
    // One axis apart from a plane of equal moments: the only axis an order >= 3 can have.
    const int u_col = eq01 ? 2 : 0;
    const Eigen::Vector3d u = E.col(u_col);
    found.group.axis = u;
    bool continuous = true;
    for (double f : {0.1234, 0.3819, 0.7071})
      continuous = continuous && holds(turnAbout(c, u, 2 * kPi * f));
    int order = 1;
    if (continuous) {
      order = 0;
    } else {
      for (int n = config.max_order; n >= 2; --n)
        if (holds(turnAbout(c, u, 2 * kPi / n))) {
          order = n;
          break;
        }
    }
    found.group.order = order;
    // Half turns about an axis across u: any one for a continuous group; for order n they
    // repeat every pi / n, so scan that range, coarse, then finer about the best.
    const Eigen::Vector3d p0 = E.col(u_col == 2 ? 0 : 1);
    const Eigen::Vector3d p1 = u.cross(p0);
    const auto across = [&](double phi) { return (std::cos(phi) * p0 + std::sin(phi) * p1).normalized(); };
    if (order == 0) {
      if (holds(turnAbout(c, p0, kPi))) {
        found.group.flip = true;
        found.group.flip_axis = p0;
      }
    } else {
      const double range = kPi / std::max(1, order);
      double best_phi = 0, best_miss = 2;
      const int steps = 180;
      for (int s = 0; s < steps; ++s) {
        const double phi = range * s / steps;
        const double m = tester.miss(turnAbout(c, across(phi), kPi), 10);
        if (m < best_miss) best_miss = m, best_phi = phi;
      }
      const double step = range / steps;
      for (int s = -20; s <= 20; ++s) {
        const double phi = best_phi + step * s / 10;
        const double m = tester.miss(turnAbout(c, across(phi), kPi), 3);
        if (m < best_miss) best_miss = m, best_phi = phi;
      }
      if (holds(turnAbout(c, across(best_phi), kPi))) {
        found.group.flip = true;
        found.group.flip_axis = across(best_phi);
      }
    }
  } else {
    // Three distinct moments: only half turns about the principal axes. With three equal
    // moments (a cube, a sphere) the axes are not determined by the moments: only the
    // eigensolver's three are tried, and the search says it is incomplete.
    if (eq01 && eq12) {
      found.complete = false;
      found.note = "all three principal moments equal: only three axes tested, set "
                   "model.symmetry_group by hand; ";
    }
    std::vector<int> two_fold;
    for (int k = 2; k >= 0; --k)
      if (holds(turnAbout(c, E.col(k), kPi))) two_fold.push_back(k);
    if (!two_fold.empty()) {
      found.group.axis = E.col(two_fold[0]);
      found.group.order = 2;
      if (two_fold.size() >= 2) {
        found.group.flip = true;
        found.group.flip_axis = E.col(two_fold[1]);
      }
    }
  }
  if (found.group.trivial()) {
    found.group.axis = Eigen::Vector3d::UnitZ();
    found.group.flip_axis = Eigen::Vector3d::UnitX();
  }
  // A canonical sign: the axes point towards +z (+x, +y on ties), so the profile reads the same
  // for the same part whatever the eigensolver returned.
  auto canon = [](Eigen::Vector3d v) {
    for (int i = 0; i < 3; ++i)
      if (std::abs(v(i)) < 1e-9) v(i) = 0;  // no -0 or 1e-17 in a profile
    v.normalize();
    for (int i : {2, 0, 1})
      if (std::abs(v(i)) > 1e-9) return v(i) < 0 ? Eigen::Vector3d(-v) : v;
    return v;
  };
  found.group.axis = canon(found.group.axis);
  found.group.flip_axis = canon(found.group.flip_axis);
  found.deviation_mm = worst;
  return found;
}

}  // namespace

SymmetryFound findSymmetry(const Mesh& mesh, const SymmetrySearchConfig& config) {
  if (mesh.triangles.empty()) throw std::invalid_argument("the mesh has no triangles");
  const SymmetryGeometry geo(mesh, config);
  const Tester tester(mesh, config, geo.diameter);
  SymmetryFound found = searchGroup(geo, tester, config, config.max_miss_fraction);
  // The near symmetry: the same search with near_miss_fraction; kept when it finds more.
  const SymmetryFound near = searchGroup(geo, tester, config, config.near_miss_fraction);
  const auto count = [](const SymmetryGroup& g) {
    return g.continuous() ? 1000000 : g.order * (g.flip ? 2 : 1);
  };
  if (count(near.group) > count(found.group)) found.near = near.group;
  std::ostringstream note;
  note << "principal moments " << std::sqrt(geo.lam(0)) << ", " << std::sqrt(geo.lam(1)) << ", "
       << std::sqrt(geo.lam(2)) << " mm (rms); tolerance " << tester.tolerance() << " mm; "
       << found.note << "found " << found.group.name();
  if (!found.near.trivial()) note << ", nearly " << found.near.name();
  found.note = note.str();
  return found;
}

std::vector<Eigen::Isometry3d> twinTurns(const Mesh& mesh, const SymmetryGroup& symmetry,
                                         const SymmetryGroup& near) {
  std::vector<Eigen::Isometry3d> candidates;
  if (!near.trivial())
    for (const auto& e : near.elements(12)) candidates.push_back(e);
  if (!mesh.triangles.empty()) {
    const auto [c, C] = surfaceMoments(mesh);
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(C);
    for (int k = 0; k < 3; ++k) candidates.push_back(turnAbout(c, es.eigenvectors().col(k), kPi));
  }
  std::vector<Eigen::Isometry3d> out;
  for (const auto& g : candidates) {
    const auto [t, r] = poseError(symmetry, Eigen::Isometry3d::Identity(), g);
    if (r < 1e-3 && t < 1e-3) continue;  // the identity, or a symmetry of the part
    bool known = false;
    for (const auto& o : out) {
      const auto [t2, r2] = poseError(symmetry, o, g);
      known = known || (r2 < 1e-3 && t2 < 1e-3);
    }
    if (!known) out.push_back(g);
  }
  return out;
}

}  // namespace binpick
