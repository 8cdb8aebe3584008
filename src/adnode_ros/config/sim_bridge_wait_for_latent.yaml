# What a graph with a latent node adds to the bridge's own file (adnode graph / the launch
# files, driver mppi): the first lock-step state waits until latent_inference's subscriptions
# of the bridge's topics (/cmd_applied, /sim/env_factors) are matched, so its history has step
# 0's pair; across hosts discovery can take seconds. A params file of yours read after this one
# may name more nodes (e.g. [latent_inference, goal_monitor]).
sim_bridge:
  ros__parameters:
    wait_for_subscribers: [latent_inference]
