#pragma once
/// \file mesh.hpp
/// Loading part meshes and sampling their surface evenly.

#include "cloud/types.hpp"

#include <cstdint>
#include <filesystem>

namespace binpick {

/// Loads an STL (ASCII or binary) or a PLY mesh with faces (ascii or binary of either endian,
/// float or double coordinates: cloud/ply_read.hpp). Coordinates are multiplied by
/// `scale` (1 for millimetres, 1000 for metres). Throws std::runtime_error naming the file and
/// the problem (missing, empty, no triangles, NaN vertex).
Mesh loadMesh(const std::filesystem::path& path, double scale = 1.0);

/// Writes a binary STL file (core/file_write.hpp). Throws std::runtime_error naming the file.
void saveMeshStl(const Mesh& mesh, const std::filesystem::path& path);

/// Surface area in mm^2.
double meshArea(const Mesh& mesh);

/// Area-weighted uniform sampling of the surface (points and outward face normals):
/// `count` points, deterministic for `seed` (Osada et al. 2002, sec. 4.2: triangle chosen with
/// probability proportional to its area, point by sqrt-barycentric coordinates).
struct SurfaceSample {
  CloudPtr points;
  NormalCloudPtr normals;
};
SurfaceSample sampleSurface(const Mesh& mesh, std::size_t count, std::uint64_t seed = 1);

/// Axis-aligned bounding box of the vertices.
Eigen::AlignedBox3f meshBounds(const Mesh& mesh);

/// True when `p` (mm, mesh frame) lies inside the closed mesh `m`, by the parity of a ray's
/// crossings; undefined for a mesh that is not watertight.
bool insideMesh(const Mesh& m, const Eigen::Vector3d& p);

}  // namespace binpick
