# 3-D wind table (issue 27; not in the paper): the fan at (-1, 0, 0) m blowing along +x with its 0.5 N/sqrt(s) Brownian noise on all three axes.
# Hovering at the origin from the 8 vertices of the 0.4 m cube, 5 s, RMSE over the last second; 16 runs (seed s -> vertex s mod 8; the seed also draws the noise and the warm-up actions).
name: wind3d_hover_fan_xyz
robot: quadrotor
task: hover
planner: ../mppi_quadrotor.yaml
goal: [0.0, 0.0, 0.0]
starts: {generator: cube_vertices, edge_m: 0.4}
wind: {name: fan, noise_axes: xyz}   # the fan with its Brownian noise on x, y and z
step_limit: 250
success: {window_s: 1.0}   # RMSE over the last second
seeds: {first: 0, count: 16}
