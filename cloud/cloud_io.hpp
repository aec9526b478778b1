#pragma once
/// \file cloud_io.hpp
/// Loading and saving point clouds with declared units. Inside binpick everything is in mm;
/// a file's unit is declared by the caller (`--units m|mm`) and converted on load.

#include "cloud/regrid.hpp"
#include "cloud/types.hpp"

#include <pcl/PCLPointCloud2.h>

#include <filesystem>
#include <optional>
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

/// Loads a cloud and scales it to mm: PCD (ascii, binary, binary_compressed; PCL's reader), PLY
/// (ascii, binary of either endian, coordinates of any scalar type; cloud/ply_read.hpp) with
/// whatever other fields they carry (ignored), or, for a scene, a 16-bit depth image (PNG,
/// TIFF; cloud/depth_image.hpp) through the intrinsics and depth scale of `grid` (the unit is
/// then depth_scale_mm's, not `units`). Organization and NaNs are kept. An unorganized scene is
/// put onto its camera grid (cloud/regrid.hpp regridCloud, the intrinsics of `grid` or
/// estimated, a warning saying which) so that it loads organized like a camera's own cloud; a
/// cloud that cannot be placed on one is refused. `intrinsics`, when given, receives the grid's
/// intrinsics when they are known (regridded, a depth image, or `grid`'s matching the size).
///
/// Throws std::runtime_error naming the file for a missing, unreadable, truncated or empty
/// file, a point with an infinite coordinate or only some coordinates NaN (NaN NaN NaN is a
/// pixel without return), a depth image without intrinsics or of another size. When the extent
/// of the finite points is implausible for the declared unit (a model under 5 or over 5000 of
/// it, a scene over 50 m or under 5 mm), a warning saying so is appended to `warnings`.
CloudPtr loadCloud(const std::filesystem::path& path, Units units, CloudRole role,
                   std::vector<std::string>* warnings = nullptr, const SceneGridConfig& grid = {},
                   std::optional<Intrinsics>* intrinsics = nullptr);

/// True for the file types loadCloud reads for a scene (.pcd, .ply, .png, .tif, .tiff).
bool isSceneFile(const std::filesystem::path& path);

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
