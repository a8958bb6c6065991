# One host, simulation: `make up` (python -m deploy.launch --config deploy/sim.yaml).
# Every service reads `common` merged with its own section. Override any field with
# HOMMI_<SERVICE>__field=value, or `make up SET="sim:scene=delivery wbc:preset=delivery"`.
common:
  robot_id: rby1
  clock: wall
  log_level: info
  zenoh:
    mode: client
    connect: ["tcp/127.0.0.1:7447"]

router:
  listen: ["tcp/127.0.0.1:7447"]

sim:
  scene: laundry
  seed: 0
  # the task scenes' start posture (the WBC's nominal posture): hands reach 0.62 m ahead, fingers open sideways
  joints: {initial_posture: reach}

wbc:
  preset: laundry
  # Real time: state and command each lag up to a tick, and a dead-beat (gain 1) loop with that delay
  # oscillates (measured: 30-77 mm TCP error p50 in `make up`). Half gains give ~1 mm. Lockstep keeps gain 1.
  ee_gain: 0.5
  com_gain: 0.5
  posture_gain: 0.5

exec_bridge:
  client_id: bridge
  privileged: true  # the sim's ground truth for the expert backend (sim only)
  # the sim delivers every camera 40 ms after capture (sim.cameras.*.latency_ms): correct by the same amount
  cameras:
    head: {timestamp: receive, latency_ms: 40.0}
    wrist_left: {timestamp: receive, latency_ms: 40.0}
    wrist_right: {timestamp: receive, latency_ms: 40.0}

policy_server:
  backend:
    name: expert  # the scripted expert: solves the scene's task from the sim's privileged state
