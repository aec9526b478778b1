# binpick cell: a synthetic bin and the robot behind the line protocol: the controller
# simulator on this machine (`build/tools/controller_sim/binpick-controller-sim`, listening on
# 127.0.0.1:11000) or a real FS100 running the MotoPlus application (set robot.host).
# `kind: hses` with `binpick-controller-sim --hses-only` drives the BINPICK job over HSES instead.
base: cell_sim.yaml
robot:
  kind: motoplus
  host: 127.0.0.1
  port: 11000
  workspace_min_mm: [0, -1000, -800]
  workspace_max_mm: [1500, 1000, 500]
  motoplus:
    connect_timeout_ms: 1000
    heartbeat_ms: 300
    heartbeat_timeout_ms: 1500
service:
  port: 8091
