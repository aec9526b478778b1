// binpick teach: the model cloud and the taught reference pose of a part.
#include <yaml-cpp/yaml.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <iterator>
#include <stdexcept>

#include "app/app_config.hpp"
#include "app/model_cache.hpp"
#include "app/part_profile_io.hpp"
#include "app/report.hpp"
#include "calib/calibration.hpp"
#include "calib/teach.hpp"
#include "cloud/cloud_io.hpp"
#include "cloud/mesh.hpp"
#include "commands.hpp"
#include "core/file_write.hpp"
#include "core/pose.hpp"

namespace binpick::cli {

namespace fs = std::filesystem;

namespace {
/// `--empty-bin CAPTURE --out BIN.yaml [--config CELL]`: the bin taught from its empty capture.
template <class Args>
int teachEmptyBin(const Args& a) {
  if (a.out.empty()) throw std::runtime_error("--empty-bin needs --out BIN.yaml");
  if (!a.capture.empty() || !a.mesh.empty())
    throw std::runtime_error("--empty-bin teaches the bin: give no --capture or --mesh with it");
  std::vector<std::string> warnings;
  const CloudPtr cap = loadCloud(a.empty_bin, parseUnits(a.units), CloudRole::Scene, &warnings);
  for (const auto& w : warnings) std::cerr << "warning: " << w << "\n";
  TeachBinReport report;
  BinModel bin;
  try {
    bin = teachBin(*cap, TeachBinConfig{}, &report);
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error(a.empty_bin + ": " + e.what());
  }
  writeBinYaml(a.out, bin, fs::absolute(a.empty_bin).string(), report);
  const Eigen::Vector3d& n = bin.floor.normal;
  std::printf(
      "%s: %zu points, spacing %.3f mm; floor n = (%.5f, %.5f, %.5f), d = %.3f mm (%zu points, "
      "RMS %.3f mm); walls %zu, %zu, %zu, %zu points, %.1f mm high\ninside box [%.1f, %.1f, "
      "%.1f] .. [%.1f, %.1f, %.1f] mm\nwrote %s\n",
      a.empty_bin.c_str(), report.points, report.spacing_mm, n.x(), n.y(), n.z(), bin.floor.d,
      report.floor_points, report.floor_rms_mm, report.wall_points[0], report.wall_points[1],
      report.wall_points[2], report.wall_points[3], bin.wall_height_mm, bin.inside_min.x(),
      bin.inside_min.y(), bin.inside_min.z(), bin.inside_max.x(), bin.inside_max.y(),
      bin.inside_max.z(), a.out.c_str());
  if (!a.config.empty())
    for (const auto& m :
         updateCellConfig(a.config, {{"localize.bin.file", fs::absolute(a.out).string()}}))
      std::cout << a.config << ": " << m << "\n";
  return 0;
}
/// The taught TCP: --pvar in Yaskawa units, or --reference-file.
template <class Args>
Eigen::Isometry3d taughtTcp(const Args& a) {
  if (a.pvar.size() == 6) {
    PVar p{static_cast<std::int32_t>(a.pvar[0]), static_cast<std::int32_t>(a.pvar[1]),
           static_cast<std::int32_t>(a.pvar[2]), static_cast<std::int32_t>(a.pvar[3]),
           static_cast<std::int32_t>(a.pvar[4]), static_cast<std::int32_t>(a.pvar[5])};
    for (const auto& w : pvarAngleWarnings(p)) std::cerr << "warning: --pvar: " << w << "\n";
    return pvarToPose(p);
  }
  if (!a.reference_file.empty()) {
    try {
      return loadPoseFile(a.reference_file, "T_rob_ref");
    } catch (const std::exception&) {
      return loadPoseFile(a.reference_file);
    }
  }
  throw std::runtime_error("give the taught TCP: --pvar X Y Z Rx Ry Rz or --reference-file FILE");
}

/// `--grasp PROFILE --capture CAPTURE --hand-eye HE (--pvar | --reference-file)`: the robot's
/// TCP taught on a part as it lies in the capture becomes a grasp of the part profile, in the
/// part's frame: T_obj_tcp = inverse(T_cam_obj) * inverse(T_rob_cam) * T_rob_tcp (eq. 17 with
/// the detection's pose for the taught reference's).
template <class Args>
int teachGrasp(const Args& a) {
  if (a.capture.empty()) throw std::runtime_error("--grasp needs --capture: the part as taught");
  if (!a.mesh.empty())
    throw std::runtime_error("--grasp reads the model from the profile: no --mesh");
  const Eigen::Isometry3d T_rob_cam = loadPoseFile(a.hand_eye, "T_rob_cam");
  const Eigen::Isometry3d T_rob_tcp = taughtTcp(a);
  const AppConfig cfg =
      loadAppConfig(a.config.empty() ? configPath("bin_mm.yaml") : a.config, a.grasp);
  if (cfg.part.model.empty())
    throw std::runtime_error(a.grasp + ": the profile names no part.model");
  std::vector<std::string> warnings;
  const Model model = loadModelCached(cfg.part.model, parseUnits(cfg.part.units), cfg.localize,
                                      modelCachePath(cfg.part, a.grasp, cfg.part.model), &warnings);
  std::optional<Intrinsics> intrinsics;
  const CloudPtr cap = loadCloud(a.capture, parseUnits(a.units), CloudRole::Scene, &warnings,
                                 cfg.scene.grid, &intrinsics);
  for (const auto& w : warnings) std::cerr << "warning: " << w << "\n";
  const LocalizeResult found = localize(cap, model, cfg.localize, intrinsics);
  if (found.detections.empty())
    throw std::runtime_error(a.capture +
                             ": no part found: the grasp is taught on a part the "
                             "localization finds");
  // the part the TCP is on: the detection whose surface lies nearest the TCP
  const Eigen::Vector3d tcp_cam = (T_rob_cam.inverse() * T_rob_tcp).translation();
  std::size_t best = 0;
  double best_mm = 1e18;
  for (std::size_t i = 0; i < found.detections.size(); ++i) {
    std::size_t k;
    double d2;
    if (model.nearest.nearest(found.detections[i].T_cam_obj.inverse() * tcp_cam, k, d2) &&
        std::sqrt(d2) < best_mm)
      best = i, best_mm = std::sqrt(d2);
  }
  const Detection& d = found.detections[best];
  const Eigen::Isometry3d T_obj_tcp = d.T_cam_obj.inverse() * T_rob_cam.inverse() * T_rob_tcp;
  GraspConfig g;
  if (a.gripper.empty() && cfg.grasp.grippers.empty())
    throw std::runtime_error(
        "the cell config has no grasp.grippers: give --gripper and configure it");
  g.gripper = a.gripper.empty() ? cfg.grasp.grippers.front().name : a.gripper;
  g.position_mm = T_obj_tcp.translation();
  g.approach = T_obj_tcp.linear().col(2);
  g.closing = T_obj_tcp.linear().col(0);
  for (const GripperConfig& t : cfg.grasp.grippers)
    if (t.name == g.gripper && t.kind == "jaw" && !(a.width > 0))
      throw std::runtime_error("--width: a grasp of the jaw '" + t.name +
                               "' needs the part's width between its fingers (mm)");
  g.width_mm = a.width;
  g.free_turn = a.free_turn;
  g.priority = a.priority;
  try {
    check(g);
    checkGrasps({g}, cfg.grasp, cfg.localize.bin.model);
    checkGraspsOnPart({g}, model, 2 * cfg.localize.verify.inlier_mm);
  } catch (const KeyError& e) {
    throw std::runtime_error(a.grasp + ": the taught grasp (" + e.key() + "): " + e.what() +
                             " (part #" + std::to_string(best + 1) + ", the nearest of " +
                             std::to_string(found.detections.size()) + " found)");
  }
  std::ifstream in(a.grasp);
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (!in.good() && !in.eof()) throw std::runtime_error(a.grasp + ": cannot read the profile");
  const std::string out = withGraspAdded(
      text, a.grasp, g,
      "taught by binpick teach --grasp on " + fs::path(a.capture).filename().string());
  // The grasp must reach the list a cell loads. A cell whose own file sets part.grasps replaces
  // the profile's (its keys come after its part.profile); a profile without a list of its own
  // inherits its base's, which the new list would replace. Both: by hand.
  const std::string cell = a.config.empty() ? configPath("bin_mm.yaml") : a.config;
  const std::string by_hand = "; add this item there by hand: " + graspYaml(g);
  {
    const YAML::Node root = YAML::LoadFile(cell);
    if (root.IsMap() && root["part"] && root["part"].IsMap() && root["part"]["grasps"])
      throw std::runtime_error(cell +
                               ": the cell config sets part.grasps, which replaces the "
                               "profile's when the cell runs" +
                               by_hand);
  }
  const fs::path trial = fs::path(a.grasp).parent_path() /
                         ("." + fs::path(a.grasp).filename().string() + ".teach.yaml");
  writeFileWhole(trial, out);
  std::vector<GraspConfig> now;
  try {
    now = loadAppConfig(cell, trial.string()).part.grasps;
  } catch (...) {
    std::error_code ec;
    fs::remove(trial, ec);
    throw;
  }
  fs::remove(trial);
  bool same = now.size() == cfg.part.grasps.size() + 1;
  for (std::size_t i = 0; same && i < now.size(); ++i) {
    const GraspConfig& want = i < cfg.part.grasps.size() ? cfg.part.grasps[i] : g;
    same = now[i].gripper == want.gripper &&
           (now[i].position_mm - want.position_mm).norm() < 1e-3 &&
           (now[i].approach - want.approach).norm() < 1e-3;
  }
  if (!same)
    throw std::runtime_error(a.grasp +
                             ": its part.grasps is not the list the cell loads (a "
                             "base: layer gives it)" +
                             by_hand);
  writeFileWhole(a.grasp + ".bak", text);
  writeFileWhole(a.grasp, out);
  const PVar p = poseToPVar(T_rob_tcp);
  std::printf(
      "%s: %zu parts found; the TCP (P %d %d %d %d %d %d) lies %.2f mm from part #%zu's surface\n"
      "grasp, part frame: position (%.3f, %.3f, %.3f) mm, approach (%.4f, %.4f, %.4f), closing "
      "(%.4f, %.4f, %.4f), gripper %s\nadded to %s (the previous version is in %s.bak)\n",
      a.capture.c_str(), found.detections.size(), p.x, p.y, p.z, p.rx, p.ry, p.rz, best_mm,
      best + 1, g.position_mm.x(), g.position_mm.y(), g.position_mm.z(), g.approach.x(),
      g.approach.y(), g.approach.z(), g.closing.x(), g.closing.y(), g.closing.z(),
      g.gripper.c_str(), a.grasp.c_str(), a.grasp.c_str());
  return 0;
}
}  // namespace

Action addTeach(CLI::App& app) {
  auto* cmd = app.add_subcommand("teach",
                                 "teach a part: model cloud from one capture (or a mesh) "
                                 "and the reference pose T_rob_ref / T_cam_ref; the bin "
                                 "from a capture of it empty (--empty-bin); or a grasp of a "
                                 "part profile from the robot's TCP on the part (--grasp)");
  cmd->footer(
      "Examples (hand_eye.yaml is the result of `binpick calibrate`, see its help):\n"
      "  binpick synth --model tests/data/bracket.stl --count 1 --seed 3 --downscale 2 --out "
      "part.pcd\n"
      "  binpick teach --capture part.pcd --hand-eye hand_eye.yaml --pvar 513422 -147647 -445163 "
      "-1799952 21 -999981 --out-dir taught\n"
      "  binpick teach --capture part.pcd --hand-eye hand_eye.yaml "
      "--reference-file tests/data/calib/p500.yaml --out-dir taught\n"
      "  binpick config --defaults > cell.yaml\n"
      "  binpick teach --mesh tests/data/bracket.stl --hand-eye hand_eye.yaml --grasp-xyz 0 0 5 "
      "--grasp-rxyz 180 0 0 --out-dir taught --config cell.yaml\n"
      "  binpick synth --count 0 --out empty_bin.pcd\n"
      "  binpick teach --empty-bin empty_bin.pcd --out bin.yaml [--config cell.yaml]\n"
      "  binpick teach --grasp part.yaml --capture part.pcd --hand-eye hand_eye.yaml --pvar "
      "513422 -147647 -445163 -1799952 21 -999981 [--gripper cup] [--config cell.yaml]\n"
      "The grasp (--grasp PROFILE): the robot's TCP (--pvar or --reference-file) taught on a part\n"
      "as it lies in --capture, found there with the profile's model, is added to the profile's\n"
      "part.grasps in the part's frame; the rest of the file is kept as written (a .bak copy "
      "too).\n"
      "The bin (--empty-bin): its floor, walls and inside from a capture of it empty, written to\n"
      "--out as the `bin:` section that localize.bin.file names (set in place with --config).\n"
      "The reference (--pvar in Yaskawa units, or --reference-file with T_rob_ref 4x4 / any robot\n"
      "pose file) is the robot's TCP taught on the part as it lies in the capture.\n"
      "Exit status: 0 taught, 2 bad input.");
  struct Args {
    std::string capture, mesh, hand_eye, reference_file, out_dir = "taught", config, units = "mm",
                                                         name = "part", empty_bin, out;
    std::vector<double> pvar, grasp_xyz, grasp_rxyz;
    std::string grasp, gripper;
    double width = 0, priority = 1;
    bool free_turn = false;
  };
  auto a = std::make_shared<Args>();
  cmd->add_option("--capture", a->capture,
                  "organized cloud of the part alone in the bin (PCD/PLY)");
  cmd->add_option("--mesh", a->mesh, "CAD mesh (STL/PLY) instead of a capture");
  cmd->add_option("--hand-eye", a->hand_eye,
                  "YAML with T_rob_cam (binpick calibrate's output); needed to teach a part");
  cmd->add_option("--empty-bin", a->empty_bin,
                  "teach the bin instead: organized cloud of the empty bin (PCD/PLY)");
  cmd->add_option("--out", a->out, "with --empty-bin: the bin YAML to write");
  cmd->add_option("--grasp", a->grasp,
                  "teach a grasp instead: the part profile (binpick part) to add it to");
  cmd->add_option("--gripper", a->gripper,
                  "--grasp: the gripper (grasp.grippers[].name) it is for (default: the first)");
  cmd->add_option("--width", a->width, "--grasp, a jaw: the part's width between the fingers (mm)")
      ->check(CLI::Range(0.0, 2000.0));
  cmd->add_option("--priority", a->priority, "--grasp: its priority among the part's grasps")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  cmd->add_flag("--free-turn", a->free_turn,
                "--grasp: any turn about the approach works (a single cup)");
  cmd->add_option("--pvar", a->pvar,
                  "taught TCP as P-variable X Y Z Rx Ry Rz (0.001 mm, 0.0001 deg)")
      ->expected(6);
  cmd->add_option("--reference-file", a->reference_file,
                  "taught TCP: YAML with T_rob_ref (4x4) / T_rob_ref_pvar, or any robot pose file");
  cmd->add_option("--grasp-xyz", a->grasp_xyz,
                  "mesh: grasp offset in the CAD frame, mm (default: 0 0 0)")
      ->expected(3);
  cmd->add_option("--grasp-rxyz", a->grasp_rxyz,
                  "mesh: grasp rotation, deg, R = Rz*Ry*Rx (default: 0 0 0)")
      ->expected(3);
  cmd->add_option("--out-dir", a->out_dir,
                  "where <name>_model.pcd, <name>_model.png, reference.yaml go")
      ->capture_default_str();
  cmd->add_option("--name", a->name, "file name stem of the model")->capture_default_str();
  cmd->add_option("--units", a->units, "unit of the capture")
      ->check(CLI::IsMember({"mm", "m"}))
      ->capture_default_str();
  cmd->add_option("--config", a->config,
                  "cell config: its localize settings are used, and part.model and "
                  "cell.reference.file (with --empty-bin: localize.bin.file) are set in place "
                  "(a .bak copy is kept); default: config/bin_mm.yaml's localize settings, "
                  "nothing set");
  return [a] {
    if (!a->empty_bin.empty()) return teachEmptyBin(*a);
    if (a->hand_eye.empty()) throw std::runtime_error("--hand-eye is required to teach a part");
    if (!a->grasp.empty()) return teachGrasp(*a);
    if (a->capture.empty() == a->mesh.empty())
      throw std::runtime_error("give exactly one of --capture or --mesh");
    const Eigen::Isometry3d T_rob_cam = loadPoseFile(a->hand_eye, "T_rob_cam");
    fs::create_directories(a->out_dir);
    TaughtReference ref;
    if (!a->capture.empty()) {
      const Eigen::Isometry3d T_rob_ref = taughtTcp(*a);
      const AppConfig cfg =
          loadAppConfig(a->config.empty() ? configPath("bin_mm.yaml") : a->config);
      std::vector<std::string> warnings;
      const CloudPtr cap = loadCloud(a->capture, parseUnits(a->units), CloudRole::Scene, &warnings,
                                     cfg.scene.grid);
      const TeachExtraction t = extractPart(*cap, cfg.localize);
      for (const auto& w : warnings) std::cerr << "warning: " << w << "\n";
      for (const auto& w : t.warnings) std::cerr << "warning: " << w << "\n";
      const fs::path model = fs::path(a->out_dir) / (a->name + "_model.pcd");
      saveCloud(*t.part, model);
      const fs::path png = fs::path(a->out_dir) / (a->name + "_model.png");
      writeTeachPicture(png, *cap, *t.part,
                        a->name + ": " + std::to_string(t.part->size()) + " points kept");
      std::cout << "capture " << a->capture << ": " << t.input_points << " points, " << t.cropped
                << " in the crop box, " << t.after_outliers << " after outlier removal, "
                << t.after_planes << " after plane removal, " << t.clusters << " clusters; kept "
                << t.part->size() << " points\nmodel: " << model.string()
                << "\npicture: " << png.string() << "\n";
      ref = referenceFromCapture(fs::absolute(model).string(), T_rob_cam, T_rob_ref);
    } else {
      (void)loadMesh(a->mesh);  // fails early, naming the file, if it is no mesh
      Eigen::Isometry3d G = Eigen::Isometry3d::Identity();
      if (a->grasp_xyz.size() == 3)
        G.translation() << a->grasp_xyz[0], a->grasp_xyz[1], a->grasp_xyz[2];
      if (a->grasp_rxyz.size() == 3)
        G.linear() = zyxToRotation(Eigen::Vector3d(
            deg2rad(a->grasp_rxyz[0]), deg2rad(a->grasp_rxyz[1]), deg2rad(a->grasp_rxyz[2])));
      ref = referenceFromMesh(fs::absolute(a->mesh).string(), T_rob_cam, G);
    }
    const fs::path out = fs::path(a->out_dir) / "reference.yaml";
    writeReferenceYaml(out, ref, a->capture.empty() ? a->mesh : a->capture);
    std::cout << "T_rob_ref:\n"
              << formatMatrix(ref.T_rob_ref, 6) << "\nT_cam_ref:\n"
              << formatMatrix(ref.T_cam_ref, 6) << "\nwrote " << out.string() << "\n";
    if (!a->config.empty())
      for (const auto& m : updateCellConfig(
               a->config,
               {{"part.model", ref.model}, {"cell.reference.file", fs::absolute(out).string()}}))
        std::cout << a->config << ": " << m << "\n";
    return 0;
  };
}

}  // namespace binpick::cli
