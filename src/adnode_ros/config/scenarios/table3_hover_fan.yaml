# Table 3 (drone_env_all): (ii) fan at (-1, 0, 0) m blowing along +x (jet radius 0.2 m widening at
# tan 15 deg, peak 10 m/s, 0.2 N s/m) plus Brownian noise 0.5 N/sqrt(s) drawn from the seed.
# Goal reaching and hovering: from the 8 vertices of the 0.4 m cube (seed s -> vertex s mod 8)
# to the origin for 5 s; RMSE over the last second. 16 runs = 8 vertices x 2 (the seed also draws
# the wind's phase / noise and the warm-up actions, so every model meets the same 16 episodes).
name: table3_hover_fan
robot: quadrotor
task: hover
planner: ../mppi_quadrotor.yaml
goal: [0.0, 0.0, 0.0]
starts: {generator: cube_vertices, edge_m: 0.4}
wind: {name: fan}          # noise 0.5 N/sqrt(s), drawn from the episode seed
step_limit: 250            # 5 s at 0.02 s, warm-up included
success: {window_s: 1.0}   # RMSE over the last second
seeds: {first: 0, count: 16}
