# Table 3 (drone_env_all): (i) sinusoidal wind d_x = 1.5 + 1.0 sin(2 pi t / 2 s + phi), phi ~ U[0,
# 2 pi) from the seed, updated every 10 control steps.
# Goal reaching and hovering: from the 8 vertices of the 0.4 m cube (seed s -> vertex s mod 8)
# to the origin for 5 s; RMSE over the last second. 16 runs = 8 vertices x 2 (the seed also draws
# the wind's phase / noise and the warm-up actions, so every model meets the same 16 episodes).
name: table3_hover_sinusoidal
robot: quadrotor
task: hover
planner: ../mppi_quadrotor.yaml
goal: [0.0, 0.0, 0.0]
starts: {generator: cube_vertices, edge_m: 0.4}
wind: {name: sinusoidal}   # mean 1.5 N, amplitude 1.0 N, period 2 s, held 10 steps
step_limit: 250            # 5 s at 0.02 s, warm-up included
success: {window_s: 1.0}   # RMSE over the last second
seeds: {first: 0, count: 16}
