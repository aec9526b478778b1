#include "stages/matching.hpp"

#include <pcl/recognition/cg/hough_3d.h>

#include <algorithm>

namespace binpick {

std::vector<Hypothesis> houghVote(const Features& model, const Features& scene,
                                  const pcl::Correspondences& matches, const HoughConfig& config) {
  std::vector<Hypothesis> out;
  if (matches.size() < 3 || model.size() == 0 || scene.size() == 0) return out;
  pcl::Hough3DGrouping<Point, Point, pcl::ReferenceFrame, pcl::ReferenceFrame> hough;
  hough.setHoughBinSize(config.bin_size_mm);
  hough.setHoughThreshold(config.threshold);
  hough.setUseInterpolation(true);
  hough.setUseDistanceWeight(false);
  hough.setInputCloud(model.keypoints);
  hough.setInputRf(model.frames);
  hough.setSceneCloud(scene.keypoints);
  hough.setSceneRf(scene.frames);
  hough.setModelSceneCorrespondences(std::make_shared<pcl::Correspondences>(matches));

  std::vector<Eigen::Matrix4f, Eigen::aligned_allocator<Eigen::Matrix4f>> poses;
  std::vector<pcl::Correspondences> grouped;
  hough.recognize(poses, grouped);
  for (std::size_t i = 0; i < poses.size(); ++i) {
    if (!poses[i].allFinite()) continue;
    Hypothesis h;
    h.T_init.matrix() = poses[i].cast<double>();
    h.votes = static_cast<int>(grouped[i].size());
    out.push_back(h);
  }
  std::stable_sort(out.begin(), out.end(),
                   [](const Hypothesis& a, const Hypothesis& b) { return a.votes > b.votes; });
  if (out.size() > static_cast<std::size_t>(std::max(0, config.max_hypotheses)))
    out.resize(static_cast<std::size_t>(std::max(0, config.max_hypotheses)));
  return out;
}

}  // namespace binpick
