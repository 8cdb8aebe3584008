# Table 3 (drone_env_all): (ii) fan at (-1, 0, 0) m blowing along +x (jet radius 0.2 m widening at
# tan 15 deg, peak 10 m/s, 0.2 N s/m) plus Brownian noise 0.5 N/sqrt(s) drawn from the seed.
# Circle tracking: p_ref(t) = 0.5 m (cos 2 pi t/5 s, sin 2 pi t/5 s, 0), one lap in 5 s, from the
# 8 vertices of the 0.4 m cube (seed s -> vertex s mod 8); RMSE to the time-indexed reference after
# the first second. 16 runs = 8 vertices x 2.
name: table3_circle_fan
robot: quadrotor
task: circle
planner: ../mppi_quadrotor.yaml
reference: {type: circle, radius: 0.5, period_s: 5.0, centre: [0.0, 0.0, 0.0]}
starts: {generator: cube_vertices, edge_m: 0.4}
wind: {name: fan}          # noise 0.5 N/sqrt(s), drawn from the episode seed
step_limit: 250            # one lap, 5 s
success: {window_s: 1.0}   # RMSE after the first second
seeds: {first: 0, count: 16}
