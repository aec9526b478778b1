#include "stages/preprocess.hpp"

#include <pcl/filters/crop_box.h>
#include <pcl/filters/filter.h>

namespace binpick {

CloudPtr cropBox(const Cloud& in, const CropBoxConfig& config) {
  auto out = std::make_shared<Cloud>();
  if (in.empty()) return out;
  auto input = std::make_shared<Cloud>(in);
  input->is_dense = false;  // never trust the flag: PCL skips its finiteness checks on dense clouds
  if (!config.enabled) {
    pcl::Indices kept;
    pcl::removeNaNFromPointCloud(*input, *out, kept);
    return out;
  }
  pcl::CropBox<Point> crop;
  crop.setInputCloud(input);
  crop.setMin(Eigen::Vector4f(config.min.cast<float>().x(), config.min.cast<float>().y(),
                              config.min.cast<float>().z(), 1.0f));
  crop.setMax(Eigen::Vector4f(config.max.cast<float>().x(), config.max.cast<float>().y(),
                              config.max.cast<float>().z(), 1.0f));
  crop.filter(*out);  // CropBox skips non-finite points when not keeping the organization
  out->is_dense = true;
  return out;
}

}  // namespace binpick
