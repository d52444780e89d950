"""The experiment engine: spec -> grid -> runner -> results -> tables.

Python use, the same as the CLI::

    from hrljax.experiment import load_spec, run_experiment, RunOptions
    result = run_experiment(load_spec("q_lambda_bag_shake", overrides=["learner.alpha=[0.02,0.05]"],
                                      replicates=256), RunOptions(out="results/qlam"))
"""

from hrljax.experiment.runner import RunOptions, run_experiment
from hrljax.experiment.spec import load_spec

__all__ = ["RunOptions", "load_spec", "run_experiment"]
