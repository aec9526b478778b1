/// \file test_parts.cpp
/// The part library in tests/data/parts/ (written by scripts/make_parts.py) against its
/// manifest parts.yaml: every part is closed, wound outward, centred on its volume centroid and
/// of the listed size, and exactly the listed rotation group maps its vertices onto themselves
/// (the generators do; finer turns and the 2-fold turns listed as absent do not).

#include <gtest/gtest.h>
#include <pcl/kdtree/kdtree_flann.h>
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

#include "cloud/mesh.hpp"
#include "support/mesh_checks.hpp"

#ifndef BINPICK_TEST_DATA_DIR
#error "BINPICK_TEST_DATA_DIR must be defined as the absolute path of tests/data"
#endif

namespace {

using binpick::Mesh;
constexpr double kPi = 3.14159265358979323846;

std::filesystem::path partsDir() { return std::filesystem::path(BINPICK_TEST_DATA_DIR) / "parts"; }

/// One manifest entry (see the comment at the top of parts.yaml).
struct Part {
  std::string name, file, kind;
  Eigen::Vector3d size;  ///< extents along `axes`, largest first (mm)
  Eigen::Matrix3d axes;  ///< rows: the part's own axes in the file frame
  Eigen::Vector3d axis;  ///< main symmetry axis, zero when none
  int order = 1;         ///< 0 continuous, N >= 1 N-fold
  bool flip = false;     ///< also 2-fold turns perpendicular to `axis`
  Eigen::Vector3d flip_axis = Eigen::Vector3d::Zero();
  int segments = 0;  ///< continuous parts: the polygon's segments
};

Eigen::Vector3d vec3(const YAML::Node& n, const std::string& where) {
  if (!n.IsSequence() || n.size() != 3) throw std::runtime_error(where + ": not [x, y, z]");
  return {n[0].as<double>(), n[1].as<double>(), n[2].as<double>()};
}

YAML::Node need(const YAML::Node& n, const char* key, const std::string& where) {
  const YAML::Node v = n[key];
  if (!v) throw std::runtime_error("parts.yaml: " + where + ": no key '" + key + "'");
  return v;
}

void onlyKeys(const YAML::Node& n, const std::set<std::string>& known, const std::string& where) {
  for (const auto& kv : n) {
    const auto key = kv.first.as<std::string>();
    if (!known.count(key))
      throw std::runtime_error("parts.yaml: " + where + ": unknown key " + key);
  }
}

std::vector<Part> loadManifest() {
  const YAML::Node root = YAML::LoadFile((partsDir() / "parts.yaml").string());
  std::vector<Part> parts;
  for (const auto& e : need(root, "parts", "top level")) {
    Part p;
    p.name = need(e, "name", "entry " + std::to_string(parts.size())).as<std::string>();
    const std::string& w = p.name;
    onlyKeys(e, {"name", "file", "size_mm", "axes", "symmetry", "kind"}, w);
    p.file = need(e, "file", w).as<std::string>();
    p.kind = need(e, "kind", w).as<std::string>();
    p.size = vec3(need(e, "size_mm", w), w + ".size_mm");
    const YAML::Node axes = need(e, "axes", w);
    if (!axes.IsSequence() || axes.size() != 3) throw std::runtime_error(w + ".axes: not 3 rows");
    for (int i = 0; i < 3; ++i) p.axes.row(i) = vec3(axes[i], w + ".axes").transpose();
    const YAML::Node s = need(e, "symmetry", w);
    onlyKeys(s, {"axis", "order", "flip", "flip_axis", "segments"}, w + ".symmetry");
    p.axis = vec3(need(s, "axis", w), w + ".symmetry.axis");
    p.order = need(s, "order", w).as<int>();
    p.flip = need(s, "flip", w).as<bool>();
    if (p.flip) p.flip_axis = vec3(need(s, "flip_axis", w), w + ".symmetry.flip_axis");
    if (p.order == 0) p.segments = need(s, "segments", w).as<int>();
    parts.push_back(p);
  }
  return parts;
}

/// The mesh's vertices in a kd-tree: how far does a rotation move them off the vertex set?
class VertexSet {
 public:
  explicit VertexSet(const Mesh& m) : cloud_(new pcl::PointCloud<pcl::PointXYZ>) {
    for (const auto& v : m.vertices) cloud_->push_back(pcl::PointXYZ(v.x(), v.y(), v.z()));
    tree_.setInputCloud(cloud_);
  }

  /// Distance from the rotated vertex to the nearest vertex.
  double miss(const Eigen::Matrix3d& r, const pcl::PointXYZ& v) const {
    const Eigen::Vector3f q = (r * v.getVector3fMap().cast<double>()).cast<float>();
    std::vector<int> idx(1);
    std::vector<float> d2(1);
    tree_.nearestKSearch(pcl::PointXYZ(q.x(), q.y(), q.z()), 1, idx, d2);
    return std::sqrt(static_cast<double>(d2[0]));
  }

  /// Largest miss over all vertices.
  double worstMiss(const Eigen::Matrix3d& r) const {
    double worst = 0;
    for (const auto& v : *cloud_) worst = std::max(worst, miss(r, v));
    return worst;
  }

  /// Some vertex lands farther than `tol` from every vertex.
  bool movesOff(const Eigen::Matrix3d& r, double tol) const {
    return std::any_of(cloud_->begin(), cloud_->end(),
                       [&](const pcl::PointXYZ& v) { return miss(r, v) > tol; });
  }

 private:
  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud_;
  pcl::KdTreeFLANN<pcl::PointXYZ> tree_;
};

Eigen::Matrix3d turn(const Eigen::Vector3d& axis, double angle) {
  return Eigen::AngleAxisd(angle, axis.normalized()).toRotationMatrix();
}

constexpr double kOn = 1e-3;   // a symmetry maps every vertex this close to a vertex (mm)
constexpr double kOff = 1e-2;  // a non-symmetry moves some vertex farther than this

TEST(Parts, ManifestListsTheWholeLibrary) {
  const auto parts = loadManifest();
  EXPECT_GE(parts.size(), 12u);
  std::set<std::string> names;
  int offZ = 0, offEveryAxis = 0;
  std::uintmax_t total = 0;
  for (const auto& p : parts) {
    SCOPED_TRACE(p.name);
    EXPECT_TRUE(names.insert(p.name).second) << "listed twice";
    ASSERT_TRUE(std::filesystem::is_regular_file(partsDir() / p.file));
    const auto bytes = std::filesystem::file_size(partsDir() / p.file);
    EXPECT_LT(bytes, 1u << 20);
    total += bytes;
    EXPECT_TRUE(p.axes.isUnitary(1e-6)) << p.axes;
    EXPECT_GT(p.axes.determinant(), 0.0);
    EXPECT_GE(p.size.maxCoeff(), 20.0);
    EXPECT_LE(p.size.maxCoeff(), 250.0);
    EXPECT_TRUE(std::is_sorted(p.size.data(), p.size.data() + 3, std::greater<>()));
    if (p.order == 1) {
      EXPECT_EQ(p.axis.norm(), 0.0);
      EXPECT_FALSE(p.flip);
      EXPECT_TRUE(p.kind == "near" || p.kind == "none") << p.kind;
      continue;
    }
    EXPECT_NEAR(p.axis.norm(), 1.0, 1e-6);
    EXPECT_EQ(p.kind, p.order == 0 ? "continuous" : "discrete");
    if (p.order == 0) {
      EXPECT_GE(p.segments, 48);
    }
    if (p.flip) {
      EXPECT_NEAR(p.flip_axis.norm(), 1.0, 1e-6);
      EXPECT_NEAR(p.flip_axis.dot(p.axis), 0.0, 1e-6);
    }
    // The main axis is one of the part's own axes, so its extent is one of size_mm.
    EXPECT_NEAR((p.axes * p.axis).cwiseAbs().maxCoeff(), 1.0, 1e-6);
    if (std::abs(p.axis.z()) < 0.999) ++offZ;
    if (p.axis.cwiseAbs().maxCoeff() < 0.999) ++offEveryAxis;
  }
  EXPECT_LT(total, 6u << 20);
  EXPECT_GE(offZ, 3) << "symmetric parts whose axis is not the file's z";
  EXPECT_GE(offEveryAxis, 1) << "symmetric parts whose axis is no coordinate axis";
  for (const char* required :
       {"ring", "stepped_shaft", "pipe", "hex_nut", "flange4", "gear", "square_plate",
        "plate_offset_hole", "washer", "rod", "u_channel", "t_fitting", "cover"}) {
    EXPECT_TRUE(names.count(required)) << required;
  }
}

TEST(Parts, EveryPartIsClosedOutwardAndCentred) {
  for (const auto& p : loadManifest()) {
    SCOPED_TRACE(p.name);
    const Mesh m = binpick::loadMesh(partsDir() / p.file);
    EXPECT_LT(m.triangles.size(), 20000u);
    EXPECT_EQ(binpick::testing::unpairedEdges(m), 0)
        << "edges without exactly one opposite partner";
    const auto [vol, centroid] = binpick::testing::volumeCentroid(m);
    EXPECT_GT(vol, 0.0) << "inward normals";
    EXPECT_LT(centroid.norm(), 0.01) << centroid.transpose();
  }
}

TEST(Parts, SurfaceSamplesHaveOutwardNormals) {
  // A flipped or doubled face, or a face that cuts into the part, puts a sample's outside
  // inside the mesh (ray parity) or its inside outside.
  for (const auto& p : loadManifest()) {
    SCOPED_TRACE(p.name);
    const Mesh m = binpick::loadMesh(partsDir() / p.file);
    const auto s = binpick::sampleSurface(m, 300, 11);
    int wrong = 0;
    for (std::size_t i = 0; i < s.points->size(); ++i) {
      const Eigen::Vector3d x = (*s.points)[i].getVector3fMap().cast<double>();
      const Eigen::Vector3d n = (*s.normals)[i].getNormalVector3fMap().cast<double>();
      if (binpick::insideMesh(m, x + 0.05 * n) || !binpick::insideMesh(m, x - 0.05 * n)) ++wrong;
    }
    EXPECT_EQ(wrong, 0);
  }
}

TEST(Parts, ExtentsAlongTheirAxesAreTheListedSize) {
  for (const auto& p : loadManifest()) {
    SCOPED_TRACE(p.name);
    const Mesh m = binpick::loadMesh(partsDir() / p.file);
    Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e30), hi = -lo;
    for (const auto& v : m.vertices) {
      const Eigen::Vector3d q = p.axes * v.cast<double>();
      lo = lo.cwiseMin(q);
      hi = hi.cwiseMax(q);
    }
    Eigen::Vector3d ext = hi - lo;
    std::sort(ext.data(), ext.data() + 3, std::greater<>());
    for (int i = 0; i < 3; ++i) EXPECT_NEAR(ext[i], p.size[i], 0.5) << i;
  }
}

TEST(Parts, ListedSymmetriesMapTheMeshOntoItself) {
  int checked = 0;
  for (const auto& p : loadManifest()) {
    SCOPED_TRACE(p.name);
    if (p.order == 1) continue;
    const VertexSet vs(binpick::loadMesh(partsDir() / p.file));
    const double step = 2 * kPi / (p.order == 0 ? p.segments : p.order);
    EXPECT_LT(vs.worstMiss(turn(p.axis, step)), kOn) << "turn by " << step * 180 / kPi << " deg";
    if (p.flip) {
      EXPECT_LT(vs.worstMiss(turn(p.flip_axis, kPi)), kOn) << "flip";
    }
    ++checked;
  }
  EXPECT_GE(checked, 10);
}

TEST(Parts, SymmetryGroupsAreNoLargerThanListed) {
  for (const auto& p : loadManifest()) {
    SCOPED_TRACE(p.name);
    const VertexSet vs(binpick::loadMesh(partsDir() / p.file));
    // Finer turns about the main axis (or, for a part without one, about its own axes).
    std::vector<Eigen::Vector3d> axes;
    if (p.order >= 2) axes.push_back(p.axis);
    if (p.order == 1) {
      for (int i = 0; i < 3; ++i) axes.push_back(p.axes.row(i).transpose());
    }
    const int base = std::max(p.order, 1);
    for (const auto& a : axes) {
      for (int k = 2; k <= 5; ++k) {
        EXPECT_TRUE(vs.movesOff(turn(a, 2 * kPi / (base * k)), kOff))
            << base * k << "-fold about " << a.transpose();
      }
    }
    // No 2-fold turn perpendicular to the axis when flip is false (every 2.5 deg).
    if (p.order != 1 && !p.flip) {
      const Eigen::Vector3d u = p.axis.unitOrthogonal(), w = p.axis.cross(u);
      for (int i = 0; i < 72; ++i) {
        const double t = kPi * i / 72;
        const Eigen::Vector3d d = std::cos(t) * u + std::sin(t) * w;
        EXPECT_TRUE(vs.movesOff(turn(d, kPi), kOff)) << "2-fold about " << d.transpose();
      }
    }
  }
}

}  // namespace
