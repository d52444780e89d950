"""Independent plain-NumPy implementations, written loop by loop from the papers.

They exist for two reasons: tests compare the JAX components against them step by step,
and benchmarks time them as the "one robot run at a time" baseline. They share no code
with the JAX implementations on purpose.
"""
