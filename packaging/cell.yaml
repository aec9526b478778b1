# /etc/binpick/cell.yaml: the cell that `systemctl start binpick` runs (binpick run --config
# /etc/binpick/cell.yaml). Installed by the binpick package as a conffile: your changes are kept
# on upgrade. As shipped it is the simulated cell (a synthetic bin of brackets and the
# in-process simulated robot), so the service runs on any machine; for a real cell set
# camera.kind, robot.kind/host and the hand-eye pose here.
# Every key not given here keeps the value of the base profile or its default:
#   binpick config --defaults          all keys with their meaning
#   binpick config --check /etc/binpick/cell.yaml
# Profiles and the demo data are in /usr/share/binpick/config and /usr/share/binpick/data.
base: /usr/share/binpick/config/cell_sim.yaml
service:
  port: 8090                       # status page http://127.0.0.1:8090/, /status, /metrics
  bind: 127.0.0.1                  # loopback only; 0.0.0.0 shows the page to the network
