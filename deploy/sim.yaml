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

wbc:
  preset: laundry

exec_bridge:
  client_id: bridge

policy_server:
  backend:
    name: scripted
