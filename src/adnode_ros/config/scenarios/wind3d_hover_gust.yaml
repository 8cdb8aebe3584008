# 3-D wind table (issue 27; not in the paper): hovering through a gust beyond every training
# range: 3 N along +y from t = 1 s for 1 s (the x-only models saw |d_x| <= 1 N, the 3-D set the
# range models/README.md states). Hovering at the origin from the 8 vertices of the 0.4 m cube,
# 5 s, RMSE over the last second; 16 runs.
name: wind3d_hover_gust
robot: quadrotor
task: hover
planner: ../mppi_quadrotor.yaml
goal: [0.0, 0.0, 0.0]
starts: {generator: cube_vertices, edge_m: 0.4}
wind: {name: gust, force: [0.0, 3.0, 0.0], start_s: 1.0, duration_s: 1.0}
step_limit: 250
success: {window_s: 1.0}   # RMSE over the last second
seeds: {first: 0, count: 16}
