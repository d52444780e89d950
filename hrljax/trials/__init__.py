"""Trials: how a learner, an environment and an advisor meet for one whole run."""
