// The cell as a process and with real parts: `binpick run` under SIGTERM and with a bad
// config, the cell against the controller simulator (line protocol and HSES), and one run
// with the real localizer on a small bin.
#include <gtest/gtest.h>

#include "app/app_config.hpp"
#include "app/cell_rig.hpp"
#include "support/truth_localizer.hpp"
#include "cloud/mesh.hpp"
#include "core/pose.hpp"
#include "stages/grasp.hpp"
#include "robot_link/robot_link.hpp"
#include "support/link_test_support.hpp"
#include "support/run_process.hpp"

#include <httplib.h>
#include <spdlog/sinks/null_sink.h>
#include <spdlog/sinks/ringbuffer_sink.h>
#include <spdlog/spdlog.h>

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <regex>

namespace {

using namespace binpick;
using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;
namespace fs = std::filesystem;
using binpick::testing::waitUntil;

/// How long a test waits for what it expects (a loaded 2-core machine runs everything slowly).
/// A wait ends as soon as its condition holds: this bounds only a failing test.
constexpr std::chrono::seconds kWait{30};

std::shared_ptr<spdlog::logger> quietLog() {
  return std::make_shared<spdlog::logger>("test", std::make_shared<spdlog::sinks::null_sink_mt>());
}

fs::path writeConfig(const std::string& name, const std::string& text) {
  const fs::path p = fs::temp_directory_path() / ("binpick_" + std::to_string(getpid()) + "_" + name);
  std::ofstream(p) << text;
  return p;
}

using binpick::testing::RunProcess;

TEST(CellRun, SigtermInTheMiddleOfACycleExitsZero) {
  const fs::path cfg = writeConfig("run.yaml", "base: " + configPath("cell_sim.yaml") + R"(
camera:
  synthetic: {parts: 4, downscale: 4}
robot:
  sim: {time_scale: 0.3}
service:
  port: 0
)");
  RunProcess run(cfg);
  ASSERT_GT(run.pid, 0);
  const std::string port = run.waitFor(std::regex("status endpoint http://127.0.0.1:(\\d+)/status"), kWait);
  ASSERT_FALSE(port.empty()) << run.log;
  httplib::Client http("127.0.0.1", std::stoi(port));
  auto h = http.Get("/healthz");
  ASSERT_TRUE(h);
  EXPECT_EQ(h->status, 200);
  auto s = http.Get("/status");
  ASSERT_TRUE(s);
  EXPECT_NE(s->body.find("\"state\":\"running\""), std::string::npos) << s->body;
  // the process's memory, read from /proc and malloc (core/memory.hpp)
  const std::regex rss("\"rss_kb\":([0-9]+)");
  std::smatch mm;
  ASSERT_TRUE(std::regex_search(s->body, mm, rss)) << s->body;
  EXPECT_GT(std::stoull(mm[1].str()), 1000u) << s->body;
  auto metrics = http.Get("/metrics");
  ASSERT_TRUE(metrics);
  EXPECT_NE(metrics->body.find("\nbinpick_resident_bytes "), std::string::npos) << metrics->body;
  EXPECT_NE(metrics->body.find("\nbinpick_heap_in_use_bytes "), std::string::npos);
  // mid-cycle: the first frame has been localized (PCL) and its first pick sent, so the robot
  // is moving (and the next frame may be being localized)
  const std::regex dispatched("\"dispatched\":([0-9]+)");
  std::string body;
  const bool moving = waitUntil(
      [&] {
        run.drain(50);  // paces the polls, and keeps the child's stderr pipe from filling up
        auto r = http.Get("/status");
        if (!r || r->status != 200) return false;
        body = r->body;
        std::smatch m;
        return std::regex_search(body, m, dispatched) && std::stoull(m[1].str()) >= 1;
      },
      kWait);
  ASSERT_TRUE(moving) << body << "\n" << run.log;
  ASSERT_EQ(kill(run.pid, SIGTERM), 0);
  const int st = run.waitExit(kWait);
  ASSERT_NE(st, -1) << "still running " << kWait.count() << " s after SIGTERM\n" << run.log;
  EXPECT_TRUE(WIFEXITED(st)) << run.log;
  EXPECT_EQ(WEXITSTATUS(st), 0) << run.log;
  EXPECT_NE(run.log.find("signal SIGTERM: stopping"), std::string::npos) << run.log;
  fs::remove(cfg);
}

TEST(CellRun, ConfigWithAnUnknownKeyIsRefusedNamingIt) {
  const fs::path cfg = writeConfig("bad.yaml", "base: " + configPath("cell_sim.yaml") +
                                                   "\ncell:\n  pick_per_scan: 2\n");
  RunProcess run(cfg);
  const int st = run.waitExit(kWait);
  ASSERT_NE(st, -1);
  EXPECT_TRUE(WIFEXITED(st));
  EXPECT_EQ(WEXITSTATUS(st), 2);
  EXPECT_NE(run.log.find("unknown config key 'cell.pick_per_scan'"), std::string::npos) << run.log;
  EXPECT_NE(run.log.find("refusing to start"), std::string::npos) << run.log;
  fs::remove(cfg);
}

/// The cell with the truth localizer and a synthetic bin against binpick-controller-sim.
void pickSmallBinThrough(const RobotLinkConfig& link, binpick::testing::SimProcess& sim) {
  SyntheticCameraConfig cc;
  cc.parts = 3;
  cc.downscale = 8;
  SyntheticCellCamera camera(loadMesh(std::string(BINPICK_TEST_DATA_DIR) + "/bracket.stl"), cc);
  auto robot = makeRobotLink(link);
  CellSettings s;
  s.cell.empty_poll_ms = 50;
  s.frames = resolvePickFrames(s.cell);
  s.log = quietLog();
  CellHooks hooks;
  hooks.on_picked = [&](const PickRequest& r) {
    camera.takePart(detectionFromPick(s.frames, r.T_rob_pick));
  };
  Cell cell(s, camera, *robot, truthLocalizer({}), hooks);
  cell.start();
  EXPECT_TRUE(cell.waitFor([](const CellStatus& st) { return st.state == CellState::BinEmpty; }, kWait))
      << toString(cell.status().state) << " " << robot->describeState();
  // the empty scan may come while the last part is still being placed: let that pick finish
  // (up to kWait) rather than abort it after stop()'s default second
  EXPECT_TRUE(cell.stop(kWait, 2 * kWait));
  const auto st = cell.status();
  EXPECT_EQ(st.metrics.picks, 3u);
  EXPECT_EQ(st.metrics.failures, 0u);
  EXPECT_EQ(camera.partsLeft(), 0u);
  for (int t : camera.takenCounts()) EXPECT_EQ(t, 1);
  robot->stop();
  const auto summary = sim.terminate();
  ASSERT_TRUE(summary.ok);
  EXPECT_EQ(summary.taken, 3u);
}

TEST(CellRun, MotoPlusLinkAgainstTheControllerSimulator) {
  binpick::testing::SimProcess sim;
  ASSERT_TRUE(sim.start(0, 0));
  RobotLinkConfig c;
  c.kind = "motoplus";
  c.port = sim.port();
  c.motoplus.connect_timeout_ms = 300;
  c.motoplus.heartbeat_ms = 100;
  c.motoplus.busy_retry_ms = 30;
  c.motoplus.secret_file = binpick::testing::testSecretFile();
  pickSmallBinThrough(c, sim);
}

// One client reconnecting every few ms is refused by the controller (NAK 0 in_use) and the cell
// picks on: never in robot_error, no pick lost.
TEST(CellRun, IntruderReconnectingInALoopDoesNotDisturbTheCell) {
  binpick::testing::SimProcess sim;
  ASSERT_TRUE(sim.start(0, 0));
  RobotLinkConfig c;
  c.kind = "motoplus";
  c.port = sim.port();
  c.motoplus.connect_timeout_ms = 300;
  c.motoplus.heartbeat_ms = 100;
  c.motoplus.busy_retry_ms = 30;
  c.motoplus.secret_file = binpick::testing::testSecretFile();
  auto robot = makeRobotLink(c);
  // the cell holds the controller first; then the intruder starts knocking
  ASSERT_TRUE(waitUntil([&] { return robot->ready(); }, kWait)) << robot->describeState();
  std::atomic<bool> stop{false};
  std::atomic<int> refused{0};
  std::thread intruder([&] {
    while (!stop) {
      binpick::testing::RawClient r(sim.port());
      if (r.ok() && r.line(5000) == "NAK 0 in_use") ++refused;
      std::this_thread::sleep_for(5ms);
    }
  });
  SyntheticCameraConfig cc;
  cc.parts = 3;
  cc.downscale = 8;
  SyntheticCellCamera camera(loadMesh(std::string(BINPICK_TEST_DATA_DIR) + "/bracket.stl"), cc);
  CellSettings s;
  s.cell.empty_poll_ms = 50;
  s.frames = resolvePickFrames(s.cell);
  s.log = quietLog();
  CellHooks hooks;
  hooks.on_picked = [&](const PickRequest& r) {
    camera.takePart(detectionFromPick(s.frames, r.T_rob_pick));
  };
  std::atomic<int> robot_errors{0};
  std::string error_reason;
  Cell cell(s, camera, *robot, truthLocalizer({}), hooks);
  cell.start();
  EXPECT_TRUE(cell.waitFor(
      [&](const CellStatus& st) {
        if (st.state == CellState::RobotError && robot_errors++ == 0) error_reason = st.reason;
        return st.state == CellState::BinEmpty;
      },
      kWait))
      << toString(cell.status().state) << " " << robot->describeState();
  EXPECT_TRUE(cell.stop(kWait, 2 * kWait));
  stop = true;
  intruder.join();
  const auto st = cell.status();
  EXPECT_EQ(st.metrics.picks, 3u);
  EXPECT_EQ(st.metrics.failures, 0u);
  EXPECT_EQ(robot_errors.load(), 0) << error_reason;
  EXPECT_GT(refused.load(), 0);
  robot->stop();
  const auto summary = sim.terminate();
  ASSERT_TRUE(summary.ok);
  EXPECT_EQ(summary.taken, 3u);
}

TEST(CellRun, HsesLinkAgainstTheControllerSimulatorInHsesOnlyMode) {
  binpick::testing::SimProcess sim;
  ASSERT_TRUE(sim.start(0, 0, {"--hses-only"}));
  RobotLinkConfig c;
  c.kind = "hses";
  c.port = sim.hsesPort();
  c.hses.timeout_ms = 40;
  c.hses.retries = 1;
  c.hses.poll_ms = 5;
  c.hses.status_ms = 50;
  pickSmallBinThrough(c, sim);
}

// A cell without a taught bin says so once when it is built; with one, it does not.
TEST(CellRig, WarnsOnceWithoutATaughtBin) {
  for (const bool taught : {false, true}) {
    AppConfig cfg = loadAppConfig(configPath("cell_sim.yaml"));
    cfg.camera.synthetic.parts = 1;
    cfg.camera.synthetic.downscale = 4;
    if (taught) {
      cfg.localize.bin.model.floor = BinPlane{{0, 0, -1}, 1000};
      cfg.localize.bin.model.wall_1 = BinPlane{{1, 0, 0}, 280};
      cfg.localize.bin.model.wall_2 = BinPlane{{-1, 0, 0}, 280};
      cfg.localize.bin.model.wall_3 = BinPlane{{0, 1, 0}, 180};
      cfg.localize.bin.model.wall_4 = BinPlane{{0, -1, 0}, 180};
      cfg.localize.bin.model.inside_max = {275, 175, 1005};
      cfg.localize.bin.model.inside_min = {-275, -175, 700};
    }
    auto sink = std::make_shared<spdlog::sinks::ringbuffer_sink_mt>(64);
    RigOptions opt;
    opt.log = std::make_shared<spdlog::logger>("test", sink);
    opt.localizer = truthLocalizer({});
    auto rig = buildCell(cfg, opt);
    int warned = 0;
    for (const auto& line : sink->last_formatted())
      warned += line.find("no taught bin") != std::string::npos;
    EXPECT_EQ(warned, taught ? 0 : 1) << (taught ? "taught" : "untaught");
  }
}

TEST(CellRig, ARefillingSyntheticBinKeepsTheCellPicking) {
  AppConfig cfg = loadAppConfig(configPath("cell_sim.yaml"));
  cfg.camera.synthetic.parts = 2;
  cfg.camera.synthetic.downscale = 8;
  cfg.camera.synthetic.refill = true;
  cfg.robot.sim.time_scale = 0.02;
  cfg.robot.sim.fail_rate = 0;
  cfg.cell.empty_poll_ms = 20;
  RigOptions opt;
  opt.log = quietLog();
  opt.localizer = truthLocalizer({});
  auto rig = buildCell(cfg, opt);
  rig->cell->start();
  // three bins' worth: only refills can give them
  ASSERT_TRUE(rig->cell->waitFor([](const CellStatus& s) { return s.metrics.picks >= 6; }, kWait))
      << toString(rig->cell->status().state);
  rig->cell->stop(kWait, 2 * kWait);
  EXPECT_GE(rig->synthetic->refills(), 2u);
  EXPECT_GE(rig->cell->status().metrics.empty_bin_events, 2u);
  for (int n : rig->synthetic->takenCounts()) EXPECT_LE(n, 1);
  EXPECT_EQ(rig->synthetic->misses(), 0u);
}

TEST(CellRig, GraspsChosenByThePlannerNeverCollideInTheTruth) {
  AppConfig cfg = loadAppConfig(configPath("cell_sim.yaml"));
  cfg.camera.synthetic.parts = 10;
  cfg.camera.synthetic.downscale = 4;
  cfg.camera.synthetic.seed = 5;
  cfg.robot.sim.time_scale = 0.02;
  cfg.robot.sim.fail_rate = 0;
  cfg.cell.empty_poll_ms = 20;
  cfg.cell.max_shakes = 0;
  const Mesh part = loadMesh(cfg.part.model);
  const GripperConfig cup = cupSizedFor(part);
  cfg.grasp.grippers = {cup};
  cfg.part.grasps = cupGrasps(part, cup, 8);
  ASSERT_GE(cfg.part.grasps.size(), 2u);
  RigOptions opt;
  opt.log = quietLog();
  opt.localizer = truthLocalizer({});
  // each frame's plan, as the status picture gets it (by the frame's detection indices)
  std::mutex mu;
  std::map<std::uint64_t, std::shared_ptr<const GraspPlan>> plans;
  std::size_t bad_index = 0;
  opt.hooks.on_frame = [&](const Frame&, const LocalizeResult& r, const FrameRecord& rec) {
    std::lock_guard<std::mutex> lk(mu);
    plans[rec.seq] = rec.grasp_plan;
    if (rec.grasp_plan)
      for (const auto& c : rec.grasp_plan->candidates)
        bad_index += c.detection < 0 || static_cast<std::size_t>(c.detection) >= r.detections.size();
  };
  auto rig = buildCell(cfg, opt);
  ASSERT_TRUE(static_cast<bool>(rig->cell));
  // the truth localizer knows no model: the planner's own-point test needs the real one
  rig->cell->start();
  ASSERT_TRUE(rig->cell->waitFor(
      [](const CellStatus& s) {
        return s.state == CellState::BinEmpty || s.state == CellState::NothingPickable;
      },
      60s));
  rig->cell->stop(kWait, 2 * kWait);
  const CellStatus st = rig->cell->status();
  EXPECT_EQ(rig->synthetic->collisions(), 0u) << "a chosen grasp collided in the truth";
  EXPECT_EQ(rig->synthetic->misses(), 0u);
  EXPECT_GE(st.metrics.picks, 3u);
  for (int n : rig->synthetic->takenCounts()) EXPECT_LE(n, 1);
  // every pick sent is a feasible candidate of its frame's plan, for its detection, at that
  // candidate's TCP: what the status picture draws is what the robot got
  EXPECT_EQ(bad_index, 0u);
  std::lock_guard<std::mutex> lk(mu);
  for (const PickRecord& p : rig->cell->picks()) {
    const auto plan = plans[p.frame_seq];
    ASSERT_TRUE(plan) << "frame " << p.frame_seq;
    bool found = false;
    for (const auto& c : plan->candidates)
      found = found || (c.feasible() && c.detection == p.rank &&
                        (c.T_rob_tcp.matrix() - p.T_rob_pick.matrix()).norm() < 1e-9);
    EXPECT_TRUE(found) << "pick " << p.request << " (frame " << p.frame_seq << " #" << p.rank << ")";
  }
  RecordProperty("picks", std::to_string(st.metrics.picks));
  RecordProperty("left", std::to_string(rig->synthetic->partsLeft()));
}

TEST(CellEndToEnd, RealLocalizerPicksASmallBin) {
  AppConfig cfg = loadAppConfig(configPath("cell_sim.yaml"));
  cfg.camera.synthetic.parts = 3;
  cfg.camera.synthetic.downscale = 3;
  cfg.camera.synthetic.seed = 2;
  cfg.robot.sim.time_scale = 0.1;
  cfg.robot.sim.fail_rate = 0;
  cfg.cell.stuck_scans = 2;
  cfg.cell.max_shakes = 1;
  cfg.cell.empty_poll_ms = 50;
  std::mutex mu;
  std::map<std::uint64_t, std::vector<TruthPart>> truth;
  RigOptions opt;
  opt.log = quietLog();
  opt.hooks.on_frame = [&](const Frame& f, const LocalizeResult&, const FrameRecord& r) {
    std::lock_guard<std::mutex> lk(mu);
    truth[r.seq] = f.truth;
  };
  auto rig = buildCell(cfg, opt);
  const auto t = Clock::now();
  rig->cell->start();
  ASSERT_TRUE(rig->cell->waitFor(
      [](const CellStatus& s) {
        return s.state == CellState::BinEmpty || s.state == CellState::NothingPickable;
      },
      60s));
  rig->cell->stop(kWait, 2 * kWait);  // a last pick still being placed may finish
  const double s = std::chrono::duration<double>(Clock::now() - t).count();
  const auto picks = rig->cell->picks();
  int placed = 0;
  for (const auto& p : picks) {
    if (p.outcome != PickOutcome::Placed) continue;
    ++placed;
    double best = 1e9;
    for (const auto& k : truth[p.frame_seq]) best = std::min(best, translationDistance(k.T_cam_obj, p.T_cam_obj));
    EXPECT_LT(best, 3.0) << "pick " << p.request;
  }
  EXPECT_GE(placed, 2) << s << " s";
  for (int n : rig->synthetic->takenCounts()) EXPECT_LE(n, 1);
  EXPECT_EQ(static_cast<std::size_t>(placed) + rig->synthetic->partsLeft(), 3u);
  RecordProperty("seconds", std::to_string(s));
}

}  // namespace
