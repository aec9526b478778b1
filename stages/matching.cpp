#include "stages/matching.hpp"

#include <cmath>

namespace binpick {

std::shared_ptr<DescriptorIndex> buildDescriptorIndex(const Features& model) {
  auto index = std::make_shared<DescriptorIndex>();
  if (!model.descriptors->empty()) index->setInputCloud(model.descriptors);
  return index;
}

pcl::Correspondences matchDescriptors(const DescriptorIndex& model_index, const Features& scene,
                                      const MatchConfig& config) {
  pcl::Correspondences matches;
  if (!model_index.getInputCloud() || model_index.getInputCloud()->empty()) return matches;
  const int k = std::max(1, config.neighbors);
  pcl::Indices nn(static_cast<std::size_t>(k));
  std::vector<float> d2(static_cast<std::size_t>(k));
  for (std::size_t i = 0; i < scene.descriptors->size(); ++i) {
    const int found = model_index.nearestKSearch((*scene.descriptors)[i], k, nn, d2);
    for (int j = 0; j < found; ++j)
      if (d2[static_cast<std::size_t>(j)] < config.max_squared_distance)
        matches.emplace_back(nn[static_cast<std::size_t>(j)], static_cast<int>(i),
                             d2[static_cast<std::size_t>(j)]);
  }
  return matches;
}

}  // namespace binpick
