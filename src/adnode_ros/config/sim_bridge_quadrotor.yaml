# sim_bridge for the quadrotor under the sinusoidal wind of Table 3 (i), lock-step.
sim_bridge:
  ros__parameters:
    robot: quadrotor
    wind: sinusoidal
    seed: 0
    mode: lockstep
    initial_state: [0.2, 0.2, 0.2, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]
