# Table 6 (drone_env0): piecewise-constant wind, fixed in time: d_x = 0 N for x < 0 and 2 N for
# x >= 0 (docs/architecture.md "Task geometry"). Goal reaching and hovering from the 8 vertices of the 0.4 m
# cube (seed s -> vertex s mod 8; half the vertices start in the wind) to the origin, on the
# boundary, for 5 s; RMSE over the last second. 16 runs = 8 vertices x 2.
name: table6_hover_piecewise
robot: quadrotor
task: hover
planner: ../mppi_quadrotor.yaml
goal: [0.0, 0.0, 0.0]
starts: {generator: cube_vertices, edge_m: 0.4}
wind: {name: piecewise}
step_limit: 250
success: {window_s: 1.0}
seeds: {first: 0, count: 16}
