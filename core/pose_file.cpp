// The one reader and writer of pose files (core/pose_file.hpp).
#include "core/pose_file.hpp"

#include "core/file_write.hpp"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <iomanip>
#include <optional>
#include <regex>
#include <sstream>
#include <stdexcept>
#include <vector>

#include "core/pose.hpp"

namespace binpick {

namespace fs = std::filesystem;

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

Eigen::Isometry3d fromContent(const fs::path& path, const std::string& text) {
  const std::string name = path.string();
  // OpenCV FileStorage YAML (thesis / Zivid: %YAML:1.0, PoseState: !!opencv-matrix, mm). Its
  // directive line is not YAML 1.2; the rest is.
  if (text.rfind("%YAML", 0) == 0 || text.find("!!opencv-matrix") != std::string::npos) {
    YAML::Node cv;
    try {
      cv = YAML::Load(text.rfind("%YAML", 0) == 0 ? text.substr(text.find('\n') + 1) : text);
    } catch (const YAML::Exception& e) {
      throw std::runtime_error(name + ": not a readable OpenCV YAML file (" + e.what() + ")");
    }
    const YAML::Node m = cv.IsMap() ? cv["PoseState"] : YAML::Node();
    if (!m) throw std::runtime_error(name + ": no 'PoseState' matrix (OpenCV YAML pose file)");
    try {
      const int rows = m["rows"].as<int>(), cols = m["cols"].as<int>();
      if (rows != 4 || cols != 4)
        throw std::runtime_error(name + ": PoseState is " + std::to_string(rows) + "x" +
                                 std::to_string(cols) + ", expected 4x4");
      const auto v = m["data"].as<std::vector<double>>();
      if (v.size() != 16)
        throw std::runtime_error(name + ": PoseState has " + std::to_string(v.size()) +
                                 " values, expected 4x4");
      Eigen::Matrix4d M;
      for (int i = 0; i < 16; ++i) M(i / 4, i % 4) = v[static_cast<std::size_t>(i)];
      return rigidFrom(M, name + ": PoseState");
    } catch (const YAML::Exception& e) {
      throw std::runtime_error(name + ": PoseState: " + e.what());
    }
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


/// `key:` (4x4 or 16 numbers) or `key_pvar:` of a YAML map; nothing when neither is there.
std::optional<Eigen::Isometry3d> fromKey(const fs::path& path, const std::string& text,
                                         const std::string& key) {
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception&) {
    return std::nullopt;  // not YAML: one of the other formats, or an error named there
  }
  if (!root.IsMap()) return std::nullopt;
  const std::string where = path.string() + ": key '" + key + "'";
  try {
    if (const auto n = root[key]) return rigidFrom(matrixFromYaml(n, where), where);
    if (const auto n = root[key + "_pvar"]) return fromSix(scalars(n), where + "_pvar");
  } catch (const YAML::Exception& e) {
    throw std::runtime_error(where + ": " + e.what());
  }
  return std::nullopt;
}

}  // namespace

Eigen::Isometry3d loadPoseFile(const fs::path& path, const std::string& key) {
  const std::string text = readText(path);
  if (key.empty()) return fromContent(path, text);
  // A named pose is that key or nothing: a robot pose file given where the hand-eye result is
  // expected must not be taken for it.
  if (const auto T = fromKey(path, text, key)) return *T;
  throw std::runtime_error(path.string() + ": no key '" + key + "' (4x4 matrix) or '" + key +
                           "_pvar'");
}

void writePoseOpenCv(const fs::path& path, const Eigen::Isometry3d& T) {
  std::ostringstream out;
  out << "%YAML:1.0\n---\nPoseState: !!opencv-matrix\n   rows: 4\n   cols: 4\n   dt: d\n   data: [ "
      << std::setprecision(17);
  for (int i = 0; i < 16; ++i) out << (i ? ", " : "") << T.matrix()(i / 4, i % 4);
  out << " ]\n";
  writeFileWhole(path, out.str());
}

void writePoseRos(const fs::path& path, const Eigen::Isometry3d& T, bool metres) {
  std::ostringstream out;
  const Eigen::Quaterniond q(T.linear());
  const Eigen::Vector3d t = T.translation() / (metres ? 1000.0 : 1.0);
  out << std::setprecision(10) << "# flange pose in the robot base (geometry_msgs/Pose)\n"
      << "units: " << (metres ? "m" : "mm") << "\n"
      << "position: {x: " << t.x() << ", y: " << t.y() << ", z: " << t.z() << "}\n"
      << "orientation: {x: " << q.x() << ", y: " << q.y() << ", z: " << q.z() << ", w: " << q.w()
      << "}\n";
  writeFileWhole(path, out.str());
}

void writePosePVar(const fs::path& path, const Eigen::Isometry3d& T) {
  const PVar p = poseToPVar(T);
  std::ostringstream out;
  out << p.x << "," << p.y << "," << p.z << "," << p.rx << "," << p.ry << "," << p.rz << "\n";
  writeFileWhole(path, out.str());
}

nlohmann::json poseJson(const Eigen::Isometry3d& T) {
  nlohmann::json j = nlohmann::json::array();
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) j.push_back(T.matrix()(r, c));
  return j;
}

}  // namespace binpick
