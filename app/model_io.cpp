#include "binpick/model_io.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <stdexcept>

#include "binpick/mesh.hpp"
#include "stages/point_index.hpp"
#include "stages/ppf.hpp"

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
      Model m = prepareModel(s.points, s.normals, config, name);
      m.mesh = std::make_shared<const Mesh>(mesh);
      const double polish = config.model.polish_spacing_mm;
      if (polish > 0 && polish < spacing && config.icp.polish_iterations > 0) {
        // The polish's sample: four random points per polish_spacing^2, thinned to the one
        // nearest each voxel's centre. A random sample alone is clumpy, and on a noise-free part
        // its clumps at the edges of a face held the polish 0.4 deg off the truth.
        const auto dense = static_cast<std::size_t>(
            std::clamp(4.0 * area / (polish * polish), 100.0,
                       4.0 * static_cast<double>(config.model.max_samples)));
        const SurfaceSample p = sampleSurface(mesh, dense, 2);
        std::vector<int> keep = voxelSample(*p.points, *p.normals, polish);
        const double band = config.model.polish_edge_band_mm;
        const double interior = config.model.polish_interior_spacing_mm;
        const bool banded_sample = band > 0 && interior > polish;
        PpfLines own_edges;  // when verification did not need the model's edges
        if (banded_sample && m.edges.size() == 0)
          own_edges = modelEdges(*m.points, *m.normals, config.model.verify_spacing_mm,
                                 config.ppf.edge_angle_deg);
        const PpfLines& edges = m.edges.size() > 0 ? m.edges : own_edges;
        if (banded_sample && edges.size() > 0) {  // no edges: the even sample
          // Dense along the edges, sparse inside the faces (model.polish_edge_band_mm): inside a
          // face the nearest scene point of a model point lies up to half the scene's spacing
          // along the face, a pull that averages out only over many points, while the pose
          // along the face rests on the pull of the points at its edges. On the four suites
          // (bench/RESULTS.md) a band of 2 mm at 0.45 mm, 1.4 mm inside, found 610 parts with 2
          // off, against 605 with 3 off for 0.45 mm everywhere, with a third of the points.
          auto edge_cloud = std::make_shared<Cloud>();
          for (const auto& e : edges.points)
            edge_cloud->push_back(Point(static_cast<float>(e.x()), static_cast<float>(e.y()),
                                        static_cast<float>(e.z())));
          const PointIndex edge_index(edge_cloud);
          const auto near_edge = [&](int i) {
            std::size_t j = 0;
            double d2 = 0;
            return edge_index.nearestWithin(
                (*p.points)[static_cast<std::size_t>(i)].getVector3fMap().cast<double>(),
                band * band, j, d2);
          };
          std::vector<int> banded;
          for (const int i : keep)
            if (near_edge(i)) banded.push_back(i);
          for (const int i : voxelSample(*p.points, *p.normals, interior))
            if (!near_edge(i)) banded.push_back(i);
          std::sort(banded.begin(), banded.end());  // the two lists never share a point
          if (banded.size() >= 10) keep = std::move(banded);
        }
        m.polish_points = std::make_shared<Cloud>(*p.points, keep);
        m.polish_normals = std::make_shared<NormalCloud>(*p.normals, keep);
      }
      return m;
    }
    const CloudPtr cloud = loadCloud(path, units, CloudRole::Model, warnings);
    return prepareModel(cloud, nullptr, config, name);
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error(path + ": " + e.what());
  }
}

}  // namespace binpick
