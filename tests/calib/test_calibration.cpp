// Eye-to-Hand hand-eye calibration: truth recovery, OpenCV's methods, pose formats, boards,
// degenerate input.
#include <gtest/gtest.h>
#include <pcl/io/pcd_io.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <opencv2/imgcodecs.hpp>
#include <random>

#include "calib/calibration.hpp"
#include "core/pose.hpp"
#include "app/report.hpp"

using namespace binpick;
namespace fs = std::filesystem;

namespace {
std::string calibData(const std::string& f) {
  return std::string(BINPICK_TEST_DATA_DIR) + "/calib/" + f;
}

fs::path tmpDir(const std::string& name) {
  auto d = fs::temp_directory_path() / ("binpick_calib_" + std::to_string(::getpid())) / name;
  fs::create_directories(d);
  return d;
}

std::string messageOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

/// The thesis' P500 as a frame (docs/yaskawa.md "Reference vectors").
Eigen::Matrix4d p500() {
  Eigen::Matrix4d M;
  M << -0.173616, -0.984814, 0.000089, 513.422, -0.984814, 0.173616, 0.000022, -147.647, -0.000037,
      -0.000084, -1.000000, -445.163, 0, 0, 0, 1;
  return M;
}

struct Errors {
  double mm, deg;
};
Errors errorOf(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  return {translationDistance(a, b), rad2deg(rotationDistance(a, b))};
}

SyntheticCalibrationConfig synthConfig(double noise_mm, double noise_px, std::uint64_t seed = 1) {
  SyntheticCalibrationConfig c;
  c.poses = 15;
  c.seed = seed;
  c.noise_mm = noise_mm;
  c.noise_px = noise_px;
  return c;
}
}  // namespace

TEST(Board, CheckerboardCornersAreCentredOnTheThesisGrid) {
  const BoardConfig b;  // 9 x 6 squares of 20 mm
  const auto c = boardCorners(b);
  ASSERT_EQ(c.size(), 40u);  // 8 x 5 inner corners
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& p : c) mean += p;
  EXPECT_LT((mean / 40.0).norm(), 1e-12);
  EXPECT_NEAR((c[1] - c[0]).norm(), 20.0, 1e-12);
  EXPECT_NEAR((c[8] - c[0]).y(), 20.0, 1e-12);  // the next row, along y
  EXPECT_NEAR(c[0].x(), -70.0, 1e-12);
  EXPECT_NEAR(c[0].y(), -40.0, 1e-12);
}

TEST(Board, AmbiguousOrInvalidBoardsAreRefused) {
  BoardConfig b;
  b.squares_x = 8, b.squares_y = 6;
  EXPECT_NE(messageOf([&] { validate(b); }).find("180 degrees"), std::string::npos);
  b = BoardConfig{};
  b.type = "charuco", b.marker_mm = 25;
  EXPECT_NE(messageOf([&] { validate(b); }).find("marker_mm"), std::string::npos);
  b.marker_mm = 15, b.dictionary = "DICT_9X9_1";
  EXPECT_NE(messageOf([&] { validate(b); }).find("DICT_9X9_1"), std::string::npos);
}

// The corner order must follow the board, not the image: corner k of a detection lands on the
// projection of model corner k for every spin of the board, including the half turn that a
// symmetric pattern could not tell apart.
TEST(Board, CheckerboardOrderFollowsTheBoardAtAnySpin) {
  const BoardConfig b;
  const BoardTexture tex = boardTexture(b);
  const auto model = boardCorners(b);
  Intrinsics K;  // 960x600
  K.fx = K.fy = 1380, K.cx = 479.75, K.cy = 299.75, K.width = 960, K.height = 600;
  for (double spin : {0.0, 90.0, 180.0, 270.0, 135.0}) {
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.translation() << 20, -10, 800;
    T.linear() = (Eigen::AngleAxisd(deg2rad(25), Eigen::Vector3d(1, 1, 0).normalized()) *
                  Eigen::AngleAxisd(deg2rad(spin), Eigen::Vector3d::UnitZ()))
                     .toRotationMatrix();
    const Capture cap = renderBoardCapture(tex, K, T, 0.0, 3, "spin");
    const BoardDetection d = detectBoard(cap.gray, b);
    ASSERT_TRUE(d.found()) << "spin " << spin << ": " << d.reason;
    double worst = 0;
    for (std::size_t i = 0; i < d.ids.size(); ++i) {
      const Eigen::Vector3d q = T * model[static_cast<std::size_t>(d.ids[i])];
      const Eigen::Vector2d u(K.fx * q.x() / q.z() + K.cx, K.fy * q.y() / q.z() + K.cy);
      worst = std::max(worst, (u - d.pixels[i]).norm());
    }
    EXPECT_LT(worst, 0.5) << "spin " << spin << " deg: corner order or sub-pixel accuracy";
  }
}

TEST(Board, CharucoIsDetectedAndLiftedFromTheCloud) {
  BoardConfig b;
  b.type = "charuco", b.squares_x = 7, b.squares_y = 5, b.square_mm = 30, b.marker_mm = 22;
  const BoardTexture tex = boardTexture(b);
  const auto model = boardCorners(b);
  ASSERT_EQ(model.size(), 24u);
  Intrinsics K;
  K.fx = K.fy = 1380, K.cx = 479.75, K.cy = 299.75, K.width = 960, K.height = 600;
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation() << -15, 10, 750;
  T.linear() =
      Eigen::AngleAxisd(deg2rad(20), Eigen::Vector3d(0.3, 1, 0).normalized()).toRotationMatrix();
  const Capture cap = renderBoardCapture(tex, K, T, 0.1, 5, "charuco");
  const BoardDetection d = detectBoard(cap.gray, b);
  ASSERT_GE(d.ids.size(), 15u) << d.reason;
  for (std::size_t i = 0; i < d.ids.size(); ++i) {
    const Eigen::Vector3d q = T * model[static_cast<std::size_t>(d.ids[i])];
    const Eigen::Vector2d u(K.fx * q.x() / q.z() + K.cx, K.fy * q.y() / q.z() + K.cy);
    EXPECT_LT((u - d.pixels[i]).norm(), 0.5) << "corner " << d.ids[i];
  }
  HandEyeConfig cfg;
  cfg.board = b;
  std::string reason;
  const auto o = observe(cap, Eigen::Isometry3d::Identity(), "charuco", cfg, std::nullopt, &reason);
  ASSERT_TRUE(o) << reason;
  EXPECT_LT(translationDistance(o->T_cam_board, T), 0.3);
  EXPECT_LT(rad2deg(rotationDistance(o->T_cam_board, T)), 0.1);
}

TEST(Board, NoBoardInTheImageIsNamed) {
  Capture cap;
  cap.name = "empty.png";
  cap.gray = cv::Mat(600, 960, CV_8U, cv::Scalar(90));
  std::string reason;
  const auto o =
      observe(cap, Eigen::Isometry3d::Identity(), "pos07", HandEyeConfig{}, CameraModel{}, &reason);
  EXPECT_FALSE(o);
  EXPECT_NE(reason.find("board not found in empty.png"), std::string::npos) << reason;
}

// ---------------------------------------------------------------------------------------------
// Truth recovery: 15 poses.

TEST(HandEye, RecoversTruthFrom3dCornersWithNoise) {
  const auto c = synthConfig(0.1, 0.0);
  const auto s = synthesizeCalibration(c);
  const HandEyeResult r = calibrateEyeToHand(s.observations, HandEyeConfig{}, s.camera);
  EXPECT_EQ(r.residual, "3d");
  const Errors e = errorOf(r.T_rob_cam, c.T_rob_cam);
  EXPECT_LE(e.mm, 0.2);
  EXPECT_LE(e.deg, 0.05);
  const Errors f = errorOf(r.T_flange_board, c.T_flange_board);
  EXPECT_LE(f.mm, 0.3);
  EXPECT_LE(f.deg, 0.05);
  // The residuals report the noise that was put in: sqrt(3) * 0.1 mm per corner.
  EXPECT_NEAR(r.mean_mm, 0.1 * std::sqrt(3.0), 0.03);
  EXPECT_TRUE(r.warnings.empty()) << r.warnings.front();
  std::printf("3D 0.1 mm: T_rob_cam error %.4f mm %.5f deg\n", e.mm, e.deg);
}

TEST(HandEye, RecoversTruthFromPixelsWithNoise) {
  const auto c = synthConfig(0.0, 0.2);
  const auto s = synthesizeCalibration(c, /*pnp_board_pose=*/true);
  const HandEyeResult r = calibrateEyeToHand(s.observations, HandEyeConfig{}, s.camera);
  EXPECT_EQ(r.residual, "reprojection");
  const Errors e = errorOf(r.T_rob_cam, c.T_rob_cam);
  EXPECT_LE(e.mm, 0.2);
  EXPECT_LE(e.deg, 0.05);
  EXPECT_NEAR(r.mean_px, 0.2 * std::sqrt(2.0), 0.05);
  std::printf("2D 0.2 px: T_rob_cam error %.4f mm %.5f deg\n", e.mm, e.deg);
}

TEST(HandEye, NoiseFreeIsExact) {
  for (bool pnp : {false, true}) {
    const auto c = synthConfig(0.0, 0.0, 4);
    const auto s = synthesizeCalibration(c, pnp);
    const HandEyeResult r = calibrateEyeToHand(s.observations, HandEyeConfig{}, s.camera);
    const Errors e = errorOf(r.T_rob_cam, c.T_rob_cam);
    EXPECT_LE(e.mm, 1e-6) << (pnp ? "pixels" : "3D");
    EXPECT_LE(e.deg, 1e-6) << (pnp ? "pixels" : "3D");
    const Errors f = errorOf(r.T_flange_board, c.T_flange_board);
    EXPECT_LE(f.mm, 1e-6);
    EXPECT_LE(f.deg, 1e-6);
  }
}

// Every OpenCV method on the same data. Noise-free, each must be exact (which checks the
// Eye-to-Hand mapping of its inputs); with noise, the refined result must beat the initial
// estimate it started from. BINPICK_HANDEYE_TABLE=FILE writes docs/handeye_methods.md.
TEST(HandEye, OpenCvMethodsOnTheSameData) {
  struct Case {
    const char* title;
    double mm, px;
    bool pnp;
  };
  const Case cases[] = {{"noise-free, 3D corners", 0, 0, false},
                        {"0.1 mm 3D corner noise (cloud captures)", 0.1, 0, false},
                        {"0.2 px corner noise (images, PnP + reprojection)", 0, 0.2, true}};
  std::ostringstream doc;
  for (const auto& k : cases) {
    const auto c = synthConfig(k.mm, k.px);
    const auto s = synthesizeCalibration(c, k.pnp);
    const auto rows = compareMethods(s.observations, HandEyeConfig{}, s.camera, c.T_rob_cam);
    ASSERT_EQ(rows.size(), 8u);
    double park_mm = 0;
    for (const auto& r : rows) {
      EXPECT_TRUE(r.failure.empty()) << r.method << ": " << r.failure;
      if (k.mm == 0 && k.px == 0) {
        EXPECT_LT(r.error_mm, 1e-3) << r.method;
        EXPECT_LT(r.error_deg, 1e-4) << r.method;
      }
      if (r.method == "park") park_mm = r.error_mm;
    }
    if (k.mm > 0 || k.px > 0) {
      EXPECT_LT(rows.back().error_mm, park_mm) << k.title;
    }
    doc << "### " << k.title << "\n\n" << methodsMarkdown(rows, true) << "\n";
  }
  if (const char* out = std::getenv("BINPICK_HANDEYE_TABLE")) {
    std::ofstream f(out);
    f << "# Hand-eye methods compared\n\n"
      << "Generated by `BINPICK_HANDEYE_TABLE=docs/handeye_methods.md "
         "build-cal/tests/test_calibration "
         "--gtest_filter=HandEye.OpenCvMethodsOnTheSameData` (synthetic Eye-to-Hand set, 15 poses, "
         "seed 1: camera 1 m above the bin floor, board 700-900 mm from it, tilted up to 35 deg "
         "and turned up to 60 deg; 8 x 5 corners of the 9 x 6 x 20 mm board).\n\n"
      << "OpenCV 4.6 `calibrateHandEye` (TSAI, PARK, HORAUD, ANDREFF, DANIILIDIS) gets the "
         "inverted "
         "robot poses and the per-capture board poses (3D: rigid fit of the noisy corners; 2D: "
         "IPPE PnP + LM); `calibrateRobotWorldHandEye` (SHAH, LI) the Eye-to-Hand mapping of "
         "AX = ZB. `binpick` is the PARK estimate refined jointly with T_flange_board over every "
         "corner residual (3D in mm, or reprojection in px). The 3D corner RMS is through each "
         "method's own T_rob_cam and T_flange_board (for the hand-eye methods T_flange_board is "
         "averaged given T_rob_cam); the noise floor is sqrt(3) x 0.1 = 0.173 mm.\n\n"
      << doc.str();
  }
}

TEST(HandEye, PairFilterDropsPosesThatBreakTheInitialEstimate) {
  auto c = synthConfig(0.0, 0.0, 2);
  auto s = synthesizeCalibration(c);
  // A duplicate of pose 3 (zero relative rotation with it).
  Observation dup = s.observations[2];
  dup.name = "pos03_again";
  s.observations.push_back(dup);
  HandEyeConfig cfg;
  std::vector<std::size_t> kept;
  const auto d = rotationDiversity(s.observations, cfg, &kept);
  EXPECT_EQ(d.poses_used_initial, 15);  // one of the two copies is left out
  const HandEyeResult r = calibrateEyeToHand(s.observations, cfg, s.camera);
  EXPECT_LT(errorOf(r.T_rob_cam, c.T_rob_cam).mm, 1e-6);
  bool named = false;
  for (const auto& w : r.warnings) named |= w.find("pos03 and pos03_again") != std::string::npos;
  EXPECT_TRUE(named) << "the too-similar pair is named in a warning";
}

TEST(HandEye, OutlierPoseIsNamed) {
  const auto c = synthConfig(0.05, 0.0, 3);
  auto s = synthesizeCalibration(c);
  // Pose 6's robot value typed 4 mm off.
  s.observations[5].T_rob_flange.translation().x() += 4.0;
  const HandEyeResult r = calibrateEyeToHand(s.observations, HandEyeConfig{}, s.camera);
  bool named = false;
  for (const auto& w : r.warnings) named |= w.find("pose pos06 is an outlier") != std::string::npos;
  EXPECT_TRUE(named);
  EXPECT_TRUE(r.poses[5].outlier);
  int outliers = 0;
  for (const auto& p : r.poses) outliers += p.outlier;
  EXPECT_EQ(outliers, 1);
}

// ---------------------------------------------------------------------------------------------
// Degenerate sets

TEST(HandEye, FewerThanThreePosesAreRefused) {
  const auto s = synthesizeCalibration(synthConfig(0, 0));
  const std::vector<Observation> two(s.observations.begin(), s.observations.begin() + 2);
  const auto msg = messageOf([&] { calibrateEyeToHand(two, HandEyeConfig{}, s.camera); });
  EXPECT_NE(msg.find("only 2 usable poses"), std::string::npos) << msg;
  EXPECT_NE(msg.find("at least 3"), std::string::npos) << msg;
}

TEST(HandEye, RotationsAboutOneAxisAreRefused) {
  auto c = synthConfig(0, 0);
  c.max_tilt_deg = 0;  // the board only turns about the camera's view axis
  const auto s = synthesizeCalibration(c);
  const auto msg =
      messageOf([&] { calibrateEyeToHand(s.observations, HandEyeConfig{}, s.camera); });
  EXPECT_NE(msg.find("rotate about one axis"), std::string::npos) << msg;
}

TEST(HandEye, PureTranslationsAreRefused) {
  auto c = synthConfig(0, 0);
  c.max_tilt_deg = 0, c.max_spin_deg = 0;
  const auto s = synthesizeCalibration(c);
  const auto msg =
      messageOf([&] { calibrateEyeToHand(s.observations, HandEyeConfig{}, s.camera); });
  EXPECT_NE(msg.find("differ by at most"), std::string::npos) << msg;
}

TEST(HandEye, MetresAreRefusedNamingThePose) {
  const auto s = synthesizeCalibration(synthConfig(0, 0));
  auto all_m = s.observations;
  for (auto& o : all_m) o.T_rob_flange.translation() /= 1000.0;
  auto msg = messageOf([&] { calibrateEyeToHand(all_m, HandEyeConfig{}, s.camera); });
  EXPECT_NE(msg.find("robot pose pos01"), std::string::npos) << msg;
  EXPECT_NE(msg.find("metres"), std::string::npos) << msg;
  auto one_m = s.observations;
  one_m[8].T_rob_flange.translation() /= 1000.0;
  msg = messageOf([&] { calibrateEyeToHand(one_m, HandEyeConfig{}, s.camera); });
  EXPECT_NE(msg.find("robot pose pos09"), std::string::npos) << msg;
  auto cloud_m = s.observations;
  cloud_m[3].T_cam_board.translation() /= 1000.0;
  msg = messageOf([&] { calibrateEyeToHand(cloud_m, HandEyeConfig{}, s.camera); });
  EXPECT_NE(msg.find("pose pos04"), std::string::npos) << msg;
  EXPECT_NE(msg.find("metres"), std::string::npos) << msg;
}

// ---------------------------------------------------------------------------------------------
// Pose formats

TEST(PoseFormats, EveryFormatReadsTheThesisP500) {
  const Eigen::Matrix4d want = p500();
  for (const char* f : {"pos01.yaml", "ros_pose_m.yaml", "ros_pose_mm_flat.yaml", "p500.txt",
                        "p500.yaml", "p500_pendant.txt", "matrix.yaml"}) {
    const Eigen::Isometry3d T = loadPoseFile(calibData(f));
    EXPECT_LT((T.matrix() - want).cwiseAbs().maxCoeff(), 1e-4) << f << "\n" << T.matrix();
  }
}

TEST(PoseFormats, WrittenFormatsReadBack) {
  const auto dir = tmpDir("formats");
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = zyxToRotation(Eigen::Vector3d(deg2rad(-170), deg2rad(12.5), deg2rad(33)));
  T.translation() << 912.25, -140.5, 310.75;
  writePoseOpenCv(dir / "a.yaml", T);
  writePoseRos(dir / "b.yaml", T, true);
  writePoseRos(dir / "c.yaml", T, false);
  writePosePVar(dir / "d.txt", T);
  for (const char* f : {"a.yaml", "b.yaml", "c.yaml"})
    EXPECT_LT(errorOf(loadPoseFile(dir / f), T).mm, 1e-6) << f;
  const Errors e = errorOf(loadPoseFile(dir / "d.txt"), T);  // 1 um, 0.0001 deg
  EXPECT_LT(e.mm, 1e-3);
  EXPECT_LT(e.deg, 1e-4);
  std::ifstream in(dir / "a.yaml");
  std::string first;
  std::getline(in, first);
  EXPECT_EQ(first, "%YAML:1.0");
}

TEST(PoseFormats, BadFilesAreNamed) {
  auto msg = messageOf([] { loadPoseFile(calibData("bad_not_rigid.yaml")); });
  EXPECT_NE(msg.find("bad_not_rigid.yaml"), std::string::npos) << msg;
  EXPECT_NE(msg.find("not a rotation"), std::string::npos) << msg;
  msg = messageOf([] { loadPoseFile(calibData("bad_3x3.yaml")); });
  EXPECT_NE(msg.find("expected 4x4"), std::string::npos) << msg;
  msg = messageOf([] { loadPoseFile(calibData("missing.yaml")); });
  EXPECT_NE(msg.find("missing.yaml"), std::string::npos) << msg;
  const auto dir = tmpDir("bad");
  std::ofstream(dir / "five.txt") << "1,2,3,4,5\n";
  msg = messageOf([&] { loadPoseFile(dir / "five.txt"); });
  EXPECT_NE(msg.find("6 values"), std::string::npos) << msg;
  std::ofstream(dir / "q.yaml")
      << "position: {x: 0.5, y: 0, z: 0.2}\norientation: {x: 0, y: 0, z: 0, w: 2}\n";
  msg = messageOf([&] { loadPoseFile(dir / "q.yaml"); });
  EXPECT_NE(msg.find("unit length"), std::string::npos) << msg;
}

// ---------------------------------------------------------------------------------------------
// Rendered datasets through files: detection, lifting, PnP, each dataset flavour.

TEST(Dataset, RenderedDatasetCalibratesFromEveryFlavour) {
  const auto dir = tmpDir("rendered");
  SyntheticCalibrationConfig c;
  c.poses = 12;
  c.seed = 11;
  c.noise_mm = 0.1;
  c.downscale = 2;
  writeSyntheticDataset(dir, c);
  EXPECT_LT(errorOf(loadPoseFile((dir / "truth.yaml").string(), "T_rob_cam"), c.T_rob_cam).mm,
            1e-9);
  struct Flavour {
    fs::path path;
    double max_mm, max_deg;
  };
  // Clouds: 3D corners. Images: PnP at 1380 px focal length is less precise in depth.
  for (const Flavour& f :
       {Flavour{dir / "dataset.yaml", 0.2, 0.05}, Flavour{dir / "dataset_pvar.yaml", 0.2, 0.05},
        Flavour{dir, 0.2, 0.05}, Flavour{dir / "dataset_png.yaml", 0.5, 0.05}}) {
    const Dataset ds = loadDataset(f.path);
    ASSERT_EQ(ds.samples.size(), 12u) << f.path;
    HandEyeConfig cfg;
    if (ds.board) cfg.board = *ds.board;
    std::vector<Observation> obs;
    std::optional<CameraModel> camera = ds.camera;
    for (const auto& s : ds.samples) {
      const Capture cap = loadCapture(s.capture_file, ds.cloud_scale);
      if (!camera && cap.cloud) camera = CameraModel{intrinsicsFromCloud(*cap.cloud), {}};
      std::string reason;
      const auto o = observe(cap, loadPoseFile(s.pose_file), s.name, cfg, ds.camera, &reason);
      ASSERT_TRUE(o) << reason;
      obs.push_back(*o);
    }
    const HandEyeResult r = calibrateEyeToHand(obs, cfg, camera);
    const Errors e = errorOf(r.T_rob_cam, c.T_rob_cam);
    EXPECT_LE(e.mm, f.max_mm) << f.path;
    EXPECT_LE(e.deg, f.max_deg) << f.path;
    std::printf("%s: %s residual, T_rob_cam error %.4f mm %.5f deg, mean RMS %.3f mm %.3f px\n",
                f.path.filename().c_str(), r.residual.c_str(), e.mm, e.deg, r.mean_mm, r.mean_px);
  }
  fs::remove_all(dir);  // about 100 MB of renders
}

TEST(Dataset, IntrinsicsFromAnOrganizedCloud) {
  Intrinsics K;
  K.fx = 1380, K.fy = 1381, K.cx = 479.75, K.cy = 299.5, K.width = 960, K.height = 600;
  const Capture cap =
      renderBoardCapture(boardTexture(BoardConfig{}), K,
                         Eigen::Isometry3d(Eigen::Translation3d(0, 0, 800)), 0.0, 1, "k");
  const Intrinsics e = intrinsicsFromCloud(*cap.cloud);
  EXPECT_NEAR(e.fx, K.fx, 0.05);
  EXPECT_NEAR(e.fy, K.fy, 0.05);
  EXPECT_NEAR(e.cx, K.cx, 0.05);
  EXPECT_NEAR(e.cy, K.cy, 0.05);
}

TEST(Dataset, UnpairedFilesAndUnorganizedCloudsAreNamed) {
  const auto dir = tmpDir("unpaired");
  writePoseOpenCv(dir / "pos01.yaml", Eigen::Isometry3d::Identity());
  writePoseOpenCv(dir / "pos02.yaml", Eigen::Isometry3d::Identity());
  cv::imwrite((dir / "img01.png").string(), cv::Mat(10, 10, CV_8U, cv::Scalar(0)));
  auto msg = messageOf([&] { loadDataset(dir); });
  EXPECT_NE(msg.find("pos02.yaml"), std::string::npos) << msg;
  EXPECT_NE(msg.find("no capture numbered 2"), std::string::npos) << msg;
  pcl::PointCloud<pcl::PointXYZRGB> flat;
  flat.push_back(pcl::PointXYZRGB());
  flat.push_back(pcl::PointXYZRGB());
  pcl::io::savePCDFileBinary((dir / "flat.pcd").string(), flat);
  msg = messageOf([&] { loadCapture(dir / "flat.pcd"); });
  EXPECT_NE(msg.find("flat.pcd"), std::string::npos) << msg;
  EXPECT_NE(msg.find("not organized"), std::string::npos) << msg;
}
