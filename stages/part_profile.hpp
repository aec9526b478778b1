#pragma once
/// \file part_profile.hpp
/// A part's own measures, taken from its mesh, and the localization settings that follow from
/// them (`binpick part` writes both into a part profile). Every size-dependent setting is a
/// rule in the part's measures and the camera's point spacing, stated beside it in
/// derivePartSettings, so a part nobody here has seen gets settings by the same rules.

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "cloud/types.hpp"
#include "stages/localize.hpp"
#include "stages/symmetry.hpp"

namespace binpick {

/// What the mesh says about the part, and what is wrong with it.
struct PartMeasures {
  double area_mm2 = 0;
  double volume_mm3 = 0;   ///< signed: negative when the faces are wound inwards
  double diameter_mm = 0;  ///< bounding-box diagonal (as Model::diameter)
  Eigen::Vector3d extents = Eigen::Vector3d::Zero();  ///< along the principal axes, largest first
  /// Local wall thickness: from sample points inwards along the normal to the next face, the
  /// 10th percentile (the thin walls, which limit the normal and outline scales).
  double wall_mm = 0;
  double flat_fraction = 0;     ///< of the area, on planar faces of at least 1 % of it
  double largest_flat_mm2 = 0;  ///< the largest planar face
  std::size_t triangles = 0;
  std::size_t open_edges = 0;       ///< edges used by one triangle only
  std::size_t misdirected_edges = 0;  ///< edges two triangles run the same way (flipped faces)
  std::size_t nonmanifold_edges = 0;  ///< edges used by more than two triangles
  bool closed() const { return open_edges == 0 && nonmanifold_edges == 0; }
};

/// Measures a mesh (model frame, mm). Throws std::invalid_argument for a mesh without
/// triangles or area.
PartMeasures measurePart(const Mesh& mesh);

/// What makes a mesh unusable as a part model ("" when fine), and what only deserves a warning:
/// an inverted or inconsistently wound mesh, or a size that says the file is in metres, is an
/// error; open or non-manifold edges are a warning (sampling and symmetry still work, the
/// synthetic camera's inside test does not).
struct MeshVerdict {
  std::string error;
  std::vector<std::string> warnings;
};
MeshVerdict judgeMesh(const PartMeasures& m, const std::string& declared_units);

/// One setting written into a part profile: the dotted key under `localize`, its value, and the
/// rule it came from (the profile's comment).
struct DerivedSetting {
  std::string key;
  double value = 0;
  std::string rule;
};

/// The size-dependent localization settings of a part: sets them in `config` (which holds the
/// camera's settings: subsample.target_spacing_mm is the scene's point spacing, s) and returns
/// each with its rule. `ppf_points` is the number of model points the PPF table samples at
/// sampling_fraction x diameter (prepareModel's count; 0: estimated as area / step^2).
/// `ppf_cell_pairs`, when given, is the PPF table's pair count per feature cell (PpfModel::pairs
/// of the part's table): the crowded-cell caps then follow from its distribution.
/// Throws std::invalid_argument when the spacing s is 0 (no camera spacing to scale by).
std::vector<DerivedSetting> derivePartSettings(
    const PartMeasures& m, const SymmetryGroup& symmetry, LocalizeConfig& config,
    std::size_t ppf_points = 0, const std::vector<std::uint32_t>* ppf_cell_pairs = nullptr);

/// The PPF sampling fraction derivePartSettings gives the part: the camera's fraction of the
/// diameter (Drost et al. 2010: 5 %), but at most a quarter of the middle extent across, so that
/// a long thin part keeps a few samples across its width; rounded to 1e-4.
double partSamplingFraction(const PartMeasures& m, const LocalizeConfig& camera);

/// The smallest cap on a PPF cell's pair count that leaves out at most `fraction` of all pairs
/// (the most crowded cells first).
std::uint32_t ppfCapLeavingOut(const std::vector<std::uint32_t>& cell_pairs, double fraction);
/// The fraction of all pairs in cells with more than `cap` pairs.
double ppfFractionAbove(const std::vector<std::uint32_t>& cell_pairs, std::uint32_t cap);

}  // namespace binpick
