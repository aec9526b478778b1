#include "app/report.hpp"

#include <yaml-cpp/yaml.h>

#include <cstdio>
#include <iomanip>
#include <sstream>
#include <stdexcept>

namespace binpick {

namespace {
nlohmann::json detectionJson(const Detection& d, int rank, const std::optional<PickFrames>& f,
                             const SymmetryGroup& symmetry) {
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
    const auto T = leastTurnPick(*f, symmetry, d.T_cam_obj);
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
                {"keypoints", model.features.size()},
                {"symmetry", model.symmetry.name()}};
  j["input_points"] = r.input_points;
  j["preprocessed_points"] = r.preprocessed_points;
  j["clusters"] = r.clusters;
  j["hypotheses"] = r.hypotheses;
  j["scene_keypoints"] = r.scene_keypoints;
  j["matches"] = r.matches;
  if (!r.reason.empty()) j["reason"] = r.reason;
  j["detections"] = nlohmann::json::array();
  for (std::size_t i = 0; i < r.detections.size(); ++i)
    j["detections"].push_back(detectionJson(r.detections[i], static_cast<int>(i + 1), frames, model.symmetry));
  j["rejected"] = nlohmann::json::array();
  for (const auto& d : r.rejected) j["rejected"].push_back(detectionJson(d, 0, std::nullopt, model.symmetry));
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
     << " after preprocessing, " << r.clusters << " clusters, ";
  // Point pair features vote without keypoints or descriptor matches: say only what was done.
  if (!model.ppf || r.scene_keypoints > 0)
    os << r.scene_keypoints << " keypoints, " << r.matches << " matches, ";
  os << r.hypotheses << " hypotheses\n";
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
        const auto T = leastTurnPick(*frames, model.symmetry, d.T_cam_obj);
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
  // Stages of different clusters overlap in time: their sum exceeds the wall time when parallel.
  os << "; sum of stages " << fmt("%.1f", r.total_ms()) << ", wall " << fmt("%.1f", r.wall_ms)
     << "\n";
  return os.str();
}

nlohmann::json graspPlanJson(const GraspPlan& plan) {
  nlohmann::json out = nlohmann::json::array();
  for (std::size_t i = 0; i < plan.candidates.size(); ++i) {
    const GraspCandidate& c = plan.candidates[i];
    const Eigen::Vector3d t = c.T_rob_tcp.translation();
    const PVar p = poseToPVar(c.T_rob_tcp);
    out.push_back(
        {{"rank", c.detection + 1},
         {"grasp", c.grasp},
         {"status", c.feasible() ? (static_cast<int>(i) == plan.chosen() ? "chosen" : "feasible")
                                 : c.refusal},
         {"tcp_rob_mm", {t.x(), t.y(), t.z()}},
         {"pvar", {p.x, p.y, p.z, p.rx, p.ry, p.rz}},
         {"tilt_deg", c.tilt_deg},
         {"wrist_turn_deg", c.wrist_turn_deg},
         {"room_mm", c.feasible() ? nlohmann::json(c.room_mm) : nlohmann::json()},
         {"height_mm", c.height_mm},
         {"score", c.score}});
  }
  return out;
}

std::string formatGraspPlan(const GraspPlan& plan) {
  std::ostringstream o;
  o << std::fixed << std::setprecision(1);
  if (plan.chosen() < 0) {
    o << "grasp: none feasible (nothing pickable)\n";
  } else {
    const GraspCandidate& c = plan.candidates.front();
    const Eigen::Vector3d t = c.T_rob_tcp.translation();
    o << "grasp: #" << c.detection + 1 << " with part.grasps[" << c.grasp << "], TCP (" << t.x()
      << ", " << t.y() << ", " << t.z() << ") mm in the robot base, tilt " << c.tilt_deg
      << " deg, wrist " << c.wrist_turn_deg << " deg, room " << c.room_mm << " mm, score "
      << std::setprecision(3) << c.score << std::setprecision(1) << "\n";
  }
  std::vector<bool> shown;
  for (const GraspCandidate& c : plan.candidates) {
    const auto d = static_cast<std::size_t>(c.detection);
    if (shown.size() <= d) shown.resize(d + 1, false);
    if (c.feasible()) shown[d] = true;
  }
  for (const GraspCandidate& c : plan.candidates) {
    const auto d = static_cast<std::size_t>(c.detection);
    if (c.feasible() || shown[d]) continue;
    shown[d] = true;
    o << "  #" << c.detection + 1 << ": no grasp (part.grasps[" << c.grasp << "]: " << c.refusal
      << ")\n";
  }
  return o.str();
}

}  // namespace binpick
