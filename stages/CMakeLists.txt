# stages: the localization, one stage a file, each a config struct and a free function;
# localize.cpp orchestrates them (region_search.cpp, polish.cpp and rank.cpp hold its steps 7-13,
# the polish and the ranking). Uses cloud (and so core), PCL, oneTBB; no threads of its own,
# no sockets, no files beyond what it is given.
binpick_layer(stages
  SOURCES mixed_pixels.cpp subsample.cpp crop_box.cpp voxel.cpp outlier_removal.cpp plane_removal.cpp
    clustering.cpp normals.cpp keypoints.cpp shot.cpp matching.cpp hough.cpp icp.cpp verify.cpp
    model.cpp symmetry.cpp part_profile.cpp localize.cpp region_search.cpp polish.cpp rank.cpp
    ppf.cpp point_index.cpp pixel_grid.cpp bin.cpp grasp.cpp
  PUBLIC binpick_cloud TBB::tbb)
binpick_use_pch(binpick_stages)
