# The AD-NODE paper's reported results, transcribed by hand from its tables for side-by-side
# comparison (the "(paper)" columns of every table this package prints).
# Source: Shao-Yi Yu, Jen-Wei Wang, Maya Horii, Vikas Garg, Tarek Zohdi, "AD-NODE: Adaptive
# Dynamics Learning with Neural ODEs for Mobile Robots Control" (University of California,
# Berkeley; arXiv preprint), Tables 1-7 and Appendix.
# A value is [mean, std]; a bare number has no std; ">0.1" / ">0.2" are bounds as printed.
# Models: mlp_p1, mlp_p2, cadm, meta, fixed_node, adnode_p1, adnode_p2.
diffdrive_env1:            # Table 1: spatially continuous (radial) friction
  goal_success_pct: {mlp_p1: 2, mlp_p2: 2, cadm: 16, meta: 10, fixed_node: 74, adnode_p1: 76, adnode_p2: 98}
  path_rmse_m: {mlp_p1: ">0.1", mlp_p2: ">0.1", cadm: ">0.1", meta: [0.0534, 0.0277],
                fixed_node: [0.0451, 0.0150], adnode_p1: [0.0262, 0.0133], adnode_p2: [0.0206, 0.0116]}
diffdrive_env2:            # Table 2: time-varying friction, re-drawn every 5 / 10 / 20 control steps
  goal_success_pct:
    mlp_p1: [2, 2, 0]
    mlp_p2: [0, 0, 2]
    cadm: [12, 10, 14]
    meta: [16, 14, 18]
    fixed_node: [66, 62, 60]
    adnode_p1: [74, 76, 74]
    adnode_p2: [92, 94, 94]
  path_rmse_m:             # per period 5 / 10 / 20
    mlp_p1: [">0.1", ">0.1", ">0.1"]
    mlp_p2: [">0.1", ">0.1", ">0.1"]
    cadm: [">0.1", ">0.1", ">0.1"]
    meta: [[0.0296, 0.0209], [0.0397, 0.0217], [0.0540, 0.0328]]
    fixed_node: [[0.0382, 0.0122], [0.0347, 0.0154], [0.0436, 0.0143]]
    adnode_p1: [[0.0239, 0.0154], [0.0237, 0.0150], [0.0251, 0.0158]]
    adnode_p2: [[0.0242, 0.0137], [0.0283, 0.0162], [0.0305, 0.0176]]
drone_env_all:             # Table 3: (i) sinusoidal wind every 10 steps, (ii) fan jet + Brownian noise; RMSE m
  env_i_goal_rmse_m: {mlp_p1: ">0.2", mlp_p2: ">0.2", cadm: ">0.2", meta: [0.0917, 0.0227],
                      fixed_node: [0.0662, 0.0106], adnode_p1: [0.0099, 0.0044], adnode_p2: [0.0307, 0.0156]}
  env_i_path_rmse_m: {mlp_p1: ">0.2", mlp_p2: ">0.2", cadm: ">0.2", meta: [0.1430, 0.0741],
                      fixed_node: [0.0547, 0.0190], adnode_p1: [0.0356, 0.0203], adnode_p2: [0.0485, 0.0258]}
  env_ii_goal_rmse_m: {mlp_p1: ">0.2", mlp_p2: ">0.2", cadm: ">0.2", meta: [0.0985, 0.0209],
                       fixed_node: [0.0647, 0.0083], adnode_p1: [0.0122, 0.0073], adnode_p2: [0.0221, 0.0137]}
  env_ii_path_rmse_m: {mlp_p1: ">0.2", mlp_p2: ">0.2", cadm: ">0.2", meta: [0.1184, 0.0661],
                       fixed_node: [0.0486, 0.0132], adnode_p1: [0.0341, 0.0115], adnode_p2: [0.0300, 0.0182]}
sphero_real_world:         # Table 4: Sphero BOLT on a pool table with paper patches; RMSE mm, 3 runs each
  goal_rmse_mm: {fixed_node: [[21.2664, 12.3345], [27.2460, 11.7591]], adnode_p2: [[7.6608, 3.0324], [3.7221, 0.8207]]}
  path_rmse_mm: {fixed_node: [[45.6741, 21.0615], [28.5800, 7.4442]], adnode_p2: [[20.7651, 3.3972], [24.1680, 1.2369]]}
  layouts: [layout_1_start_on_table, layout_2_start_on_paper]
fix_env_diffdrive:         # Table 5: piecewise-constant friction layouts, fixed in time
  goal_success_pct: {mlp_p1: 2, mlp_p2: 2, cadm: 28, meta: 12, fixed_node: 32, adnode_p1: 94, adnode_p2: 94}
  path_rmse_m: {mlp_p1: ">0.1", mlp_p2: ">0.1", cadm: ">0.1", meta: [0.0430, 0.0311],
                fixed_node: [0.0463, 0.0153], adnode_p1: [0.0174, 0.0072], adnode_p2: [0.0207, 0.0130]}
drone_env0:                # Table 6: piecewise-constant wind layouts, fixed in time; RMSE m
  goal_rmse_m: {mlp_p1: ">0.2", mlp_p2: ">0.2", cadm: ">0.2", meta: [0.0516, 0.0412],
                fixed_node: [0.0992, 0.0576], adnode_p1: [0.0133, 0.0081], adnode_p2: [0.0332, 0.0218]}
  path_rmse_m: {mlp_p1: ">0.2", mlp_p2: ">0.2", cadm: ">0.2", meta: ">0.2",
                fixed_node: [0.1218, 0.0372], adnode_p1: [0.0813, 0.0302], adnode_p2: [0.1026, 0.0468]}
mck_performance:           # Table 7: mass-spring-damper, AD-NODE only, 20 runs per regime, after reaching the goal
  regimes: [fixed_standard, fixed_moderate, fixed_extreme, changing_standard, changing_moderate, changing_extreme]
  position_rmse_mm: [[5.600, 0.524], [5.500, 0.609], [5.819, 1.106], [5.682, 0.399], [5.993, 0.734], [5.884, 2.231]]
  velocity_rmse_mm_s: [[2.497, 0.746], [3.890, 2.136], [5.480, 3.675], [2.131, 0.378], [2.408, 0.581], [3.668, 1.792]]
online_learning:           # Appendix "Online dynamics learning" (text, no table): quadrotor, wind > 3 N
  position_rmse_m: {offline: [0.1649, 0.0221], online: [0.0646, 0.0153]}
