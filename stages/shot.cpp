#include "stages/features.hpp"

#include <pcl/features/board.h>
#include <pcl/features/shot_lrf_omp.h>
#include <pcl/features/shot_omp.h>

#include <cmath>

namespace binpick {

namespace {
bool finiteFrame(const pcl::ReferenceFrame& f) {
  for (float v : f.rf)
    if (!std::isfinite(v)) return false;
  return true;
}
}  // namespace

Features describeShot(const CloudConstPtr& keypoints, const CloudConstPtr& surface,
                      const NormalCloudConstPtr& normals, const ShotConfig& config) {
  Features out;
  if (!keypoints || keypoints->empty() || !surface || surface->empty() || !normals ||
      normals->size() != surface->size())
    return out;

  auto frames = std::make_shared<FrameCloud>();
  if (config.frames == "board") {
    pcl::BOARDLocalReferenceFrameEstimation<Point, pcl::Normal, pcl::ReferenceFrame> board;
    board.setInputCloud(keypoints);
    board.setInputNormals(normals);
    board.setSearchSurface(surface);
    board.setRadiusSearch(config.frame_radius_mm);
    board.setFindHoles(true);
    board.compute(*frames);
  } else {
    pcl::SHOTLocalReferenceFrameEstimationOMP<Point, pcl::ReferenceFrame> lrf;
    lrf.setNumberOfThreads(static_cast<unsigned>(std::max(1, config.threads)));
    lrf.setInputCloud(keypoints);
    lrf.setSearchSurface(surface);
    lrf.setRadiusSearch(config.frame_radius_mm);
    lrf.compute(*frames);
  }

  auto descriptors = std::make_shared<DescriptorCloud>();
  pcl::SHOTEstimationOMP<Point, pcl::Normal, pcl::SHOT352> shot(
      static_cast<unsigned>(std::max(1, config.threads)));
  shot.setInputCloud(keypoints);
  shot.setInputNormals(normals);
  shot.setSearchSurface(surface);
  shot.setInputReferenceFrames(frames);
  shot.setRadiusSearch(config.descriptor_radius_mm);
  shot.compute(*descriptors);

  for (std::size_t i = 0; i < keypoints->size() && i < descriptors->size(); ++i) {
    const auto& d = (*descriptors)[i];
    if (!std::isfinite(d.descriptor[0]) || !finiteFrame((*frames)[i])) continue;
    out.keypoints->push_back((*keypoints)[i]);
    out.descriptors->push_back(d);
    out.frames->push_back((*frames)[i]);
  }
  return out;
}

}  // namespace binpick
