# Table 5 (fix_env_diffdrive): goal reaching on the three piecewise-constant layouts, pooled.
name: table5_goal_piecewise
robot: diffdrive
task: goal
planner: ../mppi_diffdrive_goal.yaml
goal: [0.0, 0.0]
starts: {generator: boundary, x: 1.0, y_range: [-0.8, 0.8]}
step_limit: 150
success: {tolerance_m: 0.01}
seeds: {first: 0, count: 50}
field:
  per_seed:              # seed s uses layout s mod 3; the table pools the runs
    - {name: quadrants}
    - {name: stripes}
    - {name: checkerboard}
