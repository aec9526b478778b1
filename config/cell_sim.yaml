# binpick cell: a synthetic bin of 12 L-brackets under a Zivid-like camera and the in-process
# simulated robot. `binpick run --config config/cell_sim.yaml`, then
# `curl -s 127.0.0.1:8090/status`. Every key not given here keeps the value of the base
# profile or its default (`binpick config --defaults`).
base: bin_bracket.yaml              # part, scene units and the localization profile
camera:
  kind: synthetic
  timeout_ms: 5000
  retries: 3
  synthetic:
    parts: 12
    seed: 1
    downscale: 3                   # 640x400: localization takes seconds, not a minute
    noise_mm: 0.15
    grasp_tolerance_mm: 15.0       # a grasp this close to a part's origin takes it
    settle_mm: 0.5                 # neighbours of a picked part shift a little
robot:
  kind: sim
  sim:
    pick_ms: 400
    clear_ms: 300
    place_ms: 400
    return_ms: 300
    time_scale: 1.0
    fail_rate: 0.05                # one grasp in twenty misses
    seed: 1
cell:
  threads: 2                       # the task arena: the machine's two cores
  frames_in_flight: 2              # capture while the last pick is being placed
  pipelined: true
  picks_per_scan: 3
  neighbourhood: 1.2               # x part diameter
  approach_mm: 100.0
  stuck_scans: 3
  max_shakes: 2
  empty_poll_ms: 2000
  hand_eye:                        # camera 1 m above the bin floor, over robot x = 800 mm
    xyz_mm: [800, 0, 600]
    rxyz_deg: [180, 0, 0]
  reference:                       # = hand_eye: the grasp is the part's own frame
    xyz_mm: [800, 0, 600]
    rxyz_deg: [180, 0, 0]
service:
  port: 8090
  bind: 127.0.0.1
  stop_timeout_ms: 1000
  log_cycles: true
