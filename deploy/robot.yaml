# Robot workstation (real RB-Y1M): `make up CONFIG=deploy/robot.yaml` starts router, drivers (rby1, cameras), WBC
# and bridge here; the policy server runs on the GPU box (deploy/gpu_box.yaml) as a client of this router, or add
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
  services: [rby1, cameras, wbc, exec_bridge]   # started in this order after the router (deploy.launch)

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

cameras:
  # services.drivers.cameras (its README): FLIR head stereo pair over GenICam, fisheye wrist cameras over UVC.
  # Geometry, output views and each camera's measured latency live in the calibration file
  # (python -m calibration solve ... --out calib/rby1.yaml; python -m services.drivers.cameras.latency ... --write):
  # the driver refuses a camera without a latency measurement. Capture times leave it corrected (robot clock).
  calibration: calib/rby1.yaml
  sources:   # physical camera (a key of the calibration's `cameras`) -> device. Set the serials per robot: a
             # wrong one fails that camera with the serials it did find. Wrist devices: udev symlinks (like the
             # gripper's), or the stable /dev/v4l/by-id/usb-...-video-index0 paths
    head_left: {kind: genicam, serial: "SET-head-left-serial"}
    head_right: {kind: genicam, serial: "SET-head-right-serial"}
    wrist_left: {kind: uvc, device: /dev/rby1_wrist_left, width: 1280, height: 720}
    wrist_right: {kind: uvc, device: /dev/rby1_wrist_right, width: 1280, height: 720}
  streams: {head: [rgb, depth, pointmap], wrist_left: [rgb], wrist_right: [rgb]}
  rate_hz: 20.0
  stereo: {sync: hardware, matcher: sgbm}   # a GPU matcher: matcher: torchscript (common/stereo.py)

wbc:
  preset: laundry
  # Real time: state and command each lag up to a tick, and a dead-beat (gain 1) loop with that delay
  # oscillates (measured: 30-77 mm TCP error p50 in `make up`). Half gains give ~1 mm. Lockstep keeps gain 1.
  ee_gain: 0.5
  com_gain: 0.5
  posture_gain: 0.5

exec_bridge:
  client_id: bridge
  # the camera driver already stamps capture times on the robot clock, corrected by each camera's measured
  # latency (calibration file): nothing more to subtract here
  cameras:
    head: {timestamp: capture, latency_ms: 0}
    wrist_left: {timestamp: capture, latency_ms: 0}
    wrist_right: {timestamp: capture, latency_ms: 0}
  exec_latency_ms: 50.0
