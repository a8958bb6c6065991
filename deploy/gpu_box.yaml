# Remote GPU box: only the policy server, as a zenoh client of the robot workstation's router, over mTLS.
#   python -m services.policy_server --config deploy/gpu_box.yaml --set zenoh.connect='["tls/ROBOT_IP:7447"]'
# Copy certs/ca.pem, certs/policy_server.pem and certs/policy_server.key from `make certs` on the robot (and
# nothing else: another service's key would be that service's identity). The router certificate must name the
# address dialled here (`make certs ROUTER_HOST=ROBOT_IP`), since the name is checked on connect.
# Action times are anchored to the robot's observation time, so this host's clock does not matter.
common:
  robot_id: rby1
  clock: wall
  zenoh:
    mode: client
    connect: ["tls/192.0.2.10:7447"]   # the robot workstation (replace)
    lease_ms: 1000
    shared_memory: false               # another host: nothing to share
    tls: {ca: certs/ca.pem, cert: certs/policy_server.pem, key: certs/policy_server.key}

policy_server:
  backend:
    name: hommi
    options:
      checkpoint: /models/hommi/laundry
      device: cuda
