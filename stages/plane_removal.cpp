#include <pcl/ModelCoefficients.h>
#include <pcl/segmentation/sac_segmentation.h>

#include <algorithm>
#include <cmath>

#include "stages/preprocess.hpp"

namespace binpick {

CloudPtr offPlanes(const Cloud& in, const std::vector<Eigen::Vector4d>& planes,
                   double distance_mm) {
  // PCL's selectWithinDistance: the normal is unit length.
  auto rest = std::make_shared<Cloud>();
  rest->reserve(in.size());
  for (const auto& p : in) {
    const Eigen::Vector3d q = p.getVector3fMap().cast<double>();
    if (std::none_of(planes.begin(), planes.end(), [&](const Eigen::Vector4d& plane) {
          return std::abs(plane.head<3>().dot(q) + plane.w()) <= distance_mm;
        }))
      rest->push_back(p);
  }
  return rest;
}

PlaneRemovalResult removePlanes(const Cloud& in, const PlaneConfig& config) {
  PlaneRemovalResult result;
  result.cloud = std::make_shared<Cloud>(in);
  if (!config.enabled) return result;
  for (int i = 0; i < config.max_planes && result.cloud->size() >= 3; ++i) {
    const Cloud& cloud = *result.cloud;
    // RANSAC on every stride-th point (all of them without sample_points).
    const auto sample_points = static_cast<std::size_t>(std::max(config.sample_points, 0));
    const std::size_t stride =
        sample_points > 0 ? (cloud.size() + sample_points - 1) / sample_points : 1;
    CloudConstPtr sample = result.cloud;
    if (stride > 1) {
      auto s = std::make_shared<Cloud>();
      s->reserve(cloud.size() / stride + 1);
      for (std::size_t k = 0; k < cloud.size(); k += stride) s->push_back(cloud[k]);
      sample = s;
    }
    pcl::SACSegmentation<Point> seg;
    seg.setOptimizeCoefficients(true);
    seg.setModelType(pcl::SACMODEL_PLANE);
    seg.setMethodType(pcl::SAC_RANSAC);
    seg.setDistanceThreshold(config.distance_mm);
    seg.setMaxIterations(config.max_iterations);
    seg.setInputCloud(sample);
    pcl::PointIndices inliers;
    pcl::ModelCoefficients coefficients;
    seg.segment(inliers, coefficients);
    if (coefficients.values.size() != 4) break;
    const Eigen::Vector4d plane(coefficients.values[0], coefficients.values[1],
                                coefficients.values[2], coefficients.values[3]);
    auto rest = offPlanes(cloud, {plane}, config.distance_mm);
    const std::size_t removed = cloud.size() - rest->size();
    if (static_cast<double>(removed) < config.min_fraction * static_cast<double>(cloud.size()))
      break;
    result.planes.push_back(plane);
    result.cloud = rest;
  }
  return result;
}

}  // namespace binpick
