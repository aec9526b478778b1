// Loading what a calibration reads: camera models (intrinsics) and datasets pairing robot pose
// files with captures (a YAML list, or a directory paired by the numbers in the file names).
#include "calib/dataset.hpp"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cctype>
#include <filesystem>
#include <map>
#include <regex>
#include <stdexcept>
#include <string>
#include <vector>

#include "calib/board.hpp"
#include "core/config_io.hpp"

namespace binpick {

namespace fs = std::filesystem;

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
      loader.load(bc);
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

}  // namespace binpick
