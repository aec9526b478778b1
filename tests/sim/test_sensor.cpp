/// \file test_sensor.cpp
/// The structured-light sensor model (sim/structured_light.hpp), each effect on its own against
/// the clean render of the same scene: projector shadows, mixed pixels, noise growing with
/// distance, specular highlights by material, multipath in concave corners, quantization; and
/// determinism per seed.

#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "cloud/mesh.hpp"
#include "sim/structured_light.hpp"
#include "sim/synth.hpp"

#ifndef BINPICK_TEST_DATA_DIR
#error "BINPICK_TEST_DATA_DIR must be defined as the absolute path of tests/data"
#endif

namespace {

using binpick::Mesh;
using binpick::SensorModel;
using binpick::SynthConfig;
using binpick::SynthScene;

/// A box of size lx x ly x lz (mm), bottom face centred on the origin, counter-clockwise
/// triangles seen from outside.
Mesh box(float lx, float ly, float lz) {
  Mesh m;
  for (int k = 0; k < 8; ++k)
    m.vertices.emplace_back((k & 1) ? lx / 2 : -lx / 2, (k & 2) ? ly / 2 : -ly / 2,
                            (k & 4) ? lz : 0.0f);
  const int faces[12][3] = {{0, 2, 3}, {0, 3, 1}, {4, 5, 7}, {4, 7, 6}, {0, 4, 6}, {0, 6, 2},
                            {1, 3, 7}, {1, 7, 5}, {0, 1, 5}, {0, 5, 4}, {2, 6, 7}, {2, 7, 3}};
  for (const auto& f : faces) m.triangles.emplace_back(f[0], f[1], f[2]);
  return m;
}

Eigen::Isometry3d at(double x, double y) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation() = Eigen::Vector3d(x, y, 0);
  return T;
}

/// A 960x600 render with no grazing dropout.
SynthConfig base() {
  SynthConfig c;
  c.count = 0;
  c.seed = 7;
  c.downscale = 2;
  c.grazing_start_deg = 90;
  c.grazing_max_deg = 90;
  return c;
}

/// The clean render: the ideal sensor without noise.
SynthConfig clean() {
  SynthConfig c = base();
  c.noise_mm = 0;
  return c;
}

/// The structured-light model with every effect off.
SynthConfig quiet() {
  SynthConfig c = base();
  SensorModel& s = c.sensor;
  s.kind = "structured_light";
  s.shadows = false;
  s.mixed_pixel_fraction = 0;
  s.noise_at_1m_mm = 0;
  s.specular_lobe_matte_deg = s.specular_lobe_machined_deg = s.specular_lobe_polished_deg = 0;
  s.multipath_bias_mm = 0;
  s.multipath_spurious_fraction = 0;
  s.quantization_mm = 0;
  return c;
}

float zAt(const SynthScene& s, int u, int v) { return s.cloud->at(u, v).z; }

TEST(Sensor, AllEffectsOffIsTheCleanRender) {
  const Mesh b = box(100, 100, 80);
  const SynthScene a = binpick::renderScene(b, {at(30, -20)}, clean());
  const SynthScene q = binpick::renderScene(b, {at(30, -20)}, quiet());
  ASSERT_EQ(a.cloud->size(), q.cloud->size());
  for (std::size_t i = 0; i < a.cloud->size(); ++i) {
    const float za = (*a.cloud)[i].z, zq = (*q.cloud)[i].z;
    ASSERT_EQ(std::isnan(za), std::isnan(zq)) << i;
    if (!std::isnan(za)) {
      ASSERT_NEAR(za, zq, 1e-4) << i;
    }
  }
}

TEST(Sensor, ShadowOnTheFarSideOfAStepOfThePredictedWidth) {
  const double a = 50, h = 80, H = 1000;
  const Mesh b = box(2 * a, 2 * a, h);
  SynthConfig c = quiet();
  c.sensor.shadows = true;
  const SynthScene s = binpick::renderScene(b, {at(0, 0)}, c);
  const auto& K = s.intrinsics;
  const double bl = c.sensor.projector_baseline_mm;
  ASSERT_GT(bl, 0);  // projector on the camera's +x side: the shadow falls towards -x
  // The box top's edges in the image, and the width of the floor band the camera sees but the
  // projector does not: b h / (H - h) on the floor.
  const double uLeft = K.cx - K.fx * a / (H - h), uRight = K.cx + K.fx * a / (H - h);
  const double predicted = K.fx * bl * h / ((H - h) * H);
  ASSERT_GT(predicted, 10);
  for (int v = static_cast<int>(K.cy) - 40; v <= static_cast<int>(K.cy) + 40; v += 8) {
    // -x side: count the pixels with no return left of the box top.
    int u = static_cast<int>(std::floor(uLeft));
    ASSERT_FALSE(std::isnan(zAt(s, u + 1, v)));  // the box top itself is lit
    int band = 0;
    while (u > 0 && std::isnan(zAt(s, u, v))) {
      ++band;
      --u;
    }
    EXPECT_NEAR(band, predicted, 1.5) << "row " << v;
    if (v == static_cast<int>(K.cy)) {
      RecordProperty("band_px", band);
      RecordProperty("predicted_px", std::to_string(predicted));
    }
    // +x side: every floor pixel beside the box returns.
    for (int w = static_cast<int>(std::ceil(uRight)); w < static_cast<int>(uRight) + 40; ++w)
      EXPECT_FALSE(std::isnan(zAt(s, w, v))) << "row " << v << " col " << w;
  }
  // The ideal sensor has no such band.
  const SynthScene ideal = binpick::renderScene(b, {at(0, 0)}, clean());
  EXPECT_FALSE(std::isnan(zAt(ideal, static_cast<int>(uLeft) - 3, static_cast<int>(K.cy))));
}

TEST(Sensor, MixedPixelsOnlyAtDepthEdgesAndStrictlyBetween) {
  const Mesh b = box(100, 100, 80);
  SynthConfig c = quiet();
  c.sensor.mixed_pixel_fraction = 0.5;
  const SynthScene ref = binpick::renderScene(b, {at(20, 10)}, clean());
  const SynthScene s = binpick::renderScene(b, {at(20, 10)}, c);
  const int W = ref.intrinsics.width, H = ref.intrinsics.height;
  int edge = 0, mixed = 0;
  for (int v = 1; v + 1 < H; ++v) {
    for (int u = 1; u + 1 < W; ++u) {
      const float z0 = zAt(ref, u, v), z = zAt(s, u, v);
      if (std::isnan(z0)) continue;
      // Away from the bin's walls, whose tops are depth edges too: only floor and box top.
      const auto& p = ref.cloud->at(u, v);
      if (std::abs(p.x) > 250 || std::abs(p.y) > 150) continue;
      ASSERT_FALSE(std::isnan(z));
      float lo = z0, hi = z0;
      bool jump = false;
      for (const auto& [du, dv] : {std::pair{1, 0}, {-1, 0}, {0, 1}, {0, -1}}) {
        const float zn = zAt(ref, u + du, v + dv);
        if (std::isnan(zn) || std::abs(zn - z0) <= c.sensor.mixed_pixel_jump_mm) continue;
        jump = true;
        lo = std::min(lo, zn);
        hi = std::max(hi, zn);
      }
      edge += jump;
      if (std::abs(z - z0) < 1e-4f) continue;
      ++mixed;
      ASSERT_TRUE(jump) << "pixel (" << u << ", " << v << ") changed away from any edge";
      EXPECT_GT(z, lo + 1e-3f);
      EXPECT_LT(z, hi - 1e-3f);
    }
  }
  ASSERT_GT(edge, 500);  // the box's outline, on both sides
  RecordProperty("edge_pixels", edge);
  RecordProperty("mixed_pixels", mixed);
  EXPECT_NEAR(static_cast<double>(mixed) / edge, 0.5, 0.1);
}

/// Standard deviation of the depth against the clean render over the central 100 x 100 pixels
/// of the empty bin's floor, the camera `height` mm above it.
double floorSigma(double height) {
  SynthConfig c = quiet();
  c.sensor.noise_at_1m_mm = 0.15;
  c.bin.camera_height_mm = height;
  SynthConfig r = clean();
  r.bin.camera_height_mm = height;
  const SynthScene s = binpick::renderEmptyBin(c), ref = binpick::renderEmptyBin(r);
  const int u0 = ref.intrinsics.width / 2 - 50, v0 = ref.intrinsics.height / 2 - 50;
  double sum = 0, sum2 = 0;
  int n = 0;
  for (int v = v0; v < v0 + 100; ++v) {
    for (int u = u0; u < u0 + 100; ++u) {
      const double d = static_cast<double>(zAt(s, u, v)) - zAt(ref, u, v);
      EXPECT_TRUE(std::isfinite(d));
      sum += d;
      sum2 += d * d;
      ++n;
    }
  }
  const double mean = sum / n;
  return std::sqrt(sum2 / n - mean * mean);
}

TEST(Sensor, NoiseGrowsWithTheSquareOfTheDistance) {
  const double s600 = floorSigma(600), s1000 = floorSigma(1000), s1200 = floorSigma(1200);
  RecordProperty("sigma_600_1000_1200_mm",
                 std::to_string(s600) + " " + std::to_string(s1000) + " " + std::to_string(s1200));
  EXPECT_NEAR(s1000, 0.15, 0.015);  // the key's value at 1 m, near normal incidence
  EXPECT_NEAR(s1200 / s600, (1200.0 / 600.0) * (1200.0 / 600.0), 0.4);  // within 10 %
}

TEST(Sensor, NoiseGrowsWithTheIncidenceAngle) {
  // A wall of the bin is seen at about 70 deg of incidence from the camera, the floor at
  // about 10: with the incidence term the wall is noisier than its distance alone makes it.
  SynthConfig c = quiet();
  c.sensor.noise_at_1m_mm = 0.15;
  const SynthScene ref = binpick::renderEmptyBin(clean());
  const auto sigmaRatio = [&](double gain) {
    c.sensor.noise_incidence_gain = gain;
    const SynthScene s = binpick::renderEmptyBin(c);
    // Wall: the +x wall's pixels along the centre row (world x = 280 mm); expected sigma from
    // the distance alone divided out.
    double wall = 0;
    int n = 0;
    const int v = static_cast<int>(ref.intrinsics.cy);
    for (int u = 0; u < ref.intrinsics.width; ++u) {
      const auto& p = ref.cloud->at(u, v);
      if (std::isnan(p.z) || std::abs(p.x - 280.0f) > 0.5f || p.z > 960) continue;
      const double d = (s.cloud->at(u, v).z - p.z) / (p.z * p.z / 1e6);
      wall += d * d;
      ++n;
    }
    return n > 10 ? std::sqrt(wall / n) : 0.0;
  };
  const double flat = sigmaRatio(0), steep = sigmaRatio(0.25);
  ASSERT_GT(flat, 0);
  RecordProperty("wall_sigma_ratio", std::to_string(steep / flat));
  EXPECT_GT(steep, 1.5 * flat);
}

TEST(Sensor, PolishedFaceUnderTheMirrorPointDropsItsCentreMatteDoesNot) {
  const double h = 40;
  const Mesh b = box(100, 100, h);
  SynthConfig c = quiet();
  c.sensor.specular_lobe_matte_deg = 0;
  c.sensor.specular_lobe_machined_deg = 3;
  c.sensor.specular_lobe_polished_deg = 10;
  // A face parallel to the floor mirrors the projector into the camera halfway between them.
  const double x = c.sensor.projector_baseline_mm / 2;
  const auto centre = [&](const SynthScene& s) {
    const auto& K = s.intrinsics;
    const double z = c.bin.camera_height_mm - h;
    return zAt(s, static_cast<int>(std::lround(K.cx + K.fx * x / z)),
               static_cast<int>(std::lround(K.cy)));
  };
  c.sensor.part_material = "polished";
  const SynthScene polished = binpick::renderScene(b, {at(x, 0)}, c);
  EXPECT_TRUE(std::isnan(centre(polished)));
  c.sensor.part_material = "machined";
  EXPECT_TRUE(std::isnan(centre(binpick::renderScene(b, {at(x, 0)}, c))));
  c.sensor.part_material = "matte";
  const SynthScene matte = binpick::renderScene(b, {at(x, 0)}, c);
  EXPECT_FALSE(std::isnan(centre(matte)));
  // Matte returns everywhere the clean render does (the bin is matte too); the polished box
  // loses a patch, and nothing of the bin.
  const SynthScene ref = binpick::renderScene(b, {at(x, 0)}, clean());
  int lost = 0;
  for (std::size_t i = 0; i < ref.cloud->size(); ++i) {
    if (std::isnan((*ref.cloud)[i].z)) continue;
    EXPECT_FALSE(std::isnan((*matte.cloud)[i].z));
    if (std::isnan((*polished.cloud)[i].z)) {
      ++lost;
      EXPECT_LT((*ref.cloud)[i].z, c.bin.camera_height_mm - h + 1);  // on the box top
    }
  }
  RecordProperty("polished_lost_pixels", lost);
  EXPECT_GT(lost, 1000);
}

TEST(Sensor, MultipathInConcaveCornersNotAtConvexEdges) {
  const Mesh b = box(100, 100, 80);
  SynthConfig c = quiet();
  c.sensor.multipath_bias_mm = 0.3;
  c.sensor.multipath_spurious_fraction = 0.2;
  c.sensor.multipath_spurious_mm = 5;
  const double r = c.sensor.multipath_radius_mm;
  const SynthScene ref = binpick::renderScene(b, {at(150, 0)}, clean());
  const SynthScene s = binpick::renderScene(b, {at(150, 0)}, c);
  const double H = c.bin.camera_height_mm;
  int corner = 0, biased = 0, spurious = 0, convex = 0;
  for (std::size_t i = 0; i < ref.cloud->size(); ++i) {
    const auto& p = (*ref.cloud)[i];
    if (std::isnan(p.z)) continue;
    const double dz = static_cast<double>((*s.cloud)[i].z) - p.z;
    ASSERT_GE(dz, -1e-4);  // multipath only ever lengthens the path
    // Concave: the floor within r/3 of the +x wall's foot (world x 280, camera x 280).
    if (std::abs(p.z - H) < 1e-3 && p.x > 280 - r / 3 && p.x < 280) {
      ++corner;
      biased += dz > 0.01;
      spurious += dz > 0.3 + 0.5;
    }
    // Convex: the box's top and side faces more than r above the floor and away from walls.
    if (p.z < H - r - 1 && std::abs(p.x) < 250 && std::abs(p.y) < 150) {
      ++convex;
      EXPECT_NEAR(dz, 0, 1e-4) << "box pixel " << i;
    }
  }
  RecordProperty("corner_biased_spurious", std::to_string(corner) + " " + std::to_string(biased) +
                                               " " + std::to_string(spurious));
  ASSERT_GT(corner, 50);
  ASSERT_GT(convex, 1000);
  EXPECT_GT(biased, corner * 9 / 10);
  EXPECT_GT(spurious, 0);
}

TEST(Sensor, QuantizedDepthsAreMultiplesOfTheStep) {
  const Mesh b = box(100, 100, 80);
  SynthConfig c = quiet();
  c.sensor.noise_at_1m_mm = 0.15;
  c.sensor.quantization_mm = 0.5;
  const SynthScene s = binpick::renderScene(b, {at(-40, 30)}, c);
  int n = 0;
  for (const auto& p : *s.cloud) {
    if (std::isnan(p.z)) continue;
    ++n;
    const double k = std::round(p.z / 0.5);
    ASSERT_NEAR(p.z, k * 0.5, 1e-4);
  }
  EXPECT_GT(n, 100000);
}

TEST(Sensor, DeterministicPerSeedAndTheDefaultsDropSomeReturns) {
  const Mesh bracket = binpick::loadMesh(std::string(BINPICK_TEST_DATA_DIR) + "/bracket.stl");
  SynthConfig c;
  c.count = 8;
  c.seed = 3;
  c.downscale = 2;
  SynthConfig sl = c;
  sl.sensor.kind = "structured_light";
  const SynthScene a = binpick::synthesizeScene(bracket, sl);
  const SynthScene b = binpick::synthesizeScene(bracket, sl);
  sl.seed = 4;
  const SynthScene other = binpick::renderScene(bracket, binpick::dropParts(bracket, c), sl);
  const SynthScene ideal = binpick::synthesizeScene(bracket, c);
  int same = 0, differ = 0, valid = 0, validIdeal = 0;
  for (std::size_t i = 0; i < a.cloud->size(); ++i) {
    const auto &p = (*a.cloud)[i], &q = (*b.cloud)[i], &o = (*other.cloud)[i];
    ASSERT_EQ(std::isnan(p.z), std::isnan(q.z));
    if (!std::isnan(p.z)) {
      ASSERT_EQ(p.x, q.x);
      ASSERT_EQ(p.y, q.y);
      ASSERT_EQ(p.z, q.z);
      ++valid;
      if (!std::isnan(o.z)) (p.z == o.z ? same : differ)++;
    }
    validIdeal += !std::isnan((*ideal.cloud)[i].z);
  }
  RecordProperty("valid_sl_ideal", std::to_string(valid) + " " + std::to_string(validIdeal));
  EXPECT_GT(differ, same);  // another seed, other noise on the same parts
  EXPECT_LT(valid, validIdeal);
  EXPECT_GT(valid, validIdeal * 8 / 10);
  for (std::size_t k = 0; k < a.instances.size(); ++k)
    EXPECT_EQ(a.instances[k].visible_pixels, ideal.instances[k].visible_pixels);
}

TEST(Sensor, ProjectorPoseCrossesTheCameraAxis) {
  SensorModel s;
  const Eigen::Isometry3d T = binpick::projectorPose(s);
  EXPECT_NEAR(T.translation().x(), s.projector_baseline_mm, 1e-12);
  // The projector's axis meets the camera's at z = baseline / tan(toe-in), about 1 m.
  const Eigen::Vector3d axis = T.linear().col(2);
  const double t = -T.translation().x() / axis.x();
  EXPECT_NEAR(t * axis.z(), s.projector_baseline_mm / std::tan(s.projector_toe_in_deg * M_PI / 180),
              1e-6);
  EXPECT_NEAR(t * axis.z(), 1000, 5);
}

TEST(Sensor, UnknownKindIsAnError) {
  SynthConfig c = base();
  c.sensor.kind = "lidar";
  EXPECT_THROW(binpick::renderEmptyBin(c), std::invalid_argument);
}

}  // namespace
