#include "stages/part_profile.hpp"

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <stdexcept>
#include <utility>

#include "cloud/mesh.hpp"

namespace binpick {

namespace {

Eigen::Vector3d vertex(const Mesh& m, int i) {
  return m.vertices[static_cast<std::size_t>(i)].cast<double>();
}

// Distance along the ray o + s d (s > 0) to the nearest triangle, Moeller-Trumbore; infinity when
// it hits none.
double rayHit(const Mesh& m, const Eigen::Vector3d& o, const Eigen::Vector3d& d) {
  double best = INFINITY;
  for (const auto& t : m.triangles) {
    const Eigen::Vector3d a = vertex(m, t[0]), e1 = vertex(m, t[1]) - a, e2 = vertex(m, t[2]) - a;
    const Eigen::Vector3d p = d.cross(e2);
    const double det = e1.dot(p);
    if (std::abs(det) < 1e-12) continue;
    const Eigen::Vector3d s = o - a;
    const double u = s.dot(p) / det;
    if (u < 0 || u > 1) continue;
    const Eigen::Vector3d q = s.cross(e1);
    const double v = d.dot(q) / det;
    if (v < 0 || u + v > 1) continue;
    const double dist = e2.dot(q) / det;
    if (dist > 1e-6 && dist < best) best = dist;
  }
  return best;
}

std::string number(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.4g", v);
  return b;
}

}  // namespace

PartMeasures measurePart(const Mesh& mesh) {
  if (mesh.triangles.empty()) throw std::invalid_argument("the mesh has no triangles");
  PartMeasures r;
  r.triangles = mesh.triangles.size();
  r.area_mm2 = meshArea(mesh);
  if (!(r.area_mm2 > 0)) throw std::invalid_argument("the mesh has no area");
  const Eigen::AlignedBox3f box = meshBounds(mesh);
  r.diameter_mm = static_cast<double>((box.max() - box.min()).norm());

  // Signed volume (divergence theorem) and edge use: an edge of a closed, consistently wound
  // mesh is run once in each direction.
  std::map<std::pair<int, int>, std::pair<int, int>> edges;  // (lo, hi) -> (runs lo->hi, hi->lo)
  for (const auto& t : mesh.triangles) {
    r.volume_mm3 += vertex(mesh, t[0]).dot(vertex(mesh, t[1]).cross(vertex(mesh, t[2]))) / 6;
    for (int k = 0; k < 3; ++k) {
      const int a = t[k], b = t[(k + 1) % 3];
      auto& e = edges[{std::min(a, b), std::max(a, b)}];
      (a < b ? e.first : e.second)++;
    }
  }
  for (const auto& [key, use] : edges) {
    const int n = use.first + use.second;
    if (n == 1) ++r.open_edges;
    else if (n > 2) ++r.nonmanifold_edges;
    else if (use.first != 1) ++r.misdirected_edges;
  }

  // Extents along the principal axes of the surface.
  const auto [c, C] = surfaceMoments(mesh);
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(C);
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(INFINITY), hi = -lo;
  for (const auto& v : mesh.vertices) {
    const Eigen::Vector3d p = es.eigenvectors().transpose() * (v.cast<double>() - c);
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  Eigen::Vector3d ext = hi - lo;
  std::sort(ext.data(), ext.data() + 3, std::greater<double>());
  r.extents = ext;

  // Wall thickness: 400 area-weighted sample points, each ray inwards to the next face.
  const SurfaceSample s = sampleSurface(mesh, 400, 5);
  std::vector<double> walls;
  const double inward = r.volume_mm3 < 0 ? 1.0 : -1.0;  // normals point out of a positive mesh
  for (std::size_t i = 0; i < s.points->size(); ++i) {
    const Eigen::Vector3d p = (*s.points)[i].getVector3fMap().cast<double>();
    const Eigen::Vector3d n = (*s.normals)[i].getNormalVector3fMap().cast<double>();
    const double w = rayHit(mesh, p + inward * 1e-4 * n, inward * n);
    if (std::isfinite(w)) walls.push_back(w);
  }
  std::sort(walls.begin(), walls.end());
  r.wall_mm = walls.empty() ? r.extents.z() : walls[walls.size() / 10];

  // Planar faces: triangles grouped by normal (within 1 deg) and plane offset (within 0.05 mm).
  struct Plane {
    Eigen::Vector3d n;
    double d, area;
  };
  std::vector<Plane> planes;
  const double cos1 = std::cos(1.0 * 3.14159265358979323846 / 180);
  for (const auto& t : mesh.triangles) {
    const Eigen::Vector3d a = vertex(mesh, t[0]);
    const Eigen::Vector3d cr = (vertex(mesh, t[1]) - a).cross(vertex(mesh, t[2]) - a);
    const double A = 0.5 * cr.norm();
    if (!(A > 0)) continue;
    const Eigen::Vector3d n = cr.normalized();
    const double d = n.dot(a);
    auto it = std::find_if(planes.begin(), planes.end(), [&](const Plane& p) {
      return p.n.dot(n) > cos1 && std::abs(p.d - d) < 0.05;
    });
    if (it == planes.end()) planes.push_back({n, d, A});
    else it->area += A;
    if (planes.size() > 20000) break;  // a finely curved mesh: no planes worth counting
  }
  for (const auto& p : planes)
    if (p.area >= 0.01 * r.area_mm2) {
      r.flat_fraction += p.area / r.area_mm2;
      r.largest_flat_mm2 = std::max(r.largest_flat_mm2, p.area);
    }
  return r;
}

MeshVerdict judgeMesh(const PartMeasures& m, const std::string& units) {
  MeshVerdict v;
  if (m.volume_mm3 < 0)
    v.error = "its faces are wound inwards (negative volume " + number(m.volume_mm3) +
              " mm^3): the normals point into the part; flip the mesh";
  else if (m.misdirected_edges > 0)
    v.error = std::to_string(m.misdirected_edges) +
              " edges are run the same way by both their faces: some faces are flipped "
              "(inconsistent normals)";
  else if (units == "mm" && m.diameter_mm < 2.0)
    v.error = "it is " + number(m.diameter_mm) +
              " mm across: the file looks like metres while millimetres were declared (give "
              "units m)";
  if (m.open_edges > 0)
    v.warnings.push_back(std::to_string(m.open_edges) +
                         " open edges: the mesh is not watertight (the synthetic camera's "
                         "inside test and the volume are unreliable)");
  if (m.nonmanifold_edges > 0)
    v.warnings.push_back(std::to_string(m.nonmanifold_edges) +
                         " edges are shared by more than two faces (not a manifold)");
  if (units == "mm" && m.diameter_mm > 5000)
    v.warnings.push_back("it is " + number(m.diameter_mm) +
                         " mm across: are the file's units right?");
  return v;
}

double partSamplingFraction(const PartMeasures& m, const LocalizeConfig& camera) {
  const double D = m.diameter_mm;
  const double step = std::min(camera.ppf.sampling_fraction * D, 0.25 * m.extents.y());
  return std::round(step / D * 1e4) / 1e4;
}

std::uint32_t ppfCapLeavingOut(const std::vector<std::uint32_t>& cell_pairs, double fraction) {
  std::vector<std::uint32_t> v(cell_pairs);
  std::sort(v.begin(), v.end(), std::greater<std::uint32_t>());
  double total = 0;
  for (auto x : v) total += x;
  double cut = 0;
  for (std::size_t i = 0; i < v.size(); ++i) {
    // Cells of equal count are cut together or not at all.
    std::size_t j = i;
    double run = 0;
    while (j < v.size() && v[j] == v[i]) run += v[j++];
    if (cut + run > fraction * total) return v[i];
    cut += run;
    i = j - 1;
  }
  return 1;
}

double ppfFractionAbove(const std::vector<std::uint32_t>& cell_pairs, std::uint32_t cap) {
  double total = 0, above = 0;
  for (auto x : cell_pairs) {
    total += x;
    if (x > cap) above += x;
  }
  return total > 0 ? above / total : 0;
}

std::vector<DerivedSetting> derivePartSettings(const PartMeasures& m, const SymmetryGroup& symmetry,
                                               LocalizeConfig& c, std::size_t ppf_points,
                                               const std::vector<std::uint32_t>* ppf_cell_pairs) {
  const double s = c.subsample.target_spacing_mm;
  if (!(s > 0))
    throw std::invalid_argument(
        "localize.subsample.target_spacing_mm is 0: the part's settings scale with the camera's "
        "point spacing; give it in the camera profile");
  const double D = m.diameter_mm, A = m.area_mm2, t = m.wall_mm;
  std::vector<DerivedSetting> out;
  auto set = [&](const std::string& key, double& member, double value, std::string rule) {
    member = value;
    out.push_back({key, value, std::move(rule)});
  };
  auto seti = [&](const std::string& key, int& member, double value, std::string rule) {
    member = static_cast<int>(std::lround(value));
    out.push_back({key, static_cast<double>(member), std::move(rule)});
  };
  auto round2 = [](double v) { return std::round(v * 100) / 100; };

  // Clusters smaller than a quarter of the points of the least surface verification accepts
  // (verify.min_coverage of the area, at the scene's spacing) cannot hold a part: a part standing
  // on end splits into a few clusters, and the residual search gathers the rest.
  seti("clusters.min_points", c.clusters.min_points,
       std::max(20.0, 0.25 * c.verify.min_coverage * A / (s * s)),
       "0.25 x verify.min_coverage x area / spacing^2 = 0.25 x " + number(c.verify.min_coverage) +
           " x " + number(A) + " / " + number(s) + "^2");
  // A normal must not average over both sides of the thinnest wall, and needs a few points.
  set("normals.radius_mm", c.normals.radius_mm,
      round2(std::min(c.normals.radius_mm, std::max(2 * s, 0.4 * t))),
      "min(the camera's " + number(c.normals.radius_mm) + ", max(2 x spacing, 0.4 x wall " +
          number(t) + "))");
  // An outline is a depth step of at least half the thinnest wall (a flat part lying on another
  // steps down by its thickness), never less than the camera's noise allows (2 spacings).
  set("ppf.boundary_jump_mm", c.ppf.boundary_jump_mm,
      round2(std::min(c.ppf.boundary_jump_mm, std::max(2 * s, 0.5 * t))),
      "min(the camera's " + number(c.ppf.boundary_jump_mm) + ", max(2 x spacing, 0.5 x wall " +
          number(t) + "))");
  // The PPF step (partSamplingFraction).
  const double step = std::min(c.ppf.sampling_fraction * D, 0.25 * m.extents.y());
  const std::string step_rule = "min(the camera's " + number(c.ppf.sampling_fraction) +
                                " x diameter, 0.25 x middle extent " + number(m.extents.y()) +
                                ") / diameter";
  set("ppf.sampling_fraction", c.ppf.sampling_fraction, partSamplingFraction(m, c), step_rule);
  // After the PPF vote a pose is off by about one sampling step: the coarse ICP must reach it.
  set("icp.coarse_distance_mm", c.icp.coarse_distance_mm,
      round2(std::max(c.icp.coarse_distance_mm, 1.25 * step)),
      "max(the camera's " + number(c.icp.coarse_distance_mm) + ", 1.25 x PPF step " +
          number(step) + ")");
  // Verification and the polish's interior judge a pose by counts, not densities: about 2,000
  // and 4,000 points over the whole surface, never denser than the camera's floors.
  set("model.verify_spacing_mm", c.model.verify_spacing_mm,
      round2(std::max(c.model.verify_spacing_mm, std::sqrt(A / 2000))),
      "max(the camera's " + number(c.model.verify_spacing_mm) + ", sqrt(area / 2000))");
  set("model.polish_interior_spacing_mm", c.model.polish_interior_spacing_mm,
      round2(std::max(c.model.polish_interior_spacing_mm, std::sqrt(A / 4000))),
      "max(the camera's " + number(c.model.polish_interior_spacing_mm) +
          ", sqrt(area / 4000))");
  // PPF cell caps as fractions of all the model's pairs (the 78 mm bracket, where the caps
  // were measured, samples 490 points: 1,200 and 400 of its 490^2 pairs).
  const double N = ppf_points > 0 ? static_cast<double>(ppf_points) : A / (step * step);
  if (ppf_cell_pairs && !ppf_cell_pairs->empty()) {
    // Leave out the most crowded cells (flat face pairs) up to the share of all pairs that the
    // 78 mm bracket's measured cap of 1,200 leaves out of its table (a third): a part of flat
    // faces has more such pairs, a turned part fewer, and none must lose all its cells.
    seti("ppf.max_cell_pairs", c.ppf.max_cell_pairs,
         std::max(50.0, static_cast<double>(ppfCapLeavingOut(*ppf_cell_pairs, 0.33))),
         "the cap that leaves out the most crowded third of the " + number(N) +
             "^2 model pairs");
  } else {
    seti("ppf.max_cell_pairs", c.ppf.max_cell_pairs, std::max(50.0, 0.005 * N * N),
         "0.5 % of the " + number(N) + "^2 model pairs");
  }
  seti("ppf.max_bucket", c.ppf.max_bucket, std::max(20.0, c.ppf.max_cell_pairs / 3.0),
       "a third of max_cell_pairs");
  // The descriptor's support and the Hough bin (reference mode) scale with the part.
  set("shot.descriptor_radius_mm", c.shot.descriptor_radius_mm, round2(0.25 * D),
      "0.25 x diameter " + number(D));
  set("shot.frame_radius_mm", c.shot.frame_radius_mm, round2(0.25 * D), "0.25 x diameter");
  set("hough.bin_size_mm", c.hough.bin_size_mm, round2(0.125 * D), "0.125 x diameter");
  // The symmetry found.
  c.model.symmetry = symmetry.trivial() ? "none" : "group";
  c.model.symmetry_group = keysFromSymmetry(symmetry);
  return out;
}

}  // namespace binpick
