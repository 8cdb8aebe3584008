# sim_bridge for the mass-spring-damper, extreme mass regime, lock-step.
sim_bridge:
  ros__parameters:
    robot: msd
    mass_regime: extreme
    seed: 0
    mode: lockstep
