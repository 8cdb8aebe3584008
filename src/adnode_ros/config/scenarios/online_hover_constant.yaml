# Online-learning experiment (paper appendix "Online dynamics learning", text only): constant
# wind d_x = 3.5 N (far outside the training range [-1, 1] N). Held-out hover episodes from the
# 8 vertices of the 0.4 m cube to the origin, 5 s, RMSE over the last second. 40 runs: online seed
# g = s // 8 evaluates its adapted model on seeds 8g ... 8g + 7 (the 8 vertices), g = 0 ... 4.
name: online_hover_constant
robot: quadrotor
task: hover
planner: ../mppi_quadrotor.yaml
goal: [0.0, 0.0, 0.0]
starts: {generator: cube_vertices, edge_m: 0.4}
wind: {name: constant, d_x: 3.5}
step_limit: 250
success: {window_s: 1.0}
seeds: {first: 0, count: 40}
