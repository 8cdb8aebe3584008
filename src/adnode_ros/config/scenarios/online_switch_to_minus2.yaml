# Online switching experiment (issue 17, not in the paper): the models adapted in the online
# experiment's constant 3.5 N wind (adaptation_wind: the same adapted checkpoints) hover in a
# wind that steps from 3.5 N to -2.0 N at t = 2 s. Held-out hover from the 8 vertices of the 0.4 m
# cube to the origin, 5 s, RMSE over the last second (after the step). 16 runs: online seeds 0, 1.
name: online_switch_to_minus2
robot: quadrotor
task: hover
planner: ../mppi_quadrotor.yaml
goal: [0.0, 0.0, 0.0]
starts: {generator: cube_vertices, edge_m: 0.4}
wind: {name: step, before: [3.5, 0.0, 0.0], after: [-2.0, 0.0, 0.0], at_s: 2.0}
adaptation_wind: {name: constant, d_x: 3.5}
step_limit: 250
success: {window_s: 1.0}
seeds: {first: 0, count: 16}
