// Teaching: the model cloud from one capture, the reference pose, the cell config fragment.
#include "calib/teach.hpp"

#include <yaml-cpp/yaml.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <iomanip>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <set>
#include <sstream>
#include <stdexcept>

#include "app/app_config.hpp"
#include "calib/calibration.hpp"
#include "app/picture.hpp"
#include "core/file_write.hpp"
#include "core/pose.hpp"

namespace binpick {

namespace fs = std::filesystem;

double viewThickness(const Cloud& part) {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& p : part) mean += p.getVector3fMap().cast<double>();
  mean /= static_cast<double>(std::max<std::size_t>(part.size(), 1));
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const auto& p : part) {
    const Eigen::Vector3d d = p.getVector3fMap().cast<double>() - mean;
    cov += d * d.transpose();
  }
  cov /= static_cast<double>(std::max<std::size_t>(part.size(), 1));
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
  return 4.0 * std::sqrt(std::max(eig.eigenvalues()(0), 0.0));
}

namespace {
std::string fmtMm(double v) {
  std::ostringstream o;
  o << std::fixed << std::setprecision(1) << v;
  return o.str();
}
}  // namespace

TeachExtraction extractPart(const Cloud& capture, const LocalizeConfig& cfg) {
  TeachExtraction t;
  t.input_points = capture.size();
  // With a taught bin, the crop and the floor of every frame (prepareScene).
  const bool taught = cfg.bin.model.taught();
  const CloudPtr cropped =
      taught ? cropToBin(capture, cfg.bin.model, cfg.crop_box) : cropBox(capture, cfg.crop_box);
  t.cropped = cropped->size();
  if (cropped->empty())
    throw std::runtime_error(
        "teach: no point of the capture lies inside the crop box "
        "(localize.crop_box) - wrong unit or wrong box?");
  const CloudPtr sor = removeOutliers(*cropped, cfg.outliers, cfg.mixed_pixels.max_incidence_deg);
  t.after_outliers = sor->size();
  const PlaneRemovalResult planes =
      taught ? removeBinFloor(*sor, cfg.bin, cfg.plane) : removePlanes(*sor, cfg.plane);
  t.after_planes = planes.cloud->size();
  if (planes.cloud->empty()) throw std::runtime_error("teach: nothing is left after plane removal");
  const auto clusters = clusterEuclidean(*planes.cloud, cfg.clusters);
  t.clusters = clusters.size();
  if (clusters.empty())
    throw std::runtime_error(
        "teach: no cluster of at least " + std::to_string(cfg.clusters.min_points) +
        " points after plane removal (" + std::to_string(t.after_planes) + " points left)");
  t.part = clusters.front();
  if (clusters.size() > 1 && clusters[1]->size() > clusters[0]->size() / 3)
    t.warnings.push_back("a second cluster of " + std::to_string(clusters[1]->size()) +
                         " points (the kept one has " + std::to_string(clusters[0]->size()) +
                         "): teach with one part alone in view");
  // A view that is one flat face fixes the part's in-plane rotation by its outline alone, and
  // a rectangle or disc outline not even that (it matches itself turned by 180 degrees).
  const double thickness = viewThickness(*t.part);
  if (thickness < 2.0)
    t.warnings.push_back("the kept view is nearly flat (" + fmtMm(thickness) +
                         " mm across its plane): its in-plane rotation rests on the outline alone, "
                         "and an outline that matches itself turned (a rectangle, a disc) is "
                         "ambiguous; if the part has a stable pose that shows more than one "
                         "face, teach that one");
  return t;
}

void writeTeachPicture(const fs::path& path, const Cloud& capture, const Cloud& kept,
                       const std::string& title) {
  cv::Mat img;
  std::optional<Intrinsics> K;
  if (capture.height > 1) {
    try {
      K = intrinsicsFromCloud(capture);
    } catch (const std::exception&) {
    }
  }
  // Depth shading of the capture.
  float zmin = 1e30f, zmax = -1e30f;
  for (const auto& p : capture)
    if (pcl::isFinite(p)) zmin = std::min(zmin, p.z), zmax = std::max(zmax, p.z);
  const float span = zmax > zmin ? zmax - zmin : 1.0f;
  std::function<std::optional<cv::Point>(const Point&)> project;
  if (K) {
    img = cv::Mat(K->height, K->width, CV_8UC3, cv::Scalar(0, 0, 0));
    for (std::size_t i = 0; i < capture.size(); ++i) {
      const auto& p = capture[i];
      if (!pcl::isFinite(p)) continue;
      const auto g = static_cast<std::uint8_t>(60 + 160 * (zmax - p.z) / span);
      img.at<cv::Vec3b>(static_cast<int>(i / capture.width), static_cast<int>(i % capture.width)) =
          cv::Vec3b(g, g, g);
    }
    project = [K](const Point& p) -> std::optional<cv::Point> {
      if (!(p.z > 0)) return std::nullopt;
      return cv::Point(static_cast<int>(std::lround(K->fx * p.x / p.z + K->cx)),
                       static_cast<int>(std::lround(K->fy * p.y / p.z + K->cy)));
    };
  } else {
    Eigen::AlignedBox2f box;
    for (const auto& p : capture)
      if (pcl::isFinite(p)) box.extend(Eigen::Vector2f(p.x, p.y));
    const float s = 800.0f / std::max(1e-3f, box.sizes().maxCoeff());
    img = cv::Mat(static_cast<int>(box.sizes().y() * s) + 1,
                  static_cast<int>(box.sizes().x() * s) + 1, CV_8UC3, cv::Scalar(0, 0, 0));
    project = [box, s](const Point& p) -> std::optional<cv::Point> {
      return cv::Point(static_cast<int>((p.x - box.min().x()) * s),
                       static_cast<int>((p.y - box.min().y()) * s));
    };
    for (const auto& p : capture)
      if (pcl::isFinite(p))
        if (const auto q = project(p)) {
          const auto g = static_cast<std::uint8_t>(60 + 160 * (zmax - p.z) / span);
          cv::circle(img, *q, 1, cv::Scalar(g, g, g), -1);
        }
  }
  for (const auto& p : kept)
    if (const auto q = project(p))
      if (q->x >= 0 && q->y >= 0 && q->x < img.cols && q->y < img.rows)
        img.at<cv::Vec3b>(q->y, q->x) = cv::Vec3b(40, 220, 40);
  cv::putText(img, title, cv::Point(10, 24), cv::FONT_HERSHEY_SIMPLEX, 0.6, cv::Scalar(0, 255, 255),
              1);
  writeImage(path, img);
}

TaughtReference referenceFromCapture(const std::string& model, const Eigen::Isometry3d& T_rob_cam,
                                     const Eigen::Isometry3d& T_rob_ref) {
  return {model, "capture", T_rob_ref, cameraFromReference(T_rob_cam, T_rob_ref)};
}

TaughtReference referenceFromMesh(const std::string& model, const Eigen::Isometry3d& T_rob_cam,
                                  const Eigen::Isometry3d& T_obj_grasp) {
  return {model, "mesh", T_rob_cam * T_obj_grasp, T_obj_grasp};
}

namespace {
std::string matrixYaml(const Eigen::Isometry3d& T) {
  std::ostringstream os;
  os << std::setprecision(10);
  for (int r = 0; r < 4; ++r) {
    os << "\n  - [";
    for (int c = 0; c < 4; ++c) os << (c ? ", " : "") << T.matrix()(r, c);
    os << "]";
  }
  return os.str();
}
}  // namespace

void writeReferenceYaml(const fs::path& path, const TaughtReference& ref,
                        const std::string& source) {
  std::ostringstream out;
  out << "# binpick teach: the taught reference (" << ref.kind << " model); source: " << source
      << "\n"
      << "# `binpick locate --reference` reads T_rob_ref; T_cam_ref = inverse(T_rob_cam) * "
         "T_rob_ref (eq. 17)\n"
      << "model: \"" << ref.model << "\"\n"
      << "kind: " << ref.kind << "\n"
      << "T_rob_ref:" << matrixYaml(ref.T_rob_ref) << "\n";
  try {
    const PVar p = poseToPVar(ref.T_rob_ref);
    out << "T_rob_ref_pvar: [" << p.x << ", " << p.y << ", " << p.z << ", " << p.rx << ", " << p.ry
        << ", " << p.rz << "]  # 0.001 mm, 0.0001 deg\n";
  } catch (const std::exception&) {
  }
  out << "T_cam_ref:" << matrixYaml(ref.T_cam_ref) << "\n";
  writeFileWhole(path, out.str());
}

namespace {
/// Collects the dotted keys of a described struct.
struct KeyCollector {
  std::string prefix;
  std::set<std::string>* keys;
  std::string path(const char* k) const { return prefix.empty() ? k : prefix + "." + k; }
  template <class T, class R>
  void operator()(const char* k, T&, const char*, const R&, const char*) {
    keys->insert(path(k));
  }
  template <class S>
  void section(const char* k, S& sub, const char*) {
    KeyCollector inner{path(k), keys};
    describe(inner, sub);
  }
  template <class S>
  void list(const char* k, std::vector<S>&, const char*) {
    keys->insert(path(k));
  }
};
}  // namespace

std::vector<std::string> cellConfigKeys() {
  std::set<std::string> keys;
  AppConfig c;
  KeyCollector k{"", &keys};
  describe(k, c);
  return {keys.begin(), keys.end()};
}

void writeBinYaml(const fs::path& path, const BinModel& bin, const std::string& source,
                  const TeachBinReport& report) {
  std::ostringstream os;
  os << "# The bin, taught by `binpick teach --empty-bin` from the capture of the empty bin\n"
     << "#   " << source << "\n"
     << "# Camera frame, mm. A cell config uses it with\n"
     << "#   localize:\n#     bin:\n#       file: " << path.filename().string() << "\n"
     << std::setprecision(3) << "# Measured: point spacing " << report.spacing_mm << " mm, "
     << report.points << " finite points; floor " << report.floor_points << " points, RMS "
     << report.floor_rms_mm << " mm; walls " << report.wall_points[0] << ", "
     << report.wall_points[1] << ", " << report.wall_points[2] << ", " << report.wall_points[3]
     << " points; " << report.raised_points << " of " << report.inside_points
     << " points inside more than " << report.parts_height_mm << " mm above the floor.\n"
     << "bin:\n";
  BinModel copy = bin;
  YamlWriter writer(os, 2);
  describe(writer, copy);
  writeFileWhole(path, os.str());
}

std::vector<std::string> updateCellConfig(
    const fs::path& config, const std::vector<std::pair<std::string, std::string>>& keys) {
  std::vector<std::string> msgs;
  YAML::Node root;
  try {
    root = YAML::LoadFile(config.string());
  } catch (const YAML::Exception& e) {
    throw std::runtime_error(config.string() + ": cannot read the cell config (" + e.what() + ")");
  }
  if (!root.IsMap() && !root.IsNull())
    throw std::runtime_error(config.string() + ": the cell config is not a YAML map");
  const auto known = cellConfigKeys();
  bool changed = false;
  for (const auto& [key, value_in] : keys) {
    if (std::find(known.begin(), known.end(), key) == known.end()) {
      msgs.push_back("not set: this binpick's cell config has no key '" + key + "'; put '" +
                     value_in + "' there by hand once it exists");
      continue;
    }
    std::string value = value_in;
    std::error_code ec;
    if (fs::exists(value, ec)) {
      const fs::path rel =
          fs::relative(fs::absolute(value), fs::absolute(config).parent_path(), ec);
      if (!ec && !rel.empty()) value = rel.string();
    }
    // Walk down the dotted path, creating maps as needed.
    std::vector<std::string> parts;
    std::stringstream ss(key);
    for (std::string p; std::getline(ss, p, '.');) parts.push_back(p);
    std::vector<YAML::Node> chain{root};
    for (std::size_t i = 0; i + 1 < parts.size(); ++i) {
      YAML::Node next = chain.back()[parts[i]];
      if (!next.IsMap()) next = YAML::Node(YAML::NodeType::Map);
      chain.push_back(next);
    }
    chain.back()[parts.back()] = value;
    for (std::size_t i = chain.size() - 1; i > 0; --i) chain[i - 1][parts[i - 1]] = chain[i];
    root = chain.front();
    msgs.push_back("set " + key + ": " + value);
    changed = true;
  }
  if (changed) {
    fs::copy_file(config, config.string() + ".bak", fs::copy_options::overwrite_existing);
    YAML::Emitter em;
    em << root;
    writeFileWhole(config, "# updated by binpick (the previous version is in " +
                               config.filename().string() + ".bak; comments are not kept)\n" +
                               em.c_str() + "\n");
    // The result must still be a valid cell config.
    loadAppConfig(config.string());
  }
  return msgs;
}

}  // namespace binpick
