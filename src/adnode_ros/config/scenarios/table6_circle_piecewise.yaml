# Table 6 (drone_env0): piecewise-constant wind, fixed in time: d_x = 0 N for x < 0 and 2 N for
# x >= 0. Circle tracking, p_ref(t) = 0.5 m (cos 2 pi t/5 s, sin 2 pi t/5 s, 0): each lap crosses
# the boundary twice. From the 8 cube vertices; RMSE after the first second. 16 runs.
name: table6_circle_piecewise
robot: quadrotor
task: circle
planner: ../mppi_quadrotor.yaml
reference: {type: circle, radius: 0.5, period_s: 5.0, centre: [0.0, 0.0, 0.0]}
starts: {generator: cube_vertices, edge_m: 0.4}
wind: {name: piecewise}
step_limit: 250
success: {window_s: 1.0}
seeds: {first: 0, count: 16}
