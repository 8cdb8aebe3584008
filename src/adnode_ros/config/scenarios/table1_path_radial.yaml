# Table 1 (paper Table 1, diffdrive_env1): stadium path tracking on the radial field.
name: table1_path_radial
robot: diffdrive
task: path
planner: ../mppi_diffdrive_path.yaml
reference: {type: stadium}
starts: {generator: stadium, position_jitter_m: 0.05, heading_jitter_rad: 0.3}
step_limit: 753          # 2·L / (v_ref·dt) with L = 4.513 m, v_ref = 0.3 m/s, dt = 0.04 s
success: {fail_rmse_m: 1.0}
seeds: {first: 0, count: 20}
field: {name: radial}
