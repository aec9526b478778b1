#include "cloud/depth_image.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <stdexcept>
#include <string>

namespace binpick {

bool isDepthImageFile(const std::filesystem::path& path) {
  std::string e = path.extension().string();
  std::transform(e.begin(), e.end(), e.begin(), [](unsigned char ch) { return std::tolower(ch); });
  return e == ".png" || e == ".tif" || e == ".tiff";
}

CloudPtr loadDepthImage(const std::filesystem::path& path, const Intrinsics& K,
                        double depth_scale_mm) {
  const std::string name = path.string();
  cv::Mat depth;
  try {
    depth = cv::imread(name, cv::IMREAD_ANYDEPTH);
  } catch (const cv::Exception& e) {
    throw std::runtime_error(name + ": not a readable depth image (" + e.what() + ")");
  }
  if (depth.empty())
    throw std::runtime_error(name +
                             ": not a readable PNG or TIFF image (missing, truncated or "
                             "of another format)");
  if (depth.type() != CV_16UC1)
    throw std::runtime_error(name + ": not a 16-bit one-channel depth image (OpenCV type " +
                             std::to_string(depth.type()) +
                             "; a depth image has one 16-bit "
                             "channel)");
  if (depth.cols != K.width || depth.rows != K.height)
    throw std::runtime_error(name + ": the depth image is " + std::to_string(depth.cols) + "x" +
                             std::to_string(depth.rows) +
                             " but the intrinsics (scene.grid "
                             "width, height) say " +
                             std::to_string(K.width) + "x" + std::to_string(K.height));
  if (!depth.isContinuous()) depth = depth.clone();
  return depthToCloud(depth.ptr<std::uint16_t>(0), K, depth_scale_mm);
}

namespace {

template <class T>
CloudPtr backProject(const T* depth, const Intrinsics& K, double scale_mm, double offset_mm) {
  auto cloud = std::make_shared<Cloud>(K.width, K.height, Point(NAN, NAN, NAN));
  cloud->is_dense = false;
  for (int v = 0; v < K.height; ++v) {
    const T* row = depth + static_cast<std::size_t>(v) * static_cast<std::size_t>(K.width);
    for (int u = 0; u < K.width; ++u) {
      const double d = static_cast<double>(row[u]);
      if (d == 0 || !std::isfinite(d)) continue;
      const double z = d * scale_mm + offset_mm;
      cloud->at(u, v) = Point(static_cast<float>((u - K.cx) * z / K.fx),
                              static_cast<float>((v - K.cy) * z / K.fy), static_cast<float>(z));
    }
  }
  return cloud;
}

}  // namespace

CloudPtr depthToCloud(const std::uint16_t* depth, const Intrinsics& K, double scale_mm,
                      double offset_mm) {
  return backProject(depth, K, scale_mm, offset_mm);
}
CloudPtr depthToCloud(const float* depth, const Intrinsics& K, double scale_mm,
                      double offset_mm) {
  return backProject(depth, K, scale_mm, offset_mm);
}

}  // namespace binpick
