// Pose conventions, the thesis' chain (eqs. 17-19) and Yaskawa position variables.
#include "core/pose.hpp"

#include <gtest/gtest.h>

#include <random>

using namespace binpick;

namespace {
Eigen::Isometry3d make(const Eigen::Matrix3d& R, const Eigen::Vector3d& t) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = R;
  T.translation() = t;
  return T;
}
const Eigen::Matrix3d Rx180 = Eigen::AngleAxisd(kPi, Eigen::Vector3d::UnitX()).toRotationMatrix();
// Camera 1 m above the robot base at (100, 200), looking down (z_cam = -z_rob).
const Eigen::Isometry3d T_rob_cam = make(Rx180, {100, 200, 1000});
const Eigen::Isometry3d T_rob_ref = make(Eigen::Matrix3d::Identity(), {150, 250, 100});
}  // namespace

TEST(Chain, Eq17ReferenceInCameraHandComputed) {
  // inv(T_rob_cam) = [Rx180 | (-100, 200, 1000)]; applied to (150, 250, 100): (50, -50, 900).
  const auto T_cam_ref = cameraFromReference(T_rob_cam, T_rob_ref);
  EXPECT_TRUE(T_cam_ref.translation().isApprox(Eigen::Vector3d(50, -50, 900), 1e-12));
  EXPECT_TRUE(T_cam_ref.linear().isApprox(Rx180, 1e-12));
}

TEST(Chain, Eq18ComposesIcpAfterInit) {
  const auto T_init = make(Eigen::Matrix3d::Identity(), {1, 2, 3});
  const auto T_icp = make(Eigen::AngleAxisd(kPi / 2, Eigen::Vector3d::UnitZ()).toRotationMatrix(), {0, 0, 0});
  // T_icp * T_init: first translate by (1,2,3), then rotate 90 deg about z -> (-2, 1, 3).
  EXPECT_TRUE(composeDetection(T_icp, T_init).translation().isApprox(Eigen::Vector3d(-2, 1, 3), 1e-12));
}

TEST(Chain, Eq19IdentityDetectionGivesReference) {
  const auto T_cam_ref = cameraFromReference(T_rob_cam, T_rob_ref);
  const auto T = pickInRobotBase(T_rob_cam, Eigen::Isometry3d::Identity(), T_cam_ref);
  EXPECT_TRUE(T.isApprox(T_rob_ref, 1e-12));
}

TEST(Chain, Eq19TranslationInCameraFrame) {
  // The part moved 10 mm along the camera's x axis = the robot's x axis (Rx180 keeps x).
  const auto T_cam_ref = cameraFromReference(T_rob_cam, T_rob_ref);
  const auto T = pickInRobotBase(T_rob_cam, make(Eigen::Matrix3d::Identity(), {10, 0, 0}), T_cam_ref);
  EXPECT_TRUE(T.translation().isApprox(Eigen::Vector3d(160, 250, 100), 1e-12));
  EXPECT_TRUE(T.linear().isApprox(Eigen::Matrix3d::Identity(), 1e-12));
}

TEST(Chain, Eq19RotationAboutCameraAxisHandComputed) {
  // Rz(90) about the camera centre: ref (50,-50,900) -> (50,50,900) in the camera, which is
  // (150,150,100) in the base; the rotation becomes Rx180 Rz90 Rx180 = Rz(-90).
  const auto T_cam_ref = cameraFromReference(T_rob_cam, T_rob_ref);
  const auto Rz90 = Eigen::AngleAxisd(kPi / 2, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const auto T = pickInRobotBase(T_rob_cam, make(Rz90, {0, 0, 0}), T_cam_ref);
  EXPECT_TRUE(T.translation().isApprox(Eigen::Vector3d(150, 150, 100), 1e-9));
  EXPECT_TRUE(T.linear().isApprox(Rz90.transpose(), 1e-12));
}

TEST(PVar, ThesisP500ToFrameMatchesEveryPrintedDigit) {
  const PVar p500{513422, -147647, -445163, -1799952, 21, -999981};
  const auto T = pvarToPose(p500);
  const double rows[3][4] = {{-0.173616, -0.984814, 0.000089, 513.422},
                             {-0.984814, 0.173616, 0.000022, -147.647},
                             {-0.000037, -0.000084, -1.000000, -445.163}};
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) EXPECT_NEAR(T.matrix()(r, c), rows[r][c], 5.1e-7) << r << "," << c;
  // And back: the controller's own vector.
  EXPECT_EQ(poseToPVar(T), p500);
}

TEST(PVar, ThesisPickMatrixToPVar) {
  const std::array<double, 12> m = {-0.693440, -0.633349, 0.343557,  647.683288574,
                                    -0.715602, 0.661083,  -0.225637, -0.545234680,
                                    -0.084212, -0.402307, -0.911632, -444.563415527};
  const auto T = fromRowMajor12(m);
  EXPECT_LT(orthonormalityError(T.linear()), 1e-4);
  const PVar p = poseToPVar(T);
  EXPECT_EQ(p.x, 647683);
  EXPECT_EQ(p.y, -545);
  EXPECT_EQ(p.z, -444563);
  // The matrix is orthonormal only to ~1e-5: the angles agree with the controller's to a few
  // hundredths of a degree (100 units = 0.01 deg), and the frames entry by entry within 1e-4.
  EXPECT_NEAR(p.rx, -1561878, 300);
  EXPECT_NEAR(p.ry, 48306, 300);
  EXPECT_NEAR(p.rz, -1340989, 300);
  const auto back = pvarToPose({647683, -545, -444563, -1561878, 48306, -1340989});
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(back.matrix()(r, c), T.matrix()(r, c), 1e-4);
}

TEST(PVar, RandomRoundTrips) {
  std::mt19937_64 rng(42);
  std::uniform_real_distribution<double> ang(-kPi, kPi), pos(-2000, 2000);
  for (int i = 0; i < 2000; ++i) {
    const Eigen::Quaterniond q = Eigen::Quaterniond::UnitRandom();
    const auto T = make(q.toRotationMatrix(), {pos(rng), pos(rng), pos(rng)});
    const PVar p = poseToPVar(T);
    const auto back = pvarToPose(p);
    EXPECT_LT(translationDistance(T, back), 1e-3);                 // rounding to 0.001 mm
    EXPECT_LT(rotationDistance(T, back), deg2rad(3e-4));           // rounding to 0.0001 deg
    EXPECT_EQ(poseToPVar(back), p);                                 // idempotent
  }
}

TEST(PVar, GimbalLockKeepsTheFrame) {
  for (int ry : {900000, -900000}) {
    for (int rz : {0, 300000, -1200000}) {
      const PVar p{1000, 2000, 3000, 450000, ry, rz};
      const auto T = pvarToPose(p);
      const PVar q = poseToPVar(T);
      EXPECT_EQ(q.rx, 0) << "at gimbal lock the whole vertical rotation goes to Rz";
      EXPECT_EQ(q.ry, ry);
      EXPECT_LT(rotationDistance(T, pvarToPose(q)), deg2rad(2e-4));
    }
  }
  // Just off the lock the decomposition is still exact.
  const PVar near{0, 0, 0, 123456, 899999, -654321};
  EXPECT_LT(rotationDistance(pvarToPose(near), pvarToPose(poseToPVar(pvarToPose(near)))), deg2rad(3e-4));
}

TEST(PVar, RejectsNonFiniteAndOutOfRange) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation().x() = std::nan("");
  EXPECT_THROW(poseToPVar(T), std::invalid_argument);
  T.translation().x() = 3e6;  // 3 km does not fit int32 micrometres
  EXPECT_THROW(poseToPVar(T), std::invalid_argument);
}

// Angles a person typed beyond the ranges are told, with the equivalent within them: Ry = 95 deg
// is the rotation of (Rx + 180, 180 - Ry, Rz + 180), an angle beyond +-180 is wrapped.
TEST(PVar, AnglesBeyondTheirRangesAreToldWithTheEquivalent) {
  EXPECT_TRUE(pvarAngleWarnings(PVar{1, 2, 3, 1800000, 900000, -1800000}).empty());
  PVar p{500000, 0, 400000, 0, 950000, 300000};
  auto w = pvarAngleWarnings(p);
  ASSERT_EQ(w.size(), 1u);
  EXPECT_NE(w[0].find("Ry = 95 deg is beyond +-90 deg"), std::string::npos) << w[0];
  EXPECT_NE(w[0].find("Rx=1800000 Ry=850000 Rz=-1500000"), std::string::npos) << w[0];
  const PVar q{p.x, p.y, p.z, 1800000, 850000, -1500000};
  EXPECT_LT(rotationDistance(pvarToPose(p), pvarToPose(q)), 1e-9);

  p = PVar{0, 0, 0, 36000000, 100000, -1900000};
  w = pvarAngleWarnings(p);
  ASSERT_EQ(w.size(), 2u);
  EXPECT_NE(w[0].find("Rx = 3600 deg is beyond +-180 deg: taken as 0 deg"), std::string::npos)
      << w[0];
  EXPECT_NE(w[1].find("Rz = -190 deg is beyond +-180 deg: taken as 170 deg"), std::string::npos)
      << w[1];
  // both: wrapped first, then the Ry solution of the wrapped angles
  w = pvarAngleWarnings(PVar{0, 0, 0, 0, 4550000, 0});  // 455 deg = 95 deg
  ASSERT_EQ(w.size(), 2u);
  EXPECT_NE(w[1].find("Rx=1800000 Ry=850000 Rz=1800000"), std::string::npos) << w[1];
}

TEST(Rotation, NearestRotationIsOrthonormal) {
  Eigen::Matrix3d M = Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  M(0, 1) += 1e-3;
  const auto R = nearestRotation(M);
  EXPECT_LT(orthonormalityError(R), 1e-12);
  EXPECT_NEAR(R.determinant(), 1.0, 1e-12);
  EXPECT_LT((R - M).cwiseAbs().maxCoeff(), 1e-3);
}

// Pose files for --hand-eye / --reference and the pick pose of a detection.
#include "app/report.hpp"

#include <filesystem>
#include <fstream>

namespace {
std::string writeTemp(const std::string& name, const std::string& text) {
  const auto p = std::filesystem::temp_directory_path() / name;
  std::ofstream(p) << text;
  return p.string();
}
}  // namespace

TEST(PoseFiles, MatrixAndPVarFormsAndErrors) {
  const auto he = writeTemp("binpick_he.yaml",
                            "T_rob_cam: [[1, 0, 0, 500], [0, -1, 0, 0], [0, 0, -1, 1000], [0, 0, 0, 1]]\n");
  const auto T_rob_cam = loadPoseFile(he, "T_rob_cam");
  EXPECT_NEAR(T_rob_cam.translation().z(), 1000.0, 1e-12);
  const auto ref = writeTemp("binpick_ref.yaml", "T_rob_ref_pvar: [500000, 0, 50000, 1800000, 0, 0]\n");
  const auto T_rob_ref = loadPoseFile(ref, "T_rob_ref");
  EXPECT_NEAR(T_rob_ref.translation().x(), 500.0, 1e-9);
  // A detection at identity picks exactly the taught pose (eqs. 17 and 19).
  Detection d;
  const auto pick = pickPose(PickFrames{T_rob_cam, T_rob_ref}, d.T_cam_obj);
  EXPECT_TRUE(pick.isApprox(T_rob_ref, 1e-12));
  const auto bad = writeTemp("binpick_bad.yaml", "T_rob_cam: [[1, 0.5, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]\n");
  try {
    loadPoseFile(bad, "T_rob_cam");
    FAIL() << "a sheared matrix was accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("T_rob_cam"), std::string::npos) << e.what();
  }
  EXPECT_THROW(loadPoseFile(he, "T_rob_ref"), std::runtime_error);
  // A robot pose file is a pose without a name: read as one, never taken for a named pose.
  const auto flange = writeTemp("binpick_flange.yaml", "pvar: [500000, 0, 50000, 1800000, 0, 0]\n");
  EXPECT_NEAR(loadPoseFile(flange).translation().x(), 500.0, 1e-9);
  EXPECT_THROW(loadPoseFile(flange, "T_rob_cam"), std::runtime_error);
}
