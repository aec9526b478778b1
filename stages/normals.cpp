#include <pcl/common/centroid.h>
#include <pcl/features/normal_3d.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <optional>

#include "stages/features.hpp"
#include "stages/pixel_grid.hpp"
#include "stages/point_index.hpp"

namespace binpick {

// PCL's NormalEstimation (the plane of the neighbourhood's covariance, Rusu 2009 sec. 4.3, and
// the normal turned towards the viewpoint), with the neighbours from pixel windows of the camera
// grid or a nanoflann k-d tree, and the points spread over TBB instead of OpenMP: the same
// neighbourhoods and the same formula, without a second thread pool inside the graph's parallel
// nodes.
NormalCloudPtr estimateNormals(const Cloud& cloud, const NormalConfig& config,
                               const std::optional<Intrinsics>& grid) {
  auto normals = std::make_shared<NormalCloud>();
  if (cloud.empty()) return normals;
  normals->resize(cloud.size());
  normals->width = cloud.width;
  normals->height = cloud.height;
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const float r2 = static_cast<float>(config.radius_mm * config.radius_mm);
  const auto k = static_cast<std::size_t>(std::max(0, config.k_neighbors));
  const Eigen::Vector3f vp = config.viewpoint.cast<float>();
  constexpr int max_half = 48;
  std::optional<PixelGrid> pixels;
  if (grid) {
    pixels.emplace(cloud, *grid);
    if (!pixels->ok()) pixels.reset();
  }
  // As pcl::NormalEstimation::computePointNormal: mean and covariance of the neighbourhood (in
  // index order, whichever search found it), its smallest eigenvector and the curvature.
  const auto compute = [&](std::size_t i, pcl::Indices& nn) {
    auto& out = (*normals)[i];
    std::sort(nn.begin(), nn.end());
    Eigen::Matrix3f cov;
    Eigen::Vector4f centroid;
    if (nn.size() < 3 || pcl::computeMeanAndCovarianceMatrix(cloud, nn, cov, centroid) == 0) {
      out.normal_x = out.normal_y = out.normal_z = out.curvature = nan;
      return;
    }
    float nx, ny, nz, curvature;
    pcl::solvePlaneParameters(cov, nx, ny, nz, curvature);
    pcl::flipNormalTowardsViewpoint(cloud[i], vp.x(), vp.y(), vp.z(), nx, ny, nz);
    out.normal_x = nx;
    out.normal_y = ny;
    out.normal_z = nz;
    out.curvature = curvature;
  };
  // Pixel windows first (when the points came from a camera grid), then a k-d tree for every
  // point they could not serve: all of them without a grid.
  std::vector<char> done(cloud.size(), 0);
  if (pixels) {
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, cloud.size(), 512),
                      [&](const tbb::blocked_range<std::size_t>& range) {
                        std::vector<std::size_t> knn;
                        std::vector<float> d2;
                        std::array<int, 2> half{};
                        pcl::Indices nn;
                        for (std::size_t i = range.begin(); i != range.end(); ++i) {
                          const Point& p = cloud[i];
                          nn.clear();
                          if (!pcl::isFinite(p)) {
                            compute(i, nn);
                          } else if (k > 0) {
                            if (!pixels->nearestK(i, k, max_half, knn, d2)) continue;
                            for (const std::size_t j : knn) nn.push_back(static_cast<int>(j));
                            compute(i, nn);
                          } else {
                            if (!pixels->window(i, config.radius_mm, max_half, half)) continue;
                            pixels->visit(i, half, [&](std::size_t j) {
                              // Strictly closer, as nanoflann's radius search.
                              if (PixelGrid::squaredDistance(p, cloud[j]) < r2)
                                nn.push_back(static_cast<int>(j));
                            });
                            compute(i, nn);
                          }
                          done[i] = 1;
                        }
                      });
  }
  if (std::find(done.begin(), done.end(), 0) != done.end()) {
    const PointIndex index(CloudConstPtr(std::shared_ptr<const Cloud>(), &cloud));
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, cloud.size(), 512),
                      [&](const tbb::blocked_range<std::size_t>& range) {
                        std::vector<std::pair<std::size_t, float>> found;
                        std::vector<std::size_t> knn(k);
                        std::vector<float> d2(k);
                        pcl::Indices nn;
                        for (std::size_t i = range.begin(); i != range.end(); ++i) {
                          if (done[i]) continue;
                          const Point& p = cloud[i];
                          nn.clear();
                          if (pcl::isFinite(p)) {
                            if (k > 0) {
                              const std::size_t n =
                                  index.nearestK(p.getVector3fMap(), k, knn.data(), d2.data());
                              for (std::size_t j = 0; j < n; ++j)
                                nn.push_back(static_cast<int>(knn[j]));
                            } else {
                              index.within(p.getVector3fMap(), r2, found);
                              for (const auto& f : found) nn.push_back(static_cast<int>(f.first));
                            }
                          }
                          compute(i, nn);
                        }
                      });
  }
  normals->is_dense = std::all_of(normals->begin(), normals->end(),
                                  [](const pcl::Normal& n) { return std::isfinite(n.normal_x); });
  return normals;
}

}  // namespace binpick
