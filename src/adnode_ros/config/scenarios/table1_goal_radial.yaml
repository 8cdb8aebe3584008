# Table 1 (paper Table 1, diffdrive_env1): goal reaching on the radial friction field.
name: table1_goal_radial
robot: diffdrive
task: goal
planner: ../mppi_diffdrive_goal.yaml
goal: [0.0, 0.0]
starts: {generator: boundary, x: 1.0, y_range: [-0.8, 0.8]}
step_limit: 150
success: {tolerance_m: 0.01}
seeds: {first: 0, count: 50}
field: {name: radial}
