#include "stages/preprocess.hpp"

#include <pcl/ModelCoefficients.h>
#include <pcl/filters/extract_indices.h>
#include <pcl/segmentation/sac_segmentation.h>

namespace binpick {

PlaneRemovalResult removePlanes(const Cloud& in, const PlaneConfig& config) {
  PlaneRemovalResult result;
  result.cloud = std::make_shared<Cloud>(in);
  if (!config.enabled) return result;
  for (int i = 0; i < config.max_planes && result.cloud->size() >= 3; ++i) {
    pcl::SACSegmentation<Point> seg;
    seg.setOptimizeCoefficients(true);
    seg.setModelType(pcl::SACMODEL_PLANE);
    seg.setMethodType(pcl::SAC_RANSAC);
    seg.setDistanceThreshold(config.distance_mm);
    seg.setMaxIterations(config.max_iterations);
    seg.setInputCloud(result.cloud);
    auto inliers = std::make_shared<pcl::PointIndices>();
    pcl::ModelCoefficients coefficients;
    seg.segment(*inliers, coefficients);
    if (inliers->indices.size() <
            config.min_fraction * static_cast<double>(result.cloud->size()) ||
        coefficients.values.size() != 4)
      break;
    result.planes.emplace_back(coefficients.values[0], coefficients.values[1],
                               coefficients.values[2], coefficients.values[3]);
    pcl::ExtractIndices<Point> extract;
    extract.setInputCloud(result.cloud);
    extract.setIndices(inliers);
    extract.setNegative(true);
    auto rest = std::make_shared<Cloud>();
    extract.filter(*rest);
    result.cloud = rest;
  }
  return result;
}

}  // namespace binpick
