"""Evaluation: multi-step prediction error, closed-loop tasks, the paper's tables, plots."""
