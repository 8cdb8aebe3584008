# Table 2 (diffdrive_env2): goal reaching, uniform friction t ~ U[0, 1] redrawn every 5 steps.
name: table2_goal_tv5
robot: diffdrive
task: goal
planner: ../mppi_diffdrive_goal.yaml
goal: [0.0, 0.0]
starts: {generator: boundary, x: 1.0, y_range: [-0.8, 0.8]}
step_limit: 150
success: {tolerance_m: 0.01}
seeds: {first: 0, count: 50}
field: {name: time_varying, period_steps: 5}
