// binpick run: the cell as a service (systemd Type=notify), until SIGTERM/SIGINT.
#include "commands.hpp"

#include "app/app_config.hpp"
#include "app/cell_rig.hpp"
#include "app/picture.hpp"
#include "core/memory.hpp"
#include "service/service.hpp"

#include <nlohmann/json.hpp>

#include <spdlog/sinks/stdout_sinks.h>
#include <spdlog/spdlog.h>

#include <pthread.h>
#include <signal.h>

#include <cstdlib>
#include <iostream>
#include <mutex>

namespace binpick::cli {

namespace {

std::shared_ptr<spdlog::logger> stderrLogger() {
  auto log = std::make_shared<spdlog::logger>("binpick",
                                              std::make_shared<spdlog::sinks::stderr_sink_mt>());
  // journald stamps every line itself; the time is kept for runs from a terminal.
  log->set_pattern("%Y-%m-%d %H:%M:%S.%e %l %v");
  log->flush_on(spdlog::level::info);
  return log;
}

/// Points in the status page's plots.
constexpr std::size_t kHistoryPoints = 60;

/// The last localized frame, kept for the status page's /frame.png: the cloud is shared with
/// the graph (no copy), the picture is rendered on request and reused until a new frame or
/// pick changes it, so the pipeline pays one shared_ptr copy per frame.
struct LastFrame {
  std::mutex mu;
  CloudConstPtr cloud;
  std::optional<Intrinsics> intrinsics;
  LocalizeResult result;
  std::shared_ptr<const GraspPlan> plan;  ///< with grasps: the frame's
  std::uint64_t seq = 0;
  std::string png;  ///< rendered for png_key
  std::string png_key;
  std::vector<GraspConfig> grasps;  ///< part.grasps
  GraspPlanConfig grippers;         ///< the grasp section

  void keep(const Frame& f, const LocalizeResult& r, const FrameRecord& rec) {
    std::lock_guard<std::mutex> lk(mu);
    cloud = f.cloud;
    intrinsics = f.intrinsics;
    result = r;
    plan = rec.grasp_plan;
    seq = rec.seq;
  }

  /// PNG bytes, the chosen pick highlighted when it came from this frame (with grasps, its
  /// grasp drawn, and the detections refused marked with the reason); "" before a frame.
  std::string picture(const Model& model, const std::optional<PickRecord>& pick) {
    std::unique_lock<std::mutex> lk(mu);
    if (!cloud) return "";
    const int chosen = pick && pick->frame_seq == seq ? pick->rank : -1;
    const std::string key = std::to_string(seq) + "/" + std::to_string(chosen);
    if (key == png_key) return png;
    const CloudConstPtr c = cloud;
    const auto k = intrinsics;
    const LocalizeResult r = result;
    const std::shared_ptr<const GraspPlan> p = plan;
    const std::uint64_t s = seq;
    lk.unlock();
    PictureOptions po;
    po.max_width = 640;
    po.highlight = chosen;
    po.title = "frame " + std::to_string(s);
    if (p && !grasps.empty()) {  // grasps and grippers are set once, before the cell starts
      po.plan = p.get();
      po.grasps = &grasps;
      po.grippers = &grippers;
    }
    const auto bytes = encodeDetectionPicture(*c, k, model, r, po);
    lk.lock();
    png.assign(bytes.begin(), bytes.end());
    png_key = key;
    return png;
  }
};

/// The status page's plots: cycle times of the last picks, stage times of the last frames.
std::string historyJson(const Cell& cell) {
  nlohmann::json j;
  auto cycles = nlohmann::json::array();
  const auto picks = cell.picks();
  std::vector<double> c;
  for (const auto& p : picks)
    if (p.cycle_ms > 0) c.push_back(p.cycle_ms);
  for (std::size_t i = c.size() > kHistoryPoints ? c.size() - kHistoryPoints : 0; i < c.size(); ++i)
    cycles.push_back(c[i]);
  j["cycle_ms"] = cycles;
  auto frames = nlohmann::json::array();
  const auto fr = cell.frames();
  const std::size_t first = fr.size() > kHistoryPoints ? fr.size() - kHistoryPoints : 0;
  for (std::size_t i = first; i < fr.size(); ++i) {
    const auto& f = fr[i];
    frames.push_back({{"seq", f.seq}, {"capture", f.capture_ms}, {"prepare", f.prepare_ms},
                      {"search", f.search_ms}, {"gather", f.gather_ms}, {"choose", f.choose_ms},
                      {"vision", f.vision_ms}});
  }
  j["frames"] = frames;
  return j.dump();
}

struct RunArgs {
  std::string config;
  int port = -2;  // -2: from the config
};

int runService(const RunArgs& a) {
  // Block the stop signals before any thread exists, so every thread inherits the mask and
  // only the sigtimedwait below sees them.
  sigset_t stop_set;
  sigemptyset(&stop_set);
  sigaddset(&stop_set, SIGINT);
  sigaddset(&stop_set, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &stop_set, nullptr);
  signal(SIGPIPE, SIG_IGN);

  AppConfig cfg;
  try {
    cfg = loadCellConfig(a.config);
  } catch (const ConfigError& e) {
    std::cerr << "binpick run: refusing to start: " << e.what() << "\n";
    return 2;
  }
  if (a.port != -2) cfg.service.port = a.port;
  auto log = stderrLogger();
  log->info("binpick {} run: config {}, camera {}, robot {}, {} threads, {} frames in flight, "
            "{} picks per scan",
            BINPICK_VERSION, a.config, cfg.camera.kind, cfg.robot.link.kind, cfg.cell.threads,
            cfg.cell.frames_in_flight, cfg.cell.picks_per_scan);
  RigOptions opt;
  opt.log = log;
  auto last = std::make_shared<LastFrame>();
  last->grasps = cfg.part.grasps;
  last->grippers = cfg.grasp;
  opt.hooks.on_frame = [last](const Frame& f, const LocalizeResult& r, const FrameRecord& rec) {
    last->keep(f, r, rec);
  };
  std::unique_ptr<CellRig> rig;
  try {
    rig = buildCell(cfg, opt);
  } catch (const ConfigError& e) {
    std::cerr << "binpick run: refusing to start: " << e.what() << "\n";
    return 2;
  }
  Cell& cell = *rig->cell;

  std::unique_ptr<StatusServer> http;
  int port = -1;
  if (cfg.service.port >= 0) {
    StatusServer::Handlers h;
    h.status_json = [&cell, syn = rig->synthetic] {
      auto j = nlohmann::json::parse(cell.statusJson());
      // the process's memory (core/memory.hpp: which figure shows a leak)
      const MemoryUse mem = memoryUse();
      j["memory"] = {{"rss_kb", mem.rss_kb},
                     {"heap_in_use_kb", mem.heap_in_use_kb},
                     {"heap_held_kb", mem.heap_held_kb}};
      if (!syn) return j.dump();
      // the simulated bin's truth, for soak runs and the curious: what the robot really took
      std::size_t taken = 0;
      for (int n : syn->takenCounts()) taken += static_cast<std::size_t>(n);
      j["synthetic_bin"] = {{"parts_left", syn->partsLeft()},
                            {"refills", syn->refills()},
                            {"taken", taken},
                            {"misses", syn->misses()},
                            {"stale_misses", syn->staleMisses()}};
      return j.dump();
    };
    h.metrics_text = [&cell] {
      const MemoryUse mem = memoryUse();
      return cell.metricsText() +
             "# HELP binpick_resident_bytes Resident set: a high-water mark\n"
             "# TYPE binpick_resident_bytes gauge\nbinpick_resident_bytes " +
             std::to_string(mem.rss_kb * 1024) +
             "\n# HELP binpick_heap_in_use_bytes Allocated and not freed\n"
             "# TYPE binpick_heap_in_use_bytes gauge\nbinpick_heap_in_use_bytes " +
             std::to_string(mem.heap_in_use_kb * 1024) + "\n";
    };
    h.history_json = [&cell] { return historyJson(cell); };
    h.frame_png = [&cell, last, model = rig->model]() -> std::string {
      if (!model) return "";
      return last->picture(*model, cell.status().last_pick);
    };
    h.health = [&cell]() -> std::string {
      const auto age = std::chrono::steady_clock::now() - cell.lastHeartbeat();
      if (age > std::chrono::seconds(2)) return "supervisor stalled";
      const CellStatus s = cell.status();
      if (s.state == CellState::CameraError || s.state == CellState::RobotError)
        return std::string(toString(s.state)) + ": " + s.reason;
      return "";
    };
    http = std::make_unique<StatusServer>(h);
    port = http->start(cfg.service);
    if (cfg.service.expose)
      log->warn("status endpoint on {} is open beyond this PC (service.expose): it has no login, "
                "anyone who reaches it reads the cell's status and pictures",
                cfg.service.bind);
  }
  cell.start();
  if (http) {
    // Scripts and tests read the port from this line, so it comes once the cell runs: the first
    // /healthz they send must not see a cell that has not started yet.
    log->info("status endpoint http://{}:{}/status", cfg.service.bind, port);
    log->info("status page http://{}:{}/", cfg.service.bind, port);
  }
  systemd::ready("running");
  const auto watchdog = systemd::watchdogPeriod();
  if (watchdog) log->info("systemd watchdog every {} ms", watchdog->count() / 1000);

  int sig = -1;
  auto last_ping = std::chrono::steady_clock::now();
  std::string last_state;
  while (sig < 0) {
    timespec ts{0, 100 * 1000 * 1000};
    sig = sigtimedwait(&stop_set, nullptr, &ts);
    const auto now = std::chrono::steady_clock::now();
    // Ping only while the supervisor turns: a hung cell is restarted by systemd.
    if (watchdog && now - last_ping >= *watchdog / 2 &&
        now - cell.lastHeartbeat() < std::chrono::seconds(2)) {
      systemd::watchdog();
      last_ping = now;
    }
    const std::string st = toString(cell.status().state);
    if (st != last_state) {
      systemd::status(st);
      last_state = st;
    }
  }
  log->info("signal {}: stopping", sig == SIGTERM ? "SIGTERM" : "SIGINT");
  systemd::stopping();
  const auto finish = std::chrono::milliseconds(static_cast<long>(cfg.service.stop_timeout_ms));
  const bool drained = cell.stop(finish, finish + std::chrono::milliseconds(300));
  if (http) http->stop();
  const CellStatus s = cell.status();
  log->info("{} picks, {} failures, {} frames", s.metrics.picks, s.metrics.failures,
            s.metrics.frames);
  if (!drained) {
    // A PCL call cannot be interrupted; the robot and camera are stopped, so leave now rather
    // than miss the stop deadline (systemd would SIGKILL us).
    log->warn("a localization is still running: exiting without waiting for it");
    log->flush();
    std::fflush(nullptr);
    std::_Exit(0);
  }
  return 0;
}

}  // namespace

Action addRun(CLI::App& app) {
  auto* cmd = app.add_subcommand("run", "run the cell: camera, localization, robot (a service)");
  cmd->footer("Runs until SIGTERM or SIGINT. Example:\n  binpick run --config config/cell_sim.yaml\n"
              "  curl -s 127.0.0.1:8090/status");
  auto a = std::make_shared<RunArgs>();
  cmd->add_option("--config", a->config, "cell config YAML")->required();
  cmd->add_option("--port", a->port,
                  "status port (default: the config's service.port; 0 = any free, -1 = no "
                  "status endpoint)")
      ->check(CLI::Range(-1, 65535));
  return [a] { return runService(*a); };
}

}  // namespace binpick::cli
