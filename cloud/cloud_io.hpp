#pragma once
/// \file cloud_io.hpp
/// Loading and saving point clouds with declared units. Inside binpick everything is in mm;
/// a file's unit is declared by the caller (`--units m|mm`) and converted on load.

#include "cloud/types.hpp"

#include <pcl/PCLPointCloud2.h>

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

/// Holds the counts a PCD (POINTS, WIDTH x HEIGHT), PLY (each element's count) or binary STL
/// (the triangle count) header gives against the file's size, before anything is allocated for
/// them: each item needs at least so many bytes (binary: its size; ASCII: a digit and a separator
/// per value; LZF-compressed PCD: 1/88 of its size). Throws std::runtime_error naming the file
/// and the counts when the file is too short for them. Other extensions pass unchecked.
void checkHeaderCounts(const std::filesystem::path& path);

/// Writes `blob` as a binary-compressed PCD, encoded in memory and written through
/// core/file_write.hpp writeFileWhole. Throws std::runtime_error naming the file.
void savePcd(const pcl::PCLPointCloud2& blob, const std::filesystem::path& path,
             const Eigen::Vector4f& origin = Eigen::Vector4f::Zero(),
             const Eigen::Quaternionf& orientation = Eigen::Quaternionf::Identity());

/// Writes a binary-compressed PCD with savePcd. Throws std::runtime_error naming the file.
void saveCloud(const Cloud& cloud, const std::filesystem::path& path);

}  // namespace binpick
