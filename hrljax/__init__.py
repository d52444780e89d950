"""hrljax: human-robot collaborative reinforcement learning experiments in bulk.

Every learner, environment and simulated advisor is a pure JAX function over stacked
pytrees, so the seeds, advisor variants and hyperparameter cells of one experiment run
as one ``jit(vmap(...))`` program. See README.md for the quick start.
"""

__version__ = "0.1.0"
