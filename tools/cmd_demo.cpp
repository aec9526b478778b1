#include "commands.hpp"

#include "app/app_config.hpp"
#include "app/cell_rig.hpp"
#include "app/model_io.hpp"
#include "app/picture.hpp"
#include "sim/synth.hpp"
#include "cloud/mesh.hpp"
#include "stages/grasp.hpp"

#include <spdlog/sinks/stdout_sinks.h>
#include <spdlog/spdlog.h>

#include <nlohmann/json.hpp>

#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <mutex>

namespace binpick::cli {

namespace {
/// Compares the detections written by runLocate with the truth of a synthetic scene.
void compareWithTruth(const std::string& json_path, const std::string& truth_path,
                      const SymmetryGroup& symmetry) {
  const SynthScene truth = readTruthJson(truth_path);
  std::ifstream in(json_path);
  const auto j = nlohmann::json::parse(in);
  std::cout << "against the truth (" << truth.instances.size() << " parts):\n";
  for (const auto& d : j.at("detections")) {
    Eigen::Isometry3d T;
    for (int i = 0; i < 16; ++i) T.matrix()(i / 4, i % 4) = d.at("T_cam_obj").at(static_cast<std::size_t>(i));
    double best_t = INFINITY, best_r = 0;
    std::size_t best = 0;
    for (std::size_t k = 0; k < truth.instances.size(); ++k) {
      const auto [t, r] = poseError(symmetry, T, truth.instances[k].T_cam_obj);
      if (t < best_t) { best_t = t; best_r = r; best = k; }
    }
    std::printf("  #%d -> part %zu: %.3f mm, %.3f deg\n", d.at("rank").get<int>(), best, best_t,
                best_r * 180.0 / 3.14159265358979323846);
  }
}
struct CellDemoArgs {
  int parts = 12;
  int downscale = 3;
  int seed = 1;
  int picks_per_scan = 3;
  double fail_rate = 0.05;
  double max_seconds = 170;
  std::string png_dir;
  bool skip_cell = false, skip_scenes = false;
  bool grasps = true;
};

/// The whole simulated cell: a synthetic bin, the simulated robot, the flow graph, until the
/// bin is empty (or nothing more can be picked).
int runCellDemo(const CellDemoArgs& a) {
  AppConfig cfg = loadAppConfig(configPath("cell_sim.yaml"));
  cfg.camera.synthetic.parts = a.parts;
  cfg.camera.synthetic.downscale = a.downscale;
  cfg.camera.synthetic.seed = a.seed;
  cfg.cell.picks_per_scan = a.picks_per_scan;
  cfg.robot.sim.fail_rate = a.fail_rate;
  cfg.service.log_cycles = false;
  cfg.part.cache_enabled = false;  // the installed profiles' folder is shared: no cache there
  std::string tool = "the pick is the part's frame (no grasp planning)";
  if (a.grasps) {  // cup grasps on the part's flat faces, checked against the bin and the scene
    const Mesh mesh = loadMesh(cfg.part.model, toMillimetres(parseUnits(cfg.part.units)));
    const GripperConfig cup = cupSizedFor(mesh);
    cfg.grasp.grippers = {cup};
    cfg.part.grasps = cupGrasps(mesh, cup, 8);
    char line[160];
    std::snprintf(line, sizeof line, "a %.0f mm cup on a %.0f mm extension, %zu cup grasps",
                  cup.cup_diameter_mm, cup.cup_height_mm, cfg.part.grasps.size());
    tool = line;
  }
  validate(cfg);
  if (!a.png_dir.empty()) std::filesystem::create_directories(a.png_dir);

  std::printf("\n== simulated cell: %d L-brackets in a synthetic bin (%dx%d), simulated robot "
              "(%.0f+%.0f+%.0f+%.0f ms, %.0f %% missed grasps), %d picks per scan; %s ==\n",
              a.parts, 1920 / a.downscale, 1200 / a.downscale, cfg.robot.sim.pick_ms,
              cfg.robot.sim.clear_ms, cfg.robot.sim.place_ms, cfg.robot.sim.return_ms,
              100 * a.fail_rate, a.picks_per_scan, tool.c_str());
  std::fflush(stdout);

  // The truth of each frame, to name the part a pick took and its pose error.
  std::mutex mu;
  std::map<std::uint64_t, std::vector<TruthPart>> truth;
  CellRig* rig_ptr = nullptr;
  RigOptions opt;
  opt.log = std::make_shared<spdlog::logger>("demo", std::make_shared<spdlog::sinks::stderr_sink_mt>());
  opt.log->set_level(spdlog::level::warn);
  opt.hooks.on_frame = [&](const Frame& f, const LocalizeResult& r, const FrameRecord& rec) {
    {
      std::lock_guard<std::mutex> lk(mu);
      truth[rec.seq] = f.truth;
    }
    std::printf("frame %llu: %zu parts visible, %zu clusters, %zu detections, %zu pickable "
                "(vision %.1f s)\n",
                static_cast<unsigned long long>(rec.seq), f.truth.size(), rec.clusters,
                rec.detections, rec.candidates, rec.vision_ms / 1e3);
    std::fflush(stdout);
    if (!a.png_dir.empty() && rig_ptr && rig_ptr->model) {
      char name[64];
      std::snprintf(name, sizeof(name), "/frame_%03llu.png", static_cast<unsigned long long>(rec.seq));
      PictureOptions po;
      po.title = "frame " + std::to_string(rec.seq) + ": " + std::to_string(rec.detections) +
                 " detections, " + std::to_string(f.truth.size()) + " parts left";
      writeDetectionPicture(a.png_dir + name, *f.cloud, f.intrinsics, *rig_ptr->model, r, po);
    }
  };
  int n = 0;
  opt.hooks.on_pick_done = [&](const PickRecord& p) {
    std::vector<TruthPart> t;
    {
      std::lock_guard<std::mutex> lk(mu);
      t = truth[p.frame_seq];
    }
    int part = -1;
    double err_mm = INFINITY, err_deg = 0;
    for (const auto& k : t) {
      const double d = translationDistance(k.T_cam_obj, p.T_cam_obj);
      if (d < err_mm) {
        err_mm = d;
        err_deg = rad2deg(rotationDistance(k.T_cam_obj, p.T_cam_obj));
        part = k.part;
      }
    }
    const auto x = p.T_rob_pick.translation();
    const Eigen::Vector3d r = rotationToZyx(p.T_rob_pick.linear()) * (180.0 / kPi);
    // One numbered line per part picked; a failed or refused attempt gets an unnumbered line, so
    // the count of "pick N" lines is the summary's count of parts picked.
    const bool placed = p.outcome == PickOutcome::Placed;
    const char* what = placed ? "placed" : p.outcome == PickOutcome::Failed ? "FAILED" : "rejected";
    const std::string label = placed ? "pick " + std::to_string(++n) : std::string("attempt");
    const std::string cycle =
        p.cycle_ms > 0 ? ", cycle " + std::to_string(std::lround(p.cycle_ms)) + " ms"
                       : std::string(placed && n == 1 ? ", first pick" : "");
    std::printf("  %-8s: part %2d (frame %llu #%d, score %.3f, %.2f mm / %.2f deg from truth) "
                "at (%.1f, %.1f, %.1f) mm (%.1f, %.1f, %.1f) deg -> %s%s%s%s\n",
                label.c_str(), part, static_cast<unsigned long long>(p.frame_seq), p.rank, p.score,
                err_mm, err_deg, x.x(), x.y(), x.z(), r.x(), r.y(), r.z(), what,
                p.reason.empty() ? "" : ": ", p.reason.c_str(), cycle.c_str());
    std::fflush(stdout);
  };
  auto rig = buildCell(cfg, opt);
  rig_ptr = rig.get();
  Cell& cell = *rig->cell;
  const auto t0 = std::chrono::steady_clock::now();
  cell.start();
  const bool ended = cell.waitFor(
      [](const CellStatus& s) {
        return s.state == CellState::BinEmpty || s.state == CellState::NothingPickable;
      },
      std::chrono::milliseconds(static_cast<long>(a.max_seconds * 1e3)));
  const CellState end_state = cell.status().state;
  const std::string end_reason = cell.status().reason;
  // the last pick may still be placing: let it finish, then count
  cell.stop(std::chrono::milliseconds(3000), std::chrono::milliseconds(60000));
  const CellStatus st = cell.status();
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  double cycle_sum = 0, vision = 0, hidden = 0;
  int cycles = 0;
  for (const auto& p : cell.picks())
    if (p.cycle_ms > 0) {
      cycle_sum += p.cycle_ms;
      ++cycles;
    }
  const auto frames = cell.frames();
  for (const auto& f : frames) {
    vision += f.vision_ms;
    hidden += f.hidden_ms;
  }
  const std::size_t left = rig->synthetic->partsLeft();
  std::printf("\nsummary: %llu of %d parts picked, %llu failed grasps, %llu rejected, %zu frames, "
              "%llu bin shakes, %.1f s\n",
              static_cast<unsigned long long>(st.metrics.picks), a.parts,
              static_cast<unsigned long long>(st.metrics.failures),
              static_cast<unsigned long long>(st.metrics.rejections), frames.size(),
              static_cast<unsigned long long>(st.metrics.shakes), wall);
  if (a.grasps)
    std::printf("  grasps: %zu collided in the truth (the tool hit a part, the floor or a wall), "
                "%zu reached no part\n",
                rig->synthetic->collisions(), rig->synthetic->misses());
  std::printf("  mean cycle time %.2f s (between pick starts), robot-bound cycle time %.2f s "
              "(robot motion alone)\n",
              cycles ? cycle_sum / cycles / 1e3 : 0.0, rig->sim->cycleMs() / 1e3);
  std::printf("  vision %.1f s in all, %.0f %% of it hidden behind robot motion\n", vision / 1e3,
              vision > 0 ? 100.0 * hidden / vision : 0.0);
  if (!ended)
    std::printf("  stopped after %.0f s (--max-seconds) with %zu parts left, state %s\n",
                a.max_seconds, left, toString(end_state));
  else if (left == 0)
    std::printf("  the bin is empty (state %s)\n", toString(end_state));
  else
    std::printf("  %zu parts left, state %s: %s. The localization (recall ~80 %%) gave no "
                "pickable pose for them, even after shaking the bin %llu times.\n",
                left, toString(end_state), end_reason.c_str(),
                static_cast<unsigned long long>(st.metrics.shakes));
  if (!a.png_dir.empty()) std::printf("  pictures: %s/frame_*.png\n", a.png_dir.c_str());
  return 0;
}

}  // namespace

Action addDemo(CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "demo", "localize parts in the embedded scenes, then run the simulated cell until the bin is empty");
  cmd->footer("Example:\n  binpick demo --out-dir demo_out --png-dir demo_out/cell");
  auto out = std::make_shared<std::string>("demo_out");
  auto c = std::make_shared<CellDemoArgs>();
  cmd->add_option("--out-dir", *out, "where the pictures and JSON of the embedded scenes go");
  cmd->add_option("--parts", c->parts, "parts in the simulated bin")->check(CLI::Range(1, 40));
  // The bin profile's clusters (clusters.min_points, tolerance_mm) need 480x300 or finer: at
  // 384x240 and 320x200 a part seen from the side keeps too few points to make a cluster.
  cmd->add_option("--downscale", c->downscale,
                  "simulated camera: 1920x1200 / K (1-4: the bin profile needs 480x300 or finer)")
      ->check(CLI::Range(1, 4));
  cmd->add_option("--seed", c->seed, "seed of the simulated bin");
  cmd->add_option("--picks-per-scan", c->picks_per_scan, "picks from one scan")->check(CLI::Range(1, 20));
  cmd->add_option("--fail-rate", c->fail_rate, "missed grasps of the simulated robot, 0..1")
      ->check(CLI::Range(0.0, 1.0));
  cmd->add_option("--max-seconds", c->max_seconds, "stop the cell after this long");
  cmd->add_option("--png-dir", c->png_dir, "write one picture per cell frame here");
  cmd->add_flag("--skip-cell", c->skip_cell, "only the embedded scenes");
  cmd->add_flag("!--no-grasps", c->grasps,
                "the simulated cell picks at the part's frame, without grasp planning");
  cmd->add_flag("--skip-scenes", c->skip_scenes, "only the simulated cell");
  return [out, c] {
    if (c->skip_scenes) return runCellDemo(*c);
    std::filesystem::create_directories(*out);
    const std::string dir = *out + "/";
    int found = 0;
    {
      LocateArgs a;
      a.model_cache = false;  // the installed profiles' folder is shared: no cache there
      a.config = configPath("bin_bracket.yaml");
      a.scene = dataPath("bin_bracket.pcd");
      a.json = dir + "bin_bracket.json";
      a.png = dir + "bin_bracket.png";
      a.title = "== synthetic bin: 5 L-brackets, Zivid-like camera 1 m above (960x600) ==";
      found += runLocate(a);
      compareWithTruth(a.json, dataPath("bin_bracket_truth.json"), SymmetryGroup{});
    }
    {
      LocateArgs a;
      a.config = configPath("milk_m.yaml");
      a.scene = dataPath("pcl/milk_cartoon_all_small_clorox.pcd");
      a.json = dir + "milk.json";
      a.png = dir + "milk.png";
      a.title = "\n== PCL milk scene: Kinect 640x480, true pose identity ==";
      found += runLocate(a);
    }
    std::cout << "\ndemo: " << found << " detections in 2 scenes; pictures in " << *out << "/\n";
    std::cout.flush();
    return c->skip_cell ? 0 : runCellDemo(*c);
  };
}

}  // namespace binpick::cli
