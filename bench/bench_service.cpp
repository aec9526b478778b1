// The status endpoint's answer time while clients try to starve it (service/): GET /status and
// GET /healthz over a fresh loopback connection, with 0 or 300 slowloris clients connected (from
// 20 loopback addresses, 15 each, below the per-address limit, so all 300 are held), dribbling a
// header byte between requests. Median, p99 and max are counters (milliseconds). The handlers
// return a fixed status so that the figure is the server's, not the cell's.
#include <benchmark/benchmark.h>
#include <httplib.h>

#include <algorithm>
#include <chrono>
#include <string>
#include <vector>

#include "service/service.hpp"
#include "support/slow_clients.hpp"

namespace {

using Clock = std::chrono::steady_clock;

void BM_StatusWithSlowClients(benchmark::State& state) {
  binpick::StatusServer::Handlers h;
  h.status_json = [] { return std::string(R"({"state":"running","counters":{"frames":1}})"); };
  h.health = [] { return std::string(); };
  binpick::StatusServer server(h);
  binpick::ServiceConfig c;
  c.port = 0;
  c.client_timeout_s = 600;  // the slow clients stay for the whole run
  const int port = server.start(c);
  const int slow_count = static_cast<int>(state.range(0));
  binpick::testing::SlowClients slow(port, slow_count, 15, 10);
  std::vector<double> ms;
  int failed = 0;
  for (auto _ : state) {
    const auto t0 = Clock::now();
    httplib::Client http("127.0.0.1", port);
    http.set_read_timeout(std::chrono::seconds(10));
    const auto s = http.Get("/status");
    const auto hz = http.Get("/healthz");
    ms.push_back(std::chrono::duration<double, std::milli>(Clock::now() - t0).count() / 2);
    if (!s || s->status != 200 || !hz || hz->status != 200) ++failed;
    state.PauseTiming();
    slow.dribble();
    state.ResumeTiming();
  }
  std::sort(ms.begin(), ms.end());
  state.counters["slow_held"] = slow.connected() - slow.closedByServer();
  state.counters["failed"] = failed;
  state.counters["median_ms"] = ms[ms.size() / 2];
  state.counters["p99_ms"] = ms[std::min(ms.size() - 1, ms.size() * 99 / 100)];
  state.counters["max_ms"] = ms.back();
}
BENCHMARK(BM_StatusWithSlowClients)
    ->Arg(0)
    ->Arg(300)
    ->Iterations(500)
    ->UseRealTime()
    ->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
