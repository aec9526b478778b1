// Round-trip latency of the robot link on loopback against the controller simulator, run
// in-process (the host build of the MotoPlus application and the HSES server, no job):
//  - PICK -> ACK through MotoPlusLink: submit() until the Accepted event on the listener
//    (formatting, TCP, the controller's parse + checks + P501/P502 write and read-back);
//  - an HSES P-variable write (0x7F, service 0x02) through HsesClient: request -> answer.
// Median and p99 are reported as counters (microseconds).
#include <benchmark/benchmark.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <cstring>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "robot_link/hses_link.hpp"
#include "robot_link/motoplus_link.hpp"
#include "sim_controller.hpp"

extern "C" {
#include "bp_config.h"
#include "bp_server.h"
#include "mp_host.h"
}

namespace {

using Clock = std::chrono::steady_clock;

void report(benchmark::State& state, std::vector<double>& us) {
  if (us.empty()) return;
  std::sort(us.begin(), us.end());
  state.counters["median_us"] = us[us.size() / 2];
  state.counters["p99_us"] = us[std::min(us.size() - 1, us.size() * 99 / 100)];
  state.counters["max_us"] = us.back();
  state.counters["samples"] = static_cast<double>(us.size());
}

// The host controller for one benchmark: line server on an ephemeral port + HSES server.
struct Controller {
  Controller() {
    mpHostReset();
    binpick::sim::seed_controller_state();
    BP_CONFIG cfg;
    bpConfigDefaults(&cfg);
    cfg.port = 0;
    cfg.bindAddr = 0x7F000001UL;
    cfg.verbose = 0;
    // the shared secret of the HELLO challenge, for both sides
    static constexpr const char* kSecret = "bench-secret-0123456789";
    char err[128];
    bpConfigSetSecret(&cfg, kSecret, static_cast<int>(std::strlen(kSecret)), err, sizeof(err));
    secret_file = "/tmp/binpick_bench_secret_" + std::to_string(getpid());
    if (FILE* f = std::fopen(secret_file.c_str(), "w")) {
      std::fputs(kSecret, f);
      std::fclose(f);
    }
    chmod(secret_file.c_str(), 0600);
    g_bpConfig = cfg;
    mpUsrRoot(0, 0, 0, 0, 0, 0, 0, 0, 0, 0);
    for (int k = 0; k < 400 && (port = mpHostLastBoundPort()) == 0; ++k)
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    hses.start("127.0.0.1", 0);
  }
  ~Controller() {
    hses.stop();
    bpServerRequestStop();
    mpHostJoinTasks();
    std::remove(secret_file.c_str());
  }
  int port = 0;
  std::string secret_file;
  binpick::sim::HsesServer hses;
};

void BM_LinePickToAck(benchmark::State& state) {
  Controller ctl;
  binpick::RobotLinkConfig cfg;
  cfg.port = ctl.port;
  cfg.motoplus.secret_file = ctl.secret_file;
  binpick::MotoPlusLink link(cfg);
  std::mutex mu;
  std::condition_variable cv;
  std::uint64_t accepted = 0;
  std::string other;
  link.setListener([&](const binpick::RobotEvent& e) {
    std::lock_guard<std::mutex> lk(mu);
    if (e.kind == binpick::RobotEventKind::Accepted)
      accepted = e.request_id;
    else if (e.kind != binpick::RobotEventKind::Disconnected)
      other = e.reason;
    cv.notify_all();
  });
  while (!link.ready()) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  binpick::PickRequest r;
  r.T_rob_pick.linear() << 1, 0, 0, 0, -1, 0, 0, 0, -1;
  r.T_rob_pick.translation() = Eigen::Vector3d(600, 100, -400);
  std::vector<double> us;
  std::uint64_t id = 0;
  for (auto _ : state) {
    r.id = ++id;
    const auto t0 = Clock::now();
    link.submit(r);
    std::unique_lock<std::mutex> lk(mu);
    if (!cv.wait_for(lk, std::chrono::seconds(2),
                     [&] { return accepted == id || !other.empty(); }) ||
        !other.empty()) {
      state.SkipWithError(("no ACK: " + other).c_str());
      break;
    }
    us.push_back(std::chrono::duration<double, std::micro>(Clock::now() - t0).count());
    lk.unlock();
    state.PauseTiming();
    mpHostSetB(BP_BVAR_POSE_READY, 0);  // play the job: take the pose so the slot is free
    state.ResumeTiming();
  }
  report(state, us);
}
BENCHMARK(BM_LinePickToAck)->Iterations(2000)->UseRealTime()->Unit(benchmark::kMicrosecond);

void BM_HsesPVarWrite(benchmark::State& state) {
  Controller ctl;
  binpick::HsesClient c("127.0.0.1", ctl.hses.port(), 200, 2);
  std::string err;
  if (!c.open(&err)) {
    state.SkipWithError(err.c_str());
    return;
  }
  binpick::hses::Position p;
  p.tool = 1;
  p.axis = {600000, 100000, -400000, 1800000, 0, 0, 0, 0};
  std::vector<double> us;
  for (auto _ : state) {
    ++p.axis[0];
    const auto t0 = Clock::now();
    if (!c.writeP(BP_PVAR_PICK, p, &err)) {
      state.SkipWithError(err.c_str());
      break;
    }
    us.push_back(std::chrono::duration<double, std::micro>(Clock::now() - t0).count());
  }
  report(state, us);
  state.counters["retries"] = static_cast<double>(c.stats().retries);
}
BENCHMARK(BM_HsesPVarWrite)->Iterations(5000)->UseRealTime()->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
