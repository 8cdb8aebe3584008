"""Benchmarks run by ``adnode bench planner | graph | train``: they print tables (see
benchmarks/README.md for a recorded run); tests run them with tiny sizes and never time them."""
