// Eye-to-Hand hand-eye calibration: pose files, datasets, the solve and its diagnostics.
#include "binpick/calibration.hpp"

#include <pcl/io/pcd_io.h>
#include <yaml-cpp/yaml.h>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <fstream>
#include <iomanip>
#include <map>
#include <numeric>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <random>
#include <regex>
#include <sstream>
#include <stdexcept>

#include "binpick/config_io.hpp"
#include "binpick/pose.hpp"

namespace binpick {

namespace fs = std::filesystem;

// ---------------------------------------------------------------------------------------------
// Pose files

namespace {

std::string readText(const fs::path& p) {
  std::ifstream in(p);
  if (!in) throw std::runtime_error(p.string() + ": no such file or not readable");
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

/// A 4x4 matrix (mm) checked to be rigid; the rotation projected onto SO(3).
Eigen::Isometry3d rigidFrom(const Eigen::Matrix4d& M, const std::string& where) {
  if (!M.allFinite()) throw std::runtime_error(where + ": the matrix has non-finite entries");
  if ((M.row(3) - Eigen::RowVector4d(0, 0, 0, 1)).cwiseAbs().maxCoeff() > 1e-6)
    throw std::runtime_error(where + ": the last row of the 4x4 matrix must be 0 0 0 1");
  const Eigen::Matrix3d R = M.topLeftCorner<3, 3>();
  if (orthonormalityError(R) > 1e-3 || R.determinant() < 0)
    throw std::runtime_error(where + ": the rotation part is not a rotation (R^T R - I = " +
                             std::to_string(orthonormalityError(R)) + ")");
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = nearestRotation(R);
  T.translation() = M.topRightCorner<3, 1>();
  return T;
}

Eigen::Isometry3d fromQuaternion(double x, double y, double z, double qx, double qy, double qz,
                                 double qw, double scale, const std::string& where) {
  Eigen::Quaterniond q(qw, qx, qy, qz);
  if (!(std::abs(q.norm() - 1.0) < 1e-3))
    throw std::runtime_error(
        where + ": the quaternion is not of unit length (|q| = " + std::to_string(q.norm()) + ")");
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = q.normalized().toRotationMatrix();
  T.translation() = Eigen::Vector3d(x, y, z) * scale;
  return T;
}

/// Six numbers of a position variable: integers are controller units (0.001 mm, 0.0001 deg),
/// numbers with a decimal point are mm and degrees.
Eigen::Isometry3d fromSix(const std::vector<std::string>& v, const std::string& where) {
  if (v.size() != 6)
    throw std::runtime_error(where + ": a position variable has 6 values X Y Z Rx Ry Rz, got " +
                             std::to_string(v.size()));
  const bool decimal = std::any_of(v.begin(), v.end(), [](const std::string& s) {
    return s.find_first_of(".eE") != std::string::npos;
  });
  std::vector<double> d;
  for (const auto& s : v) {
    try {
      std::size_t used = 0;
      d.push_back(std::stod(s, &used));
      if (used != s.size()) throw std::invalid_argument(s);
    } catch (const std::exception&) {
      throw std::runtime_error(where + ": '" + s + "' is not a number");
    }
  }
  if (!decimal) {
    PVar p;
    for (double x : d)
      if (std::abs(x) > 2147483647.0)
        throw std::runtime_error(where + ": value out of int32 range");
    p.x = static_cast<std::int32_t>(d[0]), p.y = static_cast<std::int32_t>(d[1]);
    p.z = static_cast<std::int32_t>(d[2]), p.rx = static_cast<std::int32_t>(d[3]);
    p.ry = static_cast<std::int32_t>(d[4]), p.rz = static_cast<std::int32_t>(d[5]);
    return pvarToPose(p);
  }
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation() << d[0], d[1], d[2];
  T.linear() = zyxToRotation(Eigen::Vector3d(deg2rad(d[3]), deg2rad(d[4]), deg2rad(d[5])));
  return T;
}

std::vector<std::string> scalars(const YAML::Node& n) {
  std::vector<std::string> v;
  for (const auto& x : n) v.push_back(x.as<std::string>());
  return v;
}

Eigen::Matrix4d matrixFromYaml(const YAML::Node& n, const std::string& where) {
  std::vector<double> v;
  if (n.IsSequence() && n.size() == 4 && n[0].IsSequence()) {
    for (const auto& row : n)
      for (const auto& x : row) v.push_back(x.as<double>());
  } else {
    v = n.as<std::vector<double>>();
  }
  if (v.size() != 16) throw std::runtime_error(where + ": expected a 4x4 matrix (16 numbers)");
  Eigen::Matrix4d M;
  for (int i = 0; i < 16; ++i) M(i / 4, i % 4) = v[static_cast<std::size_t>(i)];
  return M;
}

}  // namespace

Eigen::Isometry3d loadRobotPose(const fs::path& path) {
  const std::string name = path.string();
  const std::string text = readText(path);
  // OpenCV FileStorage YAML (thesis / Zivid: %YAML:1.0, PoseState: !!opencv-matrix, mm).
  if (text.rfind("%YAML", 0) == 0 || text.find("!!opencv-matrix") != std::string::npos) {
    cv::FileStorage fsr;
    try {
      fsr.open(name, cv::FileStorage::READ);
    } catch (const cv::Exception& e) {
      throw std::runtime_error(name + ": not a readable OpenCV YAML file (" + e.msg + ")");
    }
    if (!fsr.isOpened()) throw std::runtime_error(name + ": not a readable OpenCV YAML file");
    cv::Mat m;
    fsr["PoseState"] >> m;
    if (m.empty())
      throw std::runtime_error(name + ": no 'PoseState' matrix (OpenCV YAML pose file)");
    if (m.rows != 4 || m.cols != 4)
      throw std::runtime_error(name + ": PoseState is " + std::to_string(m.rows) + "x" +
                               std::to_string(m.cols) + ", expected 4x4");
    m.convertTo(m, CV_64F);
    Eigen::Matrix4d M;
    for (int r = 0; r < 4; ++r)
      for (int c = 0; c < 4; ++c) M(r, c) = m.at<double>(r, c);
    return rigidFrom(M, name + ": PoseState");
  }
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception&) {
    root = YAML::Node();
  }
  try {
    if (root.IsMap()) {
      // ROS style: position + orientation (geometry_msgs/Pose), or flat x y z qx qy qz qw.
      const std::string units = root["units"] ? root["units"].as<std::string>() : "m";
      if (units != "m" && units != "mm")
        throw std::runtime_error(name + ": units must be m or mm, got '" + units + "'");
      const double scale = units == "m" ? 1000.0 : 1.0;
      const YAML::Node pose = root["pose"] && root["pose"].IsMap() ? root["pose"] : root;
      if (pose["position"] && pose["orientation"]) {
        const auto p = pose["position"], q = pose["orientation"];
        return fromQuaternion(p["x"].as<double>(), p["y"].as<double>(), p["z"].as<double>(),
                              q["x"].as<double>(), q["y"].as<double>(), q["z"].as<double>(),
                              q["w"].as<double>(), scale, name);
      }
      if (pose["x"] && pose["qw"])
        return fromQuaternion(pose["x"].as<double>(), pose["y"].as<double>(),
                              pose["z"].as<double>(), pose["qx"].as<double>(),
                              pose["qy"].as<double>(), pose["qz"].as<double>(),
                              pose["qw"].as<double>(), scale, name);
      for (const char* k : {"T_rob_flange", "pose", "matrix"})
        if (root[k] && root[k].IsSequence()) return rigidFrom(matrixFromYaml(root[k], name), name);
      for (const auto& kv : root) {
        const auto k = kv.first.as<std::string>();
        if (k == "pvar" || std::regex_match(k, std::regex("P[0-9]+")))
          return fromSix(scalars(kv.second), name + ": " + k);
      }
      throw std::runtime_error(name +
                               ": no robot pose found (PoseState, position + orientation, "
                               "x y z qx qy qz qw, pvar, or a 4x4 T_rob_flange)");
    }
  } catch (const YAML::Exception& e) {
    throw std::runtime_error(name + ": " + e.what());
  }
  // A text line of six numbers, e.g. "P500=513422,-147647,-445163,-1799952,21,-999981".
  std::string line = text.substr(0, text.find('\n'));
  if (const auto eq = line.find('='); eq != std::string::npos) line = line.substr(eq + 1);
  std::replace(line.begin(), line.end(), ',', ' ');
  std::istringstream ss(line);
  std::vector<std::string> v;
  for (std::string s; ss >> s;) v.push_back(s);
  return fromSix(v, name);
}

void writePoseOpenCv(const fs::path& path, const Eigen::Isometry3d& T) {
  cv::FileStorage fsw(path.string(), cv::FileStorage::WRITE);
  if (!fsw.isOpened()) throw std::runtime_error(path.string() + ": cannot write");
  cv::Mat m(4, 4, CV_64F);
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) m.at<double>(r, c) = T.matrix()(r, c);
  fsw << "PoseState" << m;
}

void writePoseRos(const fs::path& path, const Eigen::Isometry3d& T, bool metres) {
  std::ofstream out(path);
  if (!out) throw std::runtime_error(path.string() + ": cannot write");
  const Eigen::Quaterniond q(T.linear());
  const Eigen::Vector3d t = T.translation() / (metres ? 1000.0 : 1.0);
  out << std::setprecision(10) << "# flange pose in the robot base (geometry_msgs/Pose)\n"
      << "units: " << (metres ? "m" : "mm") << "\n"
      << "position: {x: " << t.x() << ", y: " << t.y() << ", z: " << t.z() << "}\n"
      << "orientation: {x: " << q.x() << ", y: " << q.y() << ", z: " << q.z() << ", w: " << q.w()
      << "}\n";
}

void writePosePVar(const fs::path& path, const Eigen::Isometry3d& T) {
  std::ofstream out(path);
  if (!out) throw std::runtime_error(path.string() + ": cannot write");
  const PVar p = poseToPVar(T);
  out << p.x << "," << p.y << "," << p.z << "," << p.rx << "," << p.ry << "," << p.rz << "\n";
}

// ---------------------------------------------------------------------------------------------
// Datasets

CameraModel loadCameraModel(const fs::path& path) {
  YAML::Node n;
  try {
    n = YAML::LoadFile(path.string());
  } catch (const YAML::Exception& e) {
    throw std::runtime_error(path.string() + ": cannot read intrinsics (" + e.what() + ")");
  }
  if (n["intrinsics"]) n = n["intrinsics"];
  CameraModel m;
  try {
    m.K.fx = n["fx"].as<double>(), m.K.fy = n["fy"].as<double>();
    m.K.cx = n["cx"].as<double>(), m.K.cy = n["cy"].as<double>();
    m.K.width = n["width"].as<int>(), m.K.height = n["height"].as<int>();
    if (n["distortion"]) m.distortion = n["distortion"].as<std::vector<double>>();
  } catch (const YAML::Exception&) {
    throw std::runtime_error(path.string() + ": intrinsics need fx, fy, cx, cy, width, height");
  }
  if (!(m.K.fx > 0 && m.K.fy > 0))
    throw std::runtime_error(path.string() + ": fx and fy must be positive");
  return m;
}

namespace {
std::string lastNumber(const std::string& stem) {
  std::smatch m;
  std::string last;
  for (auto it = stem.cbegin(); std::regex_search(it, stem.cend(), m, std::regex("[0-9]+"));
       it = m.suffix().first)
    last = m.str();
  return last.empty() ? last : std::to_string(std::stoll(last));
}
std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
  return s;
}
}  // namespace

Dataset loadDataset(const fs::path& path) {
  Dataset d;
  if (!fs::exists(path)) throw std::runtime_error(path.string() + ": no such file or directory");
  if (fs::is_directory(path)) {
    std::map<std::string, fs::path> poses, captures;
    for (const auto& e : fs::directory_iterator(path)) {
      if (!e.is_regular_file()) continue;
      const std::string stem = lower(e.path().stem().string()),
                        ext = lower(e.path().extension().string());
      const std::string key = lastNumber(stem);
      if (stem == "camera" || stem == "intrinsics") {
        d.camera = loadCameraModel(e.path());
        continue;
      }
      if (key.empty() || stem.rfind("dataset", 0) == 0 || stem.rfind("truth", 0) == 0 ||
          stem.rfind("hand_eye", 0) == 0)
        continue;
      if (ext == ".yaml" || ext == ".yml" || ext == ".txt") {
        if (poses.count(key))
          throw std::runtime_error(path.string() + ": two pose files numbered " + key + ": " +
                                   poses[key].filename().string() + " and " +
                                   e.path().filename().string());
        poses[key] = e.path();
      } else if (ext == ".pcd" || ext == ".png" || ext == ".jpg" || ext == ".bmp") {
        // An organized cloud wins over an image of the same number.
        if (!captures.count(key) || ext == ".pcd") captures[key] = e.path();
      }
    }
    for (const auto& [k, p] : poses) {
      if (!captures.count(k))
        throw std::runtime_error(p.string() + ": no capture numbered " + k + " to pair with");
      d.samples.push_back({p.stem().string(), p, captures[k]});
    }
    for (const auto& [k, c] : captures)
      if (!poses.count(k)) throw std::runtime_error(c.string() + ": no robot pose numbered " + k);
    std::sort(d.samples.begin(), d.samples.end(), [](const auto& a, const auto& b) {
      return std::stoll(lastNumber(a.name)) < std::stoll(lastNumber(b.name));
    });
    return d;
  }
  const fs::path dir = path.parent_path();
  const auto rel = [&](const std::string& p) {
    return fs::path(p).is_absolute() ? fs::path(p) : dir / p;
  };
  YAML::Node root;
  try {
    root = YAML::LoadFile(path.string());
  } catch (const YAML::Exception& e) {
    throw std::runtime_error(path.string() + ": cannot read the dataset (" + e.what() + ")");
  }
  try {
    if (const auto in = root["intrinsics"]) {
      if (in.IsScalar()) {
        d.camera = loadCameraModel(rel(in.as<std::string>()));
      } else {
        CameraModel m;
        m.K.fx = in["fx"].as<double>(), m.K.fy = in["fy"].as<double>();
        m.K.cx = in["cx"].as<double>(), m.K.cy = in["cy"].as<double>();
        m.K.width = in["width"].as<int>(), m.K.height = in["height"].as<int>();
        if (in["distortion"]) m.distortion = in["distortion"].as<std::vector<double>>();
        d.camera = m;
      }
    }
    if (const auto u = root["cloud_units"]) {
      const auto s = u.as<std::string>();
      if (s != "mm" && s != "m")
        throw std::runtime_error("cloud_units must be mm or m, got '" + s + "'");
      d.cloud_scale = s == "m" ? 1000.0 : 1.0;
    }
    if (const auto b = root["board"]) {
      BoardConfig bc;
      YamlLoader loader(b, "board");
      describe(loader, bc);
      loader.finish();
      d.board = bc;
    }
    const auto samples = root["samples"];
    if (!samples || !samples.IsSequence())
      throw std::runtime_error("no 'samples:' list of {pose: FILE, capture: FILE}");
    for (const auto& s : samples) {
      if (!s["pose"] || !s["capture"])
        throw std::runtime_error("sample at line " + std::to_string(s.Mark().line + 1) +
                                 ": needs pose: and capture:");
      DatasetSample ds;
      ds.pose_file = rel(s["pose"].as<std::string>());
      ds.capture_file = rel(s["capture"].as<std::string>());
      ds.name = s["name"] ? s["name"].as<std::string>() : ds.pose_file.stem().string();
      d.samples.push_back(ds);
    }
  } catch (const YAML::Exception& e) {
    throw std::runtime_error(path.string() + ": " + e.what());
  } catch (const ConfigError& e) {
    throw std::runtime_error(path.string() + ": " + e.what());
  } catch (const std::runtime_error& e) {
    const std::string m = e.what();
    if (m.rfind(path.string(), 0) == 0) throw;
    throw std::runtime_error(path.string() + ": " + m);
  }
  return d;
}

// ---------------------------------------------------------------------------------------------
// The solve

void validate(const HandEyeConfig& c) {
  validate(c.board);
  auto oneOf = [](const std::string& v, std::initializer_list<const char*> ok, const char* key) {
    for (const char* o : ok)
      if (v == o) return;
    throw std::invalid_argument(std::string(key) + ": unexpected value '" + v + "'");
  };
  oneOf(c.board_pose, {"auto", "cloud", "pnp"}, "board_pose");
  oneOf(c.residual, {"auto", "3d", "reprojection"}, "residual");
  const auto methods = openCvMethods();
  if (std::find(methods.begin(), methods.end(), c.initial) == methods.end())
    throw std::invalid_argument("initial: unknown method '" + c.initial +
                                "' (tsai, park, horaud, andreff, daniilidis, shah, li)");
  if (!(c.min_pair_rotation_deg >= 0 && c.min_pair_rotation_deg < c.max_pair_rotation_deg &&
        c.max_pair_rotation_deg <= 180))
    throw std::invalid_argument("min/max_pair_rotation_deg: need 0 <= min < max <= 180");
  if (c.max_iterations < 1) throw std::invalid_argument("max_iterations must be at least 1");
  if (c.min_corners < 4) throw std::invalid_argument("min_corners must be at least 4");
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
Eigen::Isometry3d fromCv(const cv::Mat& R, const cv::Mat& t) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) T.linear()(r, c) = R.at<double>(r, c);
    T.translation()(r) = t.at<double>(r);
  }
  T.linear() = nearestRotation(T.linear());
  return T;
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

std::string methodsMarkdown(const std::vector<MethodComparison>& rows, bool against_truth) {
  std::ostringstream os;
  os << "| method | T_rob_cam error " << (against_truth ? "vs truth" : "vs binpick")
     << " (mm) | (deg) | 3D corner RMS (mm) |\n|---|---|---|---|\n";
  char line[256];
  for (const auto& r : rows) {
    if (!r.failure.empty()) {
      os << "| " << r.method << " | failed: " << r.failure << " | | |\n";
      continue;
    }
    std::snprintf(line, sizeof line, "| %s | %.4g | %.4g | %s |\n", r.method.c_str(), r.error_mm,
                  r.error_deg, r.rms_mm > 0 ? std::to_string(r.rms_mm).substr(0, 7).c_str() : "-");
    os << line;
  }
  return os.str();
}

// ---------------------------------------------------------------------------------------------
// Output

namespace {
std::string yamlMatrix(const Eigen::Isometry3d& T, const std::string& indent = "  ") {
  std::ostringstream os;
  os << std::setprecision(10);
  for (int r = 0; r < 4; ++r) {
    os << "\n" << indent << "- [";
    for (int c = 0; c < 4; ++c) os << (c ? ", " : "") << T.matrix()(r, c);
    os << "]";
  }
  return os.str();
}
std::string quoted(const std::string& s) {
  std::string o = "\"";
  for (char c : s) o += (c == '"' || c == '\\') ? std::string("\\") + c : std::string(1, c);
  return o + "\"";
}
}  // namespace

void writeHandEyeYaml(const fs::path& path, const HandEyeResult& r, const HandEyeConfig& cfg,
                      const std::string& source) {
  std::ofstream out(path);
  if (!out) throw std::runtime_error(path.string() + ": cannot write");
  out << std::setprecision(6) << std::fixed;
  out << "# binpick calibrate: Eye-to-Hand hand-eye calibration (camera fixed, board on the "
         "flange)\n"
      << "# source: " << source << "\n"
      << "# T_rob_cam maps camera points (mm) into the robot base: `binpick locate --hand-eye` "
         "reads it.\n";
  out << "T_rob_cam:" << yamlMatrix(r.T_rob_cam) << "\n";
  try {
    const PVar p = poseToPVar(r.T_rob_cam);
    out << "T_rob_cam_pvar: [" << p.x << ", " << p.y << ", " << p.z << ", " << p.rx << ", " << p.ry
        << ", " << p.rz << "]  # Yaskawa units: 0.001 mm, 0.0001 deg, R = Rz*Ry*Rx\n";
  } catch (const std::exception&) {
  }
  out << "T_flange_board:" << yamlMatrix(r.T_flange_board) << "\n";
  out << "board: {type: " << cfg.board.type << ", squares_x: " << cfg.board.squares_x
      << ", squares_y: " << cfg.board.squares_y << ", square_mm: " << cfg.board.square_mm << "}\n";
  out << "initial: {method: " << r.initial_method
      << ", translation_diff_mm: " << translationDistance(r.initial_T_rob_cam, r.T_rob_cam)
      << ", rotation_diff_deg: " << rad2deg(rotationDistance(r.initial_T_rob_cam, r.T_rob_cam))
      << "}\n";
  out << "refinement: {residual: " << r.residual << ", iterations: " << r.iterations << "}\n";
  out << "residuals:  # per pose: RMS corner residual; the board pose measured vs the solved "
         "chain\n"
      << "  mean_rms_mm: " << r.mean_mm << "\n  max_mm: " << r.max_mm << "\n"
      << "  mean_rms_px: " << r.mean_px << "\n  max_px: " << r.max_px << "\n"
      << "  mean_pose_mm: " << r.mean_pose_mm << "\n  max_pose_mm: " << r.max_pose_mm << "\n"
      << "  mean_pose_deg: " << r.mean_pose_deg << "\n  max_pose_deg: " << r.max_pose_deg << "\n";
  out << "poses:\n";
  for (const auto& p : r.poses)
    out << "  - {name: " << quoted(p.name) << ", corners: " << p.corners << ", rms_mm: " << p.rms_mm
        << ", max_mm: " << p.max_mm << ", rms_px: " << p.rms_px << ", pose_mm: " << p.pose_mm
        << ", pose_deg: " << p.pose_deg << ", outlier: " << (p.outlier ? "true" : "false") << "}\n";
  out << "rotation_diversity: {max_pair_deg: " << r.diversity.max_pair_deg
      << ", mean_pair_deg: " << r.diversity.mean_pair_deg
      << ", axis_spread: " << r.diversity.axis_spread << ", pairs_used: " << r.diversity.pairs_used
      << ", poses_used_initial: " << r.diversity.poses_used_initial << "}\n";
  out << "warnings:" << (r.warnings.empty() ? " []" : "") << "\n";
  for (const auto& w : r.warnings) out << "  - " << quoted(w) << "\n";
  if (!out) throw std::runtime_error(path.string() + ": write failed");
}

std::string formatHandEye(const HandEyeResult& r) {
  std::ostringstream os;
  char line[256];
  os << "T_rob_cam (camera in the robot base, mm):\n" << formatMatrix(r.T_rob_cam, 6) << "\n";
  try {
    const PVar p = poseToPVar(r.T_rob_cam);
    std::snprintf(line, sizeof line, "  as P-variable: X=%d Y=%d Z=%d Rx=%d Ry=%d Rz=%d\n", p.x,
                  p.y, p.z, p.rx, p.ry, p.rz);
    os << line;
  } catch (const std::exception&) {
  }
  os << "T_flange_board:\n" << formatMatrix(r.T_flange_board, 6) << "\n";
  std::snprintf(line, sizeof line,
                "initial (%s) differs from the refined result by %.3f mm / %.4f deg; %s residual, "
                "%d iterations\n",
                r.initial_method.c_str(), translationDistance(r.initial_T_rob_cam, r.T_rob_cam),
                rad2deg(rotationDistance(r.initial_T_rob_cam, r.T_rob_cam)), r.residual.c_str(),
                r.iterations);
  os << line;
  os << "pose          corners  rms_mm   max_mm   rms_px   pose_mm  pose_deg\n";
  for (const auto& p : r.poses) {
    std::snprintf(line, sizeof line, "%-12s  %-7d  %-7.3f  %-7.3f  %-7.3f  %-7.3f  %-7.4f%s\n",
                  p.name.c_str(), p.corners, p.rms_mm, p.max_mm, p.rms_px, p.pose_mm, p.pose_deg,
                  p.outlier ? "  OUTLIER" : "");
    os << line;
  }
  std::snprintf(line, sizeof line,
                "mean          %-7s  %-7.3f  %-7.3f  %-7.3f  %-7.3f  %-7.4f\n"
                "max                    %-7s  %-7.3f  %-7.3f  %-7.3f  %-7.4f\n",
                "", r.mean_mm, r.max_mm, r.mean_px, r.mean_pose_mm, r.mean_pose_deg, "", r.max_mm,
                r.max_px, r.max_pose_mm, r.max_pose_deg);
  os << line;
  std::snprintf(line, sizeof line,
                "rotation diversity: pairs up to %.1f deg (mean %.1f), axis spread %.2f, %d pose "
                "pairs usable, %d poses in the initial estimate\n",
                r.diversity.max_pair_deg, r.diversity.mean_pair_deg, r.diversity.axis_spread,
                r.diversity.pairs_used, r.diversity.poses_used_initial);
  os << line;
  for (const auto& w : r.warnings) os << "warning: " << w << "\n";
  return os.str();
}

void writeCalibrationPicture(const fs::path& path, const Capture& cap, const Observation& o,
                             const HandEyeResult& r, const BoardConfig& board,
                             const Intrinsics& K) {
  cv::Mat img;
  cv::cvtColor(cap.gray, img, cv::COLOR_GRAY2BGR);
  const auto model = boardCorners(board);
  const Eigen::Isometry3d M = r.T_rob_cam.inverse() * o.T_rob_flange * r.T_flange_board;
  const auto project = [&](const Eigen::Vector3d& p) {
    const Eigen::Vector3d q = M * p;
    return cv::Point2d(K.fx * q.x() / q.z() + K.cx, K.fy * q.y() / q.z() + K.cy);
  };
  const int s = std::max(1, img.cols / 400);
  // The reprojected board outline and corners (red), the detected corners (green).
  const double hx = board.squares_x * board.square_mm / 2,
               hy = board.squares_y * board.square_mm / 2;
  const std::vector<Eigen::Vector3d> outline{
      {-hx, -hy, 0}, {hx, -hy, 0}, {hx, hy, 0}, {-hx, hy, 0}};
  for (std::size_t i = 0; i < 4; ++i)
    cv::line(img, project(outline[i]), project(outline[(i + 1) % 4]), cv::Scalar(0, 0, 255), s,
             cv::LINE_AA);
  for (std::size_t k = 0; k < model.size(); ++k)
    cv::circle(img, project(model[k]), 3 * s, cv::Scalar(0, 0, 255), 1, cv::LINE_AA);
  cv::circle(img, project(model[0]), 6 * s, cv::Scalar(0, 0, 255), s, cv::LINE_AA);
  for (const auto& p : o.pixels)
    cv::drawMarker(img, cv::Point2d(p.x(), p.y()), cv::Scalar(0, 200, 0), cv::MARKER_CROSS, 6 * s,
                   1);
  std::string text = o.name;
  for (const auto& pr : r.poses)
    if (pr.name == o.name) {
      char b[160];
      std::snprintf(b, sizeof b, "%s: rms %.3f mm / %.3f px, board pose off %.3f mm %.3f deg%s",
                    o.name.c_str(), pr.rms_mm, pr.rms_px, pr.pose_mm, pr.pose_deg,
                    pr.outlier ? " OUTLIER" : "");
      text = b;
    }
  cv::putText(img, text, cv::Point(10, 20 * s), cv::FONT_HERSHEY_SIMPLEX, 0.5 * s,
              cv::Scalar(0, 255, 255), s);
  if (!cv::imwrite(path.string(), img))
    throw std::runtime_error(path.string() + ": cannot write PNG");
}

// ---------------------------------------------------------------------------------------------
// Synthetic datasets

SyntheticCalibrationConfig::SyntheticCalibrationConfig() {
  // The cell's default camera: 1 m above the bin floor, over robot (800, 0), looking down.
  T_rob_cam.translation() = Eigen::Vector3d(800.0, 0.0, 600.0);
  T_rob_cam.linear() = zyxToRotation(Eigen::Vector3d(deg2rad(180.0), deg2rad(0.4), deg2rad(-1.2)));
  // The board 60 mm in front of the flange, slightly off its axis and turned.
  T_flange_board.translation() = Eigen::Vector3d(12.0, -8.0, 60.0);
  T_flange_board.linear() = zyxToRotation(Eigen::Vector3d(deg2rad(180.0), 0.0, deg2rad(90.0)));
}

namespace {
Intrinsics syntheticIntrinsics(int downscale) {
  Intrinsics K;  // Zivid One+ Medium-like, 1920x1200
  const double k = downscale;
  K.fx /= k, K.fy /= k;
  K.cx = (K.cx + 0.5) / k - 0.5, K.cy = (K.cy + 0.5) / k - 0.5;
  K.width /= downscale, K.height /= downscale;
  return K;
}

std::vector<Eigen::Isometry3d> boardPoses(const SyntheticCalibrationConfig& c) {
  std::mt19937_64 rng(c.seed);
  std::uniform_real_distribution<double> U(-1.0, 1.0), D(700.0, 900.0);
  std::vector<Eigen::Isometry3d> out;
  for (int i = 0; i < c.poses; ++i) {
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    const double z = D(rng);
    T.translation() = Eigen::Vector3d(U(rng) * 0.15 * z, U(rng) * 0.08 * z, z);
    const double phi = U(rng) * kPi;
    const Eigen::Vector3d axis(std::cos(phi), std::sin(phi), 0);
    // The tilts spread over the whole range so that the axes span the plane.
    const double tilt = deg2rad(c.max_tilt_deg) * (0.35 + 0.65 * std::abs(U(rng)));
    T.linear() = (Eigen::AngleAxisd(tilt, axis) *
                  Eigen::AngleAxisd(deg2rad(c.max_spin_deg) * U(rng), Eigen::Vector3d::UnitZ()))
                     .toRotationMatrix();
    out.push_back(T);
  }
  return out;
}
}  // namespace

SyntheticCalibration synthesizeCalibration(const SyntheticCalibrationConfig& c, bool pnp) {
  SyntheticCalibration s;
  s.camera.K = syntheticIntrinsics(c.downscale);
  const auto model = boardCorners(c.board);
  std::mt19937_64 rng(c.seed * 7919 + 17);
  std::normal_distribution<double> n3(0.0, c.noise_mm), n2(0.0, c.noise_px);
  const auto& K = s.camera.K;
  const auto poses = boardPoses(c);
  for (std::size_t i = 0; i < poses.size(); ++i) {
    Observation o;
    char name[32];
    std::snprintf(name, sizeof name, "pos%02zu", i + 1);
    o.name = name;
    o.T_rob_flange = c.T_rob_cam * poses[i] * c.T_flange_board.inverse();
    for (std::size_t k = 0; k < model.size(); ++k) {
      const Eigen::Vector3d q = poses[i] * model[k];
      o.ids.push_back(static_cast<int>(k));
      o.points.push_back(q + Eigen::Vector3d(n3(rng), n3(rng), n3(rng)));
      o.pixels.emplace_back(K.fx * q.x() / q.z() + K.cx + n2(rng),
                            K.fy * q.y() / q.z() + K.cy + n2(rng));
    }
    if (pnp) {
      std::vector<cv::Point3f> obj;
      std::vector<cv::Point2f> img;
      for (std::size_t k = 0; k < model.size(); ++k) {
        obj.emplace_back(static_cast<float>(model[k].x()), static_cast<float>(model[k].y()), 0.f);
        img.emplace_back(static_cast<float>(o.pixels[k].x()), static_cast<float>(o.pixels[k].y()));
      }
      const cv::Matx33d Km(K.fx, 0, K.cx, 0, K.fy, K.cy, 0, 0, 1);
      cv::Mat rvec, tvec, R;
      cv::solvePnP(obj, img, Km, cv::noArray(), rvec, tvec, false, cv::SOLVEPNP_IPPE);
      cv::solvePnPRefineLM(obj, img, Km, cv::noArray(), rvec, tvec);
      cv::Rodrigues(rvec, R);
      o.T_cam_board = fromCv(R, tvec);
      o.points.clear();
    } else {
      o.T_cam_board = fitBoardPose(std::vector<Eigen::Vector3d>(model.begin(), model.end()),
                                   o.points, o.name, &o.fit_rms);
    }
    s.observations.push_back(o);
    s.T_cam_board_true.push_back(poses[i]);
  }
  return s;
}

void writeSyntheticDataset(const fs::path& dir, const SyntheticCalibrationConfig& c) {
  fs::create_directories(dir / "ros");
  fs::create_directories(dir / "pvar");
  const Intrinsics K = syntheticIntrinsics(c.downscale);
  const BoardTexture tex = boardTexture(c.board);
  const auto poses = boardPoses(c);
  std::ofstream cam(dir / "camera.yaml");
  cam << std::setprecision(10) << "# pinhole intrinsics of the synthetic camera (no distortion)\n"
      << "fx: " << K.fx << "\nfy: " << K.fy << "\ncx: " << K.cx << "\ncy: " << K.cy
      << "\nwidth: " << K.width << "\nheight: " << K.height << "\ndistortion: []\n";
  std::ofstream ds(dir / "dataset.yaml"), dsp(dir / "dataset_png.yaml"),
      dsv(dir / "dataset_pvar.yaml");
  const auto boardYaml = [&](std::ostream& o) {
    o << "board: {type: " << c.board.type << ", squares_x: " << c.board.squares_x
      << ", squares_y: " << c.board.squares_y << ", square_mm: " << c.board.square_mm
      << ", marker_mm: " << c.board.marker_mm << ", dictionary: " << c.board.dictionary << "}\n";
  };
  ds << "# organized PCD captures (XYZRGB, mm) + OpenCV PoseState files (mm)\ncloud_units: mm\n";
  dsp << "# PNG captures + intrinsics (PnP) + ROS-style poses (metres)\nintrinsics: camera.yaml\n";
  dsv << "# organized PCD captures + Yaskawa P-variable values\ncloud_units: mm\n";
  for (auto* o : {&ds, &dsp, &dsv}) boardYaml(*o), *o << "samples:\n";
  for (std::size_t i = 0; i < poses.size(); ++i) {
    char n[24];  // room for any size_t
    std::snprintf(n, sizeof n, "%02zu", i + 1);
    const std::string pos = std::string("pos") + n, img = std::string("img") + n;
    const Eigen::Isometry3d T_rob_flange = c.T_rob_cam * poses[i] * c.T_flange_board.inverse();
    writePoseOpenCv(dir / (pos + ".yaml"), T_rob_flange);
    writePoseRos(dir / "ros" / (pos + ".yaml"), T_rob_flange, true);
    writePosePVar(dir / "pvar" / (pos + ".txt"), T_rob_flange);
    const Capture cap = renderBoardCapture(tex, K, poses[i], c.noise_mm, c.seed * 1000 + i, img);
    if (!cv::imwrite((dir / (img + ".png")).string(), cap.gray))
      throw std::runtime_error((dir / (img + ".png")).string() + ": cannot write");
    pcl::PointCloud<pcl::PointXYZRGB> rgb(cap.cloud->width, cap.cloud->height);
    for (std::size_t k = 0; k < rgb.size(); ++k) {
      auto& q = rgb[k];
      q.x = (*cap.cloud)[k].x, q.y = (*cap.cloud)[k].y, q.z = (*cap.cloud)[k].z;
      const auto g = cap.gray.at<std::uint8_t>(static_cast<int>(k / rgb.width),
                                               static_cast<int>(k % rgb.width));
      q.r = q.g = q.b = g;
    }
    if (pcl::io::savePCDFileBinaryCompressed((dir / (img + ".pcd")).string(), rgb) < 0)
      throw std::runtime_error((dir / (img + ".pcd")).string() + ": cannot write");
    ds << "  - {pose: " << pos << ".yaml, capture: " << img << ".pcd}\n";
    dsp << "  - {name: " << pos << ", pose: ros/" << pos << ".yaml, capture: " << img << ".png}\n";
    dsv << "  - {name: " << pos << ", pose: pvar/" << pos << ".txt, capture: " << img << ".pcd}\n";
  }
  std::ofstream truth(dir / "truth.yaml");
  truth << std::setprecision(12) << "# the truth this dataset was rendered with (mm)\n"
        << "T_rob_cam:" << yamlMatrix(c.T_rob_cam)
        << "\nT_flange_board:" << yamlMatrix(c.T_flange_board) << "\nposes: " << c.poses
        << "\nseed: " << c.seed << "\nnoise_mm: " << c.noise_mm << "\n";
}

}  // namespace binpick
