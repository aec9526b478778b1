/// \file test_cloud_formats.cpp
/// Any cloud a camera exports: a synthetic bracket scene written in every format loadCloud reads
/// (PCD ascii / binary / binary_compressed, PLY ascii / little / big endian with float or double
/// coordinates and extra fields, 16-bit depth images) loads to the same points; its unorganized
/// export is put back onto the camera grid pixel for pixel; a cloud no single camera can have
/// seen and bad files are refused, naming the file.

#include <gtest/gtest.h>
#include <pcl/io/pcd_io.h>
#include <pcl/io/ply_io.h>
#include <sys/wait.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "cell/camera.hpp"
#include "cloud/cloud_io.hpp"
#include "cloud/mesh.hpp"
#include "cloud/regrid.hpp"
#include "sim/synth.hpp"

namespace {

namespace fs = std::filesystem;
using namespace binpick;

std::string data(const std::string& name) {
  return std::string(BINPICK_TEST_DATA_DIR) + "/" + name;
}

fs::path tmp(const std::string& name) {
  return fs::path(::testing::TempDir()) / ("binpick_formats_" + name);
}

std::string messageOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

/// The bracket bin of `count` parts at 1920x1200 / downscale, with its intrinsics.
SynthScene scene(int count, int downscale) {
  SynthConfig c;
  c.count = count;
  c.seed = 3;
  c.downscale = downscale;
  return synthesizeScene(loadMesh(data("bracket.stl")), c);
}

/// The finite points of an organized cloud, in row order: an unorganized export.
Cloud unorganized(const Cloud& organized) {
  Cloud out;
  for (const auto& p : organized)
    if (pcl::isFinite(p)) out.push_back(p);
  out.width = static_cast<std::uint32_t>(out.size());
  out.height = 1;
  return out;
}

struct PlyOptions {
  std::string format = "ascii";  ///< ascii | binary_little_endian | binary_big_endian
  bool doubles = false;
  bool normals = false, colour = false, intensity = false, faces = false;
};

/// A PLY writer of its own (not PCL's), for every variant of the header.
void writePly(const fs::path& path, const Cloud& cloud, const PlyOptions& o) {
  std::ostringstream h;
  const char* t = o.doubles ? "double" : "float";
  h << "ply\nformat " << o.format << " 1.0\ncomment written by the test\nelement vertex "
    << cloud.size() << "\nproperty " << t << " x\nproperty " << t << " y\nproperty " << t << " z\n";
  if (o.normals) h << "property float nx\nproperty float ny\nproperty float nz\n";
  if (o.colour) h << "property uchar red\nproperty uchar green\nproperty uchar blue\n";
  if (o.intensity) h << "property float intensity\n";
  if (o.faces) h << "element face 2\nproperty list uchar int vertex_indices\n";
  h << "end_header\n";
  std::string body;
  const bool ascii = o.format == "ascii";
  const bool big = o.format == "binary_big_endian";
  const auto put = [&](const void* v, std::size_t n) {
    std::string b(static_cast<const char*>(v), n);
    if (big) std::reverse(b.begin(), b.end());  // the test machine is little endian
    body += b;
  };
  const auto value = [&](double v, bool wide) {
    if (ascii) {
      char buf[40];
      std::snprintf(buf, sizeof buf, "%.17g ", v);
      body += buf;
    } else if (wide) {
      put(&v, 8);
    } else {
      const float f = static_cast<float>(v);
      put(&f, 4);
    }
  };
  const auto byte = [&](unsigned char c) {
    if (ascii)
      body += std::to_string(c) + " ";
    else
      body += static_cast<char>(c);
  };
  const auto integer = [&](std::int32_t i) {
    if (ascii)
      body += std::to_string(i) + " ";
    else
      put(&i, 4);
  };
  for (const auto& p : cloud) {
    value(p.x, o.doubles);
    value(p.y, o.doubles);
    value(p.z, o.doubles);
    if (o.normals) {
      value(0, false);
      value(0, false);
      value(1, false);
    }
    if (o.colour) {
      byte(200);
      byte(100);
      byte(7);
    }
    if (o.intensity) value(0.5, false);
    if (ascii) body += "\n";
  }
  if (o.faces)
    for (int f = 0; f < 2; ++f) {
      byte(3);
      integer(0);
      integer(1);
      integer(2);
      if (ascii) body += "\n";
    }
  std::ofstream(path, std::ios::binary) << h.str() << body;
}

/// Same points in the same order (float rounding of the file's text or type allowed).
void expectSamePoints(const Cloud& a, const Cloud& b) {
  ASSERT_EQ(a.size(), b.size());
  std::size_t off = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    const bool fa = pcl::isFinite(a[i]), fb = pcl::isFinite(b[i]);
    if (fa != fb || (fa && (a[i].getVector3fMap() - b[i].getVector3fMap()).norm() > 1e-3f)) ++off;
  }
  EXPECT_EQ(off, 0u);
}

/// The regridded cloud holds every point of the organized one in the same pixel, and nothing
/// where the organized one has no point.
void expectSameGrid(const Cloud& organized, const Cloud& regridded) {
  ASSERT_EQ(regridded.width, organized.width);
  ASSERT_EQ(regridded.height, organized.height);
  std::size_t off = 0, points = 0;
  for (std::size_t i = 0; i < organized.size(); ++i) {
    const bool fa = pcl::isFinite(organized[i]), fb = pcl::isFinite(regridded[i]);
    points += fa;
    if (fa != fb ||
        (fa && (organized[i].getVector3fMap() - regridded[i].getVector3fMap()).norm() > 1e-3f))
      ++off;
  }
  EXPECT_GT(points, organized.size() / 2);
  EXPECT_EQ(off, 0u) << "of " << points << " points";
}

/// The same with intrinsics `k` estimated from the points: the estimated grid spans the points'
/// extent, so it is the true one (`t`) cropped by whole pixels where the camera saw nothing
/// (here the bin's surroundings). Every point is within a pixel (in fact 0.01) of where the
/// true grid puts it, shifted by that crop, and the grids agree pixel for pixel.
void expectSameGridCropped(const Cloud& organized, const Intrinsics& t, const Cloud& regridded,
                           const Intrinsics& k) {
  EXPECT_NEAR(k.fx, t.fx, 1e-4 * t.fx);
  EXPECT_NEAR(k.fy, t.fy, 1e-4 * t.fy);
  const double du = t.cx - k.cx, dv = t.cy - k.cy;  // the crop: whole pixels
  EXPECT_NEAR(du, std::round(du), 0.01);
  EXPECT_NEAR(dv, std::round(dv), 0.01);
  const int cu = static_cast<int>(std::lround(du)), cv = static_cast<int>(std::lround(dv));
  ASSERT_EQ(regridded.width, static_cast<std::uint32_t>(k.width));
  ASSERT_EQ(regridded.height, static_cast<std::uint32_t>(k.height));
  std::size_t off = 0, beyond = 0, points = 0, placed = 0;
  for (int v = 0; v < t.height; ++v)
    for (int u = 0; u < t.width; ++u) {
      const auto& p = organized.at(u, v);
      if (!pcl::isFinite(p)) continue;
      ++points;
      const double eu = k.fx * p.x / p.z + k.cx - (u - cu), ev = k.fy * p.y / p.z + k.cy - (v - cv);
      beyond += std::abs(eu) > 1 || std::abs(ev) > 1;
      const int ru = u - cu, rv = v - cv;
      if (ru < 0 || rv < 0 || ru >= k.width || rv >= k.height ||
          (regridded.at(ru, rv).getVector3fMap() - p.getVector3fMap()).norm() > 1e-3f)
        ++off;
    }
  for (const auto& p : regridded) placed += pcl::isFinite(p);
  EXPECT_EQ(beyond, 0u);
  EXPECT_EQ(off, 0u) << "of " << points;
  EXPECT_EQ(placed, points);
}

SceneGridConfig gridOf(const Intrinsics& k) {
  SceneGridConfig g;
  g.fx = k.fx;
  g.fy = k.fy;
  g.cx = k.cx;
  g.cy = k.cy;
  g.width = k.width;
  g.height = k.height;
  return g;
}

// Each PLY variant loads to the points written, and as a scene onto the grid they came from;
// PCL 1.13's PLY reader gave NaNs for `property double x` (Open3D's default).
TEST(CloudFormats, EveryPlyVariantLoadsTheSamePoints) {
  const SynthScene s = scene(3, 4);
  const Cloud flat = unorganized(*s.cloud);
  int variant = 0;
  for (const char* format : {"ascii", "binary_little_endian", "binary_big_endian"})
    for (bool doubles : {false, true})
      for (int extras = 0; extras < 2; ++extras) {
        PlyOptions o;
        o.format = format;
        o.doubles = doubles;
        o.normals = o.colour = o.intensity = o.faces = extras == 1;
        const auto p = tmp("variant" + std::to_string(variant++) + ".ply");
        SCOPED_TRACE(std::string(format) + (doubles ? " double" : " float") +
                     (extras ? " with normals, colour, intensity, faces" : ""));
        writePly(p, flat, o);
        expectSamePoints(*loadCloud(p, Units::Millimetres, CloudRole::Model), flat);
        std::optional<Intrinsics> k;
        const auto regridded =
            loadCloud(p, Units::Millimetres, CloudRole::Scene, nullptr, gridOf(s.intrinsics), &k);
        expectSameGrid(*s.cloud, *regridded);
        ASSERT_TRUE(k.has_value());
        EXPECT_EQ(k->width, s.intrinsics.width);
      }
  // In metres, as double: scaled in double precision to mm.
  Cloud metres = flat;
  for (auto& q : metres) q.getVector3fMap() /= 1000.0f;
  PlyOptions o;
  o.doubles = true;
  o.format = "binary_little_endian";
  writePly(tmp("metres.ply"), metres, o);
  expectSamePoints(*loadCloud(tmp("metres.ply"), Units::Metres, CloudRole::Model), flat);
}

// A mesh in PLY with double coordinates (Open3D's default), big endian: loads as a mesh with
// its faces; the bracket written so is the same mesh.
TEST(CloudFormats, DoublePlyMeshLoads) {
  const Mesh bracket = loadMesh(data("bracket.stl"));
  for (const char* format : {"ascii", "binary_little_endian", "binary_big_endian"}) {
    SCOPED_TRACE(format);
    std::ostringstream h;
    h << "ply\nformat " << format << " 1.0\nelement vertex " << bracket.vertices.size()
      << "\nproperty double x\nproperty double y\nproperty double z\nproperty double nx\n"
         "property double ny\nproperty double nz\nelement face "
      << bracket.triangles.size() << "\nproperty list uchar int vertex_indices\nend_header\n";
    std::string body;
    const bool ascii = std::string(format) == "ascii";
    const auto put = [&](const void* v, std::size_t n) {
      std::string b(static_cast<const char*>(v), n);
      if (std::string(format) == "binary_big_endian") std::reverse(b.begin(), b.end());
      body += b;
    };
    for (const auto& v : bracket.vertices) {
      for (int i = 0; i < 6; ++i) {
        const double x = i < 3 ? static_cast<double>(v[i]) : 0.0;
        if (ascii)
          body += std::to_string(x) + (i == 5 ? "\n" : " ");
        else
          put(&x, 8);
      }
    }
    for (const auto& t : bracket.triangles) {
      if (ascii) {
        body += "3 " + std::to_string(t[0]) + " " + std::to_string(t[1]) + " " +
                std::to_string(t[2]) + "\n";
        continue;
      }
      body += static_cast<char>(3);
      for (int i = 0; i < 3; ++i) {
        const std::int32_t k = t[i];
        put(&k, 4);
      }
    }
    const auto p = tmp(std::string("mesh_") + format + ".ply");
    std::ofstream(p, std::ios::binary) << h.str() << body;
    const Mesh m = loadMesh(p);
    ASSERT_EQ(m.vertices.size(), bracket.vertices.size());
    EXPECT_EQ(m.triangles, bracket.triangles);
    EXPECT_NEAR(meshArea(m), meshArea(bracket), 1e-2 * meshArea(bracket));
  }
}

// PCL's PCD reader for the three encodings, with and without normals, colour and intensity;
// PCL's PLY writer (organized, its camera element giving the grid) read by ours.
TEST(CloudFormats, EveryPcdEncodingLoadsTheSamePoints) {
  const SynthScene s = scene(3, 4);
  pcl::PointCloud<pcl::PointXYZRGBNormal> rich(s.cloud->width, s.cloud->height);
  pcl::PointCloud<pcl::PointXYZI> with_i(s.cloud->width, s.cloud->height);
  for (std::size_t i = 0; i < s.cloud->size(); ++i) {
    const auto& p = (*s.cloud)[i];
    rich[i].x = with_i[i].x = p.x;
    rich[i].y = with_i[i].y = p.y;
    rich[i].z = with_i[i].z = p.z;
    rich[i].r = 10;
    rich[i].normal_z = 1;
    with_i[i].intensity = 0.25f;
  }
  pcl::PCDWriter w;
  int n = 0;
  for (int encoding = 0; encoding < 3; ++encoding)
    for (int fields = 0; fields < 3; ++fields) {
      const auto p = tmp("enc" + std::to_string(n++) + ".pcd");
      SCOPED_TRACE(p.string());
      const auto write = [&](const auto& c) {
        if (encoding == 0) w.writeASCII(p.string(), c, 9);
        if (encoding == 1) w.writeBinary(p.string(), c);
        if (encoding == 2) w.writeBinaryCompressed(p.string(), c);
      };
      if (fields == 0) write(*s.cloud);
      if (fields == 1) write(rich);
      if (fields == 2) write(with_i);
      const auto loaded = loadCloud(p, Units::Millimetres, CloudRole::Scene);
      EXPECT_TRUE(loaded->isOrganized());
      expectSamePoints(*loaded, *s.cloud);
      // Its unorganized export, as a scene: back on the same grid.
      const Cloud flat = unorganized(*s.cloud);
      const auto pf = tmp("flat" + std::to_string(n) + ".pcd");
      if (encoding == 0) w.writeASCII(pf.string(), flat, 9);
      if (encoding == 1) w.writeBinary(pf.string(), flat);
      if (encoding == 2) w.writeBinaryCompressed(pf.string(), flat);
      std::optional<Intrinsics> k;
      const auto regridded = loadCloud(pf, Units::Millimetres, CloudRole::Scene, nullptr, {}, &k);
      ASSERT_TRUE(k.has_value());
      expectSameGridCropped(*s.cloud, s.intrinsics, *regridded, *k);
    }
  ASSERT_EQ(pcl::io::savePLYFileBinary(tmp("pcl.ply").string(), *s.cloud), 0);
  const auto ply = loadCloud(tmp("pcl.ply"), Units::Millimetres, CloudRole::Scene);
  EXPECT_TRUE(ply->isOrganized());
  expectSamePoints(*ply, *s.cloud);
  ASSERT_EQ(pcl::io::savePLYFileASCII(tmp("pcl_ascii.ply").string(), *s.cloud), 0);
  expectSamePoints(*loadCloud(tmp("pcl_ascii.ply"), Units::Millimetres, CloudRole::Scene),
                   *s.cloud);
}

// The unorganized export of the 960x600 scene back on its grid: with the true intrinsics pixel
// for pixel; with intrinsics estimated from the points (the lattice of x/z, y/z) within a pixel
// (the same grid, cropped to the points' extent).
TEST(Regrid, UnorganizedSceneReturnsToItsGrid) {
  const SynthScene s = scene(8, 2);
  const Cloud flat = unorganized(*s.cloud);
  const RegridResult given = regridCloud(flat, gridOf(s.intrinsics), "scene.ply");
  EXPECT_FALSE(given.estimated);
  expectSameGrid(*s.cloud, *given.cloud);
  EXPECT_EQ(given.hidden, 0u);

  const RegridResult est = regridCloud(flat, SceneGridConfig{}, "scene.ply");
  ASSERT_TRUE(est.estimated);
  EXPECT_EQ(est.how, GridEstimate::Lattice);
  expectSameGridCropped(*s.cloud, s.intrinsics, *est.cloud, est.intrinsics);
}

// Points off any pixel lattice (a resampled export): intrinsics from their spacing, about one
// point a pixel, few hidden.
TEST(Regrid, PointsOffTheLatticeGetAGridFromTheirSpacing) {
  Cloud c;
  std::uint64_t state = 7;
  const auto uniform = [&] {
    state = state * 6364136223846793005ULL + 1442695040888963407ULL;
    return static_cast<double>(state >> 11) * 0x1.0p-53;
  };
  for (int i = 0; i < 40000; ++i) {
    const double x = uniform() * 400 - 200, y = uniform() * 300 - 150;
    c.push_back(
        Point(static_cast<float>(x), static_cast<float>(y), static_cast<float>(1000 + 0.1 * x)));
  }
  const RegridResult r = regridCloud(c, SceneGridConfig{}, "resampled.ply");
  EXPECT_EQ(r.how, GridEstimate::Spacing);
  EXPECT_GT(r.placed, c.size() / 3);
  EXPECT_LT(r.placed, c.size());
  EXPECT_LE(r.hidden, c.size() / 100);
}

// Two views fused in one frame, and a cloud in a frame whose z is not the camera's: no grid.
TEST(Regrid, CloudsFromSeveralViewpointsAreRefusedNamingTheFile) {
  const SynthScene s = scene(8, 4);
  Cloud fused = unorganized(*s.cloud);
  // The same bin seen by a second camera 45 degrees around the bin's centre.
  const Eigen::Vector3f centre(0, 0, 1000);
  const Eigen::Affine3f second = Eigen::Translation3f(centre) *
                                 Eigen::AngleAxisf(0.8f, Eigen::Vector3f::UnitY()) *
                                 Eigen::Translation3f(-centre);
  for (const auto& p : unorganized(*s.cloud))
    fused.push_back(Point(0, 0, 0)), fused.back().getVector3fMap() = second * p.getVector3fMap();
  writePly(tmp("fused.ply"), fused, {});
  std::string msg =
      messageOf([&] { loadCloud(tmp("fused.ply"), Units::Millimetres, CloudRole::Scene); });
  EXPECT_NE(msg.find(tmp("fused.ply").string()), std::string::npos) << msg;
  EXPECT_NE(msg.find("several viewpoints"), std::string::npos) << msg;
  // ... also with the true intrinsics given.
  msg = messageOf([&] {
    loadCloud(tmp("fused.ply"), Units::Millimetres, CloudRole::Scene, nullptr,
              gridOf(s.intrinsics));
  });
  EXPECT_NE(msg.find("several viewpoints"), std::string::npos) << msg;

  // The bin in a world frame (z up from the floor, the camera 1 m above): behind the camera.
  Cloud world = unorganized(*s.cloud);
  float deepest = 0;
  for (const auto& p : world) deepest = std::max(deepest, p.z);
  for (auto& p : world) p.z = deepest - 20.0f - p.z;
  writePly(tmp("world.ply"), world, {});
  msg = messageOf([&] { loadCloud(tmp("world.ply"), Units::Millimetres, CloudRole::Scene); });
  EXPECT_NE(msg.find(tmp("world.ply").string()), std::string::npos) << msg;
  EXPECT_NE(msg.find("behind the camera"), std::string::npos) << msg;
  // A model is never regridded: the same file loads as one.
  EXPECT_EQ(loadCloud(tmp("world.ply"), Units::Millimetres, CloudRole::Model)->size(),
            world.size());
}

// Given intrinsics that are not the cloud's camera's: refused, not cropped.
TEST(Regrid, IntrinsicsThatDoNotFitAreRefused) {
  const SynthScene s = scene(3, 4);
  SceneGridConfig g = gridOf(s.intrinsics);
  g.width /= 2;
  const std::string msg = messageOf([&] { regridCloud(unorganized(*s.cloud), g, "half.ply"); });
  EXPECT_NE(msg.find("half.ply"), std::string::npos) << msg;
  EXPECT_NE(msg.find("beyond the"), std::string::npos) << msg;
  SceneGridConfig partial;
  partial.fx = 1000;
  EXPECT_THROW(check(partial), KeyError);
}

// 16-bit depth images (PNG, TIFF) through the intrinsics and the depth scale.
TEST(DepthImage, LoadsThroughTheIntrinsicsAndTheScale) {
  const SynthScene s = scene(3, 4);
  const Intrinsics& k = s.intrinsics;
  cv::Mat depth(k.height, k.width, CV_16UC1, cv::Scalar(0));
  for (int v = 0; v < k.height; ++v)
    for (int u = 0; u < k.width; ++u) {
      const auto& p = s.cloud->at(u, v);
      if (pcl::isFinite(p))
        depth.at<std::uint16_t>(v, u) = static_cast<std::uint16_t>(std::lround(p.z * 20));
    }
  SceneGridConfig g = gridOf(k);
  g.depth_scale_mm = 0.05;
  for (const char* ext : {".png", ".tif"}) {
    const auto p = tmp(std::string("depth") + ext);
    ASSERT_TRUE(cv::imwrite(p.string(), depth));
    std::optional<Intrinsics> got;
    const auto c = loadCloud(p, Units::Metres, CloudRole::Scene, nullptr, g, &got);
    ASSERT_EQ(c->width, static_cast<std::uint32_t>(k.width));
    ASSERT_TRUE(got.has_value());
    std::size_t off = 0;
    for (std::size_t i = 0; i < c->size(); ++i) {
      const bool fa = pcl::isFinite((*s.cloud)[i]), fb = pcl::isFinite((*c)[i]);
      if (fa != fb ||
          (fa && ((*s.cloud)[i].getVector3fMap() - (*c)[i].getVector3fMap()).norm() > 0.05f))
        ++off;
    }
    EXPECT_EQ(off, 0u) << ext;
  }
  // Size against the intrinsics, intrinsics missing, 8-bit image: errors naming the file.
  SceneGridConfig wrong = g;
  wrong.height += 1;
  std::string msg = messageOf(
      [&] { loadCloud(tmp("depth.png"), Units::Millimetres, CloudRole::Scene, nullptr, wrong); });
  EXPECT_NE(msg.find(tmp("depth.png").string()), std::string::npos) << msg;
  EXPECT_NE(msg.find("intrinsics"), std::string::npos) << msg;
  msg = messageOf([&] { loadCloud(tmp("depth.png"), Units::Millimetres, CloudRole::Scene); });
  EXPECT_NE(msg.find("scene.grid"), std::string::npos) << msg;
  cv::imwrite(tmp("gray.png").string(), cv::Mat(k.height, k.width, CV_8UC1, cv::Scalar(9)));
  msg = messageOf(
      [&] { loadCloud(tmp("gray.png"), Units::Millimetres, CloudRole::Scene, nullptr, g); });
  EXPECT_NE(msg.find("16-bit"), std::string::npos) << msg;
  std::ofstream(tmp("half.png"), std::ios::binary) << "\x89PNG\r\n\x1a\n half";
  msg = messageOf(
      [&] { loadCloud(tmp("half.png"), Units::Millimetres, CloudRole::Scene, nullptr, g); });
  EXPECT_NE(msg.find(tmp("half.png").string()), std::string::npos) << msg;
}

// Half-written files, counts that lie, non-finite coordinates: errors naming the file.
TEST(CloudFormats, BadFilesAreRefusedNamingTheFile) {
  const SynthScene s = scene(3, 4);
  const Cloud flat = unorganized(*s.cloud);
  for (const char* format : {"ascii", "binary_little_endian"}) {
    SCOPED_TRACE(format);
    PlyOptions o;
    o.format = format;
    writePly(tmp("whole.ply"), flat, o);
    std::ifstream in(tmp("whole.ply"), std::ios::binary);
    const std::string whole((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    std::ofstream(tmp("half.ply"), std::ios::binary) << whole.substr(0, whole.size() / 2);
    std::string msg =
        messageOf([&] { loadCloud(tmp("half.ply"), Units::Millimetres, CloudRole::Scene); });
    EXPECT_NE(msg.find(tmp("half.ply").string()), std::string::npos) << msg;
    EXPECT_NE(msg.find("truncated"), std::string::npos) << msg;
    // A count 10% above the points written.
    std::string lying = whole;
    const std::string count = "element vertex " + std::to_string(flat.size());
    lying.replace(lying.find(count), count.size(),
                  "element vertex " + std::to_string(flat.size() * 11 / 10));
    std::ofstream(tmp("lying.ply"), std::ios::binary) << lying;
    msg = messageOf([&] { loadCloud(tmp("lying.ply"), Units::Millimetres, CloudRole::Scene); });
    EXPECT_NE(msg.find(tmp("lying.ply").string()), std::string::npos) << msg;
    EXPECT_NE(msg.find(std::to_string(flat.size() * 11 / 10)), std::string::npos) << msg;
  }
  for (const char* bad : {"inf 2 1000", "1 nan 1000", "1 2 -inf"}) {
    SCOPED_TRACE(bad);
    std::ofstream(tmp("nonfinite.ply"))
        << "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
           "property float z\nend_header\n1 2 1000\n"
        << bad << "\nnan nan nan\n";
    const std::string msg =
        messageOf([&] { loadCloud(tmp("nonfinite.ply"), Units::Millimetres, CloudRole::Model); });
    EXPECT_NE(msg.find(tmp("nonfinite.ply").string()), std::string::npos) << msg;
    EXPECT_NE(msg.find("point 1 has a non-finite coordinate"), std::string::npos) << msg;
  }
  Cloud inf = *s.cloud;
  inf[5].z = INFINITY;
  pcl::io::savePCDFileBinary(tmp("inf.pcd").string(), inf);
  EXPECT_NE(messageOf([&] {
              loadCloud(tmp("inf.pcd"), Units::Millimetres, CloudRole::Scene);
            }).find("non-finite"),
            std::string::npos);
  std::ofstream(tmp("noxyz.ply")) << "ply\nformat ascii 1.0\nelement vertex 1\n"
                                     "property float u\nend_header\n1\n";
  EXPECT_NE(messageOf([&] {
              loadCloud(tmp("noxyz.ply"), Units::Millimetres, CloudRole::Model);
            }).find("no x y z"),
            std::string::npos);
}

// The files camera replays unorganized exports and depth images as organized frames with their
// grid's intrinsics; a multi-view file is a camera error naming it.
TEST(CloudFormats, FilesCameraGivesOrganizedFrames) {
  const SynthScene s = scene(3, 4);
  const fs::path dir = tmp("replay");
  fs::remove_all(dir);
  fs::create_directories(dir);
  writePly(dir / "a.ply", unorganized(*s.cloud), {});
  cv::Mat depth(s.intrinsics.height, s.intrinsics.width, CV_16UC1, cv::Scalar(0));
  for (int v = 0; v < depth.rows; ++v)
    for (int u = 0; u < depth.cols; ++u)
      if (pcl::isFinite(s.cloud->at(u, v)))
        depth.at<std::uint16_t>(v, u) =
            static_cast<std::uint16_t>(std::lround(s.cloud->at(u, v).z));
  ASSERT_TRUE(cv::imwrite((dir / "b.png").string(), depth));
  FileCameraConfig fc;
  fc.path = dir.string();
  FileReplayCamera cam(fc, Units::Millimetres, gridOf(s.intrinsics));
  ASSERT_EQ(cam.files().size(), 2u);
  for (int i = 0; i < 2; ++i) {
    const Frame f = cam.capture();
    ASSERT_TRUE(f.cloud->isOrganized());
    ASSERT_TRUE(f.intrinsics.has_value());
    EXPECT_EQ(f.intrinsics->width, s.intrinsics.width);
    if (i == 0) expectSameGrid(*s.cloud, *f.cloud);
  }
  Cloud behind = unorganized(*s.cloud);
  behind[0].z = -5;
  writePly(dir / "c.ply", behind, {});
  FileCameraConfig one;
  one.path = (dir / "c.ply").string();
  FileReplayCamera bad(one, Units::Millimetres);
  try {
    bad.capture();
    ADD_FAILURE() << "no CameraError";
  } catch (const CameraError& e) {
    EXPECT_NE(std::string(e.what()).find("c.ply"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("camera grid"), std::string::npos) << e.what();
  }
}

// The CLI: a bad scene file is exit status 2 with the file named on stderr.
TEST(CloudFormats, CliExitsTwoOnABadScene) {
  std::ofstream(tmp("cli_half.ply")) << "ply\nformat ascii 1.0\nelement vertex 300\n"
                                        "property float x\nproperty float y\nproperty float z\n"
                                        "end_header\n"
                                     << std::string(2000, '1') << "\n";
  const auto log = tmp("cli.log");
  const std::string cmd = std::string(BINPICK_BINARY) + " locate --config " +
                          data("../../config/bin_bracket.yaml") + " --scene " +
                          tmp("cli_half.ply").string() + " > /dev/null 2> " + log.string();
  const int status = std::system(cmd.c_str());
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 2);
  std::ifstream in(log);
  const std::string err((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_NE(err.find("cli_half.ply"), std::string::npos) << err;
}

}  // namespace
