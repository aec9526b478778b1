#include "stages/model.hpp"

#include <pcl/common/common.h>
#include <pcl/filters/voxel_grid.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <stdexcept>
#include <unordered_map>
#include <vector>

#include "stages/localize.hpp"
#include "cloud/mesh.hpp"
#include "cloud/raster.hpp"

namespace binpick {

SymmetryGroup symmetryFromConfig(const ModelConfig& config) {
  const std::string& s = config.symmetry;
  if (s == "none" || s == "auto") return {};
  if (s == "axial_z") {
    SymmetryGroup g;
    g.order = 0;
    return g;
  }
  if (s == "group") return symmetryFromKeys(config.symmetry_group);
  throw std::invalid_argument("model.symmetry: unknown value '" + s +
                              "' (expected none, axial_z, auto or group)");
}

Model prepareModel(const CloudConstPtr& points, const NormalCloudConstPtr& normals,
                   const LocalizeConfig& config, std::string name) {
  if (!points || points->empty()) throw std::invalid_argument("model '" + name + "' is empty");
  Model m;
  m.name = std::move(name);
  m.symmetry = symmetryFromConfig(config.model);
  m.near_symmetry = symmetryFromKeys(config.model.near_symmetry_group);

  // Dense surface with normals; non-finite points dropped.
  m.points = std::make_shared<Cloud>();
  m.normals = std::make_shared<NormalCloud>();
  NormalCloudConstPtr n = normals;
  NormalCloudPtr estimated;
  if (!n || n->size() != points->size()) {
    estimated = estimateNormals(*points, config.normals);
    n = estimated;
  }
  for (std::size_t i = 0; i < points->size(); ++i) {
    const auto& p = (*points)[i];
    const auto& q = (*n)[i];
    if (!pcl::isFinite(p) || !std::isfinite(q.normal_x) || !std::isfinite(q.normal_y) ||
        !std::isfinite(q.normal_z))
      continue;
    m.points->push_back(p);
    m.normals->push_back(q);
  }
  if (m.points->size() < 10)
    throw std::invalid_argument("model '" + m.name + "' has fewer than 10 usable points");

  Eigen::Vector4f mn, mx;
  pcl::getMinMax3D(*m.points, mn, mx);
  m.diameter = (mx - mn).head<3>().norm();
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (const auto& p : *m.points) c += p.getVector3fMap().cast<double>();
  m.centroid = c / static_cast<double>(m.points->size());

  m.tree = std::make_shared<pcl::search::KdTree<Point>>();
  m.tree->setInputCloud(m.points);
  // The final ICP pass's queries (MovingNearest searches within 1.5 times its distance) scan the
  // few cells of a uniform grid (cells of twice that distance) instead of descending the tree.
  m.nearest = PointIndex(m.points, 2.0 * config.icp.final_distance_mm);

  // Verification subsample: the point nearest to each voxel centroid, keeping its normal.
  {
    pcl::VoxelGrid<Point> grid;
    auto centers = std::make_shared<Cloud>();
    grid.setInputCloud(m.points);
    grid.setLeafSize(static_cast<float>(config.model.verify_spacing_mm),
                     static_cast<float>(config.model.verify_spacing_mm),
                     static_cast<float>(config.model.verify_spacing_mm));
    grid.filter(*centers);
    m.verify_points = std::make_shared<Cloud>();
    m.verify_normals = std::make_shared<NormalCloud>();
    pcl::Indices nn(1);
    std::vector<float> d2(1);
    for (const auto& p : *centers) {
      if (m.tree->nearestKSearch(p, 1, nn, d2) != 1) continue;
      m.verify_points->push_back((*m.points)[static_cast<std::size_t>(nn[0])]);
      m.verify_normals->push_back((*m.normals)[static_cast<std::size_t>(nn[0])]);
    }
  }

  if (config.verify.max_edge_continued < 1.0)
    m.edges = modelEdges(*m.points, *m.normals, config.model.verify_spacing_mm,
                         config.ppf.edge_angle_deg);
  if (config.matcher.method == "ppf") {
    m.ppf = buildPpfModel(*m.points, *m.normals, m.diameter, config.ppf, m.symmetry);
    return m;
  }
  const bool multi_view = normals && normals->size() == points->size() && config.model.views > 0;
  if (!multi_view) {
    auto keypoints = sampleKeypoints(*m.points, config.model_keypoints);
    m.features = describeShot(keypoints, m.points, m.normals, config.shot);
  } else {
    // Directions spread evenly over the sphere (Fibonacci lattice, Gonzalez 2010).
    const int n = config.model.views;
    const double golden = 3.14159265358979323846 * (3.0 - std::sqrt(5.0));
    for (int i = 0; i < n; ++i) {
      const double z = 1.0 - 2.0 * (i + 0.5) / n;
      const double r = std::sqrt(std::max(0.0, 1.0 - z * z));
      const Eigen::Vector3d view(r * std::cos(golden * i), r * std::sin(golden * i), z);
      const pcl::Indices idx = visibleFrom(*m.points, *m.normals, view, config.model.view_cell_mm);
      if (idx.size() < 10) continue;
      auto vp = std::make_shared<Cloud>(*m.points, idx);
      auto vn = std::make_shared<NormalCloud>(*m.normals, idx);
      auto keypoints = sampleKeypoints(*vp, config.model_keypoints);
      const Features f = describeShot(keypoints, vp, vn, config.shot);
      *m.features.keypoints += *f.keypoints;
      *m.features.descriptors += *f.descriptors;
      *m.features.frames += *f.frames;
    }
  }
  if (m.features.size() == 0)
    throw std::invalid_argument("model '" + m.name +
                                "' yields no SHOT descriptors: check its units and shot radii");
  m.index = buildDescriptorIndex(m.features);
  return m;
}

void samplePolishPoints(Model& m, const Mesh& mesh, const LocalizeConfig& config) {
  const double spacing = config.model.sample_spacing_mm;
  const double polish = config.model.polish_spacing_mm;
  if (polish > 0 && polish < spacing && config.icp.polish_iterations > 0) {
    const double area = meshArea(mesh);
    // The polish's sample: four random points per polish_spacing^2, thinned to the one
    // nearest each voxel's centre. A random sample alone is clumpy, and clumps at the edges of
    // a face bias the polish: the pose along a face rests on the points at its edges.
    const auto dense = static_cast<std::size_t>(
        std::clamp(4.0 * area / (polish * polish), 100.0,
                   4.0 * static_cast<double>(config.model.max_samples)));
    const SurfaceSample p = sampleSurface(mesh, dense, 2);
    std::vector<int> keep = voxelSample(*p.points, *p.normals, polish);
    const double band = config.model.polish_edge_band_mm;
    const double interior = config.model.polish_interior_spacing_mm;
    const bool banded_sample = band > 0 && interior > polish;
    PpfLines own_edges;  // when verification did not need the model's edges
    if (banded_sample && m.edges.size() == 0)
      own_edges = modelEdges(*m.points, *m.normals, config.model.verify_spacing_mm,
                             config.ppf.edge_angle_deg);
    const PpfLines& edges = m.edges.size() > 0 ? m.edges : own_edges;
    if (banded_sample && edges.size() > 0) {  // no edges: the even sample
      // Dense along the edges, sparse inside the faces (model.polish_edge_band_mm): inside a
      // face the nearest scene point of a model point lies up to half the scene's spacing
      // along the face, a pull that averages out only over many points, while the pose
      // along the face rests on the pull of the points at its edges. Fewer interior points
      // drown that pull less, and the polish runs on fewer points.
      auto edge_cloud = std::make_shared<Cloud>();
      for (const auto& e : edges.points)
        edge_cloud->push_back(Point(static_cast<float>(e.x()), static_cast<float>(e.y()),
                                    static_cast<float>(e.z())));
      const PointIndex edge_index(edge_cloud);
      const auto near_edge = [&](int i) {
        std::size_t j = 0;
        double d2 = 0;
        return edge_index.nearestWithin(
            (*p.points)[static_cast<std::size_t>(i)].getVector3fMap().cast<double>(),
            band * band, j, d2);
      };
      std::vector<int> banded;
      for (const int i : keep)
        if (near_edge(i)) banded.push_back(i);
      for (const int i : voxelSample(*p.points, *p.normals, interior))
        if (!near_edge(i)) banded.push_back(i);
      std::sort(banded.begin(), banded.end());  // the two lists never share a point
      if (banded.size() >= 10) keep = std::move(banded);
    }
    m.polish_points = std::make_shared<Cloud>(*p.points, keep);
    m.polish_normals = std::make_shared<NormalCloud>(*p.normals, keep);
  }
}

pcl::Indices visibleFrom(const Cloud& points, const NormalCloud& normals,
                         const Eigen::Vector3d& view, double cell_mm) {
  // An orthographic camera looking along `view`: image axes a, b perpendicular to it.
  const Eigen::Vector3d a = view.unitOrthogonal(), b = view.cross(a);
  struct Projected {
    std::int64_t u, v;
    double depth;
    int index;
  };
  std::vector<Projected> front;  // the front-facing points, in order
  front.reserve(points.size());
  std::int64_t u0 = std::numeric_limits<std::int64_t>::max(), v0 = u0;
  std::int64_t u1 = std::numeric_limits<std::int64_t>::min(), v1 = u1;
  for (std::size_t i = 0; i < points.size(); ++i) {
    const Eigen::Vector3d p = points[i].getVector3fMap().cast<double>();
    if (normals[i].getNormalVector3fMap().cast<double>().dot(view) >= -0.05) continue;  // back face
    const double fu = std::floor(p.dot(a) / cell_mm), fv = std::floor(p.dot(b) / cell_mm);
    if (!(std::abs(fu) < 1e15 && std::abs(fv) < 1e15)) continue;  // NaN or beyond any image
    const Projected q{static_cast<std::int64_t>(fu), static_cast<std::int64_t>(fv), p.dot(view),
                      static_cast<int>(i)};
    u0 = std::min(u0, q.u);
    u1 = std::max(u1, q.u);
    v0 = std::min(v0, q.v);
    v1 = std::max(v1, q.v);
    front.push_back(q);
  }
  pcl::Indices out;
  if (front.empty()) return out;
  // The nearest depth of each cell, in an image over the points' extent: a part sample spans
  // (diameter / cell)^2 cells. Keep every
  // front-facing point within one cell of the nearest surface in its cell, so that a view
  // stays as dense as the sample.
  const std::uint64_t width = static_cast<std::uint64_t>(u1 - u0) + 1;
  const std::uint64_t height = static_cast<std::uint64_t>(v1 - v0) + 1;
  if (width <= (1u << 20) && height <= (1u << 20) && width * height <= 16 * front.size() + 4096) {
    std::vector<double> nearest(width * height, std::numeric_limits<double>::infinity());
    const auto cell = [&](const Projected& q) {
      return static_cast<std::size_t>(static_cast<std::uint64_t>(q.v - v0) * width +
                                      static_cast<std::uint64_t>(q.u - u0));
    };
    for (const auto& q : front) nearest[cell(q)] = std::min(nearest[cell(q)], q.depth);
    for (const auto& q : front)
      if (q.depth <= nearest[cell(q)] + cell_mm) out.push_back(q.index);
    return out;
  }
  std::unordered_map<std::uint64_t, double> zbuf;  // sparse points far apart: cells by hash
  zbuf.reserve(front.size());
  const auto key = [](const Projected& q) {
    return (static_cast<std::uint64_t>(q.u) << 32) ^
           (static_cast<std::uint64_t>(q.v) & 0xffffffffu);
  };
  for (const auto& q : front) {
    auto [it, inserted] = zbuf.try_emplace(key(q), q.depth);
    if (!inserted) it->second = std::min(it->second, q.depth);
  }
  for (const auto& q : front)
    if (q.depth <= zbuf.at(key(q)) + cell_mm) out.push_back(q.index);
  return out;
}

pcl::Indices visibleOnMesh(const Cloud& points, const NormalCloud& normals, const Mesh& mesh,
                           const Eigen::Isometry3d& T_cam_obj, double pixel_mm) {
  pcl::Indices out;
  if (!(pixel_mm > 0)) return out;
  std::vector<CamTriangle> triangles;
  appendMeshTriangles(mesh, T_cam_obj, -1, triangles);
  double z_min = std::numeric_limits<double>::infinity();
  double u_lo = z_min, u_hi = -z_min, v_lo = z_min, v_hi = -z_min;
  for (const auto& t : triangles)
    for (const Eigen::Vector3d* p : {&t.a, &t.b, &t.c}) {
      z_min = std::min(z_min, p->z());
      u_lo = std::min(u_lo, p->x() / p->z());
      u_hi = std::max(u_hi, p->x() / p->z());
      v_lo = std::min(v_lo, p->y() / p->z());
      v_hi = std::max(v_hi, p->y() / p->z());
    }
  // No triangle, one at or behind the camera's plane, or a pose that is not finite.
  if (!(z_min > 1e-3) || !std::isfinite(z_min) || !std::isfinite(u_hi - u_lo) ||
      !std::isfinite(v_hi - v_lo))
    return out;
  // The window of the image that the part covers (the projection of a triangle lies inside that
  // of its vertices), in pixels pixel_mm wide at the nearest depth (finer beyond it).
  double f = z_min / pixel_mm;
  constexpr double kMaxSide = 2048;
  const double side = std::max(u_hi - u_lo, v_hi - v_lo) * f;
  if (side > kMaxSide - 3) f *= (kMaxSide - 3) / side;
  Intrinsics K;
  K.fx = K.fy = f;
  K.cx = 1 - std::floor(u_lo * f);
  K.cy = 1 - std::floor(v_lo * f);
  K.width = static_cast<int>(std::ceil(u_hi * f) + K.cx) + 2;
  K.height = static_cast<int>(std::ceil(v_hi * f) + K.cy) + 2;
  const float far = std::numeric_limits<float>::infinity();
  std::vector<float> depth(static_cast<std::size_t>(K.width) * static_cast<std::size_t>(K.height),
                           far);
  for (const auto& t : triangles)
    rasterize(t, K, [&](std::size_t px, double z) {
      depth[px] = std::min(depth[px], static_cast<float>(z));
    });
  const Eigen::Matrix3d R = T_cam_obj.linear();
  for (std::size_t i = 0; i < points.size(); ++i) {
    const Eigen::Vector3d p = T_cam_obj * points[i].getVector3fMap().cast<double>();
    const Eigen::Vector3d n = R * normals[i].getNormalVector3fMap().cast<double>();
    const double cos_in = -n.dot(p) / p.norm();      // the ray's incidence on the point's face
    if (!(cos_in > 1e-3) || !(p.z() > 0)) continue;  // back face, seen edge-on, or not finite
    const long u = std::lround(f * p.x() / p.z() + K.cx), w = std::lround(f * p.y() / p.z() + K.cy);
    if (u >= 0 && w >= 0 && u < K.width && w < K.height) {
      const float d = depth[static_cast<std::size_t>(w) * static_cast<std::size_t>(K.width) +
                            static_cast<std::size_t>(u)];
      // The point's own plane at the pixel centre, at most half a diagonal away across the image:
      // its depth there differs by that distance (in mm at the point's depth) times the slope,
      // tan(incidence), capped at 20 (87 deg); plus 0.01 mm for the floats.
      const double slope = std::min(std::sqrt(std::max(0.0, 1 - cos_in * cos_in)) / cos_in, 20.0);
      if (p.z() > static_cast<double>(d) + 0.7072 * p.z() / f * slope + 0.01) continue;
    }
    out.push_back(static_cast<int>(i));
  }
  return out;
}

std::pair<double, double> poseError(const Model& model, const Eigen::Isometry3d& a,
                                    const Eigen::Isometry3d& b) {
  return poseError(model.symmetry, a, b);
}

double rivalTurn(const Model& model, const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  const double r = poseError(model.symmetry, a, b).second;
  if (model.near_symmetry.trivial()) return r;
  return std::min(r, poseError(model.near_symmetry, a, b).second);
}

}  // namespace binpick
