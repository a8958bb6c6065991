# Robot workstation (real RB-Y1): router, driver, WBC and bridge run here; the policy server may run here or on
# a GPU box (deploy/gpu_box.yaml) as a client of this router. Use zenohd in production:
#   zenohd -c deploy/zenohd.json5          (or: python -m deploy.router --config deploy/robot.yaml)
# Every link is mTLS: `make certs ROUTER_HOST=<robot IP>` writes certs/ (git-ignored); each service presents
# certs/<service>.pem, whose CN is its identity in the router's ACL (deploy/acl.py: only the wbc puts robot
# commands, only the driver puts state and frames, the policy server only reads observation windows and answers).
common:
  robot_id: rby1
  clock: wall
  zenoh:
    mode: client
    connect: ["tls/127.0.0.1:7447"]
    lease_ms: 1000          # a dead GPU-box link is noticed within ~1 s
    tls: {ca: certs/ca.pem, cert: "certs/{service}.pem", key: "certs/{service}.key"}

router:
  listen: ["tls/0.0.0.0:7447"]
  lease_ms: 1000
  tls: {ca: certs/ca.pem, cert: "certs/{service}.pem", key: "certs/{service}.key"}
  acl: {clients: [bridge]}

wbc:
  preset: laundry
  # Real time: state and command each lag up to a tick, and a dead-beat (gain 1) loop with that delay
  # oscillates (measured: 30-77 mm TCP error p50 in `make up`). Half gains give ~1 mm. Lockstep keeps gain 1.
  ee_gain: 0.5
  com_gain: 0.5
  posture_gain: 0.5

exec_bridge:
  client_id: bridge
  # measured per-camera latencies of the FLIR GigE streams (calibrate per robot)
  cameras:
    head: {timestamp: receive, latency_ms: 35.0}
    wrist_left: {timestamp: receive, latency_ms: 35.0}
    wrist_right: {timestamp: receive, latency_ms: 35.0}
  exec_latency_ms: 50.0
