#include "stages/preprocess.hpp"

namespace binpick {

CloudPtr cropBox(const Cloud& in, const CropBoxConfig& config) {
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
