// binpick part: a part profile from the part's mesh (its measures, symmetry and settings).
#include <filesystem>
#include <iostream>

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
  };
  auto a = std::make_shared<Args>();
  cmd->add_option("--mesh", a->mesh, "the part's mesh (STL, PLY with faces)")->required();
  cmd->add_option("--out", a->out, "the profile to write (YAML)")->required();
  cmd->add_option("--units", a->units, "unit of the mesh file: mm or m")
      ->check(CLI::IsMember({"mm", "m"}));
  cmd->add_option("--camera", a->camera,
                  "the camera profile whose settings the rules scale (default: config/bin_mm.yaml)");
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
    const fs::path out = fs::absolute(a->out);
    p.model = fs::relative(fs::absolute(a->mesh), out.parent_path()).string();
    writeFileWhole(out, partProfileYaml(p));
    // What was written must read back as a config layer; if not, it is not left behind.
    try {
      loadAppConfig(camera, out.string());
    } catch (...) {
      std::error_code ec;
      fs::remove(out, ec);
      throw;
    }
    std::cout << "wrote " << a->out << ": " << p.symmetry.group.name() << ", diameter "
              << p.measures.diameter_mm << " mm, wall " << p.measures.wall_mm << " mm, "
              << p.settings.size() << " settings derived\n";
    return 0;
  };
}

}  // namespace binpick::cli
