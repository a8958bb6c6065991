# One host, simulation in lockstep: the sim waits for the WBC and the bridge every 10 ms control step, so a
# run is deterministic however slow the machine is (tests and CI). `make up CONFIG=deploy/lockstep.yaml`.
common:
  robot_id: rby1
  clock: lockstep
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
  lockstep_participants: [wbc, exec_bridge]

wbc:
  preset: laundry

exec_bridge:
  client_id: bridge
  privileged: true  # the sim's ground truth for the expert backend (sim only)
  # the sim delivers every camera 40 ms after capture (sim.cameras.*.latency_ms): correct by the same amount
  cameras:
    head: {timestamp: receive, latency_ms: 40.0}
    wrist_left: {timestamp: receive, latency_ms: 40.0}
    wrist_right: {timestamp: receive, latency_ms: 40.0}

policy_server:
  # The policy server never follows the sim clock: it only answers requests.
  clock: wall
  backend:
    name: expert  # the scripted expert: solves the scene's task from the sim's privileged state

viz:
  # The viewer never follows the sim clock (it must never make the sim wait): `make up VIZ=1`.
  clock: wall
