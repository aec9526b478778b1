// Google Benchmark suite: the whole localization, with every stage's time as a counter, on the
// milk pair and on a full-resolution 1920x1200 synthetic bin of 12 parts, in the tuned profile
// and in a reference mode with the thesis' parameters. Figures go to bench/RESULTS.md.
#include "binpick/app_config.hpp"
#include "binpick/mesh.hpp"
#include "binpick/model_io.hpp"
#include "stages/synth.hpp"

#include <benchmark/benchmark.h>

#include <map>
#include <memory>

using namespace binpick;

namespace {
std::string data(const std::string& f) { return std::string(BINPICK_TEST_DATA_DIR) + "/" + f; }

/// One prepared case: scene, model and config, built once in main.
struct Case {
  LocalizeConfig config;
  CloudPtr scene;
  std::shared_ptr<Model> model;
};

Case makeMilk(bool reference) {
  Case c;
  c.config = loadAppConfig(data("../../config/milk_m.yaml")).localize;
  if (reference) {  // PCL's tutorial pipeline: no preprocessing (verification stays on)
    c.config.outliers.enabled = false;
    c.config.plane.enabled = false;
    c.config.clusters.enabled = false;
  }
  c.model = std::make_shared<Model>(loadModel(data("pcl/milk.pcd"), Units::Metres, c.config));
  c.scene = loadCloud(data("pcl/milk_cartoon_all_small_clorox.pcd"), Units::Metres, CloudRole::Scene);
  return c;
}

Case makeBin(bool reference, int downscale) {
  Case c;
  c.config = loadAppConfig(data("../../config/bin_mm.yaml")).localize;
  if (reference) {  // the thesis' matcher: SHOT + Hough, one neighbour, Hough threshold 5,
                    // every hypothesis refined once (no cap per part, no polish)
    c.config.matcher.method = "shot_hough";
    c.config.matcher.max_icp_per_part = 0;
    c.config.match.neighbors = 1;
    c.config.hough.threshold = 5;
    c.config.icp.polish_iterations = 0;
  }
  const Mesh mesh = loadMesh(data("bracket.stl"));
  SynthConfig sc;
  sc.count = 12;
  sc.seed = 11;
  sc.downscale = downscale;
  c.scene = synthesizeScene(mesh, sc).cloud;
  c.model = std::make_shared<Model>(loadModel(data("bracket.stl"), Units::Millimetres, c.config));
  return c;
}

void localizeCase(benchmark::State& state, const Case& c) {
  LocalizeResult r;
  for (auto _ : state) {
    r = localize(c.scene, *c.model, c.config);
    benchmark::DoNotOptimize(r);
  }
  state.counters["points_per_s"] = benchmark::Counter(static_cast<double>(c.scene->size()),
                                                      benchmark::Counter::kIsIterationInvariantRate);
  state.counters["detections"] = static_cast<double>(r.detections.size());
  for (const auto& t : r.timings) state.counters[t.stage + "_ms"] = t.ms;  // last iteration
}
}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  std::map<std::string, Case> cases;
  cases.emplace("milk", makeMilk(false));
  cases.emplace("milk_reference", makeMilk(true));
  cases.emplace("bin12_960x600", makeBin(false, 2));
  cases.emplace("bin12_1920x1200", makeBin(false, 1));
  cases.emplace("bin12_1920x1200_reference", makeBin(true, 1));
  for (const auto& [name, c] : cases) {
    const Case* pc = &c;
    benchmark::RegisterBenchmark(("localize/" + name).c_str(),
                                 [pc](benchmark::State& s) { localizeCase(s, *pc); })
        ->Unit(benchmark::kMillisecond)
        ->Iterations(name.find("1920") != std::string::npos ? 1 : 3);
    benchmark::RegisterBenchmark(("prepare_model/" + name).c_str(), [pc](benchmark::State& s) {
      for (auto _ : s) benchmark::DoNotOptimize(prepareModel(pc->model->points, pc->model->normals, pc->config, "m"));
    })->Unit(benchmark::kMillisecond)->Iterations(1);
  }
  const Mesh mesh = loadMesh(data("bracket.stl"));
  benchmark::RegisterBenchmark("synth/bin12_1920x1200", [&mesh](benchmark::State& s) {
    SynthConfig sc;
    sc.count = 12;
    for (auto _ : s) benchmark::DoNotOptimize(synthesizeScene(mesh, sc));
  })->Unit(benchmark::kMillisecond)->Iterations(3);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
