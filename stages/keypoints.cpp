#include "stages/features.hpp"

#include <pcl/filters/uniform_sampling.h>

namespace binpick {

CloudPtr sampleKeypoints(const Cloud& cloud, const KeypointConfig& config) {
  auto out = std::make_shared<Cloud>();
  if (cloud.empty()) return out;
  pcl::UniformSampling<Point> us;
  us.setInputCloud(std::make_shared<Cloud>(cloud));
  us.setRadiusSearch(config.radius_mm);
  us.filter(*out);
  return out;
}

}  // namespace binpick
