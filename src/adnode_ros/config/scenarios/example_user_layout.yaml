# A user's own experiment: a hand-drawn floor (a slippery band with a grippy disc in it) and a
# waypoint path. Run it with: adnode eval run --scenario <this file> --model adnode_p2 fixed_node
name: example_user_layout
description: L-shaped waypoint path across a slippery band
robot: diffdrive
task: path
planner: ../mppi_diffdrive_path.yaml
reference:
  type: waypoints
  points: [[-0.8, -0.6], [0.6, -0.6], [0.6, 0.6]]
  closed: false
starts:
  generator: explicit
  states: [[-0.8, -0.6, 0.0]]          # [x, y, θ]; seed s uses entry s mod n
field:
  name: regions
  default: 0.0                          # non-slippery
  regions:                              # later regions are drawn over earlier ones
    - {rect: [-0.2, -1.0, 0.4, 1.0], t: 1.0}
    - {circle: [0.1, -0.6, 0.1], t: 0.0}
step_limit: 400
seeds: [0, 1, 2]
