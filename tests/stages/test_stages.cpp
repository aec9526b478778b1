// Each stage on small generated inputs with known answers.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <map>
#include <random>

#include "cloud/mesh.hpp"
#include "core/pose.hpp"
#include "stages/localize.hpp"

using namespace binpick;

namespace {
CloudPtr blob(const Eigen::Vector3f& c, float sigma, int n, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<float> g(0.f, sigma);
  auto cloud = std::make_shared<Cloud>();
  for (int i = 0; i < n; ++i) cloud->push_back(Point(c.x() + g(rng), c.y() + g(rng), c.z() + g(rng)));
  return cloud;
}
CloudPtr planeGrid(float z, float half, float step) {
  auto cloud = std::make_shared<Cloud>();
  for (float x = -half; x <= half; x += step)
    for (float y = -half; y <= half; y += step) cloud->push_back(Point(x, y, z));
  return cloud;
}
Eigen::Isometry3d knownMotion() {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = zyxToRotation({deg2rad(25), deg2rad(-40), deg2rad(70)});
  T.translation() = Eigen::Vector3d(30, -20, 600);
  return T;
}
std::string data(const char* f) { return std::string(BINPICK_TEST_DATA_DIR) + "/" + f; }
}  // namespace

namespace {
/// An organized w x h grid of a plane at depth z, `pitch` mm between neighbouring pixels.
CloudPtr planeGrid(int w, int h, float pitch, float z) {
  auto c = std::make_shared<Cloud>(static_cast<std::uint32_t>(w), static_cast<std::uint32_t>(h));
  for (int v = 0; v < h; ++v)
    for (int u = 0; u < w; ++u) c->at(u, v) = Point(pitch * static_cast<float>(u), pitch * static_cast<float>(v), z);
  return c;
}
}  // namespace

TEST(Subsample, HalvesAFineGridKeepingMeasuredPixels) {
  auto grid = planeGrid(64, 40, 0.35f, 1000.0f);
  EXPECT_NEAR(gridSpacing(*grid), 0.35, 1e-4);
  SubsampleConfig config;
  config.target_spacing_mm = 0.7;
  EXPECT_EQ(subsampleFactor(*grid, config), 2);
  const auto out = subsampleGrid(grid, config);
  ASSERT_EQ(out->width, 32u);
  ASSERT_EQ(out->height, 20u);
  // block (3, 5) holds pixels u 6..7, v 10..11: (6, 10) is kept
  EXPECT_EQ(out->at(3, 5).getVector3fMap(), grid->at(6, 10).getVector3fMap());
  EXPECT_NEAR(gridSpacing(*out), 0.7, 1e-4);
  config.target_spacing_mm = 1.4;
  EXPECT_EQ(subsampleFactor(*grid, config), 4);
  EXPECT_EQ(subsampleGrid(grid, config)->width, 16u);
}

TEST(Subsample, MissingPixelsStayMissingCoarseOrUnorganizedCloudsAreKept) {
  auto grid = planeGrid(8, 8, 0.35f, 1000.0f);
  grid->at(1, 0).z = 1050.0f;  // a depth jump inside block (0, 0): no point between the two
  for (int v = 2; v < 4; ++v)
    for (int u = 2; u < 4; ++u) grid->at(u, v).x = std::numeric_limits<float>::quiet_NaN();
  grid->at(4, 4).z = std::numeric_limits<float>::quiet_NaN();  // the kept pixel of block (2, 2)
  SubsampleConfig config;
  config.target_spacing_mm = 0.7;
  const auto out = subsampleGrid(grid, config);
  ASSERT_EQ(out->width, 4u);
  EXPECT_FLOAT_EQ(out->at(0, 0).z, 1000.0f);
  EXPECT_FALSE(pcl::isFinite(out->at(1, 1)));  // no finite pixel in the block
  EXPECT_FALSE(pcl::isFinite(out->at(2, 2)));  // the kept pixel is missing: the grid stays regular
  EXPECT_EQ(out->at(3, 2).getVector3fMap(), grid->at(6, 4).getVector3fMap());
  // no subsampling: the same cloud, not a copy
  config.target_spacing_mm = 0.4;
  EXPECT_EQ(subsampleGrid(grid, config), grid);
  config.target_spacing_mm = 0;
  EXPECT_EQ(subsampleGrid(grid, config), grid);
  auto flat = std::make_shared<Cloud>(*grid);
  flat->width = static_cast<std::uint32_t>(flat->size());
  flat->height = 1;
  config.target_spacing_mm = 0.7;
  EXPECT_EQ(subsampleGrid(flat, config), flat);
  EXPECT_EQ(subsampleGrid(std::make_shared<Cloud>(), config)->size(), 0u);
}

/// A pinhole grid (f = 500 px) looking at z(u, v) mm; NaN where z is.
CloudPtr depthGrid(int w, int h, const std::function<double(int, int)>& z) {
  auto c = std::make_shared<Cloud>(w, h, Point(NAN, NAN, NAN));
  for (int v = 0; v < h; ++v)
    for (int u = 0; u < w; ++u) {
      const double d = z(u, v);
      if (!std::isfinite(d)) continue;
      c->at(u, v) = Point(static_cast<float>((u - w / 2.0) * d / 500), static_cast<float>((v - h / 2.0) * d / 500),
                          static_cast<float>(d));
    }
  return c;
}

TEST(MixedPixels, PixelsBetweenTheSidesOfAnEdgeGoSurfacesStay) {
  // a step from 900 mm (u < 20) to 1000 mm (u > 21); pixels 20 and 21 both mixed, crossed
  // (20 nearer the far side than 21 is), and a lone spike at (30, 5)
  const CloudPtr step = depthGrid(40, 10, [](int u, int v) {
    if (u == 30 && v == 5) return 960.0;
    return u < 20 ? 900.0 : u == 20 ? 970.0 : u == 21 ? 930.0 : 1000.0;
  });
  std::size_t removed = 0;
  const CloudConstPtr out = removeMixedPixels(step, MixedPixelConfig{}, &removed);
  EXPECT_EQ(removed, 2u * 10 + 1);
  for (int v = 0; v < 10; ++v) {
    EXPECT_FALSE(std::isfinite(out->at(20, v).z));
    EXPECT_FALSE(std::isfinite(out->at(21, v).z));
    EXPECT_TRUE(std::isfinite(out->at(19, v).z));  // the edge of the near surface
    EXPECT_TRUE(std::isfinite(out->at(22, v).z));  // and of the far one
  }
  EXPECT_FALSE(std::isfinite(out->at(30, 5).z));
  EXPECT_TRUE(std::isfinite(step->at(20, 0).z));  // the input is not touched
  // a plane tilted 80 degrees off the rays (steep, but a surface the camera sees) and a plain
  // edge without mixed pixels keep every point
  const double t = std::tan(80 * M_PI / 180) * 2;  // mm per pixel at 1 m: 2 mm lateral spacing
  const CloudPtr tilted = depthGrid(40, 10, [&](int u, int) { return 1000 + t * (u - 20) * 0.9; });
  EXPECT_EQ(removeMixedPixels(tilted, MixedPixelConfig{}, &removed), tilted);
  EXPECT_EQ(removed, 0u);
  const CloudPtr edge = depthGrid(40, 10, [](int u, int) { return u < 20 ? 900.0 : 1000.0; });
  EXPECT_EQ(removeMixedPixels(edge, MixedPixelConfig{}, &removed), edge);
  EXPECT_EQ(removed, 0u);
  // off, or an unorganized cloud: the input itself
  MixedPixelConfig off;
  off.enabled = false;
  EXPECT_EQ(removeMixedPixels(step, off), step);
  auto flat = std::make_shared<Cloud>(*step);
  flat->width = static_cast<std::uint32_t>(flat->size());
  flat->height = 1;
  EXPECT_EQ(removeMixedPixels(flat, MixedPixelConfig{}), flat);
}

TEST(CropBox, KeepsInsideDropsOutsideAndNaN) {
  Cloud c;
  c.push_back(Point(0, 0, 0));
  c.push_back(Point(5, 5, 5));
  c.push_back(Point(20, 0, 0));
  c.push_back(Point(NAN, 0, 0));
  CropBoxConfig cfg;
  cfg.min = {-10, -10, -10};
  cfg.max = {10, 10, 10};
  auto out = cropBox(c, cfg);
  ASSERT_EQ(out->size(), 2u);
  EXPECT_FLOAT_EQ((*out)[1].x, 5);
  cfg.enabled = false;
  EXPECT_EQ(cropBox(c, cfg)->size(), 3u);
}

TEST(OutlierRemoval, RemovesIsolatedPoints) {
  auto c = blob({0, 0, 0}, 2.f, 2000, 1);
  for (int i = 0; i < 10; ++i) c->push_back(Point(100.f + 30.f * i, 50, 50));
  c->push_back(Point(NAN, 0, 0));
  Cloud dropped;
  auto out = removeOutliers(*c, OutlierConfig{}, MixedPixelConfig{}.max_incidence_deg, &dropped);
  for (const auto& p : *out) EXPECT_LT(p.getVector3fMap().norm(), 50.f);
  EXPECT_GT(out->size(), 1700u);  // the blob itself mostly stays
  // What it drops: every other finite point, the isolated ones among them, in order.
  EXPECT_EQ(out->size() + dropped.size(), c->size() - 1);
  for (const auto& p : dropped) EXPECT_TRUE(pcl::isFinite(p));
  ASSERT_GE(dropped.size(), 10u);
  for (int i = 0; i < 10; ++i)
    EXPECT_FLOAT_EQ(dropped[dropped.size() - 10 + static_cast<std::size_t>(i)].x, 100.f + 30.f * i);
  Cloud none;
  OutlierConfig off;
  off.enabled = false;
  EXPECT_EQ(removeOutliers(*c, off, MixedPixelConfig{}.max_incidence_deg, &none)->size(),
            c->size() - 1);
  EXPECT_TRUE(none.empty());
}

// The grazing threshold's unit: the mean distance to the 15 nearest of a unit grid, head on
// (4 at 1, 4 at sqrt 2, 4 at 2, 3 at sqrt 5) and stretched by 1 / cos 85 deg = 11.5 along one
// axis (the row alone: 1, 1, 2, 2, ..., 7, 7, 8).
TEST(OutlierRemoval, GrazingMeanDistanceIsThatOfAStretchedGrid) {
  EXPECT_NEAR(grazingMeanDistance(15, 0), (4 + 4 * std::sqrt(2.0) + 8 + 3 * std::sqrt(5.0)) / 15,
              1e-9);
  EXPECT_NEAR(grazingMeanDistance(15, 85), 64.0 / 15, 1e-9);
  EXPECT_LT(grazingMeanDistance(15, 60), grazingMeanDistance(15, 75));
}

// A camera grid over a floor at 1 m seen head on, with a face seen at 65 deg in the middle and
// five flying pixels 100 mm in front of the floor. The thesis' statistic, set by the floor,
// strips most of the oblique face; the grazing threshold keeps all of it, and both drop the
// flying pixels. An unorganized copy has no pixel spacing and gets the statistic.
TEST(OutlierRemoval, TheGrazingThresholdKeepsAFaceSeenObliquely) {
  const double f = 1380, cx = 480, cy = 300;
  const int w = 960, h = 600;
  Cloud grid(w, h, Point(NAN, NAN, NAN));
  const Eigen::Vector3d n(std::sin(deg2rad(65)), 0, -std::cos(deg2rad(65)));  // towards the camera
  const Eigen::Vector3d p0(0, 0, 900);
  std::size_t oblique = 0;
  for (int v = 0; v < h; ++v)
    for (int u = 0; u < w; ++u) {
      const Eigen::Vector3d ray((u - cx) / f, (v - cy) / f, 1);
      const bool face = std::abs(u - cx) < 60 && std::abs(v - cy) < 60;
      const double z = face ? n.dot(p0) / n.dot(ray) : 1000.0;
      const Eigen::Vector3d q = ray * z;
      grid.at(u, v) =
          Point(static_cast<float>(q.x()), static_cast<float>(q.y()), static_cast<float>(q.z()));
      oblique += face ? 1 : 0;
    }
  for (int k = 0; k < 5; ++k) {
    const int u = 100 + 150 * k, v = 100;
    const Eigen::Vector3d q = Eigen::Vector3d((u - cx) / f, (v - cy) / f, 1) * 900.0;
    grid.at(u, v) =
        Point(static_cast<float>(q.x()), static_cast<float>(q.y()), static_cast<float>(q.z()));
  }
  const auto count = [&](const Cloud& c) {
    std::size_t face = 0, flying = 0;
    for (const auto& p : c) {
      const double u = f * p.x / p.z + cx, v = f * p.y / p.z + cy;
      if (std::abs(p.z - 900.f) < 1.f && std::abs(v - 100) < 0.5)
        ++flying;
      else if (std::abs(u - cx) < 59.5 && std::abs(v - cy) < 59.5)
        ++face;
    }
    return std::make_pair(face, flying);
  };
  OutlierConfig statistic;
  const auto [thesis_face, thesis_flying] = count(*removeOutliers(grid, statistic, 85));
  EXPECT_EQ(thesis_flying, 0u);
  EXPECT_LT(thesis_face, oblique / 2) << "the statistic keeps the oblique face: nothing staged";
  OutlierConfig grazing;
  grazing.threshold = "grazing";
  const auto [kept_face, kept_flying] = count(*removeOutliers(grid, grazing, 85));
  EXPECT_EQ(kept_flying, 0u);
  EXPECT_GE(kept_face, oblique - 2 * 120) << "at most its rim goes";
  Cloud unorganized;
  for (const auto& p : grid)
    if (pcl::isFinite(p)) unorganized.push_back(p);
  EXPECT_EQ(removeOutliers(unorganized, grazing, 85)->size(),
            removeOutliers(unorganized, statistic, 85)->size());
  EXPECT_THROW(removeOutliers(grid, grazing, 0), std::invalid_argument) << "no grazing limit";
  EXPECT_THROW(removeOutliers(grid, grazing, 90), std::invalid_argument);
}

TEST(OutlierRemoval, TwoTreesGiveTheDistancesOfOneEvenAcrossTheSplit) {
  // A rough sheet of ~14 k points with a seam of duplicates and a NaN: split at the median x,
  // the points next to the cut find neighbours in the other half.
  auto c = planeGrid(0.f, 30.f, 0.5f);
  std::mt19937_64 rng(9);
  std::normal_distribution<float> g(0.f, 0.3f);
  for (auto& p : *c) p.z = g(rng);
  for (int i = 0; i < 50; ++i) c->push_back(Point(0.f, -25.f + i, 0.f));
  for (int i = 0; i < 50; ++i) c->push_back(Point(0.f, -25.f + i, 0.f));
  c->push_back(Point(std::numeric_limits<float>::quiet_NaN(), 0.f, 0.f));
  const auto one = meanNeighbourDistances(*c, 16, c->size());
  const auto two = meanNeighbourDistances(*c, 16, 0);
  ASSERT_EQ(one.size(), c->size());
  EXPECT_EQ(two, one);  // exactly: the same k smallest distances, summed in the same order
  EXPECT_EQ(one.back(), -1.0f);
  EXPECT_GT(one.front(), 0.0f);
}

// On every point, and on every 2nd and 12th (sample_points): the same plane, the same rest.
TEST(PlaneRemoval, PlaneGoneObjectKept) {
  auto scene = planeGrid(800, 150, 2);
  const std::size_t plane_points = scene->size();
  auto obj = blob({0, 0, 760}, 5.f, 1500, 2);
  *scene += *obj;
  EXPECT_GT(plane_points, 20000u);
  for (const int sample : {0, 20000, 2000}) {
    PlaneConfig config;
    config.sample_points = sample;
    auto r = removePlanes(*scene, config);
    ASSERT_EQ(r.planes.size(), 1u) << sample;
    const Eigen::Vector4d p = r.planes[0] / r.planes[0].head<3>().norm();
    EXPECT_NEAR(std::abs(p.z()), 1.0, 1e-4) << sample;
    EXPECT_NEAR(std::abs(p.w()), 800.0, 0.1) << sample;
    EXPECT_LT(r.cloud->size(), obj->size() + 10) << sample;
    EXPECT_GT(r.cloud->size(), obj->size() - 10) << sample;
  }
}

// offPlanes: removePlanes' test, for any planes.
TEST(PlaneRemoval, OffPlanesKeepsWhatLiesFartherThanTheDistanceFromEvery) {
  Cloud c;
  for (const float z : {797.5f, 798.5f, 800.f, 801.9f, 802.5f, 600.f, 601.f, 605.f})
    c.push_back(Point(3, 4, z));
  const std::vector<Eigen::Vector4d> planes = {{0, 0, 1, -800}, {0, 0, -1, 600}};
  const auto rest = offPlanes(c, planes, 2.0);
  ASSERT_EQ(rest->size(), 3u);
  EXPECT_FLOAT_EQ((*rest)[0].z, 797.5f);
  EXPECT_FLOAT_EQ((*rest)[1].z, 802.5f);
  EXPECT_FLOAT_EQ((*rest)[2].z, 605.f);
  EXPECT_EQ(offPlanes(c, {}, 2.0)->size(), c.size());
}

TEST(PlaneRemoval, SmallFlatFaceIsNotAFloor) {
  auto small = planeGrid(500, 10, 1);     // a part's face: 441 points
  auto big = blob({0, 0, 450}, 20.f, 3000, 3);  // much more non-planar stuff
  *small += *big;
  auto r = removePlanes(*small, PlaneConfig{});
  EXPECT_TRUE(r.planes.empty());
  EXPECT_EQ(r.cloud->size(), small->size());
}

TEST(Clustering, SeparatedBlobsGiveThatManyClusters) {
  Cloud scene;
  const Eigen::Vector3f centres[] = {{0, 0, 500}, {60, 0, 500}, {0, 60, 500}, {60, 60, 520}};
  for (int i = 0; i < 4; ++i) {
    // Solid cubes of 1 mm spacing, 8 + i points on a side: (8+i)^3 points each.
    const int side = 8 + i;
    for (int x = 0; x < side; ++x)
      for (int y = 0; y < side; ++y)
        for (int z = 0; z < side; ++z)
          scene.push_back(Point(centres[i].x() + x, centres[i].y() + y, centres[i].z() + z));
  }
  ClusterConfig cfg;
  cfg.tolerance_mm = 4.0;
  cfg.min_points = 100;
  auto clusters = clusterEuclidean(scene, cfg);
  ASSERT_EQ(clusters.size(), 4u);
  EXPECT_EQ(clusters[0]->size(), 11u * 11u * 11u);  // largest first
  EXPECT_EQ(clusters[3]->size(), 8u * 8u * 8u);
  cfg.min_points = 1000;
  EXPECT_EQ(clusterEuclidean(scene, cfg).size(), 2u);
}

TEST(Clustering, ParallelComponentsEqualASerialGrowthPointForPoint) {
  // Random chains of points: many components that join only through long, thin paths, the case
  // where a concurrent union of sets could go wrong; compared with PCL's serial growth, written
  // out here by brute force (lowest unvisited seed, everything within the tolerance).
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> box(0.0f, 300.0f), step(-2.0f, 2.0f);
  Cloud scene;
  for (int chain = 0; chain < 60; ++chain) {
    Eigen::Vector3f p(box(rng), box(rng), box(rng) + 500.0f);
    for (int k = 0; k < 80; ++k) {
      scene.push_back(Point(p.x(), p.y(), p.z()));
      p += Eigen::Vector3f(step(rng), step(rng), step(rng));
    }
  }
  std::shuffle(scene.points.begin(), scene.points.end(), rng);
  scene.width = static_cast<std::uint32_t>(scene.size());
  scene.height = 1;
  ClusterConfig cfg;
  cfg.tolerance_mm = 2.5;
  cfg.min_points = 20;
  std::vector<std::vector<int>> expected;
  std::vector<bool> done(scene.size(), false);
  for (std::size_t seed = 0; seed < scene.size(); ++seed) {
    if (done[seed]) continue;
    std::vector<int> queue{static_cast<int>(seed)};
    done[seed] = true;
    for (std::size_t q = 0; q < queue.size(); ++q)
      for (std::size_t j = 0; j < scene.size(); ++j)
        if (!done[j] && (scene[j].getVector3fMap() -
                         scene[static_cast<std::size_t>(queue[q])].getVector3fMap())
                                .squaredNorm() <= 2.5f * 2.5f) {
          done[j] = true;
          queue.push_back(static_cast<int>(j));
        }
    std::sort(queue.begin(), queue.end());
    if (queue.size() >= 20) expected.push_back(queue);
  }
  std::stable_sort(expected.begin(), expected.end(),
                   [](const auto& a, const auto& b) { return a.size() > b.size(); });
  ASSERT_GT(expected.size(), 10u);
  const auto clusters = clusterEuclidean(scene, cfg);
  ASSERT_EQ(clusters.size(), expected.size());
  for (std::size_t c = 0; c < clusters.size(); ++c) {
    ASSERT_EQ(clusters[c]->size(), expected[c].size()) << c;
    for (std::size_t k = 0; k < expected[c].size(); ++k)
      EXPECT_EQ((*clusters[c])[k].getVector3fMap(),
                scene[static_cast<std::size_t>(expected[c][k])].getVector3fMap());
  }
}

TEST(Normals, PlaneNormalsFaceTheCamera) {
  auto plane = planeGrid(700, 20, 1);
  auto n = estimateNormals(*plane, NormalConfig{});
  ASSERT_EQ(n->size(), plane->size());
  for (const auto& q : *n) EXPECT_NEAR(q.normal_z, -1.0f, 1e-3f);
}

TEST(Keypoints, UniformSamplingDensity) {
  auto plane = planeGrid(0, 50, 0.5f);  // 100 x 100 mm
  KeypointConfig cfg;
  cfg.radius_mm = 5.0;
  auto k = sampleKeypoints(*plane, cfg);
  // One keypoint per occupied 5 mm voxel: about (100/5)^2 = 400 (boundary voxels add a row).
  EXPECT_GE(k->size(), 400u);
  EXPECT_LE(k->size(), 441u);
}

TEST(FeaturesMatchingHoughIcp, RecoverAKnownMotion) {
  const Mesh mesh = loadMesh(data("bracket.stl"));
  const auto sample = sampleSurface(mesh, 12000, 3);
  LocalizeConfig cfg;
  const Model model = prepareModel(sample.points, sample.normals, cfg, "bracket");
  ASSERT_GT(model.features.size(), 50u);

  // The scene: what a camera looking along +z sees of an independent sample of the same
  // surface, moved by a known transform.
  const auto T = knownMotion();
  const auto other = sampleSurface(mesh, 20000, 99);
  auto moved = std::make_shared<Cloud>();
  NormalCloud moved_normals;
  for (std::size_t i = 0; i < other.points->size(); ++i) {
    const Eigen::Vector3f q = (T * (*other.points)[i].getVector3fMap().cast<double>()).cast<float>();
    const Eigen::Vector3f n = (T.linear() * (*other.normals)[i].getNormalVector3fMap().cast<double>()).cast<float>();
    moved->push_back(Point(q.x(), q.y(), q.z()));
    moved_normals.push_back(pcl::Normal(n.x(), n.y(), n.z()));
  }
  auto scene = std::make_shared<Cloud>(*moved, visibleFrom(*moved, moved_normals, Eigen::Vector3d::UnitZ(), 1.0));
  ASSERT_GT(scene->size(), 2000u);
  auto normals = estimateNormals(*scene, cfg.normals);
  auto keypoints = sampleKeypoints(*scene, cfg.scene_keypoints);
  auto features = describeShot(keypoints, scene, normals, cfg.shot);
  ASSERT_GT(features.size(), 20u);
  auto matches = matchDescriptors(*model.index, features, cfg.match);
  ASSERT_GT(matches.size(), 10u);
  auto hyps = houghVote(model.features, features, matches, cfg.hough);
  ASSERT_FALSE(hyps.empty());
  // As the pipeline does: refine every hypothesis, verify it, keep the best-scoring one.
  const auto patch = makeScenePatch(scene);
  const auto view = makeSceneView(nullptr, scene, std::nullopt);
  double best = -1;
  IcpResult chosen;
  Hypothesis chosen_h;
  for (const auto& h : hyps) {
    auto icp = refineIcp(model, patch, h.T_init, cfg.icp);
    const auto v = verifyHypothesis(model, icp.T, view, cfg.verify);
    if (icp.converged && v.accepted && v.score > best) {
      best = v.score;
      chosen = icp;
      chosen_h = h;
    }
  }
  ASSERT_GT(best, 0) << "no hypothesis of " << hyps.size() << " passed verification";
  const auto [t, r] = poseError(model, chosen.T, T);
  EXPECT_LT(t, 0.5);
  EXPECT_LT(r, deg2rad(0.5));
  EXPECT_TRUE(composeDetection(chosen.T_icp, chosen_h.T_init).isApprox(chosen.T, 1e-9));  // eq. 18
}

namespace {
/// An organized 320 x 240 view of the bracket at T (the dense sample ray-cast through a
/// pinhole), with a floor `floor_mm` behind the part's origin wherever the part is not.
CloudPtr renderPart(const Mesh& mesh, const Eigen::Isometry3d& T, const Intrinsics& k,
                    double floor_mm) {
  auto organized = std::make_shared<Cloud>(320, 240, Point(NAN, NAN, NAN));
  const auto dense = sampleSurface(mesh, 400000, 5);
  for (const auto& p : *dense.points) {
    const Eigen::Vector3d q = T * p.getVector3fMap().cast<double>();
    const int u = static_cast<int>(std::lround(k.fx * q.x() / q.z() + k.cx));
    const int v = static_cast<int>(std::lround(k.fy * q.y() / q.z() + k.cy));
    if (u < 0 || v < 0 || u >= 320 || v >= 240) continue;
    auto& s = organized->at(u, v);
    if (!std::isfinite(s.z) || q.z() < s.z) s = Point(q.x(), q.y(), q.z());
  }
  for (int v = 0; v < 240; ++v)
    for (int u = 0; u < 320; ++u) {
      auto& s = organized->at(u, v);
      if (std::isfinite(s.z)) continue;
      const double z = T.translation().z() + floor_mm;
      s = Point(static_cast<float>((u - k.cx) / k.fx * z),
                static_cast<float>((v - k.cy) / k.fy * z), static_cast<float>(z));
    }
  return organized;
}
}  // namespace

TEST(Verification, AcceptsTruthRejectsShiftedPose) {
  const Mesh mesh = loadMesh(data("bracket.stl"));
  const auto sample = sampleSurface(mesh, 12000, 3);
  LocalizeConfig cfg;
  const Model model = prepareModel(sample.points, sample.normals, cfg, "bracket");
  // An organized view of the part: ray-cast the dense sample through a pinhole.
  Intrinsics k{700, 700, 159.5, 119.5, 320, 240};
  auto organized = std::make_shared<Cloud>(320, 240, Point(NAN, NAN, NAN));
  const auto T = knownMotion();
  const auto dense = sampleSurface(mesh, 400000, 5);
  for (const auto& p : *dense.points) {
    const Eigen::Vector3d q = T * p.getVector3fMap().cast<double>();
    const int u = static_cast<int>(std::lround(k.fx * q.x() / q.z() + k.cx));
    const int v = static_cast<int>(std::lround(k.fy * q.y() / q.z() + k.cy));
    if (u < 0 || v < 0 || u >= 320 || v >= 240) continue;
    auto& s = organized->at(u, v);
    if (!std::isfinite(s.z) || q.z() < s.z) s = Point(q.x(), q.y(), q.z());
  }
  // The bin floor 40 mm behind the part: what lies beyond the part's edges is seen there.
  for (auto& s : *organized)
    if (!std::isfinite(s.z)) s = Point(NAN, NAN, NAN);
  for (int v = 0; v < 240; ++v)
    for (int u = 0; u < 320; ++u) {
      auto& s = organized->at(u, v);
      if (std::isfinite(s.z)) continue;
      const double z = T.translation().z() + 40.0;
      s = Point(static_cast<float>((u - k.cx) / k.fx * z), static_cast<float>((v - k.cy) / k.fy * z),
                static_cast<float>(z));
    }
  const auto view = makeSceneView(organized, organized, k);
  ASSERT_TRUE(view.organized);
  const auto good = verifyHypothesis(model, T, view, cfg.verify);
  EXPECT_TRUE(good.accepted) << good.reason;
  EXPECT_GT(good.inlier_fraction, 0.9);
  Eigen::Isometry3d shifted = T;
  shifted.translation() += Eigen::Vector3d(6, 0, 0);
  const auto bad = verifyHypothesis(model, shifted, view, cfg.verify);
  EXPECT_FALSE(bad.accepted);
  Eigen::Isometry3d turned = T;
  turned.linear() = T.linear() * Eigen::AngleAxisd(deg2rad(15), Eigen::Vector3d::UnitZ()).toRotationMatrix();
  EXPECT_FALSE(verifyHypothesis(model, turned, view, cfg.verify).accepted);
}

// A pose that puts the part's L-shaped side face into a larger flat face, the rest of it behind
// that face, passes every other test: the side face is fully supported, and the rest is hidden.
// The silhouette test sees the surface go on past the outline and rejects it; the part as it
// lies on a floor still passes.
TEST(Verification, SilhouetteTestRejectsAPoseInsideALargerFace) {
  const Mesh mesh = loadMesh(data("bracket.stl"));
  const auto sample = sampleSurface(mesh, 12000, 3);
  LocalizeConfig cfg;
  cfg.verify.min_coverage = 0.05;  // the side face is a tenth of the surface
  cfg.verify.max_edge_continued = 0.2;
  const Model model = prepareModel(sample.points, sample.normals, cfg, "bracket");
  ASSERT_GT(model.edges.size(), 100u);  // 580 mm of convex edges, one point per 2 mm
  Intrinsics k{700, 700, 159.5, 119.5, 320, 240};
  // Model +y (the side face's normal) towards the camera, that face at z = 500: Rx(-90 deg)
  // maps (x, y, z) to (x, z, -y).
  Eigen::Isometry3d inside = Eigen::Isometry3d::Identity();
  inside.linear() = Eigen::AngleAxisd(deg2rad(-90), Eigen::Vector3d::UnitX()).toRotationMatrix();
  inside.translation() = Eigen::Vector3d(5, -3, 515);
  auto wall = std::make_shared<Cloud>(320, 240);
  for (int v = 0; v < 240; ++v)
    for (int u = 0; u < 320; ++u)
      wall->at(u, v) = Point(static_cast<float>((u - k.cx) / k.fx * 500),
                             static_cast<float>((v - k.cy) / k.fy * 500), 500.0f);
  const auto flat = makeSceneView(wall, wall, k);
  ASSERT_TRUE(flat.organized);
  VerifyConfig off = cfg.verify;
  off.max_edge_continued = 1.0;
  const auto without = verifyHypothesis(model, inside, flat, off);
  EXPECT_TRUE(without.accepted) << without.reason;  // the case this test guards
  EXPECT_GT(without.inlier_fraction, 0.95);
  const auto with = verifyHypothesis(model, inside, flat, cfg.verify);
  EXPECT_FALSE(with.accepted);
  EXPECT_NE(with.reason.find("silhouette"), std::string::npos) << with.reason;
  EXPECT_GT(with.edges_continued, with.edges_judged / 2);
  // The part itself at that pose, in front of a floor 40 mm behind its origin: the surface
  // ends at its outline.
  const auto view =
      makeSceneView(renderPart(mesh, inside, k, 40.0), renderPart(mesh, inside, k, 40.0), k);
  const auto lying = verifyHypothesis(model, inside, view, cfg.verify);
  EXPECT_TRUE(lying.accepted) << lying.reason;
  EXPECT_GE(lying.edges_judged, 8);
  EXPECT_LE(10 * lying.edges_continued, lying.edges_judged);
  const auto truth = verifyHypothesis(
      model, knownMotion(), makeSceneView(renderPart(mesh, knownMotion(), k, 40.0), nullptr, k),
      cfg.verify);
  EXPECT_TRUE(truth.accepted) << truth.reason;
}

TEST(Intrinsics, EstimatedFromAnOrganizedGrid) {
  Intrinsics k{525, 530, 319.5, 239.5, 640, 480};
  Cloud c(640, 480, Point(NAN, NAN, NAN));
  for (int v = 0; v < 480; ++v)
    for (int u = 0; u < 640; ++u) {
      const double z = 800 + 0.1 * u;
      c.at(u, v) = Point(static_cast<float>((u - k.cx) / k.fx * z), static_cast<float>((v - k.cy) / k.fy * z),
                         static_cast<float>(z));
    }
  const auto e = estimateIntrinsics(c);
  ASSERT_TRUE(e);
  EXPECT_NEAR(e->fx, 525, 0.05);
  EXPECT_NEAR(e->fy, 530, 0.05);
  EXPECT_NEAR(e->cx, 319.5, 0.05);
  Cloud flat = c;
  flat.width = static_cast<unsigned>(flat.size());
  flat.height = 1;
  EXPECT_FALSE(estimateIntrinsics(flat));
}

TEST(Ranking, DuplicatesMergedBestFirst) {
  const Mesh mesh = loadMesh(data("bracket.stl"));
  const auto sample = sampleSurface(mesh, 5000, 3);
  LocalizeConfig cfg;
  const Model model = prepareModel(sample.points, sample.normals, cfg, "bracket");
  std::vector<Detection> acc(3), rej;
  acc[0].score = 0.3;
  acc[1].score = 0.5;
  acc[1].T_cam_obj.translation() = Eigen::Vector3d(1, 0, 0);  // same part as acc[0]
  acc[2].score = 0.4;
  acc[2].T_cam_obj.translation() = Eigen::Vector3d(200, 0, 0);
  rankDetections(acc, rej, model, cfg.rank);
  ASSERT_EQ(acc.size(), 2u);
  EXPECT_DOUBLE_EQ(acc[0].score, 0.5);
  EXPECT_DOUBLE_EQ(acc[1].score, 0.4);
  ASSERT_EQ(rej.size(), 1u);
  EXPECT_DOUBLE_EQ(rej[0].score, 0.3);
}

// Two accepted detections whose parts would overlap (rigid parts cannot) lose the weaker one,
// or both when they score alike; parts side by side, touching, are both kept.
TEST(Ranking, OverlappingPartsLoseTheWeakerOrBoth) {
  const Mesh mesh = loadMesh(data("bracket.stl"));
  const auto sample = sampleSurface(mesh, 5000, 3);
  LocalizeConfig cfg;
  cfg.rank.max_interpenetration = 0.03;
  const Model model = prepareModel(sample.points, sample.normals, cfg, "bracket");
  const auto make = [](double score, const Eigen::Vector3d& t) {
    Detection d;
    d.score = score;
    d.accepted = true;
    d.T_cam_obj.translation() = t;
    return d;
  };
  // 25 mm along the 60 mm arm: not a duplicate (merge: 0.3 x 78 mm), but the arms overlap.
  // 31 mm across the 30 mm width: beside it.
  std::vector<Detection> acc{make(0.5, {0, 0, 0}), make(0.3, {25, 0, 0}), make(0.45, {0, 31, 0})},
      rej;
  rankDetections(acc, rej, model, cfg.rank);
  ASSERT_EQ(acc.size(), 2u);
  EXPECT_DOUBLE_EQ(acc[0].score, 0.5);
  EXPECT_DOUBLE_EQ(acc[1].score, 0.45);
  ASSERT_EQ(rej.size(), 1u);
  EXPECT_NE(rej[0].reason.find("overlap"), std::string::npos) << rej[0].reason;
  // Nearly as good (0.45 >= 0.8 x 0.5): neither pose can be trusted.
  acc = {make(0.5, {0, 0, 0}), make(0.45, {25, 0, 0})};
  rej.clear();
  rankDetections(acc, rej, model, cfg.rank);
  EXPECT_TRUE(acc.empty());
  EXPECT_EQ(rej.size(), 2u);
  // The test off: all kept.
  cfg.rank.max_interpenetration = 1.0;
  acc = {make(0.5, {0, 0, 0}), make(0.3, {25, 0, 0})};
  rej.clear();
  rankDetections(acc, rej, model, cfg.rank);
  EXPECT_EQ(acc.size(), 2u);
}

// visibleFrom's z-buffer (an image over the sample's extent, or a hash of cells when the points
// lie too far apart for one) against the definition, point by point: the front-facing points
// within one cell of the nearest front-facing depth in their cell.
TEST(Visibility, ZBufferKeepsTheFrontFacingPointsNearTheNearestDepthOfTheirCell) {
  const auto mesh = loadMesh(data("bracket.stl"));
  const auto sample = sampleSurface(mesh, 8000, 3);
  Cloud points = *sample.points;
  NormalCloud normals = *sample.normals;
  ASSERT_GT(points.size(), 1000u);
  const auto reference = [&](const Eigen::Vector3d& view, double cell) {
    const Eigen::Vector3d a = view.unitOrthogonal(), b = view.cross(a);
    std::map<std::pair<long, long>, double> nearest;
    std::vector<std::pair<long, long>> cell_of(points.size());
    std::vector<char> front(points.size(), 0);
    for (std::size_t i = 0; i < points.size(); ++i) {
      const Eigen::Vector3d p = points[i].getVector3fMap().cast<double>();
      front[i] = normals[i].getNormalVector3fMap().cast<double>().dot(view) < -0.05;
      if (!front[i]) continue;
      cell_of[i] = {static_cast<long>(std::floor(p.dot(a) / cell)),
                    static_cast<long>(std::floor(p.dot(b) / cell))};
      auto [it, inserted] = nearest.try_emplace(cell_of[i], p.dot(view));
      if (!inserted) it->second = std::min(it->second, p.dot(view));
    }
    pcl::Indices out;
    for (std::size_t i = 0; i < points.size(); ++i)
      if (front[i] &&
          points[i].getVector3fMap().cast<double>().dot(view) <= nearest[cell_of[i]] + cell)
        out.push_back(static_cast<int>(i));
    return out;
  };
  std::mt19937 rng(4);
  std::normal_distribution<double> g;
  for (const bool spread : {false, true}) {
    if (spread)  // a few points 50 m away: too wide an extent for an image of cells
      for (std::size_t i = 0; i < points.size(); i += 500) points[i].x += 50000.0f;
    std::size_t kept = 0;
    for (int k = 0; k < 20; ++k) {
      const Eigen::Vector3d view = Eigen::Vector3d(g(rng), g(rng), g(rng)).normalized();
      for (const double cell : {1.0, 3.0}) {
        const auto got = visibleFrom(points, normals, view, cell);
        EXPECT_EQ(got, reference(view, cell)) << "spread " << spread << " cell " << cell;
        kept += got.size();
      }
    }
    EXPECT_GT(kept, 40 * points.size() / 5);  // about a third is in view
    EXPECT_LT(kept, 40 * points.size());
  }
}

// visibleOnMesh against ray casting (Moller & Trumbore 1997, "Fast, minimum storage ray-triangle
// intersection"): a front-facing point is seen when the segment from it to the camera crosses
// no triangle. On 20 poses of the bracket, whose upright plate shades its base, the render may
// disagree only within half a pixel of an occluding edge: 58 of 76,523 front-facing points
// when written. The 3 mm z-buffer the ICP used before disagreed on 24,337: it also hides the
// deeper points of each cell on a steep face.
TEST(Visibility, MeshRenderAgreesWithRayCastingAndBeatsTheZBuffer) {
  const auto mesh = loadMesh(data("bracket.stl"));
  const auto sample = sampleSurface(mesh, 8000, 3);
  const Cloud& points = *sample.points;
  const NormalCloud& normals = *sample.normals;
  const auto crosses = [](const Eigen::Vector3d& o, const Eigen::Vector3d& d,
                          const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                          const Eigen::Vector3d& c) {
    const Eigen::Vector3d e1 = b - a, e2 = c - a, h = d.cross(e2);
    const double det = e1.dot(h);
    if (std::abs(det) < 1e-12) return false;
    const Eigen::Vector3d s = o - a;
    const double u = s.dot(h) / det;
    const Eigen::Vector3d q = s.cross(e1);
    const double v = d.dot(q) / det, t = e2.dot(q) / det;
    return u >= 0 && v >= 0 && u + v <= 1 && t > 0 && t < 1;
  };
  std::mt19937 rng(9);
  std::normal_distribution<double> g;
  std::uniform_real_distribution<double> depth(600, 1000);
  std::size_t front = 0, shaded = 0, render_wrong = 0, zbuffer_wrong = 0;
  for (int k = 0; k < 20; ++k) {
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = Eigen::Quaterniond(g(rng), g(rng), g(rng), g(rng)).normalized().toRotationMatrix();
    T.translation() = Eigen::Vector3d(20.0 * g(rng), 20.0 * g(rng), depth(rng));
    std::vector<Eigen::Vector3d> v;
    for (const auto& x : mesh.vertices) v.push_back(T * x.cast<double>());
    const auto seen = visibleOnMesh(points, normals, mesh, T, 0.35);
    const Eigen::Vector3d view = T.linear().transpose() * T.translation().normalized();
    const auto zbuffer = visibleFrom(points, normals, view, 3.0);
    for (std::size_t i = 0; i < points.size(); ++i) {
      const Eigen::Vector3d p = T * points[i].getVector3fMap().cast<double>();
      const Eigen::Vector3d n = T.linear() * normals[i].getNormalVector3fMap().cast<double>();
      if (!(-n.dot(p) / p.norm() > 0.05)) continue;  // back, or too grazing to matter
      ++front;
      const Eigen::Vector3d o = p + 0.01 * n;
      bool hidden = false;
      for (const auto& t : mesh.triangles)
        hidden =
            hidden || crosses(o, -o, v[static_cast<std::size_t>(t[0])],
                              v[static_cast<std::size_t>(t[1])], v[static_cast<std::size_t>(t[2])]);
      shaded += hidden;
      const int idx = static_cast<int>(i);
      render_wrong += hidden == std::binary_search(seen.begin(), seen.end(), idx);
      zbuffer_wrong += hidden == std::binary_search(zbuffer.begin(), zbuffer.end(), idx);
    }
  }
  ASSERT_GT(front, 40000u);
  EXPECT_GT(shaded, front / 50);  // the plate shades its base in some of the poses
  EXPECT_LT(render_wrong, front / 500) << "of " << front;
  EXPECT_GT(zbuffer_wrong, 50 * render_wrong) << "of " << front;
  // A part across the camera's plane is not rendered: nothing is seen.
  Eigen::Isometry3d behind = Eigen::Isometry3d::Identity();
  behind.translation() = Eigen::Vector3d(0, 0, 10);
  EXPECT_TRUE(visibleOnMesh(points, normals, mesh, behind, 0.35).empty());
  EXPECT_TRUE(visibleOnMesh(points, normals, Mesh{}, Eigen::Isometry3d::Identity(), 0.35).empty());
}
