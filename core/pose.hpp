#pragma once
/// \file pose.hpp
/// Pose conventions and the thesis' transformation chain.
///
/// `T_a_b` maps points from frame b into frame a: p_a = T_a_b * p_b. Translations in mm.
/// Frames: rob (robot base), cam (camera), obj (a detected part), ref (the model in its taught
/// reference pose), tcp (the pick pose the robot moves to).

#include <Eigen/Geometry>

#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace binpick {

/// Eq. 17 of the thesis (sec. 6.3): the taught reference pose seen from the camera,
/// T_cam_ref = inverse(T_rob_cam) * T_rob_ref.
Eigen::Isometry3d cameraFromReference(const Eigen::Isometry3d& T_rob_cam,
                                      const Eigen::Isometry3d& T_rob_ref);

/// Eq. 18: the full detection, T = T_icp * T_init (ICP refines the coarse hypothesis).
Eigen::Isometry3d composeDetection(const Eigen::Isometry3d& T_icp,
                                   const Eigen::Isometry3d& T_init);

/// Eq. 19: the pick pose in the robot base, T_rob_new = T_rob_cam * T * T_cam_ref, where T moves
/// the model from where it was taught to where it lies now (camera frame).
Eigen::Isometry3d pickInRobotBase(const Eigen::Isometry3d& T_rob_cam, const Eigen::Isometry3d& T,
                                  const Eigen::Isometry3d& T_cam_ref);

/// The transforms that turn a detection into a pick (thesis sec. 6.3).
struct PickFrames {
  Eigen::Isometry3d T_rob_cam = Eigen::Isometry3d::Identity();  ///< hand-eye calibration
  Eigen::Isometry3d T_rob_ref = Eigen::Isometry3d::Identity();  ///< taught reference pose
};

/// The pick pose in the robot base for a part at T_cam_obj: eq. 17, then eq. 19. T_cam_obj moves
/// the model from the pose it was taught in to where it lies now, so the taught TCP moves with it.
Eigen::Isometry3d pickPose(const PickFrames& frames, const Eigen::Isometry3d& T_cam_obj);

/// A Yaskawa Cartesian position variable: X, Y, Z in 0.001 mm; Rx, Ry, Rz in 0.0001 degree;
/// R = Rz(rz) * Ry(ry) * Rx(rx) (docs/yaskawa.md "Units and the rotation convention"; MotoROS2
/// MathConstants.h).
struct PVar {
  std::int32_t x = 0, y = 0, z = 0;
  std::int32_t rx = 0, ry = 0, rz = 0;
  bool operator==(const PVar& o) const {
    return x == o.x && y == o.y && z == o.z && rx == o.rx && ry == o.ry && rz == o.rz;
  }
};

/// The frame of a position variable (translation in mm).
Eigen::Isometry3d pvarToPose(const PVar& p);

/// The position variable of a frame, rounded to the controller's units. The rotation is
/// projected onto SO(3) first (ICP output is orthonormal only to ~1e-5). Near gimbal lock
/// (|Ry| = 90 deg) Rx is set to 0 and Rz carries the whole rotation about the vertical, as the
/// controller does. Throws std::invalid_argument for non-finite input or a translation beyond
/// the int32 range of 0.001 mm (+-2147 m).
PVar poseToPVar(const Eigen::Isometry3d& T);

/// What a person should be told about a position variable's angles, one line each (empty when
/// nothing): an angle beyond +-180 deg is the same angle wrapped into the range (said, with the
/// wrapped value); an Ry beyond +-90 deg after that is the same rotation as another triple with
/// Ry within +-90, the form poseToPVar gives (said, with that triple from poseToPVar).
std::vector<std::string> pvarAngleWarnings(const PVar& p);

/// ZYX Euler angles (rx, ry, rz) in radians with R = Rz*Ry*Rx; gimbal lock handled as above.
Eigen::Vector3d rotationToZyx(const Eigen::Matrix3d& R);
Eigen::Matrix3d zyxToRotation(const Eigen::Vector3d& rxyz);

/// Nearest rotation matrix (Frobenius norm) via SVD, det = +1.
Eigen::Matrix3d nearestRotation(const Eigen::Matrix3d& M);

/// Largest |entry| of R^T R - I: how far a matrix is from orthonormal.
double orthonormalityError(const Eigen::Matrix3d& R);

/// Angle of the rotation between two poses, radians.
double rotationDistance(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b);
/// Distance between the translations of two poses, mm.
double translationDistance(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b);

/// 12 numbers in the thesis' socket order "nx,ox,ax,px,ny,oy,ay,py,nz,oz,az,pz" (row-major 3x4).
std::array<double, 12> toRowMajor12(const Eigen::Isometry3d& T);
/// Inverse of toRowMajor12; the rotation is taken as given (check it with orthonormalityError).
Eigen::Isometry3d fromRowMajor12(const std::array<double, 12>& m);

/// Human-readable 4x4 matrix, one row per line.
std::string formatMatrix(const Eigen::Isometry3d& T, int precision = 6);

constexpr double kPi = 3.14159265358979323846;
constexpr double deg2rad(double d) { return d * kPi / 180.0; }
constexpr double rad2deg(double r) { return r * 180.0 / kPi; }

}  // namespace binpick
