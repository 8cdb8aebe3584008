# Table 5 (fix_env_diffdrive): stadium path tracking on the piecewise layouts, pooled.
name: table5_path_piecewise
robot: diffdrive
task: path
planner: ../mppi_diffdrive_path.yaml
reference: {type: stadium}
starts: {generator: stadium, position_jitter_m: 0.05, heading_jitter_rad: 0.3}
step_limit: 753          # 2·L / (v_ref·dt) with L = 4.513 m, v_ref = 0.3 m/s, dt = 0.04 s
success: {fail_rmse_m: 1.0}
seeds: {first: 0, count: 20}
field:
  per_seed:              # seed s uses layout s mod 3; the table pools the runs
    - {name: quadrants}
    - {name: stripes}
    - {name: checkerboard}
