# binpick cell profile: millimetre scenes of 30-200 mm rigid parts seen by a Zivid One+ Medium
# class camera about 1 m above the bin (Eye-to-Hand). Every key not given here keeps its
# default; `binpick config --defaults` prints all of them with their meaning.
part:
  model: ../tests/data/bracket.stl   # part model (mesh or cloud), relative to this file
  units: mm                          # unit of the model file
scene:
  units: mm                          # Zivid point clouds are in millimetres
localize:
  subsample:
    target_spacing_mm: 0.7           # full frame (0.35 mm): every 2nd pixel; 960x600 and coarser: all
  crop_box:                          # the bin's inside in the camera frame, walls excluded
    enabled: true
    min: [-268, -168, 600]           # mm
    max: [268, 168, 1006]            # mm; the floor is at about 1000 mm
  voxel:
    leaf_mm: 0.0                     # keep every point (thesis)
  outliers:
    enabled: true
    mean_k: 15                       # thesis
    stddev_mult: 1.0                 # thesis
  plane:
    enabled: true
    distance_mm: 2.0                 # thesis: 2 mm
    max_iterations: 500
    max_planes: 1                    # the bin floor
    min_fraction: 0.2                # a part's face is never 20 % of the scene
  clusters:
    enabled: true
    tolerance_mm: 3.0                # about 4 point spacings at 960x600
    min_points: 200
    max_points: 5000000
  normals:
    k_neighbors: 0                   # use a radius: independent of the resolution
    radius_mm: 3.0
    threads: 1
    viewpoint: [0, 0, 0]             # the camera centre
  model_keypoints:
    radius_mm: 3.0
  scene_keypoints:
    radius_mm: 3.0
  shot:
    descriptor_radius_mm: 20.0       # about a quarter of the part's diameter
    frame_radius_mm: 20.0
    frames: board                    # BOARD frames (Petrelli 2011)
    threads: 1
  matcher:
    method: ppf                      # point pair features (Drost 2010): the better one for CAD parts
    max_icp_per_part: 3              # duplicates and rivals enough for the ambiguity test
    residual_hypotheses: 100         # the points no detection explains, searched once more: a part
                                     # standing on end shows two faces that do not touch
                                     # (recall 0.76 -> 0.88 / 0.71 -> 0.81, bench/RESULTS.md)
    explained_mm: 3.0                # a point this close to an accepted part is explained
  ppf:
    sampling_fraction: 0.05          # 3.9 mm for the 78 mm bracket
    angle_bins: 30
    reference_stride: 2
    max_bucket: 400                  # cells with more model pairs vote with weight 400/size
    max_cell_pairs: 1200             # ... and with more than 1200 not at all (1500: 0.68 -> 0.76 / 0.71; 1500 -> 1200: PPF 162 -> 98 ms
                                     # at 1 thread on the full frame, 4 suites 601 -> 599 parts, 7 off either way)
    spread_angles: false             # border pairs spread along the distance only: 4 suites 591 -> 596 parts, 7 off either way
    cluster_translation_fraction: 0.1
    cluster_rotation_deg: 12.0
    max_hypotheses: 20
    peaks_per_reference: 1           # Drost: the strongest peak of each reference point
    peak_ratio: 0.7
    boundary_regions: residual       # surface-to-boundary pairs (Choi 2012) in the residual search: a part
                                     # on its side shows one flat face; 101/201/301: 416 -> 429 parts, the
                                     # same 5 poses > 1 mm / 1 deg off. "all" (the clusters too): 426, and
                                     # the demo scene and the full frame each lose a part (bench/RESULTS.md)
    boundary_weight: 1.0             # a boundary pair's vote against a surface pair's (0.5, all: 423)
    edge_angle_deg: 60.0             # model edges: convex creases turning more than this
    boundary_jump_mm: 4.0            # scene outline: the raw scene 1 mm beside a point this much deeper
  match:
    max_squared_distance: 0.25       # PCL tutorial / thesis
    neighbors: 3                     # multi-view model: several views of one spot
  hough:
    bin_size_mm: 10.0
    threshold: 3.0                   # low: verification rejects the wrong ones
    max_hypotheses: 20
  icp:
    max_iterations: 30               # coarse pass
    fine_iterations: 30              # fine pass of every hypothesis
    dense_fine_pass: false           # every hypothesis on the 2 mm verification sample, the polish dense (true,
                                     # with the two keys below: 4 suites 615 parts, 0 off either way, fourth
                                     # 306 -> 303; full frame 271-279 -> 240 ms, bench/RESULTS.md)
    polish_iterations: 200           # accepted ones again: flat faces converge slowly in their plane
    rescue_inlier_fraction: 0.7      # near misses polished too: 101/201/301 found 148/144/137 -> 151/148/144, off 5 -> 7;
                                     # 0.85 -> 0.7 (with the rivals): 599 -> 600 parts on 4 suites, 7 off (0.5: the same)
    rival_coverage_ratio: 1.0        # rivals of an accepted pose polished too (a pose flipped onto one face
    rival_inlier_fraction: 0.85      # can pass), and one that fails this close but covers more: no pick.
                                     # With coarse_fit_hidden_mm: 4 suites 599 parts, 7 off, 0 > 5 mm
                                     # (without the two: 599, 8, one 46 mm / 114 deg off)
    near_miss_rivals: true           # the near misses' rivals too (the polish can make a flipped pose pass):
                                     # 4 suites 601 parts, 7 off either way; under three of four perturbed
                                     # profiles one pose 17 mm / 180 deg off without it, none with it
    polish_on_scene: true            # the polish on every point after plane removal, not the cluster's ...
    polish_unfiltered_final: true    # ... and its final pass with what the outlier filter drops (a face seen
                                     # obliquely, bin 304): 4 suites 614 parts, 1 off -> 615, 0; fourth 307 ->
                                     # 306, 0 off; median 0.16-0.19 -> 0.07-0.09 mm (dense fine pass)
    coarse_distance_mm: 5.0
    coarse_scene_spacing_mm: 1.4     # coarse pass on every 2nd pixel at 0.7 mm: found 592 -> 591 on 4 suites, off 8 -> 7
    fine_distance_mm: 1.5
    coarse_fit_fraction: 0.5         # after the coarse pass: no dense pass for a pose that half misses
    coarse_fit_hidden_mm: 3.0        # ... of what the camera can see of it: found 596 -> 599 on 4 suites
    settled_mm: 1.0                  # after the coarse pass, this close to where an earlier hypothesis
    settled_deg: 3.0                 # ended: no dense pass (it would end there; same recall on 4 suites)
    transformation_epsilon: 1.0e-6
    visibility_pixel_mm: 0.35        # ICP on the model points a render of the mesh shows (0: a 3 mm z-buffer):
                                     # 4 suites 610 -> 614 parts, off 2 -> 1; fourth suites 304 -> 307, off 2 -> 0
  verify:
    inlier_mm: 1.0                   # supported: within 1 mm of the scene surface
    depth_tolerance_mm: 3.0
    min_inlier_fraction: 0.95        # 0.90 let 10 wrong poses (>5 mm or 5 deg) through on 40 suite bins, 0.95 one
    min_coverage: 0.05               # a part seen from one side shows 10-40 % of its surface
    max_rmse_mm: 0.8
    max_incidence_deg: 80.0
    max_penetration: 0.02            # no part lies behind the bin floor
    precheck_inlier_fraction: 0.25   # before ICP, at the coarse distance (8 mm strips: 3 mm off loses 60 %)
    max_edge_continued: 0.2          # silhouette test: with boundary pairs in the clusters, 15 poses > 1 mm
                                     # / 1 deg off and 4 > 5 mm without it, 5 and 0 with it (0.3: 9 off);
                                     # without boundary pairs 417 parts, 4 off (416, 5 without the tests)
    edge_offset_mm: 1.0              # looked at this far beyond an outline edge (pairs in the clusters,
                                     # 2: 12 off, 1 > 5 mm;
                                     # 0.8: 425 parts, 5 off)
  rank:
    merge_fraction: 0.3
    max_detections: 50
    ambiguity_ratio: 0.8             # a rival pose this close in score ...
    ambiguity_deg: 10.0              # ... and this far in rotation: no pick
    max_interpenetration: 0.03       # two accepted parts cannot overlap (pairs in the clusters, without
                                     # it: 427 parts, 6 off)
    interpenetration_mm: 1.5         # a point deeper than this inside another part is inside it
  model:
    sample_spacing_mm: 1.0
    polish_spacing_mm: 0.45          # the polish's own sample: off > 1 mm / 1 deg 15 -> 4 on 201-220 (0.5);
                                     # 0.5 -> 0.45 with max_cell_pairs 1200: 4 suites 599 -> 605 parts, off 7 -> 3
    polish_edge_band_mm: 2.0         # ... but only this close to an edge: 605 -> 610 parts, off 3 -> 2,
    polish_interior_spacing_mm: 1.4  # and this sparse inside the faces: polish 134 -> 55 ms at 1 thread
    max_samples: 200000
    verify_spacing_mm: 2.0
    symmetry: none                   # the L-bracket has no rotational symmetry
