#pragma once
// A closed box mesh for grasp tests and benchmarks.
#include "cloud/types.hpp"

namespace binpick::testing {

/// A box of size (x, y, z) centred on the origin, its triangles counter-clockwise from outside.
inline Mesh box(float x, float y, float z) {
  Mesh m;
  for (int i = 0; i < 8; ++i)
    m.vertices.emplace_back((i & 1 ? 0.5f : -0.5f) * x, (i & 2 ? 0.5f : -0.5f) * y,
                            (i & 4 ? 0.5f : -0.5f) * z);
  const int q[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4},
                       {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (const auto& f : q) {
    m.triangles.emplace_back(f[0], f[1], f[2]);
    m.triangles.emplace_back(f[0], f[2], f[3]);
  }
  return m;
}

}  // namespace binpick::testing
