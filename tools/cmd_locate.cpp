#include "commands.hpp"

#include "app/app_config.hpp"
#include "cloud/cloud_io.hpp"
#include "app/model_cache.hpp"
#include "app/model_io.hpp"
#include "app/picture.hpp"
#include "app/report.hpp"
#include "core/file_write.hpp"
#include "core/pose.hpp"
#include "stages/pixel_grid.hpp"

#include <filesystem>
#include <iostream>

namespace binpick::cli {

int runLocate(const LocateArgs& a) {
  AppConfig cfg = loadAppConfig(a.config.empty() ? configPath("bin_mm.yaml") : a.config, a.part);
  const std::string model_path = a.model.empty() ? cfg.part.model : a.model;
  if (model_path.empty()) throw std::runtime_error("no model: give --model or part.model in the config");
  const Units model_units = parseUnits(a.model_units.value_or(cfg.part.units));
  const Units scene_units = parseUnits(a.units.value_or(cfg.scene.units));

  std::vector<std::string> warnings;
  if (a.part.empty() && cfg.part.profile.empty() && isMeshFile(model_path))
    warnings.push_back("no part profile (--part or part.profile): the size-dependent settings and "
                       "the symmetry are the config's; `binpick part --mesh " +
                       model_path + " --out part.yaml` derives them from the mesh");
  const std::string cache =
      a.model_cache
          ? modelCachePath(cfg.part, a.part.empty() ? cfg.part.profile : a.part, model_path)
          : "";
  const Model model = loadModelCached(model_path, model_units, cfg.localize, cache, &warnings);
  std::optional<Intrinsics> intrinsics;
  const CloudPtr scene =
      loadCloud(a.scene, scene_units, CloudRole::Scene, &warnings, cfg.scene.grid, &intrinsics);
  if (!cfg.localize.bin.model.taught()) warnings.push_back(untaughtBinWarning());
  for (const auto& w : warnings) std::cerr << "warning: " << w << "\n";

  std::optional<PickFrames> frames;
  if (!a.hand_eye.empty() || !a.reference.empty()) {
    if (a.hand_eye.empty() || a.reference.empty())
      throw std::runtime_error("--hand-eye and --reference go together");
    frames = PickFrames{loadPoseFile(a.hand_eye, "T_rob_cam"), loadPoseFile(a.reference, "T_rob_ref")};
  }

  const LocalizeResult result = localize(scene, model, cfg.localize, intrinsics);
  std::cout << (a.title.empty() ? "" : a.title + "\n") << formatResult(result, model, frames);
  // With part.grasps: which grasp of which part, or why none (stages/grasp.hpp). Without a
  // hand-eye the camera stands for the robot base, looking straight down.
  std::optional<GraspPlan> plan;
  if (!cfg.part.grasps.empty()) {
    try {
      checkGraspsOnPart(cfg.part.grasps, model, 2 * cfg.localize.verify.inlier_mm);
    } catch (const KeyError& e) {
      throw ConfigError("config key 'part." + e.key() + "': " + e.what());
    }
    GraspWorld w;
    w.cloud = scene;
    w.bin = cfg.localize.bin.model;
    const auto K = intrinsics ? intrinsics : estimateIntrinsics(*scene);
    if (!K) throw std::runtime_error(a.scene + ": not an organized cloud: grasps cannot be checked");
    w.intrinsics = *K;
    w.T_rob_cam = frames ? frames->T_rob_cam
                         : Eigen::Isometry3d(Eigen::AngleAxisd(kPi, Eigen::Vector3d::UnitX()));
    w.R_rob_ref = frames ? frames->T_rob_ref.linear() : w.T_rob_cam.linear();
    w.approach_mm = cfg.cell.approach_mm;
    plan = planGrasps(result.detections, model, cfg.part.grasps, cfg.grasp, w,
                      cfg.localize.verify.inlier_mm);
    std::cout << formatGraspPlan(*plan);
  }
  if (!a.json.empty()) {
    auto j = resultJson(result, model, frames);
    if (plan) j["grasps"] = graspPlanJson(*plan);
    j["scene"] = a.scene;
    j["warnings"] = warnings;
    writeFileWhole(a.json, j.dump(2) + "\n");
  }
  if (!a.png.empty()) {
    PictureOptions opt;
    opt.title = model.name + " in " + std::filesystem::path(a.scene).filename().string();
    if (plan) {
      opt.plan = &*plan;
      opt.grasps = &cfg.part.grasps;
      opt.grippers = &cfg.grasp;
      if (plan->chosen() >= 0) opt.highlight = plan->candidates.front().detection;
    }
    writeDetectionPicture(a.png, *scene, intrinsics, model, result, opt);
    std::cout << "picture: " << a.png << "\n";
  }
  return static_cast<int>(result.detections.size());
}

Action addLocate(CLI::App& app) {
  auto* cmd = app.add_subcommand("locate", "find every part in one scene cloud");
  cmd->footer("Examples:\n  binpick locate --part config/bracket_part.yaml --scene tests/data/bin_bracket.pcd "
              "--png found.png --json found.json\n"
              "  binpick part --mesh my_part.stl --out my_part.yaml && "
              "binpick locate --part my_part.yaml --scene bin.pcd\n"
              "  binpick locate --config config/milk_m.yaml "
              "--scene tests/data/pcl/milk_cartoon_all_small_clorox.pcd --png milk.png");
  auto a = std::make_shared<LocateArgs>();
  auto scene_units = std::make_shared<std::string>();
  auto model_units = std::make_shared<std::string>();
  cmd->add_option("--model", a->model, "part model: STL/PLY mesh or PCD/PLY cloud (default: config part.model)");
  cmd->add_option("--scene", a->scene,
                  "scene: PCD or PLY cloud, organized or not (an unorganized one is put onto its "
                  "camera grid), or a 16-bit PNG/TIFF depth image (needs scene.grid intrinsics)")
      ->required();
  cmd->add_option("--config", a->config, "cell config YAML (default: config/bin_mm.yaml)");
  cmd->add_option("--part", a->part,
                  "part profile YAML (binpick part), loaded over --config: the model, its "
                  "symmetry and its size-dependent settings");
  cmd->add_option("--units", *scene_units, "unit of the scene file (default: config scene.units)")
      ->check(CLI::IsMember({"m", "mm"}));
  cmd->add_option("--model-units", *model_units, "unit of the model file (default: config part.units)")
      ->check(CLI::IsMember({"m", "mm"}));
  cmd->add_option("--json", a->json, "write everything printed as JSON");
  cmd->add_option("--png", a->png, "write a picture of the detections");
  cmd->add_option("--hand-eye", a->hand_eye, "YAML with T_rob_cam (4x4, mm)");
  cmd->add_option("--reference", a->reference, "YAML with T_rob_ref (4x4, mm) or T_rob_ref_pvar");
  return [a, scene_units, model_units] {
    LocateArgs args = *a;
    if (!scene_units->empty()) args.units = *scene_units;
    if (!model_units->empty()) args.model_units = *model_units;
    runLocate(args);
    return 0;
  };
}

}  // namespace binpick::cli
