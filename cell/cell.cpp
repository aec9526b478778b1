/// \file cell.cpp
/// The cell puts its parts together and runs their life: the flow graph (graph.hpp), the camera
/// thread (capture.hpp) and the supervisor (supervisor.hpp); start, and the stop in order
/// (picks, robot, camera, supervisor, then the graph until a deadline).

#include "cell/cell.hpp"

#include <spdlog/sinks/stdout_sinks.h>
#include <spdlog/spdlog.h>

#include <atomic>
#include <future>
#include <memory>
#include <mutex>
#include <thread>
#include <utility>

#include "cell/capture.hpp"
#include "cell/cell_detail.hpp"
#include "cell/graph.hpp"
#include "cell/status.hpp"
#include "cell/supervisor.hpp"

namespace binpick {

using cell_detail::CaptureRequest;
using cell_detail::CaptureThread;
using cell_detail::CellGraph;
using cell_detail::Clock;
using cell_detail::JobPtr;
using cell_detail::Supervisor;

namespace {
/// The settings with a logger: a private one writing to stderr when none is given.
CellSettings withLog(CellSettings s) {
  if (!s.log)
    s.log =
        std::make_shared<spdlog::logger>("cell", std::make_shared<spdlog::sinks::stderr_sink_mt>());
  return s;
}
}  // namespace

struct Cell::Impl {
  Impl(CellSettings s, Camera& camera, RobotLink& rob, Localizer loc, CellHooks hooks)
      : settings(withLog(std::move(s))),
        robot(rob),
        localizer(std::move(loc)),
        on_frame(std::move(hooks.on_frame)),
        supervisor(settings, localizer.diameter_mm, robot, std::move(hooks),
                   {[this](std::uint64_t seq) { graph->requestCapture(seq); },
                    [this] { graph->frameDone(); }}),
        capture(camera, settings.camera,
                [this](const cell_detail::CameraNote& n) { supervisor.post(n); }) {}

  ~Impl() {
    stop(std::chrono::milliseconds(0), std::chrono::milliseconds(0));
    if (drainer.joinable()) drainer.join();
    graph.reset();  // waits for what is left of a localization, in the graph's arena
  }

  const CellSettings settings;
  RobotLink& robot;
  Localizer localizer;  ///< until start() hands it to the graph
  decltype(CellHooks::on_frame) on_frame;
  std::atomic<bool> cancel{false};  ///< set by stop(): the graph's bodies skip their work
  Supervisor supervisor;
  CaptureThread capture;
  std::unique_ptr<CellGraph> graph;  ///< built by start()

  // ---- the life, guarded by life_mu (start and stop one at a time)
  std::mutex life_mu;
  bool started = false, stopped = false, drained = true;
  std::thread drainer;

  void start() {
    std::lock_guard<std::mutex> lk(life_mu);
    if (started) return;
    robot.setListener([this](const RobotEvent& e) { supervisor.post(e); });
    CellGraph::Wiring wiring;
    wiring.capture = [this](CaptureRequest r) {
      supervisor.captureAdmitted();  // the request passed the limiter: a frame in flight
      capture.enqueue(std::move(r));
    };
    wiring.chosen = [this](JobPtr j) { supervisor.post(std::move(j)); };
    graph = std::make_unique<CellGraph>(settings, std::move(localizer), std::move(on_frame),
                                        std::move(wiring), robot, cancel);
    capture.start();
    supervisor.start();
    started = true;
    drained = false;
  }

  bool stop(std::chrono::milliseconds finish_in, std::chrono::milliseconds deadline) {
    std::lock_guard<std::mutex> lk(life_mu);
    const auto t = Clock::now();
    if (stopped || !started) {
      stopped = true;
      return drained || !started;
    }
    supervisor.beginStop(t + finish_in);
    cancel = true;
    robot.stop();  // aborts the pick in progress, drops a queued one
    capture.stop();
    supervisor.join();
    drained = drainGraph(t + deadline);
    stopped = true;
    supervisor.endStop(drained, t);
    return drained;
  }

  /// The graph's bodies skip their work once `cancel` is set; a PCL call already running cannot
  /// be interrupted, so wait for it only until `until` (it finishes on the drainer thread).
  bool drainGraph(Clock::time_point until) {
    auto done = std::make_shared<std::promise<void>>();
    std::future<void> drained_future = done->get_future();
    drainer = std::thread([this, done] {
      graph->waitForAll();
      done->set_value();
    });
    return drained_future.wait_until(until) == std::future_status::ready;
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

CellStatus Cell::status() const { return impl_->supervisor.status(); }

std::string Cell::statusJson() const { return binpick::statusJson(status()); }

std::string Cell::metricsText() const { return status().metrics.text(); }

std::vector<PickRecord> Cell::picks() const { return impl_->supervisor.picks(); }

std::vector<FrameRecord> Cell::frames() const { return impl_->supervisor.frames(); }

bool Cell::waitFor(const std::function<bool(const CellStatus&)>& pred,
                   std::chrono::milliseconds timeout) const {
  return impl_->supervisor.waitFor(pred, timeout);
}

std::chrono::steady_clock::time_point Cell::lastHeartbeat() const {
  return impl_->supervisor.lastHeartbeat();
}

}  // namespace binpick
