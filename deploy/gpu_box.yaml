# Remote GPU box: only the policy server, as a zenoh client of the robot workstation's router.
#   python -m services.policy_server --config deploy/gpu_box.yaml --set zenoh.connect='["tcp/ROBOT_IP:7447"]'
# Action times are anchored to the robot's observation time, so this host's clock does not matter.
common:
  robot_id: rby1
  clock: wall
  zenoh:
    mode: client
    connect: ["tcp/192.0.2.10:7447"]   # the robot workstation (replace; TLS comes in a later issue)
    lease_ms: 1000

policy_server:
  backend:
    name: hommi
    options:
      checkpoint: /models/hommi/laundry
      device: cuda
