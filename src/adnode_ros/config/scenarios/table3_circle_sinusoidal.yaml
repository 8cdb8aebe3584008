# Table 3 (drone_env_all): (i) sinusoidal wind d_x = 1.5 + 1.0 sin(2 pi t / 2 s + phi), phi ~ U[0,
# 2 pi) from the seed, updated every 10 control steps.
# Circle tracking: p_ref(t) = 0.5 m (cos 2 pi t/5 s, sin 2 pi t/5 s, 0), one lap in 5 s, from the
# 8 vertices of the 0.4 m cube (seed s -> vertex s mod 8); RMSE to the time-indexed reference after
# the first second. 16 runs = 8 vertices x 2.
name: table3_circle_sinusoidal
robot: quadrotor
task: circle
planner: ../mppi_quadrotor.yaml
reference: {type: circle, radius: 0.5, period_s: 5.0, centre: [0.0, 0.0, 0.0]}
starts: {generator: cube_vertices, edge_m: 0.4}
wind: {name: sinusoidal}   # mean 1.5 N, amplitude 1.0 N, period 2 s, held 10 steps
step_limit: 250            # one lap, 5 s
success: {window_s: 1.0}   # RMSE after the first second
seeds: {first: 0, count: 16}
