/// \file test_synth.cpp
/// Synthetic scenes: camera model, determinism, points on the true surfaces, no
/// interpenetration, resting poses, visibility, dropouts, truth JSON, render speed.

#include "sim/synth.hpp"

#include "cloud/mesh.hpp"

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <fstream>
#include <iostream>
#include <set>

#ifndef BINPICK_TEST_DATA_DIR
#error "BINPICK_TEST_DATA_DIR must be defined as the absolute path of tests/data"
#endif

namespace {

using binpick::Mesh;
using binpick::SynthConfig;
using binpick::SynthScene;

const double kPi = std::acos(-1.0);

Mesh loadPart(const std::string& name) {
  return binpick::loadMesh(std::string(BINPICK_TEST_DATA_DIR) + "/" + name);
}

/// Loads both test parts once per test.
class Synth : public testing::Test {
 protected:
  const Mesh& bracket() const { return bracket_; }
  const Mesh& bushing() const { return bushing_; }

 private:
  Mesh bracket_ = loadPart("bracket.stl");
  Mesh bushing_ = loadPart("bushing.stl");
};

SynthConfig smallConfig(int count, std::uint64_t seed) {
  SynthConfig c;
  c.count = count;
  c.seed = seed;
  c.downscale = 4;
  return c;
}

/// Closest point on triangle abc to p (Ericson 2005, Real-Time Collision Detection, 5.1.5).
Eigen::Vector3d closestOnTriangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                                  const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  const Eigen::Vector3d ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return a;
  const Eigen::Vector3d bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return b;
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return a + d1 / (d1 - d3) * ab;
  const Eigen::Vector3d cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return c;
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return a + d2 / (d2 - d6) * ac;
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
    return b + (d4 - d3) / ((d4 - d3) + (d5 - d6)) * (c - b);
  }
  const double denom = 1.0 / (va + vb + vc);
  return a + ab * (vb * denom) + ac * (vc * denom);
}

/// Distance from p (in the mesh's frame) to the mesh surface.
double distanceToMesh(const Mesh& m, const Eigen::Vector3d& p) {
  double best = std::numeric_limits<double>::infinity();
  for (const auto& t : m.triangles) {
    const Eigen::Vector3d q =
        closestOnTriangle(p, m.vertices[t[0]].cast<double>(), m.vertices[t[1]].cast<double>(),
                          m.vertices[t[2]].cast<double>());
    best = std::min(best, (p - q).squaredNorm());
  }
  return std::sqrt(best);
}


double meshRadius(const Mesh& m) {
  double r = 0;
  for (const auto& v : m.vertices) r = std::max(r, static_cast<double>(v.norm()));
  return r;
}

/// Distance of a world point to the bin's floor or inner walls (infinite if it is farther than
/// `tol` outside the bin's inner box).
double distanceToBin(const binpick::BinGeometry& bin, const Eigen::Vector3d& w, double tol) {
  const double X = bin.inner_length_mm / 2, Y = bin.inner_width_mm / 2;
  if (std::abs(w.x()) > X + tol || std::abs(w.y()) > Y + tol || w.z() < -tol ||
      w.z() > bin.wall_height_mm + tol) {
    return std::numeric_limits<double>::infinity();
  }
  return std::min({std::abs(w.z()), std::abs(X - std::abs(w.x())), std::abs(Y - std::abs(w.y()))});
}

/// For every valid point: the nearest surface among the bin and the instances (via T_cam_obj).
/// Returns per point the distance and the owner index (-1 bin, -2 none within reach).
struct Attribution {
  std::vector<double> distance;
  std::vector<int> owner;
};
Attribution attribute(const Mesh& part, const SynthScene& s, const binpick::BinGeometry& bin,
                      double tol) {
  Attribution a;
  const double radius = meshRadius(part) + 5.0;
  const Eigen::Isometry3d T_world_cam = s.T_cam_world.inverse();
  std::vector<Eigen::Isometry3d> T_obj_cam;
  for (const auto& inst : s.instances) T_obj_cam.push_back(inst.T_cam_obj.inverse());
  for (const auto& pt : s.cloud->points) {
    if (!std::isfinite(pt.z)) continue;
    const Eigen::Vector3d p = pt.getVector3fMap().cast<double>();
    double best = distanceToBin(bin, T_world_cam * p, tol);
    int owner = std::isfinite(best) ? -1 : -2;
    for (std::size_t i = 0; i < s.instances.size(); ++i) {
      if ((p - s.instances[i].T_cam_obj.translation()).norm() > radius) continue;
      const double d = distanceToMesh(part, T_obj_cam[i] * p);
      if (d < best) {
        best = d;
        owner = static_cast<int>(i);
      }
    }
    a.distance.push_back(best);
    a.owner.push_back(owner);
  }
  return a;
}

TEST_F(Synth, DownscaledIntrinsicsAndCamera) {
  const SynthScene s = binpick::synthesizeScene(bracket(), smallConfig(3, 1));
  ASSERT_TRUE(s.cloud);
  EXPECT_EQ(s.cloud->width, 480u);
  EXPECT_EQ(s.cloud->height, 300u);
  EXPECT_EQ(s.cloud->size(), 480u * 300u);
  EXPECT_FALSE(s.cloud->is_dense);
  EXPECT_EQ(s.intrinsics.width, 480);
  EXPECT_EQ(s.intrinsics.height, 300);
  EXPECT_DOUBLE_EQ(s.intrinsics.fx, 2760.0 / 4);
  EXPECT_DOUBLE_EQ(s.intrinsics.cx, 239.5);
  EXPECT_DOUBLE_EQ(s.intrinsics.cy, 149.5);
  // Camera 1000 mm above the floor centre, looking down, x along world x, y along -world y.
  EXPECT_TRUE((s.T_cam_world * Eigen::Vector3d(0, 0, 0)).isApprox(Eigen::Vector3d(0, 0, 1000)));
  EXPECT_TRUE(
      (s.T_cam_world * Eigen::Vector3d(10, 20, 30)).isApprox(Eigen::Vector3d(10, -20, 970)));
  // The centre pixel sees the floor (or a part on it) straight below.
  const auto& c = s.cloud->at(240, 150);
  if (std::isfinite(c.z)) {
    EXPECT_LE(c.z, 1000.5f);
    EXPECT_GT(c.z, 900.0f);
  }
  for (const auto& inst : s.instances) {
    EXPECT_TRUE(inst.T_cam_obj.isApprox(s.T_cam_world * inst.T_world_obj, 1e-12));
  }
}

TEST_F(Synth, DeterministicForSeed) {
  const SynthScene a = binpick::synthesizeScene(bracket(), smallConfig(6, 11));
  const SynthScene b = binpick::synthesizeScene(bracket(), smallConfig(6, 11));
  const SynthScene c = binpick::synthesizeScene(bracket(), smallConfig(6, 12));
  ASSERT_EQ(a.instances.size(), 6u);
  ASSERT_EQ(b.instances.size(), 6u);
  for (std::size_t i = 0; i < 6; ++i) {
    EXPECT_EQ(a.instances[i].T_world_obj.matrix(), b.instances[i].T_world_obj.matrix());
    EXPECT_EQ(a.instances[i].visible_pixels, b.instances[i].visible_pixels);
    EXPECT_FALSE(a.instances[i].T_world_obj.isApprox(c.instances[i].T_world_obj, 1e-3));
  }
  ASSERT_EQ(a.cloud->size(), b.cloud->size());
  std::size_t same = 0;
  for (std::size_t k = 0; k < a.cloud->size(); ++k) {
    const auto &p = (*a.cloud)[k], &q = (*b.cloud)[k];
    const bool bothNan = std::isnan(p.z) && std::isnan(q.z);
    if (bothNan || (p.x == q.x && p.y == q.y && p.z == q.z)) ++same;
  }
  EXPECT_EQ(same, a.cloud->size());
}

TEST_F(Synth, NoiseFreePointsLieExactlyOnSurfacesAndOwnershipMatches) {
  for (const Mesh* part : {&bracket(), &bushing()}) {
    SynthConfig cfg = smallConfig(8, 5);
    cfg.noise_mm = 0;
    cfg.grazing_start_deg = 90;  // no dropouts: every rendered pixel has a point
    cfg.grazing_max_deg = 90;
    const SynthScene s = binpick::synthesizeScene(*part, cfg);
    const Attribution a = attribute(*part, s, cfg.bin, 0.01);
    ASSERT_FALSE(a.distance.empty());
    std::vector<int> owned(s.instances.size(), 0);
    double worst = 0;
    for (std::size_t k = 0; k < a.distance.size(); ++k) {
      worst = std::max(worst, a.distance[k]);
      if (a.owner[k] >= 0) ++owned[a.owner[k]];
    }
    EXPECT_LT(worst, 2e-3) << "a rendered point is off every true surface";
    for (std::size_t i = 0; i < s.instances.size(); ++i) {
      const auto& inst = s.instances[i];
      EXPECT_GT(inst.visible_pixels, 0);
      // Pixels at contact lines are equally close to two surfaces; allow 2 %.
      EXPECT_NEAR(owned[i], inst.visible_pixels, 0.02 * inst.visible_pixels + 3) << i;
    }
  }
}

// The empty bin (the capture the bin is taught from): floor and walls only, with or without a
// mesh, and no part.
TEST_F(Synth, EmptyBinShowsFloorAndWallsOnly) {
  SynthConfig cfg = smallConfig(0, 5);
  cfg.noise_mm = 0;
  const SynthScene s = binpick::renderEmptyBin(cfg);
  EXPECT_TRUE(s.instances.empty());
  const Attribution a = attribute(bracket(), s, cfg.bin, 0.01);
  ASSERT_GT(a.distance.size(), s.cloud->size() / 2) << "the floor fills most of the view";
  int walls = 0;
  const Eigen::Isometry3d T_world_cam = s.T_cam_world.inverse();
  for (std::size_t k = 0; k < a.distance.size(); ++k) {
    EXPECT_EQ(a.owner[k], -1);
    EXPECT_LT(a.distance[k], 2e-3);
  }
  for (const auto& p : s.cloud->points)
    if (std::isfinite(p.z)) walls += (T_world_cam * p.getVector3fMap().cast<double>()).z() > 1.0;
  EXPECT_GT(walls, 1000) << "the walls are seen";
  // A bin of zero parts from synthesizeScene is the same, whatever the mesh.
  const SynthScene z = binpick::synthesizeScene(Mesh{}, cfg);
  EXPECT_TRUE(z.instances.empty());
  ASSERT_EQ(z.cloud->size(), s.cloud->size());
  for (std::size_t k = 0; k < z.cloud->size(); ++k) {
    if (std::isfinite(s.cloud->points[k].z)) {
      EXPECT_EQ(z.cloud->points[k].z, s.cloud->points[k].z);
    }
  }
}

TEST_F(Synth, NoisyPointsLieNearSurfacesAlongTheRay) {
  SynthConfig cfg = smallConfig(8, 9);
  cfg.noise_mm = 0.15;
  const SynthScene s = binpick::synthesizeScene(bracket(), cfg);
  const Attribution a = attribute(bracket(), s, cfg.bin, 1.5);
  double sum2 = 0, worst = 0;
  std::size_t n = 0;
  for (std::size_t k = 0; k < a.distance.size(); ++k) {
    if (a.owner[k] == -2) continue;
    worst = std::max(worst, a.distance[k]);
    sum2 += a.distance[k] * a.distance[k];
    ++n;
  }
  ASSERT_GT(n, 1000u);
  EXPECT_EQ(n, a.distance.size()) << "points far from every surface";
  const double rms = std::sqrt(sum2 / n);
  // Mostly floor seen head-on: distance ~ noise.
  EXPECT_GT(rms, 0.10);
  EXPECT_LT(rms, 0.18);
  EXPECT_LT(worst, 1.0);  // 6.6 sigma
}

TEST_F(Synth, GrazingDropoutsFollowTheIncidenceAngle) {
  SynthConfig cfg = smallConfig(0, 3);
  cfg.noise_mm = 0;
  const SynthScene s = binpick::renderScene(bracket(), {}, cfg);
  SynthConfig noDrop = cfg;
  noDrop.grazing_start_deg = noDrop.grazing_max_deg = 90;
  const SynthScene all = binpick::renderScene(bracket(), {}, noDrop);
  // The floor is seen at < 20 deg incidence: never dropped. The inner walls are seen at
  // 72-80 deg: kept with probability 1 - (incidence - 70) / (85 - 70), computed here per pixel
  // from the wall normal and the viewing ray.
  const Eigen::Isometry3d T_world_cam = s.T_cam_world.inverse();
  const Eigen::Vector3d camera = T_world_cam.translation();
  const double X = cfg.bin.inner_length_mm / 2, Y = cfg.bin.inner_width_mm / 2;
  std::size_t wall = 0, wallKept = 0, floorPts = 0, floorKept = 0;
  double expected = 0, variance = 0;
  for (std::size_t k = 0; k < all.cloud->size(); ++k) {
    const auto& p = (*all.cloud)[k];
    if (!std::isfinite(p.z)) continue;
    const Eigen::Vector3d w = T_world_cam * p.getVector3fMap().cast<double>();
    const bool kept = std::isfinite((*s.cloud)[k].z);
    if (w.z() < 1e-3) {
      ++floorPts;
      floorKept += kept;
      continue;
    }
    ++wall;
    wallKept += kept;
    const Eigen::Vector3d n = std::abs(std::abs(w.x()) - X) < std::abs(std::abs(w.y()) - Y)
                                  ? Eigen::Vector3d(1, 0, 0)
                                  : Eigen::Vector3d(0, 1, 0);
    const double inc = std::acos(std::abs(n.dot((w - camera).normalized()))) * 180 / kPi;
    const double keep = 1.0 - std::clamp((inc - 70.0) / 15.0, 0.0, 1.0);
    expected += keep;
    variance += keep * (1 - keep);
  }
  ASSERT_GT(wall, 1000u);
  EXPECT_EQ(floorKept, floorPts);
  EXPECT_LT(wallKept, wall);
  EXPECT_NEAR(static_cast<double>(wallKept), expected, 4 * std::sqrt(variance) + 2);
}

/// Checks a dropped scene: inside the bin, resting on something (the floor or an earlier part),
/// and no interpenetration (probe points of part i inside part j by at most 0.5 mm).
void checkPhysical(const Mesh& part, const SynthConfig& cfg, double* worstDepth) {
  const auto poses = binpick::dropParts(part, cfg);
  ASSERT_EQ(poses.size(), static_cast<std::size_t>(cfg.count));
  // Probe points: surface samples plus vertices and points every 0.5 mm along every edge, so
  // that vertex and edge contacts are seen as contacts (a 0 mm gap).
  std::vector<Eigen::Vector3d> probes;
  const binpick::SurfaceSample samples = binpick::sampleSurface(part, 1500, 99);
  for (const auto& pt : samples.points->points) {
    probes.push_back(pt.getVector3fMap().cast<double>());
  }
  for (const auto& t : part.triangles) {
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3d a = part.vertices[t[k]].cast<double>();
      const Eigen::Vector3d b = part.vertices[t[(k + 1) % 3]].cast<double>();
      const int steps = static_cast<int>(std::ceil((b - a).norm() / 0.5));
      for (int s = 0; s < steps; ++s) probes.push_back(a + (b - a) * (double(s) / steps));
    }
  }
  const double radius = meshRadius(part);
  const double X = cfg.bin.inner_length_mm / 2, Y = cfg.bin.inner_width_mm / 2;
  *worstDepth = 0;
  for (std::size_t i = 0; i < poses.size(); ++i) {
    double zmin = 1e9;
    for (const auto& v : part.vertices) {
      const Eigen::Vector3d w = poses[i] * v.cast<double>();
      zmin = std::min(zmin, w.z());
      EXPECT_LE(std::abs(w.x()), X - cfg.drop_margin_mm + 1e-6) << "part " << i << " outside";
      EXPECT_LE(std::abs(w.y()), Y - cfg.drop_margin_mm + 1e-6) << "part " << i << " outside";
    }
    EXPECT_GT(zmin, -1e-6) << "part " << i << " below the floor";
    double nearest = zmin;  // gap to the floor or to any earlier part (its possible supports)
    for (std::size_t j = 0; j < poses.size(); ++j) {
      if (i == j) continue;
      if ((poses[i].translation() - poses[j].translation()).norm() > 2 * radius + 1) continue;
      const Eigen::Isometry3d T_j_i = poses[j].inverse() * poses[i];
      for (const auto& probe : probes) {
        const Eigen::Vector3d p = T_j_i * probe;
        if (p.norm() > radius + 2) continue;
        const double d = distanceToMesh(part, p);
        if (insideMesh(part, p)) {
          *worstDepth = std::max(*worstDepth, d);
          nearest = 0;
        } else if (j < i) {
          nearest = std::min(nearest, d);
        }
      }
    }
    // Height-map contact is conservative by about slope x cell size (0.5 mm cells): on steep
    // faces a part may stop up to ~1.5 mm early, but never sink in.
    EXPECT_LT(nearest, 2.0) << "part " << i << " floats " << nearest << " mm above its support";
  }
  EXPECT_LT(*worstDepth, 0.5) << "interpenetration";
}

TEST_F(Synth, CrowdedBinHasNoInterpenetration) {
  for (const Mesh* part : {&bracket(), &bushing()}) {
    SynthConfig cfg = smallConfig(12, 21);
    cfg.bin.inner_length_mm = 160;  // small bin: the parts must stack
    cfg.bin.inner_width_mm = 140;
    double worst = 0;
    checkPhysical(*part, cfg, &worst);
    const auto poses = binpick::dropParts(*part, cfg);
    double zmax = 0;
    for (const auto& T : poses) zmax = std::max(zmax, T.translation().z());
    EXPECT_GT(zmax, 35.0) << "no stacking happened";
    std::cout << "max penetration depth " << worst << " mm, highest centroid " << zmax
              << " mm\n";
  }
}

TEST_F(Synth, DefaultBinIsPhysical) {
  double worst = 0;
  checkPhysical(bracket(), smallConfig(12, 2), &worst);
}

/// The direction in the object frame that points down (world -z) for pose T.
Eigen::Vector3d downInObject(const Eigen::Isometry3d& T) {
  return T.linear().transpose() * Eigen::Vector3d(0, 0, -1);
}

TEST_F(Synth, RestingPosesAreStableHullFaces) {
  // Stacking does not change the orientation distribution; the default bin will do.
  SynthConfig cfg = smallConfig(150, 4);
  const double tol = std::sin(3.05 * kPi / 180);
  {
    // Bracket: bottom of the long arm (-z), back of the short arm (-x), either side (+-y) and
    // the hull face across both arm tips (normal (S-T, 0, L-T) normalised = (32, 0, 52)).
    const std::vector<Eigen::Vector3d> faces = {
        {0, 0, -1}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, Eigen::Vector3d(32, 0, 52).normalized()};
    std::set<int> seen;
    for (const auto& T : binpick::dropParts(bracket(), cfg)) {
      const Eigen::Vector3d d = downInObject(T);
      int match = -1;
      for (std::size_t f = 0; f < faces.size(); ++f) {
        if ((d - faces[f]).norm() < tol) match = static_cast<int>(f);
      }
      EXPECT_GE(match, 0) << "bracket rests on no stable face: down = " << d.transpose();
      seen.insert(match);
    }
    EXPECT_GE(seen.size(), 4u) << "too few distinct resting faces";
  }
  {
    // Bushing: on the flange (-z), on the body end (+z) or on its side, touching flange rim
    // and body rim (cone normal (30, 10) in (r, z) normalised: z = 0.316).
    int side = 0, ends = 0;
    for (const auto& T : binpick::dropParts(bushing(), cfg)) {
      const Eigen::Vector3d d = downInObject(T);
      if (std::abs(std::abs(d.z()) - 1) < 1 - std::cos(3.05 * kPi / 180)) {
        ++ends;
      } else {
        EXPECT_NEAR(d.z(), 10 / std::sqrt(1000.0), 0.06) << d.transpose();
        ++side;
      }
    }
    EXPECT_GT(side, 10);
    EXPECT_GT(ends, 10);
  }
}

TEST_F(Synth, VisibleFractions) {
  // Alone in the bin: nothing occludes it, visible == alone.
  const SynthScene one = binpick::synthesizeScene(bracket(), smallConfig(1, 8));
  ASSERT_EQ(one.instances.size(), 1u);
  EXPECT_GT(one.instances[0].alone_pixels, 100);
  EXPECT_EQ(one.instances[0].visible_pixels, one.instances[0].alone_pixels);
  EXPECT_DOUBLE_EQ(one.instances[0].visible_fraction, 1.0);

  SynthConfig cfg = smallConfig(12, 8);
  cfg.bin.inner_length_mm = 200;
  cfg.bin.inner_width_mm = 160;
  const SynthScene s = binpick::synthesizeScene(bracket(), cfg);
  std::size_t top = 0;
  double minFraction = 1;
  for (std::size_t i = 0; i < s.instances.size(); ++i) {
    const auto& inst = s.instances[i];
    EXPECT_GE(inst.visible_fraction, 0.0);
    EXPECT_LE(inst.visible_fraction, 1.0);
    EXPECT_LE(inst.visible_pixels, inst.alone_pixels);
    EXPECT_NEAR(inst.visible_fraction,
                static_cast<double>(inst.visible_pixels) / inst.alone_pixels, 1e-12);
    minFraction = std::min(minFraction, inst.visible_fraction);
    if (inst.T_world_obj.translation().z() > s.instances[top].T_world_obj.translation().z()) {
      top = i;
    }
  }
  EXPECT_GT(s.instances[top].visible_fraction, 0.95);
  EXPECT_LT(minFraction, 0.9) << "a crowded bin should hide some part";
}

TEST_F(Synth, TruthJsonRoundTrips) {
  const SynthScene s = binpick::synthesizeScene(bushing(), smallConfig(4, 3));
  const auto path = std::filesystem::path(testing::TempDir()) / "binpick_truth.json";
  binpick::writeTruthJson(s, path);
  const SynthScene r = binpick::readTruthJson(path);
  EXPECT_DOUBLE_EQ(r.intrinsics.fx, s.intrinsics.fx);
  EXPECT_DOUBLE_EQ(r.intrinsics.fy, s.intrinsics.fy);
  EXPECT_DOUBLE_EQ(r.intrinsics.cx, s.intrinsics.cx);
  EXPECT_DOUBLE_EQ(r.intrinsics.cy, s.intrinsics.cy);
  EXPECT_EQ(r.intrinsics.width, s.intrinsics.width);
  EXPECT_EQ(r.intrinsics.height, s.intrinsics.height);
  EXPECT_EQ(r.T_cam_world.matrix(), s.T_cam_world.matrix());
  ASSERT_EQ(r.instances.size(), s.instances.size());
  for (std::size_t i = 0; i < s.instances.size(); ++i) {
    EXPECT_EQ(r.instances[i].T_cam_obj.matrix(), s.instances[i].T_cam_obj.matrix());
    EXPECT_EQ(r.instances[i].T_world_obj.matrix(), s.instances[i].T_world_obj.matrix());
    EXPECT_EQ(r.instances[i].visible_pixels, s.instances[i].visible_pixels);
    EXPECT_EQ(r.instances[i].alone_pixels, s.instances[i].alone_pixels);
    EXPECT_DOUBLE_EQ(r.instances[i].visible_fraction, s.instances[i].visible_fraction);
  }
  ASSERT_TRUE(r.cloud);
  EXPECT_TRUE(r.cloud->empty());
  std::filesystem::remove(path);
}

TEST_F(Synth, TruthJsonErrorsNameTheFile) {
  const auto dir = std::filesystem::path(testing::TempDir());
  const auto expectThrow = [](const std::filesystem::path& p) {
    try {
      binpick::readTruthJson(p);
      ADD_FAILURE() << "no exception for " << p;
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find(p.filename().string()), std::string::npos)
          << e.what();
    }
  };
  expectThrow(dir / "binpick_no_such_truth.json");
  const auto bad = dir / "binpick_bad_truth.json";
  std::ofstream(bad) << "{ not json";
  expectThrow(bad);
  std::ofstream(bad) << R"({"intrinsics":{"fx":1,"fy":1,"cx":0,"cy":0,"width":2,"height":2},
                          "T_cam_world":[1,0,0,0, 0,1,0,0, 0,0,1,0], "instances":[]})";
  expectThrow(bad);  // 12 numbers, not 16
  std::ofstream(bad) << R"({"intrinsics":{"fx":1}})";
  expectThrow(bad);
  std::filesystem::remove(bad);
}

// Its speed is the benchmark synth/bin12_1920x1200 (bench/RESULTS.md), not a test.
TEST_F(Synth, FullResolutionRenderShowsEveryPart) {
  for (const Mesh* part : {&bracket(), &bushing()}) {
    SynthConfig cfg;
    cfg.count = 12;
    cfg.seed = 6;
    const auto poses = binpick::dropParts(*part, cfg);
    const SynthScene s = binpick::renderScene(*part, poses, cfg);
    EXPECT_EQ(s.cloud->width, 1920u);
    EXPECT_EQ(s.cloud->height, 1200u);
    int visible = 0;
    for (const auto& inst : s.instances) visible += inst.visible_pixels > 0;
    EXPECT_EQ(visible, 12);
  }
}

}  // namespace
