/// \file mesh.cpp
/// Mesh loading through PCL's io (VTK readers for STL/OBJ/VTK) and cloud/ply_read.hpp for PLY,
/// binary STL writing (through core/file_write.hpp), area and area-weighted surface sampling.

#include "cloud/mesh.hpp"

#include "cloud/cloud_io.hpp"
#include "cloud/ply_read.hpp"
#include "core/file_write.hpp"

#include <pcl/PolygonMesh.h>
#include <pcl/conversions.h>
#include <pcl/io/vtk_lib_io.h>

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <sstream>
#include <random>
#include <stdexcept>
#include <string>
#include <system_error>

namespace binpick {
namespace {

std::string lowerExtension(const std::filesystem::path& path) {
  std::string ext = path.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return ext;
}

[[noreturn]] void fail(const std::filesystem::path& path, const std::string& problem) {
  throw std::runtime_error("mesh '" + path.string() + "': " + problem);
}

/// Uniform double in [0, 1) from the top 53 bits of one draw. Written out instead of
/// std::uniform_real_distribution because that one's algorithm is implementation-defined, and
/// the samples must be identical for a seed on every standard library.
double uniform01(std::mt19937_64& rng) { return static_cast<double>(rng() >> 11) * 0x1.0p-53; }

}  // namespace

Mesh loadMesh(const std::filesystem::path& path, double scale) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) fail(path, "file does not exist");
  if (!std::filesystem::is_regular_file(path, ec)) fail(path, "not a regular file");
  if (std::filesystem::file_size(path, ec) == 0 || ec) fail(path, "file is empty");
  if (!std::isfinite(scale) || scale <= 0.0) fail(path, "scale must be finite and positive");

  // VTK's readers report errors only on stderr and return an empty mesh, so every failure
  // mode is detected below from the result instead of from a return code.
  // PLY through binpick's reader (any coordinate type: PCL's maps no double onto PointXYZ),
  // the others through PCL; both give vertices and polygons.
  const std::string ext = lowerExtension(path);
  const std::string name = path.string();
  // The header's counts against the file's size first: the readers allocate what they say.
  checkHeaderCounts(path);  // throws naming the file
  pcl::PointCloud<pcl::PointXYZ> xyz;
  std::vector<std::vector<std::int64_t>> polygons;
  try {
    if (ext == ".ply") {
      PlyContents ply = readPly(path);  // throws naming the file
      xyz = *ply.vertices;
      polygons = std::move(ply.faces);
    } else {
      pcl::PolygonMesh pm;
      if (ext == ".stl")
        pcl::io::loadPolygonFileSTL(name, pm);
      else
        pcl::io::loadPolygonFile(name, pm);  // .obj, .vtk; dispatches on the extension
      if (pm.cloud.width * pm.cloud.height == 0 || pm.cloud.data.empty())
        fail(path, "no vertices (unreadable or empty mesh)");
      pcl::fromPCLPointCloud2(pm.cloud, xyz);
      for (const auto& poly : pm.polygons)
        polygons.emplace_back(poly.vertices.begin(), poly.vertices.end());
    }
  } catch (const std::bad_alloc&) {
    fail(path, "not enough memory for what its header gives");
  } catch (const std::length_error& e) {
    fail(path, std::string("its counts are beyond what can be held (") + e.what() + ")");
  }
  if (xyz.empty()) fail(path, "no vertices (unreadable or empty mesh)");

  Mesh mesh;
  mesh.vertices.reserve(xyz.size());
  for (const auto& p : xyz.points) {
    const Eigen::Vector3f v = (p.getVector3fMap().cast<double>() * scale).cast<float>();
    if (!v.allFinite()) {
      fail(path, "vertex " + std::to_string(mesh.vertices.size()) + " is not finite");
    }
    mesh.vertices.push_back(v);
  }

  const auto n = static_cast<long long>(mesh.vertices.size());
  for (const auto& idx : polygons) {
    for (const auto i : idx) {
      if (static_cast<long long>(i) < 0 || static_cast<long long>(i) >= n)
        fail(path, "polygon refers to vertex " + std::to_string(i) + " of " + std::to_string(n));
    }
    // Fan triangulation keeps the polygon's winding (and so its outward normal) for convex
    // polygons, which is what STL/PLY exporters write.
    for (std::size_t k = 2; k < idx.size(); ++k) {
      const Eigen::Vector3i t(static_cast<int>(idx[0]), static_cast<int>(idx[k - 1]),
                              static_cast<int>(idx[k]));
      if (t[0] == t[1] || t[1] == t[2] || t[0] == t[2]) continue;  // collapsed corner
      mesh.triangles.push_back(t);
    }
  }
  if (mesh.triangles.empty()) fail(path, "no triangles");
  return mesh;
}

void saveMeshStl(const Mesh& mesh, const std::filesystem::path& path) {
  // Binary STL (80-byte header, uint32 count, per facet 12 little-endian floats + uint16).
  // Written directly: the format is trivial, and unlike VTK's writer this reports I/O errors.
  static_assert(sizeof(float) == 4, "binary STL needs 32-bit floats");
  std::ostringstream out(std::ios::binary);
  std::array<char, 80> header{};
  // Must not start with "solid", or readers take the file for ASCII STL.
  const char text[] = "binpick binary STL, millimetres";
  std::memcpy(header.data(), text, sizeof(text) - 1);
  out.write(header.data(), header.size());
  const auto count = static_cast<std::uint32_t>(mesh.triangles.size());
  const auto putU32 = [&out](std::uint32_t v) {
    const unsigned char b[4] = {static_cast<unsigned char>(v), static_cast<unsigned char>(v >> 8),
                                static_cast<unsigned char>(v >> 16),
                                static_cast<unsigned char>(v >> 24)};
    out.write(reinterpret_cast<const char*>(b), 4);
  };
  const auto putFloat = [&putU32](float f) {
    std::uint32_t u;
    std::memcpy(&u, &f, 4);
    putU32(u);  // explicit little-endian byte order, independent of the host
  };
  putU32(count);
  for (const auto& t : mesh.triangles) {
    const Eigen::Vector3f& a = mesh.vertices.at(t[0]);
    const Eigen::Vector3f& b = mesh.vertices.at(t[1]);
    const Eigen::Vector3f& c = mesh.vertices.at(t[2]);
    Eigen::Vector3f nrm = (b - a).cross(c - a);
    const float len = nrm.norm();
    nrm = len > 0 ? Eigen::Vector3f(nrm / len) : Eigen::Vector3f::Zero();
    for (int k = 0; k < 3; ++k) putFloat(nrm[k]);
    for (const auto* v : {&a, &b, &c}) {
      for (int k = 0; k < 3; ++k) putFloat((*v)[k]);
    }
    const char attr[2] = {0, 0};
    out.write(attr, 2);
  }
  writeFileWhole(path, out.str());
}

double meshArea(const Mesh& mesh) {
  double area = 0.0;
  for (const auto& t : mesh.triangles) {
    const Eigen::Vector3d a = mesh.vertices[t[0]].cast<double>();
    const Eigen::Vector3d b = mesh.vertices[t[1]].cast<double>();
    const Eigen::Vector3d c = mesh.vertices[t[2]].cast<double>();
    area += 0.5 * (b - a).cross(c - a).norm();
  }
  return area;
}

SurfaceSample sampleSurface(const Mesh& mesh, std::size_t count, std::uint64_t seed) {
  SurfaceSample s;
  s.points.reset(new Cloud);
  s.normals.reset(new NormalCloud);
  if (count == 0) return s;

  // Cumulative areas: a triangle is picked with probability area / total (Osada et al. 2002).
  std::vector<double> cdf(mesh.triangles.size());
  std::vector<Eigen::Vector3f> normals(mesh.triangles.size(), Eigen::Vector3f::Zero());
  double total = 0.0;
  for (std::size_t i = 0; i < mesh.triangles.size(); ++i) {
    const auto& t = mesh.triangles[i];
    const Eigen::Vector3d a = mesh.vertices.at(t[0]).cast<double>();
    const Eigen::Vector3d b = mesh.vertices.at(t[1]).cast<double>();
    const Eigen::Vector3d c = mesh.vertices.at(t[2]).cast<double>();
    const Eigen::Vector3d cr = (b - a).cross(c - a);
    const double len = cr.norm();
    total += 0.5 * len;
    cdf[i] = total;
    if (len > 0) normals[i] = (cr / len).cast<float>();
  }
  if (!(total > 0.0)) throw std::runtime_error("sampleSurface: mesh has zero surface area");

  std::mt19937_64 rng(seed);
  s.points->resize(count);
  s.normals->resize(count);
  for (std::size_t k = 0; k < count; ++k) {
    const double pick = uniform01(rng) * total;
    // First triangle whose cumulative area exceeds `pick`; zero-area triangles are never chosen
    // because their cumulative value equals the previous one.
    std::size_t i = static_cast<std::size_t>(
        std::upper_bound(cdf.begin(), cdf.end(), pick) - cdf.begin());
    i = std::min(i, cdf.size() - 1);
    const auto& t = mesh.triangles[i];
    const Eigen::Vector3d a = mesh.vertices[t[0]].cast<double>();
    const Eigen::Vector3d b = mesh.vertices[t[1]].cast<double>();
    const Eigen::Vector3d c = mesh.vertices[t[2]].cast<double>();
    // Osada et al. 2002, eq. (1): P = (1 - sqrt(r1)) A + sqrt(r1)(1 - r2) B + sqrt(r1) r2 C
    // is uniform over the triangle.
    const double r1 = std::sqrt(uniform01(rng));
    const double r2 = uniform01(rng);
    const Eigen::Vector3d p = (1.0 - r1) * a + r1 * (1.0 - r2) * b + r1 * r2 * c;
    (*s.points)[k].getVector3fMap() = p.cast<float>();
    (*s.normals)[k].getNormalVector3fMap() = normals[i];
    (*s.normals)[k].curvature = 0.0f;
  }
  s.points->width = static_cast<std::uint32_t>(count);
  s.points->height = 1;
  s.points->is_dense = true;
  s.normals->width = static_cast<std::uint32_t>(count);
  s.normals->height = 1;
  s.normals->is_dense = true;
  return s;
}

Eigen::AlignedBox3f meshBounds(const Mesh& mesh) {
  Eigen::AlignedBox3f box;  // empty
  for (const auto& v : mesh.vertices) box.extend(v);
  return box;
}

// Ray parity with Moller-Trumbore intersections (Moller and Trumbore, "Fast, minimum storage
// ray-triangle intersection", 1997), along a fixed skew direction so that rays do not run along
// axis-aligned faces and edges.
bool insideMesh(const Mesh& m, const Eigen::Vector3d& p) {
  const Eigen::Vector3d dir = Eigen::Vector3d(0.5773, 0.3141, 0.7071).normalized();
  int hits = 0;
  for (const auto& t : m.triangles) {
    const Eigen::Vector3d a = m.vertices[t[0]].cast<double>(), b = m.vertices[t[1]].cast<double>(),
                          c = m.vertices[t[2]].cast<double>();
    const Eigen::Vector3d e1 = b - a, e2 = c - a, pv = dir.cross(e2);
    const double det = e1.dot(pv);
    if (std::abs(det) < 1e-12) continue;
    const Eigen::Vector3d tv = p - a;
    const double u = tv.dot(pv) / det;
    if (u < 0 || u > 1) continue;
    const Eigen::Vector3d qv = tv.cross(e1);
    const double v = dir.dot(qv) / det;
    if (v < 0 || u + v > 1) continue;
    if (e2.dot(qv) / det > 0) ++hits;
  }
  return hits % 2 == 1;
}

}  // namespace binpick
