"""Environments: pure JAX functions over explicit state and params (gymnax style)."""
