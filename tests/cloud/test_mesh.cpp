/// \file test_mesh.cpp
/// Mesh loading, writing, area and surface sampling against the analytic shapes written by
/// scripts/make_meshes.py (dimensions repeated below; see tests/data/README.md).

#include "cloud/mesh.hpp"
#include "support/mesh_checks.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <string>

#ifndef BINPICK_TEST_DATA_DIR
#error "BINPICK_TEST_DATA_DIR must be defined as the absolute path of tests/data"
#endif

namespace {

using binpick::Mesh;
using binpick::testing::volumeCentroid;

// Same numbers as scripts/make_meshes.py.
constexpr double kL = 60.0, kS = 40.0, kW = 30.0, kT = 8.0;  // bracket
constexpr double kFlangeR = 25.0, kFlangeH = 8.0, kBodyR = 15.0, kBodyH = 30.0, kBoreR = 8.0;
constexpr int kSegments = 64;
const double kPi = std::acos(-1.0);

std::string dataFile(const std::string& name) {
  return std::string(BINPICK_TEST_DATA_DIR) + "/" + name;
}

std::filesystem::path tempFile(const std::string& name) {
  return std::filesystem::path(testing::TempDir()) / ("binpick_test_mesh_" + name);
}

// L profile: horizontal arm L x T plus the vertical arm T x (S - T) above it.
double bracketProfileArea() { return kL * kT + kT * (kS - kT); }
double bracketArea() { return 2.0 * bracketProfileArea() + kW * 2.0 * (kL + kS); }
Eigen::Vector3d bracketCentroidInModelFrame() {
  const double a1 = kL * kT, a2 = kT * (kS - kT);
  return {(a1 * kL / 2 + a2 * kT / 2) / (a1 + a2), kW / 2,
          (a1 * kT / 2 + a2 * (kT + (kS - kT) / 2)) / (a1 + a2)};
}

// Bushing built from 64-gons: a lateral face of radius r, height h has area N * 2 r sin(pi/N) h;
// an annulus r1..r2 has area N/2 sin(2 pi/N) (r2^2 - r1^2).
double bushingArea() {
  const double side = kSegments * 2.0 * std::sin(kPi / kSegments);
  const double ring = kSegments / 2.0 * std::sin(2.0 * kPi / kSegments);
  return side * (kBoreR * (kFlangeH + kBodyH) + kFlangeR * kFlangeH + kBodyR * kBodyH) +
         ring * ((kFlangeR * kFlangeR - kBoreR * kBoreR) +   // bottom
                 (kFlangeR * kFlangeR - kBodyR * kBodyR) +   // flange top
                 (kBodyR * kBodyR - kBoreR * kBoreR));       // body top
}

/// Closed and consistently wound: every directed edge has exactly one reverse partner.
void expectWatertight(const Mesh& m) {
  EXPECT_EQ(binpick::testing::unpairedEdges(m), 0) << "edges without exactly one opposite partner";
}

TEST(Mesh, BracketLoadsWithExpectedBoundsAreaAndCentroid) {
  const Mesh m = binpick::loadMesh(dataFile("bracket.stl"));
  EXPECT_EQ(m.triangles.size(), 20u);
  const Eigen::AlignedBox3f box = binpick::meshBounds(m);
  const Eigen::Vector3d c = bracketCentroidInModelFrame();
  EXPECT_NEAR(box.min().x(), -c.x(), 1e-3);
  EXPECT_NEAR(box.min().y(), -c.y(), 1e-3);
  EXPECT_NEAR(box.min().z(), -c.z(), 1e-3);
  EXPECT_NEAR(box.max().x(), kL - c.x(), 1e-3);
  EXPECT_NEAR(box.max().y(), kW - c.y(), 1e-3);
  EXPECT_NEAR(box.max().z(), kS - c.z(), 1e-3);
  EXPECT_NEAR(binpick::meshArea(m), bracketArea(), 1e-2);  // 7472 mm^2
  const auto [vol, centroid] = volumeCentroid(m);
  EXPECT_NEAR(vol, bracketProfileArea() * kW, 0.1);  // positive: outward normals
  EXPECT_LT(centroid.norm(), 1e-3);
  expectWatertight(m);
}

TEST(Mesh, BushingLoadsWithExpectedBoundsAreaAndCentroid) {
  const Mesh m = binpick::loadMesh(dataFile("bushing.stl"));
  EXPECT_EQ(m.triangles.size(), static_cast<std::size_t>(kSegments * 6 * 2));
  const Eigen::AlignedBox3f box = binpick::meshBounds(m);
  EXPECT_NEAR(box.min().x(), -kFlangeR, 1e-3);
  EXPECT_NEAR(box.max().x(), kFlangeR, 1e-3);
  EXPECT_NEAR(box.min().y(), -kFlangeR, 1e-3);
  EXPECT_NEAR(box.max().y(), kFlangeR, 1e-3);
  EXPECT_NEAR(box.sizes().z(), kFlangeH + kBodyH, 1e-3);
  EXPECT_NEAR(binpick::meshArea(m), bushingArea(), 0.05);
  // Analytic area of the ideal round part differs by < 0.2 % for 64 segments.
  const double round = 2 * kPi * (kBoreR * (kFlangeH + kBodyH) + kFlangeR * kFlangeH +
                                  kBodyR * kBodyH) +
                       kPi * (2 * kFlangeR * kFlangeR - 2 * kBoreR * kBoreR);
  EXPECT_NEAR(binpick::meshArea(m) / round, 1.0, 2e-3);
  const auto [vol, centroid] = volumeCentroid(m);
  EXPECT_GT(vol, 0.0);
  EXPECT_LT(centroid.norm(), 1e-3);
  expectWatertight(m);
}

TEST(Mesh, SamplingIsAreaWeighted) {
  const Mesh m = binpick::loadMesh(dataFile("bracket.stl"));
  const std::size_t n = 40000;
  const auto s = binpick::sampleSurface(m, n, 7);
  ASSERT_EQ(s.points->size(), n);
  ASSERT_EQ(s.normals->size(), n);
  // The part of the horizontal arm beyond the vertical arm (model x > T): its two caps, top,
  // bottom and end face.
  const double armArea = 2 * (kL - kT) * kT + 2 * (kL - kT) * kW + kT * kW;
  const double cx = bracketCentroidInModelFrame().x();
  std::size_t inArm = 0, facingUp = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if ((*s.points)[i].x > kT - cx + 1e-4) ++inArm;
    if ((*s.normals)[i].normal_z > 0.99f) ++facingUp;
  }
  EXPECT_NEAR(static_cast<double>(inArm) / n, armArea / bracketArea(), 0.01);
  // Faces with normal +z: top of the long arm ((L-T) x W) and top of the short arm (T x W).
  EXPECT_NEAR(static_cast<double>(facingUp) / n, kL * kW / bracketArea(), 0.01);
}

TEST(Mesh, SamplesLieOnSurfaceWithOutwardNormals) {
  for (const char* name : {"bracket.stl", "bushing.stl"}) {
    const Mesh m = binpick::loadMesh(dataFile(name));
    const auto s = binpick::sampleSurface(m, 400, 3);
    int wrong = 0;
    for (std::size_t i = 0; i < s.points->size(); ++i) {
      const Eigen::Vector3d p = (*s.points)[i].getVector3fMap().cast<double>();
      const Eigen::Vector3d nrm = (*s.normals)[i].getNormalVector3fMap().cast<double>();
      EXPECT_NEAR(nrm.norm(), 1.0, 1e-5);
      if (insideMesh(m, p + 0.05 * nrm) || !insideMesh(m, p - 0.05 * nrm)) ++wrong;
    }
    EXPECT_EQ(wrong, 0) << name;
  }
}

TEST(Mesh, SamplingIsDeterministicForSeed) {
  const Mesh m = binpick::loadMesh(dataFile("bushing.stl"));
  const auto a = binpick::sampleSurface(m, 1000, 42);
  const auto b = binpick::sampleSurface(m, 1000, 42);
  const auto c = binpick::sampleSurface(m, 1000, 43);
  int differ = 0;
  for (std::size_t i = 0; i < 1000; ++i) {
    ASSERT_EQ((*a.points)[i].getVector3fMap(), (*b.points)[i].getVector3fMap());
    ASSERT_EQ((*a.normals)[i].getNormalVector3fMap(), (*b.normals)[i].getNormalVector3fMap());
    if ((*a.points)[i].getVector3fMap() != (*c.points)[i].getVector3fMap()) ++differ;
  }
  EXPECT_GT(differ, 990);
  EXPECT_EQ(binpick::sampleSurface(m, 0, 1).points->size(), 0u);
}

TEST(Mesh, StlRoundTripAndScale) {
  const Mesh m = binpick::loadMesh(dataFile("bracket.stl"));
  // Write the part in metres, read it back with scale 1000.
  Mesh metres = m;
  for (auto& v : metres.vertices) v /= 1000.0f;
  const auto path = tempFile("metres.stl");
  binpick::saveMeshStl(metres, path);
  const Mesh back = binpick::loadMesh(path, 1000.0);
  EXPECT_EQ(back.triangles.size(), m.triangles.size());
  EXPECT_NEAR(binpick::meshArea(back), binpick::meshArea(m), 1e-2);
  EXPECT_TRUE(binpick::meshBounds(back).min().isApprox(binpick::meshBounds(m).min(), 1e-5f));
  EXPECT_TRUE(binpick::meshBounds(back).max().isApprox(binpick::meshBounds(m).max(), 1e-5f));
  std::filesystem::remove(path);
}

TEST(Mesh, PlyQuadIsFanTriangulated) {
  const auto path = tempFile("quad.ply");
  {
    std::ofstream f(path);
    f << "ply\nformat ascii 1.0\nelement vertex 5\nproperty float x\nproperty float y\n"
         "property float z\nelement face 1\nproperty list uchar int vertex_indices\n"
         "end_header\n0 0 0\n10 0 0\n10 5 0\n5 8 0\n0 5 0\n5 0 1 2 3 4\n";
  }
  const Mesh m = binpick::loadMesh(path);
  ASSERT_EQ(m.triangles.size(), 3u);
  EXPECT_NEAR(binpick::meshArea(m), 50.0 + 0.5 * 10 * 3, 1e-4);  // rectangle + roof
  // Fan keeps the polygon's counter-clockwise winding: every normal is +z.
  for (const auto& t : m.triangles) {
    const Eigen::Vector3f n =
        (m.vertices[t[1]] - m.vertices[t[0]]).cross(m.vertices[t[2]] - m.vertices[t[0]]);
    EXPECT_GT(n.z(), 0.0f);
  }
  std::filesystem::remove(path);
}

TEST(Mesh, AsciiStlLoads) {
  const auto path = tempFile("tetra.stl");
  {
    // Unit right tetrahedron, outward winding.
    std::ofstream f(path);
    const char* facets[4][3] = {{"0 0 0", "0 1 0", "1 0 0"},
                                {"0 0 0", "1 0 0", "0 0 1"},
                                {"0 0 0", "0 0 1", "0 1 0"},
                                {"1 0 0", "0 1 0", "0 0 1"}};
    f << "solid tetra\n";
    for (const auto& t : facets) {
      f << " facet normal 0 0 0\n  outer loop\n";
      for (const char* v : t) f << "   vertex " << v << "\n";
      f << "  endloop\n endfacet\n";
    }
    f << "endsolid tetra\n";
  }
  const Mesh m = binpick::loadMesh(path, 10.0);
  ASSERT_EQ(m.triangles.size(), 4u);
  EXPECT_NEAR(binpick::meshArea(m), 100.0 * (1.5 + std::sqrt(3.0) / 2), 1e-3);
  EXPECT_NEAR(volumeCentroid(m).first, 1000.0 / 6, 1e-3);
  std::filesystem::remove(path);
}

void expectThrowMentioning(const std::filesystem::path& path, const std::string& what) {
  try {
    binpick::loadMesh(path);
    ADD_FAILURE() << "no exception for " << path;
  } catch (const std::runtime_error& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find(path.filename().string()), std::string::npos) << msg;
    EXPECT_NE(msg.find(what), std::string::npos) << msg;
  }
}

TEST(Mesh, BadFilesThrowNamingTheFile) {
  expectThrowMentioning(tempFile("does_not_exist.stl"), "does not exist");

  const auto empty = tempFile("empty.stl");
  std::ofstream(empty).close();
  expectThrowMentioning(empty, "empty");

  const auto noTriangles = tempFile("no_triangles.stl");
  binpick::saveMeshStl(Mesh{}, noTriangles);
  EXPECT_THROW(binpick::loadMesh(noTriangles), std::runtime_error);

  const auto garbage = tempFile("garbage.ply");
  std::ofstream(garbage) << "this is not a mesh\n";
  EXPECT_THROW(binpick::loadMesh(garbage), std::runtime_error);

  Mesh nan;
  nan.vertices = {{0, 0, 0}, {1, 0, 0}, {0, std::nanf(""), 0}};
  nan.triangles = {{0, 1, 2}};
  const auto nanPath = tempFile("nan.stl");
  binpick::saveMeshStl(nan, nanPath);
  expectThrowMentioning(nanPath, "not finite");

  for (const auto& p : {empty, noTriangles, garbage, nanPath}) std::filesystem::remove(p);
}

}  // namespace
