"""Data collection: the robots' random-action policies run on the simulators and written as
rosbag2 bags (``simulated``: diff-drive, quadrotor, mass-spring-damper; ``sphero``: the Sphero
stand-in through the graph's camera pipeline and random driver). Above the closed loop and the
bag layer (data/), which it uses."""
