"""Evaluation: closed-loop tasks, the paper's tables, statistics, the report, plots (the
multi-step prediction error is training/prediction.py)."""
