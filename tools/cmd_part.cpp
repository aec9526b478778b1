// binpick part: a part profile from the part's mesh (its measures, symmetry and settings).
#include <filesystem>
#include <iostream>
#include <sstream>

#include <unistd.h>

#include "app/app_config.hpp"
#include "app/part_profile_io.hpp"
#include "cloud/cloud_io.hpp"
#include "cloud/mesh.hpp"
#include "commands.hpp"
#include "core/file_write.hpp"
#include "stages/part_profile.hpp"
#include "stages/symmetry.hpp"

namespace binpick::cli {

namespace fs = std::filesystem;

Action addPart(CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "part", "a part profile from the part's mesh: measures, symmetry, derived settings");
  cmd->footer(
      "Examples:\n"
      "  binpick part --mesh tests/data/parts/ring.stl --out ring.yaml\n"
      "  binpick locate --part ring.yaml --scene bin.pcd\n"
      "  (or in a cell config: part: {profile: ring.yaml})\n"
      "The camera's settings (the scene's point spacing, the normal radius and the other values\n"
      "the rules start from) come from --camera (default: config/bin_mm.yaml).\n"
      "Exit status: 0 written, 2 bad input (nothing written).");
  struct Args {
    std::string mesh, out, camera, units = "mm";
    double cup_diameter_mm = 0, cup_height_mm = 30, seal_tolerance_mm = 0;
    std::vector<double> jaw_opening;  // min max, mm
    std::vector<double> cup_offsets;  // x y pairs, mm
    double finger_width_mm = 20, finger_thickness_mm = 10, finger_length_mm = 50;
    std::size_t grasps = 8;
  };
  auto a = std::make_shared<Args>();
  cmd->add_option("--mesh", a->mesh, "the part's mesh (STL, PLY with faces)")->required();
  cmd->add_option("--out", a->out, "the profile to write (YAML)")->required();
  cmd->add_option("--units", a->units, "unit of the mesh file: mm or m")
      ->check(CLI::IsMember({"mm", "m"}));
  cmd->add_option("--camera", a->camera,
                  "the camera profile whose settings the rules scale (default: config/bin_mm.yaml)");
  cmd->add_option("--cup-diameter", a->cup_diameter_mm,
                  "also write cup grasps on the flat faces this cup fits on (mm; 0: none), for "
                  "the gripper named cup (grasp.grippers)")
      ->check(CLI::Range(0.0, 500.0));
  cmd->add_option("--cup-height", a->cup_height_mm,
                  "the cup's height: its column above a face must be free of the part (mm)")
      ->check(CLI::Range(1.0, 1000.0));
  cmd->add_option("--seal-tolerance", a->seal_tolerance_mm,
                  "cup grasps on curved faces too: the depth of a face under the cup's footprint "
                  "its lip still seals on (mm; 0: flat faces only)")
      ->check(CLI::Range(0.0, 100.0));
  cmd->add_option("--cup-offsets", a->cup_offsets,
                  "with --cup-diameter, a plate of cups: their axes' offsets from the TCP (X Y "
                  "pairs, mm; grasp.grippers[].cups of the gripper named cup): the flat faces "
                  "all of them fit on, at a fixed turn");
  cmd->add_option("--jaw-opening", a->jaw_opening,
                  "also write jaw grasps across the opposite flat faces this opening spans (MIN "
                  "MAX, mm), for the gripper named jaw (grasp.grippers)")
      ->expected(2);
  cmd->add_option("--finger-width", a->finger_width_mm,
                  "jaw: a finger's width; its pad must lie on both faces (mm)")
      ->capture_default_str();
  cmd->add_option("--finger-thickness", a->finger_thickness_mm,
                  "jaw: a finger's thickness along the closing axis (mm)")
      ->capture_default_str();
  cmd->add_option("--finger-length", a->finger_length_mm,
                  "jaw: tips to the palm; the part must leave the fingers this much room (mm)")
      ->capture_default_str();
  cmd->add_option("--grasps", a->grasps, "at most this many grasps, the largest faces first")
      ->check(CLI::Range(1, 64));
  return [a]() -> int {
    const std::string camera = a->camera.empty() ? configPath("bin_mm.yaml") : a->camera;
    const AppConfig base = loadAppConfig(camera);
    const Mesh mesh = loadMesh(a->mesh, toMillimetres(parseUnits(a->units)));
    LocalizeConfig derived = base.localize;
    std::vector<std::string> warnings;
    PartProfile p;
    try {
      p = makePartProfile(mesh, a->units, derived, &warnings);
    } catch (const std::invalid_argument& e) {
      throw std::runtime_error(a->mesh + ": " + e.what());
    }
    for (const auto& w : warnings) std::cerr << "binpick part: warning: " << a->mesh << ": " << w << "\n";
    p.camera_profile = fs::path(camera).filename().string();
    if (!a->cup_offsets.empty() && !(a->cup_diameter_mm > 0))
      throw std::runtime_error("--cup-offsets needs --cup-diameter: the plate's cups' size");
    if (a->cup_diameter_mm > 0) {
      GripperConfig cup;
      cup.name = "cup";
      cup.cup_diameter_mm = a->cup_diameter_mm;
      cup.cup_height_mm = a->cup_height_mm;
      cup.seal_tolerance_mm = a->seal_tolerance_mm;
      if (a->cup_offsets.size() % 2 != 0)
        throw std::runtime_error("--cup-offsets: give X Y pairs, got " +
                                 std::to_string(a->cup_offsets.size()) + " numbers");
      for (std::size_t i = 0; i + 1 < a->cup_offsets.size(); i += 2)
        cup.cups.push_back({a->cup_offsets[i], a->cup_offsets[i + 1]});
      try {
        check(cup);
      } catch (const KeyError& e) {
        throw std::runtime_error("--cup-offsets: " + e.key() + " " + e.what());
      }
      p.grasps = cupGrasps(mesh, cup, a->grasps);
      std::ostringstream rule;
      rule << "cup grasps (binpick part --cup-diameter " << a->cup_diameter_mm;
      if (!cup.cups.empty()) {
        rule << " --cup-offsets";
        for (const double v : a->cup_offsets) rule << " " << v;
      }
      if (a->seal_tolerance_mm > 0)
        rule << " --seal-tolerance " << a->seal_tolerance_mm
             << "): the flat faces a cup of that diameter fits on, the largest first, then the "
                "curved ones it seals on, the flattest first";
      else if (!cup.cups.empty())
        rule << "): the flat faces the plate's cups all fit on, the largest first, each at the "
                "turn (closing, the plate's x) where they do";
      else
        rule << "): the flat faces a cup of that diameter fits on, the largest first";
      p.grasp_rule = rule.str();
      if (p.grasps.empty())
        std::cerr << "binpick part: warning: " << a->mesh << ": "
                  << (a->seal_tolerance_mm > 0 ? "no face (flat, or curved within the seal "
                                                 "tolerance) fits a "
                                               : "no flat face fits a ")
                  << a->cup_diameter_mm << " mm cup: no grasp written\n";
    }
    if (!a->jaw_opening.empty()) {
      GripperConfig jaw;
      jaw.name = "jaw";
      jaw.kind = "jaw";
      jaw.opening_min_mm = a->jaw_opening[0];
      jaw.opening_max_mm = a->jaw_opening[1];
      jaw.finger_width_mm = a->finger_width_mm;
      jaw.finger_thickness_mm = a->finger_thickness_mm;
      jaw.finger_length_mm = a->finger_length_mm;
      if (!(jaw.opening_min_mm >= 0 && jaw.opening_min_mm < jaw.opening_max_mm))
        throw std::runtime_error("--jaw-opening: MIN must be at least 0 and below MAX");
      const std::vector<GraspConfig> jaws = jawGrasps(mesh, jaw, a->grasps);
      p.grasps.insert(p.grasps.end(), jaws.begin(), jaws.end());
      std::ostringstream rule;
      rule << (p.grasp_rule.empty() ? "" : "; ") << "jaw grasps (binpick part --jaw-opening "
           << jaw.opening_min_mm << " " << jaw.opening_max_mm
           << "): across the opposite flat faces the opening spans, the largest first";
      p.grasp_rule += rule.str();
      if (jaws.empty())
        std::cerr << "binpick part: warning: " << a->mesh << ": no pair of opposite flat faces "
                  << "fits a " << jaw.opening_min_mm << "-" << jaw.opening_max_mm
                  << " mm jaw: no jaw grasp written\n";
    }
    const fs::path out = fs::absolute(a->out);
    p.model = fs::relative(fs::absolute(a->mesh), out.parent_path()).string();
    writeFileWhole(out, partProfileYaml(p));
    // What was written must read back as a config layer; if not, it is not left behind. With
    // jaw grasps, over a cell that has the jaw they are for (the camera profile has a cup only).
    const fs::path check_cell =
        fs::temp_directory_path() / ("binpick_part_check_" + std::to_string(::getpid()) + ".yaml");
    try {
      if (a->jaw_opening.empty()) {
        loadAppConfig(camera, out.string());
      } else {
        std::ostringstream cell;
        cell << "base: " << fs::absolute(camera).string() << "\ngrasp:\n  grippers:\n"
             << "    - {name: cup, cup_diameter_mm: " << std::max(1.0, a->cup_diameter_mm)
             << "}\n    - {name: jaw, kind: jaw, opening_min_mm: " << a->jaw_opening[0]
             << ", opening_max_mm: " << a->jaw_opening[1]
             << ", finger_width_mm: " << a->finger_width_mm
             << ", finger_thickness_mm: " << a->finger_thickness_mm
             << ", finger_length_mm: " << a->finger_length_mm << "}\n";
        writeFileWhole(check_cell, cell.str());
        loadAppConfig(check_cell.string(), out.string());
        fs::remove(check_cell);
      }
    } catch (...) {
      std::error_code ec;
      fs::remove(out, ec);
      fs::remove(check_cell, ec);
      throw;
    }
    std::cout << "wrote " << a->out << ": " << p.symmetry.group.name() << ", diameter "
              << p.measures.diameter_mm << " mm, wall " << p.measures.wall_mm << " mm, "
              << p.settings.size() << " settings derived, " << p.grasps.size() << " grasps\n";
    return 0;
  };
}

}  // namespace binpick::cli
