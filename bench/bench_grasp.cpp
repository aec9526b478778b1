// Grasp planning for one frame (stages/grasp.hpp): 12 boxes (60 x 40 x 20 mm) dropped into the
// synthetic bin at 960x600, every part detected where it lies, 8 grasps a part (6 cup grasps
// generated from the mesh, one per face, and 2 jaw grasps), two grippers; planGrasps on the
// oneTBB arena of 2 threads. Counters: candidates, feasible ones, the parts with a grasp.
#include <benchmark/benchmark.h>
#include <tbb/global_control.h>
#include <tbb/task_arena.h>

#include "cloud/mesh.hpp"
#include "sim/synth.hpp"
#include "stages/grasp.hpp"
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
BENCHMARK(BM_PlanGrasps12x8)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(2.0);

}  // namespace

BENCHMARK_MAIN();
