"""Perception without ROS: the colour-blob tracker (image -> planar pose), the finite-difference
state estimator (poses -> state), camera calibration files and video sources."""
