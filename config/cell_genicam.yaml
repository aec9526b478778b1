# binpick cell: a GigE Vision 3D camera through Aravis (docs/cameras.md) and the robot behind the
# line protocol (cell_motoplus.yaml). Put the camera's id in camera.genicam.device (arv-tool-0.8
# lists them) and, unless the camera publishes them (its Scan3d features), its depth scale and
# intrinsics at the streamed size; then `binpick config --check` this file and `binpick run`.
base: cell_motoplus.yaml
camera:
  kind: genicam
  timeout_ms: 3000                 # from the trigger to the whole frame
  retries: 3
  genicam:
    device: ""                     # empty: the first camera found
    pixel_format: Coord3D_C16      # 16-bit depth counts
    depth_scale_mm: 0              # 0: the camera's Scan3dCoordinateScale
    trigger: software              # one frame per capture, when the arm is out of view
    socket_buffer_mb: 16           # a 1920x1200 frame is one 4.6 MB burst
