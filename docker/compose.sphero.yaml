# The real Sphero BOLT graph (adnode graph sphero: sphero_driver, camera_driver,
# camera_blob_tracker, state_estimator, texture_labeler, random_driver, bag_recorder; with
# --driver mppi latent_inference + mppi_planner instead of random_driver).
#   docker compose -f docker/compose.sphero.yaml up --build
# Needs BlueZ running on the host (bleak talks to it over the system D-Bus) and the overhead
# camera as /dev/video0. Name the robot in sphero_driver.yaml (toy_name) and mount your copy.
services:
  sphero:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    image: adnode_ros:jazzy
    network_mode: host         # DDS discovery; BLE itself goes through the host's BlueZ
    ipc: host
    init: true
    stop_signal: SIGINT        # = Ctrl-C: the driver stops the robot and disconnects
    stop_grace_period: 40s     # a lost link may keep a Bluetooth call busy for 10 s
    environment:
      ROS_DOMAIN_ID: ${ROS_DOMAIN_ID:-0}
    devices:
      - /dev/video0:/dev/video0
    volumes:
      - /run/dbus/system_bus_socket:/run/dbus/system_bus_socket   # host BlueZ over D-Bus
      - ../out:/adnode_ros/out
      # your robot's settings (toy_name, LED patches) and camera calibration:
      # - ./my_sphero_driver.yaml:/adnode_ros/src/adnode_ros/config/sphero_driver.yaml:ro
      # - ./my_camera.yaml:/adnode_ros/src/adnode_ros/config/overhead_camera.yaml:ro
      # - ./my_tracker.yaml:/adnode_ros/src/adnode_ros/config/camera_blob_tracker.yaml:ro
    # some hosts' AppArmor profiles block D-Bus from containers; then uncomment:
    # security_opt: ["apparmor:unconfined"]
    # a new bag per run (a bag is never overwritten)
    command: ["bash", "-c", "exec adnode graph sphero --log-dir out/docker_sphero/logs --record out/docker_sphero/bag_$$(date +%Y%m%d_%H%M%S)"]
