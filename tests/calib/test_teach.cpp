// Teaching, the cell config fragment, and the whole chain end to end through the CLI:
// calibrate -> teach -> locate -> pick pose in the robot base.
#include <gtest/gtest.h>
#include <pcl/kdtree/kdtree_flann.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "app/app_config.hpp"
#include "calib/calibration.hpp"
#include "cloud/cloud_io.hpp"
#include "cloud/mesh.hpp"
#include "app/report.hpp"
#include "calib/teach.hpp"
#include "support/run_process.hpp"
#include "sim/synth.hpp"

using namespace binpick;
namespace fs = std::filesystem;

namespace {
std::string data(const std::string& f) { return std::string(BINPICK_TEST_DATA_DIR) + "/" + f; }

fs::path tmpDir(const std::string& name) {
  auto d = fs::temp_directory_path() / ("binpick_teach_" + std::to_string(::getpid())) / name;
  fs::create_directories(d);
  return d;
}

using binpick::testing::runCli;

LocalizeConfig binConfig() { return loadAppConfig(data("../../config/bin_bracket.yaml")).localize; }

/// One bracket alone in the bin, and the same part moved and turned on the floor (same face
/// down, so that the taught view is what the camera sees again).
struct TwoScenes {
  Mesh mesh;
  SynthConfig cfg;
  Eigen::Isometry3d T_world_1, T_world_2;
  SynthScene teach, later;
};
/// Drop seed 3 stands the bracket on one arm (the camera sees one flat rectangle); seeds 1, 4
/// and 6 lay it on its side (the L outline, the pose it mostly comes to rest in).
TwoScenes twoScenes(std::uint32_t seed = 3, int downscale = 2) {
  TwoScenes s;
  s.mesh = loadMesh(data("bracket.stl"));
  s.cfg.count = 1;
  s.cfg.seed = seed;
  s.cfg.downscale = downscale;
  s.T_world_1 = dropParts(s.mesh, s.cfg).at(0);
  const Eigen::Vector3d p = s.T_world_1.translation();
  const Eigen::Vector3d towards_centre(p.x() > 0 ? -70.0 : 70.0, p.y() > 0 ? -45.0 : 45.0, 0.0);
  s.T_world_2 = Eigen::Translation3d(p + towards_centre) *
                Eigen::AngleAxisd(deg2rad(35.0), Eigen::Vector3d::UnitZ()) *
                Eigen::Translation3d(-p) * s.T_world_1;
  s.teach = renderScene(s.mesh, {s.T_world_1}, s.cfg);
  SynthConfig later = s.cfg;
  later.seed = 4;  // other depth noise
  s.later = renderScene(s.mesh, {s.T_world_2}, later);
  return s;
}
}  // namespace

TEST(Teach, KeepsThePartAndNothingElse) {
  const TwoScenes s = twoScenes();
  const TeachExtraction t = extractPart(*s.teach.cloud, binConfig());
  ASSERT_TRUE(t.part);
  EXPECT_GE(t.clusters, 1u);
  EXPECT_GT(t.part->size(), 1000u);
  // Every kept point lies on the part's surface (no floor, no wall).
  const auto sample = sampleSurface(s.mesh, 200000, 1);
  CloudPtr surface(new Cloud);
  for (const auto& p : *sample.points) {
    const Eigen::Vector3f q = (s.teach.instances[0].T_cam_obj.cast<float>() * p.getVector3fMap());
    surface->push_back(Point(q.x(), q.y(), q.z()));
  }
  pcl::KdTreeFLANN<Point> tree;
  tree.setInputCloud(surface);
  std::size_t far = 0;
  for (const auto& p : *t.part) {
    pcl::Indices i(1);
    std::vector<float> d(1);
    tree.nearestKSearch(p, 1, i, d);
    far += std::sqrt(d[0]) > 1.5;
  }
  EXPECT_LT(static_cast<double>(far) / t.part->size(), 0.01);
  const auto png = tmpDir("pic") / "kept.png";
  writeTeachPicture(png, *s.teach.cloud, *t.part, "kept");
  EXPECT_GT(fs::file_size(png), 1000u);
}

TEST(Teach, WarnsWhenTheTaughtViewIsOneFlatFace) {
  const TwoScenes standing = twoScenes(3);  // one rectangle: ambiguous in-plane rotation
  const TeachExtraction flat = extractPart(*standing.teach.cloud, binConfig());
  ASSERT_FALSE(flat.warnings.empty());
  EXPECT_NE(flat.warnings.back().find("nearly flat"), std::string::npos) << flat.warnings.back();
  // The measure itself: a flat patch has none, two faces at right angles have their extent.
  Cloud plane, corner;
  for (int i = 0; i < 30; ++i)
    for (int j = 0; j < 30; ++j) {
      plane.push_back(Point(static_cast<float>(i), static_cast<float>(j), 1000.0f));
      corner.push_back(Point(static_cast<float>(i), static_cast<float>(j), 1000.0f));
      corner.push_back(Point(static_cast<float>(i), 0.0f, 1000.0f - static_cast<float>(j)));
    }
  EXPECT_LT(viewThickness(plane), 1e-3);
  EXPECT_GT(viewThickness(corner), 10.0);
}

TEST(Teach, EmptyCropIsExplained) {
  Cloud c(4, 4, Point(0, 0, 5000));
  const auto msg = [&] {
    try {
      extractPart(c, binConfig());
    } catch (const std::exception& e) {
      return std::string(e.what());
    }
    return std::string();
  }();
  EXPECT_NE(msg.find("crop box"), std::string::npos) << msg;
}

TEST(Teach, ReferencePosesFollowEquation17) {
  Eigen::Isometry3d T_rob_cam = Eigen::Isometry3d::Identity();
  T_rob_cam.linear() = zyxToRotation(Eigen::Vector3d(deg2rad(179), deg2rad(1), deg2rad(-2)));
  T_rob_cam.translation() << 800, 5, 600;
  const Eigen::Isometry3d T_rob_ref = pvarToPose(PVar{650000, -20000, -380000, 1800000, 0, 450000});
  const TaughtReference c = referenceFromCapture("m.pcd", T_rob_cam, T_rob_ref);
  EXPECT_LT(translationDistance(T_rob_cam * c.T_cam_ref, T_rob_ref), 1e-9);
  // A mesh: with a perfect detection T_cam_obj the pick is the grasp on the part.
  Eigen::Isometry3d G = Eigen::Isometry3d::Identity();
  G.translation() << 5, 10, 3;
  const TaughtReference m = referenceFromMesh("part.stl", T_rob_cam, G);
  Detection d;
  d.T_cam_obj =
      Eigen::Translation3d(30, -20, 950) * Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitZ());
  const Eigen::Isometry3d pick = pickPose(PickFrames{T_rob_cam, m.T_rob_ref}, d.T_cam_obj);
  EXPECT_LT(translationDistance(pick, T_rob_cam * d.T_cam_obj * G), 1e-9);
  EXPECT_LT(rotationDistance(pick, T_rob_cam * d.T_cam_obj * G), 1e-12);
}

TEST(Teach, CellConfigKeysAreUpdatedInPlaceOnlyWhenTheyExist) {
  const auto dir = tmpDir("cellcfg");
  const auto cfg = dir / "cell.yaml";
  fs::copy_file(data("../../config/bracket_part.yaml"), cfg, fs::copy_options::overwrite_existing);
  // part.model is relative to the config: point it at the shipped mesh first.
  std::ofstream(dir / "reference.yaml") << "T_rob_ref_pvar: [1, 2, 3, 4, 5, 6]\n";
  const auto msgs =
      updateCellConfig(cfg, {{"part.model", fs::absolute(data("bracket.stl")).string()},
                             {"cell.reference.file", (dir / "reference.yaml").string()},
                             {"cell.no_such_key", "x"}});
  ASSERT_EQ(msgs.size(), 3u);
  EXPECT_NE(msgs[2].find("no key 'cell.no_such_key'"), std::string::npos) << msgs[2];
  const AppConfig c = loadAppConfig(cfg.string());
  EXPECT_EQ(fs::canonical(c.part.model), fs::canonical(data("bracket.stl")));
  EXPECT_EQ(fs::canonical(c.cell.reference.file), fs::canonical(dir / "reference.yaml"));
  EXPECT_TRUE(fs::exists(cfg.string() + ".bak"));
  // The rest of the profile survived.
  EXPECT_EQ(c.localize.ppf.max_cell_pairs,
            loadAppConfig(data("../../config/bracket_part.yaml")).localize.ppf.max_cell_pairs);
  EXPECT_NE(c.localize.ppf.max_cell_pairs, LocalizeConfig{}.ppf.max_cell_pairs);
}

namespace {
struct ChainErrors {
  double cal_mm, cal_deg;      ///< T_rob_cam from `binpick calibrate` against the truth
  double chain_mm, chain_deg;  ///< pick through the files written by calibrate + teach, true motion
  double pick_mm, pick_deg;    ///< pick that `binpick locate` printed, against the truth
  double json_vs_chain_mm;     ///< locate's pick against pickPose(files, its own detection)
};

/// End to end through the CLI: calibrate on a synthetic set, teach on a synthetic
/// capture (P-variables typed as on the pendant), locate the taught model in a new synthetic
/// scene with the pick frames.
ChainErrors runChain(const fs::path& dir, std::uint32_t seed, int downscale) {
  ChainErrors e{};
  const auto log = dir / "log.txt";
  auto [rc, out] = runCli("calibrate --synthetic 12 --noise 0.1 --seed 5 --downscale 2 --out " +
                              (dir / "calib").string(),
                          log);
  EXPECT_EQ(rc, 0) << out;
  std::tie(rc, out) =
      runCli("calibrate --dataset " + (dir / "calib" / "dataset.yaml").string() + " --out " +
                 (dir / "hand_eye.yaml").string() + " --png-dir " + (dir / "png").string(),
             log);
  EXPECT_EQ(rc, 0) << out;
  EXPECT_TRUE(fs::exists(dir / "png" / "pos01.png"));
  const Eigen::Isometry3d T_rob_cam_true =
      loadPoseFile((dir / "calib" / "truth.yaml").string(), "T_rob_cam");
  const Eigen::Isometry3d T_rob_cam = loadPoseFile((dir / "hand_eye.yaml").string(), "T_rob_cam");
  e.cal_mm = translationDistance(T_rob_cam, T_rob_cam_true);
  e.cal_deg = rad2deg(rotationDistance(T_rob_cam, T_rob_cam_true));

  const TwoScenes s = twoScenes(seed, downscale);
  saveCloud(*s.teach.cloud, dir / "teach.pcd");
  saveCloud(*s.later.cloud, dir / "scene.pcd");
  Eigen::Isometry3d G = Eigen::Isometry3d::Identity();  // grasp in the part's CAD frame
  G.linear() = Eigen::AngleAxisd(kPi, Eigen::Vector3d::UnitX()).toRotationMatrix();
  G.translation() << 4.0, -3.0, 6.0;
  const Eigen::Isometry3d T_rob_ref = T_rob_cam_true * s.teach.instances[0].T_cam_obj * G;
  const PVar p = poseToPVar(T_rob_ref);
  std::ostringstream pv;
  pv << p.x << " " << p.y << " " << p.z << " " << p.rx << " " << p.ry << " " << p.rz;
  std::tie(rc, out) = runCli("teach --capture " + (dir / "teach.pcd").string() + " --hand-eye " +
                                 (dir / "hand_eye.yaml").string() + " --pvar " + pv.str() +
                                 " --out-dir " + (dir / "taught").string(),
                             log);
  EXPECT_EQ(rc, 0) << out;
  EXPECT_TRUE(fs::exists(dir / "taught" / "part_model.png"));
  const Eigen::Isometry3d truth = T_rob_cam_true * s.later.instances[0].T_cam_obj * G;

  // The chain through the written files with the true motion of the part (camera frame).
  const PickFrames frames{T_rob_cam,
                          loadPoseFile((dir / "taught" / "reference.yaml").string(), "T_rob_ref")};
  Detection ideal;
  ideal.T_cam_obj = s.later.instances[0].T_cam_obj * s.teach.instances[0].T_cam_obj.inverse();
  const Eigen::Isometry3d chain = pickPose(frames, ideal.T_cam_obj);
  e.chain_mm = translationDistance(chain, truth);
  e.chain_deg = rad2deg(rotationDistance(chain, truth));

  std::tie(rc, out) =
      runCli("locate --model " + (dir / "taught" / "part_model.pcd").string() + " --scene " +
                 (dir / "scene.pcd").string() + " --hand-eye " + (dir / "hand_eye.yaml").string() +
                 " --reference " + (dir / "taught" / "reference.yaml").string() + " --json " +
                 (dir / "found.json").string(),
             log);
  EXPECT_EQ(rc, 0) << out;
  std::ifstream jf(dir / "found.json");
  const auto j = nlohmann::json::parse(jf);
  e.pick_mm = e.pick_deg = e.json_vs_chain_mm = 1e9;
  if (j["detections"].empty()) {
    ADD_FAILURE() << "no detection: " << out;
    return e;
  }
  Eigen::Isometry3d pick, det;
  for (int i = 0; i < 16; ++i) {
    pick.matrix()(i / 4, i % 4) = j["detections"][0]["T_rob_tcp"][i].get<double>();
    det.matrix()(i / 4, i % 4) = j["detections"][0]["T_cam_obj"][i].get<double>();
  }
  e.pick_mm = translationDistance(pick, truth);
  e.pick_deg = rad2deg(rotationDistance(pick, truth));
  Detection found;
  found.T_cam_obj = det;
  e.json_vs_chain_mm = translationDistance(pick, pickPose(frames, found.T_cam_obj));
  std::printf(
      "end to end: calibration %.4f mm %.5f deg; chain with the true motion %.4f mm %.5f deg; "
      "located pick %.3f mm %.3f deg from the truth\n",
      e.cal_mm, e.cal_deg, e.chain_mm, e.chain_deg, e.pick_mm, e.pick_deg);
  return e;
}
}  // namespace

// The end-to-end target at the camera's own resolution (1920x1200), the part taught
// lying on its side: calibration, the chain through the written files, and the pick that
// `binpick locate` prints, all within 0.5 mm and 0.2 deg of the truth (measured: 0.07 mm,
// 0.04 deg).
TEST(EndToEnd, CalibrateTeachLocatePick) {
  const ChainErrors e = runChain(tmpDir("e2e"), 1, 1);
  fs::remove_all(tmpDir("e2e"));  // about 200 MB of renders
  EXPECT_LT(e.cal_mm, 0.2);
  EXPECT_LT(e.cal_deg, 0.05);
  EXPECT_LT(e.chain_mm, 0.5);
  EXPECT_LT(e.chain_deg, 0.2);
  EXPECT_LT(e.json_vs_chain_mm, 1e-3);  // locate applies eqs. 17-19 to the taught files
  EXPECT_LT(e.pick_mm, 0.5);
  EXPECT_LT(e.pick_deg, 0.2);
}

// The same chain with the part taught in another place (drop seed 6): the single-view model's
// in-plane rotation rests on the outline of its top face, and here the ICP settles 0.21 deg
// off (seed 4: 0.11 deg). Held to what it reaches, so that a regression shows.
TEST(EndToEnd, AnotherTeachPlace) {
  const ChainErrors e = runChain(tmpDir("e2e6"), 6, 1);
  fs::remove_all(tmpDir("e2e6"));
  EXPECT_LT(e.json_vs_chain_mm, 1e-3);
  EXPECT_LT(e.pick_mm, 0.5);
  EXPECT_LT(e.pick_deg, 0.3);
}

TEST(EndToEnd, CalibrateRefusesABadDatasetWithAMessage) {
  const auto dir = tmpDir("bad_cli");
  const auto log = dir / "log.txt";
  // Three poses whose captures show no board.
  std::ofstream ds(dir / "dataset.yaml");
  ds << "samples:\n";
  for (int i = 1; i <= 3; ++i) {
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.translation() << 700 + i, 0, 300;
    writePoseOpenCv(dir / ("pos0" + std::to_string(i) + ".yaml"), T);
    saveCloud(Cloud(8, 8, Point(0, 0, 900)), dir / ("img0" + std::to_string(i) + ".pcd"));
    ds << "  - {pose: pos0" << i << ".yaml, capture: img0" << i << ".pcd}\n";
  }
  ds.close();
  const auto [rc, out] = runCli("calibrate --dataset " + (dir / "dataset.yaml").string(), log);
  EXPECT_EQ(rc, 2) << out;
  EXPECT_NE(out.find("img01.pcd"), std::string::npos) << out;
  EXPECT_NE(out.find("no rgb or intensity"), std::string::npos) << out;
}

// The bin from the command line: `binpick synth --count 0` renders the empty bin, `binpick teach
// --empty-bin` teaches it and writes the file a cell config names; `--config` sets the key.
TEST(TeachBin, EmptyBinFromTheCommandLineIsReadByTheCellConfig) {
  const fs::path dir = tmpDir("bin_cli");
  auto [rc, out] = runCli("synth --count 0 --downscale 3 --out " + (dir / "empty.pcd").string(),
                          dir / "synth.log");
  ASSERT_EQ(rc, 0) << out;
  std::ofstream(dir / "cell.yaml")
      << "base: " << fs::absolute(data("../../config/bin_mm.yaml")).string() << "\n";
  std::tie(rc, out) =
      runCli("teach --empty-bin " + (dir / "empty.pcd").string() + " --out " +
                 (dir / "bin.yaml").string() + " --config " + (dir / "cell.yaml").string(),
             dir / "teach.log");
  ASSERT_EQ(rc, 0) << out;
  EXPECT_NE(out.find("set localize.bin.file"), std::string::npos) << out;
  const AppConfig c = loadAppConfig((dir / "cell.yaml").string());
  ASSERT_TRUE(c.localize.bin.model.taught());
  EXPECT_NEAR(c.localize.bin.model.floor.d, 1000.0, 0.5);
  EXPECT_NEAR(c.localize.bin.model.floor.normal.z(), -1.0, 1e-4);
}

// Bad input: exit 2 naming the file, and nothing written.
TEST(TeachBin, BadCaptureExitsTwoNamingItAndWritesNothing) {
  const fs::path dir = tmpDir("bin_bad");
  // A bin with parts in it.
  auto [rc, out] = runCli("synth --model " + data("bracket.stl") +
                              " --count 5 --downscale 3 --out " + (dir / "full.pcd").string(),
                          dir / "synth.log");
  ASSERT_EQ(rc, 0) << out;
  std::tie(rc, out) = runCli(
      "teach --empty-bin " + (dir / "full.pcd").string() + " --out " + (dir / "bin.yaml").string(),
      dir / "teach.log");
  EXPECT_EQ(rc, 2) << out;
  EXPECT_NE(out.find("full.pcd"), std::string::npos) << out;
  EXPECT_NE(out.find("parts in the empty bin"), std::string::npos) << out;
  EXPECT_FALSE(fs::exists(dir / "bin.yaml"));
  EXPECT_FALSE(fs::exists(dir / "bin.yaml.tmp"));
  // A file that is no cloud.
  std::ofstream(dir / "junk.pcd") << "not a point cloud\n";
  std::tie(rc, out) = runCli(
      "teach --empty-bin " + (dir / "junk.pcd").string() + " --out " + (dir / "bin.yaml").string(),
      dir / "junk.log");
  EXPECT_EQ(rc, 2) << out;
  EXPECT_NE(out.find("junk.pcd"), std::string::npos) << out;
  EXPECT_FALSE(fs::exists(dir / "bin.yaml"));
  // No --out.
  std::tie(rc, out) = runCli("teach --empty-bin " + (dir / "full.pcd").string(), dir / "out.log");
  EXPECT_EQ(rc, 2) << out;
  EXPECT_NE(out.find("--out"), std::string::npos) << out;
}
