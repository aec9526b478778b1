/// \file cell_rig.cpp
#include "app/cell_rig.hpp"

#include "stages/pixel_grid.hpp"

#include <spdlog/sinks/stdout_sinks.h>
#include <spdlog/spdlog.h>

#include "cloud/mesh.hpp"
#include "app/model_cache.hpp"
#include "app/model_io.hpp"
#include "cell/genicam_camera.hpp"
#include "robot_link/robot_link.hpp"

namespace binpick {

std::unique_ptr<CellRig> buildCell(const AppConfig& config, RigOptions options) {
  auto rig = std::make_unique<CellRig>();
  rig->config = config;
  rig->frames = resolvePickFrames(config.cell);
  const Units scene_units = parseUnits(config.scene.units);

  // camera
  const std::string& kind = config.camera.kind;
  if (kind == "synthetic") {
    if (config.part.model.empty() || !isMeshFile(config.part.model))
      throw ConfigError("config key 'camera.kind': a synthetic bin needs a mesh part.model (got '" +
                        config.part.model + "')");
    Mesh mesh = loadMesh(config.part.model, toMillimetres(parseUnits(config.part.units)));
    auto cam = std::make_unique<SyntheticCellCamera>(std::move(mesh), config.camera.synthetic);
    rig->synthetic = cam.get();
    rig->camera = std::move(cam);
  } else if (kind == "files") {
    const Units u = config.camera.files.units.empty() ? scene_units
                                                      : parseUnits(config.camera.files.units);
    try {
      rig->camera = std::make_unique<FileReplayCamera>(config.camera.files, u, config.scene.grid);
    } catch (const CameraError& e) {
      throw ConfigError(std::string("config key '") + e.what());
    }
  } else if (kind == "genicam") {
    rig->camera =
        std::make_unique<GenicamCamera>(config.camera.genicam, config.camera.timeout_ms);
  } else if (kind == "zivid") {
#if BINPICK_HAVE_ZIVID
    rig->camera = std::make_unique<ZividCamera>(config.camera.zivid);
#else
    throw ConfigError("config key 'camera.kind': zivid, but this build has no Zivid SDK "
                      "(configure with the SDK installed; see README)");
#endif
  } else {
    throw ConfigError("config key 'camera.kind': unknown '" + kind + "'");
  }

  // robot
  SyntheticCellCamera* syn = rig->synthetic;
  const PickFrames frames = rig->frames;
  if (!options.log)
    options.log =
        std::make_shared<spdlog::logger>("cell", std::make_shared<spdlog::sinks::stderr_sink_mt>());
  // A pick of a part grasp is checked against the truth with its tool: a collision fails it.
  // A grasp that reaches no part is a wrong pick: it is told, with how far the nearest part was.
  auto take = [syn, frames, grasps = config.part.grasps, plan = config.grasp,
               log = options.log](const PickRequest& r) {
    const std::size_t stale_before = syn->staleMisses();
    const auto missed = [&](int got) {
      if (got != -1) return got >= 0;
      const Eigen::Vector3d at = (frames.T_rob_cam.inverse() * r.T_rob_pick).translation();
      log->warn(
          "synthetic bin: pick {} (camera frame {}, detection #{}) reached no part ({}): the "
          "nearest part origin is {:.1f} mm from the grasp at ({:.1f}, {:.1f}, {:.1f}) mm "
          "(camera)",
          r.id, r.frame_id, r.detection,
          syn->staleMisses() > stale_before ? "one left the bin there after its frame: stale"
                                            : "none was there: a wrong pose",
          syn->nearestPartMm(at), at.x(), at.y(), at.z());
      return false;
    };
    if (r.grasp < 0 || static_cast<std::size_t>(r.grasp) >= grasps.size())
      return missed(syn->takePart(detectionFromPick(frames, r.T_rob_pick), r.frame_id));
    const GraspConfig& g = grasps[static_cast<std::size_t>(r.grasp)];
    for (const GripperConfig& tool : plan.grippers)
      if (tool.name == g.gripper)
        return missed(syn->takeWithTool(frames.T_rob_cam.inverse() * r.T_rob_pick, tool, g,
                                        r.approach_mm, r.frame_id));
    return false;
  };
  CellHooks hooks;
  if (config.robot.link.kind == "sim") {
    SimRobot::GraspHook grasp;
    if (syn) grasp = take;
    // the PC checks of a real link, same keys (robot.workspace_*_mm ..., robot.approach_mm)
    auto sim = std::make_unique<SimRobot>(config.robot.sim, grasp, config.robot.link.limits,
                                          config.robot.link.approach_mm);
    rig->sim = sim.get();
    rig->robot = std::move(sim);
  } else {
    rig->robot = makeRobotLink(config.robot.link);
    // A real robot's Picked takes the part out of the simulated bin.
    if (syn) hooks.on_picked = [take](const PickRequest& r) { take(r); };
  }
  if (syn) hooks.shake_bin = [syn] { return syn->shake(); };
  // The operator of a refilling bin: tips in a box when the bin is empty, and when the cell
  // gives up on it (stirring what is left in with the new parts).
  if (syn && config.camera.synthetic.refill) {
    hooks.bin_empty = [syn] { syn->refill(); };
    hooks.nothing_pickable = [syn] { syn->refill(); };
  }

  // localizer
  Localizer loc;
  if (options.localizer) loc = std::move(*options.localizer);
  // the model: for the localizer, and for the grasp planner (its own-point test) even when the
  // localizer is given
  if (!options.localizer || !config.part.grasps.empty()) {
    if (config.part.model.empty()) throw ConfigError("config key 'part.model' is empty");
    // A restart reads the prepared model from the cache beside the part profile.
    std::vector<std::string> warnings;
    rig->model = std::make_shared<const Model>(loadModelCached(
        config.part.model, parseUnits(config.part.units), config.localize,
        modelCachePath(config.part, config.part.profile, config.part.model), &warnings));
    for (const auto& w : warnings) options.log->warn(w);
    if (!options.localizer) loc = pclLocalizer(rig->model, config.localize);
  }
  if (!config.part.grasps.empty()) {
    if (!rig->model)
      throw ConfigError("config key 'part.grasps': grasp planning needs the part's model");
    try {  // within 2 verification distances of the surface, as the grasp must touch it
      checkGraspsOnPart(config.part.grasps, *rig->model, 2 * config.localize.verify.inlier_mm);
    } catch (const KeyError& e) {
      throw ConfigError("config key 'part." + e.key() + "': " + e.what());
    }
    loc.plan_grasps = [model = rig->model, grasps = config.part.grasps, plan = config.grasp,
                       bin = config.localize.bin.model,
                       inlier = config.localize.verify.inlier_mm](
                          const Frame& f, const std::vector<Detection>& dets, GraspWorld w) {
      w.cloud = f.cloud;
      w.bin = bin;
      if (f.intrinsics) {
        w.intrinsics = *f.intrinsics;
      } else if (const auto k = f.cloud ? estimateIntrinsics(*f.cloud) : std::nullopt) {
        w.intrinsics = *k;
      } else {
        return GraspPlan{};  // no camera grid: no grasp can be checked, none is picked
      }
      return planGrasps(dets, *model, grasps, plan, w, inlier);
    };
  }

  // the user's hooks after the rig's
  CellHooks user = std::move(options.hooks);
  if (user.shake_bin) hooks.shake_bin = user.shake_bin;
  if (user.bin_empty) hooks.bin_empty = user.bin_empty;
  if (user.nothing_pickable) hooks.nothing_pickable = user.nothing_pickable;
  if (user.on_picked) {
    auto mine = hooks.on_picked;
    hooks.on_picked = [mine, u = user.on_picked](const PickRequest& r) {
      if (mine) mine(r);
      u(r);
    };
  }
  hooks.on_pick_done = user.on_pick_done;
  hooks.on_frame = user.on_frame;

  CellSettings s;
  if (!config.localize.bin.model.taught()) options.log->warn(untaughtBinWarning());
  s.cell = config.cell;
  s.camera = config.camera;
  s.frames = rig->frames;
  s.log_cycles = config.service.log_cycles;
  s.log = options.log;
  rig->cell = std::make_unique<Cell>(s, *rig->camera, *rig->robot, std::move(loc), std::move(hooks));
  return rig;
}

}  // namespace binpick
