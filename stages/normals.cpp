#include "stages/features.hpp"

#include <pcl/features/normal_3d_omp.h>
#include <pcl/search/kdtree.h>

namespace binpick {

NormalCloudPtr estimateNormals(const Cloud& cloud, const NormalConfig& config) {
  auto normals = std::make_shared<NormalCloud>();
  if (cloud.empty()) return normals;
  auto input = std::make_shared<Cloud>(cloud);
  pcl::NormalEstimationOMP<Point, pcl::Normal> ne(static_cast<unsigned>(std::max(1, config.threads)));
  ne.setInputCloud(input);
  ne.setSearchMethod(std::make_shared<pcl::search::KdTree<Point>>());
  if (config.k_neighbors > 0)
    ne.setKSearch(config.k_neighbors);
  else
    ne.setRadiusSearch(config.radius_mm);
  ne.setViewPoint(static_cast<float>(config.viewpoint.x()), static_cast<float>(config.viewpoint.y()),
                  static_cast<float>(config.viewpoint.z()));
  ne.compute(*normals);
  return normals;
}

}  // namespace binpick
