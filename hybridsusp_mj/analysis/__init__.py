"""Analyses on linear models of the rig: optimal covariance bounds of each suspension concept."""
