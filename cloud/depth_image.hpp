#pragma once
/// \file depth_image.hpp
/// A 16-bit depth image (PNG or TIFF, as camera software exports depth maps) as an organized
/// cloud: pixel (u, v) with count d > 0 becomes z = d * depth_scale_mm, x = (u - cx) z / fx,
/// y = (v - cy) z / fy; a count of 0 is no return (NaN).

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

}  // namespace binpick
