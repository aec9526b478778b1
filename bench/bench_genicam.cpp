// GenICam capture over loopback: GenicamCamera (cell/genicam_camera.hpp) against Aravis' fake
// GigE Vision camera on 127.0.0.1 streaming a rendered bin as Mono16 depth. One iteration is one
// capture: the software trigger, the frame's packets, the back-projection into the organized
// cloud the graph gets. Counters: frames lost (gaps in the camera's block ids), incomplete
// frames, timeouts, connections; the time is from trigger to cloud.
//   build/bench/binpick_bench_genicam --benchmark_filter=genicam/
//   (--benchmark_filter=genicam_long/: the ten-minute run of bench/RESULTS.md)
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <vector>

#include "cell/genicam_camera.hpp"
#include "cloud/mesh.hpp"
#include "sim/synth.hpp"
#include "support/fake_gige.hpp"

namespace {

using namespace binpick;

void BM_GenicamCapture(benchmark::State& state) {
  const int downscale = static_cast<int>(state.range(0));
  SynthConfig sc;
  sc.count = 12;
  sc.seed = 11;
  sc.downscale = downscale;
  sc.sensor.kind = "structured_light";
  const SynthScene s =
      synthesizeScene(loadMesh(std::string(BINPICK_TEST_DATA_DIR) + "/bracket.stl"), sc);
  constexpr double kScale = 0.05;
  testing::FakeGigeCamera fake;
  if (!fake.running()) {
    state.SkipWithError("no fake GigE Vision camera on 127.0.0.1 (port 3956 taken?)");
    return;
  }
  fake.setDepth(testing::depthCounts(*s.cloud, kScale));
  GenicamCameraConfig c;
  c.device = fake.deviceId();
  c.pixel_format = "Mono16";
  c.depth_scale_mm = kScale;
  c.fx_px = s.intrinsics.fx;
  c.fy_px = s.intrinsics.fy;
  c.cx_px = s.intrinsics.cx;
  c.cy_px = s.intrinsics.cy;
  c.width = s.intrinsics.width;
  c.height = s.intrinsics.height;
  GenicamCamera cam(c, 2000);
  std::uint64_t errors = 0, last_id = 0, reordered = 0;
  bool first = true;
  try {
    (void)cam.capture();  // connects and starts the stream (not timed)
  } catch (const CameraError& e) {
    state.SkipWithError(e.what());
    return;
  }
  std::vector<double> ms;
  for (auto _ : state) {
    try {
      const auto t0 = std::chrono::steady_clock::now();
      const Frame f = cam.capture();
      ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
      if (!first && f.id <= last_id) ++reordered;
      first = false;
      last_id = f.id;
      benchmark::DoNotOptimize(f.cloud->points.data());
    } catch (const CameraError&) {
      ++errors;
    }
  }
  std::sort(ms.begin(), ms.end());
  const auto at = [&](double q) {
    return ms.empty() ? 0.0 : ms[std::min(ms.size() - 1, static_cast<std::size_t>(q * ms.size()))];
  };
  state.counters["p50_ms"] = at(0.5);
  state.counters["p99_ms"] = at(0.99);
  state.counters["max_ms"] = ms.empty() ? 0.0 : ms.back();
  const auto st = cam.stats();
  state.counters["frames"] = static_cast<double>(st.frames);
  state.counters["lost"] = static_cast<double>(st.lost);
  state.counters["incomplete"] = static_cast<double>(st.incomplete);
  state.counters["timeouts"] = static_cast<double>(st.timeouts);
  state.counters["reordered"] = static_cast<double>(reordered);
  state.counters["errors"] = static_cast<double>(errors);
  state.counters["connects"] = static_cast<double>(st.connects);
  state.counters["MB_per_frame"] = 2.0 * s.cloud->size() / 1e6;
}
BENCHMARK(BM_GenicamCapture)->Name("genicam/1920x1200")->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_GenicamCapture)->Name("genicam/960x600")->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
// The long run: 9,600 full frames back to back, about ten minutes (frames lost or reordered).
BENCHMARK(BM_GenicamCapture)
    ->Name("genicam_long/1920x1200_9600_frames")
    ->Arg(1)
    ->Iterations(9600)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
