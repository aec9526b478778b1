// The cell's flow graph with the truth localizer (fast, deterministic): bin emptied exactly,
// frame order, no pick twice, back-pressure, rejection -> next candidate, camera failure and
// recovery, shutdown in the middle of a cycle, the status endpoint while the graph is busy,
// config errors naming the key.
#include <gtest/gtest.h>

#include "app/app_config.hpp"
#include "cell/camera.hpp"
#include "cell/cell.hpp"
#include "support/truth_localizer.hpp"
#include "cloud/mesh.hpp"
#include "service/service.hpp"
#include "cell/sim_robot.hpp"
#include "support/link_test_support.hpp"

#include <httplib.h>
#include <spdlog/sinks/null_sink.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <future>
#include <unistd.h>
#include <cmath>
#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <limits>
#include <map>
#include <mutex>
#include <set>
#include <vector>

namespace {

using namespace binpick;
using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;
using binpick::testing::waitUntil;

/// How long a test waits for what it expects (a loaded 2-core machine runs everything slowly).
/// A wait ends as soon as its condition holds: this bounds only a failing test.
constexpr std::chrono::seconds kWait{30};

Mesh bracket() { return loadMesh(std::string(BINPICK_TEST_DATA_DIR) + "/bracket.stl"); }

std::shared_ptr<spdlog::logger> quietLog() {
  auto l = std::make_shared<spdlog::logger>("test", std::make_shared<spdlog::sinks::null_sink_mt>());
  return l;
}

SyntheticCameraConfig smallBin(int parts, int seed = 3) {
  SyntheticCameraConfig c;
  c.parts = parts;
  c.seed = seed;
  c.downscale = 8;  // 240x150: the truth localizer needs only the visibility
  c.settle_mm = 0.5;
  return c;
}

SimRobotConfig fastRobot(double scale = 0.02) {
  SimRobotConfig r;
  r.time_scale = scale;  // 1400 ms of motion -> 28 ms
  return r;
}

CellSettings settings(int frames_in_flight = 2, int picks_per_scan = 3) {
  CellSettings s;
  s.cell.frames_in_flight = frames_in_flight;
  s.cell.picks_per_scan = picks_per_scan;
  s.cell.empty_poll_ms = 50;
  s.cell.stuck_scans = 2;
  s.cell.max_shakes = 0;
  s.camera.backoff_min_ms = 20;
  s.camera.backoff_max_ms = 200;
  s.frames = resolvePickFrames(s.cell);
  s.log = quietLog();
  return s;
}

bool ended(const CellStatus& s) {
  return s.state == CellState::BinEmpty || s.state == CellState::NothingPickable;
}

/// stop() after the cell has ended: a pick still in progress may finish (up to kWait) rather
/// than being aborted after stop()'s default second, so the counts do not depend on the load.
bool stopAfterTheEnd(Cell& cell) { return cell.stop(kWait, 2 * kWait); }

/// The synthetic camera with the robot's grasp wired to it (as buildCell does).
struct SynthRig {
  explicit SynthRig(const SyntheticCameraConfig& cam, const SimRobotConfig& rob,
                    const CellSettings& s)
      : camera(bracket(), cam),
        robot(rob, [this, f = s.frames](const PickRequest& r) {
          return camera.takePart(detectionFromPick(f, r.T_rob_pick)) >= 0;
        }) {}
  SyntheticCellCamera camera;
  SimRobot robot;
};

TEST(Cell, EmptiesTheBinPickingEveryPartExactlyOnce) {
  const CellSettings s = settings();
  SynthRig rig(smallBin(8), fastRobot(), s);
  std::atomic<int> picked_hooks{0};
  CellHooks hooks;
  hooks.on_picked = [&](const PickRequest&) { ++picked_hooks; };
  Cell cell(s, rig.camera, rig.robot, truthLocalizer({}), hooks);
  cell.start();
  ASSERT_TRUE(cell.waitFor(ended, kWait)) << toString(cell.status().state);
  EXPECT_EQ(cell.status().state, CellState::BinEmpty) << cell.status().reason;
  // pipelined: the empty scan may come while the last part is still being placed; stop()
  // lets that pick finish
  EXPECT_TRUE(stopAfterTheEnd(cell));
  const CellStatus st = cell.status();
  EXPECT_EQ(rig.camera.partsLeft(), 0u);
  const auto taken = rig.camera.takenCounts();
  ASSERT_EQ(taken.size(), 8u);
  for (std::size_t i = 0; i < taken.size(); ++i) EXPECT_EQ(taken[i], 1) << "part " << i;
  EXPECT_EQ(st.metrics.picks, 8u);
  EXPECT_EQ(st.metrics.failures, 0u);
  EXPECT_EQ(picked_hooks.load(), 8);
  EXPECT_GE(st.metrics.empty_bin_events, 1u);
  // several picks per scan: fewer frames than picks + the empty one
  EXPECT_LT(st.metrics.frames, 9u);
}

/// A link that reports every grasp held twice, as a link might after a reconnect (the journal's
/// answer, then the event the controller had queued): Accepted, Picked, Picked, Clear, Placed.
class StutteringRobot : public RobotLink {
 public:
  StutteringRobot() : RobotLink(PoseLimits{}, -1) {
    thread_ = std::thread([this] { run(); });
  }
  ~StutteringRobot() override { stop(); }
  bool ready() const override { return true; }
  std::string describeState() const override { return "stuttering"; }

 protected:
  std::string enqueue(const PickRequest& r, double) override {
    std::lock_guard<std::mutex> lk(mu_);
    queue_.push_back(r.id);
    cv_.notify_all();
    return "";
  }
  void halt() override {
    {
      std::lock_guard<std::mutex> lk(mu_);
      quit_ = true;
    }
    cv_.notify_all();
    if (thread_.joinable()) thread_.join();
  }

 private:
  void run() {
    for (;;) {
      std::uint64_t id;
      {
        std::unique_lock<std::mutex> lk(mu_);
        cv_.wait(lk, [&] { return quit_ || !queue_.empty(); });
        if (quit_) return;
        id = queue_.front();
        queue_.erase(queue_.begin());
      }
      using K = RobotEventKind;
      std::vector<RobotEvent> ev = {
          {K::Accepted, id, ""}, {K::Picked, id, ""}, {K::Picked, id, ""},
          {K::Clear, id, ""},    {K::Placed, id, ""}};
      emit(ev);
    }
  }
  std::mutex mu_;
  std::condition_variable cv_;
  std::vector<std::uint64_t> queue_;
  bool quit_ = false;
  std::thread thread_;
};

TEST(Cell, AGraspHeldTwiceTakesOnePart) {
  const CellSettings s = settings();
  SyntheticCellCamera camera(bracket(), smallBin(5));
  StutteringRobot robot;
  std::atomic<int> picked_hooks{0};
  CellHooks hooks;
  hooks.on_picked = [&](const PickRequest& r) {
    ++picked_hooks;
    camera.takePart(detectionFromPick(s.frames, r.T_rob_pick));
  };
  Cell cell(s, camera, robot, truthLocalizer({}), hooks);
  cell.start();
  ASSERT_TRUE(cell.waitFor(ended, kWait)) << toString(cell.status().state);
  EXPECT_EQ(cell.status().state, CellState::BinEmpty) << cell.status().reason;
  EXPECT_TRUE(stopAfterTheEnd(cell));
  EXPECT_EQ(cell.status().metrics.picks, 5u);
  EXPECT_EQ(picked_hooks.load(), 5);
  EXPECT_EQ(camera.misses(), 0u);
  for (int t : camera.takenCounts()) EXPECT_EQ(t, 1);
}

TEST(Cell, EveryStuckSpellGetsItsShakes) {
  // Each part lies unpickable until a shake frees it; one shake per spell is allowed. A budget
  // spent once for the whole run would pick one part and then stay stuck.
  CellSettings s = settings(1, 1);
  s.cell.max_shakes = 1;
  SynthRig rig(smallBin(3), fastRobot(), s);
  std::atomic<bool> pickable{false};
  Localizer loc = truthLocalizer({});
  loc.search = [inner = loc.search, &pickable](const Frame& f, const PreparedScene& p,
                                               std::size_t i) {
    ClusterSearch found = inner(f, p, i);
    if (!pickable) found.accepted.clear();
    return found;
  };
  CellHooks hooks;
  hooks.shake_bin = [&] {
    pickable = true;
    return true;
  };
  hooks.on_picked = [&](const PickRequest&) { pickable = false; };
  Cell cell(s, rig.camera, rig.robot, loc, hooks);
  cell.start();
  ASSERT_TRUE(cell.waitFor(ended, kWait)) << toString(cell.status().state);
  EXPECT_EQ(cell.status().state, CellState::BinEmpty) << cell.status().reason;
  EXPECT_TRUE(stopAfterTheEnd(cell));
  const CellStatus st = cell.status();
  EXPECT_EQ(st.metrics.picks, 3u);
  EXPECT_EQ(st.metrics.shakes, 3u);
}

TEST(Cell, DispatchesPicksInFrameOrderAndNeverTwice) {
  CellSettings s = settings(2, 2);
  SimRobotConfig r = fastRobot();
  r.fail_rate = 0.3;  // failed grasps: next candidates and new scans
  r.seed = 5;
  SynthRig rig(smallBin(10, 4), r, s);
  Cell cell(s, rig.camera, rig.robot, truthLocalizer({}));
  cell.start();
  ASSERT_TRUE(cell.waitFor(ended, kWait)) << toString(cell.status().state);
  stopAfterTheEnd(cell);  // an aborted pick would count as a cell failure the robot never had
  const auto picks = cell.picks();
  ASSERT_GE(picks.size(), 10u);
  std::set<std::uint64_t> ids;
  std::set<std::pair<std::uint64_t, int>> frame_rank;
  for (std::size_t i = 0; i < picks.size(); ++i) {
    EXPECT_TRUE(ids.insert(picks[i].request).second) << "request " << picks[i].request;
    EXPECT_TRUE(frame_rank.insert({picks[i].frame_seq, picks[i].rank}).second)
        << "frame " << picks[i].frame_seq << " detection " << picks[i].rank << " sent twice";
    if (i > 0) {
      EXPECT_GT(picks[i].request, picks[i - 1].request);
      EXPECT_GE(picks[i].frame_seq, picks[i - 1].frame_seq) << "pick " << picks[i].request;
    }
  }
  const auto st = cell.status();
  EXPECT_GT(st.metrics.failures, 0u);
  EXPECT_EQ(rig.robot.stats().failed, st.metrics.failures);
  // every part that left the bin left it once
  for (int t : rig.camera.takenCounts()) EXPECT_LE(t, 1);
  EXPECT_EQ(st.metrics.picks + rig.camera.partsLeft(), 10u);
}

/// A camera that counts captures and where they happened relative to the robot.
class CountingCamera : public Camera {
 public:
  explicit CountingCamera(Camera& inner) : inner_(inner) {}
  Frame capture() override {
    ++captures;
    return inner_.capture();
  }
  std::string name() const override { return "counting"; }
  std::atomic<int> captures{0};

 private:
  Camera& inner_;
};

TEST(Cell, SlowRobotNeverLetsFramesPileUp) {
  for (int limit : {1, 2}) {
    CellSettings s = settings(limit, 1);
    SimRobotConfig r = fastRobot(0.2);  // 280 ms per pick against a ~1 ms localizer
    SynthRig rig(smallBin(12), r, s);   // more parts than picks in the time observed
    CountingCamera cam(rig.camera);
    Cell cell(s, cam, rig.robot, truthLocalizer({}));
    cell.start();
    // Watched for four placed picks (about the 1.2 s of motion this test used to watch) and
    // until the limit has been reached, sampling the frames in flight all along.
    int max_seen = 0;
    waitUntil(
        [&] {
          const CellStatus st = cell.status();
          max_seen = std::max(max_seen, st.frames_in_flight);
          return st.metrics.picks >= 4 && st.max_frames_in_flight >= limit;
        },
        kWait);
    cell.stop();
    const auto st = cell.status();
    EXPECT_LE(max_seen, limit) << "limit " << limit;
    EXPECT_EQ(st.max_frames_in_flight, limit) << "limit " << limit;  // reached, never passed
    EXPECT_GE(st.metrics.picks, 2u);
    // one capture per pick (plus the one in flight): the camera never runs ahead of the robot
    EXPECT_LE(cam.captures.load(), static_cast<int>(st.metrics.dispatched) + 1) << limit;
  }
}

TEST(Cell, SequentialCellCapturesOnlyAfterThePlace) {
  // frames_in_flight 1: the next capture waits until the frame's pick has ended, so a
  // capture never overlaps the place motion.
  CellSettings s = settings(1, 1);
  s.cell.pipelined = false;
  SynthRig rig(smallBin(3), fastRobot(0.1), s);
  Cell cell(s, rig.camera, rig.robot, truthLocalizer({}));
  cell.start();
  ASSERT_TRUE(cell.waitFor(ended, kWait));
  cell.stop();
  const auto frames = cell.frames();
  ASSERT_GE(frames.size(), 3u);
  for (std::size_t i = 1; i < frames.size(); ++i) EXPECT_LT(frames[i].hidden_ms, 1.0) << i;
}

TEST(Cell, RejectedPickSendsTheNextCandidateOfTheSameFrame) {
  CellSettings s = settings(2, 1);
  SimRobotConfig r = fastRobot();
  r.reach_min_mm.y() = 0.0;  // the robot reaches only half of the bin (robot y >= 0)
  SynthRig rig(smallBin(8, 6), r, s);
  Cell cell(s, rig.camera, rig.robot, truthLocalizer({}));
  cell.start();
  ASSERT_TRUE(cell.waitFor(ended, kWait));
  const CellState end_state = cell.status().state;
  cell.stop();
  const auto picks = cell.picks();
  int same_frame = 0;
  for (std::size_t i = 0; i + 1 < picks.size(); ++i) {
    if (picks[i].outcome != PickOutcome::Rejected) continue;
    EXPECT_EQ(picks[i].reason, "unreachable");
    // the next request comes from the same frame (a lower-ranked detection) unless the
    // frame had no other candidate
    if (picks[i + 1].frame_seq == picks[i].frame_seq) {
      EXPECT_GT(picks[i + 1].rank, picks[i].rank);
      ++same_frame;
    }
  }
  EXPECT_GT(same_frame, 0);
  const auto st = cell.status();
  EXPECT_GT(st.metrics.rejections, 0u);
  EXPECT_GT(st.metrics.picks, 0u);
  // parts out of reach stay: the cell says so instead of spinning
  if (rig.camera.partsLeft() > 0) {
    EXPECT_EQ(end_state, CellState::NothingPickable);
  }
  for (const auto& p : picks) {
    if (p.outcome == PickOutcome::Placed) {
      EXPECT_GE(p.T_rob_pick.translation().y(), -1e-6);
    }
  }
}

/// Fails `failures` captures, then delegates. The last failing capture waits for release()
/// (at most kWait) before it fails, so that the cell stays in its camera-error state (no good
/// frame, no recovery) until the test has seen it.
class FlakyCamera : public Camera {
 public:
  FlakyCamera(Camera& inner, int failures) : inner_(inner), left_(failures) {}
  Frame capture() override {
    times.push_back(Clock::now());
    if (left_ > 0) {
      if (left_ == 1) {
        std::unique_lock<std::mutex> lk(mu_);
        cv_.wait_for(lk, kWait, [&] { return released_; });
      }
      --left_;
      throw CameraError("no frame (simulated timeout)");
    }
    return inner_.capture();
  }
  std::string name() const override { return "flaky"; }
  /// Lets the last failing capture fail (and the good ones after it come).
  void release() {
    std::lock_guard<std::mutex> lk(mu_);
    released_ = true;
    cv_.notify_all();
  }
  std::vector<Clock::time_point> times;  // only the camera thread touches it while running

 private:
  Camera& inner_;
  int left_;
  std::mutex mu_;
  std::condition_variable cv_;
  bool released_ = false;
};

TEST(Cell, CameraFailureIsRetriedWithBackoffThenRecovers) {
  CellSettings s = settings();
  s.camera.retries = 2;
  SynthRig rig(smallBin(3), fastRobot(), s);
  FlakyCamera cam(rig.camera, 5);
  Cell cell(s, cam, rig.robot, truthLocalizer({}));
  struct ReleaseOnExit {  // before the cell goes, whatever the test's path
    FlakyCamera& cam;
    ~ReleaseOnExit() { cam.release(); }
  } release_on_exit{cam};
  cell.start();
  // the fifth (last failing) capture is held: the error state lasts until release()
  EXPECT_TRUE(cell.waitFor([](const CellStatus& st) { return st.state == CellState::CameraError; }, kWait));
  EXPECT_NE(cell.status().reason.find("simulated timeout"), std::string::npos);
  cam.release();
  ASSERT_TRUE(cell.waitFor(ended, kWait)) << toString(cell.status().state);
  stopAfterTheEnd(cell);  // metrics.picks counts placed picks: let the last one be placed
  const auto st = cell.status();
  EXPECT_EQ(st.metrics.camera_errors, 5u);
  EXPECT_EQ(st.metrics.picks, 3u);
  ASSERT_GE(cam.times.size(), 6u);
  // backoff 20, 40, 80, 160, 200 ms: no busy loop
  const double first_five = std::chrono::duration<double, std::milli>(cam.times[5] - cam.times[0]).count();
  EXPECT_GE(first_five, 20 + 40 + 80 + 160 - 5);
  using Ms = std::chrono::duration<double, std::milli>;
  EXPECT_GE(Ms(cam.times[1] - cam.times[0]).count(), 19.0);
}

TEST(Cell, StopsInTheMiddleOfACycle) {
  CellSettings s = settings();
  SimRobotConfig r;  // real time: 1.4 s per pick
  SynthRig rig(smallBin(6), r, s);
  TruthLocalizerOptions o;
  o.prepare_ms = 100;
  o.search_ms = 200;
  Cell cell(s, rig.camera, rig.robot, truthLocalizer(o));
  cell.start();
  // in the middle: the first pick is moving (its grasp is done: the arm is on its way out with
  // the part) while the cell goes on planning
  ASSERT_TRUE(cell.waitFor([](const CellStatus& st) { return st.metrics.dispatched >= 1; }, kWait));
  ASSERT_TRUE(waitUntil(
      [&] {
        const SimRobot::Stats rs = rig.robot.stats();
        return rs.picked + rs.failed >= 1;
      },
      kWait))
      << rig.robot.describeState();
  // 1 s for the pick in progress, as before; then the graph may take what it needs (true: it
  // drained, no localization left running)
  EXPECT_TRUE(cell.stop(1000ms, kWait));
  EXPECT_EQ(cell.status().state, CellState::Stopped);
  EXPECT_FALSE(rig.robot.ready());
  EXPECT_EQ(rig.robot.describeState(), "sim robot: stopped");
}

/// Holds the localizer's search: the clusters of the n-th frame that reaches the search (frames
/// told apart by camera frame id) wait in it until release(n + 1) (or kWait) and the graph is
/// busy in the search node meanwhile. Must outlive the cell that runs wrap()'s localizer.
class SearchGate {
 public:
  Localizer wrap(Localizer inner) {
    inner.search = [this, search = inner.search](const Frame& f, const PreparedScene& p,
                                                 std::size_t i) {
      hold(f.id);
      return search(f, p, i);
    };
    return inner;
  }
  /// Waits until a search of the first frame has begun (and is held).
  bool waitEntered(std::chrono::milliseconds timeout) {
    std::unique_lock<std::mutex> lk(mu_);
    return cv_.wait_for(lk, timeout, [&] { return !frames_.empty(); });
  }
  /// Lets the searches of the first `frames` frames run.
  void release(std::size_t frames) {
    std::lock_guard<std::mutex> lk(mu_);
    released_ = std::max(released_, frames);
    cv_.notify_all();
  }
  void releaseAll() { release(std::numeric_limits<std::size_t>::max()); }

 private:
  void hold(std::uint64_t frame_id) {
    std::unique_lock<std::mutex> lk(mu_);
    auto it = std::find(frames_.begin(), frames_.end(), frame_id);
    const auto n = static_cast<std::size_t>(it - frames_.begin());
    if (it == frames_.end()) frames_.push_back(frame_id);
    cv_.notify_all();
    cv_.wait_for(lk, kWait, [&] { return released_ > n; });
  }

  std::mutex mu_;
  std::condition_variable cv_;
  std::vector<std::uint64_t> frames_;  ///< camera frame ids, in the order they reached search
  std::size_t released_ = 0;
};

TEST(Cell, StatusEndpointAnswersWhileTheGraphIsBusy) {
  CellSettings s = settings();
  SynthRig rig(smallBin(3), fastRobot(), s);
  SearchGate gate;  // the graph is busy in the search node until the test releases it
  Cell cell(s, rig.camera, rig.robot, gate.wrap(truthLocalizer({})));
  struct ReleaseOnExit {  // before the cell goes, whatever the test's path
    SearchGate& gate;
    ~ReleaseOnExit() { gate.releaseAll(); }
  } release_on_exit{gate};
  StatusServer::Handlers handlers;
  handlers.status_json = [&] { return cell.statusJson(); };
  handlers.metrics_text = [&] { return cell.metricsText(); };
  handlers.health = [] { return std::string(); };
  StatusServer server(handlers);
  ServiceConfig service;
  service.port = 0;
  const int port = server.start(service);
  cell.start();
  ASSERT_TRUE(gate.waitEntered(kWait));  // inside the first search, held there
  httplib::Client http("127.0.0.1", port);
  // an answer that waited for the graph would never come while the search is held
  http.set_connection_timeout(kWait);
  http.set_read_timeout(kWait);
  auto res = http.Get("/status");
  ASSERT_TRUE(res);
  EXPECT_EQ(res->status, 200);
  const auto j = nlohmann::json::parse(res->body);
  EXPECT_EQ(j.at("state"), "running");
  EXPECT_EQ(j.at("counters").at("frames"), 0);  // the first frame is still in the search
  auto m = http.Get("/metrics");
  ASSERT_TRUE(m);
  EXPECT_NE(m->body.find("binpick_picks_total 0"), std::string::npos);
  EXPECT_NE(m->body.find("binpick_camera_errors_total"), std::string::npos);
  auto h = http.Get("/healthz");
  ASSERT_TRUE(h);
  EXPECT_EQ(h->status, 200);
  // and after the first frame, the stage histograms are there (a second frame is held in its
  // search: one search counted)
  gate.release(1);
  ASSERT_TRUE(cell.waitFor([](const CellStatus& st) { return st.metrics.picks >= 1; }, kWait));
  m = http.Get("/metrics");
  ASSERT_TRUE(m);
  EXPECT_NE(m->body.find("binpick_stage_seconds_count{stage=\"search\"} 1"), std::string::npos)
      << m->body;
  gate.releaseAll();
  cell.stop();
  server.stop();
}

TEST(Cell, MetricsHistogramIsCumulative) {
  Histogram h;
  h.observe(0.003);
  h.observe(0.2);
  h.observe(100);
  const std::string t = h.text("x_seconds", "");
  EXPECT_NE(t.find("x_seconds_bucket{le=\"0.005\"} 1"), std::string::npos) << t;
  EXPECT_NE(t.find("x_seconds_bucket{le=\"0.25\"} 2"), std::string::npos) << t;
  EXPECT_NE(t.find("x_seconds_bucket{le=\"60\"} 2"), std::string::npos) << t;
  EXPECT_NE(t.find("x_seconds_bucket{le=\"+Inf\"} 3"), std::string::npos) << t;
  EXPECT_NE(t.find("x_seconds_count 3"), std::string::npos) << t;
}

TEST(CellConfig, UnknownKeyIsRefusedNamingIt) {
  try {
    loadConfigString<AppConfig>("cell:\n  frames_in_fligth: 2\n");
    FAIL() << "no error";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("'cell.frames_in_fligth'"), std::string::npos) << e.what();
  }
  try {
    loadConfigString<AppConfig>("robot:\n  kind: simulated\n");
    FAIL() << "no error";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("'robot.kind'"), std::string::npos) << e.what();
  }
}

TEST(CellConfig, TheSyntheticCameraTakesTheStructuredLightSensorModel) {
  const AppConfig c = loadConfigString<AppConfig>(
      "camera:\n  synthetic:\n    downscale: 4\n    sensor:\n      kind: structured_light\n"
      "      part_material: polished\n      projector_baseline_mm: 120\n");
  const SensorModel& s = c.camera.synthetic.sensor;
  EXPECT_EQ(s.kind, "structured_light");
  EXPECT_EQ(s.part_material, "polished");
  EXPECT_EQ(s.projector_baseline_mm, 120);
  EXPECT_EQ(AppConfig{}.camera.synthetic.sensor.kind, "ideal");  // the default is unchanged
  // The camera renders with it: fewer returns than the ideal sensor's of the same bin.
  SyntheticCameraConfig slCam = c.camera.synthetic;
  slCam.parts = 6;
  SyntheticCameraConfig ideal = slCam;
  ideal.sensor = SensorModel{};
  const auto returns = [](const Frame& f) {
    return std::count_if(f.cloud->begin(), f.cloud->end(),
                         [](const Point& p) { return std::isfinite(p.z); });
  };
  SyntheticCellCamera sl(bracket(), slCam), clean(bracket(), ideal);
  EXPECT_LT(returns(sl.capture()), returns(clean.capture()));
  for (const char* bad : {"      part_material: chrome\n", "      kind: lidar\n",
                          "      mixed_pixel_fraction: 2\n"}) {
    try {
      loadConfigString<AppConfig>(std::string("camera:\n  synthetic:\n    sensor:\n") + bad);
      FAIL() << "no error for " << bad;
    } catch (const ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find("'camera.synthetic.sensor."), std::string::npos)
          << e.what();
    }
  }
}

TEST(CellConfig, ShippedCellProfilesLoad) {
  for (const char* name : {"cell_sim.yaml", "cell_motoplus.yaml"}) {
    const AppConfig c = loadAppConfig(configPath(name));
    EXPECT_EQ(c.camera.kind, "synthetic") << name;
  }
  EXPECT_EQ(loadAppConfig(configPath("cell_sim.yaml")).robot.link.kind, "sim");
  EXPECT_EQ(loadAppConfig(configPath("cell_motoplus.yaml")).robot.link.kind, "motoplus");
}

TEST(CellSimRobot, PcChecksRefuseFirstAndTheApproachOverrideReachesTheRobot) {
  SimRobot robot(fastRobot(), {}, PoseLimits{}, 150.0);  // reach box z <= 300, PC box z <= 500
  binpick::testing::Recorder rec;
  robot.setListener(rec.listener());
  auto down = [](std::uint64_t id, double x, double z) {
    PickRequest r;
    r.id = id;
    r.T_rob_pick.linear() = Eigen::Vector3d(1, -1, -1).asDiagonal();  // tool z = -Z
    r.T_rob_pick.translation() = Eigen::Vector3d(x, 0, z);
    r.approach_mm = 50;
    return r;
  };
  ASSERT_TRUE(robot.submit(down(1, 800, 200)));  // approach point at 200 + 150: out of reach
  ASSERT_TRUE(robot.submit(down(2, 9000, -400)));  // outside the PC box: never queued
  EXPECT_EQ(robot.refusal(down(0, 9000, -400)).rfind("workspace", 0), 0u);
  EXPECT_EQ(robot.refusal(down(0, 800, 200)), "");  // the PC box holds 350
  ASSERT_TRUE(robot.submit(down(3, 800, -400)));
  ASSERT_TRUE(rec.waitFor(RobotEventKind::Placed, 3, kWait)) << rec.dump();
  EXPECT_EQ(rec.reason(RobotEventKind::Rejected, 1), "unreachable") << rec.dump();
  EXPECT_EQ(rec.reason(RobotEventKind::Rejected, 2).rfind("workspace", 0), 0u) << rec.dump();
  EXPECT_EQ(rec.kinds(2), std::vector<RobotEventKind>{RobotEventKind::Rejected});
  EXPECT_EQ(robot.stats().rejected, 1u);  // the robot's own refusals only
  EXPECT_EQ(robot.stats().placed, 1u);
  robot.stop();
  EXPECT_FALSE(robot.submit(down(4, 800, -400)));
}

TEST(CellFrames, PickPoseMapsBackToTheDetection) {
  const PickFrames f = resolvePickFrames(CellConfig{});
  Detection d;
  d.T_cam_obj = Eigen::Translation3d(10, -20, 950) * Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitX());
  const Eigen::Isometry3d back = detectionFromPick(f, pickPose(f, d.T_cam_obj));
  EXPECT_LT((back.matrix() - d.T_cam_obj.matrix()).cwiseAbs().maxCoeff(), 1e-9);
  // the default synthetic cell: camera 1 m above the floor, floor at robot z = -400
  EXPECT_NEAR((f.T_rob_cam * Eigen::Vector3d(0, 0, 1000)).z(), -400.0, 1e-9);
}

TEST(SyntheticBin, ARefillTipsInNewPartsWithNewIds) {
  SyntheticCameraConfig c = smallBin(2);
  c.downscale = 16;
  SyntheticCellCamera camera(bracket(), c);
  for (const TruthPart& p : camera.capture().truth) EXPECT_GE(camera.takePart(p.T_cam_obj), 0);
  ASSERT_EQ(camera.partsLeft(), 0u);
  EXPECT_TRUE(camera.capture().truth.empty()) << "an empty bin stays empty until refilled";
  camera.refill();
  EXPECT_EQ(camera.refills(), 1u);
  const Frame after = camera.capture();
  ASSERT_EQ(after.truth.size(), 2u);
  for (const TruthPart& p : after.truth) EXPECT_GE(p.part, 2) << "ids continue across refills";
  for (const TruthPart& p : after.truth) EXPECT_GE(camera.takePart(p.T_cam_obj), 0);
  const std::vector<int> taken = camera.takenCounts();
  ASSERT_EQ(taken.size(), 4u);
  for (int n : taken) EXPECT_EQ(n, 1);
  // a grasp where a part was: the truth says nothing is there, and counts it; planned from
  // the frame that showed the part, it is stale (the cell's fault)
  EXPECT_LT(camera.takePart(after.truth.front().T_cam_obj, after.id), 0);
  EXPECT_EQ(camera.misses(), 1u);
  EXPECT_EQ(camera.staleMisses(), 1u);
  // from a frame captured after the part went, or where no part ever was: a wrong pose
  const std::uint64_t later = camera.capture().id;
  EXPECT_LT(camera.takePart(after.truth.front().T_cam_obj, later), 0);
  Eigen::Isometry3d nowhere = after.truth.front().T_cam_obj;
  nowhere.translation().x() += 400;
  EXPECT_LT(camera.takePart(nowhere, after.id), 0);
  EXPECT_EQ(camera.misses(), 3u);
  EXPECT_EQ(camera.staleMisses(), 1u);
  // parts left behind go into the bin again with the new ones
  camera.refill();
  ASSERT_EQ(camera.capture().truth.size(), 2u);
  (void)camera.takePart(camera.capture().truth.front().T_cam_obj);
  camera.refill();
  EXPECT_EQ(camera.partsLeft(), 3u);
}

TEST(SyntheticBin, ACaptureWaitsWhileTheStallFileExists) {
  SyntheticCameraConfig c = smallBin(1);
  c.downscale = 16;
  c.stall_file = (std::filesystem::temp_directory_path() /
                  ("binpick_stall_" + std::to_string(::getpid())))
                     .string();
  std::ofstream(c.stall_file) << "stall\n";
  SyntheticCellCamera camera(bracket(), c);
  auto frame = std::async(std::launch::async, [&] { return camera.capture(); });
  // while the file is there no frame comes (a stalled camera)
  EXPECT_EQ(frame.wait_for(300ms), std::future_status::timeout);
  std::filesystem::remove(c.stall_file);
  ASSERT_EQ(frame.wait_for(kWait), std::future_status::ready);
  EXPECT_EQ(frame.get().truth.size(), 1u);
}

}  // namespace
