# Robot workstation (real RB-Y1M): `make up CONFIG=deploy/robot.yaml` starts router, driver (rby1), WBC and bridge
# here; the policy server runs on the GPU box (deploy/gpu_box.yaml) as a client of this router, or add
# policy_server to launch.services to run it here. Use zenohd in production: zenohd -c deploy/zenohd.json5
# Every link is mTLS: `make certs ROUTER_HOST=<robot IP>` writes certs/ (git-ignored); each service presents
# certs/<service>.pem, whose CN is its identity in the router's ACL (deploy/acl.py: only the wbc puts robot
# commands, only the drivers put state and frames, the policy server only reads observation windows and answers).
# Bring-up checklist: README.md "Bring-up on the real robot".
common:
  robot_id: rby1
  clock: wall
  zenoh:
    mode: client
    connect: ["tls/127.0.0.1:7447"]
    lease_ms: 1000          # a dead GPU-box link is noticed within ~1 s
    tls: {ca: certs/ca.pem, cert: "certs/{service}.pem", key: "certs/{service}.key"}

launch:
  services: [rby1, wbc, exec_bridge]   # started in this order after the router (deploy.launch)

router:
  listen: ["tls/0.0.0.0:7447"]
  lease_ms: 1000
  tls: {ca: certs/ca.pem, cert: "certs/{service}.pem", key: "certs/{service}.key"}
  acl: {clients: [bridge]}

rby1:
  address: "192.168.30.1:50051"   # the robot's gRPC address (Rainbow's simulator image: localhost:50051)
  preset: laundry                 # ramp to this task's nominal pose (common.robot_model.NOMINAL_POSES_DEG)
  time_scale: 1.0                 # first motions: 0.2-0.5 (README bring-up checklist)
  reset_fault_on_start: false     # a faulted control manager at start is an error: clear the cause first
  watchdog_s: 0.1                 # the authors' 100 ms driver watchdog
  grippers:
    enabled: true
    device: /dev/rby1_gripper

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
