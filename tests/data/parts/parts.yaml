# one entry per part (written by scripts/make_parts.py; see tests/data/README.md)
# size_mm: extents along the part's own axes (`axes`, rows, in the file's frame),
#   largest first. symmetry: the true proper rotation group: `axis` the main axis
#   (unit, file frame; [0, 0, 0] when none), `order` 0 continuous about it, N >= 1
#   N-fold (1: none), `flip` also 2-fold turns about axes perpendicular to it, one
#   of them `flip_axis`; `segments`: the polygon a continuous part is made of (the
#   mesh itself is exactly 1/segments-turn symmetric).
parts:
  - name: ring
    file: ring.stl
    size_mm: [60, 60, 20]
    axes: [[1, 0, 0], [0, 1, 0], [0, 0, 1]]
    symmetry:
      axis: [0, 0, 1]
      order: 0
      flip: true
      flip_axis: [1, 0, 0]
      segments: 64
    kind: continuous
  - name: stepped_shaft
    file: stepped_shaft.stl
    size_mm: [120, 30, 30]
    axes: [[1, 0, 0], [0, 1, 0], [0, 0, 1]]
    symmetry:
      axis: [0, 0, 1]
      order: 0
      flip: false
      segments: 64
    kind: continuous
  - name: pipe
    file: pipe.stl
    size_mm: [160, 40, 40]
    axes: [[0, 0, -1], [0, 1, 0], [1, 0, 0]]
    symmetry:
      axis: [1, 0, 0]
      order: 0
      flip: true
      flip_axis: [0, 0, -1]
      segments: 64
    kind: continuous
  - name: hex_nut
    file: hex_nut.stl
    size_mm: [34.64, 30, 16]
    axes: [[1, 0, 0], [0, 1, 0], [0, 0, 1]]
    symmetry:
      axis: [0, 0, 1]
      order: 6
      flip: true
      flip_axis: [1, 0, 0]
    kind: discrete
  - name: flange4
    file: flange4.stl
    size_mm: [100, 100, 22]
    axes: [[1, 0, 0], [0, 1, 0], [0, 0, 1]]
    symmetry:
      axis: [0, 0, 1]
      order: 4
      flip: false
    kind: discrete
  - name: gear
    file: gear.stl
    size_mm: [60, 59.55, 12]
    axes: [[0.939693, 0, -0.34202], [0.17101, 0.866025, 0.469846], [0.296198, -0.5, 0.813798]]
    symmetry:
      axis: [0.296198, -0.5, 0.813798]
      order: 18
      flip: true
      flip_axis: [0.939693, 0, -0.34202]
    kind: discrete
  - name: square_plate
    file: square_plate.stl
    size_mm: [80, 80, 6]
    axes: [[1, 0, 0], [0, 1, 0], [0, 0, 1]]
    symmetry:
      axis: [0, 0, 1]
      order: 4
      flip: true
      flip_axis: [1, 0, 0]
    kind: discrete
  - name: plate_offset_hole
    file: plate_offset_hole.stl
    size_mm: [100, 60, 8]
    axes: [[1, 0, 0], [0, 1, 0], [0, 0, 1]]
    symmetry:
      axis: [0, 0, 0]
      order: 1
      flip: false
    kind: near
  - name: washer
    file: washer.stl
    size_mm: [50, 50, 3]
    axes: [[1, 0, 0], [0, 1, 0], [0, 0, 1]]
    symmetry:
      axis: [0, 0, 1]
      order: 0
      flip: true
      flip_axis: [1, 0, 0]
      segments: 64
    kind: continuous
  - name: rod
    file: rod.stl
    size_mm: [150, 10, 10]
    axes: [[1, 0, 0], [0, 0, -1], [0, 1, 0]]
    symmetry:
      axis: [0, 1, 0]
      order: 0
      flip: true
      flip_axis: [1, 0, 0]
      segments: 48
    kind: continuous
  - name: u_channel
    file: u_channel.stl
    size_mm: [120, 60, 40]
    axes: [[1, 0, 0], [0, 1, 0], [0, 0, 1]]
    symmetry:
      axis: [0, 0, 1]
      order: 2
      flip: false
    kind: discrete
  - name: t_fitting
    file: t_fitting.stl
    size_mm: [120, 80, 40]
    axes: [[1, 0, 0], [0, 1, 0], [0, 0, 1]]
    symmetry:
      axis: [0, 0, 1]
      order: 2
      flip: false
    kind: discrete
  - name: cover
    file: cover.stl
    size_mm: [120, 80, 22]
    axes: [[1, 0, 0], [0, 1, 0], [0, 0, 1]]
    symmetry:
      axis: [0, 0, 0]
      order: 1
      flip: false
    kind: none
