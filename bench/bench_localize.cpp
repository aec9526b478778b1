// Google Benchmark suite: the whole localization, with every stage's time as a counter, on the
// milk pair and on a full-resolution 1920x1200 synthetic bin of 12 parts, in the tuned profile
// and in a reference mode with the thesis' parameters. Figures go to bench/RESULTS.md.
#include <benchmark/benchmark.h>
#include <tbb/global_control.h>
#include <tbb/info.h>
#include <tbb/task_arena.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <map>
#include <memory>
#include <string>
#include <tuple>
#include <utility>

#include <pcl/io/pcd_io.h>
#include <pcl/io/ply_io.h>
#include <yaml-cpp/yaml.h>

#include "app/app_config.hpp"
#include "core/memory.hpp"
#include "cloud/cloud_io.hpp"
#include "cloud/mesh.hpp"
#include "app/model_cache.hpp"
#include "app/model_io.hpp"
#include "app/part_profile_io.hpp"
#include "core/pose.hpp"
#include "sim/synth.hpp"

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
  c.scene =
      loadCloud(data("pcl/milk_cartoon_all_small_clorox.pcd"), Units::Metres, CloudRole::Scene);
  return c;
}

/// The bracket's model and the bin profile (the thesis' parameters in reference mode).
Case binModel(bool reference) {
  Case c;
  c.config = loadAppConfig(data("../../config/bin_bracket.yaml")).localize;
  if (reference) {  // the thesis' matcher: SHOT + Hough, one neighbour, Hough threshold 5,
                    // every hypothesis refined once (no cap per part, no polish)
    c.config.matcher.method = "shot_hough";
    c.config.matcher.max_icp_per_part = 0;
    c.config.match.neighbors = 1;
    c.config.hough.threshold = 5;
    c.config.icp.polish_iterations = 0;
    c.config.icp.dense_fine_pass = true;       // ICP on the whole model cloud
    c.config.icp.settled_mm = 0;               // every hypothesis gets every pass
    c.config.icp.coarse_scene_spacing_mm = 0;  // on every point
    c.config.plane.sample_points = 0;          // RANSAC scores every point, as PCL's does
    c.config.subsample.target_spacing_mm = 0;  // every pixel, as the thesis
  }
  c.model = std::make_shared<Model>(loadModel(data("bracket.stl"), Units::Millimetres, c.config));
  return c;
}

/// binModel with the 12-bracket scene of seed 11 at 1920x1200 / downscale.
Case makeBin(bool reference, int downscale) {
  Case c = binModel(reference);
  SynthConfig sc;
  sc.count = 12;
  sc.seed = 11;
  sc.downscale = downscale;
  c.scene = synthesizeScene(loadMesh(data("bracket.stl")), sc).cloud;
  return c;
}

void localizeCase(benchmark::State& state, const Case& c) {
  LocalizeResult r;
  for (auto _ : state) {
    r = localize(c.scene, *c.model, c.config);
    benchmark::DoNotOptimize(r);
  }
  state.counters["points_per_s"] = benchmark::Counter(
      static_cast<double>(c.scene->size()), benchmark::Counter::kIsIterationInvariantRate);
  state.counters["detections"] = static_cast<double>(r.detections.size());
  for (const auto& t : r.timings) state.counters[t.stage + "_ms"] = t.ms;  // last iteration
}
/// export/: the 8-bracket scene of seed 1 at 960x600 as the camera gives it (organized,
/// binary-compressed PCD, as `binpick synth` writes it) and as camera software often exports it
/// (the finite points with no grid: binary PLY, binary PCD). Each iteration loads the file
/// (cloud/cloud_io.hpp loadCloud: the unorganized ones are put back onto a camera grid with
/// intrinsics estimated from the points) and localizes it, so the load counts in the time.
/// Counters: detections, load_ms (last iteration), and against the detections of the organized
/// scene: matched (same part: nearest pose within 5 mm), max_mm / max_deg over the matched,
/// same_parts = 1 when every detection is matched both ways within 0.1 mm / 0.1 deg.
void exportCase(benchmark::State& state, const std::string& kind) {
  const Case c = binModel(false);
  SynthConfig sc;
  sc.count = 8;
  sc.seed = 1;
  sc.downscale = 2;
  const CloudPtr organized = synthesizeScene(loadMesh(data("bracket.stl")), sc).cloud;
  const auto dir =
      std::filesystem::temp_directory_path() /
      ("binpick_bench_export_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  saveCloud(*organized, dir / "scene.pcd");
  Cloud flat;
  for (const auto& p : *organized)
    if (pcl::isFinite(p)) flat.push_back(p);
  pcl::io::savePLYFileBinary((dir / "flat.ply").string(), flat);
  pcl::PCDWriter().writeBinary((dir / "flat.pcd").string(), flat);
  const auto load = [&](const std::filesystem::path& f) {
    std::optional<Intrinsics> k;
    const CloudPtr scene = loadCloud(f, Units::Millimetres, CloudRole::Scene, nullptr, {}, &k);
    return std::make_pair(scene, k);
  };
  const auto [ref_scene, ref_k] = load(dir / "scene.pcd");
  const LocalizeResult ref = localize(ref_scene, *c.model, c.config, ref_k);
  const std::filesystem::path file =
      dir / (kind == "organized"         ? "scene.pcd"
             : kind == "unorganized_ply" ? "flat.ply"
                                         : "flat.pcd");
  LocalizeResult r;
  double load_ms = 0;
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
    const auto [scene, k] = load(file);
    load_ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    r = localize(scene, *c.model, c.config, k);
    benchmark::DoNotOptimize(r);
  }
  // Each detection's nearest counterpart in the other list, both ways.
  int matched = 0, within = 0;
  double max_mm = 0, max_deg = 0;
  const auto nearest = [](const Detection& d, const std::vector<Detection>& in) {
    const Detection* best = nullptr;
    for (const auto& e : in)
      if (!best || translationDistance(d.T_cam_obj, e.T_cam_obj) <
                       translationDistance(d.T_cam_obj, best->T_cam_obj))
        best = &e;
    return best;
  };
  for (const std::vector<Detection>* pair : {&ref.detections, &std::as_const(r).detections}) {
    const auto& other = pair == &ref.detections ? r.detections : ref.detections;
    for (const auto& d : *pair) {
      const Detection* e = nearest(d, other);
      if (!e || translationDistance(d.T_cam_obj, e->T_cam_obj) > 5.0) continue;
      const double mm = translationDistance(d.T_cam_obj, e->T_cam_obj);
      const double deg = rad2deg(rotationDistance(d.T_cam_obj, e->T_cam_obj));
      if (pair == &r.detections) ++matched;
      max_mm = std::max(max_mm, mm);
      max_deg = std::max(max_deg, deg);
      within += mm <= 0.1 && deg <= 0.1;
    }
  }
  state.counters["detections"] = static_cast<double>(r.detections.size());
  state.counters["organized_detections"] = static_cast<double>(ref.detections.size());
  state.counters["matched"] = matched;
  state.counters["max_mm"] = max_mm;
  state.counters["max_deg"] = max_deg;
  state.counters["same_parts"] =
      within == static_cast<int>(ref.detections.size() + r.detections.size()) ? 1 : 0;
  state.counters["load_ms"] = load_ms;
  state.counters["points"] = static_cast<double>(flat.size());
  std::filesystem::remove_all(dir);
}

/// localizeCase in a task arena of `threads` threads, inside the run's pool: the scaling figures
/// (how much faster 2 threads are than 1). With --benchmark_enable_random_interleaving the
/// repetitions of each arena size alternate in random order, so the host's drift in speed falls
/// on every size alike, which separate runs at --threads=1 and 2 do not give.
void scalingCase(benchmark::State& state, const Case& c, int threads) {
  tbb::task_arena arena(threads);
  LocalizeResult r;
  for (auto _ : state) {
    arena.execute([&] { r = localize(c.scene, *c.model, c.config); });
    benchmark::DoNotOptimize(r);
  }
  state.counters["threads"] = threads;
  state.counters["detections"] = static_cast<double>(r.detections.size());
}

constexpr int kSuiteScenes = 20;

/// The synthetic suites: 20 bins of 5-12 brackets (drop seeds first_seed ..
/// first_seed + 19) at 1920x1200 / downscale, localized one after another. Counters: recall
/// over the parts at least half visible (an accepted detection within 1 mm and 1 deg),
/// accepted detections more than 1 mm or 1 deg from every part, those more than 5 mm or 5 deg
/// from every part (wrong picks), the median error of the correct ones, and time per scene.
void suiteCase(benchmark::State& state, bool reference, int first_seed, int downscale,
               const SensorModel& sensor) {
  const Case proto = binModel(reference);
  const Mesh mesh = loadMesh(data("bracket.stl"));
  int visible = 0, found = 0, wrong = 0, accepted = 0, far_off = 0;
  std::vector<double> mm, deg;
  double wall_ms = 0;
  for (auto _ : state) {
    visible = found = wrong = accepted = far_off = 0;
    wall_ms = 0;
    mm.clear();
    deg.clear();
    for (int i = 0; i < kSuiteScenes; ++i) {
      // One scene in memory at a time (20 full frames would be 0.7 GB); only localize() is timed.
      SynthConfig sc;
      sc.count = 5 + i % 8;
      sc.seed = static_cast<std::uint32_t>(first_seed + i);
      sc.downscale = downscale;
      sc.sensor = sensor;
      const SynthScene scene = synthesizeScene(mesh, sc);
      const auto t0 = std::chrono::steady_clock::now();
      const LocalizeResult r = localize(scene.cloud, *proto.model, proto.config);
      wall_ms +=
          std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
      std::vector<bool> hit(scene.instances.size(), false);
      for (const auto& d : r.detections) {
        ++accepted;
        bool right = false;
        for (std::size_t k = 0; k < scene.instances.size(); ++k) {
          const auto [t, rot] =
              poseError(proto.model->symmetry, d.T_cam_obj, scene.instances[k].T_cam_obj);
          if (t <= 1.0 && rot <= deg2rad(1.0)) {
            right = true;
            if (!hit[k]) {
              mm.push_back(t);
              deg.push_back(rad2deg(rot));
            }
            hit[k] = true;
          }
        }
        wrong += !right;
        // Far off: more than 5 mm or 5 deg from every part (a wrong pick, not an imprecise one).
        bool near_any = false;
        for (std::size_t k = 0; k < scene.instances.size(); ++k) {
          const auto [t, rot] =
              poseError(proto.model->symmetry, d.T_cam_obj, scene.instances[k].T_cam_obj);
          near_any = near_any || (t <= 5.0 && rot <= deg2rad(5.0));
        }
        far_off += !near_any;
      }
      for (std::size_t k = 0; k < scene.instances.size(); ++k) {
        if (scene.instances[k].visible_fraction < 0.5) continue;
        ++visible;
        found += hit[k];
      }
    }
  }
  const auto median = [](std::vector<double> v) {
    if (v.empty()) return 0.0;
    std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2), v.end());
    return v[v.size() / 2];
  };
  state.counters["parts_half_visible"] = visible;
  state.counters["found"] = found;
  state.counters["recall"] = visible > 0 ? static_cast<double>(found) / visible : 0.0;
  state.counters["accepted"] = accepted;
  state.counters["off_1mm_1deg"] = wrong;
  state.counters["off_5mm_5deg"] = far_off;
  state.counters["median_mm"] = median(mm);
  state.counters["median_deg"] = median(deg);
  state.counters["ms_per_scene"] = wall_ms / kSuiteScenes;
}
/// The part library's suites: for each part of tests/data/parts, `scenes` bins of 5-12 parts
/// (drop seeds first_seed ..) at 1920x1200 / downscale, localized with the camera profile
/// (config/bin_mm.yaml) and the part's own profile as binpick part derives it. The counters of
/// suiteCase, with every error modulo the part's symmetry, plus the profile's and the model's
/// preparation times.
void partSuiteCase(benchmark::State& state, const std::string& part, int first_seed,
                   int downscale, int scenes, const SensorModel& sensor) {
  const Mesh mesh = loadMesh(data("parts/" + part + ".stl"));
  LocalizeConfig config = loadAppConfig(data("../../config/bin_bracket.yaml")).localize;
  const auto p0 = std::chrono::steady_clock::now();
  const PartProfile profile = makePartProfile(mesh, "mm", config);
  const auto p1 = std::chrono::steady_clock::now();
  const Model model = loadModel(data("parts/" + part + ".stl"), Units::Millimetres, config);
  const auto p2 = std::chrono::steady_clock::now();
  int visible = 0, found = 0, wrong = 0, accepted = 0, far_off = 0;
  std::vector<double> ms;
  for (auto _ : state) {
    for (int i = 0; i < scenes; ++i) {
      SynthConfig sc;
      sc.count = 5 + i % 8;
      sc.seed = static_cast<std::uint32_t>(first_seed + i);
      sc.downscale = downscale;
      sc.sensor = sensor;
      const SynthScene scene = synthesizeScene(mesh, sc);
      const auto t0 = std::chrono::steady_clock::now();
      const LocalizeResult r = localize(scene.cloud, model, config);
      ms.push_back(
          std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
      std::vector<bool> hit(scene.instances.size(), false);
      for (const auto& d : r.detections) {
        ++accepted;
        bool right = false, near_any = false;
        for (std::size_t k = 0; k < scene.instances.size(); ++k) {
          const auto [t, rot] = poseError(model.symmetry, d.T_cam_obj, scene.instances[k].T_cam_obj);
          if (t <= 1.0 && rot <= deg2rad(1.0)) right = hit[k] = true;
          near_any = near_any || (t <= 5.0 && rot <= deg2rad(5.0));
        }
        wrong += !right;
        far_off += !near_any;
      }
      for (std::size_t k = 0; k < scene.instances.size(); ++k) {
        if (scene.instances[k].visible_fraction < 0.5) continue;
        ++visible;
        found += hit[k];
      }
    }
  }
  std::nth_element(ms.begin(), ms.begin() + static_cast<std::ptrdiff_t>(ms.size() / 2), ms.end());
  state.SetLabel(profile.symmetry.group.name());
  state.counters["parts_half_visible"] = visible;
  state.counters["found"] = found;
  state.counters["recall"] = visible > 0 ? static_cast<double>(found) / visible : 0.0;
  state.counters["accepted"] = accepted;
  state.counters["off_1mm_1deg"] = wrong;
  state.counters["off_5mm_5deg"] = far_off;
  state.counters["median_ms_per_scene"] = ms.empty() ? 0 : ms[ms.size() / 2];
  state.counters["profile_ms"] = std::chrono::duration<double, std::milli>(p1 - p0).count();
  state.counters["prepare_ms"] = std::chrono::duration<double, std::milli>(p2 - p1).count();
}
/// The structured-light sensor model at its defaults (sim/sensor_model.hpp).
SensorModel structuredLight() {
  SensorModel s;
  s.kind = "structured_light";
  return s;
}

/// The structured-light model's base, the counterpart of the ideal sensor: the grazing dropout
/// by the larger of the camera's and the projector's incidence and the depth noise, every other
/// effect neutral; with `effect` ("shadows", "mixed", "specular", "multipath", "quantization")
/// also at its default.
SensorModel structuredLightBasePlus(const std::string& effect) {
  SensorModel s = structuredLight();
  const SensorModel d = s;
  s.shadows = false;
  s.mixed_pixel_fraction = 0;
  s.specular_lobe_matte_deg = s.specular_lobe_machined_deg = s.specular_lobe_polished_deg = 0;
  s.multipath_bias_mm = s.multipath_spurious_fraction = 0;
  s.quantization_mm = 0;
  if (effect == "shadows") s.shadows = d.shadows;
  if (effect == "mixed") s.mixed_pixel_fraction = d.mixed_pixel_fraction;
  if (effect == "specular") {
    s.specular_lobe_matte_deg = d.specular_lobe_matte_deg;
    s.specular_lobe_machined_deg = d.specular_lobe_machined_deg;
    s.specular_lobe_polished_deg = d.specular_lobe_polished_deg;
  }
  if (effect == "multipath") {
    s.multipath_bias_mm = d.multipath_bias_mm;
    s.multipath_spurious_fraction = d.multipath_spurious_fraction;
  }
  if (effect == "quantization") s.quantization_mm = d.quantization_mm;
  return s;
}

/// The model preparation of `binpick locate` and the cell for a mesh (camera profile
/// config/bin_mm.yaml under the profile binpick part derives): cold, without a cache file
/// (sampling, symmetry, PPF table, and writing the cache), or read from the cache. The cache
/// goes to a temporary folder.
void prepareModelCase(benchmark::State& state, const std::string& mesh_file, bool cached) {
  LocalizeConfig config = loadAppConfig(data("../../config/bin_mm.yaml")).localize;
  makePartProfile(loadMesh(mesh_file), "mm", config);
  const auto dir = std::filesystem::temp_directory_path() /
                   ("binpick_bench_model_cache_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const std::string cache =
      (dir / (std::filesystem::path(mesh_file).stem().string() + ".model-cache")).string();
  std::filesystem::remove(cache);
  if (cached) loadModelCached(mesh_file, Units::Millimetres, config, cache);
  std::size_t points = 0, entries = 0;
  for (auto _ : state) {
    if (!cached) {
      state.PauseTiming();
      std::filesystem::remove(cache);
      state.ResumeTiming();
    }
    const Model m = loadModelCached(mesh_file, Units::Millimetres, config, cache);
    points = m.points->size();
    entries = m.ppf->entries.size();
    benchmark::DoNotOptimize(m.ppf.get());
  }
  state.counters["model_points"] = static_cast<double>(points);
  state.counters["ppf_entries"] = static_cast<double>(entries);
  state.counters["cache_MB"] = static_cast<double>(std::filesystem::file_size(cache)) / 1e6;
  std::filesystem::remove_all(dir);
}
}  // namespace

int main(int argc, char** argv) {
  keepFreedMemory();  // as binpick's own main: frames reuse memory (binpick/memory.hpp)
  // --threads=N: the TBB pool's size for the whole run (default: one per core), for the
  // scaling figures of bench/RESULTS.md.
  std::size_t threads = tbb::info::default_concurrency();
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a.rfind("--threads=", 0) == 0) {
      threads = static_cast<std::size_t>(std::max(1, std::stoi(a.substr(10))));
      for (int j = i; j + 1 < argc; ++j) argv[j] = argv[j + 1];
      --argc;
      break;
    }
  }
  const tbb::global_control pool(tbb::global_control::max_allowed_parallelism, threads);
  benchmark::Initialize(&argc, argv);
  benchmark::AddCustomContext("tbb_threads", std::to_string(threads));
  std::map<std::string, Case> cases;
  cases.emplace("milk", makeMilk(false));
  cases.emplace("milk_reference", makeMilk(true));
  cases.emplace("bin12_480x300", makeBin(false, 4));
  cases.emplace("bin12_960x600", makeBin(false, 2));
  cases.emplace("bin12_1920x1200", makeBin(false, 1));
  cases.emplace("bin12_1920x1200_reference", makeBin(true, 1));
  for (const auto& [name, c] : cases) {
    const Case* pc = &c;
    benchmark::RegisterBenchmark(("localize/" + name).c_str(),
                                 [pc](benchmark::State& s) { localizeCase(s, *pc); })
        ->Unit(benchmark::kMillisecond)
        ->Iterations(name.find("1920") != std::string::npos ? 1 : 3);
    benchmark::RegisterBenchmark(("prepare_model/" + name).c_str(),
                                 [pc](benchmark::State& s) {
                                   for (auto _ : s)
                                     benchmark::DoNotOptimize(prepareModel(
                                         pc->model->points, pc->model->normals, pc->config, "m"));
                                 })
        ->Unit(benchmark::kMillisecond)
        ->Iterations(1);
  }
  // scaling/: 1 thread and the pool's size on the same frames (run them interleaved, above).
  if (threads >= 2)
    for (const char* name : {"milk", "bin12_480x300", "bin12_960x600", "bin12_1920x1200"})
      for (const int t : {1, static_cast<int>(threads)}) {
        const Case* pc = &cases.at(name);
        benchmark::RegisterBenchmark(
            ("scaling/" + std::string(name) + "/threads:" + std::to_string(t)).c_str(),
            [pc, t](benchmark::State& s) { scalingCase(s, *pc, t); })
            ->Unit(benchmark::kMillisecond)
            ->Iterations(std::string(name).find("1920") != std::string::npos ? 1 : 2);
      }
  // The two preprocessing stages that search the camera's grid, against their k-d tree path on
  // the same points (the same results: tests OutlierRemoval.GridWindowsGiveTheTreeDistancesExactly
  // and Clustering.PixelWindowsGiveTheTreeClustersExactly).
  for (const char* name : {"milk", "bin12_1920x1200"}) {
    const Case& c = cases.at(name);
    const CloudConstPtr sampled = subsampleGrid(c.scene, c.config.subsample);
    const CloudPtr grid = cropBox(*sampled, c.config.crop_box, true);
    const CloudPtr points = cropBox(*sampled, c.config.crop_box);
    const auto K = estimateIntrinsics(*sampled);
    const CloudPtr rest = removePlanes(*removeOutliers(*grid, c.config.outliers,
                                                       c.config.mixed_pixels.max_incidence_deg),
                                       c.config.plane)
                              .cloud;
    const OutlierConfig outliers = c.config.outliers;
    const double grazing = c.config.mixed_pixels.max_incidence_deg;
    const ClusterConfig clusters = c.config.clusters;
    const auto stage = [](const std::string& n, auto f) {
      benchmark::RegisterBenchmark(n.c_str(),
                                   [f](benchmark::State& s) {
                                     for (auto _ : s) benchmark::DoNotOptimize(f());
                                   })
          ->Unit(benchmark::kMillisecond)
          ->Iterations(5);
    };
    const std::string n = name;
    stage("stage/outliers_grid/" + n,
          [grid, outliers, grazing] { return removeOutliers(*grid, outliers, grazing); });
    stage("stage/outliers_tree/" + n,
          [points, outliers, grazing] { return removeOutliers(*points, outliers, grazing); });
    stage("stage/clusters_grid/" + n,
          [rest, clusters, K] { return clusterEuclidean(*rest, clusters, K); });
    stage("stage/clusters_tree/" + n,
          [rest, clusters] { return clusterEuclidean(*rest, clusters); });
  }
  for (const char* kind : {"organized", "unorganized_ply", "unorganized_pcd"})
    benchmark::RegisterBenchmark(("export/bin8_960x600_" + std::string(kind)).c_str(),
                                 [kind](benchmark::State& s) { exportCase(s, kind); })
        ->Unit(benchmark::kMillisecond)
        ->Iterations(5);
  const Mesh mesh = loadMesh(data("bracket.stl"));
  benchmark::RegisterBenchmark("synth/bin12_1920x1200",
                               [&mesh](benchmark::State& s) {
                                 SynthConfig sc;
                                 sc.count = 12;
                                 for (auto _ : s)
                                   benchmark::DoNotOptimize(synthesizeScene(mesh, sc));
                               })
      ->Unit(benchmark::kMillisecond)
      ->Iterations(3);
  struct Suite {
    std::string name;
    bool reference;
    int first_seed;
    int downscale;
    SensorModel sensor{};
  };
  // 101-120: the suite the profile is tuned on; 201-220 and 301-320 (the third, also at full
  // resolution): further seeds that tuning has looked at, so not held out; 401-420 (the fourth):
  // held out from every tuning, the check that the profile holds beyond the scenes it was
  // tuned on.
  std::vector<Suite> suites = {Suite{"suite/bin_960x600_20_scenes", false, 101, 2},
                             Suite{"suite/bin_960x600_20_scenes_reference", true, 101, 2},
                             Suite{"suite/bin_960x600_20_heldout_scenes", false, 201, 2},
                             Suite{"suite/bin_960x600_20_third_scenes", false, 301, 2},
                             Suite{"suite/bin_1920x1200_20_third_scenes", false, 301, 1},
                             Suite{"suite/bin_960x600_20_fourth_scenes", false, 401, 2},
                             Suite{"suite/bin_1920x1200_20_fourth_scenes", false, 401, 1},
                             // the coarse image of the cell's synthetic profiles and the soak
                             Suite{"suite/bin_480x300_20_scenes", false, 101, 4},
                             Suite{"suite/bin_480x300_20_fourth_scenes", false, 401, 4}};
  // The tuned suite seen by the structured-light sensor model (sim/sensor_model.hpp): at its
  // defaults, its base (grazing by either incidence and the noise), and the base plus each
  // other effect alone.
  suites.push_back(
      {"suite/bin_960x600_20_scenes_structured_light", false, 101, 2, structuredLight()});
  for (const auto& [name, seed] : {std::pair<const char*, int>{"heldout", 201}, {"third", 301},
                                   {"fourth", 401}})
    suites.push_back({std::string("suite/bin_960x600_20_") + name + "_scenes_structured_light",
                      false, seed, 2, structuredLight()});
  suites.push_back({"suite/bin_1920x1200_20_fourth_scenes_structured_light", false, 401, 1,
                    structuredLight()});
  suites.push_back({"suite/bin_960x600_20_scenes_structured_light_base", false, 101, 2,
                    structuredLightBasePlus("")});
  for (const char* effect : {"shadows", "mixed", "specular", "multipath", "quantization"})
    suites.push_back(
        {std::string("suite/bin_960x600_20_scenes_structured_light_base_plus_") + effect, false,
         101, 2, structuredLightBasePlus(effect)});
  for (const Suite& suite : suites)
    benchmark::RegisterBenchmark(suite.name.c_str(),
                                 [suite](benchmark::State& s) {
                                   suiteCase(s, suite.reference, suite.first_seed, suite.downscale,
                                             suite.sensor);
                                 })
        ->Unit(benchmark::kMillisecond)
        ->Iterations(1);
  // parts/: the library (tests/data/parts/parts.yaml), 20 bins at 960x600 and 10 at full
  // resolution per part, seeds 501 on (no tuning has looked at them); and the 960x600 bins seen
  // by the structured-light sensor model at its defaults.
  for (const auto& p : YAML::LoadFile(data("parts/parts.yaml"))["parts"]) {
    const std::string part = p["name"].as<std::string>();
    for (const auto& [size, downscale, scenes, sensor] :
         {std::tuple<const char*, int, int, SensorModel>{"960x600", 2, 20, SensorModel{}},
          {"1920x1200", 1, 10, SensorModel{}},
          {"960x600_structured_light", 2, 20, structuredLight()},
          {"1920x1200_structured_light", 1, 10, structuredLight()}})
      benchmark::RegisterBenchmark(
          ("parts/" + part + "/" + size).c_str(),
          [part, downscale = downscale, scenes = scenes, sensor = sensor](benchmark::State& s) {
            partSuiteCase(s, part, 501, downscale, scenes, sensor);
          })
          ->Unit(benchmark::kMillisecond)
          ->Iterations(1);
  }
  // prepare_model_cold/ and prepare_model_cached/: the model preparation of locate and the
  // cell for the bracket and three library parts, without and with the cache (app/model_cache).
  for (const auto& [part, file] : {std::pair<std::string, std::string>{"bracket", "bracket.stl"},
                                   {"ring", "parts/ring.stl"},
                                   {"gear", "parts/gear.stl"},
                                   {"cover", "parts/cover.stl"}})
    for (const bool cached : {false, true})
      benchmark::RegisterBenchmark(
          ((cached ? "prepare_model_cached/" : "prepare_model_cold/") + part).c_str(),
          [f = data(file), cached](benchmark::State& s) { prepareModelCase(s, f, cached); })
          ->Unit(benchmark::kMillisecond)
          ->Iterations(cached ? 10 : 2);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
