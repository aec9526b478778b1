#include "core/pose.hpp"

#include <Eigen/SVD>

#include <cmath>
#include <iomanip>
#include <limits>
#include <sstream>
#include <stdexcept>

namespace binpick {

Eigen::Isometry3d cameraFromReference(const Eigen::Isometry3d& T_rob_cam,
                                      const Eigen::Isometry3d& T_rob_ref) {
  return T_rob_cam.inverse() * T_rob_ref;  // eq. 17
}

Eigen::Isometry3d composeDetection(const Eigen::Isometry3d& T_icp,
                                   const Eigen::Isometry3d& T_init) {
  return T_icp * T_init;  // eq. 18
}

Eigen::Isometry3d pickInRobotBase(const Eigen::Isometry3d& T_rob_cam, const Eigen::Isometry3d& T,
                                  const Eigen::Isometry3d& T_cam_ref) {
  return T_rob_cam * T * T_cam_ref;  // eq. 19
}

Eigen::Isometry3d pickPose(const PickFrames& f, const Eigen::Isometry3d& T_cam_obj) {
  return pickInRobotBase(f.T_rob_cam, T_cam_obj, cameraFromReference(f.T_rob_cam, f.T_rob_ref));
}

Eigen::Matrix3d zyxToRotation(const Eigen::Vector3d& rxyz) {
  return (Eigen::AngleAxisd(rxyz.z(), Eigen::Vector3d::UnitZ()) *
          Eigen::AngleAxisd(rxyz.y(), Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(rxyz.x(), Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

Eigen::Vector3d rotationToZyx(const Eigen::Matrix3d& R) {
  // R = Rz(c) Ry(b) Rx(a): r20 = -sin b, r00 = cos b cos c, r10 = cos b sin c,
  // r21 = cos b sin a, r22 = cos b cos a (e.g. Craig, Introduction to Robotics, sec. 2.8).
  const double cb = std::hypot(R(0, 0), R(1, 0));
  const double b = std::atan2(-R(2, 0), cb);
  // 1e-7 rad of cos(b) is below the controller's 0.0001 deg resolution (1.7e-6 rad).
  if (cb < 1e-7) {
    // Gimbal lock: only c - a (b = +90) or c + a (b = -90) is defined; take a = 0, then
    // r01 = -sin c and r11 = cos c for either sign of b.
    return {0.0, b, std::atan2(-R(0, 1), R(1, 1))};
  }
  return {std::atan2(R(2, 1), R(2, 2)), b, std::atan2(R(1, 0), R(0, 0))};
}

Eigen::Matrix3d nearestRotation(const Eigen::Matrix3d& M) {
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(M, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
  D(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0 ? -1.0 : 1.0;
  return svd.matrixU() * D * svd.matrixV().transpose();
}

double orthonormalityError(const Eigen::Matrix3d& R) {
  return (R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
}

Eigen::Isometry3d pvarToPose(const PVar& p) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation() = Eigen::Vector3d(p.x, p.y, p.z) * 1e-3;
  T.linear() = zyxToRotation(Eigen::Vector3d(p.rx, p.ry, p.rz) * deg2rad(1e-4));
  return T;
}

namespace {
std::int32_t toUnits(double value, double scale, const char* what) {
  const double v = std::round(value * scale);
  if (!std::isfinite(v) || v > std::numeric_limits<std::int32_t>::max() ||
      v < std::numeric_limits<std::int32_t>::min()) {
    throw std::invalid_argument(std::string("position variable ") + what +
                                " is not finite or out of range");
  }
  return static_cast<std::int32_t>(v);
}
}  // namespace

PVar poseToPVar(const Eigen::Isometry3d& T) {
  if (!T.matrix().allFinite()) throw std::invalid_argument("pose has non-finite entries");
  const Eigen::Vector3d e = rotationToZyx(nearestRotation(T.linear()));
  const double to_units = 1e4 * rad2deg(1.0);
  PVar p;
  p.x = toUnits(T.translation().x(), 1e3, "X");
  p.y = toUnits(T.translation().y(), 1e3, "Y");
  p.z = toUnits(T.translation().z(), 1e3, "Z");
  p.rx = toUnits(e.x(), to_units, "Rx");
  p.ry = toUnits(e.y(), to_units, "Ry");
  p.rz = toUnits(e.z(), to_units, "Rz");
  return p;
}

namespace {
std::string degrees(std::int64_t units) {  // 0.0001 deg as "95 deg", "-12.5 deg"
  std::ostringstream os;
  os << std::setprecision(10) << static_cast<double>(units) * 1e-4 << " deg";
  return os.str();
}
}  // namespace

std::vector<std::string> pvarAngleWarnings(const PVar& p) {
  std::vector<std::string> w;
  constexpr std::int64_t kHalfTurn = 1800000, kQuarterTurn = 900000;  // 0.0001 deg
  const char* names[3] = {"Rx", "Ry", "Rz"};
  std::int64_t a[3] = {p.rx, p.ry, p.rz};
  for (int i = 0; i < 3; ++i) {
    if (a[i] >= -kHalfTurn && a[i] <= kHalfTurn) continue;
    // into (-180, 180]
    std::int64_t wrapped =
        ((a[i] + kHalfTurn) % (2 * kHalfTurn) + 2 * kHalfTurn) % (2 * kHalfTurn) - kHalfTurn;
    if (wrapped == -kHalfTurn) wrapped = kHalfTurn;
    w.push_back(std::string(names[i]) + " = " + degrees(a[i]) + " is beyond +-180 deg: taken as " +
                degrees(wrapped) + ", the same angle wrapped into (-180, 180]");
    a[i] = wrapped;
  }
  if (a[1] > kQuarterTurn || a[1] < -kQuarterTurn) {
    PVar same = p;
    same.rx = static_cast<std::int32_t>(a[0]);
    same.ry = static_cast<std::int32_t>(a[1]);
    same.rz = static_cast<std::int32_t>(a[2]);
    const PVar q = poseToPVar(pvarToPose(same));
    w.push_back("Ry = " + degrees(a[1]) +
                " is beyond +-90 deg, another solution of the same rotation (R = Rz*Ry*Rx): "
                "with Ry within +-90 deg it is Rx=" +
                std::to_string(q.rx) + " Ry=" + std::to_string(q.ry) +
                " Rz=" + std::to_string(q.rz) + " (" + degrees(q.rx) + ", " + degrees(q.ry) + ", " +
                degrees(q.rz) + "), as binpick writes P-variables");
  }
  return w;
}

double rotationDistance(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  return Eigen::AngleAxisd(a.linear().transpose() * b.linear()).angle();
}

double translationDistance(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  return (a.translation() - b.translation()).norm();
}

std::array<double, 12> toRowMajor12(const Eigen::Isometry3d& T) {
  std::array<double, 12> m{};
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) m[static_cast<std::size_t>(r * 4 + c)] = T.matrix()(r, c);
  return m;
}

Eigen::Isometry3d fromRowMajor12(const std::array<double, 12>& m) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) T.matrix()(r, c) = m[static_cast<std::size_t>(r * 4 + c)];
  return T;
}

std::string formatMatrix(const Eigen::Isometry3d& T, int precision) {
  std::ostringstream os;
  os << std::fixed << std::setprecision(precision);
  for (int r = 0; r < 4; ++r) {
    os << "[";
    for (int c = 0; c < 4; ++c) os << (c ? " " : "") << std::setw(precision + 6) << T.matrix()(r, c);
    os << "]\n";
  }
  return os.str();
}

}  // namespace binpick
