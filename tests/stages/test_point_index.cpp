// The ICP passes' nearest-neighbour searches (bounded, two nearest, and for a moving point
// set), and the allocator setting that lets each frame reuse the last one's memory.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <random>
#include <vector>

#include "core/memory.hpp"
#include "stages/point_index.hpp"

#if defined(__GLIBC__)
#include <malloc.h>
#endif

using namespace binpick;

namespace {
/// A surface-like cloud: a wavy sheet on a 0.7 mm grid plus a sparse blob above it.
CloudPtr sheet(std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<float> g(0.f, 3.f);
  auto c = std::make_shared<Cloud>();
  for (float x = -20; x <= 20; x += 0.7f)
    for (float y = -20; y <= 20; y += 0.7f) c->push_back(Point(x, y, 600 + 2 * std::sin(x / 5) * std::cos(y / 7)));
  for (int i = 0; i < 300; ++i) c->push_back(Point(g(rng), g(rng), 610 + g(rng)));
  return c;
}
std::vector<Eigen::Vector3d> queries(std::size_t n, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-22, 22), z(596, 606);
  std::vector<Eigen::Vector3d> q;
  for (std::size_t i = 0; i < n; ++i) q.emplace_back(u(rng), u(rng), z(rng));
  return q;
}
}  // namespace

TEST(PointIndex, NearestWithinIsTheNearestInsideTheRadiusAndNothingBeyond) {
  const auto cloud = sheet(1);
  const PointIndex index(cloud);
  int inside = 0, outside = 0;
  for (const auto& q : queries(3000, 2)) {
    std::size_t j = 0, k = 0;
    double d2 = 0, e2 = 0;
    ASSERT_TRUE(index.nearest(q, j, d2));
    const bool within = index.nearestWithin(q, 1.5 * 1.5, k, e2);
    EXPECT_EQ(within, d2 <= 1.5 * 1.5);
    if (within) {
      EXPECT_EQ(k, j);
      EXPECT_EQ(e2, d2);
    }
    (within ? inside : outside)++;
  }
  EXPECT_GT(inside, 500);  // both cases are exercised
  EXPECT_GT(outside, 500);
  std::size_t j = 0;
  double d2 = 0;
  EXPECT_FALSE(PointIndex().nearestWithin(Eigen::Vector3d::Zero(), 1.0, j, d2));
}

TEST(PointIndex, NearestKWithinAreTheKNearestInOrder) {
  const auto cloud = sheet(3);
  const PointIndex index(cloud);
  int partial = 0;
  for (const std::size_t k : {std::size_t{1}, std::size_t{2}, std::size_t{5}}) {
    for (const auto& q : queries(2000, 4)) {
      std::size_t knn[5];
      float kd2[5];
      ASSERT_EQ(index.nearestK(q.cast<float>(), k, knn, kd2), k);
      std::size_t got[5];
      float gd2[5];
      Eigen::Vector3f pts[5];
      const std::size_t n = index.nearestKWithin(q, k, 1.0, got, gd2, pts);
      const auto expected = static_cast<std::size_t>(
          std::count_if(kd2, kd2 + k, [](float d2) { return d2 <= 1.0f; }));
      ASSERT_EQ(n, expected);
      partial += n > 0 && n < k;
      for (std::size_t m = 0; m < n; ++m) {
        EXPECT_NEAR(gd2[m], kd2[m], 1e-6);
        EXPECT_EQ(pts[m], (*cloud)[got[m]].getVector3fMap());
        if (m > 0) {
          EXPECT_LE(gd2[m - 1], gd2[m]);
        }
      }
      std::size_t j = 0;
      double d2 = 0;
      if (n > 0 && index.nearestWithin(q, 1.0, j, d2)) {
        EXPECT_EQ(got[0], j);
      }
    }
  }
  EXPECT_GT(partial, 100);  // some queries have fewer than k within the radius
}

TEST(PointIndex, CellsGiveTheTreeNearestPoints) {
  // The sheet with NaN points among it, and a copy spread over 20 m, whose cells must grow.
  auto near = sheet(7);
  for (std::size_t i = 0; i < near->size(); i += 50) (*near)[i].x = std::nanf("");
  auto wide = std::make_shared<Cloud>(*near);
  wide->push_back(Point(-10000, -10000, 0));
  wide->push_back(Point(10000, 10000, 5000));
  struct Case {
    CloudPtr cloud;
    double cell;
  };
  for (const Case& c : {Case{near, 2.0}, Case{near, 0.5}, Case{wide, 2.0}}) {
    const PointIndex cells(c.cloud, c.cell), tree(c.cloud);
    if (c.cloud == near) {
      EXPECT_EQ(cells.cellSize(), c.cell);
    } else {
      EXPECT_GT(cells.cellSize(), 2.0 * c.cell);  // 20 x 20 x 5 m at 2 mm: 2.5e11 cells
    }
    EXPECT_EQ(tree.cellSize(), 0.0);
    std::size_t found = 0, ties = 0, total = 0;
    for (const auto& q0 : queries(3000, 8)) {
      for (const double lift : {0.0, 0.3, 3.0, 500.0}) {  // on the sheet, above it, far off
        const Eigen::Vector3d q = q0 + Eigen::Vector3d(0, 0, lift);
        for (const double radius : {0.4, 1.0, 2.0, 3.0, 9.0}) {  // 9 mm: too many cells, tree
          const double r2 = radius * radius;
          for (const std::size_t k : {std::size_t{1}, std::size_t{5}}) {
            std::size_t ci[5], ti[5];
            float cd[5], td[5];
            Eigen::Vector3f cp[5];
            const std::size_t cn = cells.nearestKWithin(q, k, r2, ci, cd, cp);
            ASSERT_EQ(cn, tree.nearestKWithin(q, k, r2, ti, td))
                << q.transpose() << " r " << radius;
            ++total;
            found += cn > 0;
            for (std::size_t m = 0; m < cn; ++m) {
              ASSERT_EQ(cd[m], td[m]);  // the same float arithmetic, bit for bit
              EXPECT_EQ(cp[m], (*c.cloud)[ci[m]].getVector3fMap());
              const bool tie = (m > 0 && cd[m - 1] == cd[m]) || (m + 1 < cn && cd[m + 1] == cd[m]);
              ties += tie;
              if (!tie) {
                EXPECT_EQ(ci[m], ti[m]);
              }
            }
          }
          std::size_t cj = 0, tj = 0;
          double cd2 = 0, td2 = 0;
          const bool cw = cells.nearestWithin(q, r2, cj, cd2);
          ASSERT_EQ(cw, tree.nearestWithin(q, r2, tj, td2));
          if (cw) {
            EXPECT_EQ(cd2, td2);
          }
        }
      }
    }
    EXPECT_GT(found, total / 4);      // the queries on and near the sheet
    EXPECT_LT(found, total * 3 / 4);  // and the far ones, which find nothing
    EXPECT_LT(ties, total / 100);
  }
}

TEST(MovingNearest, SameAnswersAsAFreshSearchEveryRoundWithFewerSearches) {
  const auto cloud = sheet(5);
  const PointIndex index(cloud);
  const auto start = queries(800, 6);
  const double radius = 1.5;
  MovingNearest moving(index, start.size(), radius);
  std::mt19937_64 rng(7);
  std::normal_distribution<double> g(0, 1);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  const int rounds = 40;
  int found = 0;
  for (int round = 0; round < rounds; ++round) {
    // Steps that shrink as ICP's do, with a large jump now and then (a boosted step).
    const double size = (round % 13 == 5 ? 3.0 : 0.5 * std::pow(0.8, round));
    Eigen::Isometry3d step = Eigen::Isometry3d::Identity();
    step.linear() = Eigen::AngleAxisd(0.01 * size, Eigen::Vector3d(g(rng), g(rng), g(rng)).normalized())
                        .toRotationMatrix();
    step.translation() = size * Eigen::Vector3d(g(rng), g(rng), 0.3 * g(rng));
    T = step * T;
    for (std::size_t i = 0; i < start.size(); ++i) {
      const Eigen::Vector3d p = T * start[i];
      std::size_t a = 0, b = 0;
      double da = 0, db = 0;
      const bool fresh = index.nearestWithin(p, radius * radius, a, da);
      const bool tracked = moving.find(i, p, b, db);
      ASSERT_EQ(tracked, fresh) << "round " << round << " point " << i;
      if (fresh) {
        EXPECT_EQ(b, a);
        EXPECT_NEAR(db, da, 1e-4);
        ++found;
      }
    }
  }
  EXPECT_GT(found, 5000);
  // The point of it: more than half of the searches spared even with these jumps. Keeping
  // only the nearest (and the distance of the second) searched 18,426 times here; keeping
  // four, 11,590.
  EXPECT_LT(moving.searches(), start.size() * rounds * 45 / 100);
}

TEST(MovingNearest, NoMoveWithinTheMarginChangesTheAnswer) {
  // The margin lets the ICP leave a point alone while the pose moves less than it: any move
  // shorter than the margin, in any direction, must give the same answer as before.
  const auto cloud = sheet(5);
  const PointIndex index(cloud);
  const auto start = queries(800, 6);
  const double radius = 1.5;
  MovingNearest moving(index, start.size(), radius);
  std::mt19937_64 rng(11);
  std::normal_distribution<double> g(0, 1);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  int paired = 0, unpaired = 0, positive = 0;
  for (int round = 0; round < 3; ++round) {  // fresh searches, then remembered answers
    for (std::size_t i = 0; i < start.size(); ++i) {
      const Eigen::Vector3d p = start[i] + 0.05 * round * Eigen::Vector3d(1, 0.5, 0);
      std::size_t j = 0;
      double d2 = 0, margin = 0;
      const bool found = moving.find(i, p, j, d2, margin);
      (found ? paired : unpaired) += round == 2;
      if (!(margin > 0)) continue;
      positive += round == 2;
      for (int t = 0; t < 20; ++t) {
        const Eigen::Vector3d dir = Eigen::Vector3d(g(rng), g(rng), g(rng)).normalized();
        // Most moves near the full margin, where a wrong bound would show.
        const Eigen::Vector3d q = p + margin * (t < 10 ? 0.999 : u(rng)) * dir;
        std::size_t k = 0;
        double e2 = 0;
        const bool now = index.nearestWithin(q, radius * radius, k, e2);
        ASSERT_EQ(now, found) << "point " << i << " moved " << margin;
        if (found) {
          EXPECT_EQ(k, j) << "point " << i;
        }
      }
    }
  }
  // Both kinds occur, and most points have room to move.
  EXPECT_GT(paired, 100);
  EXPECT_GT(unpaired, 100);
  EXPECT_GT(positive, static_cast<int>(start.size()) / 2);
}

TEST(Memory, KeepFreedMemoryKeepsAFramesBlockForTheNextFrame) {
#if defined(__GLIBC__)
  keepFreedMemory();
  const std::size_t size = 16u << 20;  // a 1920x1200 cloud's normals are about this big
  {
    std::vector<char> block(size, 1);
    ASSERT_EQ(block[size / 2], 1);
  }
  // Freed into the heap, not unmapped: the next frame's allocation finds it there.
  EXPECT_GE(mallinfo2().fordblks, size);
#else
  GTEST_SKIP() << "glibc only";
#endif
}
