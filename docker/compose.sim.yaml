# The diff-drive simulation graph in lock-step (adnode graph sim_diffdrive: sim_bridge,
# camera_blob_tracker, state_estimator, latent_inference, mppi_planner, bag_recorder).
#   docker compose -f docker/compose.sim.yaml up --build      (Ctrl-C stops every node)
# Logs and the recorded bag land in ./out on the host.
services:
  sim:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    image: adnode_ros:jazzy
    network_mode: host         # DDS discovery with ROS 2 tools on the host
    ipc: host                  # Fast DDS shared memory carries the camera frames
    init: true                 # forwards the stop signal to adnode graph
    stop_signal: SIGINT        # = Ctrl-C: every node exits cleanly, the bag is closed
    stop_grace_period: 30s
    environment:
      ROS_DOMAIN_ID: ${ROS_DOMAIN_ID:-0}
    volumes:
      - ../out:/adnode_ros/out
    # a new bag per run (a bag is never overwritten)
    command: ["bash", "-c", "exec adnode graph sim_diffdrive --log-dir out/docker_sim/logs --record out/docker_sim/bag_$$(date +%Y%m%d_%H%M%S)"]
