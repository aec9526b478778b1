/// \file status.cpp
/// The status JSON (/status) and the names of states and outcomes it and the log use.

#include "cell/status.hpp"

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/pose_file.hpp"

namespace binpick {

const char* toString(CellState s) {
  switch (s) {
    case CellState::Starting:
      return "starting";
    case CellState::Running:
      return "running";
    case CellState::BinEmpty:
      return "bin_empty";
    case CellState::NothingPickable:
      return "bin_not_empty_but_nothing_pickable";
    case CellState::CameraError:
      return "camera_error";
    case CellState::RobotError:
      return "robot_error";
    case CellState::Stopping:
      return "stopping";
    case CellState::Stopped:
      return "stopped";
  }
  return "?";
}

const char* toString(PickOutcome o) {
  switch (o) {
    case PickOutcome::Pending:
      return "pending";
    case PickOutcome::Placed:
      return "placed";
    case PickOutcome::Failed:
      return "failed";
    case PickOutcome::Rejected:
      return "rejected";
  }
  return "?";
}

namespace {
nlohmann::json frameJson(const FrameRecord& r) {
  return {{"seq", r.seq},
          {"camera_id", r.id},
          {"source", r.source},
          {"clusters", r.clusters},
          {"detections", r.detections},
          {"candidates", r.candidates},
          {"ms",
           {{"capture", r.capture_ms},
            {"prepare", r.prepare_ms},
            {"search", r.search_ms},
            {"gather", r.gather_ms},
            {"choose", r.choose_ms},
            {"vision", r.vision_ms},
            {"hidden_behind_motion", r.hidden_ms}}},
          {"error", r.error}};
}

nlohmann::json detectionsJson(const std::vector<Detection>& detections) {
  auto dets = nlohmann::json::array();
  int rank = 0;
  for (const auto& d : detections) {
    const auto t = d.T_cam_obj.translation();
    dets.push_back({{"rank", rank++},
                    {"score", d.score},
                    {"inlier_fraction", d.inlier_fraction},
                    {"rmse_mm", d.rmse_mm},
                    {"position_cam_mm", {t.x(), t.y(), t.z()}},
                    {"T_cam_obj", poseJson(d.T_cam_obj)}});
  }
  return dets;
}

nlohmann::json pickJson(const PickRecord& p) {
  const auto t = p.T_rob_pick.translation();
  return {{"request", p.request},
          {"frame_seq", p.frame_seq},
          {"rank", p.rank},
          {"score", p.score},
          {"outcome", toString(p.outcome)},
          {"reason", p.reason},
          {"position_rob_mm", {t.x(), t.y(), t.z()}},
          {"cycle_ms", p.cycle_ms}};
}

nlohmann::json countersJson(const CellMetrics& m) {
  return {{"frames", m.frames},
          {"picks", m.picks},
          {"failures", m.failures},
          {"rejections", m.rejections},
          {"dispatched", m.dispatched},
          {"empty_bin_events", m.empty_bin_events},
          {"stuck_events", m.stuck_events},
          {"shakes", m.shakes},
          {"camera_errors", m.camera_errors},
          {"localize_errors", m.localize_errors}};
}
}  // namespace

std::string statusJson(const CellStatus& s) {
  nlohmann::json j;
  j["version"] = BINPICK_VERSION;
  j["state"] = toString(s.state);
  j["reason"] = s.reason;
  j["uptime_s"] = s.uptime_s;
  j["robot"] = s.robot;
  j["frames_in_flight"] = s.frames_in_flight;
  j["last_frame"] = s.last_frame ? frameJson(*s.last_frame) : nlohmann::json(nullptr);
  j["last_detections"] = detectionsJson(s.last_detections);
  j["last_pick"] = s.last_pick ? pickJson(*s.last_pick) : nlohmann::json(nullptr);
  const auto& m = s.metrics;
  j["counters"] = countersJson(m);
  j["mean_cycle_ms"] = m.cycle.count() ? 1e3 * m.cycle.sum() / m.cycle.count() : 0.0;
  return j.dump();
}

}  // namespace binpick
