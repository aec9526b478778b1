#include <limits>

#include "stages/preprocess.hpp"

namespace binpick {

CloudPtr cropBox(const Cloud& in, const CropBoxConfig& config, bool keep_organized) {
  if (keep_organized && in.isOrganized()) {
    auto out = std::make_shared<Cloud>(in);
    out->is_dense = false;
    const Eigen::Array3f lo = config.min.cast<float>().array(),
                         hi = config.max.cast<float>().array();
    const float nan = std::numeric_limits<float>::quiet_NaN();
    for (Point& p : *out) {
      if (!pcl::isFinite(p)) {
        p.x = p.y = p.z = nan;
        continue;
      }
      if (!config.enabled) continue;
      const Eigen::Array3f q = p.getArray3fMap();
      if ((q < lo).any() || (q > hi).any()) p.x = p.y = p.z = nan;
    }
    return out;
  }
  // One pass over the grid: finite and (when enabled) inside the closed box, as pcl::CropBox
  // without a transform keeps them; the is_dense flag of the input is never trusted.
  auto out = std::make_shared<Cloud>();
  out->reserve(in.size() / 2);
  const Eigen::Array3f lo = config.min.cast<float>().array(), hi = config.max.cast<float>().array();
  for (const Point& p : in) {
    if (!pcl::isFinite(p)) continue;
    if (config.enabled) {
      const Eigen::Array3f q = p.getArray3fMap();
      if ((q < lo).any() || (q > hi).any()) continue;
    }
    out->push_back(p);
  }
  out->is_dense = true;
  return out;
}

}  // namespace binpick
