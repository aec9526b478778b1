#include "binpick/report.hpp"

#include <yaml-cpp/yaml.h>

#include <cstdio>
#include <sstream>
#include <stdexcept>

namespace binpick {

Eigen::Isometry3d pickPose(const PickFrames& f, const Detection& d) {
  // T moves the model from the pose it was taught in (its own frame) to where it lies now, so
  // the taught TCP moves with it: eq. 17, then eq. 19.
  const Eigen::Isometry3d T_cam_ref = cameraFromReference(f.T_rob_cam, f.T_rob_ref);
  return pickInRobotBase(f.T_rob_cam, d.T_cam_obj, T_cam_ref);
}

Eigen::Isometry3d loadPoseFile(const std::string& file, const std::string& key) {
  YAML::Node root;
  try {
    root = YAML::LoadFile(file);
  } catch (const YAML::Exception& e) {
    throw std::runtime_error(file + ": cannot read pose file (" + e.what() + ")");
  }
  try {
    if (const auto n = root[key]) {
      std::vector<double> v;
      if (n.IsSequence() && n.size() == 4 && n[0].IsSequence()) {
        for (const auto& row : n)
          for (const auto& x : row) v.push_back(x.as<double>());
      } else {
        v = n.as<std::vector<double>>();
      }
      if (v.size() != 16) throw std::runtime_error("expected 4x4 = 16 numbers");
      Eigen::Isometry3d T;
      for (int i = 0; i < 16; ++i) T.matrix()(i / 4, i % 4) = v[static_cast<std::size_t>(i)];
      if (!T.matrix().allFinite() || orthonormalityError(T.linear()) > 1e-4 ||
          T.linear().determinant() < 0)
        throw std::runtime_error("not a rigid transform (rotation not orthonormal)");
      if ((T.matrix().row(3) - Eigen::RowVector4d(0, 0, 0, 1)).cwiseAbs().maxCoeff() > 1e-9)
        throw std::runtime_error("last row must be 0 0 0 1");
      T.linear() = nearestRotation(T.linear());
      return T;
    }
    for (const std::string& k : {key + "_pvar", std::string("pvar")}) {
      if (const auto n = root[k]) {
        const auto v = n.as<std::vector<std::int64_t>>();
        if (v.size() != 6) throw std::runtime_error("expected [X, Y, Z, Rx, Ry, Rz]");
        PVar p{static_cast<std::int32_t>(v[0]), static_cast<std::int32_t>(v[1]),
               static_cast<std::int32_t>(v[2]), static_cast<std::int32_t>(v[3]),
               static_cast<std::int32_t>(v[4]), static_cast<std::int32_t>(v[5])};
        return pvarToPose(p);
      }
    }
  } catch (const YAML::Exception& e) {
    throw std::runtime_error(file + ": key '" + key + "': " + e.what());
  } catch (const std::runtime_error& e) {
    throw std::runtime_error(file + ": key '" + key + "': " + e.what());
  }
  throw std::runtime_error(file + ": no key '" + key + "' (4x4 matrix) or '" + key + "_pvar'");
}

nlohmann::json poseJson(const Eigen::Isometry3d& T) {
  nlohmann::json j = nlohmann::json::array();
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) j.push_back(T.matrix()(r, c));
  return j;
}

namespace {
nlohmann::json detectionJson(const Detection& d, int rank, const std::optional<PickFrames>& f) {
  nlohmann::json j{{"rank", rank},
                   {"accepted", d.accepted},
                   {"score", d.score},
                   {"inlier_fraction", d.inlier_fraction},
                   {"coverage", d.coverage},
                   {"rmse_mm", d.rmse_mm},
                   {"correspondences", d.correspondences},
                   {"verification", {{"supported", d.supported}, {"violated", d.violated},
                                     {"occluded", d.occluded}, {"judged", d.judged}}},
                   {"cluster", d.cluster},
                   {"T_cam_obj", poseJson(d.T_cam_obj)},
                   {"T_init", poseJson(d.T_init)},
                   {"T_icp", poseJson(d.T_icp)}};
  if (!d.reason.empty()) j["reason"] = d.reason;
  if (f && d.accepted) {
    const auto T = pickPose(*f, d);
    j["T_rob_tcp"] = poseJson(T);
    try {
      const PVar p = poseToPVar(T);
      j["pvar"] = {p.x, p.y, p.z, p.rx, p.ry, p.rz};
    } catch (const std::exception& e) {
      j["pvar_error"] = e.what();
    }
  }
  return j;
}

std::string fmt(const char* f, double a) {
  char b[64];
  std::snprintf(b, sizeof b, f, a);
  return b;
}
}  // namespace

nlohmann::json resultJson(const LocalizeResult& r, const Model& model,
                          const std::optional<PickFrames>& frames) {
  nlohmann::json j;
  j["model"] = {{"name", model.name},
                {"diameter_mm", model.diameter},
                {"points", model.points->size()},
                {"keypoints", model.features.size()}};
  j["input_points"] = r.input_points;
  j["preprocessed_points"] = r.preprocessed_points;
  j["clusters"] = r.clusters;
  j["hypotheses"] = r.hypotheses;
  j["scene_keypoints"] = r.scene_keypoints;
  j["matches"] = r.matches;
  if (!r.reason.empty()) j["reason"] = r.reason;
  j["detections"] = nlohmann::json::array();
  for (std::size_t i = 0; i < r.detections.size(); ++i)
    j["detections"].push_back(detectionJson(r.detections[i], static_cast<int>(i + 1), frames));
  j["rejected"] = nlohmann::json::array();
  for (const auto& d : r.rejected) j["rejected"].push_back(detectionJson(d, 0, std::nullopt));
  j["timings_ms"] = nlohmann::json::object();
  for (const auto& t : r.timings) j["timings_ms"][t.stage] = t.ms;
  j["total_ms"] = r.total_ms();
  j["wall_ms"] = r.wall_ms;
  return j;
}

std::string formatResult(const LocalizeResult& r, const Model& model,
                         const std::optional<PickFrames>& frames) {
  std::ostringstream os;
  os << "scene: " << r.input_points << " points, " << r.preprocessed_points
     << " after preprocessing, " << r.clusters << " clusters, " << r.scene_keypoints << " keypoints, " << r.matches << " matches, "
     << r.hypotheses << " hypotheses\n";
  if (r.detections.empty()) {
    os << "no detections: " << (r.reason.empty() ? "nothing found" : r.reason) << "\n";
  } else {
    os << "rank  score  inliers  rmse_mm  votes  x_mm      y_mm      z_mm      rx_deg   ry_deg   rz_deg\n";
    for (std::size_t i = 0; i < r.detections.size(); ++i) {
      const auto& d = r.detections[i];
      const Eigen::Vector3d t = d.T_cam_obj.translation();
      const Eigen::Vector3d e = rotationToZyx(d.T_cam_obj.linear());
      char line[256];
      std::snprintf(line, sizeof line,
                    "%-4zu  %.3f  %.3f    %.3f    %-5d  %-8.2f  %-8.2f  %-8.2f  %-7.2f  %-7.2f  %-7.2f\n",
                    i + 1, d.score, d.inlier_fraction, d.rmse_mm, d.correspondences, t.x(), t.y(),
                    t.z(), rad2deg(e.x()), rad2deg(e.y()), rad2deg(e.z()));
      os << line;
      if (frames) {
        const auto T = pickPose(*frames, d);
        os << "      pick in robot base (mm):\n" << formatMatrix(T, 4);
        try {
          const PVar p = poseToPVar(T);
          os << "      P-variable: X=" << p.x << " Y=" << p.y << " Z=" << p.z << " Rx=" << p.rx
             << " Ry=" << p.ry << " Rz=" << p.rz << "\n";
        } catch (const std::exception& e) {
          os << "      P-variable: " << e.what() << "\n";
        }
      }
    }
  }
  os << "rejected hypotheses: " << r.rejected.size() << "\n";
  os << "timings (ms):";
  for (const auto& t : r.timings) os << " " << t.stage << "=" << fmt("%.1f", t.ms);
  os << " total=" << fmt("%.1f", r.total_ms()) << " wall=" << fmt("%.1f", r.wall_ms) << "\n";
  (void)model;
  return os.str();
}

}  // namespace binpick
