// Pose conversion of the MotoPlus application (motoplus/src/bp_pose.c) on the host build of the
// mp ZYX Euler functions, against the two vectors the thesis' controller printed
// (docs/yaskawa.md "Reference vectors").
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>

extern "C" {
#include "bp_config.h"
#include "bp_parser.h"
#include "bp_pose.h"
}

namespace {

MP_P_VAR_BUFF robot_var(long x, long y, long z, long rx, long ry, long rz) {
  MP_P_VAR_BUFF p;
  std::memset(&p, 0, sizeof(p));
  p.dtype = MP_ROBO_DTYPE;
  p.data[0] = x; p.data[1] = y; p.data[2] = z;
  p.data[3] = rx; p.data[4] = ry; p.data[5] = rz;
  return p;
}

// docs/yaskawa.md "Reference vectors"
const double kP500Matrix[12] = {-0.173616, -0.984814, 0.000089, 513.422,
                                -0.984814, 0.173616,  0.000022, -147.647,
                                -0.000037, -0.000084, -1.000000, -445.163};
const long kP500[6] = {513422, -147647, -445163, -1799952, 21, -999981};
const double kPickMatrix[12] = {-0.693440, -0.633349, 0.343557,  647.683288574,
                                -0.715602, 0.661083,  -0.225637, -0.545234680,
                                -0.084212, -0.402307, -0.911632, -444.563415527};
const long kPick[6] = {647683, -545, -444563, -1561878, 48306, -1340989};

TEST(MpPose, ThesisP500VariableToMatrix) {
  MP_P_VAR_BUFF p = robot_var(kP500[0], kP500[1], kP500[2], kP500[3], kP500[4], kP500[5]);
  double m[12];
  ASSERT_EQ(bpPVarToMatrix(&p, m), OK);
  for (int k = 0; k < 12; ++k) {
    // printed with 6 decimals (rotation) / 3 decimals (mm): matches every printed digit
    const double tol = (k % 4 == 3) ? 0.0005 : 5.1e-7;
    EXPECT_NEAR(m[k], kP500Matrix[k], tol) << "entry " << k;
  }
}

TEST(MpPose, ThesisP500MatrixToVariable) {
  MP_P_VAR_BUFF aux = robot_var(0, 0, 0, 0, 0, 0), out;
  ASSERT_EQ(bpMatrixToPVar(kP500Matrix, nullptr, &aux, &out), OK);
  for (int k = 0; k < 6; ++k) EXPECT_NEAR(out.data[k], kP500[k], 1) << "axis " << k;
}

TEST(MpPose, ThesisPickMatrixToVariable) {
  MP_P_VAR_BUFF aux = robot_var(0, 0, 0, 0, 0, 0), out;
  ASSERT_EQ(bpMatrixToPVar(kPickMatrix, nullptr, &aux, &out), OK);
  for (int k = 0; k < 6; ++k) EXPECT_NEAR(out.data[k], kPick[k], 1) << "axis " << k;
}

TEST(MpPose, ThesisPickVariableToMatrix) {
  MP_P_VAR_BUFF p = robot_var(kPick[0], kPick[1], kPick[2], kPick[3], kPick[4], kPick[5]);
  double m[12];
  ASSERT_EQ(bpPVarToMatrix(&p, m), OK);
  // the ICP matrix is orthonormal only to about 1e-5 (docs/yaskawa.md): entries within 1e-4
  for (int k = 0; k < 12; ++k) {
    const double tol = (k % 4 == 3) ? 0.001 : 1e-4;
    EXPECT_NEAR(m[k], kPickMatrix[k], tol) << "entry " << k;
  }
}

TEST(MpPose, KeepsAuxiliaryVariableFields) {
  MP_P_VAR_BUFF aux = robot_var(1, 2, 3, 4, 5, 6), out;
  aux.dtype = MP_USER_DTYPE;
  aux.uf_no = 3;
  aux.tool_no = 2;
  aux.fig_ctrl = 5;
  aux.data[6] = 123;
  aux.data[7] = -7;
  ASSERT_EQ(bpMatrixToPVar(kP500Matrix, nullptr, &aux, &out), OK);
  EXPECT_EQ(out.dtype, MP_USER_DTYPE);
  EXPECT_EQ(out.uf_no, 3);
  EXPECT_EQ(out.tool_no, 2);
  EXPECT_EQ(out.fig_ctrl, 5);
  EXPECT_EQ(out.data[6], 123);
  EXPECT_EQ(out.data[7], -7);
  EXPECT_NEAR(out.data[0], kP500[0], 1);
  // a pulse-type template cannot take a cartesian pose
  aux.dtype = MP_PULSE_DTYPE;
  MP_P_VAR_BUFF untouched = robot_var(9, 9, 9, 9, 9, 9);
  EXPECT_EQ(bpMatrixToPVar(kP500Matrix, nullptr, &aux, &untouched), ERROR);
  EXPECT_EQ(untouched.data[0], 9);
}

TEST(MpPose, PositionOverrideForApproach) {
  double appr[3];
  bpApproachPoint(kP500Matrix, 100.0, appr);  // a ~ (0, 0, -1): 100 mm above
  EXPECT_NEAR(appr[2], -445.163 + 100.0, 1e-3);
  MP_P_VAR_BUFF aux = robot_var(0, 0, 0, 0, 0, 0), out;
  ASSERT_EQ(bpMatrixToPVar(kP500Matrix, appr, &aux, &out), OK);
  EXPECT_NEAR(out.data[2], -345163, 2);
  EXPECT_NEAR(out.data[3], kP500[3], 1);  // same orientation
}

TEST(MpPose, RandomEulerRoundTrip) {
  std::mt19937 rng(7);
  std::uniform_int_distribution<long> ang(-1799999, 1799999), tilt(-890000, 890000),
      pos(-1500000, 1500000);
  MP_P_VAR_BUFF aux = robot_var(0, 0, 0, 0, 0, 0);
  for (int i = 0; i < 5000; ++i) {
    MP_P_VAR_BUFF p = robot_var(pos(rng), pos(rng), pos(rng), ang(rng), tilt(rng), ang(rng));
    double m[12];
    ASSERT_EQ(bpPVarToMatrix(&p, m), OK);
    ASSERT_EQ(bpCheckRotation(m, 1e-9), BP_OK);
    MP_P_VAR_BUFF back;
    ASSERT_EQ(bpMatrixToPVar(m, nullptr, &aux, &back), OK);
    for (int k = 0; k < 6; ++k) ASSERT_NEAR(back.data[k], p.data[k], 1) << i << " axis " << k;
  }
}

TEST(MpPose, OrthonormalityCheck) {
  double m[12];
  std::memcpy(m, kPickMatrix, sizeof(m));
  EXPECT_EQ(bpCheckRotation(m, 1e-3), BP_OK);  // ICP's 1e-5 passes the default tolerance
  EXPECT_EQ(bpCheckRotation(m, 1e-7), BP_E_NOT_ORTHONORMAL);
  double scaled[12];
  for (int k = 0; k < 12; ++k) scaled[k] = (k % 4 == 3) ? m[k] : m[k] * 1.01;
  EXPECT_EQ(bpCheckRotation(scaled, 1e-3), BP_E_NOT_ORTHONORMAL);
  double reflect[12] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, -1, 0};  // det -1
  EXPECT_EQ(bpCheckRotation(reflect, 1e-3), BP_E_NOT_ORTHONORMAL);
  double sheared[12] = {1, 0.01, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0};
  EXPECT_EQ(bpCheckRotation(sheared, 1e-3), BP_E_NOT_ORTHONORMAL);
  double with_nan[12] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0};
  with_nan[5] = std::nan("");
  EXPECT_EQ(bpCheckRotation(with_nan, 1e-3), BP_E_NAN);
}

TEST(MpPose, WorkspaceBox) {
  BP_CONFIG cfg;
  bpConfigDefaults(&cfg);
  const double inside[3] = {647.7, -0.5, -444.6};
  const double edge[3] = {cfg.boxMax[0], cfg.boxMin[1], cfg.boxMax[2]};
  const double outside_x[3] = {cfg.boxMax[0] + 0.001, 0, 0};
  const double outside_z[3] = {500, 0, cfg.boxMin[2] - 1};
  const double nan_p[3] = {std::nan(""), 0, 0};
  EXPECT_EQ(bpCheckWorkspace(inside, &cfg), BP_OK);
  EXPECT_EQ(bpCheckWorkspace(edge, &cfg), BP_OK);
  EXPECT_EQ(bpCheckWorkspace(outside_x, &cfg), BP_E_WORKSPACE);
  EXPECT_EQ(bpCheckWorkspace(outside_z, &cfg), BP_E_WORKSPACE);
  EXPECT_EQ(bpCheckWorkspace(nan_p, &cfg), BP_E_WORKSPACE);
}

}  // namespace
