# 3-D wind table (issue 27; not in the paper): the fan at (-1, 0, 0) m blowing along +x with its 0.5 N/sqrt(s) Brownian noise on all three axes.
# One lap of the 0.5 m circle in 5 s from the cube vertices, RMSE after the first second; 16 runs (seed s -> vertex s mod 8; the seed also draws the noise and the warm-up actions).
name: wind3d_circle_fan_xyz
robot: quadrotor
task: circle
planner: ../mppi_quadrotor.yaml
reference: {type: circle, radius: 0.5, period_s: 5.0, centre: [0.0, 0.0, 0.0]}
starts: {generator: cube_vertices, edge_m: 0.4}
wind: {name: fan, noise_axes: xyz}   # the fan with its Brownian noise on x, y and z
step_limit: 250
success: {window_s: 1.0}   # RMSE after the first second
seeds: {first: 0, count: 16}
