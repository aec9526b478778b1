%YAML:1.0
---
PoseState: !!opencv-matrix
   rows: 4
   cols: 4
   dt: d
   data: [ 2., 0., 0., 500., 0., 1., 0., 0., 0., 0., 1., 0., 0., 0., 0., 1. ]
