/// \file cell.cpp
/// The cell's flow graph (oneTBB), its camera thread and its supervisor (pick dispatch,
/// robot events, faults, scan accounting).

#include "cell/cell.hpp"

#include "core/config_io.hpp"
#include "core/pose.hpp"
#include "core/pose_file.hpp"
#include "robot_link/pose_check.hpp"

#include <nlohmann/json.hpp>
#include <spdlog/sinks/stdout_sinks.h>
#include <spdlog/spdlog.h>
#include <tbb/flow_graph.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <atomic>
#include <condition_variable>
#include <deque>
#include <map>
#include <mutex>
#include <thread>
#include <variant>

namespace binpick {

namespace flow = tbb::flow;
using Clock = std::chrono::steady_clock;

namespace {
double msBetween(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double, std::milli>(b - a).count();
}
}  // namespace

// ------------------------------------------------------------------------------------------
// Localizers
// ------------------------------------------------------------------------------------------

Localizer pclLocalizer(std::shared_ptr<const Model> model, LocalizeConfig config) {
  // The graph runs clusters in parallel on the arena; OpenMP inside would oversubscribe.
  config.normals.threads = 1;
  config.shot.threads = 1;
  auto c = std::make_shared<const LocalizeConfig>(std::move(config));
  Localizer l;
  l.prepare = [c](const Frame& f) { return prepareScene(f.cloud, *c, f.intrinsics); };
  l.search = [c, model](const Frame&, const PreparedScene& p, std::size_t i) {
    return searchCluster(p, i, *model, *c);
  };
  l.gather = [c, model](const Frame&, PreparedScene p, std::vector<ClusterSearch> s) {
    return gatherDetections(std::move(p), std::move(s), *model, *c);
  };
  l.diameter_mm = model->diameter;
  return l;
}

Eigen::Isometry3d detectionFromPick(const PickFrames& f, const Eigen::Isometry3d& T_rob_pick) {
  // eq. 19: T_rob_pick = T_rob_cam * T * inverse(T_rob_cam) * T_rob_ref
  return f.T_rob_cam.inverse() * T_rob_pick * f.T_rob_ref.inverse() * f.T_rob_cam;
}

namespace {
Eigen::Isometry3d poseFrom(const PoseConfig& p, const std::string& key, const char* file_key) {
  if (!p.file.empty()) {
    try {
      return loadPoseFile(p.file, file_key);
    } catch (const std::exception& e) {
      throw ConfigError("config key '" + key + ".file': " + e.what());
    }
  }
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = zyxToRotation(p.rxyz_deg * (kPi / 180.0));
  T.translation() = p.xyz_mm;
  return T;
}
}  // namespace

PickFrames resolvePickFrames(const CellConfig& c) {
  return {poseFrom(c.hand_eye, "cell.hand_eye", "T_rob_cam"),
          poseFrom(c.reference, "cell.reference", "T_rob_ref")};
}

const char* toString(CellState s) {
  switch (s) {
    case CellState::Starting: return "starting";
    case CellState::Running: return "running";
    case CellState::BinEmpty: return "bin_empty";
    case CellState::NothingPickable: return "bin_not_empty_but_nothing_pickable";
    case CellState::CameraError: return "camera_error";
    case CellState::RobotError: return "robot_error";
    case CellState::Stopping: return "stopping";
    case CellState::Stopped: return "stopped";
  }
  return "?";
}

namespace {
const char* toString(PickOutcome o) {
  switch (o) {
    case PickOutcome::Pending: return "pending";
    case PickOutcome::Placed: return "placed";
    case PickOutcome::Failed: return "failed";
    case PickOutcome::Rejected: return "rejected";
  }
  return "?";
}
}  // namespace

// ------------------------------------------------------------------------------------------
// The cell
// ------------------------------------------------------------------------------------------

namespace {

struct Token {
  std::uint64_t seq = 0;
};

struct Candidate {
  int rank = 0;
  Detection det;
  Eigen::Isometry3d T_rob_pick = Eigen::Isometry3d::Identity();
  bool used = false;
};

/// A frame's way through the graph. Each node owns it in turn; the frame itself is shared and
/// immutable.
struct Job {
  std::uint64_t seq = 0;
  FramePtr frame;
  PreparedScene prepared;
  std::vector<ClusterSearch> searches;
  LocalizeResult result;
  std::vector<Candidate> candidates;
  FrameRecord rec;
  Clock::time_point t_start, t_ready;
  std::string error;
};
using JobPtr = std::shared_ptr<Job>;

struct CameraNote {
  bool ok = true;
  std::string error;
  int consecutive = 0;
};

using Input = std::variant<RobotEvent, JobPtr, CameraNote>;

/// A frame the supervisor may still pick from, or whose picks are still running.
struct FrameState {
  JobPtr job;
  bool retired = false;      ///< a newer capture was requested: no more picks from it
  int outstanding = 0;       ///< its picks not yet ended
  int active = 0;            ///< its picks that hold or may still hold a part
  int picked = 0;            ///< its picks whose grasp held
  std::vector<Eigen::Vector3d> disturbed;  ///< camera-frame origins of parts grasped at
};

struct PickState {
  PickRequest request;
  PickRecord rec;
  bool cleared = false, accepted = false;
  Clock::time_point t_accepted;
};

struct Interval {
  Clock::time_point start, end;
  bool open = true;
};

}  // namespace

struct Cell::Impl {
  using CaptureNode = flow::async_node<Token, JobPtr>;
  using Gateway = CaptureNode::gateway_type;

  Impl(CellSettings s, Camera& cam, RobotLink& rob, Localizer loc, CellHooks h)
      : settings(std::move(s)),
        camera(cam),
        robot(rob),
        localizer(std::move(loc)),
        hooks(std::move(h)),
        arena(std::max(1, settings.cell.threads)) {
    log = settings.log;
    if (!log)
      log = std::make_shared<spdlog::logger>("cell",
                                             std::make_shared<spdlog::sinks::stderr_sink_mt>());
  }

  ~Impl() {
    stop(std::chrono::milliseconds(0), std::chrono::milliseconds(0));
    if (drainer.joinable()) drainer.join();
    arena.execute([&] {
      if (graph) graph->wait_for_all();
      choose.reset();
      sequencer.reset();
      gather.reset();
      search.reset();
      prepare.reset();
      capture.reset();
      limiter.reset();
      requests.reset();
      graph.reset();
    });
  }

  // ---- configuration and collaborators
  CellSettings settings;
  Camera& camera;
  RobotLink& robot;
  Localizer localizer;
  CellHooks hooks;
  std::shared_ptr<spdlog::logger> log;

  // ---- the graph
  tbb::task_arena arena;
  std::unique_ptr<flow::graph> graph;
  std::unique_ptr<flow::queue_node<Token>> requests;
  std::unique_ptr<flow::limiter_node<Token>> limiter;
  std::unique_ptr<CaptureNode> capture;
  std::unique_ptr<flow::function_node<JobPtr, JobPtr>> prepare, search, gather;
  std::unique_ptr<flow::sequencer_node<JobPtr>> sequencer;
  std::unique_ptr<flow::function_node<JobPtr, flow::continue_msg>> choose;
  std::atomic<bool> cancel{false};
  std::atomic<bool> admitted{false};  ///< the requested capture has passed the limiter

  // ---- camera thread: at most frames_in_flight tokens pass the limiter
  std::thread camera_thread;
  std::mutex cam_mu;
  std::condition_variable cam_cv;
  std::deque<std::pair<Token, Gateway*>> cam_jobs;
  bool cam_stop = false;

  // ---- supervisor inbox (robot listener, graph, camera thread -> supervisor)
  std::thread supervisor;
  std::mutex in_mu;
  std::condition_variable in_cv;
  std::deque<Input> inbox;
  bool sup_stop = false;
  std::atomic<Clock::rep> heartbeat{0};

  // ---- state, guarded by mu
  mutable std::mutex mu;
  mutable std::condition_variable state_cv;
  bool started = false, stopping = false, stopped = false, drained = true;
  std::thread drainer;
  CellState state = CellState::Starting;
  std::string reason;
  Clock::time_point t0 = Clock::now();
  std::map<std::uint64_t, FrameState> frames;   ///< by seq, in flight
  std::map<std::uint64_t, PickState> picks;     ///< outstanding, by request id
  std::uint64_t next_seq = 0, next_request = 1;
  bool capture_pending = false;
  Clock::time_point poll_at{};
  int unproductive = 0, shakes = 0;
  int max_in_flight = 0;
  std::optional<Clock::time_point> last_accept, last_plan;
  std::deque<Interval> busy;                    ///< robot motion, last 64
  std::deque<std::uint64_t> ended;              ///< requests that ended lately
  CellMetrics metrics;
  std::optional<FrameRecord> last_frame;
  std::vector<Detection> last_detections;
  std::deque<PickRecord> history;
  std::deque<FrameRecord> frame_history;

  // ================================================================= graph construction
  void build() {
    arena.execute([&] {
      graph = std::make_unique<flow::graph>();
      auto& g = *graph;
      requests = std::make_unique<flow::queue_node<Token>>(g);
      limiter = std::make_unique<flow::limiter_node<Token>>(
          g, static_cast<std::size_t>(std::max(1, settings.cell.frames_in_flight)));
      capture = std::make_unique<CaptureNode>(
          g, flow::serial, [this](const Token& t, Gateway& gw) {
            gw.reserve_wait();  // released by the camera thread
            admitted = true;    // the token passed the limiter: a frame in flight
            std::lock_guard<std::mutex> lk(cam_mu);
            cam_jobs.emplace_back(t, &gw);
            cam_cv.notify_all();
          });
      prepare = std::make_unique<flow::function_node<JobPtr, JobPtr>>(
          g, flow::unlimited, [this](JobPtr j) { return runPrepare(std::move(j)); });
      search = std::make_unique<flow::function_node<JobPtr, JobPtr>>(
          g, flow::unlimited, [this](JobPtr j) { return runSearch(std::move(j)); });
      gather = std::make_unique<flow::function_node<JobPtr, JobPtr>>(
          g, flow::unlimited, [this](JobPtr j) { return runGather(std::move(j)); });
      sequencer = std::make_unique<flow::sequencer_node<JobPtr>>(
          g, [](const JobPtr& j) { return static_cast<std::size_t>(j->seq); });
      choose = std::make_unique<flow::function_node<JobPtr, flow::continue_msg>>(
          g, flow::serial, [this](JobPtr j) {
            runChoose(std::move(j));
            return flow::continue_msg();
          });
      flow::make_edge(*requests, *limiter);
      flow::make_edge(*limiter, *capture);
      flow::make_edge(*capture, *prepare);
      flow::make_edge(*prepare, *search);
      flow::make_edge(*search, *gather);
      flow::make_edge(*gather, *sequencer);
      flow::make_edge(*sequencer, *choose);
    });
  }

  // ================================================================= graph bodies
  JobPtr runPrepare(JobPtr j) {
    if (cancel || !j->error.empty()) return j;
    const auto t = Clock::now();
    try {
      j->prepared = localizer.prepare(*j->frame);
    } catch (const std::exception& e) {
      j->error = std::string("prepare: ") + e.what();
    }
    j->rec.prepare_ms = msBetween(t, Clock::now());
    j->rec.clusters = j->prepared.clusters.size();
    return j;
  }

  JobPtr runSearch(JobPtr j) {
    if (cancel || !j->error.empty()) return j;
    const auto t = Clock::now();
    const std::size_t n = j->prepared.clusters.size();
    j->searches.resize(n);
    try {
      // The clusters of one frame in parallel, on the cell's arena.
      tbb::parallel_for(std::size_t(0), n, [&](std::size_t i) {
        if (!cancel) j->searches[i] = localizer.search(*j->frame, j->prepared, i);
      });
    } catch (const std::exception& e) {
      j->error = std::string("search: ") + e.what();
    }
    j->rec.search_ms = msBetween(t, Clock::now());
    return j;
  }

  JobPtr runGather(JobPtr j) {
    if (cancel || !j->error.empty()) return j;
    const auto t = Clock::now();
    try {
      j->result = localizer.gather(*j->frame, std::move(j->prepared), std::move(j->searches));
    } catch (const std::exception& e) {
      j->error = std::string("gather: ") + e.what();
    }
    j->prepared = PreparedScene{};
    j->searches.clear();
    j->rec.gather_ms = msBetween(t, Clock::now());
    return j;
  }

  void runChoose(JobPtr j) {
    const auto t = Clock::now();
    if (j->error.empty() && !cancel) {
      int rank = 0;
      for (const auto& d : j->result.detections) {
        Candidate c;
        c.rank = rank++;
        c.det = d;
        if (d.score < settings.cell.min_score) continue;
        c.T_rob_pick = pickPose(settings.frames, d.T_cam_obj);
        if (!checkPickPose(c.T_rob_pick, settings.cell.approach_mm, settings.limits).empty())
          continue;  // outside the PC's workspace: never sent
        j->candidates.push_back(c);
      }
    }
    j->t_ready = Clock::now();
    j->rec.choose_ms = msBetween(t, j->t_ready);
    j->rec.detections = j->result.detections.size();
    j->rec.candidates = j->candidates.size();
    j->rec.vision_ms = msBetween(j->t_start, j->t_ready);
    j->rec.error = j->error;
    if (hooks.on_frame && !cancel) {
      try {
        hooks.on_frame(*j->frame, j->result, j->rec);
      } catch (const std::exception& e) {
        log->warn("frame hook: {}", e.what());
      }
    }
    post(std::move(j));
  }

  // ================================================================= camera thread
  void cameraLoop() {
    int failures = 0;
    for (;;) {
      std::pair<Token, Gateway*> job;
      {
        std::unique_lock<std::mutex> lk(cam_mu);
        cam_cv.wait(lk, [&] { return cam_stop || !cam_jobs.empty(); });
        if (cam_stop) break;
        job = cam_jobs.front();
        cam_jobs.pop_front();
      }
      const bool stopped = !captureWithRetry(job, failures);
      job.second->release_wait();
      if (stopped) break;
    }
    std::lock_guard<std::mutex> lk(cam_mu);
    for (auto& [t, gw] : cam_jobs) gw->release_wait();
    cam_jobs.clear();
  }

  /// One capture, retried with exponential backoff until it succeeds (the frame goes into the
  /// graph) or stop() ends the wait. `failures` counts consecutive failed captures across jobs.
  /// False when stopped.
  bool captureWithRetry(const std::pair<Token, Gateway*>& job, int& failures) {
    double backoff = settings.camera.backoff_min_ms;
    for (;;) {
      const auto t = Clock::now();
      std::string error;
      FramePtr frame;
      try {
        frame = std::make_shared<const Frame>(camera.capture());
        const double ms = msBetween(t, Clock::now());
        if (ms > settings.camera.timeout_ms)
          error = "capture took " + std::to_string(static_cast<int>(ms)) + " ms (timeout " +
                  std::to_string(static_cast<int>(settings.camera.timeout_ms)) + " ms)";
        else if (!frame->cloud)
          error = "capture returned no cloud";
      } catch (const std::exception& e) {
        error = e.what();
      }
      if (error.empty()) {
        if (failures > 0) post(CameraNote{true, "", 0});
        failures = 0;
        auto j = std::make_shared<Job>();
        j->seq = job.first.seq;
        j->frame = frame;
        j->t_start = t;
        j->rec.seq = j->seq;
        j->rec.id = frame->id;
        j->rec.source = frame->source;
        j->rec.capture_ms = msBetween(t, Clock::now());
        job.second->try_put(j);
        return true;
      }
      ++failures;
      post(CameraNote{false, error, failures});
      // Back off (never a busy loop); stop() interrupts the wait.
      std::unique_lock<std::mutex> lk(cam_mu);
      if (cam_cv.wait_for(lk, std::chrono::microseconds(static_cast<long>(backoff * 1e3)),
                          [&] { return cam_stop; }))
        return false;
      backoff = std::min(backoff * 2.0, settings.camera.backoff_max_ms);
    }
  }

  // ================================================================= supervisor
  void post(Input in) {
    std::lock_guard<std::mutex> lk(in_mu);
    inbox.push_back(std::move(in));
    in_cv.notify_all();
  }

  void supervise() {
    for (;;) {
      std::deque<Input> batch;
      {
        std::unique_lock<std::mutex> lk(in_mu);
        in_cv.wait_for(lk, std::chrono::milliseconds(20),
                       [&] { return sup_stop || !inbox.empty(); });
        heartbeat = Clock::now().time_since_epoch().count();
        batch.swap(inbox);
        if (sup_stop && batch.empty()) return;
      }
      std::unique_lock<std::mutex> lk(mu);
      for (auto& in : batch) {
        if (auto* e = std::get_if<RobotEvent>(&in)) onEvent(*e);
        else if (auto* j = std::get_if<JobPtr>(&in)) onPlan(std::move(*j));
        else onCamera(std::get<CameraNote>(in));
      }
      step();
      state_cv.notify_all();
    }
  }

  void setState(CellState s, std::string why) {
    if (stopping && s != CellState::Stopping && s != CellState::Stopped) return;
    if (s != state) log->info("state {} -> {}{}{}", toString(state), toString(s),
                              why.empty() ? "" : ": ", why);
    state = s;
    reason = std::move(why);
  }

  void onCamera(const CameraNote& n) {
    if (n.ok) {
      if (state == CellState::CameraError) setState(CellState::Running, "camera recovered");
      return;
    }
    ++metrics.camera_errors;
    log->warn("camera: {} (failure {} in a row)", n.error, n.consecutive);
    if (n.consecutive > settings.camera.retries)
      setState(CellState::CameraError, "camera: " + n.error);
  }

  double robotOverlapMs(Clock::time_point a, Clock::time_point b) const {
    double ms = 0;
    for (const auto& i : busy) {
      const auto s = std::max(a, i.start);
      const auto e = std::min(b, i.open ? b : i.end);
      if (e > s) ms += msBetween(s, e);
    }
    return ms;
  }

  void onPlan(JobPtr j) {
    capture_pending = false;
    admitted = false;
    auto& rec = j->rec;
    rec.hidden_ms = robotOverlapMs(j->t_start, j->t_ready);
    ++metrics.frames;
    if (!j->error.empty()) {
      ++metrics.localize_errors;
      log->error("frame {}: localization failed: {}", rec.seq, j->error);
    }
    metrics.stages["capture"].observe(rec.capture_ms / 1e3);
    metrics.stages["prepare"].observe(rec.prepare_ms / 1e3);
    metrics.stages["search"].observe(rec.search_ms / 1e3);
    metrics.stages["gather"].observe(rec.gather_ms / 1e3);
    metrics.stages["choose"].observe(rec.choose_ms / 1e3);
    metrics.stages["vision"].observe(rec.vision_ms / 1e3);
    last_frame = rec;
    last_detections = j->result.detections;
    frame_history.push_back(rec);
    if (frame_history.size() > 1000) frame_history.pop_front();
    const auto now = Clock::now();
    if (settings.log_cycles) {
      std::string pick = "no pick";
      if (!j->candidates.empty()) {
        const auto& c = j->candidates.front();
        const auto p = c.T_rob_pick.translation();
        pick = fmt::format("pick #{} score {:.3f} at ({:.1f}, {:.1f}, {:.1f}) mm", c.rank,
                           c.det.score, p.x(), p.y(), p.z());
      }
      log->info(
          "frame {} (camera {}): {} clusters, {} detections, {} candidates, {} | capture {:.0f} "
          "prepare {:.0f} search {:.0f} gather {:.0f} choose {:.1f} ms | vision {:.0f} ms "
          "({:.0f}% behind motion) | {}",
          rec.seq, rec.id, rec.clusters, rec.detections, rec.candidates, pick, rec.capture_ms,
          rec.prepare_ms, rec.search_ms, rec.gather_ms, rec.choose_ms, rec.vision_ms,
          rec.vision_ms > 0 ? 100.0 * rec.hidden_ms / rec.vision_ms : 0.0,
          last_plan ? fmt::format("{:.0f} ms after the previous frame", msBetween(*last_plan, now))
                    : std::string("first frame"));
    }
    last_plan = now;
    if (state == CellState::BinEmpty && rec.clusters > 0)
      setState(CellState::Running, "parts in the bin again");
    FrameState f;
    f.job = std::move(j);
    frames[f.job->seq] = std::move(f);
  }

  void onEvent(const RobotEvent& e) {
    using K = RobotEventKind;
    if (e.kind == K::Disconnected) {
      setState(CellState::RobotError, "robot link: disconnected" +
                                          (e.reason.empty() ? "" : " (" + e.reason + ")"));
      return;
    }
    auto it = picks.find(e.request_id);
    if (it == picks.end()) {
      // A failed grasp still reports the arm leaving the view after the end of the pick.
      if (std::find(ended.begin(), ended.end(), e.request_id) != ended.end()) return;
      log->warn("robot: {} for unknown request {}", toString(e.kind), e.request_id);
      return;
    }
    PickState& p = it->second;
    auto fit = frames.find(p.rec.frame_seq);
    FrameState* f = fit == frames.end() ? nullptr : &fit->second;
    const auto now = Clock::now();
    switch (e.kind) {
      case K::Accepted:
        if (p.accepted) break;
        p.accepted = true;
        p.t_accepted = now;
        if (last_accept) {
          p.rec.cycle_ms = msBetween(*last_accept, now);
          metrics.cycle.observe(p.rec.cycle_ms / 1e3);
        }
        last_accept = now;
        if (busy.empty() || !busy.back().open) busy.push_back({now, now, true});
        if (busy.size() > 64) busy.pop_front();
        if (state == CellState::RobotError) setState(CellState::Running, "robot answering");
        break;
      case K::Picked:
        p.rec.picked = true;
        if (f) ++f->picked;
        unproductive = 0;
        if (state == CellState::NothingPickable) setState(CellState::Running, "picked a part");
        if (hooks.on_picked) hooks.on_picked(p.request);
        break;
      case K::Clear:
        p.cleared = true;
        break;
      case K::Placed:
        finish(it, PickOutcome::Placed, e.reason);
        break;
      case K::Failed:
        finish(it, PickOutcome::Failed, e.reason);
        break;
      case K::Rejected:
        finish(it, PickOutcome::Rejected, e.reason);
        break;
      case K::Disconnected:
        break;
    }
  }

  void finish(std::map<std::uint64_t, PickState>::iterator it, PickOutcome outcome,
              const std::string& why) {
    PickState& p = it->second;
    const auto now = Clock::now();
    p.rec.outcome = outcome;
    p.rec.reason = why;
    if (p.accepted) p.rec.motion_ms = msBetween(p.t_accepted, now);
    auto fit = frames.find(p.rec.frame_seq);
    if (fit != frames.end()) {
      FrameState& f = fit->second;
      --f.outstanding;
      if (!p.rec.picked) --f.active;
      if (outcome == PickOutcome::Rejected) {  // never moved: nothing was disturbed
        const Eigen::Vector3d o = p.rec.T_cam_obj.translation();
        auto d = std::find_if(f.disturbed.begin(), f.disturbed.end(),
                              [&](const Eigen::Vector3d& v) { return (v - o).norm() < 1e-9; });
        if (d != f.disturbed.end()) f.disturbed.erase(d);
      }
    }
    switch (outcome) {
      case PickOutcome::Placed: ++metrics.picks; break;
      case PickOutcome::Failed: ++metrics.failures; break;
      case PickOutcome::Rejected: ++metrics.rejections; break;
      case PickOutcome::Pending: break;
    }
    // A missed grasp is routine in bin picking (the next candidate follows): info. A pick the
    // robot refused means the PC sent what the controller would not take: warn.
    if (outcome == PickOutcome::Failed)
      log->info("pick {} (frame {}, #{}) {}: {}", p.rec.request, p.rec.frame_seq, p.rec.rank,
                toString(outcome), why);
    else if (outcome == PickOutcome::Rejected)
      log->warn("pick {} (frame {}, #{}) {}: {}", p.rec.request, p.rec.frame_seq, p.rec.rank,
                toString(outcome), why);
    const PickRecord rec = p.rec;
    ended.push_back(rec.request);
    if (ended.size() > 16) ended.pop_front();
    picks.erase(it);
    const bool moving = std::any_of(picks.begin(), picks.end(),
                                    [](const auto& kv) { return kv.second.accepted; });
    if (!moving && !busy.empty() && busy.back().open) {
      busy.back().open = false;
      busy.back().end = now;
    }
    history.push_back(rec);
    if (history.size() > 1000) history.pop_front();
    if (hooks.on_pick_done) hooks.on_pick_done(rec);
  }

  bool allCleared() const {
    return std::all_of(picks.begin(), picks.end(), [](const auto& kv) { return kv.second.cleared; });
  }

  /// The robot may take a request: nothing outstanding, or one pick whose arm is out of view.
  bool robotCanTake() const { return picks.empty() || (picks.size() == 1 && allCleared()); }

  /// The newest frame still open for picks.
  FrameState* current() {
    if (frames.empty()) return nullptr;
    auto& f = frames.rbegin()->second;
    return f.retired ? nullptr : &f;
  }

  int nextCandidate(const FrameState& f) const {
    if (f.active >= settings.cell.picks_per_scan) return -1;
    const double reach = settings.cell.neighbourhood * localizer.diameter_mm;
    for (std::size_t i = 0; i < f.job->candidates.size(); ++i) {
      const auto& c = f.job->candidates[i];
      if (c.used) continue;
      const Eigen::Vector3d o = c.det.T_cam_obj.translation();
      const bool untouched = std::all_of(f.disturbed.begin(), f.disturbed.end(),
                                         [&](const Eigen::Vector3d& d) { return (d - o).norm() > reach; });
      if (untouched) return static_cast<int>(i);
    }
    return -1;
  }

  void dispatch(FrameState& f, int ci) {
    Candidate& c = f.job->candidates[static_cast<std::size_t>(ci)];
    c.used = true;  // one request per candidate, ever
    PickState p;
    p.request.id = next_request++;
    p.request.frame_id = f.job->frame->id;
    p.request.detection = c.rank;
    p.request.T_rob_pick = c.T_rob_pick;
    p.request.approach_mm = settings.cell.approach_mm;
    p.rec.request = p.request.id;
    p.rec.frame_seq = f.job->seq;
    p.rec.frame_id = f.job->frame->id;
    p.rec.rank = c.rank;
    p.rec.nth_in_scan = static_cast<int>(std::count_if(
        f.job->candidates.begin(), f.job->candidates.end(), [](const Candidate& k) { return k.used; })) - 1;
    p.rec.score = c.det.score;
    p.rec.T_cam_obj = c.det.T_cam_obj;
    p.rec.T_rob_pick = c.T_rob_pick;
    ++f.outstanding;
    ++f.active;
    f.disturbed.push_back(c.det.T_cam_obj.translation());
    ++metrics.dispatched;
    const auto id = p.request.id;
    const PickRequest req = p.request;
    picks[id] = std::move(p);
    if (settings.log_cycles && picks[id].rec.nth_in_scan > 0) {
      const auto t = req.T_rob_pick.translation();
      log->info("frame {}: pick {} from the same scan, #{} score {:.3f} at ({:.1f}, {:.1f}, {:.1f}) mm",
                f.job->seq, picks[id].rec.nth_in_scan + 1, c.rank, c.det.score, t.x(), t.y(), t.z());
    }
    if (!robot.submit(req)) {
      setState(CellState::RobotError, "robot link refused the request: stopped");
      finish(picks.find(id), PickOutcome::Rejected, "link stopped");
    }
  }

  /// A newer capture is wanted: the open frames take no more picks. Books the scan's outcome.
  void retireOpenFrames(Clock::time_point now) {
    for (auto& [seq, f] : frames) {
      if (f.retired) continue;
      f.retired = true;
      if (f.picked > 0) {
        unproductive = 0;
        continue;
      }
      if (f.job->rec.clusters == 0 && f.job->error.empty()) {
        if (state != CellState::BinEmpty) {
          ++metrics.empty_bin_events;
          setState(CellState::BinEmpty, "no part in the bin (frame " + std::to_string(seq) + ")");
        }
        poll_at = now + std::chrono::microseconds(static_cast<long>(settings.cell.empty_poll_ms * 1e3));
        continue;
      }
      ++unproductive;
      if (unproductive < settings.cell.stuck_scans) continue;
      if (shakes < settings.cell.max_shakes && hooks.shake_bin && hooks.shake_bin()) {
        ++shakes;
        ++metrics.shakes;
        unproductive = 0;
        log->warn("{} scans with parts but no pick: shook the bin ({} of {})",
                  settings.cell.stuck_scans, shakes, settings.cell.max_shakes);
        continue;
      }
      if (state != CellState::NothingPickable) {
        ++metrics.stuck_events;
        setState(CellState::NothingPickable,
                 std::to_string(unproductive) + " scans in a row show parts but give no pick");
      }
      poll_at = now + std::chrono::microseconds(static_cast<long>(settings.cell.empty_poll_ms * 1e3));
    }
  }

  void requestCapture() {
    const Token t{next_seq++};
    capture_pending = true;
    requests->try_put(t);  // graph tasks go to the graph's arena, from any thread
  }

  void step() {
    if (stopping || !started) return;
    const auto now = Clock::now();
    // 1. a pick from the newest scan, when the robot can take one
    if (FrameState* f = current(); f && robotCanTake() && robot.ready()) {
      const int c = nextCandidate(*f);
      if (c >= 0) dispatch(*f, c);
    }
    // 2. a new capture, once the newest scan has nothing more to give and the arm is out of
    //    view (pipelined) or has finished (sequential)
    FrameState* f = current();
    const bool scan_has_more = f && nextCandidate(*f) >= 0;
    const bool arm_ok = settings.cell.pipelined ? allCleared() : picks.empty();
    if (!capture_pending && !scan_has_more && arm_ok) {
      retireOpenFrames(now);
      if (now >= poll_at) requestCapture();
    }
    // 3. frames with nothing left leave the limiter
    for (auto it = frames.begin(); it != frames.end();) {
      if (it->second.retired && it->second.outstanding == 0) {
        limiter->decrementer().try_put(flow::continue_msg());
        it = frames.erase(it);
      } else {
        ++it;
      }
    }
    updateInFlight();
  }

  /// Frames past the limiter: open or finishing frames, plus one being captured or localized.
  int framesInFlight() const {
    return static_cast<int>(frames.size()) + (capture_pending && admitted ? 1 : 0);
  }
  void updateInFlight() {
    const int n = framesInFlight();
    max_in_flight = std::max(max_in_flight, n);
    metrics.frames_in_flight = n;
  }

  // ================================================================= lifecycle
  void start() {
    {
      std::lock_guard<std::mutex> lk(mu);
      if (started) return;
    }
    robot.setListener([this](const RobotEvent& e) { post(e); });
    build();
    // Alive from now: /healthz must not call a supervisor stalled that has not run yet.
    heartbeat = Clock::now().time_since_epoch().count();
    camera_thread = std::thread([this] { cameraLoop(); });
    supervisor = std::thread([this] { supervise(); });
    std::lock_guard<std::mutex> lk(mu);
    started = true;
    drained = false;
    setState(CellState::Running, "");
    post(CameraNote{true, "", 0});  // wakes the supervisor: first capture
  }

  bool stop(std::chrono::milliseconds finish_in, std::chrono::milliseconds deadline) {
    const auto t = Clock::now();
    {
      std::unique_lock<std::mutex> lk(mu);
      if (stopped || !started) {
        stopped = true;
        return drained || !started;
      }
      if (!stopping) {
        stopping = true;
        state = CellState::Stopping;
        reason = "stop requested";
        log->info("stopping: {} pick(s) in progress", picks.size());
      }
      // Let a pick in progress finish if it can within `finish_in` (events keep arriving).
      state_cv.wait_until(lk, t + finish_in, [&] {
        return std::none_of(picks.begin(), picks.end(),
                            [](const auto& kv) { return kv.second.accepted; });
      });
    }
    cancel = true;
    robot.stop();  // aborts the pick in progress, drops a queued one
    {
      std::lock_guard<std::mutex> lk(cam_mu);
      cam_stop = true;
      cam_cv.notify_all();
    }
    if (camera_thread.joinable()) camera_thread.join();
    {
      std::lock_guard<std::mutex> lk(in_mu);
      sup_stop = true;
      in_cv.notify_all();
    }
    if (supervisor.joinable()) supervisor.join();
    // The graph: bodies skip their work once `cancel` is set; a PCL call already running
    // cannot be interrupted, so wait for it only until the deadline.
    auto done = std::make_shared<std::atomic<bool>>(false);
    drainer = std::thread([this, done] {
      arena.execute([&] { graph->wait_for_all(); });
      std::lock_guard<std::mutex> lk(mu);
      *done = true;
      state_cv.notify_all();
    });
    std::unique_lock<std::mutex> lk(mu);
    state_cv.wait_until(lk, t + deadline, [&] { return done->load(); });
    drained = done->load();
    stopped = true;
    state = CellState::Stopped;
    reason = drained ? "stopped" : "stopped; a localization is finishing in the background";
    log->info("stopped in {:.0f} ms{}", msBetween(t, Clock::now()),
              drained ? "" : " (localization still running)");
    state_cv.notify_all();
    return drained;
  }

  CellStatus status() const {
    std::lock_guard<std::mutex> lk(mu);
    const int in_flight = framesInFlight();
    CellStatus s;
    s.state = state;
    s.reason = reason;
    s.last_frame = last_frame;
    s.last_detections = last_detections;
    if (!history.empty()) s.last_pick = history.back();
    s.metrics = metrics;
    s.metrics.state = toString(state);
    s.metrics.frames_in_flight = in_flight;
    s.frames_in_flight = in_flight;
    s.max_frames_in_flight = std::max(max_in_flight, in_flight);
    s.robot = robot.describeState();
    s.uptime_s = msBetween(t0, Clock::now()) / 1e3;
    return s;
  }
};

// ------------------------------------------------------------------------------------------

Cell::Cell(CellSettings settings, Camera& camera, RobotLink& robot, Localizer localizer,
           CellHooks hooks)
    : impl_(std::make_unique<Impl>(std::move(settings), camera, robot, std::move(localizer),
                                   std::move(hooks))) {}

Cell::~Cell() = default;

void Cell::start() { impl_->start(); }

bool Cell::stop(std::chrono::milliseconds finish, std::chrono::milliseconds deadline) {
  return impl_->stop(finish, deadline);
}

CellStatus Cell::status() const { return impl_->status(); }

std::string Cell::metricsText() const {
  const CellStatus s = status();
  return s.metrics.text();
}

std::vector<PickRecord> Cell::picks() const {
  std::lock_guard<std::mutex> lk(impl_->mu);
  return {impl_->history.begin(), impl_->history.end()};
}

std::vector<FrameRecord> Cell::frames() const {
  std::lock_guard<std::mutex> lk(impl_->mu);
  return {impl_->frame_history.begin(), impl_->frame_history.end()};
}

bool Cell::waitFor(const std::function<bool(const CellStatus&)>& pred,
                   std::chrono::milliseconds timeout) const {
  const auto until = Clock::now() + timeout;
  for (;;) {
    if (pred(status())) return true;
    if (Clock::now() >= until) return false;
    std::unique_lock<std::mutex> lk(impl_->mu);
    impl_->state_cv.wait_for(lk, std::chrono::milliseconds(20));
  }
}

std::chrono::steady_clock::time_point Cell::lastHeartbeat() const {
  return Clock::time_point(Clock::duration(impl_->heartbeat.load()));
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
}  // namespace

std::string Cell::statusJson() const {
  const CellStatus s = status();
  nlohmann::json j;
  j["version"] = BINPICK_VERSION;
  j["state"] = toString(s.state);
  j["reason"] = s.reason;
  j["uptime_s"] = s.uptime_s;
  j["robot"] = s.robot;
  j["frames_in_flight"] = s.frames_in_flight;
  j["last_frame"] = s.last_frame ? frameJson(*s.last_frame) : nlohmann::json(nullptr);
  auto dets = nlohmann::json::array();
  int rank = 0;
  for (const auto& d : s.last_detections) {
    const auto t = d.T_cam_obj.translation();
    dets.push_back({{"rank", rank++},
                    {"score", d.score},
                    {"inlier_fraction", d.inlier_fraction},
                    {"rmse_mm", d.rmse_mm},
                    {"position_cam_mm", {t.x(), t.y(), t.z()}},
                    {"T_cam_obj", poseJson(d.T_cam_obj)}});
  }
  j["last_detections"] = dets;
  if (s.last_pick) {
    const auto& p = *s.last_pick;
    const auto t = p.T_rob_pick.translation();
    j["last_pick"] = {{"request", p.request},   {"frame_seq", p.frame_seq},
                      {"rank", p.rank},         {"score", p.score},
                      {"outcome", toString(p.outcome)}, {"reason", p.reason},
                      {"position_rob_mm", {t.x(), t.y(), t.z()}}, {"cycle_ms", p.cycle_ms}};
  } else {
    j["last_pick"] = nullptr;
  }
  const auto& m = s.metrics;
  j["counters"] = {{"frames", m.frames},
                   {"picks", m.picks},
                   {"failures", m.failures},
                   {"rejections", m.rejections},
                   {"dispatched", m.dispatched},
                   {"empty_bin_events", m.empty_bin_events},
                   {"stuck_events", m.stuck_events},
                   {"shakes", m.shakes},
                   {"camera_errors", m.camera_errors},
                   {"localize_errors", m.localize_errors}};
  j["mean_cycle_ms"] = m.cycle.count() ? 1e3 * m.cycle.sum() / m.cycle.count() : 0.0;
  return j.dump();
}

}  // namespace binpick
