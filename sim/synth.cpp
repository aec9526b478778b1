/// \file synth.cpp
/// Synthetic bin scenes: quasi-static resting poses from the convex hull, height-map stacking,
/// and a z-buffer renderer with exact per-pixel ray-plane depth, grazing-angle dropouts and
/// Gaussian range noise.

#include "sim/synth.hpp"

#include "core/file_write.hpp"

#include <pcl/surface/convex_hull.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <random>
#include <stdexcept>
#include <string>

#include "cloud/mesh.hpp"
#include "cloud/raster.hpp"
#include "sim/random.hpp"
#include "sim/structured_light.hpp"

namespace binpick {
namespace {

constexpr double kPi = 3.14159265358979323846;

using Random = SynthRandom;

// ------------------------------------------------------------------------------------------
// Resting poses
// ------------------------------------------------------------------------------------------

/// A face of the convex hull the part can rest on: its outward normal in the object frame and
/// the quasi-static probability weight.
struct RestingFace {
  Eigen::Vector3d normal;
  double weight = 0;
};

/// Volume centroid of a closed mesh from signed tetrahedra with the origin (divergence
/// theorem; Zhang & Chen 2001, "Efficient feature extraction for 2D/3D objects in mesh
/// representation", ICIP). Falls back to the vertex mean for open or flat meshes.
Eigen::Vector3d volumeCentroid(const Mesh& mesh) {
  double vol = 0;
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (const auto& t : mesh.triangles) {
    const Eigen::Vector3d a = mesh.vertices[t[0]].cast<double>();
    const Eigen::Vector3d b = mesh.vertices[t[1]].cast<double>();
    const Eigen::Vector3d d = mesh.vertices[t[2]].cast<double>();
    const double v = a.dot(b.cross(d)) / 6.0;
    vol += v;
    c += v * (a + b + d) / 4.0;
  }
  if (std::abs(vol) > 1e-9) return c / vol;
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& v : mesh.vertices) mean += v.cast<double>();
  return mean / std::max<std::size_t>(1, mesh.vertices.size());
}

/// Solid angle of triangle (a, b, c) seen from the origin (Van Oosterom & Strackee 1983,
/// "The solid angle of a plane triangle", IEEE Trans. Biomed. Eng. 30(2)).
double solidAngle(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  const double la = a.norm(), lb = b.norm(), lc = c.norm();
  const double num = std::abs(a.dot(b.cross(c)));
  const double den = la * lb * lc + a.dot(b) * lc + a.dot(c) * lb + b.dot(c) * la;
  return 2.0 * std::atan2(num, den);
}

/// Signed distance of 2-D point p from the boundary of the convex polygon `hull`
/// (counter-clockwise), positive inside.
double insideMargin(const std::vector<Eigen::Vector2d>& hull, const Eigen::Vector2d& p) {
  double margin = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < hull.size(); ++i) {
    const Eigen::Vector2d e = hull[(i + 1) % hull.size()] - hull[i];
    const Eigen::Vector2d q = p - hull[i];
    margin = std::min(margin, (e.x() * q.y() - e.y() * q.x()) / e.norm());
  }
  return margin;
}

/// 2-D convex hull, counter-clockwise, by Andrew's monotone chain (Andrew 1979, "Another
/// efficient algorithm for convex hulls in two dimensions", Inf. Proc. Letters 9(5)).
std::vector<Eigen::Vector2d> convexHull2d(std::vector<Eigen::Vector2d> pts) {
  std::sort(pts.begin(), pts.end(), [](const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
    return a.x() < b.x() || (a.x() == b.x() && a.y() < b.y());
  });
  if (pts.size() < 3) return pts;
  const auto turn = [](const Eigen::Vector2d& o, const Eigen::Vector2d& a,
                       const Eigen::Vector2d& b) {
    return (a.x() - o.x()) * (b.y() - o.y()) - (a.y() - o.y()) * (b.x() - o.x());
  };
  std::vector<Eigen::Vector2d> h(2 * pts.size());
  std::size_t k = 0;
  for (std::size_t i = 0; i < pts.size(); ++i) {
    while (k >= 2 && turn(h[k - 2], h[k - 1], pts[i]) <= 1e-12) --k;
    h[k++] = pts[i];
  }
  for (std::size_t i = pts.size() - 1, lo = k + 1; i-- > 0;) {
    while (k >= lo && turn(h[k - 2], h[k - 1], pts[i]) <= 1e-12) --k;
    h[k++] = pts[i];
  }
  h.resize(k - 1);
  return h;
}

/// Faces of the convex hull on which the part rests stably, weighted by the quasi-static
/// estimate of Goldberg et al. 1999 ("Part pose statistics: estimators and experiments", IEEE
/// Trans. Robot. Autom. 15(5)): the probability of a face is the solid angle it subtends at the
/// centre of mass. A face is stable when the centre of mass projects inside its support polygon
/// (with a margin, so that parts do not balance on knife edges). Mass of unstable faces is
/// simply dropped (renormalized) instead of being rolled onto the neighbouring face.
std::vector<RestingFace> restingFaces(const Mesh& mesh) {
  const Eigen::Vector3d com = volumeCentroid(mesh);
  pcl::PointCloud<pcl::PointXYZ>::Ptr verts(new pcl::PointCloud<pcl::PointXYZ>);
  for (const auto& v : mesh.vertices) verts->push_back(pcl::PointXYZ(v.x(), v.y(), v.z()));
  pcl::ConvexHull<pcl::PointXYZ> qhull;
  qhull.setDimension(3);
  qhull.setInputCloud(verts);
  pcl::PointCloud<pcl::PointXYZ> hullPts;
  std::vector<pcl::Vertices> polygons;
  qhull.reconstruct(hullPts, polygons);

  const double size = (meshBounds(mesh).max() - meshBounds(mesh).min()).cast<double>().norm();
  // Vertices this close to a face plane support it: 0.5 % of the size, so that a faceted round
  // part rests on several of its facets, as the round part does, and lies on its side (on one
  // facet alone a cylinder of 64 facets has 0.4 % of its width under its centre of mass).
  const double planeTol = 5e-3 * size;
  const double margin = 0.01 * size;            // centre of mass at least this far inside

  Eigen::Vector3d interior = Eigen::Vector3d::Zero();
  for (const auto& p : hullPts) interior += p.getVector3fMap().cast<double>();
  interior /= std::max<std::size_t>(1, hullPts.size());

  // qhull triangulates the facets and does not orient them; group triangles by outward normal.
  std::vector<RestingFace> groups;
  for (const auto& poly : polygons) {
    if (poly.vertices.size() < 3) continue;
    const Eigen::Vector3d a = hullPts[poly.vertices[0]].getVector3fMap().cast<double>();
    const Eigen::Vector3d b = hullPts[poly.vertices[1]].getVector3fMap().cast<double>();
    const Eigen::Vector3d c = hullPts[poly.vertices[2]].getVector3fMap().cast<double>();
    Eigen::Vector3d n = (b - a).cross(c - a);
    if (n.norm() < 1e-12) continue;
    n.normalize();
    if (n.dot(a - interior) < 0) n = -n;
    const double omega = solidAngle(a - com, b - com, c - com);
    auto g = std::find_if(groups.begin(), groups.end(),
                          [&](const RestingFace& f) { return f.normal.dot(n) > 1.0 - 1e-6; });
    if (g == groups.end()) {
      groups.push_back({n, omega});
    } else {
      g->weight += omega;
    }
  }

  std::vector<RestingFace> stable;
  double bestMargin = -std::numeric_limits<double>::infinity();
  RestingFace best{Eigen::Vector3d(0, 0, -1), 1.0};
  for (const auto& g : groups) {
    const Eigen::Vector3d n = g.normal;
    const Eigen::Vector3d e1 = n.unitOrthogonal(), e2 = n.cross(e1);
    double h = -std::numeric_limits<double>::infinity();
    for (const auto& v : mesh.vertices) h = std::max(h, n.dot(v.cast<double>()));
    std::vector<Eigen::Vector2d> support;
    for (const auto& v : mesh.vertices) {
      const Eigen::Vector3d p = v.cast<double>();
      if (n.dot(p) > h - planeTol) support.emplace_back(e1.dot(p), e2.dot(p));
    }
    const auto poly = convexHull2d(support);
    if (poly.size() < 3) continue;
    const double m = insideMargin(poly, Eigen::Vector2d(e1.dot(com), e2.dot(com)));
    if (m > bestMargin) {
      bestMargin = m;
      best = g;
    }
    if (m >= margin && g.weight > 0) stable.push_back(g);
  }
  if (stable.empty()) stable.push_back(best);  // degenerate mesh: the most stable face
  return stable;
}

/// Cell-centred height map over the bin floor (world xy), `cell` mm per cell.
struct HeightMap {
  double x0 = 0, y0 = 0, cell = 1;
  int nx = 0, ny = 0;
  std::vector<float> z;
  float& at(int i, int j) { return z[static_cast<std::size_t>(j) * nx + i]; }
  float at(int i, int j) const { return z[static_cast<std::size_t>(j) * nx + i]; }
};

/// Rasterizes the part's triangles (world coordinates, object at height 0) orthographically
/// onto the grid window [i0, i0+w) x [j0, j0+h): lowest (bottom) and highest (top) surface per
/// cell, NaN where the part does not touch the cell. Faces are sampled at cell centres (linear
/// interpolation of z is exact there: the projection is orthographic along z); edges are
/// sampled every quarter cell and counted in the cell they pass through, so that knife edges
/// and vertices between cell centres (the lowest or highest points of a tilted part) are not
/// missed and parts do not sink into each other at them.
void partHeightMaps(const std::vector<Eigen::Vector3d>& v, const Mesh& mesh, const HeightMap& grid,
                    int i0, int j0, int w, int h, std::vector<float>& bottom,
                    std::vector<float>& top) {
  const float nan = std::numeric_limits<float>::quiet_NaN();
  bottom.assign(static_cast<std::size_t>(w) * h, nan);
  top.assign(static_cast<std::size_t>(w) * h, nan);
  const auto put = [&](int i, int j, double zd) {
    if (i < i0 || j < j0 || i >= i0 + w || j >= j0 + h) return;
    const float z = static_cast<float>(zd);
    const std::size_t k = static_cast<std::size_t>(j - j0) * w + (i - i0);
    if (!(bottom[k] <= z)) bottom[k] = z;  // also replaces NaN
    if (!(top[k] >= z)) top[k] = z;
  };
  for (const auto& t : mesh.triangles) {
    for (int e = 0; e < 3; ++e) {
      const Eigen::Vector3d& p = v[t[e]];
      const Eigen::Vector3d& q = v[t[(e + 1) % 3]];
      const int steps = 1 + static_cast<int>(std::ceil((q - p).norm() / (0.25 * grid.cell)));
      for (int s = 0; s <= steps; ++s) {
        const Eigen::Vector3d x = p + (q - p) * (static_cast<double>(s) / steps);
        put(static_cast<int>(std::floor((x.x() - grid.x0) / grid.cell)),
            static_cast<int>(std::floor((x.y() - grid.y0) / grid.cell)), x.z());
      }
    }
  }
  for (const auto& t : mesh.triangles) {
    const Eigen::Vector3d &a = v[t[0]], &b = v[t[1]], &c = v[t[2]];
    const double area = (b.x() - a.x()) * (c.y() - a.y()) - (b.y() - a.y()) * (c.x() - a.x());
    if (std::abs(area) < 1e-12) continue;  // vertical face: covered by its neighbours
    const double xmin = std::min({a.x(), b.x(), c.x()}), xmax = std::max({a.x(), b.x(), c.x()});
    const double ymin = std::min({a.y(), b.y(), c.y()}), ymax = std::max({a.y(), b.y(), c.y()});
    const int ia = std::max(i0, static_cast<int>(std::ceil((xmin - grid.x0) / grid.cell - 0.5)));
    const int ib = std::min(i0 + w - 1, static_cast<int>(std::floor((xmax - grid.x0) / grid.cell - 0.5)));
    const int ja = std::max(j0, static_cast<int>(std::ceil((ymin - grid.y0) / grid.cell - 0.5)));
    const int jb = std::min(j0 + h - 1, static_cast<int>(std::floor((ymax - grid.y0) / grid.cell - 0.5)));
    for (int j = ja; j <= jb; ++j) {
      const double y = grid.y0 + (j + 0.5) * grid.cell;
      for (int i = ia; i <= ib; ++i) {
        const double x = grid.x0 + (i + 0.5) * grid.cell;
        // Barycentric coordinates (edge functions divided by twice the signed area).
        const double l1 = ((x - a.x()) * (c.y() - a.y()) - (y - a.y()) * (c.x() - a.x())) / area;
        const double l2 = ((b.x() - a.x()) * (y - a.y()) - (b.y() - a.y()) * (x - a.x())) / area;
        const double l0 = 1.0 - l1 - l2;
        if (l0 < -1e-9 || l1 < -1e-9 || l2 < -1e-9) continue;
        put(i, j, l0 * a.z() + l1 * b.z() + l2 * c.z());
      }
    }
  }
}

// ------------------------------------------------------------------------------------------
// Rendering
// ------------------------------------------------------------------------------------------

std::vector<CamTriangle> binTriangles(const BinGeometry& bin, const Eigen::Isometry3d& T_cam_world) {
  const double X = bin.inner_length_mm / 2, Y = bin.inner_width_mm / 2, H = bin.wall_height_mm;
  // Quads (corners in order) with their normal pointing into the bin.
  struct Quad {
    Eigen::Vector3d p[4];
    Eigen::Vector3d n;
  };
  const Quad quads[] = {
      {{{-X, -Y, 0}, {X, -Y, 0}, {X, Y, 0}, {-X, Y, 0}}, {0, 0, 1}},    // floor
      {{{X, -Y, 0}, {X, Y, 0}, {X, Y, H}, {X, -Y, H}}, {-1, 0, 0}},     // +x wall
      {{{-X, -Y, 0}, {-X, Y, 0}, {-X, Y, H}, {-X, -Y, H}}, {1, 0, 0}},  // -x wall
      {{{-X, Y, 0}, {X, Y, 0}, {X, Y, H}, {-X, Y, H}}, {0, -1, 0}},     // +y wall
      {{{-X, -Y, 0}, {X, -Y, 0}, {X, -Y, H}, {-X, -Y, H}}, {0, 1, 0}},  // -y wall
  };
  std::vector<CamTriangle> out;
  for (const auto& q : quads) {
    const Eigen::Vector3d n = T_cam_world.linear() * q.n;
    Eigen::Vector3d c[4];
    for (int k = 0; k < 4; ++k) c[k] = T_cam_world * q.p[k];
    out.push_back({c[0], c[1], c[2], n, -1});
    out.push_back({c[0], c[2], c[3], n, -1});
  }
  return out;
}

Intrinsics scaledIntrinsics(const SynthConfig& config) {
  if (config.downscale < 1) throw std::invalid_argument("synth: downscale must be >= 1");
  const double k = config.downscale;
  Intrinsics K = config.camera;
  K.fx /= k;
  K.fy /= k;
  // Pixel centres at integer coordinates: pixel u' of the small image covers full-res pixels
  // k u' .. k u' + k - 1, whose centre is at k u' + (k-1)/2, hence cx' = (cx + 0.5) / k - 0.5.
  K.cx = (K.cx + 0.5) / k - 0.5;
  K.cy = (K.cy + 0.5) / k - 0.5;
  K.width = config.camera.width / config.downscale;
  K.height = config.camera.height / config.downscale;
  return K;
}

Eigen::Isometry3d cameraFromWorld(const BinGeometry& bin) {
  // Camera axes in world coordinates: x_c = x_w, y_c = -y_w, z_c = -z_w (looking down).
  Eigen::Isometry3d T_world_cam = Eigen::Isometry3d::Identity();
  T_world_cam.linear() << 1, 0, 0, 0, -1, 0, 0, 0, -1;
  T_world_cam.translation() = Eigen::Vector3d(0, 0, bin.camera_height_mm);
  return T_world_cam.inverse();
}

nlohmann::json matrixJson(const Eigen::Isometry3d& T) {
  nlohmann::json a = nlohmann::json::array();
  for (int r = 0; r < 4; ++r) {
    for (int c = 0; c < 4; ++c) a.push_back(T.matrix()(r, c));
  }
  return a;
}

Eigen::Isometry3d matrixFromJson(const nlohmann::json& a, const std::string& what) {
  if (!a.is_array() || a.size() != 16) throw std::runtime_error(what + " must be 16 numbers");
  Eigen::Matrix4d M;
  for (int k = 0; k < 16; ++k) {
    if (!a[k].is_number()) throw std::runtime_error(what + " must be 16 numbers");
    M(k / 4, k % 4) = a[k].get<double>();
  }
  if (!M.allFinite() || (M.row(3) - Eigen::RowVector4d(0, 0, 0, 1)).norm() > 1e-9) {
    throw std::runtime_error(what + " is not a finite rigid transform (last row 0 0 0 1)");
  }
  Eigen::Isometry3d T;
  T.matrix() = M;
  return T;
}

}  // namespace

std::vector<Eigen::Isometry3d> dropParts(const Mesh& part, const SynthConfig& config) {
  if (config.count <= 0) return {};  // the empty bin needs no part
  if (part.triangles.empty()) throw std::invalid_argument("dropParts: mesh has no triangles");
  const BinGeometry& bin = config.bin;
  Random rng(config.seed);
  const std::vector<RestingFace> faces = restingFaces(part);
  double totalWeight = 0;
  for (const auto& f : faces) totalWeight += f.weight;

  // Top surface of everything dropped so far, 0.5 mm cells (finer than the 1-2 mm a bin picker
  // would need, because the contact error scales with slope x cell size on steep faces).
  // Together with the edge sampling in partHeightMaps() and the 3x3 dilation below the contact
  // is conservative: in tests no part sinks into another, and parts stop at most ~1.5 mm early
  // on steep faces (typically much less).
  HeightMap heights;
  heights.cell = 0.5;
  heights.nx = std::max(1, static_cast<int>(std::ceil(bin.inner_length_mm / heights.cell)));
  heights.ny = std::max(1, static_cast<int>(std::ceil(bin.inner_width_mm / heights.cell)));
  heights.x0 = -bin.inner_length_mm / 2;
  heights.y0 = -bin.inner_width_mm / 2;
  heights.z.assign(static_cast<std::size_t>(heights.nx) * heights.ny, 0.0f);
  constexpr double kMaxTiltRad = 3.0 * kPi / 180.0;  // parts never lie perfectly flat
  constexpr double kClearanceMm = 0.05;              // absorbs float rounding at contacts

  std::vector<Eigen::Isometry3d> poses;
  std::vector<Eigen::Vector3d> v(part.vertices.size());
  std::vector<float> bottom, top;
  for (int n = 0; n < config.count; ++n) {
    // Resting face, drawn by its quasi-static probability.
    double pick = rng.uniform() * totalWeight;
    std::size_t f = 0;
    while (f + 1 < faces.size() && pick >= faces[f].weight) pick -= faces[f++].weight;
    const Eigen::Matrix3d rest =
        Eigen::Quaterniond::FromTwoVectors(faces[f].normal, -Eigen::Vector3d::UnitZ())
            .toRotationMatrix();
    const double yaw = rng.uniform(0, 2 * kPi);
    const double tiltAxis = rng.uniform(0, 2 * kPi);
    const double tilt = rng.uniform(0, kMaxTiltRad);
    const Eigen::Matrix3d R =
        Eigen::AngleAxisd(tilt, Eigen::Vector3d(std::cos(tiltAxis), std::sin(tiltAxis), 0))
            .toRotationMatrix() *
        Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix() * rest;

    // Centre inside the bin so that the whole footprint keeps drop_margin_mm from the walls.
    double radius = 0;
    for (std::size_t k = 0; k < v.size(); ++k) {
      v[k] = R * part.vertices[k].cast<double>();
      radius = std::max(radius, v[k].head<2>().norm());
    }
    const double rx = std::max(0.0, bin.inner_length_mm / 2 - config.drop_margin_mm - radius);
    const double ry = std::max(0.0, bin.inner_width_mm / 2 - config.drop_margin_mm - radius);
    const Eigen::Vector3d xy(rng.uniform(-rx, rx), rng.uniform(-ry, ry), 0.0);
    double lowest = std::numeric_limits<double>::infinity();
    for (auto& p : v) {
      p += xy;
      lowest = std::min(lowest, p.z());
    }

    // Footprint window on the grid, one cell wider on each side for the dilation below.
    double xmin = std::numeric_limits<double>::infinity(), xmax = -xmin, ymin = xmin, ymax = -xmin;
    for (const auto& p : v) {
      xmin = std::min(xmin, p.x());
      xmax = std::max(xmax, p.x());
      ymin = std::min(ymin, p.y());
      ymax = std::max(ymax, p.y());
    }
    const int i0 = std::max(0, static_cast<int>(std::floor((xmin - heights.x0) / heights.cell)) - 1);
    const int i1 = std::min(heights.nx - 1, static_cast<int>(std::ceil((xmax - heights.x0) / heights.cell)) + 1);
    const int j0 = std::max(0, static_cast<int>(std::floor((ymin - heights.y0) / heights.cell)) - 1);
    const int j1 = std::min(heights.ny - 1, static_cast<int>(std::ceil((ymax - heights.y0) / heights.cell)) + 1);
    const int w = i1 - i0 + 1, h = j1 - j0 + 1;
    partHeightMaps(v, part, heights, i0, j0, w, h, bottom, top);

    // Lower the part until it touches: the floor exactly at its lowest vertex, and the stack
    // wherever (top of the stack) - (bottom of the part) is largest. The stack's top is taken
    // as the maximum over the 3x3 neighbourhood so a wall edge between two cell centres still
    // counts.
    double dz = -lowest;
    for (int j = 0; j < h; ++j) {
      for (int i = 0; i < w; ++i) {
        const float b = bottom[static_cast<std::size_t>(j) * w + i];
        if (std::isnan(b)) continue;
        float stack = 0;
        for (int dj = -1; dj <= 1; ++dj) {
          for (int di = -1; di <= 1; ++di) {
            const int gi = i0 + i + di, gj = j0 + j + dj;
            if (gi >= 0 && gj >= 0 && gi < heights.nx && gj < heights.ny) {
              stack = std::max(stack, heights.at(gi, gj));
            }
          }
        }
        if (stack > 0) dz = std::max(dz, static_cast<double>(stack - b) + kClearanceMm);
      }
    }
    for (int j = 0; j < h; ++j) {
      for (int i = 0; i < w; ++i) {
        const float t = top[static_cast<std::size_t>(j) * w + i];
        if (!std::isnan(t)) {
          float& cell = heights.at(i0 + i, j0 + j);
          cell = std::max(cell, static_cast<float>(t + dz));
        }
      }
    }

    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = R;
    T.translation() = xy + Eigen::Vector3d(0, 0, dz);
    poses.push_back(T);
  }
  return poses;
}

SynthScene renderScene(const Mesh& part, const std::vector<Eigen::Isometry3d>& T_world_obj,
                       const SynthConfig& config) {
  SynthScene scene;
  scene.intrinsics = scaledIntrinsics(config);
  scene.T_cam_world = cameraFromWorld(config.bin);
  const Intrinsics& K = scene.intrinsics;
  const std::size_t npix = static_cast<std::size_t>(K.width) * K.height;

  std::vector<CamTriangle> tris = binTriangles(config.bin, scene.T_cam_world);
  std::vector<std::size_t> firstTri;  // first triangle of each instance, then the end
  for (std::size_t i = 0; i < T_world_obj.size(); ++i) {
    SynthInstance inst;
    inst.T_world_obj = T_world_obj[i];
    inst.T_cam_obj = scene.T_cam_world * T_world_obj[i];
    scene.instances.push_back(inst);
    firstTri.push_back(tris.size());
    appendMeshTriangles(part, inst.T_cam_obj, static_cast<int>(i), tris);
  }
  firstTri.push_back(tris.size());

  // Z-buffer over everything.
  std::vector<double> depth(npix, std::numeric_limits<double>::infinity());
  std::vector<int> winner(npix, -1);  // triangle index
  for (std::size_t k = 0; k < tris.size(); ++k) {
    rasterize(tris[k], K, [&](std::size_t px, double z) {
      if (z < depth[px]) {
        depth[px] = z;
        winner[px] = static_cast<int>(k);
      }
    });
  }

  // Each part alone: coverage mask over its own image rectangle only, so the cost is
  // proportional to the part's size on screen, not to the image.
  for (std::size_t i = 0; i < scene.instances.size(); ++i) {
    int umin = K.width, umax = -1, vmin = K.height, vmax = -1;
    for (std::size_t k = firstTri[i]; k < firstTri[i + 1]; ++k) {
      for (const auto* p : {&tris[k].a, &tris[k].b, &tris[k].c}) {
        if (p->z() <= 1e-6) continue;
        const double u = K.fx * p->x() / p->z() + K.cx, v = K.fy * p->y() / p->z() + K.cy;
        umin = std::min(umin, std::max(0, static_cast<int>(std::floor(u))));
        umax = std::max(umax, std::min(K.width - 1, static_cast<int>(std::ceil(u))));
        vmin = std::min(vmin, std::max(0, static_cast<int>(std::floor(v))));
        vmax = std::max(vmax, std::min(K.height - 1, static_cast<int>(std::ceil(v))));
      }
    }
    if (umax < umin || vmax < vmin) continue;
    const int w = umax - umin + 1;
    std::vector<unsigned char> mask(static_cast<std::size_t>(w) * (vmax - vmin + 1), 0);
    int covered = 0;
    for (std::size_t k = firstTri[i]; k < firstTri[i + 1]; ++k) {
      rasterize(tris[k], K, [&](std::size_t px, double) {
        const int u = static_cast<int>(px % K.width), v = static_cast<int>(px / K.width);
        if (u < umin || u > umax || v < vmin || v > vmax) return;
        unsigned char& m = mask[static_cast<std::size_t>(v - vmin) * w + (u - umin)];
        covered += m == 0;
        m = 1;
      });
    }
    scene.instances[i].alone_pixels = covered;
  }

  // Sensor model per pixel: ownership count, grazing-angle dropout, range noise.
  const double start = config.grazing_start_deg * kPi / 180.0;
  const double full = config.grazing_max_deg * kPi / 180.0;
  if (config.sensor.kind == "structured_light") {
    for (std::size_t px = 0; px < npix; ++px) {
      if (winner[px] < 0) continue;
      const int owner = tris[static_cast<std::size_t>(winner[px])].owner;
      if (owner >= 0) ++scene.instances[static_cast<std::size_t>(owner)].visible_pixels;
    }
    scene.cloud.reset(new Cloud);
    structuredLightReturns(ZBuffer{tris, depth, winner, K}, config.sensor,
                           GrazingDropout{start, full}, config.seed ^ 0x9E3779B97F4A7C15ull,
                           *scene.cloud);
    for (auto& inst : scene.instances) {
      inst.visible_fraction = inst.alone_pixels > 0
                                  ? static_cast<double>(inst.visible_pixels) / inst.alone_pixels
                                  : 0.0;
    }
    return scene;
  }
  if (config.sensor.kind != "ideal")
    throw std::invalid_argument("synth: sensor.kind must be ideal or structured_light, got '" +
                                config.sensor.kind + "'");
  Random rng(config.seed ^ 0x9E3779B97F4A7C15ull);  // own stream: independent of dropParts
  const float nan = std::numeric_limits<float>::quiet_NaN();
  scene.cloud.reset(new Cloud(static_cast<std::uint32_t>(K.width),
                              static_cast<std::uint32_t>(K.height), Point(nan, nan, nan)));
  scene.cloud->is_dense = false;
  for (std::size_t px = 0; px < npix; ++px) {
    if (winner[px] < 0) continue;
    const CamTriangle& tri = tris[winner[px]];
    if (tri.owner >= 0) ++scene.instances[tri.owner].visible_pixels;
    const int u = static_cast<int>(px % K.width), v = static_cast<int>(px / K.width);
    const Eigen::Vector3d d((u - K.cx) / K.fx, (v - K.cy) / K.fy, 1.0);
    const Eigen::Vector3d dhat = d.normalized();
    // Incidence angle between the viewing ray and the surface normal.
    const double incidence = std::acos(std::min(1.0, std::abs(tri.n.dot(dhat))));
    const double dropProb = full > start ? std::clamp((incidence - start) / (full - start), 0.0, 1.0)
                                         : (incidence >= full ? 1.0 : 0.0);
    const double draw = rng.uniform();
    const double noise = config.noise_mm * rng.normal();  // drawn always: same stream layout
    if (draw < dropProb) continue;
    const Eigen::Vector3d p = depth[px] * d + noise * dhat;
    (*scene.cloud)[px] = Point(static_cast<float>(p.x()), static_cast<float>(p.y()),
                               static_cast<float>(p.z()));
  }
  for (auto& inst : scene.instances) {
    inst.visible_fraction =
        inst.alone_pixels > 0 ? static_cast<double>(inst.visible_pixels) / inst.alone_pixels : 0.0;
  }
  return scene;
}

SynthScene synthesizeScene(const Mesh& part, const SynthConfig& config) {
  return renderScene(part, dropParts(part, config), config);
}

SynthScene renderEmptyBin(const SynthConfig& config) { return renderScene(Mesh{}, {}, config); }

BinModel truthBin(const BinGeometry& g, const Eigen::Isometry3d& T_cam_world) {
  const auto plane = [&](const Eigen::Vector3d& n, double d) {
    BinPlane p;  // distance n . x_world + d, with x_world = R^T (x_cam - t)
    p.normal = T_cam_world.linear() * n;
    p.d = d - p.normal.dot(T_cam_world.translation());
    return p;
  };
  BinModel b;
  b.floor = plane({0, 0, 1}, 0);
  b.wall_1 = plane({-1, 0, 0}, g.inner_length_mm / 2);
  b.wall_2 = plane({1, 0, 0}, g.inner_length_mm / 2);
  b.wall_3 = plane({0, -1, 0}, g.inner_width_mm / 2);
  b.wall_4 = plane({0, 1, 0}, g.inner_width_mm / 2);
  b.wall_height_mm = g.wall_height_mm;
  return b;
}

void writeTruthJson(const SynthScene& scene, const std::filesystem::path& path) {
  nlohmann::json j;
  const Intrinsics& K = scene.intrinsics;
  j["intrinsics"] = {{"fx", K.fx}, {"fy", K.fy}, {"cx", K.cx},
                     {"cy", K.cy}, {"width", K.width}, {"height", K.height}};
  j["T_cam_world"] = matrixJson(scene.T_cam_world);
  j["instances"] = nlohmann::json::array();
  for (const auto& inst : scene.instances) {
    j["instances"].push_back({{"T_cam_obj", matrixJson(inst.T_cam_obj)},
                              {"T_world_obj", matrixJson(inst.T_world_obj)},
                              {"visible_fraction", inst.visible_fraction},
                              {"visible_pixels", inst.visible_pixels},
                              {"alone_pixels", inst.alone_pixels}});
  }
  writeFileWhole(path, j.dump(2) + "\n");
}

SynthScene readTruthJson(const std::filesystem::path& path) {
  const std::string where = "truth file '" + path.string() + "': ";
  std::ifstream in(path);
  if (!in) throw std::runtime_error(where + "cannot open");
  SynthScene scene;
  scene.cloud.reset(new Cloud);
  try {
    const nlohmann::json j = nlohmann::json::parse(in);
    const auto& k = j.at("intrinsics");
    scene.intrinsics.fx = k.at("fx").get<double>();
    scene.intrinsics.fy = k.at("fy").get<double>();
    scene.intrinsics.cx = k.at("cx").get<double>();
    scene.intrinsics.cy = k.at("cy").get<double>();
    scene.intrinsics.width = k.at("width").get<int>();
    scene.intrinsics.height = k.at("height").get<int>();
    scene.T_cam_world = matrixFromJson(j.at("T_cam_world"), "T_cam_world");
    for (const auto& ji : j.at("instances")) {
      SynthInstance inst;
      inst.T_cam_obj = matrixFromJson(ji.at("T_cam_obj"), "T_cam_obj");
      // T_world_obj and alone_pixels are optional: older or hand-written files may lack them.
      inst.T_world_obj = ji.contains("T_world_obj")
                             ? matrixFromJson(ji.at("T_world_obj"), "T_world_obj")
                             : scene.T_cam_world.inverse() * inst.T_cam_obj;
      inst.visible_fraction = ji.at("visible_fraction").get<double>();
      inst.visible_pixels = ji.at("visible_pixels").get<int>();
      inst.alone_pixels = ji.value("alone_pixels", 0);
      scene.instances.push_back(inst);
    }
  } catch (const nlohmann::json::exception& e) {
    throw std::runtime_error(where + e.what());
  } catch (const std::runtime_error& e) {
    throw std::runtime_error(where + e.what());
  }
  return scene;
}

}  // namespace binpick
