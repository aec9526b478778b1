#include "app/model_io.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <stdexcept>

#include "cloud/mesh.hpp"
#include "stages/model.hpp"

namespace binpick {

bool isMeshFile(const std::string& path) {
  std::string ext = std::filesystem::path(path).extension().string();
  for (auto& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  if (ext == ".stl" || ext == ".obj") return true;
  if (ext != ".ply") return false;
  std::ifstream in(path, std::ios::binary);
  std::string line;
  while (std::getline(in, line) && line.rfind("end_header", 0) != 0) {
    if (line.rfind("element face", 0) == 0) {
      long n = 0;
      std::sscanf(line.c_str(), "element face %ld", &n);
      return n > 0;
    }
  }
  return false;
}

Model loadModel(const std::string& path, Units units, const LocalizeConfig& config,
                std::vector<std::string>* warnings) {
  const std::string name = std::filesystem::path(path).filename().string();
  try {
    if (isMeshFile(path)) {
      const Mesh mesh = loadMesh(path, toMillimetres(units));
      const double area = meshArea(mesh);
      const double spacing = config.model.sample_spacing_mm;
      const auto count = static_cast<std::size_t>(
          std::clamp(area / (spacing * spacing), 100.0, static_cast<double>(config.model.max_samples)));
      const SurfaceSample s = sampleSurface(mesh, count, 1);
      if (warnings) {
        auto w = checkExtent(*s.points, units, CloudRole::Model, path);
        warnings->insert(warnings->end(), w.begin(), w.end());
      }
      if (config.model.symmetry == "auto") {
        // Found from the mesh before the model is prepared: the PPF table clusters poses
        // modulo the group.
        const SymmetryFound found = findSymmetry(mesh);
        LocalizeConfig resolved = config;
        resolved.model.symmetry = "group";
        resolved.model.symmetry_group = keysFromSymmetry(found.group);
        resolved.model.near_symmetry_group = keysFromSymmetry(found.near);
        if (warnings && !found.complete) warnings->push_back(path + ": " + found.note);
        Model m = prepareModel(s.points, s.normals, resolved, name);
        m.mesh = std::make_shared<const Mesh>(mesh);
        samplePolishPoints(m, mesh, resolved);
        m.twin_turns = twinTurns(mesh, m.symmetry, m.near_symmetry);
        return m;
      }
      Model m = prepareModel(s.points, s.normals, config, name);
      m.mesh = std::make_shared<const Mesh>(mesh);
      samplePolishPoints(m, mesh, config);
      m.twin_turns = twinTurns(mesh, m.symmetry, m.near_symmetry);
      return m;
    }
    const CloudPtr cloud = loadCloud(path, units, CloudRole::Model, warnings);
    if (config.model.symmetry == "auto" && warnings)
      warnings->push_back(path + ": model.symmetry auto needs a mesh; a cloud model is taken "
                                 "as without symmetry");
    return prepareModel(cloud, nullptr, config, name);
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error(path + ": " + e.what());
  }
}

}  // namespace binpick
