#pragma once
/// \file cloud_io.hpp
/// Loading and saving point clouds with declared units. Inside binpick everything is in mm;
/// a file's unit is declared by the caller (`--units m|mm`) and converted on load.

#include "cloud/types.hpp"

#include <filesystem>
#include <string>
#include <vector>

namespace binpick {

enum class Units { Millimetres, Metres };

/// "mm" or "m"; throws std::invalid_argument otherwise.
Units parseUnits(const std::string& s);
/// Multiplier from the unit to millimetres.
double toMillimetres(Units u);

/// Kind of thing being loaded, for the plausibility check of its extent.
enum class CloudRole { Model, Scene };

/// Loads a PCD or PLY cloud (x y z; other fields ignored), keeping its organization and NaNs,
/// and scales it to mm. Throws std::runtime_error naming the file for a missing, unreadable,
/// truncated or empty file. When the extent of the finite points is implausible for the
/// declared unit (a model under 5 or over 5000 of it, a scene over 50 m or under 5 mm), a
/// warning saying so is appended to `warnings`.
CloudPtr loadCloud(const std::filesystem::path& path, Units units, CloudRole role,
                   std::vector<std::string>* warnings = nullptr);

/// The plausibility check alone (cloud already in mm, `declared` is what the user said).
std::vector<std::string> checkExtent(const Cloud& cloud_mm, Units declared, CloudRole role,
                                     const std::string& name);

/// Writes a binary-compressed PCD. Throws std::runtime_error on failure.
void saveCloud(const Cloud& cloud, const std::filesystem::path& path);

}  // namespace binpick
