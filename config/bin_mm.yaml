# binpick camera and bin profile: millimetre scenes seen by a Zivid One+ Medium class camera
# about 1 m above the bin (Eye-to-Hand). It holds what depends on the camera and the bin only;
# the part's model, symmetry and size-dependent settings come from its part profile
# (`binpick part --mesh PART.stl --out part.yaml`, then `part.profile:` or `locate --part`),
# which scales the camera values below where the part needs it. Every key not given here keeps
# its default; `binpick config --defaults` prints all of them with their meaning.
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
    threshold: statistic             # thesis; grazing keeps the faces seen obliquely, but more wrong
                                     # poses pass with them (measured: bench/RESULTS.md)
  plane:
    enabled: true
    distance_mm: 2.0                 # thesis: 2 mm
    max_iterations: 500
    max_planes: 1                    # the bin floor
    min_fraction: 0.2                # a part's face is never 20 % of the scene
  clusters:
    enabled: true
    tolerance_mm: 3.0                # about 4 point spacings at 960x600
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
    frames: board                    # BOARD frames (Petrelli 2011)
    threads: 1
  matcher:
    method: ppf                      # point pair features (Drost 2010): the better one for CAD parts
    max_icp_per_part: 3              # duplicates and rivals enough for the ambiguity test
    residual_hypotheses: 100         # the points no detection explains, searched once more: a part
                                     # standing on end shows two faces that do not touch, which the
                                     # clustering splits (measured: bench/RESULTS.md)
    explained_mm: 3.0                # a point this close to an accepted part is explained
  ppf:
    angle_bins: 30
    reference_stride: 2
    spread_angles: false             # a pair near a cell border also votes in the neighbouring cell along
                                     # the distance only, not the angles (Vidal et al. 2018;
                                     # measured: bench/RESULTS.md)
    cluster_translation_fraction: 0.1
    cluster_rotation_deg: 12.0
    max_hypotheses: 20
    peaks_per_reference: 1           # Drost: the strongest peak of each reference point
    peak_ratio: 0.7
    boundary_regions: residual       # surface-to-boundary pairs (Choi 2012) in the residual search only: a
                                     # part on its side shows one flat face, and only its outline says how
                                     # it is turned; "all" (the clusters too) finds fewer parts
                                     # (measured: bench/RESULTS.md)
    boundary_weight: 1.0             # a boundary pair's vote weighs as much as a surface pair's
    edge_angle_deg: 60.0             # model edges: convex creases turning more than this
    boundary_jump_mm: 4.0            # scene outline: the raw scene 1 mm beside a point this much deeper
  match:
    max_squared_distance: 0.25       # PCL tutorial / thesis
    neighbors: 3                     # multi-view model: several views of one spot
  hough:
    threshold: 3.0                   # low: verification rejects the wrong ones
    max_hypotheses: 20
  icp:
    max_iterations: 30               # coarse pass
    fine_iterations: 30              # fine pass of every hypothesis
    dense_fine_pass: false           # every hypothesis on the 2 mm verification sample, only the polish
                                     # dense: about as accurate as a dense fine pass, and faster
                                     # (measured: bench/RESULTS.md)
    polish_iterations: 200           # accepted ones again: flat faces converge slowly in their plane
    rescue_inlier_fraction: 0.7      # near misses polished too: a pose the fine pass left short in the plane
                                     # of a face, on a part without a detection, is verified once more after
                                     # the polish (measured: bench/RESULTS.md)
    rival_coverage_ratio: 1.0        # rivals of an accepted pose polished too (a pose flipped onto one face
    rival_inlier_fraction: 0.85      # can pass), and one that fails this close but covers more: no pick.
                                     # Without the two a flipped pose can be accepted far off
                                     # (measured: bench/RESULTS.md)
    near_miss_rivals: true           # the near misses' rivals too (the polish can make a flipped pose pass),
                                     # so that no near miss is accepted flipped (measured: bench/RESULTS.md)
    polish_on_scene: true            # the polish on every point after plane removal, not the cluster's ...
    polish_unfiltered_final: true    # ... and its final pass with what the outlier filter drops: a face seen
                                     # obliquely is sampled sparsely, and the filter drops most of it
                                     # (measured: bench/RESULTS.md)
    axis_sweep: true                 # each pose also verified turned about its part's axis (slid along
                                     # a continuous one): a flange's turn rests on its holes alone, a
                                     # pipe's place on its ends, and ICP stops short (measured:
                                     # bench/RESULTS.md)
    coarse_distance_mm: 5.0
    coarse_scene_spacing_mm: 1.4     # coarse pass on every 2nd pixel at 0.7 mm: its 5 mm pairs need no
                                     # denser surface, and it scans four times fewer points
                                     # (measured: bench/RESULTS.md)
    fine_distance_mm: 1.5
    coarse_fit_fraction: 0.5         # after the coarse pass: no fine pass for a pose that half misses
    coarse_fit_hidden_mm: 3.0        # ... of what the camera can see of it: a part half under another one
                                     # fits on its visible part (measured: bench/RESULTS.md)
    settled_mm: 1.0                  # after the coarse pass, this close to where a rejected hypothesis of the
    settled_deg: 3.0                 # same cluster ended: no fine pass (it would end there too, with the
                                     # same verdict; measured: bench/RESULTS.md)
    transformation_epsilon: 1.0e-6
    visibility_pixel_mm: 0.35        # ICP on the model points a render of the mesh shows, in pixels as wide
                                     # as the full frame's point spacing (0: a 3 mm z-buffer;
                                     # measured: bench/RESULTS.md)
  verify:
    inlier_mm: 1.0                   # supported: within 1 mm of the scene surface
    depth_tolerance_mm: 3.0
    min_inlier_fraction: 0.95        # high: a wrong pose (> 5 mm or 5 deg off) seldom has 95 % of its visible
                                     # points on the scene surface (measured: bench/RESULTS.md)
    min_coverage: 0.05               # a part seen from one side shows 10-40 % of its surface
    max_rmse_mm: 0.8
    max_incidence_deg: 80.0
    max_penetration: 0.02            # no part lies behind the bin floor
    precheck_inlier_fraction: 0.25   # before ICP, at the coarse distance (8 mm strips: 3 mm off loses 60 %)
    max_edge_continued: 0.2          # silhouette test: a pose whose outline edges the scene surface goes on
                                     # beyond lies inside a larger face, which every other test passes
                                     # (measured: bench/RESULTS.md)
    edge_offset_mm: 1.0              # looked at this far beyond an outline edge (measured: bench/RESULTS.md)
  rank:
    merge_fraction: 0.3
    max_detections: 50
    ambiguity_ratio: 0.8             # a rival pose this close in score ...
    ambiguity_deg: 10.0              # ... and this far in rotation: no pick
    max_interpenetration: 0.03       # of two accepted parts that would overlap (rigid parts cannot), the
                                     # weaker is rejected (measured: bench/RESULTS.md)
    interpenetration_mm: 1.5         # a point deeper than this inside another part is inside it
  model:
    sample_spacing_mm: 1.0
    polish_spacing_mm: 0.45          # the polish's own dense, even sample: the position in the plane of a face
                                     # rests on the model points at its edges (measured: bench/RESULTS.md)
    polish_edge_band_mm: 2.0         # ... but only this close to an edge ...
    polish_interior_spacing_mm: 1.4  # and this sparse inside the faces: fewer interior points pull against
                                     # the edges' pull along the face, and the polish is faster
                                     # (measured: bench/RESULTS.md)
    max_samples: 200000
    verify_spacing_mm: 2.0
