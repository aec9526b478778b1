# binpick profile for PCL's metric test data: the milk carton in a Kinect 640x480 scene
# (metres on disk, millimetres inside). Parameters follow PCL's correspondence grouping
# tutorial (uniform sampling 10 / 30 mm, SHOT 20 mm, BOARD 15 mm, Hough 10 mm, 5 votes)
# plus the preprocessing and verification steps a robot needs.
part:
  model: ../tests/data/pcl/milk.pcd  # the carton cut out of the scene: its true pose is identity
  units: m
scene:
  units: m
localize:
  crop_box:
    enabled: false                   # only non-finite points are dropped
  outliers:
    enabled: true
    mean_k: 15
    stddev_mult: 1.0
  plane:
    enabled: true
    distance_mm: 10.0                # Kinect depth noise at 1 m is several mm
    max_planes: 1                    # the table
    min_fraction: 0.2
  clusters:
    enabled: true
    tolerance_mm: 10.0
    min_points: 500
  normals:
    k_neighbors: 10                  # tutorial
    threads: 1
  model_keypoints:
    radius_mm: 10.0                  # tutorial: 0.01 m
  scene_keypoints:
    radius_mm: 30.0                  # tutorial: 0.03 m
  shot:
    descriptor_radius_mm: 20.0       # tutorial: 0.02 m
    frame_radius_mm: 15.0            # tutorial: 0.015 m
    frames: board                    # tutorial: BOARD
  hough:
    bin_size_mm: 10.0                # tutorial: 0.01 m
    threshold: 5.0
  icp:
    coarse_distance_mm: 15.0
    fine_distance_mm: 5.0
  verify:
    inlier_mm: 5.0
    depth_tolerance_mm: 10.0
    min_inlier_fraction: 0.75
    min_coverage: 0.30               # the model is itself one view: most of it must be seen
    max_rmse_mm: 3.0
  model:
    verify_spacing_mm: 5.0
    symmetry: none
