# binpick cell: a synthetic bin and the robot behind the line protocol: the controller
# simulator on this machine (`build/tools/controller_sim/binpick-controller-sim`, listening on
# 127.0.0.1:11000) or a real FS100 running the MotoPlus application (set robot.host).
# `kind: hses` with `binpick-controller-sim --hses-only` drives the BINPICK job over HSES instead.
# The shared secret of the HELLO challenge (robot_link/PROTOCOL.md section 3): sim.secret is the
# simulator's demo secret, public, for this PC only (`binpick-controller-sim --secret-file
# config/sim.secret`; chmod 600 it after a checkout). A cell needs its own, made with
# `(umask 077; head -c 32 /dev/urandom | base64 > /etc/binpick/robot.secret)`, owned by the
# service's user, and the same bytes in the controller's configuration file.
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
    secret_file: sim.secret
service:
  port: 8091
