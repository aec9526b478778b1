#include "app/part_profile_io.hpp"

#include <algorithm>
#include <cstdio>

#include "cloud/mesh.hpp"
#include <map>
#include <sstream>

namespace binpick {

namespace {

std::string num(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.6g", v);
  return b;
}
std::string vec(const Eigen::Vector3d& v) {
  return "[" + num(v.x()) + ", " + num(v.y()) + ", " + num(v.z()) + "]";
}
// A YAML line with its comment aligned at column 44.
std::string line(const std::string& text, const std::string& comment) {
  std::string s = text;
  if (!comment.empty()) {
    if (s.size() < 44) s.resize(44, ' ');
    else s += "  ";
    s += "# " + comment;
  }
  return s + "\n";
}

}  // namespace

PartProfile makePartProfile(const Mesh& mesh, const std::string& units, LocalizeConfig& config,
                            std::vector<std::string>* warnings) {
  PartProfile p;
  p.units = units;
  p.measures = measurePart(mesh);
  const MeshVerdict verdict = judgeMesh(p.measures, units);
  if (warnings) warnings->insert(warnings->end(), verdict.warnings.begin(), verdict.warnings.end());
  if (!verdict.error.empty()) throw std::invalid_argument(verdict.error);
  p.symmetry = findSymmetry(mesh);
  if (!p.symmetry.complete && warnings) warnings->push_back(p.symmetry.note);
  // The PPF table of the part as the localization will build it, for its cells' crowding.
  const double spacing = config.model.sample_spacing_mm;
  const auto count = static_cast<std::size_t>(std::clamp(
      p.measures.area_mm2 / (spacing * spacing), 100.0, static_cast<double>(config.model.max_samples)));
  const SurfaceSample sample = sampleSurface(mesh, count, 1);
  PpfConfig ppf = config.ppf;  // with the step the rules give, for the table's cells
  ppf.sampling_fraction = partSamplingFraction(p.measures, config);
  const auto table = buildPpfModel(*sample.points, *sample.normals, p.measures.diameter_mm, ppf);
  p.settings = derivePartSettings(p.measures, p.symmetry.group, config, table->points->size(),
                                  &table->pairs);
  config.model.near_symmetry_group = keysFromSymmetry(p.symmetry.near);
  return p;
}

std::string partProfileYaml(const PartProfile& p) {
  const PartMeasures& m = p.measures;
  const SymmetryGroup& g = p.symmetry.group;
  std::ostringstream o;
  o << "# binpick part profile, written by `binpick part` from the part's mesh. Use it as\n"
       "# `part.profile:` in a cell config or `binpick locate --part`. Every setting below follows\n"
       "# from the part's measures by the rule in its comment (stages/part_profile.cpp), the\n"
       "# camera's values from " << (p.camera_profile.empty() ? "the defaults" : p.camera_profile)
    << ";\n# edit any of them, the symmetry included, and the file is still read as written.\n#\n";
  o << "# measures: area " << num(m.area_mm2) << " mm^2, volume " << num(m.volume_mm3)
    << " mm^3, diameter " << num(m.diameter_mm) << " mm,\n#   extents " << num(m.extents.x())
    << " x " << num(m.extents.y()) << " x " << num(m.extents.z()) << " mm (principal axes), wall "
    << num(m.wall_mm) << " mm (10th percentile),\n#   flat faces " << num(100 * m.flat_fraction)
    << " % of the area (largest " << num(m.largest_flat_mm2) << " mm^2), " << m.triangles
    << " triangles" << (m.closed() ? ", closed" : ", NOT closed") << "\n";
  o << "# symmetry: " << g.name() << "; " << p.symmetry.note << " (largest deviation "
    << num(p.symmetry.deviation_mm) << " mm)\n";
  o << "part:\n"
    << line("  model: " + p.model, "the mesh, relative to this file")
    << line("  units: " + p.units, "unit of the mesh file");
  if (!p.grasps.empty()) {
    o << "  # " << p.grasp_rule << "\n  grasps:\n";
    for (const GraspConfig& g : p.grasps)
      o << "    - {gripper: " << g.gripper << ", position_mm: " << vec(g.position_mm)
        << ", approach: " << vec(g.approach) << ", free_turn: " << (g.free_turn ? "true" : "false")
        << ", priority: " << num(g.priority) << "}\n";
  }
  // The derived keys, grouped by section, in the order they were derived.
  std::vector<std::string> order;
  std::map<std::string, std::vector<const DerivedSetting*>> by_section;
  for (const auto& s : p.settings) {
    const std::string section = s.key.substr(0, s.key.find('.'));
    if (!by_section.count(section)) order.push_back(section);
    by_section[section].push_back(&s);
  }
  o << "localize:\n";
  for (const auto& section : order) {
    o << "  " << section << ":\n";
    for (const auto* s : by_section[section])
      o << line("    " + s->key.substr(s->key.find('.') + 1) + ": " + num(s->value), s->rule);
    if (section == "model") {
      o << line(std::string("    symmetry: ") + (g.trivial() ? "none" : "group"),
                "found from the mesh (stages/symmetry.hpp)");
      o << "    symmetry_group:\n"
        << line("      axis: " + vec(g.axis), "main axis, model frame")
        << line("      center: " + vec(g.center), "the point every symmetry fixes, mm")
        << line("      order: " + std::to_string(g.order),
                "0: every turn; n: every 1/n turn; 1: none about the axis")
        << line(std::string("      flip: ") + (g.flip ? "true" : "false"),
                "also the same turned over (a half turn about flip_axis)")
        << line("      flip_axis: " + vec(g.flip_axis), "perpendicular to axis");
      const SymmetryGroup& n = p.symmetry.near;
      o << "    near_symmetry_group:" << (n.trivial() ? "                      # none found\n" : "\n")
        << line("      axis: " + vec(n.axis), "")
        << line("      center: " + vec(n.center), "")
        << line("      order: " + std::to_string(n.order), "")
        << line(std::string("      flip: ") + (n.flip ? "true" : "false"), "")
        << line("      flip_axis: " + vec(n.flip_axis), "");
    }
  }
  return o.str();
}

}  // namespace binpick
