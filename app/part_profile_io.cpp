#include "app/part_profile_io.hpp"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cstdio>
#include <map>
#include <regex>
#include <sstream>
#include <stdexcept>

#include "cloud/mesh.hpp"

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
    for (const GraspConfig& g : p.grasps) o << "    - " << graspYaml(g) << "\n";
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

std::string graspYaml(const GraspConfig& g) {
  const auto list = [](const Eigen::Vector3d& v) {
    return std::vector<std::string>{num(v.x()), num(v.y()), num(v.z())};
  };
  YAML::Emitter e;
  e << YAML::Flow << YAML::BeginMap << YAML::Key << "gripper" << YAML::Value << g.gripper
    << YAML::Key << "position_mm" << YAML::Value << list(g.position_mm) << YAML::Key << "approach"
    << YAML::Value << list(g.approach) << YAML::Key << "closing" << YAML::Value << list(g.closing)
    << YAML::Key << "width_mm" << YAML::Value << num(g.width_mm) << YAML::Key << "free_turn"
    << YAML::Value << (g.free_turn ? "true" : "false") << YAML::Key << "priority" << YAML::Value
    << num(g.priority) << YAML::EndMap;
  return e.c_str();
}

namespace {

std::size_t indentOf(const std::string& line) {
  const std::size_t i = line.find_first_not_of(' ');
  return i == std::string::npos ? line.size() : i;
}
bool blankOrComment(const std::string& line) {
  const std::size_t i = line.find_first_not_of(' ');
  return i == std::string::npos || line[i] == '#';
}
std::string dumped(const YAML::Node& n) {
  YAML::Emitter e;
  e << n;
  return e.c_str();
}

}  // namespace

std::string withGraspAdded(const std::string& text, const std::string& file,
                           const GraspConfig& grasp, const std::string& comment) {
  const std::string item = graspYaml(grasp);
  const std::string note = comment.empty() ? "" : "  # " + comment;
  std::vector<std::string> lines;
  {
    std::istringstream in(text);
    for (std::string l; std::getline(in, l);) lines.push_back(l);
  }
  // the top-level `part:` section: its line and the lines up to the next top-level key
  const std::regex part_key(R"(^part:\s*(#.*)?$)"), grasps_key(R"(^(\s+)grasps:\s*(#.*)?$)");
  std::size_t part = lines.size();
  for (std::size_t i = 0; i < lines.size() && part == lines.size(); ++i)
    if (std::regex_match(lines[i], part_key)) part = i;
  if (part == lines.size()) {
    if (!lines.empty() && lines.back().empty()) lines.pop_back();
    lines.push_back("part:");
    lines.push_back("  grasps:");
    lines.push_back("    - " + item + note);
  } else {
    std::size_t end = part + 1, last = part;  // past the section; its last line with content
    for (; end < lines.size(); ++end) {
      if (blankOrComment(lines[end])) continue;
      if (indentOf(lines[end]) == 0) break;
      last = end;
    }
    std::size_t child = 2;  // the section's key indentation
    for (std::size_t i = part + 1; i < end; ++i)
      if (!blankOrComment(lines[i])) {
        child = indentOf(lines[i]);
        break;
      }
    const std::regex inline_list(R"(^\s+grasps:\s*[^\s#].*$)");
    for (std::size_t i = part + 1; i < end; ++i)
      if (indentOf(lines[i]) == child && std::regex_match(lines[i], inline_list))
        throw std::runtime_error(file +
                                 ": part.grasps is written in flow style; add this item "
                                 "to it by hand: " +
                                 item);
    std::size_t key = end;
    std::smatch m;
    for (std::size_t i = part + 1; i < end && key == end; ++i)
      if (std::regex_match(lines[i], m, grasps_key) && m[1].length() == static_cast<long>(child))
        key = i;
    if (key == end) {
      lines.insert(
          lines.begin() + static_cast<long>(last) + 1,
          {std::string(child, ' ') + "grasps:", std::string(child + 2, ' ') + "- " + item + note});
    } else {
      // the list's items: deeper lines, or dashes at the key's own indentation
      std::size_t at = key, dash = child + 2;
      bool first = true;
      for (std::size_t i = key + 1; i < end; ++i) {
        if (blankOrComment(lines[i])) continue;
        const std::size_t ind = indentOf(lines[i]);
        const bool item_line = lines[i].compare(ind, 1, "-") == 0;
        if (ind < child || (ind == child && !item_line)) break;
        if (item_line && first) dash = ind, first = false;
        at = i;
      }
      lines.insert(lines.begin() + static_cast<long>(at) + 1,
                   std::string(dash, ' ') + "- " + item + note);
    }
  }
  std::string out;
  for (const std::string& l : lines) out += l + "\n";
  // the result must be the old file's keys and values plus the one grasp
  const std::string by_hand =
      file +
      ": cannot add the grasp to part.grasps without changing the rest of the file; add "
      "this item to part.grasps by hand: " +
      item;
  try {
    YAML::Node expected = text.find_first_not_of(" \n\t") == std::string::npos
                              ? YAML::Node(YAML::NodeType::Map)
                              : YAML::Clone(YAML::Load(text));
    if (!expected.IsMap()) throw std::runtime_error(file + ": not a YAML map");
    YAML::Node part_node = expected["part"];
    if (!part_node) {
      expected["part"] = YAML::Node(YAML::NodeType::Map);
      part_node = expected["part"];
    }
    if (!part_node.IsMap()) throw std::runtime_error(by_hand);
    YAML::Node list = part_node["grasps"];
    if (!list || list.IsNull()) {
      part_node["grasps"] = YAML::Node(YAML::NodeType::Sequence);
      list = part_node["grasps"];
    }
    if (!list.IsSequence()) throw std::runtime_error(by_hand);
    list.push_back(YAML::Load(item));
    if (dumped(expected) != dumped(YAML::Load(out))) throw std::runtime_error(by_hand);
  } catch (const YAML::Exception& e) {
    throw std::runtime_error(file + ": " + e.what());
  }
  return out;
}

}  // namespace binpick
