// The Eye-to-Hand hand-eye solver: the config check, OpenCV's methods as the initial estimate
// (with the rotation-diversity pose filter), the joint Levenberg-Marquardt refinement of
// T_rob_cam and T_flange_board with its per-pose diagnostics, and the comparison of the methods.
#include "calib/hand_eye.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <iomanip>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "calib/board.hpp"
#include "calib/calib_util.hpp"
#include "calib/dataset.hpp"
#include "cloud/types.hpp"
#include "core/config_io.hpp"
#include "core/pose.hpp"

namespace binpick {

void validate(const HandEyeConfig& c) {
  try {
    checkConfig(c);
  } catch (const ConfigError& e) {
    throw std::invalid_argument(e.what());
  }
}

std::vector<std::string> openCvMethods() {
  return {"tsai", "park", "horaud", "andreff", "daniilidis", "shah", "li"};
}

namespace {

cv::Mat toCv(const Eigen::Matrix3d& R) {
  cv::Mat m(3, 3, CV_64F);  // a fresh Mat per pose (eigen2cv writes into an existing one)
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) m.at<double>(r, c) = R(r, c);
  return m;
}
cv::Mat toCv(const Eigen::Vector3d& t) {
  cv::Mat m(3, 1, CV_64F);
  for (int r = 0; r < 3; ++r) m.at<double>(r) = t(r);
  return m;
}

/// Mean of rigid transforms: chordal L2 mean of the rotations (projected sum), mean translation.
Eigen::Isometry3d meanPose(const std::vector<Eigen::Isometry3d>& Ts) {
  Eigen::Matrix3d S = Eigen::Matrix3d::Zero();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  for (const auto& T : Ts) S += T.linear(), t += T.translation();
  Eigen::Isometry3d M = Eigen::Isometry3d::Identity();
  M.linear() = nearestRotation(S);
  M.translation() = t / static_cast<double>(Ts.size());
  return M;
}

/// T_flange_board given T_rob_cam: the mean of inverse(T_rob_flange_i) T_rob_cam T_cam_board_i.
Eigen::Isometry3d flangeBoardGiven(const std::vector<Observation>& obs,
                                   const Eigen::Isometry3d& T_rob_cam) {
  std::vector<Eigen::Isometry3d> Y;
  for (const auto& o : obs) Y.push_back(o.T_rob_flange.inverse() * T_rob_cam * o.T_cam_board);
  return meanPose(Y);
}

Eigen::Matrix3d skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d S;
  S << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return S;
}

Eigen::Isometry3d expSe3(const Eigen::Matrix<double, 6, 1>& xi) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  const Eigen::Vector3d w = xi.tail<3>();
  if (w.norm() > 0) T.linear() = Eigen::AngleAxisd(w.norm(), w.normalized()).toRotationMatrix();
  T.translation() = xi.head<3>();
  return T;
}

struct Residuals {
  double cost = 0;
  Eigen::Matrix<double, 12, 12> H = Eigen::Matrix<double, 12, 12>::Zero();
  Eigen::Matrix<double, 12, 1> g = Eigen::Matrix<double, 12, 1>::Zero();
};

/// Residuals of the chain q = X B_i Y p (X = T_cam_rob, B_i = T_rob_flange_i, Y =
/// T_flange_board) against every corner: 3D (mm) or reprojected (px). Jacobians for the
/// perturbations X <- exp(dx) X and Y <- Y exp(dy), dx, dy = (translation, rotation).
Residuals evaluate(const std::vector<Observation>& obs, const std::vector<Eigen::Vector3d>& model,
                   const Eigen::Isometry3d& X, const Eigen::Isometry3d& Y, bool reprojection,
                   const Intrinsics& K, bool jacobian) {
  Residuals r;
  for (const auto& o : obs) {
    const Eigen::Isometry3d M = X * o.T_rob_flange * Y;
    for (std::size_t k = 0; k < o.ids.size(); ++k) {
      const Eigen::Vector3d& p = model[static_cast<std::size_t>(o.ids[k])];
      const Eigen::Vector3d q = M * p;
      Eigen::Matrix<double, 3, 12> Jq;
      if (jacobian) {
        Jq.block<3, 3>(0, 0) = Eigen::Matrix3d::Identity();
        Jq.block<3, 3>(0, 3) = -skew(q);
        Jq.block<3, 3>(0, 6) = M.linear();
        Jq.block<3, 3>(0, 9) = -M.linear() * skew(p);
      }
      if (!reprojection) {
        const Eigen::Vector3d e = q - o.points[k];
        r.cost += e.squaredNorm();
        if (jacobian) r.H += Jq.transpose() * Jq, r.g += Jq.transpose() * e;
      } else {
        const double iz = 1.0 / q.z();
        const Eigen::Vector2d u(K.fx * q.x() * iz + K.cx, K.fy * q.y() * iz + K.cy);
        const Eigen::Vector2d e = u - o.pixels[k];
        r.cost += e.squaredNorm();
        if (jacobian) {
          Eigen::Matrix<double, 2, 3> Jp;
          Jp << K.fx * iz, 0, -K.fx * q.x() * iz * iz, 0, K.fy * iz, -K.fy * q.y() * iz * iz;
          const Eigen::Matrix<double, 2, 12> J = Jp * Jq;
          r.H += J.transpose() * J, r.g += J.transpose() * e;
        }
      }
    }
  }
  return r;
}

void requireThree(const std::vector<Observation>& obs, const std::string& what) {
  if (obs.size() < 3)
    throw std::runtime_error("only " + std::to_string(obs.size()) + " usable pose" +
                             (obs.size() == 1 ? "" : "s") + " " + what +
                             ": hand-eye calibration needs at least 3 (10-20 recommended)");
}

/// Metres where millimetres are expected, or one pose in another unit than the rest.
void checkUnits(const std::vector<Observation>& obs) {
  std::vector<double> norms;
  for (const auto& o : obs) {
    const double n = o.T_rob_flange.translation().norm();
    if (n < 10.0)
      throw std::runtime_error("robot pose " + o.name + ": the flange is " + std::to_string(n) +
                               " from the robot base: this looks like metres, the poses must be "
                               "in mm (declare units: m in ROS-style files)");
    const double b = o.T_cam_board.translation().norm();
    if (b < 10.0)
      throw std::runtime_error("capture of pose " + o.name + ": the board is " + std::to_string(b) +
                               " from the camera: the capture looks like metres (cloud_units: m)");
    norms.push_back(n);
  }
  std::vector<double> sorted = norms;
  std::sort(sorted.begin(), sorted.end());
  const double median = sorted[sorted.size() / 2];
  for (std::size_t i = 0; i < obs.size(); ++i)
    if (norms[i] > 20.0 * median || norms[i] < median / 20.0)
      throw std::runtime_error("robot pose " + obs[i].name + ": the flange is " +
                               std::to_string(norms[i]) + " mm from the base, the median pose " +
                               std::to_string(median) + " mm: mixed units?");
}

}  // namespace

RotationDiversity rotationDiversity(const std::vector<Observation>& obs, const HandEyeConfig& cfg,
                                    std::vector<std::size_t>* kept) {
  RotationDiversity d;
  const std::size_t n = obs.size();
  Eigen::Matrix3d S = Eigen::Matrix3d::Zero();
  std::vector<std::vector<double>> angle(n, std::vector<double>(n, 0.0));
  double sum = 0;
  int pairs = 0;
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t j = i + 1; j < n; ++j) {
      // Relative motion of the flange in the robot base.
      const Eigen::AngleAxisd aa(obs[j].T_rob_flange.linear() *
                                 obs[i].T_rob_flange.linear().transpose());
      const double a = rad2deg(aa.angle());
      angle[i][j] = angle[j][i] = a;
      d.max_pair_deg = std::max(d.max_pair_deg, a);
      sum += a, ++pairs;
      if (a >= cfg.min_pair_rotation_deg && a <= cfg.max_pair_rotation_deg) {
        S += aa.axis() * aa.axis().transpose();
        ++d.pairs_used;
      }
    }
  d.mean_pair_deg = pairs ? sum / pairs : 0;
  if (d.pairs_used > 0) {
    const Eigen::Vector3d ev = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(S).eigenvalues();
    d.axis_spread = ev(2) > 0 ? ev(1) / ev(2) : 0;
  }
  // OpenCV's calibrateHandEye uses every pair of the poses it is given, so the pair filter
  // becomes a pose filter: the largest set (greedy from each start) whose pairs all lie inside
  // [min, max] (near-zero pairs carry no rotation information; near-180-degree pairs break
  // Tsai's modified Rodrigues vectors, opencv #24897).
  std::vector<std::size_t> best;
  for (std::size_t s = 0; s < n; ++s) {
    std::vector<std::size_t> set{s};
    for (std::size_t k = 1; k < n; ++k) {
      const std::size_t i = (s + k) % n;
      const bool ok = std::all_of(set.begin(), set.end(), [&](std::size_t j) {
        return angle[i][j] >= cfg.min_pair_rotation_deg && angle[i][j] <= cfg.max_pair_rotation_deg;
      });
      if (ok) set.push_back(i);
    }
    if (set.size() > best.size()) best = set;
  }
  std::sort(best.begin(), best.end());
  d.poses_used_initial = static_cast<int>(best.size());
  if (kept) *kept = best;
  return d;
}

Eigen::Isometry3d openCvHandEye(const std::vector<Observation>& all, const std::string& method,
                                const HandEyeConfig& cfg, Eigen::Isometry3d* T_flange_board) {
  const auto methods = openCvMethods();
  const auto it = std::find(methods.begin(), methods.end(), method);
  if (it == methods.end()) throw std::runtime_error("unknown hand-eye method '" + method + "'");
  const int index = static_cast<int>(it - methods.begin());
  Eigen::Isometry3d T_rob_cam;
  if (index < 5) {
    std::vector<std::size_t> kept;
    rotationDiversity(all, cfg, &kept);
    std::vector<Observation> obs;
    for (auto k : kept) obs.push_back(all[k]);
    requireThree(obs, "for " + method + " after leaving out pose pairs rotating less than " +
                          std::to_string(cfg.min_pair_rotation_deg) + " or more than " +
                          std::to_string(cfg.max_pair_rotation_deg) + " deg");
    // Eye-to-Hand through the eye-in-hand solver: base->flange (inverted robot poses) in the
    // gripper2base slots; the result "cam2gripper" is then camera->base = T_rob_cam.
    std::vector<cv::Mat> Rg, tg, Rt, tt;
    for (const auto& o : obs) {
      const Eigen::Isometry3d T_flange_rob = o.T_rob_flange.inverse();
      Rg.push_back(toCv(Eigen::Matrix3d(T_flange_rob.linear())));
      tg.push_back(toCv(Eigen::Vector3d(T_flange_rob.translation())));
      Rt.push_back(toCv(Eigen::Matrix3d(o.T_cam_board.linear())));
      tt.push_back(toCv(Eigen::Vector3d(o.T_cam_board.translation())));
    }
    cv::Mat R, t;
    cv::calibrateHandEye(Rg, tg, Rt, tt, R, t, static_cast<cv::HandEyeCalibrationMethod>(index));
    T_rob_cam = fromCv(R, t);
    if (T_flange_board) *T_flange_board = flangeBoardGiven(all, T_rob_cam);
  } else {
    requireThree(all, "for " + method);
    // Robot-world/hand-eye AX = ZB (Shah 2013, Li 2010) with the roles mapped for Eye-to-Hand:
    // "world2cam" = T_board_cam, "base2gripper" = T_flange_rob; then "base2world" = T_cam_rob
    // and "gripper2cam" = T_board_flange.
    std::vector<cv::Mat> Rw, tw, Rb, tb;
    for (const auto& o : all) {
      const Eigen::Isometry3d A = o.T_cam_board.inverse(), B = o.T_rob_flange.inverse();
      Rw.push_back(toCv(Eigen::Matrix3d(A.linear())));
      tw.push_back(toCv(Eigen::Vector3d(A.translation())));
      Rb.push_back(toCv(Eigen::Matrix3d(B.linear())));
      tb.push_back(toCv(Eigen::Vector3d(B.translation())));
    }
    cv::Mat R1, t1, R2, t2;
    cv::calibrateRobotWorldHandEye(Rw, tw, Rb, tb, R1, t1, R2, t2,
                                   static_cast<cv::RobotWorldHandEyeCalibrationMethod>(index - 5));
    T_rob_cam = fromCv(R1, t1).inverse();
    if (T_flange_board) *T_flange_board = fromCv(R2, t2).inverse();
  }
  if (!T_rob_cam.matrix().allFinite())
    throw std::runtime_error("OpenCV " + method + " returned a non-finite T_rob_cam");
  return T_rob_cam;
}

HandEyeResult calibrateEyeToHand(const std::vector<Observation>& obs, const HandEyeConfig& cfg,
                                 const std::optional<CameraModel>& camera) {
  validate(cfg);
  requireThree(obs, "");
  checkUnits(obs);
  HandEyeResult res;
  std::vector<std::size_t> kept;
  res.diversity = rotationDiversity(obs, cfg, &kept);
  if (res.diversity.max_pair_deg < cfg.min_pair_rotation_deg)
    throw std::runtime_error("the robot poses differ by at most " +
                             std::to_string(res.diversity.max_pair_deg) +
                             " deg in rotation: the rotation of T_rob_cam cannot be found; tilt "
                             "the board by 20-40 deg about at least two axes");
  if (res.diversity.axis_spread < cfg.min_axis_spread) {
    Eigen::Matrix3d S = Eigen::Matrix3d::Zero();
    for (std::size_t i = 0; i < obs.size(); ++i)
      for (std::size_t j = i + 1; j < obs.size(); ++j) {
        const Eigen::AngleAxisd aa(obs[j].T_rob_flange.linear() *
                                   obs[i].T_rob_flange.linear().transpose());
        if (rad2deg(aa.angle()) >= cfg.min_pair_rotation_deg)
          S += aa.axis() * aa.axis().transpose();
      }
    const Eigen::Vector3d a =
        Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(S).eigenvectors().col(2);
    std::ostringstream os;
    os << std::fixed << std::setprecision(2) << "[" << a.x() << ", " << a.y() << ", " << a.z()
       << "]";
    throw std::runtime_error(
        "the robot poses rotate about one axis only (about " + os.str() +
        " in the robot base; axis spread " + std::to_string(res.diversity.axis_spread) +
        "): the solution is not unique along that axis; add poses tilted about a second axis");
  }
  const bool have_points = std::all_of(obs.begin(), obs.end(), [](const Observation& o) {
    return o.points.size() == o.ids.size() && !o.points.empty();
  });
  const bool have_pixels = std::all_of(obs.begin(), obs.end(), [](const Observation& o) {
    return o.pixels.size() == o.ids.size() && !o.pixels.empty();
  });
  std::string mode = cfg.residual;
  if (mode == "auto") mode = have_points ? "3d" : "reprojection";
  if (mode == "3d" && !have_points)
    throw std::runtime_error("residual 3d needs 3D corners in every pose (cloud captures)");
  if (mode == "reprojection" && (!have_pixels || !camera))
    throw std::runtime_error("residual reprojection needs image corners and the intrinsics");
  res.residual = mode;
  const bool reproj = mode == "reprojection";
  const Intrinsics K = camera ? camera->K : Intrinsics{};

  // Initial estimate from OpenCV; the robot-world methods need no pose pairs and take over when
  // the pair filter leaves too few poses.
  Eigen::Isometry3d Y0;
  res.initial_method = cfg.initial;
  try {
    res.initial_T_rob_cam = openCvHandEye(obs, cfg.initial, cfg, &Y0);
  } catch (const std::exception& e) {
    res.warnings.push_back("initial estimate " + cfg.initial + " failed (" + e.what() +
                           "); using shah");
    res.initial_method = "shah";
    res.initial_T_rob_cam = openCvHandEye(obs, "shah", cfg, &Y0);
  }

  // Joint refinement of X = T_cam_rob and Y = T_flange_board over every corner residual
  // (Levenberg-Marquardt, Marquardt's diagonal scaling), as in the bundle-adjusting
  // formulations of hand-eye calibration (e.g. Tabb & Ahmad Yousef 2017; Koide & Menegatti 2019).
  const auto model = boardCorners(cfg.board);
  Eigen::Isometry3d X = res.initial_T_rob_cam.inverse(), Y = Y0;
  Residuals cur = evaluate(obs, model, X, Y, reproj, K, true);
  double lambda = 1e-4;
  for (int it = 0; it < cfg.max_iterations; ++it) {
    res.iterations = it + 1;
    Eigen::Matrix<double, 12, 12> A = cur.H;
    A.diagonal() += lambda * cur.H.diagonal().cwiseMax(1e-12);
    const Eigen::Matrix<double, 12, 1> step = A.ldlt().solve(-cur.g);
    if (!step.allFinite()) break;
    const Eigen::Isometry3d Xn = expSe3(step.head<6>()) * X;
    const Eigen::Isometry3d Yn = Y * expSe3(step.tail<6>());
    const Residuals next = evaluate(obs, model, Xn, Yn, reproj, K, true);
    if (next.cost < cur.cost) {
      X = Xn, Y = Yn;
      const double gain = cur.cost - next.cost;
      cur = next;
      lambda = std::max(lambda / 10.0, 1e-12);
      if (step.norm() < 1e-12 || gain <= 1e-16 * std::max(cur.cost, 1e-30)) break;
    } else {
      lambda *= 10.0;
      if (lambda > 1e10) break;
    }
  }
  X.linear() = nearestRotation(X.linear());
  Y.linear() = nearestRotation(Y.linear());
  res.T_rob_cam = X.inverse();
  res.T_flange_board = Y;

  // Per-pose diagnostics.
  std::vector<double> rms_list;
  for (const auto& o : obs) {
    PoseResidual pr;
    pr.name = o.name;
    pr.corners = static_cast<int>(o.ids.size());
    const Eigen::Isometry3d M = X * o.T_rob_flange * Y;
    double s3 = 0, s2 = 0;
    for (std::size_t k = 0; k < o.ids.size(); ++k) {
      const Eigen::Vector3d q = M * model[static_cast<std::size_t>(o.ids[k])];
      if (k < o.points.size()) {
        const double e = (q - o.points[k]).norm();
        s3 += e * e, pr.max_mm = std::max(pr.max_mm, e);
      }
      if (k < o.pixels.size() && camera) {
        const Eigen::Vector2d u(K.fx * q.x() / q.z() + K.cx, K.fy * q.y() / q.z() + K.cy);
        const double e = (u - o.pixels[k]).norm();
        s2 += e * e, pr.max_px = std::max(pr.max_px, e);
      }
    }
    if (!o.points.empty()) pr.rms_mm = std::sqrt(s3 / static_cast<double>(o.points.size()));
    if (!o.pixels.empty() && camera)
      pr.rms_px = std::sqrt(s2 / static_cast<double>(o.pixels.size()));
    pr.pose_mm = translationDistance(M, o.T_cam_board);
    pr.pose_deg = rad2deg(rotationDistance(M, o.T_cam_board));
    rms_list.push_back(reproj ? pr.rms_px : pr.rms_mm);
    res.poses.push_back(pr);
  }
  std::vector<double> sorted = rms_list;
  std::sort(sorted.begin(), sorted.end());
  const double median = sorted[sorted.size() / 2];
  const double limit = reproj ? cfg.outlier_px : cfg.outlier_mm;
  for (auto& pr : res.poses) {
    const double v = reproj ? pr.rms_px : pr.rms_mm;
    if (v > limit && v > 3.0 * median) {
      pr.outlier = true;
      std::ostringstream os;
      os << std::fixed << std::setprecision(3) << "pose " << pr.name << " is an outlier: RMS " << v
         << (reproj ? " px" : " mm") << " (median " << median << "), board pose off by "
         << pr.pose_mm << " mm / " << pr.pose_deg
         << " deg: check its robot pose (typed wrong? board slipped?) or drop it";
      res.warnings.push_back(os.str());
    }
  }
  const double n = static_cast<double>(res.poses.size());
  for (const auto& pr : res.poses) {
    res.mean_mm += pr.rms_mm / n, res.max_mm = std::max(res.max_mm, pr.max_mm);
    res.mean_px += pr.rms_px / n, res.max_px = std::max(res.max_px, pr.max_px);
    res.mean_pose_mm += pr.pose_mm / n, res.max_pose_mm = std::max(res.max_pose_mm, pr.pose_mm);
    res.mean_pose_deg += pr.pose_deg / n,
        res.max_pose_deg = std::max(res.max_pose_deg, pr.pose_deg);
  }
  for (std::size_t i = 0; i < obs.size(); ++i)
    for (std::size_t j = i + 1; j < obs.size(); ++j) {
      const double a = rad2deg(rotationDistance(obs[i].T_rob_flange, obs[j].T_rob_flange));
      const double t = translationDistance(obs[i].T_rob_flange, obs[j].T_rob_flange);
      if (a < cfg.similar_rotation_deg && t < cfg.similar_translation_mm) {
        std::ostringstream os;
        os << std::fixed << std::setprecision(2) << "poses " << obs[i].name << " and "
           << obs[j].name << " are too similar (" << a << " deg, " << t
           << " mm apart): the second adds nothing";
        res.warnings.push_back(os.str());
      }
    }
  if (res.diversity.max_pair_deg < 30.0)
    res.warnings.push_back(
        "the poses rotate at most " + std::to_string(res.diversity.max_pair_deg) +
        " deg against each other: 30-90 deg makes T_rob_cam far better determined");
  if (obs.size() < 8)
    res.warnings.push_back("only " + std::to_string(obs.size()) + " poses: 10-20 are recommended");
  return res;
}

std::vector<MethodComparison> compareMethods(const std::vector<Observation>& obs,
                                             const HandEyeConfig& cfg,
                                             const std::optional<CameraModel>& camera,
                                             const std::optional<Eigen::Isometry3d>& truth) {
  std::vector<MethodComparison> rows;
  const HandEyeResult ours = calibrateEyeToHand(obs, cfg, camera);
  const Eigen::Isometry3d ref = truth ? *truth : ours.T_rob_cam;
  const auto model = boardCorners(cfg.board);
  const auto rms3d = [&](const Eigen::Isometry3d& X, const Eigen::Isometry3d& Y) {
    double s = 0;
    std::size_t n = 0;
    for (const auto& o : obs)
      for (std::size_t k = 0; k < o.points.size() && k < o.ids.size(); ++k, ++n)
        s += (X.inverse() * o.T_rob_flange * Y * model[static_cast<std::size_t>(o.ids[k])] -
              o.points[k])
                 .squaredNorm();
    return n ? std::sqrt(s / static_cast<double>(n)) : 0.0;
  };
  for (const auto& m : openCvMethods()) {
    MethodComparison row;
    row.method = m;
    try {
      Eigen::Isometry3d Y;
      row.T_rob_cam = openCvHandEye(obs, m, cfg, &Y);
      row.error_mm = translationDistance(row.T_rob_cam, ref);
      row.error_deg = rad2deg(rotationDistance(row.T_rob_cam, ref));
      row.rms_mm = rms3d(row.T_rob_cam, Y);
    } catch (const std::exception& e) {
      row.failure = e.what();
    }
    rows.push_back(row);
  }
  MethodComparison b;
  b.method = "binpick";
  b.T_rob_cam = ours.T_rob_cam;
  b.error_mm = translationDistance(ours.T_rob_cam, ref);
  b.error_deg = rad2deg(rotationDistance(ours.T_rob_cam, ref));
  b.rms_mm = rms3d(ours.T_rob_cam, ours.T_flange_board);
  rows.push_back(b);
  return rows;
}

}  // namespace binpick
