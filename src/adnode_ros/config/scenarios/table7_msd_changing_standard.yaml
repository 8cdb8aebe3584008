# Table 7 (mck_performance): mass-spring-damper goal reaching, changing mass, standard regime
# (changing: 5 kg, then the regime's mass after 150 steps). Errors from the first step within
# 10 mm and 10 mm/s of the goal to step 400.
name: table7_msd_changing_standard
robot: msd
task: msd_goal
planner: ../mppi_msd.yaml
goal: [0.0]
starts: {generator: uniform, low: [0.3, 0.0], high: [1.0, 0.0]}   # x0 (m), at rest
mass: {regime: standard, changing: true}
step_limit: 400
success: {tolerance_m: 0.01, velocity_tolerance_m_s: 0.01}
seeds: {first: 0, count: 20}
