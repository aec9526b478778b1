// The bin taught from its empty capture (stages/bin.hpp): its floor and walls against the
// synthetic bin's truth, the captures it refuses, and the floor of a frame whose parts show a
// face larger than the floor they leave visible.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "app/app_config.hpp"
#include "app/model_io.hpp"
#include "calib/teach.hpp"
#include "cloud/mesh.hpp"
#include "core/pose.hpp"
#include "sim/synth.hpp"
#include "stages/bin.hpp"
#include "stages/localize.hpp"

using namespace binpick;

namespace {
namespace fs = std::filesystem;
constexpr double kPi = 3.14159265358979323846;

std::string data(const std::string& f) { return std::string(BINPICK_TEST_DATA_DIR) + "/" + f; }

double angleDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return rad2deg(std::acos(std::clamp(a.normalized().dot(b.normalized()), -1.0, 1.0)));
}

/// The synthetic bin's floor and walls in its camera frame (normals as BinModel's), with the
/// floor's corners, moved by `T` (points p -> T p).
struct TruthBin {
  BinPlane floor;
  std::vector<BinPlane> walls;
  std::vector<Eigen::Vector3d> corners;
};
TruthBin truthBin(const SynthScene& s, const BinGeometry& g,
                  const Eigen::Isometry3d& T = Eigen::Isometry3d::Identity()) {
  const Eigen::Isometry3d M = T * s.T_cam_world;
  const auto plane = [&](const Eigen::Vector3d& n_world, const Eigen::Vector3d& p_world) {
    BinPlane p;
    p.normal = M.linear() * n_world;
    p.d = -p.normal.dot(M * p_world);
    return p;
  };
  const double X = g.inner_length_mm / 2, Y = g.inner_width_mm / 2;
  TruthBin t;
  t.floor = plane({0, 0, 1}, {0, 0, 0});
  t.walls = {plane({-1, 0, 0}, {X, 0, 0}), plane({1, 0, 0}, {-X, 0, 0}),
             plane({0, -1, 0}, {0, Y, 0}), plane({0, 1, 0}, {0, -Y, 0})};
  for (double x : {-X, X})
    for (double y : {-Y, Y}) t.corners.push_back(M * Eigen::Vector3d(x, y, 0));
  return t;
}

/// Every taught plane is a true one: the floor within 0.5 mm at the floor's corners and
/// 0.2 deg, each wall within 1 mm of its true plane (at the floor's corners) and 0.5 deg, all
/// four different walls.
void expectTruth(const BinModel& bin, const TruthBin& t) {
  ASSERT_TRUE(bin.taught());
  EXPECT_LT(angleDeg(bin.floor.normal, t.floor.normal), 0.2);
  for (const auto& c : t.corners) EXPECT_LT(std::abs(bin.floor.distance(c)), 0.5) << c.transpose();
  std::vector<int> matched;
  for (const BinPlane* w : bin.walls()) {
    int best = -1;
    for (int k = 0; k < 4; ++k)
      if (angleDeg(w->normal, t.walls[static_cast<std::size_t>(k)].normal) < 0.5) best = k;
    ASSERT_GE(best, 0) << "a taught wall is none of the true ones: " << w->normal.transpose();
    matched.push_back(best);
    const BinPlane& truth = t.walls[static_cast<std::size_t>(best)];
    for (const auto& c : t.corners)
      EXPECT_LT(std::abs(w->distance(c) - truth.distance(c)), 1.0) << "wall " << best;
  }
  std::sort(matched.begin(), matched.end());
  EXPECT_EQ(std::unique(matched.begin(), matched.end()), matched.end()) << "a wall taught twice";
  // 1 and 2 face each other, 3 and 4 too, and the pairs cross.
  EXPECT_LT(bin.wall_1.normal.dot(bin.wall_2.normal), -0.999);
  EXPECT_LT(bin.wall_3.normal.dot(bin.wall_4.normal), -0.999);
  EXPECT_LT(std::abs(bin.wall_1.normal.dot(bin.wall_3.normal)), 0.01);
}

SynthConfig binConfig(int downscale) {
  SynthConfig sc;
  sc.downscale = downscale;
  return sc;
}

/// Three rows of eight brackets lying on their long arm side by side, 6 mm apart, from wall to
/// wall, the frame cropped to the rows (NaN beyond 54 mm from the bin's axis): the tops of their
/// long arms, 8 mm above the floor and coplanar, hold more points than the floor they leave
/// visible.
SynthScene coplanarScene(const Mesh& mesh, int downscale) {
  SynthConfig sc = binConfig(downscale);
  std::vector<Eigen::Isometry3d> poses;
  const Eigen::AlignedBox3f box = meshBounds(mesh);
  const Eigen::Vector3d mid = box.center().cast<double>();
  for (int i = 0; i < 8; ++i)
    for (int j = -1; j <= 1; ++j) {
      // Every other one turned by 180 deg about the vertical.
      Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
      T.linear() =
          Eigen::AngleAxisd((i + j) % 2 ? kPi : 0.0, Eigen::Vector3d::UnitZ()).toRotationMatrix();
      const Eigen::Vector3d c = T.linear() * mid;
      T.translation() = Eigen::Vector3d(66.0 * (i - 3.5) - c.x(), 36.0 * j - c.y(), -box.min().z());
      poses.push_back(T);
    }
  SynthScene s = renderScene(mesh, poses, sc);
  const Eigen::Isometry3d T_world_cam = s.T_cam_world.inverse();
  const float nan = std::numeric_limits<float>::quiet_NaN();
  for (auto& p : *s.cloud) {
    if (!pcl::isFinite(p)) continue;
    const Eigen::Vector3d w = T_world_cam * p.getVector3fMap().cast<double>();
    if (std::abs(w.y()) > 54.0) p.x = p.y = p.z = nan;
  }
  return s;
}

BinModel teachSynthetic(int downscale) {
  return teachBin(*renderEmptyBin(binConfig(downscale)).cloud);
}

int foundParts(const LocalizeResult& r, const SynthScene& s, const Model& model) {
  int found = 0;
  for (const auto& inst : s.instances)
    for (const auto& d : r.detections) {
      const auto [t, rot] = poseError(model.symmetry, d.T_cam_obj, inst.T_cam_obj);
      if (t <= 1.0 && rot <= deg2rad(1.0)) {
        ++found;
        break;
      }
    }
  return found;
}
}  // namespace

TEST(Bin, TeachesTheFloorAndWallsOfTheEmptyBin) {
  for (const int ds : {1, 3}) {
    SCOPED_TRACE("downscale " + std::to_string(ds));
    const SynthConfig sc = binConfig(ds);
    const SynthScene s = renderEmptyBin(sc);
    TeachBinReport rep;
    const BinModel bin = teachBin(*s.cloud, {}, &rep);
    expectTruth(bin, truthBin(s, sc.bin));
    std::printf(
        "downscale %d: spacing %.3f mm, floor %zu points (RMS %.3f mm), d %.4f mm, "
        "%.4f deg off\n",
        ds, rep.spacing_mm, rep.floor_points, rep.floor_rms_mm, bin.floor.d,
        angleDeg(bin.floor.normal, Eigen::Vector3d(0, 0, -1)));
    // The inside box: inside the walls, from below the floor (1000 mm) to above the rim.
    EXPECT_NEAR(bin.wall_height_mm, sc.bin.wall_height_mm, 2.0);
    EXPECT_GT(bin.inside_max.z(), 1000.0);
    EXPECT_LT(bin.inside_max.z(), 1000.0 + 3 * bin.margin_mm);
    EXPECT_LT(bin.inside_min.z(), 1000.0 - sc.bin.wall_height_mm);
    EXPECT_LT(bin.inside_max.x(), sc.bin.inner_length_mm / 2);
    EXPECT_GT(bin.inside_max.x(), sc.bin.inner_length_mm / 2 - 3 * bin.margin_mm);
    EXPECT_LT(bin.inside_max.y(), sc.bin.inner_width_mm / 2);
    EXPECT_EQ(rep.raised_points, 0u);
  }
}

// The camera turned 12 deg about its x axis and 5 about y: the same bin, seen obliquely.
TEST(Bin, TeachesABinSeenObliquely) {
  const SynthConfig sc = binConfig(2);
  SynthScene s = renderEmptyBin(sc);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = (Eigen::AngleAxisd(deg2rad(12.0), Eigen::Vector3d::UnitX()) *
                Eigen::AngleAxisd(deg2rad(5.0), Eigen::Vector3d::UnitY()))
                   .toRotationMatrix();
  T.translation() = Eigen::Vector3d(10, -20, 30);
  for (auto& p : *s.cloud)
    if (pcl::isFinite(p))
      p.getVector3fMap() = (T * p.getVector3fMap().cast<double>()).cast<float>();
  const BinModel bin = teachBin(*s.cloud);
  expectTruth(bin, truthBin(s, sc.bin, T));
}

TEST(Bin, RefusesACaptureWithPartsInIt) {
  SynthConfig sc = binConfig(3);
  sc.count = 5;
  const SynthScene s = synthesizeScene(loadMesh(data("bracket.stl")), sc);
  try {
    teachBin(*s.cloud);
    FAIL() << "a bin with five parts was taught";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("parts in the empty bin"), std::string::npos) << e.what();
  }
  // One part: still refused.
  sc.count = 1;
  const SynthScene one = synthesizeScene(loadMesh(data("bracket.stl")), sc);
  EXPECT_THROW(teachBin(*one.cloud), std::invalid_argument) << "a bin with one part was taught";
}

TEST(Bin, RefusesACaptureWithoutFloorOrWalls) {
  // Refused with a message that says `what` (or `other`).
  const auto refused = [](const Cloud& c, const std::string& what, const std::string& other = "") {
    try {
      teachBin(c);
      ADD_FAILURE() << "taught a bin from a cloud that has none (" << what << ")";
    } catch (const std::invalid_argument& e) {
      const std::string m = e.what();
      EXPECT_TRUE(m.find(what) != std::string::npos ||
                  (!other.empty() && m.find(other) != std::string::npos))
          << m;
    }
  };
  refused(Cloud(), "no finite point");
  const float nan = std::numeric_limits<float>::quiet_NaN();
  refused(Cloud(64, 48, Point(nan, nan, nan)), "no finite point");

  // Points spread evenly through a cube 1 m from the camera: no plane holds many.
  Cloud random;
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(-150.0f, 150.0f);
  for (int i = 0; i < 20000; ++i) random.push_back(Point(u(rng), u(rng), 1000.0f + u(rng)));
  refused(random, "no floor");

  // A single part, its surface sampled: its largest face holds a floor's share of the points,
  // but no bin stands around it.
  const SurfaceSample part = sampleSurface(loadMesh(data("bracket.stl")), 20000);
  Cloud single;
  for (const auto& p : *part.points) single.push_back(Point(p.x, p.y, p.z + 1000.0f));
  refused(single, "no floor", "fewer than 4 walls");

  // The empty bin's floor only.
  const SynthScene s = renderEmptyBin(binConfig(3));
  Cloud floor = *s.cloud;
  for (auto& p : floor)
    if (pcl::isFinite(p) && p.z < 999.0f) p.x = p.y = p.z = nan;
  refused(floor, "fewer than 4 walls");
}

// The failure and the fix: parts whose coplanar faces outnumber the visible floor. Without the
// bin, the largest plane is the parts' face, 8 mm above the floor; with it, the floor refined
// near the taught one is the floor.
TEST(Bin, FloorOfAFrameIsTheTaughtOneNotThePartsCoplanarFaces) {
  const auto cfg = loadAppConfig(data("../../config/bin_mm.yaml"));
  const SynthScene s = coplanarScene(loadMesh(data("bracket.stl")), 2);
  BinConfig bin = cfg.localize.bin;
  bin.model = teachSynthetic(2);
  const CloudPtr cropped = cropBox(*s.cloud, cfg.localize.crop_box);

  const PlaneRemovalResult largest = removePlanes(*cropped, cfg.localize.plane);
  ASSERT_EQ(largest.planes.size(), 1u);
  BinPlane face{largest.planes[0].head<3>(), largest.planes[0].w()};
  if (face.normal.z() > 0) face = BinPlane{-face.normal, -face.d};
  const Eigen::Vector3d below_centre(0, 0, 1000);  // the floor under the camera
  std::printf("without the bin: plane %.2f mm above the floor\n", face.distance(below_centre) * -1);
  EXPECT_NEAR(-face.distance(below_centre), 8.0, 0.5) << "the largest plane is not the parts' face";

  const PlaneRemovalResult refined = removeBinFloor(
      *cropToBin(*s.cloud, bin.model, cfg.localize.crop_box), bin, cfg.localize.plane);
  ASSERT_EQ(refined.planes.size(), 1u);
  EXPECT_TRUE(refined.floor_refined);
  const BinPlane floor{refined.planes[0].head<3>(), refined.planes[0].w()};
  for (const auto& c : truthBin(s, binConfig(2).bin).corners)
    EXPECT_LT(std::abs(floor.distance(c)), 0.5);
  EXPECT_LT(angleDeg(floor.normal, Eigen::Vector3d(0, 0, -1)), 0.2);
}

// No point near the taught floor (the frame shows only what stands above it): the taught floor.
TEST(Bin, TaughtFloorServesWhenTheFrameShowsNoneNearIt) {
  const BinModel taught = teachSynthetic(3);
  SynthScene s = renderEmptyBin(binConfig(3));
  const float nan = std::numeric_limits<float>::quiet_NaN();
  for (auto& p : *s.cloud)
    if (pcl::isFinite(p) && p.z > 990.0f) p.x = p.y = p.z = nan;
  BinConfig bin;
  bin.model = taught;
  const PlaneRemovalResult r = removeBinFloor(*s.cloud, bin, PlaneConfig{});
  ASSERT_EQ(r.planes.size(), 1u);
  EXPECT_FALSE(r.floor_refined);
  EXPECT_TRUE(r.planes[0].isApprox(taught.floor.coefficients()));
  // The walls stay: removeBinFloor removes the floor only, the crop removes the walls.
  const auto finite = [](const Cloud& c) {
    return std::count_if(c.begin(), c.end(), [](const Point& p) { return pcl::isFinite(p); });
  };
  EXPECT_EQ(finite(*r.cloud), finite(*s.cloud));
  EXPECT_TRUE(cropToBin(*s.cloud, taught, CropBoxConfig{})->empty())
      << "wall points inside the taught bin";
}

// The localization of that frame: with the taught bin it finds the parts; without it, the
// parts' face is removed as the floor and their true poses lie through it.
TEST(Bin, PartsWithCoplanarFacesAreLocalizedWithTheTaughtBin) {
  auto cfg = loadAppConfig(data("../../config/bin_mm.yaml"));
  const Mesh mesh = loadMesh(data("bracket.stl"));
  const SynthScene s = coplanarScene(mesh, 2);
  const Model model = loadModel(data("bracket.stl"), Units::Millimetres, cfg.localize);
  const LocalizeResult without = localize(s.cloud, model, cfg.localize);
  cfg.localize.bin.model = teachSynthetic(2);
  const LocalizeResult with = localize(s.cloud, model, cfg.localize);
  const int found_without = foundParts(without, s, model);
  const int found_with = foundParts(with, s, model);
  std::printf(
      "24 brackets side by side: %d found with the taught bin (%zu accepted), %d without "
      "(%zu accepted)\n",
      found_with, with.detections.size(), found_without, without.detections.size());
  EXPECT_GE(found_with, 22);
  for (const auto& d : with.detections) {
    double nearest = INFINITY;
    for (const auto& inst : s.instances)
      nearest = std::min(nearest, poseError(model.symmetry, d.T_cam_obj, inst.T_cam_obj).first);
    EXPECT_LE(nearest, 5.0) << "an accepted detection is not on any part";
  }
  EXPECT_LE(found_without, 2) << "the parts' face is no longer the largest plane";
}

// The bin file: written with comments, read back by a cell config's localize.bin.file.
TEST(Bin, BinFileIsReadByTheCellConfig) {
  const fs::path dir = fs::path(::testing::TempDir()) / "binpick_bin_file";
  fs::remove_all(dir);
  fs::create_directories(dir);
  const BinModel bin = teachSynthetic(3);
  writeBinYaml(dir / "bin.yaml", bin, "empty.pcd", TeachBinReport{});
  EXPECT_FALSE(fs::exists(dir / "bin.yaml.tmp"));
  std::ofstream(dir / "cell.yaml")
      << "base: " << fs::absolute(data("../../config/bin_mm.yaml")).string()
      << "\nlocalize:\n  bin:\n    file: bin.yaml\n";
  const AppConfig c = loadAppConfig((dir / "cell.yaml").string());
  ASSERT_TRUE(c.localize.bin.model.taught());
  EXPECT_TRUE(c.localize.bin.model.floor.coefficients().isApprox(bin.floor.coefficients(), 1e-5));
  EXPECT_TRUE(c.localize.bin.model.wall_4.coefficients().isApprox(bin.wall_4.coefficients(), 1e-5));
  EXPECT_TRUE(c.localize.bin.model.inside_min.isApprox(bin.inside_min, 1e-5));

  // A bad normal in the file: refused naming the file and the key.
  {
    std::ifstream in(dir / "bin.yaml");
    std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    const auto at = text.find("normal: [", text.find("wall_3:"));
    text.replace(at, text.find(']', at) - at + 1, "normal: [0.5, 0, 0]");
    std::ofstream(dir / "bin.yaml") << text;
  }
  try {
    loadAppConfig((dir / "cell.yaml").string());
    FAIL() << "a wall normal of length 0.5 was accepted";
  } catch (const ConfigError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("bin.yaml"), std::string::npos) << what;
    EXPECT_NE(what.find("localize.bin.wall_3.normal"), std::string::npos) << what;
  }
  std::ofstream(dir / "bin.yaml") << "floor: {}\n";
  EXPECT_THROW(loadAppConfig((dir / "cell.yaml").string()), ConfigError);
  // Inline keys of a taught bin need all four walls.
  std::ofstream(dir / "inline.yaml") << "localize:\n  bin:\n    floor:\n      normal: [0, 0, -1]\n"
                                        "      d: 1000\n";
  try {
    loadAppConfig((dir / "inline.yaml").string());
    FAIL() << "a taught bin without walls was accepted";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("localize.bin.wall_1.normal"), std::string::npos)
        << e.what();
  }
}
