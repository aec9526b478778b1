#pragma once
/// \file matching.hpp
/// Descriptor matching and Hough voting (thesis sec. 6.1, steps 10-11).

#include "stages/features.hpp"

#include <pcl/correspondence.h>
#include <pcl/kdtree/kdtree_flann.h>

#include <memory>
#include <vector>

#include "core/describe.hpp"

namespace binpick {

/// A kd-tree over model descriptors, built once per model (FLANN, Muja & Lowe 2009).
using DescriptorIndex = pcl::KdTreeFLANN<pcl::SHOT352>;
std::shared_ptr<DescriptorIndex> buildDescriptorIndex(const Features& model);

/// Step 10: each scene descriptor is matched to its nearest model descriptor and kept when the
/// squared distance is below the threshold (PCL correspondence grouping tutorial: 0.25).
struct MatchConfig {
  double max_squared_distance = 0.25;
  int neighbors = 1;
};
template <class V>
void describe(V& v, MatchConfig& c) {
  // SHOT descriptors have unit length, so a squared distance lies in 0..4.
  BINPICK_KEY(v, c, max_squared_distance, "", Range{0, 4},
              "accept a match below this squared SHOT distance (thesis/PCL tutorial: 0.25)");
  BINPICK_KEY(
      v, c, neighbors, "", Range{1, 100},
      "model descriptors tried per scene descriptor (1: thesis; more helps multi-view models)");
}
/// index_query = model keypoint, index_match = scene keypoint.
pcl::Correspondences matchDescriptors(const DescriptorIndex& model_index, const Features& scene,
                                      const MatchConfig& config);

/// Step 11: Hough voting in 3D (Tombari & Di Stefano 2010): every correspondence votes, through
/// its local reference frames, for the position of the model's reference point in the scene.
struct HoughConfig {
  double bin_size_mm = 5.0;
  double threshold = 5.0;
  int max_hypotheses = 20;
};
template <class V>
void describe(V& v, HoughConfig& c) {
  BINPICK_KEY(v, c, bin_size_mm, "mm", Range{0.01, 200}, "size of a Hough accumulator bin");
  BINPICK_KEY(v, c, threshold, "votes", Range{0, 1e6}, "minimum votes for an instance hypothesis");
  BINPICK_KEY(v, c, max_hypotheses, "", Range{1, 10000},
              "keep at most this many hypotheses per cluster");
}

struct Hypothesis {
  Eigen::Isometry3d T_init = Eigen::Isometry3d::Identity();  ///< model -> scene, camera frame
  int votes = 0;                                             ///< correspondences in the bin
};
/// Hypotheses, most votes first.
std::vector<Hypothesis> houghVote(const Features& model, const Features& scene,
                                  const pcl::Correspondences& matches, const HoughConfig& config);

}  // namespace binpick
