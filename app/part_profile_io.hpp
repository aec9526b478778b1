#pragma once
/// \file part_profile_io.hpp
/// A part profile as a file: what `binpick part` writes and every command reads as a config
/// layer (part.profile in a cell config, binpick locate --part). It holds the part's model, its
/// symmetry and the settings derived from its measures (stages/part_profile.hpp), each with the
/// rule it came from as a comment, and the measures themselves as comments.

#include <string>
#include <vector>

#include "stages/grasp.hpp"
#include "stages/part_profile.hpp"

namespace binpick {

struct PartProfile {
  std::string model;        ///< the mesh, relative to the profile's folder
  std::string units = "mm";
  PartMeasures measures;
  SymmetryFound symmetry;
  std::vector<DerivedSetting> settings;
  std::string camera_profile;  ///< the profile the camera's settings came from (a comment)
  /// Grasps generated from the mesh (cupGrasps) and the rule they came from (a comment).
  std::vector<GraspConfig> grasps;
  std::string grasp_rule;
};

/// Measures `mesh`, judges it (a MeshVerdict error throws std::invalid_argument), finds its
/// symmetry and derives its settings into `config` (which holds the camera's): what binpick part
/// writes, and what the benchmark's part suites localize with. Warnings go to `warnings`.
PartProfile makePartProfile(const Mesh& mesh, const std::string& units, LocalizeConfig& config,
                            std::vector<std::string>* warnings = nullptr);

/// The profile's YAML text (a config layer: part.model, part.units and localize keys).
std::string partProfileYaml(const PartProfile& p);

/// `grasp` as one YAML flow map, `{gripper: cup, position_mm: [...], ...}`, as part.grasps
/// holds it.
std::string graspYaml(const GraspConfig& grasp);

/// The text of a part profile (or any config layer) `text`, read from `file`, with `grasp`
/// appended to part.grasps, the rest kept as written (its comments and its edits): the grasp
/// goes in as one flow-map line, with `comment`, after the list's last item, or as a new
/// `grasps:` list at the end of the `part:` section (a new `part:` section when there is none).
/// The result is read back and must hold the same keys and values as `text` plus the grasp;
/// when it does not (a part section or a grasps list in flow style), std::runtime_error names
/// the file and the line to add by hand.
std::string withGraspAdded(const std::string& text, const std::string& file,
                           const GraspConfig& grasp, const std::string& comment);

}  // namespace binpick
