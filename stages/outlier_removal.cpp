#include "stages/preprocess.hpp"

#include <pcl/filters/statistical_outlier_removal.h>

namespace binpick {

CloudPtr removeOutliers(const Cloud& in, const OutlierConfig& config) {
  auto input = std::make_shared<Cloud>(in);
  if (!config.enabled || in.size() <= static_cast<std::size_t>(config.mean_k)) return input;
  auto out = std::make_shared<Cloud>();
  pcl::StatisticalOutlierRemoval<Point> sor;
  sor.setInputCloud(input);
  sor.setMeanK(config.mean_k);
  sor.setStddevMulThresh(config.stddev_mult);
  sor.filter(*out);
  return out;
}

}  // namespace binpick
