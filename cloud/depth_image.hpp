#pragma once
/// \file depth_image.hpp
/// A 16-bit depth image (PNG or TIFF, as camera software exports depth maps) as an organized
/// cloud: pixel (u, v) with count d > 0 becomes z = d * depth_scale_mm, x = (u - cx) z / fx,
/// y = (v - cy) z / fy; a count of 0 is no return (NaN).

#include <cstdint>
#include <filesystem>

#include "cloud/types.hpp"

namespace binpick {

/// True for the extensions loadDepthImage reads (.png, .tif, .tiff, any case).
bool isDepthImageFile(const std::filesystem::path& path);

/// Reads `path` with OpenCV (IMREAD_ANYDEPTH) and back-projects it through `K`. Throws
/// std::runtime_error naming the file when it cannot be read, is not a one-channel 16-bit
/// image, or its size is not K.width x K.height.
CloudPtr loadDepthImage(const std::filesystem::path& path, const Intrinsics& K,
                        double depth_scale_mm);

/// The back-projection of a depth map of K.width x K.height values, row-major: value d becomes
/// z = d * scale_mm + offset_mm (x, y as above); 0 and non-finite values are no return (NaN).
/// Counts from a depth image or a GenICam Coord3D_C16 / Mono16 stream, floats from
/// Coord3D_C32f.
CloudPtr depthToCloud(const std::uint16_t* depth, const Intrinsics& K, double scale_mm,
                      double offset_mm = 0);
CloudPtr depthToCloud(const float* depth, const Intrinsics& K, double scale_mm,
                      double offset_mm = 0);

}  // namespace binpick
