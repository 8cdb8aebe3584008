"""Online dynamics learning, both forms of the paper, in one place:

* form (a), :mod:`.latent_regression`: Algorithm 1, the adaptive module h regressed onto
  g(e_k) over experience replay (needs privileged e_k: simulation);
* form (b), :mod:`.env_estimator`: no privileged data, an estimate ê of the environment factors
  through the frozen g and state net, z̃ = g(ê), with its change test;
* :mod:`.worker`: form (b) in a background thread, for the latent node that must keep
  answering.

The evaluation's adapt-then-freeze protocol over these (the online rows of Tables 3 and 6 and
the online experiment) is eval/online.py.
"""
