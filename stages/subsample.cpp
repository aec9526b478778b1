#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "stages/preprocess.hpp"

namespace binpick {

double gridSpacing(const Cloud& in) {
  if (!in.isOrganized() || in.width < 2) return 0;
  std::vector<float> d;
  const std::size_t row_step = std::max<std::size_t>(1, in.height / 64);
  for (std::size_t v = 0; v < in.height; v += row_step)
    for (std::size_t u = 0; u + 1 < in.width; ++u) {
      const Point& a = in.at(static_cast<int>(u), static_cast<int>(v));
      const Point& b = in.at(static_cast<int>(u + 1), static_cast<int>(v));
      if (pcl::isFinite(a) && pcl::isFinite(b))
        d.push_back((a.getVector3fMap() - b.getVector3fMap()).norm());
    }
  if (d.empty()) return 0;
  std::nth_element(d.begin(), d.begin() + static_cast<long>(d.size() / 2), d.end());
  return d[d.size() / 2];
}

int subsampleFactor(const Cloud& in, const SubsampleConfig& config) {
  if (!(config.target_spacing_mm > 0)) return 1;
  const double spacing = gridSpacing(in);
  if (!(spacing > 0)) return 1;
  const int f = static_cast<int>(std::lround(config.target_spacing_mm / spacing));
  return std::clamp(f, 1, 16);
}

CloudConstPtr subsampleGrid(const CloudConstPtr& in, const SubsampleConfig& config) {
  if (!in) return in;
  const int f = subsampleFactor(*in, config);
  if (f < 2) return in;
  const std::size_t w = in->width / static_cast<std::size_t>(f);
  const std::size_t h = in->height / static_cast<std::size_t>(f);
  auto out = std::make_shared<Cloud>(static_cast<std::uint32_t>(w), static_cast<std::uint32_t>(h));
  out->is_dense = false;
  out->header = in->header;
  // Pixel (f u, f v): a regular grid, as a camera's subsampling mode gives it, and each point as
  // measured (an average would mix two surfaces at a depth jump).
  tbb::parallel_for(std::size_t{0}, h, [&](std::size_t v) {
    for (std::size_t u = 0; u < w; ++u)
      out->at(static_cast<int>(u), static_cast<int>(v)) =
          in->at(static_cast<int>(u) * f, static_cast<int>(v) * f);
  });
  return out;
}

}  // namespace binpick
