#pragma once
/// \file ply_read.hpp
/// A reader for the vertex element of PLY files (Turk, "The PLY polygon file format"): ascii,
/// binary_little_endian and binary_big_endian; x y z of any scalar type (float, double, the
/// integer types); every other property (normals, colour, intensity, lists) and every other
/// element (faces, edges) read past. PCL 1.13's PLYReader maps a `double x` onto no field of
/// pcl::PointXYZ, so Open3D's default export loaded as a cloud of NaNs; this reader converts.

#include <cstdint>
#include <filesystem>
#include <vector>

#include "cloud/types.hpp"

namespace binpick {

/// The vertices of the PLY file `path` as points, each coordinate multiplied by `scale` (in
/// double, then rounded to float). Unorganized, or organized when a `camera` element with
/// `viewportx` and `viewporty` (PCL's PLYWriter writes it) gives a grid of the vertex count. Throws
/// std::runtime_error naming the file when it cannot be opened, its header is not PLY or has no x y
/// z vertex properties, or its data end before the header's counts are read (a half-written file).
CloudPtr readPlyVertices(const std::filesystem::path& path, double scale = 1.0);

/// What readPly reads: the vertices (as readPlyVertices) and the faces.
struct PlyContents {
  CloudPtr vertices;
  std::vector<std::vector<std::int64_t>> faces;  ///< vertex indices of each polygon, as written
};

/// readPlyVertices and the polygons of the `face` element (its `vertex_indices` or
/// `vertex_index` list; none without one). Indices are not checked against the vertex count.
PlyContents readPly(const std::filesystem::path& path, double scale = 1.0);

}  // namespace binpick
