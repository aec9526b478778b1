#include "stages/localize.hpp"

#include <pcl/filters/voxel_grid.h>

namespace binpick {

CloudPtr downsampleVoxel(const Cloud& in, const VoxelConfig& config) {
  auto input = std::make_shared<Cloud>(in);
  if (config.leaf_mm <= 0 || in.empty()) return input;
  auto out = std::make_shared<Cloud>();
  pcl::VoxelGrid<Point> grid;
  const auto leaf = static_cast<float>(config.leaf_mm);
  grid.setInputCloud(input);
  grid.setLeafSize(leaf, leaf, leaf);
  grid.filter(*out);
  return out;
}

}  // namespace binpick
