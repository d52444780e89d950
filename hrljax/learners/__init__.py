"""Learners: pairs of pure functions (init/act/update) over explicit state (optax style)."""
