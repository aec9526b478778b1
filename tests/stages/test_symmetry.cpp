/// \file test_symmetry.cpp
/// The symmetry group of a mesh (stages/symmetry.hpp): found for prisms whose group is known by
/// construction (and turned arbitrarily in the file), for the test parts, and for every part of
/// the library against its manifest; pose errors modulo the group; the representative pose.

#include <gtest/gtest.h>

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <filesystem>
#include <map>
#include <random>

#include "cloud/mesh.hpp"
#include "stages/symmetry.hpp"

namespace {

using binpick::Mesh;
using binpick::SymmetryGroup;
constexpr double kPi = 3.14159265358979323846;

/// A prism: the polygon (x, y, counter-clockwise) extruded from z = -h/2 to h/2, closed.
Mesh prism(const std::vector<Eigen::Vector2f>& poly, float h) {
  Mesh m;
  const int n = static_cast<int>(poly.size());
  for (const auto& p : poly) m.vertices.emplace_back(p.x(), p.y(), -h / 2);
  for (const auto& p : poly) m.vertices.emplace_back(p.x(), p.y(), h / 2);
  m.vertices.emplace_back(0, 0, -h / 2);  // 2n: bottom centre
  m.vertices.emplace_back(0, 0, h / 2);   // 2n + 1: top centre
  for (int i = 0; i < n; ++i) {
    const int j = (i + 1) % n;
    m.triangles.emplace_back(i, j, n + j);
    m.triangles.emplace_back(i, n + j, n + i);
    m.triangles.emplace_back(2 * n, j, i);
    m.triangles.emplace_back(2 * n + 1, n + i, n + j);
  }
  return m;
}

std::vector<Eigen::Vector2f> regular(int n, float r, float phase = 0) {
  std::vector<Eigen::Vector2f> p;
  for (int i = 0; i < n; ++i) {
    const double a = phase + 2 * kPi * i / n;
    p.emplace_back(static_cast<float>(r * std::cos(a)), static_cast<float>(r * std::sin(a)));
  }
  return p;
}

Mesh transformed(Mesh m, const Eigen::Isometry3d& T) {
  for (auto& v : m.vertices) v = (T * v.cast<double>()).cast<float>();
  return m;
}

Eigen::Isometry3d turned() {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = (Eigen::AngleAxisd(0.52, Eigen::Vector3d::UnitX()) *
                Eigen::AngleAxisd(0.35, Eigen::Vector3d::UnitY()))
                   .toRotationMatrix();
  T.translation() = Eigen::Vector3d(3, -7, 11);
  return T;
}

double axisAngle(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::acos(std::min(1.0, std::abs(a.normalized().dot(b.normalized()))));
}

Eigen::Isometry3d randomPose(std::mt19937& rng) {
  std::uniform_real_distribution<double> u(-1, 1);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::Quaterniond(u(rng), u(rng), u(rng), u(rng)).normalized().toRotationMatrix();
  T.translation() = Eigen::Vector3d(u(rng), u(rng), u(rng) + 3) * 100;
  return T;
}

}  // namespace

TEST(Symmetry, SurfaceMomentsMatchASample) {
  const Mesh m = transformed(prism(regular(5, 30), 12), turned());
  const auto [c, C] = binpick::surfaceMoments(m);
  const auto s = binpick::sampleSurface(m, 200000, 3);
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& p : *s.points) mean += p.getVector3fMap().cast<double>();
  mean /= static_cast<double>(s.points->size());
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const auto& p : *s.points) {
    const Eigen::Vector3d d = p.getVector3fMap().cast<double>() - mean;
    cov += d * d.transpose();
  }
  cov /= static_cast<double>(s.points->size());
  EXPECT_LT((c - mean).norm(), 0.1);
  EXPECT_LT((C - cov).norm() / C.norm(), 0.01);
}

TEST(Symmetry, PrismsOfKnownGroup) {
  struct Case {
    const char* name;
    Mesh mesh;
    int order;
    bool flip;
  };
  const std::vector<Case> cases = {
      {"hexagonal prism (D6)", prism(regular(6, 17), 16), 6, true},
      {"square plate (D4)", prism(regular(4, 40, kPi / 4), 6), 4, true},
      {"box 60x30x10 (D2)", prism({{-30, -15}, {30, -15}, {30, 15}, {-30, 15}}, 10), 2, true},
      {"triangular prism (D3)", prism(regular(3, 25), 40), 3, true},
      {"72-gon disc (continuous, D)", prism(regular(72, 30), 8), 0, true},
      // An L profile extruded: a mirror plane only, which is no rotation.
      {"L prism (none)", prism({{0, 0}, {60, 0}, {60, 8}, {8, 8}, {8, 40}, {0, 40}}, 30), 1, false},
  };
  for (const auto& k : cases) {
    SCOPED_TRACE(k.name);
    for (bool turn : {false, true}) {
      const Eigen::Isometry3d T = turn ? turned() : Eigen::Isometry3d::Identity();
      const auto found = binpick::findSymmetry(transformed(k.mesh, T));
      EXPECT_EQ(found.group.order, k.order) << found.note;
      EXPECT_EQ(found.group.flip, k.flip) << found.note;
      if (k.order >= 3 || k.order == 0) {
        // The main axis is the prism's z axis, turned with it.
        EXPECT_LT(axisAngle(found.group.axis, T.linear().col(2)), 1e-3) << found.note;
      }
    }
  }
}

TEST(Symmetry, FlangedBushingIsContinuousWithoutFlip) {
  const Mesh m = binpick::loadMesh(std::string(BINPICK_TEST_DATA_DIR) + "/bushing.stl");
  const auto found = binpick::findSymmetry(m);
  EXPECT_EQ(found.group.order, 0) << found.note;
  EXPECT_FALSE(found.group.flip) << found.note;
  EXPECT_LT(axisAngle(found.group.axis, Eigen::Vector3d::UnitZ()), 1e-3);
}

TEST(Symmetry, BracketHasNone) {
  const Mesh m = binpick::loadMesh(std::string(BINPICK_TEST_DATA_DIR) + "/bracket.stl");
  EXPECT_TRUE(binpick::findSymmetry(m).group.trivial());
}

TEST(Symmetry, PoseErrorIsModuloTheGroup) {
  SymmetryGroup d6;
  d6.order = 6;
  d6.flip = true;
  d6.center = Eigen::Vector3d(1, 2, 3);
  std::mt19937 rng(5);
  for (int i = 0; i < 20; ++i) {
    const Eigen::Isometry3d T = randomPose(rng);
    for (const auto& e : d6.elements()) {
      const auto [t, r] = binpick::poseError(d6, T, T * e);
      EXPECT_LT(t, 1e-9);
      EXPECT_LT(r, 1e-6);
    }
    // A 30 degree turn about the axis is as far as a D6 pose can be off about it.
    Eigen::Isometry3d g = Eigen::Isometry3d::Identity();
    g.linear() = Eigen::AngleAxisd(kPi / 6, d6.axis).toRotationMatrix();
    g.translation() = d6.center - g.linear() * d6.center;
    EXPECT_NEAR(binpick::poseError(d6, T, T * g).second, kPi / 6, 1e-6);
    // Without the group the same poses are far apart.
    EXPECT_GT(binpick::poseError(SymmetryGroup{}, T, T * d6.elements()[1]).second, 0.5);
  }
  SymmetryGroup cinf;
  cinf.order = 0;
  const Eigen::Isometry3d T = randomPose(rng);
  Eigen::Isometry3d spin = Eigen::Isometry3d::Identity();
  spin.linear() = Eigen::AngleAxisd(1.234, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  EXPECT_LT(binpick::poseError(cinf, T, T * spin).second, 1e-7);
  Eigen::Isometry3d over = Eigen::Isometry3d::Identity();
  over.linear() = Eigen::AngleAxisd(kPi, Eigen::Vector3d::UnitX()).toRotationMatrix();
  EXPECT_NEAR(binpick::poseError(cinf, T, T * over).second, kPi, 1e-7);
  cinf.flip = true;
  EXPECT_LT(binpick::poseError(cinf, T, T * over).second, 1e-7);
}

TEST(Symmetry, RepresentativeIsOneOfTheClassAndTheSameForAll) {
  std::mt19937 rng(9);
  SymmetryGroup groups[3];
  groups[0].order = 4;
  groups[0].flip = true;
  groups[1].order = 0;
  groups[1].flip = true;
  groups[1].axis = Eigen::Vector3d(1, 1, 0).normalized();
  groups[1].flip_axis = Eigen::Vector3d(0, 0, 1);
  groups[2].order = 0;
  groups[2].center = Eigen::Vector3d(0, 0, 5);
  for (const auto& g : groups) {
    SCOPED_TRACE(g.name());
    for (int i = 0; i < 10; ++i) {
      const Eigen::Isometry3d T = randomPose(rng);
      const Eigen::Isometry3d rep = binpick::nearestEquivalent(g, T);
      const auto [t, r] = binpick::poseError(g, rep, T);
      EXPECT_LT(t, 1e-9);
      EXPECT_LT(r, 1e-6);
      // It turns least from the camera's axes of all the class, and every member gives it.
      for (const auto& e : g.elements(72)) {
        EXPECT_GE(rep.linear().trace(), (T * e).linear().trace() - 1e-9);
        EXPECT_TRUE(binpick::nearestEquivalent(g, T * e).isApprox(rep, 1e-6));
      }
    }
  }
}

TEST(Symmetry, KeysRoundTripAndRefuseNonsense) {
  SymmetryGroup g;
  g.order = 6;
  g.flip = true;
  g.axis = Eigen::Vector3d(0, 1, 1).normalized();
  g.flip_axis = Eigen::Vector3d(1, 0, 0);
  const SymmetryGroup back = binpick::symmetryFromKeys(binpick::keysFromSymmetry(g));
  EXPECT_TRUE(back.axis.isApprox(g.axis));
  EXPECT_EQ(back.order, 6);
  binpick::SymmetryKeys bad;
  bad.axis = Eigen::Vector3d::Zero();
  EXPECT_THROW(binpick::symmetryFromKeys(bad), std::invalid_argument);
  bad.axis = Eigen::Vector3d::UnitZ();
  bad.flip = true;
  bad.flip_axis = Eigen::Vector3d(0, 0, -1);
  EXPECT_THROW(binpick::symmetryFromKeys(bad), std::invalid_argument);
  EXPECT_THROW(binpick::findSymmetry(Mesh{}), std::invalid_argument);
}

// Every part of the library (tests/data/parts/parts.yaml): the group found is the one the
// manifest gives, per kind: continuous (ring, pipe, rod, washer, stepped shaft), discrete (hex
// nut, flange, gear, square plate, U-channel, T-fitting), near-symmetric and none.
TEST(Symmetry, EveryLibraryPartHasItsListedGroup) {
  const std::string dir = std::string(BINPICK_TEST_DATA_DIR) + "/parts/";
  const YAML::Node manifest = YAML::LoadFile(dir + "parts.yaml");
  std::map<std::string, int> kinds;
  for (const auto& p : manifest["parts"]) {
    const std::string name = p["name"].as<std::string>();
    SCOPED_TRACE(name);
    const auto s = p["symmetry"];
    const auto found = binpick::findSymmetry(binpick::loadMesh(dir + p["file"].as<std::string>()));
    const int order = s["order"].as<int>();
    const bool flip = s["flip"].as<bool>();
    EXPECT_EQ(found.group.order, order) << found.note;
    EXPECT_EQ(found.group.flip, flip) << found.note;
    if (!(order == 1 && !flip)) {
      const Eigen::Vector3d axis(s["axis"][0].as<double>(), s["axis"][1].as<double>(),
                                 s["axis"][2].as<double>());
      // Two-fold groups with a flip (D2) may name any of their three axes first.
      if (!(order == 2 && flip)) {
        EXPECT_LT(axisAngle(found.group.axis, axis), 1e-3) << found.note;
      }
    }
    ++kinds[p["kind"].as<std::string>()];
  }
  EXPECT_GE(kinds["continuous"], 3);
  EXPECT_GE(kinds["discrete"], 4);
  EXPECT_GE(kinds["near"], 1);
  EXPECT_GE(kinds["none"], 1);
}
