#include "stages/preprocess.hpp"

#include <pcl/search/kdtree.h>
#include <pcl/segmentation/extract_clusters.h>

namespace binpick {

std::vector<CloudPtr> clusterEuclidean(const Cloud& in, const ClusterConfig& config) {
  std::vector<CloudPtr> clusters;
  if (in.empty()) return clusters;
  auto input = std::make_shared<Cloud>(in);
  if (!config.enabled) {
    if (in.size() >= static_cast<std::size_t>(config.min_points)) clusters.push_back(input);
    return clusters;
  }
  auto tree = std::make_shared<pcl::search::KdTree<Point>>();
  tree->setInputCloud(input);
  std::vector<pcl::PointIndices> indices;
  pcl::EuclideanClusterExtraction<Point> ec;
  ec.setClusterTolerance(config.tolerance_mm);
  ec.setMinClusterSize(config.min_points);
  ec.setMaxClusterSize(config.max_points);
  ec.setSearchMethod(tree);
  ec.setInputCloud(input);
  ec.extract(indices);  // sorted largest first by PCL
  for (const auto& idx : indices) {
    auto c = std::make_shared<Cloud>(*input, idx.indices);
    clusters.push_back(c);
  }
  return clusters;
}

}  // namespace binpick
