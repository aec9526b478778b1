#pragma once
/// \file mesh_checks.hpp
/// What the mesh tests hold a closed part mesh to: its enclosed volume and volume centroid, and
/// the edges that break watertightness.

#include <cmath>
#include <map>
#include <tuple>
#include <utility>

#include "cloud/types.hpp"

namespace binpick::testing {

/// Signed enclosed volume (mm^3) and volume centroid of a closed mesh: the sum of the
/// tetrahedra (origin, a, b, c), volume a.(b x c)/6, centroid (a+b+c)/4 (divergence theorem).
/// The volume is positive when the triangles are wound counter-clockwise seen from outside.
inline std::pair<double, Eigen::Vector3d> volumeCentroid(const Mesh& m) {
  double vol = 0;
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (const auto& t : m.triangles) {
    const Eigen::Vector3d a = m.vertices[t[0]].cast<double>(), b = m.vertices[t[1]].cast<double>(),
                          d = m.vertices[t[2]].cast<double>();
    const double v = a.dot(b.cross(d)) / 6.0;
    vol += v;
    c += v * (a + b + d) / 4.0;
  }
  return {vol, c / vol};
}

/// Directed edges without exactly one opposite partner (0 for a closed, consistently wound
/// mesh: every undirected edge used by two triangles, once in each direction). Edges are keyed
/// by vertex position on a 1e-4 mm grid, so the count does not depend on whether the reader
/// merged duplicate vertices.
inline int unpairedEdges(const Mesh& m) {
  using Key = std::tuple<long, long, long>;
  const auto key = [&](int i) {
    const auto& v = m.vertices[i];
    return Key(std::lround(v.x() * 1e4), std::lround(v.y() * 1e4), std::lround(v.z() * 1e4));
  };
  std::map<std::pair<Key, Key>, int> edges;
  for (const auto& t : m.triangles) {
    for (int k = 0; k < 3; ++k) ++edges[{key(t[k]), key(t[(k + 1) % 3])}];
  }
  int bad = 0;
  for (const auto& [e, n] : edges) {
    const auto rev = edges.find({e.second, e.first});
    if (n != 1 || rev == edges.end() || rev->second != 1) ++bad;
  }
  return bad;
}

}  // namespace binpick::testing
