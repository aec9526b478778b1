# binpick part profile, written by `binpick part` from the part's mesh. Use it as
# `part.profile:` in a cell config or `binpick locate --part`. Every setting below follows
# from the part's measures by the rule in its comment (stages/part_profile.cpp), the
# camera's values from bin_mm.yaml;
# edit any of them, the symmetry included, and the file is still read as written.
#
# measures: area 7472 mm^2, volume 22080 mm^3, diameter 78.1025 mm,
#   extents 71.0218 x 39.8392 x 30 mm (principal axes), wall 7.9999 mm (10th percentile),
#   flat faces 100 % of the area (largest 1800 mm^2), 20 triangles, closed
# symmetry: none; principal moments 9.63976, 10.225, 21.2571 mm (rms); tolerance 0.156205 mm; found none (largest deviation 0 mm)
part:
  model: ../tests/data/bracket.stl          # the mesh, relative to this file
  units: mm                                 # unit of the mesh file
localize:
  clusters:
    min_points: 191                         # 0.25 x verify.min_coverage x area / spacing^2 = 0.25 x 0.05 x 7472 / 0.7^2
  normals:
    radius_mm: 3                            # min(the camera's 3, max(2 x spacing, 0.4 x wall 8))
  ppf:
    boundary_jump_mm: 4                     # min(the camera's 4, max(2 x spacing, 0.5 x wall 8))
    sampling_fraction: 0.05                 # min(the camera's 0.05 x diameter, 0.25 x middle extent 39.84) / diameter
    max_cell_pairs: 1254                    # the cap that leaves out the most crowded third of the 444^2 model pairs
    max_bucket: 418                         # a third of max_cell_pairs
  icp:
    coarse_distance_mm: 5                   # max(the camera's 5, 1.25 x PPF step 3.905)
  model:
    verify_spacing_mm: 2                    # max(the camera's 2, sqrt(area / 2000))
    polish_interior_spacing_mm: 1.4         # max(the camera's 1.4, sqrt(area / 4000))
    symmetry: none                          # found from the mesh (stages/symmetry.hpp)
    symmetry_group:
      axis: [0, 0, 1]                       # main axis, model frame
      center: [0.580952, 0, 0.580951]       # the point every symmetry fixes, mm
      order: 1                              # 0: every turn; n: every 1/n turn; 1: none about the axis
      flip: false                           # also the same turned over (a half turn about flip_axis)
      flip_axis: [1, 0, 0]                  # perpendicular to axis
    near_symmetry_group:                      # none found
      axis: [0, 0, 1]
      center: [0, 0, 0]
      order: 1
      flip: false
      flip_axis: [1, 0, 0]
  shot:
    descriptor_radius_mm: 19.53             # 0.25 x diameter 78.1
    frame_radius_mm: 19.53                  # 0.25 x diameter
  hough:
    bin_size_mm: 9.76                       # 0.125 x diameter
