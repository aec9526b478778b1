#pragma once
/// \file raster.hpp
/// Exact per-pixel depth of triangles seen by a pinhole camera: the synthetic scene renderer's
/// (stages/synth.cpp) and the mesh model's visibility test's (visibleOnMesh, stages/model.hpp).

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <utility>
#include <vector>

#include "cloud/types.hpp"

namespace binpick {

/// A triangle in the camera frame with its unit normal (towards the outside of the solid, or
/// into the bin for bin surfaces) and the owning instance (-1: bin).
struct CamTriangle {
  Eigen::Vector3d a, b, c, n;
  int owner;
};

/// Appends the triangles of `mesh` (vertex indices valid, as loadMesh checks them) in the
/// camera frame, with the unit normal of their winding (b-a) x (c-a) and `owner`; triangles of
/// no area are left out.
inline void appendMeshTriangles(const Mesh& mesh, const Eigen::Isometry3d& T_cam_obj, int owner,
                                std::vector<CamTriangle>& out) {
  std::vector<Eigen::Vector3d> v(mesh.vertices.size());
  for (std::size_t k = 0; k < v.size(); ++k) v[k] = T_cam_obj * mesh.vertices[k].cast<double>();
  for (const auto& t : mesh.triangles) {
    const Eigen::Vector3d &a = v[static_cast<std::size_t>(t[0])],
                          &b = v[static_cast<std::size_t>(t[1])],
                          &c = v[static_cast<std::size_t>(t[2])];
    const Eigen::Vector3d n = (b - a).cross(c - a);
    const double len = n.norm();
    if (len < 1e-12) continue;  // zero-area triangle: nothing to see
    out.push_back({a, b, c, n / len, owner});
  }
}

/// Twice the signed area of (p, q, r) in the image. Evaluated with the edge's endpoints in a
/// canonical order so that the two triangles sharing an edge get exactly opposite values; with
/// an inclusive test a pixel centre on a shared edge is then never missed by both (no cracks).
inline double edgeFunction(const Eigen::Vector2d& p, const Eigen::Vector2d& q,
                           const Eigen::Vector2d& r) {
  const bool swap = q.x() < p.x() || (q.x() == p.x() && q.y() < p.y());
  const Eigen::Vector2d& s = swap ? q : p;
  const Eigen::Vector2d& e = swap ? p : q;
  const double v = (e.x() - s.x()) * (r.y() - s.y()) - (e.y() - s.y()) * (r.x() - s.x());
  return swap ? -v : v;
}

/// Calls visit(pixel index, depth z) for every pixel centre (u, v) inside the front-facing
/// triangle (edge-function rasterization, Pineda 1988, "A parallel algorithm for polygon
/// rasterization", SIGGRAPH). Each row tests only the span that the edges' crossings of the row
/// bound, widened by a pixel each way: the same pixels as testing the whole bounding box, each by
/// the same exact edge functions, for the cost of the triangle's area. The depth is the exact
/// intersection of the pixel's ray t * ((u-cx)/fx, (v-cy)/fy, 1) with the triangle's plane,
/// t = (n.a) / (n.d), not a screen-space interpolation.
template <class Visit>
inline void rasterize(const CamTriangle& tri, const Intrinsics& K, Visit&& visit) {
  if (tri.n.dot(tri.a) >= 0) return;  // back face or seen edge-on
  if (tri.a.z() <= 1e-6 || tri.b.z() <= 1e-6 || tri.c.z() <= 1e-6) return;  // behind camera
  const auto project = [&K](const Eigen::Vector3d& p) {
    return Eigen::Vector2d(K.fx * p.x() / p.z() + K.cx, K.fy * p.y() / p.z() + K.cy);
  };
  Eigen::Vector2d p0 = project(tri.a), p1 = project(tri.b), p2 = project(tri.c);
  const double area = edgeFunction(p0, p1, p2);
  if (std::abs(area) < 1e-12) return;
  if (area < 0) std::swap(p1, p2);
  const int u0 = std::max(0, static_cast<int>(std::ceil(std::min({p0.x(), p1.x(), p2.x()}))));
  const int u1 =
      std::min(K.width - 1, static_cast<int>(std::floor(std::max({p0.x(), p1.x(), p2.x()}))));
  const int v0 = std::max(0, static_cast<int>(std::ceil(std::min({p0.y(), p1.y(), p2.y()}))));
  const int v1 =
      std::min(K.height - 1, static_cast<int>(std::floor(std::max({p0.y(), p1.y(), p2.y()}))));
  const double na = tri.n.dot(tri.a);
  const Eigen::Vector2d* edges[3][2] = {{&p0, &p1}, {&p1, &p2}, {&p2, &p0}};
  for (int v = v0; v <= v1; ++v) {
    // Inside every edge's half plane: edgeFunction(p, q, (u, v)) >= 0 is linear in u, so each
    // edge that is not level bounds u from one side at its crossing of the row.
    double lo = u0, hi = u1;
    for (const auto& e : edges) {
      const Eigen::Vector2d &p = *e[0], &q = *e[1];
      const double dy = q.y() - p.y();    // edgeFunction = (q.x - p.x)(v - p.y) - dy (u - p.x)
      if (std::abs(dy) < 1e-9) continue;  // level: the exact test decides
      const double cross = p.x() + (q.x() - p.x()) * (v - p.y()) / dy;
      if (dy > 0)
        hi = std::min(hi, cross);
      else
        lo = std::max(lo, cross);
    }
    if (!(lo <= hi + 2)) continue;
    const int ua = std::max(u0, static_cast<int>(std::floor(lo)) - 1);
    const int ub = std::min(u1, static_cast<int>(std::ceil(hi)) + 1);
    const double dy = (v - K.cy) / K.fy;
    for (int u = ua; u <= ub; ++u) {
      const Eigen::Vector2d r(u, v);
      if (edgeFunction(p0, p1, r) < 0 || edgeFunction(p1, p2, r) < 0 ||
          edgeFunction(p2, p0, r) < 0) {
        continue;
      }
      const double dx = (u - K.cx) / K.fx;
      const double nd = tri.n.x() * dx + tri.n.y() * dy + tri.n.z();
      if (nd >= 0) continue;
      const double t = na / nd;  // ray parameter; equals camera z because d.z = 1
      if (t > 0) visit(static_cast<std::size_t>(v) * K.width + u, t);
    }
  }
}

}  // namespace binpick
