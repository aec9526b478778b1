// binpick teach: the model cloud and the taught reference pose of a part.
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <stdexcept>

#include "app/app_config.hpp"
#include "calib/calibration.hpp"
#include "cloud/cloud_io.hpp"
#include "cloud/mesh.hpp"
#include "core/pose.hpp"
#include "app/report.hpp"
#include "calib/teach.hpp"
#include "commands.hpp"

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
}  // namespace

Action addTeach(CLI::App& app) {
  auto* cmd = app.add_subcommand("teach",
                                 "teach a part: model cloud from one capture (or a mesh) "
                                 "and the reference pose T_rob_ref / T_cam_ref; or the bin "
                                 "from a capture of it empty (--empty-bin)");
  cmd->footer(
      "Examples (hand_eye.yaml is the result of `binpick calibrate`, see its help):\n"
      "  binpick synth --model tests/data/bracket.stl --count 1 --seed 3 --downscale 2 --out part.pcd\n"
      "  binpick teach --capture part.pcd --hand-eye hand_eye.yaml --pvar 513422 -147647 -445163 "
      "-1799952 21 -999981 --out-dir taught\n"
      "  binpick teach --capture part.pcd --hand-eye hand_eye.yaml "
      "--reference-file tests/data/calib/p500.yaml --out-dir taught\n"
      "  binpick config --defaults > cell.yaml\n"
      "  binpick teach --mesh tests/data/bracket.stl --hand-eye hand_eye.yaml --grasp-xyz 0 0 5 "
      "--grasp-rxyz 180 0 0 --out-dir taught --config cell.yaml\n"
      "  binpick synth --count 0 --out empty_bin.pcd\n"
      "  binpick teach --empty-bin empty_bin.pcd --out bin.yaml [--config cell.yaml]\n"
      "The bin (--empty-bin): its floor, walls and inside from a capture of it empty, written to\n"
      "--out as the `bin:` section that localize.bin.file names (set in place with --config).\n"
      "The reference (--pvar in Yaskawa units, or --reference-file with T_rob_ref 4x4 / any robot\n"
      "pose file) is the robot's TCP taught on the part as it lies in the capture.\n"
      "Exit status: 0 taught, 2 bad input.");
  struct Args {
    std::string capture, mesh, hand_eye, reference_file, out_dir = "taught", config, units = "mm",
                                                         name = "part", empty_bin, out;
    std::vector<double> pvar, grasp_xyz, grasp_rxyz;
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
    if (a->capture.empty() == a->mesh.empty())
      throw std::runtime_error("give exactly one of --capture or --mesh");
    const Eigen::Isometry3d T_rob_cam = loadPoseFile(a->hand_eye, "T_rob_cam");
    fs::create_directories(a->out_dir);
    TaughtReference ref;
    if (!a->capture.empty()) {
      Eigen::Isometry3d T_rob_ref;
      if (a->pvar.size() == 6) {
        PVar p{static_cast<std::int32_t>(a->pvar[0]), static_cast<std::int32_t>(a->pvar[1]),
               static_cast<std::int32_t>(a->pvar[2]), static_cast<std::int32_t>(a->pvar[3]),
               static_cast<std::int32_t>(a->pvar[4]), static_cast<std::int32_t>(a->pvar[5])};
        T_rob_ref = pvarToPose(p);
        for (const auto& w : pvarAngleWarnings(p)) std::cerr << "warning: --pvar: " << w << "\n";
      } else if (!a->reference_file.empty()) {
        try {
          T_rob_ref = loadPoseFile(a->reference_file, "T_rob_ref");
        } catch (const std::exception&) {
          T_rob_ref = loadPoseFile(a->reference_file);
        }
      } else {
        throw std::runtime_error(
            "give the taught TCP: --pvar X Y Z Rx Ry Rz or --reference-file FILE");
      }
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
