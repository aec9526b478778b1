/// \file point_index.cpp
#include "stages/point_index.hpp"

#include <nanoflann.hpp>
#include <vector>

namespace binpick {

struct PointIndex::Impl {
  /// nanoflann's dataset interface over the finite points.
  struct Points {
    std::vector<Eigen::Vector3f> p;
    std::size_t kdtree_get_point_count() const { return p.size(); }
    float kdtree_get_pt(std::size_t i, std::size_t dim) const {
      return p[i][static_cast<Eigen::Index>(dim)];
    }
    template <class Box>
    bool kdtree_get_bbox(Box&) const {
      return false;  // let nanoflann compute it
    }
  };
  using Tree = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<float, Points>,
                                                   Points, 3, std::size_t>;
  Points points;
  std::vector<std::size_t> original;  ///< index in the source cloud of each finite point
  std::unique_ptr<Tree> tree;
};

PointIndex::PointIndex(const CloudConstPtr& cloud) {
  if (!cloud || cloud->empty()) return;
  auto impl = std::make_shared<Impl>();
  impl->points.p.reserve(cloud->size());
  impl->original.reserve(cloud->size());
  for (std::size_t i = 0; i < cloud->size(); ++i) {
    const auto v = (*cloud)[i].getVector3fMap();
    if (!v.allFinite()) continue;
    impl->points.p.emplace_back(v);
    impl->original.push_back(i);
  }
  if (impl->points.p.empty()) return;
  impl->tree =
      std::make_unique<Impl::Tree>(3, impl->points, nanoflann::KDTreeSingleIndexAdaptorParams(10));
  impl->tree->buildIndex();
  impl_ = std::move(impl);
}

bool PointIndex::nearest(const Eigen::Vector3d& q, std::size_t& index,
                         double& squared_distance) const {
  if (!impl_) return false;
  const float query[3] = {static_cast<float>(q.x()), static_cast<float>(q.y()),
                          static_cast<float>(q.z())};
  std::size_t i = 0;
  float d2 = 0;
  if (impl_->tree->knnSearch(query, 1, &i, &d2) != 1) return false;
  index = impl_->original[i];
  squared_distance = d2;
  return true;
}

std::size_t PointIndex::nearestK(const Eigen::Vector3f& q, std::size_t k, std::size_t* indices,
                                 float* squared_distances) const {
  if (!impl_ || k == 0) return 0;
  const std::size_t n = impl_->tree->knnSearch(q.data(), k, indices, squared_distances);
  for (std::size_t i = 0; i < n; ++i) indices[i] = impl_->original[indices[i]];
  return n;
}

std::size_t PointIndex::within(const Eigen::Vector3f& q, float squared_radius,
                               std::vector<std::pair<std::size_t, float>>& found) const {
  found.clear();
  if (!impl_) return 0;
  // L2_Simple works on squared distances: the radius it takes is squared too.
  impl_->tree->radiusSearch(q.data(), squared_radius, found, nanoflann::SearchParams(32, 0, false));
  for (auto& f : found) f.first = impl_->original[f.first];
  return found.size();
}

bool PointIndex::empty() const { return !impl_; }

}  // namespace binpick
