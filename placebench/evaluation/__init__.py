"""Evaluation: metrics, confidence intervals and paired tests, loop closure, breakdowns by condition."""
