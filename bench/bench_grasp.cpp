// Grasp planning (stages/grasp.hpp).
// - plan/12x8: one frame, 12 boxes (60 x 40 x 20 mm) dropped into the synthetic bin at 960x600,
//   every part detected where it lies, 8 grasps a part (6 cup grasps generated from the mesh, one
//   per face, and 2 jaw grasps), two grippers; planGrasps on the oneTBB arena of 2 threads.
//   Counters: candidates, feasible ones, the parts with a grasp. mesh_body:1, the cup's body
//   the boxes of a mesh (a block and an arm beside it, boxesFromMesh) instead of a cylinder.
// - library/PART/truth and library/PART/localized: the part library's grasp suites, described at
//   librarySuite below.
#include <benchmark/benchmark.h>
#include <tbb/global_control.h>
#include <tbb/task_arena.h>
#include <yaml-cpp/yaml.h>

#include "app/app_config.hpp"
#include "app/model_io.hpp"
#include "app/part_profile_io.hpp"
#include "core/memory.hpp"
#include "cloud/mesh.hpp"
#include "sim/synth.hpp"
#include "stages/grasp.hpp"
#include "stages/localize.hpp"
#include "stages/model.hpp"
#include "support/box_mesh.hpp"

namespace {

using namespace binpick;

using binpick::testing::box;

void BM_PlanGrasps12x8(benchmark::State& state) {
  const Mesh part = box(60, 40, 20);
  SynthConfig cfg;
  cfg.count = 12;
  cfg.seed = 3;
  cfg.downscale = 2;
  const SynthScene scene = synthesizeScene(part, cfg);
  std::vector<Detection> dets;
  for (const SynthInstance& in : scene.instances) {
    Detection d;
    d.T_cam_obj = in.T_cam_obj;
    d.score = 0.5 + 0.5 * in.visible_fraction;
    dets.push_back(d);
  }
  Model model;
  model.points = sampleSurface(part, 30000).points;
  model.nearest = PointIndex(model.points, 2.0);
  GraspPlanConfig plan;
  GripperConfig cup;
  cup.name = "cup";
  cup.cup_diameter_mm = 16;
  cup.cup_height_mm = 60;
  cup.body = {ToolSolid{}};
  cup.body[0].radius_mm = 25;
  cup.body[0].z_min_mm = -300;
  cup.body[0].z_max_mm = -60;
  if (state.range(0) == 1) {
    // the body as the boxes of a mesh (boxesFromMesh, 2 mm cells): a 50 x 50 mm block from 300
    // to 60 mm behind the TCP, and an arm 80 mm along x, 20 mm wide, 30 mm deep beside it
    Mesh body;
    for (const auto& [m, at] : {std::pair{box(50, 50, 240), Eigen::Vector3f(0, 0, -180)},
                                std::pair{box(80, 20, 30), Eigen::Vector3f(65, 0, -75)}}) {
      const auto base = static_cast<int>(body.vertices.size());
      for (const auto& v : m.vertices) body.vertices.push_back(v + at);
      for (const auto& t : m.triangles)
        body.triangles.push_back(t + Eigen::Vector3i::Constant(base));
    }
    cup.body = boxesFromMesh(body, 2.0);
    state.counters["body_boxes"] = static_cast<double>(cup.body.size());
  }
  GripperConfig jaw;
  jaw.name = "jaw";
  jaw.kind = "jaw";
  plan.grippers = {cup, jaw};
  std::vector<GraspConfig> grasps = cupGrasps(part, cup, 6);
  for (const Eigen::Vector3d& closing : {Eigen::Vector3d(1, 0, 0), Eigen::Vector3d(0, 1, 0)}) {
    GraspConfig g;
    g.gripper = "jaw";
    g.approach = {0, 0, -1};
    g.closing = closing;
    g.width_mm = closing.x() > 0 ? 60 : 40;
    g.priority = 0.5;
    grasps.push_back(g);
  }
  GraspWorld w;
  w.cloud = scene.cloud;
  w.intrinsics = scene.intrinsics;
  w.T_rob_cam =
      Eigen::Translation3d(800, 0, 600) * Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX());
  w.R_rob_ref = w.T_rob_cam.linear();
  tbb::task_arena arena(2);
  GraspPlan result;
  for (auto _ : state) {
    arena.execute([&] { result = planGrasps(dets, model, grasps, plan, w, 1.0); });
    benchmark::DoNotOptimize(result);
  }
  std::size_t feasible = 0;
  std::vector<bool> parts(dets.size(), false);
  for (const GraspCandidate& c : result.candidates)
    if (c.feasible()) {
      ++feasible;
      parts[static_cast<std::size_t>(c.detection)] = true;
    }
  state.counters["grasps"] = static_cast<double>(grasps.size());
  state.counters["candidates"] = static_cast<double>(result.candidates.size());
  state.counters["feasible"] = static_cast<double>(feasible);
  state.counters["parts_with_grasp"] =
      static_cast<double>(std::count(parts.begin(), parts.end(), true));
}
BENCHMARK(BM_PlanGrasps12x8)
    ->Name("plan/12x8")
    ->ArgName("mesh_body")
    ->Arg(0)
    ->Arg(1)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MinTime(2.0);

std::string data(const std::string& f) { return std::string(BINPICK_TEST_DATA_DIR) + "/" + f; }

/// Whether some grasp of `grasps` takes the part at T_cam_obj in the truth: an equivalent of the
/// grasp under the part's symmetry, or a turn of a free-turn cup, within the approach tilt
/// limit, whose tool swept along the approach holds none of `others` (the other parts'
/// surfaces, camera frame) and stays inside the bin (toolCollision, no clearance).
bool pickableInTruth(const Eigen::Isometry3d& T_cam_obj, const std::vector<GraspConfig>& grasps,
                     const GripperConfig& tool, const std::vector<Eigen::Isometry3d>& equivalents,
                     const GraspPlanConfig& plan, const GraspWorld& w,
                     const std::vector<Eigen::Vector3d>& others, const BinModel& bin) {
  for (const GraspConfig& g : grasps) {
    const int turns = g.free_turn ? plan.turn_steps : 1;
    for (const Eigen::Isometry3d& E : equivalents)
      for (int t = 0; t < turns; ++t) {
        const Eigen::Isometry3d T_cam_tcp =
            T_cam_obj * E * graspFrame(g) * Eigen::AngleAxisd(2 * M_PI * t / turns, Eigen::Vector3d::UnitZ());
        const double down = -(w.T_rob_cam.linear() * T_cam_tcp.linear())(2, 2);
        if (std::acos(std::clamp(down, -1.0, 1.0)) > plan.max_tilt_deg * M_PI / 180) continue;
        if (toolCollision(tool, g, T_cam_tcp, w.approach_mm, others, bin).empty()) return true;
      }
  }
  return false;
}

/// The part library's grasp suites (tests/data/parts/parts.yaml): per part, 12 bins of 5-12
/// parts (seeds 701 on) at 960x600 seen by the structured-light sensor model, the vacuum tool
/// sized from the part (cupSizedFor) with the cup grasps generated for it (cupGrasps, at most
/// 8), the bin taught from its empty capture (teachBin), the planner at its defaults. A part is
/// pickable when some grasp takes it in the truth (pickableInTruth: its face free, the tool clear
/// of the other parts and the walls, the approach within the tilt limit).
/// - truth: every part given to the planner where it lies (the planner's own share: the
///   scene's points, the clearance, the sensor's artefacts). Counters: pickable, planned (a
///   feasible grasp), pickable_planned, grasp_recall = pickable_planned / pickable, and
///   colliding: planned grasps (each part's best) whose tool hits a part or the bin in the truth.
/// - localized: the detections of localize() (the cell's case). Counters: detections, planned,
///   colliding as above (against every true part but the one the detection is of), at_no_part
///   (a planned grasp of a detection 5 mm / 5 deg from every part), chosen_colliding (the pick
///   of each frame), and the pickable parts that got a planned grasp.
void librarySuite(benchmark::State& state, const std::string& part, bool localized) {
  const Mesh mesh = loadMesh(data("parts/" + part + ".stl"));
  LocalizeConfig config = loadAppConfig(data("../../config/bin_bracket.yaml")).localize;
  makePartProfile(mesh, "mm", config);
  const Model model = loadModel(data("parts/" + part + ".stl"), Units::Millimetres, config);
  const GripperConfig tool = cupSizedFor(mesh);
  const std::vector<GraspConfig> grasps = cupGrasps(mesh, tool, 8);
  GraspPlanConfig plan;
  plan.grippers = {tool};
  const std::vector<Eigen::Isometry3d> equivalents =
      model.symmetry.trivial() ? std::vector<Eigen::Isometry3d>{Eigen::Isometry3d::Identity()}
                               : model.symmetry.elements(plan.turn_steps);
  std::vector<Eigen::Vector3d> surface;
  const SurfaceSample sample = sampleSurface(mesh, 2000, 7);  // alive while its points are read
  for (const Point& p : sample.points->points) surface.emplace_back(p.x, p.y, p.z);
  SynthConfig sc;
  sc.downscale = 2;
  sc.sensor.kind = "structured_light";
  GraspWorld w;
  w.T_rob_cam =
      Eigen::Translation3d(800, 0, 600) * Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX());
  w.R_rob_ref = w.T_rob_cam.linear();
  w.approach_mm = 100;
  const SynthScene empty = renderEmptyBin(sc);
  w.bin = teachBin(*empty.cloud);
  const BinModel truth_bin = truthBin(sc.bin, empty.T_cam_world);
  int pickable = 0, planned = 0, pickable_planned = 0, colliding = 0, at_no_part = 0,
      chosen_colliding = 0, detections = 0;
  double plan_ms = 0;
  tbb::task_arena arena(2);
  for (auto _ : state) {
    for (int i = 0; i < 12; ++i) {
      sc.count = 5 + i % 8;
      sc.seed = static_cast<std::uint64_t>(701 + i);
      const SynthScene scene = synthesizeScene(mesh, sc);
      w.cloud = scene.cloud;
      w.intrinsics = scene.intrinsics;
      const std::size_t n = scene.instances.size();
      // each part's surface, and the other parts' as the obstacles of one
      std::vector<std::vector<Eigen::Vector3d>> posed(n);
      for (std::size_t k = 0; k < n; ++k)
        for (const Eigen::Vector3d& p : surface) posed[k].push_back(scene.instances[k].T_cam_obj * p);
      const auto othersThan = [&](std::size_t skip) {
        std::vector<Eigen::Vector3d> o;
        for (std::size_t k = 0; k < n; ++k)
          if (k != skip) o.insert(o.end(), posed[k].begin(), posed[k].end());
        return o;
      };
      std::vector<bool> can(n);
      for (std::size_t k = 0; k < n; ++k) {
        can[k] = pickableInTruth(scene.instances[k].T_cam_obj, grasps, tool, equivalents, plan, w,
                                 othersThan(k), truth_bin);
        pickable += can[k];
      }
      std::vector<Detection> dets;
      if (localized) {
        dets = localize(scene.cloud, model, config).detections;
      } else {
        for (const SynthInstance& in : scene.instances) {
          Detection d;
          d.T_cam_obj = in.T_cam_obj;
          d.score = 0.5 + 0.5 * in.visible_fraction;
          dets.push_back(d);
        }
      }
      detections += static_cast<int>(dets.size());
      // which true part each detection is (-1: none within 5 mm / 5 deg)
      std::vector<int> of(dets.size(), -1);
      for (std::size_t j = 0; j < dets.size(); ++j)
        for (std::size_t k = 0; k < n; ++k) {
          const auto [t, r] = poseError(model, dets[j].T_cam_obj, scene.instances[k].T_cam_obj);
          if (t <= 5.0 && r <= 5.0 * M_PI / 180) of[j] = static_cast<int>(k);
        }
      const auto t0 = std::chrono::steady_clock::now();
      GraspPlan result;
      arena.execute([&] { result = planGrasps(dets, model, grasps, plan, w, config.verify.inlier_mm); });
      plan_ms += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
      std::vector<bool> done(dets.size(), false);
      for (std::size_t c = 0; c < result.candidates.size(); ++c) {
        const GraspCandidate& cand = result.candidates[c];
        const auto j = static_cast<std::size_t>(cand.detection);
        if (!cand.feasible() || done[j]) continue;  // the best feasible grasp of each detection
        done[j] = true;
        ++planned;
        if (of[j] < 0) {
          ++at_no_part;
          continue;
        }
        const auto k = static_cast<std::size_t>(of[j]);
        pickable_planned += can[k];
        const bool hits = !toolCollision(tool, grasps[static_cast<std::size_t>(cand.grasp)],
                                         cand.T_cam_tcp, w.approach_mm, othersThan(k), truth_bin)
                               .empty();
        colliding += hits;
        if (c == 0) chosen_colliding += hits;
      }
    }
  }
  state.SetLabel(model.symmetry.trivial() ? "no symmetry" : model.symmetry.name());
  state.counters["grasps"] = static_cast<double>(grasps.size());
  state.counters["pickable"] = pickable;
  state.counters["detections"] = detections;
  state.counters["planned"] = planned;
  state.counters["pickable_planned"] = pickable_planned;
  state.counters["grasp_recall"] = pickable > 0 ? static_cast<double>(pickable_planned) / pickable : 0;
  state.counters["colliding"] = colliding;
  state.counters["chosen_colliding"] = chosen_colliding;
  state.counters["at_no_part"] = at_no_part;
  state.counters["plan_ms_per_frame"] = plan_ms / 12;
}

}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  keepFreedMemory();  // as binpick's own main: frames reuse memory (core/memory.hpp)
  for (const auto& p : YAML::LoadFile(data("parts/parts.yaml"))["parts"]) {
    const std::string part = p["name"].as<std::string>();
    for (const bool localized : {false, true})
      benchmark::RegisterBenchmark(
          ("library/" + part + (localized ? "/localized" : "/truth")).c_str(),
          [part, localized](benchmark::State& s) { librarySuite(s, part, localized); })
          ->Unit(benchmark::kMillisecond)
          ->Iterations(1);
  }
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
