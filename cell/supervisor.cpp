/// \file supervisor.cpp
/// The supervisor's state machine: the four inputs, the transitions, the pick and scan
/// accounting.

#include "cell/supervisor.hpp"

#include <spdlog/fmt/ranges.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <utility>

#include "cell/status.hpp"

namespace binpick::cell_detail {

Supervisor::Supervisor(const CellSettings& settings, double part_diameter_mm, RobotLink& robot,
                       CellHooks hooks, Outputs outputs)
    : settings_(settings),
      reach_mm_(settings.cell.neighbourhood * part_diameter_mm),
      robot_(robot),
      hooks_(std::move(hooks)),
      out_(std::move(outputs)),
      log_(settings.log) {}

Supervisor::~Supervisor() { join(); }

// ================================================================= inputs from other threads

void Supervisor::post(Input in) {
  std::lock_guard<std::mutex> lk(in_mu_);
  inbox_.push_back(std::move(in));
  in_cv_.notify_all();
}

void Supervisor::captureAdmitted() { admitted_ = true; }

// ================================================================= lifecycle

void Supervisor::start() {
  // Alive from now: /healthz must not call a supervisor stalled that has not run yet.
  heartbeat_ = Clock::now().time_since_epoch().count();
  {
    std::lock_guard<std::mutex> lk(mu_);
    transition(Trigger::Started, "");
  }
  thread_ = std::thread([this] { run(); });
  post(CameraNote{true, "", 0});  // wakes the thread at once: the first capture
}

void Supervisor::beginStop(Clock::time_point finish_by) {
  std::unique_lock<std::mutex> lk(mu_);
  transition(Trigger::StopRequested, "stop requested");
  log_->info("stopping: {} pick(s) in progress", picks_.size());
  // Let a pick in progress finish if it can (events keep arriving).
  changed_.wait_until(lk, finish_by, [&] { return !anyPickMoving(); });
}

void Supervisor::join() {
  {
    std::lock_guard<std::mutex> lk(in_mu_);
    quit_ = true;
    in_cv_.notify_all();
  }
  if (thread_.joinable()) thread_.join();
}

void Supervisor::endStop(bool drained, Clock::time_point began) {
  std::lock_guard<std::mutex> lk(mu_);
  transition(Trigger::Halted,
             drained ? "stopped" : "stopped; a localization is finishing in the background");
  log_->info("stopped in {:.0f} ms{}", msBetween(began, Clock::now()),
             drained ? "" : " (localization still running)");
  changed_.notify_all();
}

// ================================================================= reads

CellStatus Supervisor::status() const {
  std::lock_guard<std::mutex> lk(mu_);
  const int in_flight = framesInFlight();
  CellStatus s;
  s.state = state_;
  s.reason = reason_;
  s.last_frame = last_frame_;
  s.last_detections = last_detections_;
  if (!history_.empty()) s.last_pick = history_.back();
  s.metrics = metrics_;
  s.metrics.state = toString(state_);
  s.metrics.frames_in_flight = in_flight;
  s.frames_in_flight = in_flight;
  s.max_frames_in_flight = std::max(max_in_flight_, in_flight);
  s.robot = robot_.describeState();
  s.uptime_s = msBetween(t0_, Clock::now()) / 1e3;
  return s;
}

std::vector<PickRecord> Supervisor::picks() const {
  std::lock_guard<std::mutex> lk(mu_);
  return {history_.begin(), history_.end()};
}

std::vector<FrameRecord> Supervisor::frames() const {
  std::lock_guard<std::mutex> lk(mu_);
  return {frame_history_.begin(), frame_history_.end()};
}

bool Supervisor::waitFor(const std::function<bool(const CellStatus&)>& pred,
                         std::chrono::milliseconds timeout) const {
  const auto until = Clock::now() + timeout;
  for (;;) {
    if (pred(status())) return true;
    if (Clock::now() >= until) return false;
    std::unique_lock<std::mutex> lk(mu_);
    changed_.wait_for(lk, std::chrono::milliseconds(20));
  }
}

Clock::time_point Supervisor::lastHeartbeat() const {
  return Clock::time_point(Clock::duration(heartbeat_.load()));
}

// ================================================================= the thread

void Supervisor::run() {
  std::deque<Input> batch;
  while (nextBatch(batch)) {
    std::lock_guard<std::mutex> lk(mu_);
    for (auto& in : batch) handle(std::move(in));
    batch.clear();
    onTick(Clock::now());
    changed_.notify_all();
  }
}

bool Supervisor::nextBatch(std::deque<Input>& batch) {
  std::unique_lock<std::mutex> lk(in_mu_);
  in_cv_.wait_for(lk, kTick, [&] { return quit_ || !inbox_.empty(); });
  heartbeat_ = Clock::now().time_since_epoch().count();
  batch.swap(inbox_);
  return !(quit_ && batch.empty());
}

void Supervisor::handle(Input in) {
  if (auto* e = std::get_if<RobotEvent>(&in))
    onRobotEvent(*e);
  else if (auto* j = std::get_if<JobPtr>(&in))
    onFrame(std::move(*j));
  else
    onCameraNote(std::get<CameraNote>(in));
}

// ================================================================= the four inputs

/// A localized frame (from choose, in frame order): booked, logged, open for picks.
void Supervisor::onFrame(JobPtr j) {
  captureArrived();
  j->rec.hidden_ms = robotOverlapMs(j->t_start, j->t_ready);
  bookFrame(*j);
  const auto now = Clock::now();
  if (settings_.log_cycles) logFrame(*j, now);
  last_plan_ = now;
  if (j->rec.clusters > 0) transition(Trigger::PartsSeen, "parts in the bin again");
  openFrame(std::move(j));
}

/// A robot event: the link's health, or a step of one pick.
void Supervisor::onRobotEvent(const RobotEvent& e) {
  using K = RobotEventKind;
  if (e.kind == K::Disconnected) {
    transition(Trigger::RobotDown,
               "robot link: disconnected" + (e.reason.empty() ? "" : " (" + e.reason + ")"));
    return;
  }
  const auto it = picks_.find(e.request_id);
  if (it == picks_.end()) {
    unknownRequest(e);
    return;
  }
  switch (e.kind) {
    case K::Accepted:
      pickAccepted(it->second);
      break;
    case K::Picked:
      pickHeld(it->second);
      break;
    case K::Clear:  // the arm is out of the camera's view
      it->second.cleared = true;
      break;
    case K::Placed:
      endPick(it, PickOutcome::Placed, e.reason);
      break;
    case K::Failed:
      endPick(it, PickOutcome::Failed, e.reason);
      break;
    case K::Rejected:
      endPick(it, PickOutcome::Rejected, e.reason);
      break;
    case K::Disconnected:
      break;
  }
}

/// A camera note: failures count, and past camera.retries in a row the state shows them.
void Supervisor::onCameraNote(const CameraNote& n) {
  if (n.ok) {
    transition(Trigger::CameraRecovered, "camera recovered");
    return;
  }
  ++metrics_.camera_errors;
  log_->warn("camera: {} (failure {} in a row)", n.error, n.consecutive);
  if (n.consecutive > settings_.camera.retries)
    transition(Trigger::CameraFailing, "camera: " + n.error);
}

/// After every batch of inputs (at least every kTick): a pick, the next capture, frames out.
void Supervisor::onTick(Clock::time_point now) {
  if (stopping()) return;
  dispatchFromNewestScan();
  captureWhenScanSpent(now);
  releaseDoneFrames();
  updateInFlight();
}

// ================================================================= the state machine

std::optional<CellState> Supervisor::next(CellState from, Trigger t) {
  using S = CellState;
  // `to` from anywhere but itself (staying keeps the first reason and counts once)
  const auto entering = [from](S to) { return from == to ? std::nullopt : std::optional<S>(to); };
  // back to Running, only from `error`
  const auto leaving = [from](S error) {
    return from == error ? std::optional<S>(S::Running) : std::nullopt;
  };
  switch (t) {
    case Trigger::Started:
      return S::Running;
    case Trigger::CameraFailing:
      return S::CameraError;  // the reason follows the last error
    case Trigger::CameraRecovered:
      return leaving(S::CameraError);
    case Trigger::BinFoundEmpty:
      return entering(S::BinEmpty);
    case Trigger::PartsSeen:
      return leaving(S::BinEmpty);
    case Trigger::Stuck:
      return entering(S::NothingPickable);
    case Trigger::PartPicked:
      return leaving(S::NothingPickable);
    case Trigger::RobotDown:
      return S::RobotError;  // the reason follows the last cause
    case Trigger::RobotAnswering:
      return leaving(S::RobotError);
    case Trigger::StopRequested:
      return S::Stopping;
    case Trigger::Halted:
      return S::Stopped;
  }
  return std::nullopt;
}

void Supervisor::transition(Trigger t, std::string why) {
  const std::optional<CellState> to = next(state_, t);
  if (!to) return;
  // Once stopping, only the stop itself moves the state.
  const bool stop = *to == CellState::Stopping || *to == CellState::Stopped;
  if (stopping() && !stop) return;
  if (*to != state_) {
    if (*to == CellState::BinEmpty) ++metrics_.empty_bin_events;
    if (*to == CellState::NothingPickable) ++metrics_.stuck_events;
    if (!stop)  // stop logs its own lines
      log_->info("state {} -> {}{}{}", toString(state_), toString(*to), why.empty() ? "" : ": ",
                 why);
  }
  state_ = *to;
  reason_ = std::move(why);
}

bool Supervisor::stopping() const {
  return state_ == CellState::Stopping || state_ == CellState::Stopped;
}

// ================================================================= a localized frame

void Supervisor::captureArrived() {
  capture_pending_ = false;
  admitted_ = false;
}

/// Counters, stage histograms, the last frame and the history.
void Supervisor::bookFrame(const Job& j) {
  const FrameRecord& rec = j.rec;
  ++metrics_.frames;
  if (!j.error.empty()) {
    ++metrics_.localize_errors;
    log_->error("frame {}: localization failed: {}", rec.seq, j.error);
  }
  metrics_.stages["capture"].observe(rec.capture_ms / 1e3);
  metrics_.stages["prepare"].observe(rec.prepare_ms / 1e3);
  metrics_.stages["search"].observe(rec.search_ms / 1e3);
  metrics_.stages["gather"].observe(rec.gather_ms / 1e3);
  metrics_.stages["choose"].observe(rec.choose_ms / 1e3);
  metrics_.stages["vision"].observe(rec.vision_ms / 1e3);
  last_frame_ = rec;
  last_detections_ = j.result.detections;
  frame_history_.push_back(rec);
  frame_history_.back().grasp_plan.reset();  // one plan is enough: the newest (last_frame_)
  if (frame_history_.size() > 1000) frame_history_.pop_front();
}

/// The cycle line: counts, the best candidate, stage times, how much was hidden behind motion.
void Supervisor::logFrame(const Job& j, Clock::time_point now) const {
  const FrameRecord& rec = j.rec;
  std::string pick = "no pick";
  if (!j.candidates.empty()) {
    const auto& c = j.candidates.front();
    const auto p = c.T_rob_pick.translation();
    pick = fmt::format("pick #{} score {:.3f} at ({:.1f}, {:.1f}, {:.1f}) mm", c.rank, c.det.score,
                       p.x(), p.y(), p.z());
  }
  log_->info(
      "frame {} (camera {}): {} clusters, {} detections, {} candidates, {} | capture {:.0f} "
      "prepare {:.0f} search {:.0f} gather {:.0f} choose {:.1f} ms | vision {:.0f} ms "
      "({:.0f}% behind motion) | {}",
      rec.seq, rec.id, rec.clusters, rec.detections, rec.candidates, pick, rec.capture_ms,
      rec.prepare_ms, rec.search_ms, rec.gather_ms, rec.choose_ms, rec.vision_ms,
      rec.vision_ms > 0 ? 100.0 * rec.hidden_ms / rec.vision_ms : 0.0,
      last_plan_ ? fmt::format("{:.0f} ms after the previous frame", msBetween(*last_plan_, now))
                 : std::string("first frame"));
  if (!rec.grasp_refusals.empty())
    log_->info("frame {}: no grasp for {}", rec.seq, fmt::join(rec.grasp_refusals, "; "));
}

void Supervisor::openFrame(JobPtr j) {
  FrameState f;
  f.job = std::move(j);
  const auto seq = f.job->seq;
  frames_[seq] = std::move(f);
}

double Supervisor::robotOverlapMs(Clock::time_point a, Clock::time_point b) const {
  double ms = 0;
  for (const auto& i : busy_) {
    const auto s = std::max(a, i.start);
    const auto e = std::min(b, i.open ? b : i.end);
    if (e > s) ms += msBetween(s, e);
  }
  return ms;
}

// ================================================================= robot events

void Supervisor::unknownRequest(const RobotEvent& e) {
  // A failed grasp still reports the arm leaving the view after the end of the pick.
  if (std::find(ended_.begin(), ended_.end(), e.request_id) != ended_.end()) return;
  log_->warn("robot: {} for unknown request {}", toString(e.kind), e.request_id);
}

/// The pick starts moving: the cycle time, the robot's motion, the link answering.
void Supervisor::pickAccepted(PickState& p) {
  if (p.accepted) return;
  const auto now = Clock::now();
  p.accepted = true;
  p.t_accepted = now;
  if (last_accept_) {
    p.rec.cycle_ms = msBetween(*last_accept_, now);
    metrics_.cycle.observe(p.rec.cycle_ms / 1e3);
  }
  last_accept_ = now;
  robotMoving(now);
  transition(Trigger::RobotAnswering, "robot answering");
}

/// The grasp held: the scan was productive. Once per pick, whatever the link repeats: the hooks
/// take the part out of their bin.
void Supervisor::pickHeld(PickState& p) {
  if (p.rec.picked) return;
  p.rec.picked = true;
  if (FrameState* f = frameOf(p)) ++f->picked;
  unproductive_ = 0;
  transition(Trigger::PartPicked, "picked a part");
  if (hooks_.on_picked) hooks_.on_picked(p.request);
}

void Supervisor::endPick(Picks::iterator it, PickOutcome outcome, const std::string& why) {
  PickState& p = it->second;
  const auto now = Clock::now();
  p.rec.outcome = outcome;
  p.rec.reason = why;
  if (p.accepted) p.rec.motion_ms = msBetween(p.t_accepted, now);
  releaseFromFrame(p);
  bookOutcome(p.rec);
  const PickRecord rec = p.rec;
  ended_.push_back(rec.request);
  if (ended_.size() > 16) ended_.pop_front();
  picks_.erase(it);
  if (!anyPickMoving()) robotStill(now);
  history_.push_back(rec);
  if (history_.size() > 1000) history_.pop_front();
  if (hooks_.on_pick_done) hooks_.on_pick_done(rec);
}

/// The pick no longer counts against its frame; a rejected one (it never moved) disturbed
/// nothing.
void Supervisor::releaseFromFrame(const PickState& p) {
  FrameState* f = frameOf(p);
  if (!f) return;
  --f->outstanding;
  if (!p.rec.picked) --f->active;
  if (p.rec.outcome == PickOutcome::Rejected) {
    const Eigen::Vector3d o = p.rec.T_cam_obj.translation();
    auto d = std::find_if(f->disturbed.begin(), f->disturbed.end(),
                          [&](const Eigen::Vector3d& v) { return (v - o).norm() < 1e-9; });
    if (d != f->disturbed.end()) f->disturbed.erase(d);
  }
}

void Supervisor::bookOutcome(const PickRecord& rec) {
  switch (rec.outcome) {
    case PickOutcome::Placed:
      ++metrics_.picks;
      break;
    case PickOutcome::Failed:
      ++metrics_.failures;
      break;
    case PickOutcome::Rejected:
      ++metrics_.rejections;
      break;
    case PickOutcome::Pending:
      break;
  }
  // A missed grasp is routine in bin picking (the next candidate follows): info. A pick the
  // robot refused means the PC sent what the controller would not take: warn.
  if (rec.outcome == PickOutcome::Failed)
    log_->info("pick {} (frame {}, #{}) {}: {}", rec.request, rec.frame_seq, rec.rank,
               toString(rec.outcome), rec.reason);
  else if (rec.outcome == PickOutcome::Rejected)
    log_->warn("pick {} (frame {}, #{}) {}: {}", rec.request, rec.frame_seq, rec.rank,
               toString(rec.outcome), rec.reason);
}

/// A stretch of motion opens at the first Accepted ...
void Supervisor::robotMoving(Clock::time_point now) {
  if (busy_.empty() || !busy_.back().open) busy_.push_back({now, now, true});
  if (busy_.size() > 64) busy_.pop_front();
}

/// ... and closes when no pick moves any more.
void Supervisor::robotStill(Clock::time_point now) {
  if (!busy_.empty() && busy_.back().open) {
    busy_.back().open = false;
    busy_.back().end = now;
  }
}

// ================================================================= the tick

/// A pick from the newest scan, when the robot can take one.
void Supervisor::dispatchFromNewestScan() {
  FrameState* f = current();
  if (!f || !robotCanTake() || !robot_.ready()) return;
  const int c = nextCandidate(*f);
  if (c >= 0) dispatch(*f, c);
}

/// A new capture, once the newest scan has nothing more to give and the arm is out of view
/// (pipelined) or has finished (sequential); while the bin is empty or stuck, every
/// cell.empty_poll_ms.
void Supervisor::captureWhenScanSpent(Clock::time_point now) {
  FrameState* f = current();
  const bool scan_has_more = f && nextCandidate(*f) >= 0;
  const bool arm_ok = settings_.cell.pipelined ? allCleared() : picks_.empty();
  if (capture_pending_ || scan_has_more || !arm_ok) return;
  retireOpenFrames(now);
  if (now >= poll_at_) requestCapture();
}

/// Frames with nothing left leave the limiter.
void Supervisor::releaseDoneFrames() {
  for (auto it = frames_.begin(); it != frames_.end();) {
    if (it->second.retired && it->second.outstanding == 0) {
      out_.frame_done();
      it = frames_.erase(it);
    } else {
      ++it;
    }
  }
}

void Supervisor::dispatch(FrameState& f, int candidate) {
  Candidate& c = f.job->candidates[static_cast<std::size_t>(candidate)];
  c.used = true;  // one request per candidate, ever
  PickState p = newPick(f, c);
  ++f.outstanding;
  ++f.active;
  f.disturbed.push_back(c.det.T_cam_obj.translation());
  ++metrics_.dispatched;
  const PickRequest req = p.request;
  const int nth = p.rec.nth_in_scan;
  picks_[req.id] = std::move(p);
  if (settings_.log_cycles && nth > 0) {
    const auto t = req.T_rob_pick.translation();
    log_->info(
        "frame {}: pick {} from the same scan, #{} score {:.3f} at ({:.1f}, {:.1f}, {:.1f}) mm",
        f.job->seq, nth + 1, c.rank, c.det.score, t.x(), t.y(), t.z());
  }
  if (!robot_.submit(req)) {
    transition(Trigger::RobotDown, "robot link refused the request: stopped");
    endPick(picks_.find(req.id), PickOutcome::Rejected, "link stopped");
  }
}

/// The request and its record for candidate `c` of `f` (already marked used).
Supervisor::PickState Supervisor::newPick(const FrameState& f, const Candidate& c) {
  PickState p;
  p.request.id = next_request_++;
  p.request.frame_id = f.job->frame->id;
  p.request.detection = c.rank;
  p.request.T_rob_pick = c.T_rob_pick;
  p.request.grasp = c.grasp;
  p.request.approach_mm = settings_.cell.approach_mm;
  p.rec.request = p.request.id;
  p.rec.frame_seq = f.job->seq;
  p.rec.frame_id = f.job->frame->id;
  p.rec.rank = c.rank;
  const auto sent = std::count_if(f.job->candidates.begin(), f.job->candidates.end(),
                                  [](const Candidate& k) { return k.used; });
  p.rec.nth_in_scan = static_cast<int>(sent) - 1;
  p.rec.score = c.det.score;
  p.rec.T_cam_obj = c.det.T_cam_obj;
  p.rec.T_rob_pick = c.T_rob_pick;
  return p;
}

void Supervisor::retireOpenFrames(Clock::time_point now) {
  for (auto& [seq, f] : frames_) {
    if (f.retired) continue;
    f.retired = true;
    bookScan(seq, f, now);
  }
}

/// A scan that gave a pick resets the count of unproductive ones and of shakes; a scan without
/// a cluster means the bin is empty; cell.stuck_scans unproductive ones in a row shake the bin,
/// or, after cell.max_shakes shakes without a pick between them, mean nothing is pickable. Empty or stuck, the next capture waits
/// cell.empty_poll_ms.
void Supervisor::bookScan(std::uint64_t seq, const FrameState& f, Clock::time_point now) {
  if (f.picked > 0) {  // the stuck spell, if any, is over: the shakes are there again
    unproductive_ = 0;
    shakes_ = 0;
    return;
  }
  if (f.job->rec.clusters == 0 && f.job->error.empty()) {
    shakes_ = 0;
    transition(Trigger::BinFoundEmpty, "no part in the bin (frame " + std::to_string(seq) + ")");
    // the bin is filled, shaken or stirred only while the robot is out of it
    if (hooks_.bin_empty && picks_.empty()) hooks_.bin_empty();
    pollLater(now);
    return;
  }
  ++unproductive_;
  if (unproductive_ < settings_.cell.stuck_scans) return;
  if (!picks_.empty()) return;  // a pick is still under way: shake or give up once it ends
  if (shakeBin()) return;
  transition(Trigger::Stuck,
             std::to_string(unproductive_) + " scans in a row show parts but give no pick");
  if (state_ == CellState::NothingPickable && hooks_.nothing_pickable) hooks_.nothing_pickable();
  pollLater(now);
}

bool Supervisor::shakeBin() {
  if (shakes_ >= settings_.cell.max_shakes || !hooks_.shake_bin || !hooks_.shake_bin())
    return false;
  ++shakes_;
  ++metrics_.shakes;
  unproductive_ = 0;
  log_->warn("{} scans with parts but no pick: shook the bin ({} of {})",
             settings_.cell.stuck_scans, shakes_, settings_.cell.max_shakes);
  return true;
}

void Supervisor::pollLater(Clock::time_point now) {
  poll_at_ = now + std::chrono::microseconds(static_cast<long>(settings_.cell.empty_poll_ms * 1e3));
}

void Supervisor::requestCapture() {
  capture_pending_ = true;
  out_.request_capture(next_seq_++);
}

// ================================================================= questions

/// The newest frame still open for picks.
Supervisor::FrameState* Supervisor::current() {
  if (frames_.empty()) return nullptr;
  auto& f = frames_.rbegin()->second;
  return f.retired ? nullptr : &f;
}

/// The best unused candidate of `f` away from every part grasped at; -1 when none, or when
/// cell.picks_per_scan picks of `f` hold or may hold a part.
int Supervisor::nextCandidate(const FrameState& f) const {
  if (f.active >= settings_.cell.picks_per_scan) return -1;
  for (std::size_t i = 0; i < f.job->candidates.size(); ++i) {
    const auto& c = f.job->candidates[i];
    if (c.used) continue;
    const Eigen::Vector3d o = c.det.T_cam_obj.translation();
    const bool untouched =
        std::all_of(f.disturbed.begin(), f.disturbed.end(),
                    [&](const Eigen::Vector3d& d) { return (d - o).norm() > reach_mm_; });
    if (untouched) return static_cast<int>(i);
  }
  return -1;
}

Supervisor::FrameState* Supervisor::frameOf(const PickState& p) {
  auto it = frames_.find(p.rec.frame_seq);
  return it == frames_.end() ? nullptr : &it->second;
}

bool Supervisor::allCleared() const {
  return std::all_of(picks_.begin(), picks_.end(),
                     [](const auto& kv) { return kv.second.cleared; });
}

bool Supervisor::anyPickMoving() const {
  return std::any_of(picks_.begin(), picks_.end(),
                     [](const auto& kv) { return kv.second.accepted; });
}

/// The robot may take a request: nothing outstanding, or one pick whose arm is out of view.
bool Supervisor::robotCanTake() const {
  return picks_.empty() || (picks_.size() == 1 && allCleared());
}

/// Frames past the limiter: open or finishing frames, plus one being captured or localized.
int Supervisor::framesInFlight() const {
  return static_cast<int>(frames_.size()) + (capture_pending_ && admitted_ ? 1 : 0);
}

void Supervisor::updateInFlight() {
  const int n = framesInFlight();
  max_in_flight_ = std::max(max_in_flight_, n);
  metrics_.frames_in_flight = n;
}

}  // namespace binpick::cell_detail
