// Cycle benchmark of the cell's flow graph: a camera taking T_c, a sleep-based localization
// stand-in taking T_loc (so it measures the pipeline, not PCL) and the simulated robot taking
// T_r per pick; pipelined (capture at `clear`, 2 frames in flight) against sequential
// (capture after `placed`, 1 frame). Reports sustained picks per minute and the ratio to the
// robot-bound rate 60 / max(T_r, T_c + T_loc).
#include <benchmark/benchmark.h>

#include "cell/cell.hpp"
#include "support/truth_localizer.hpp"
#include "cell/sim_robot.hpp"

#include <spdlog/sinks/null_sink.h>
#include <spdlog/spdlog.h>

#include <mutex>
#include <thread>

namespace {

using namespace binpick;
using Clock = std::chrono::steady_clock;

/// A bin that never empties: one part straight below the camera, after T_c.
class TimedCamera : public Camera {
 public:
  explicit TimedCamera(double ms) : ms_(ms) {}
  Frame capture() override {
    std::this_thread::sleep_for(std::chrono::microseconds(static_cast<long>(ms_ * 1e3)));
    Frame f;
    f.id = id_++;
    auto c = std::make_shared<Cloud>();
    c->push_back(Point(0, 0, 950));
    f.cloud = c;
    f.source = "timed";
    TruthPart t;
    t.part = 0;
    t.T_cam_obj.translation() = Eigen::Vector3d(0, 0, 950);
    t.visible_fraction = 1.0;
    f.truth.push_back(t);
    return f;
  }
  std::string name() const override { return "timed"; }

 private:
  double ms_;
  std::uint64_t id_ = 0;
};

// T_r = 280 ms: approach + pick 60, out of view 30, place and back 190. The return is folded
// into the place so that `placed` means "robot free": the sequential flow then really runs
// capture, localize, move one after the other, the baseline the pipelined flow is measured
// against.
constexpr double kPick = 60, kClear = 30, kPlace = 190, kReturn = 0;
constexpr double kTr = kPick + kClear + kPlace + kReturn;
constexpr double kTc = 20;

void BM_Cycle(benchmark::State& state) {
  const bool pipelined = state.range(0) != 0;
  const double t_loc = static_cast<double>(state.range(1));
  const int picks = 25;
  double rate = 0;
  for (auto _ : state) {
    CellSettings s;
    s.cell.pipelined = pipelined;
    s.cell.frames_in_flight = pipelined ? 2 : 1;
    s.cell.picks_per_scan = 1;  // every pick needs a scan: the pipeline is what is measured
    s.cell.threads = 2;
    s.frames = resolvePickFrames(s.cell);
    s.log = std::make_shared<spdlog::logger>("bench", std::make_shared<spdlog::sinks::null_sink_mt>());
    SimRobotConfig r;
    r.pick_ms = kPick;
    r.clear_ms = kClear;
    r.place_ms = kPlace;
    r.return_ms = kReturn;
    SimRobot robot(r);
    TimedCamera camera(kTc);
    TruthLocalizerOptions o;  // T_loc split over the three stages
    o.prepare_ms = 0.2 * t_loc;
    o.search_ms = 0.6 * t_loc;
    o.gather_ms = 0.2 * t_loc;
    std::mutex mu;
    std::vector<Clock::time_point> placed;
    CellHooks hooks;
    hooks.on_pick_done = [&](const PickRecord& p) {
      if (p.outcome != PickOutcome::Placed) return;
      std::lock_guard<std::mutex> lk(mu);
      placed.push_back(Clock::now());
    };
    Cell cell(s, camera, robot, truthLocalizer(o), hooks);
    cell.start();
    cell.waitFor([&](const CellStatus& st) { return st.metrics.picks >= picks; },
                 std::chrono::seconds(60));
    cell.stop();
    std::lock_guard<std::mutex> lk(mu);
    // steady state: from the 3rd to the last placed part
    const double span = std::chrono::duration<double>(placed.back() - placed[2]).count();
    rate = 60.0 * static_cast<double>(placed.size() - 3) / span;
  }
  const double bound = 60.0 / (std::max(kTr, kTc + t_loc) / 1e3);
  state.counters["picks_per_min"] = rate;
  state.counters["robot_bound_per_min"] = bound;
  state.counters["ratio_to_bound"] = rate / bound;
  state.counters["T_r_ms"] = kTr;
  state.counters["T_c_ms"] = kTc;
  state.counters["T_loc_ms"] = t_loc;
}

BENCHMARK(BM_Cycle)
    ->ArgNames({"pipelined", "T_loc_ms"})
    ->Args({0, 70})
    ->Args({1, 70})
    ->Args({0, 140})
    ->Args({1, 140})
    ->Args({0, 280})
    ->Args({1, 280})
    ->Iterations(1)
    ->UseRealTime()
    ->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
