"""The shipped experiment files: each loads, resolves and has valid reporting (no run), and
the one-program MJX comparison's Q(lambda) condition is Q(lambda)."""

from __future__ import annotations

import jax
import numpy as np
import pytest

from hrljax.core import keys
from hrljax.experiment.grid import resolve
from hrljax.experiment.runner import check_reporting
from hrljax.experiment.spec import available_experiments, load_spec


@pytest.mark.parametrize("name", sorted(available_experiments()))
def test_experiment_file_resolves_and_reports(name):
    spec = load_spec(name)
    grid = resolve(spec)
    assert grid.cells and grid.groups
    check_reporting(spec, grid)


def _program_and_params(spec, **where):
    """The trial of the one cell ``where`` selects, and that cell's params for ``RUNS`` runs."""
    grid = resolve(spec)
    (cell,) = grid.select(where, "test")
    group, row = grid.group_of(cell)
    return group.trial(), group.stacked_params(np.full(RUNS, row))


RUNS = 4
FAST = ["env.backend=kinematic", "env.substeps=1", "trial.episodes=16"]  # the learners are under test, not the physics


def test_one_program_comparison_runs_q_lambda_bit_for_bit():
    """cq_lambda_vs_q_lambda_mjx's "Q(lambda)" condition (CQ(lambda), keep-current advisor,
    no explorative answers) against the q_lambda learner of cq_lambda_vs_q_lambda, on the
    same run keys; the CQ(lambda) condition differs (the comparison is not vacuous)."""
    one = load_spec("cq_lambda_vs_q_lambda_mjx", overrides=FAST)
    two = load_spec("cq_lambda_vs_q_lambda", overrides=FAST + ["env.reward_timing=episode_end"])
    run_keys = keys.run_keys(0, np.zeros(RUNS, np.uint32), np.arange(RUNS, dtype=np.uint32))
    trial_q, params_q = _program_and_params(two, **{"learner.name": "q_lambda"})
    trial_k, params_k = _program_and_params(one, condition="Q(lambda)")
    trial_e, params_e = _program_and_params(one, condition="CQ(lambda)")
    assert len(resolve(one).groups) == 1  # both conditions share one program
    q = jax.tree.map(np.asarray, jax.jit(jax.vmap(trial_q))(run_keys, params_q))
    k = jax.tree.map(np.asarray, jax.jit(jax.vmap(trial_k))(run_keys, params_k))
    e = jax.tree.map(np.asarray, jax.jit(jax.vmap(trial_e))(run_keys, params_e))
    assert k["advised"].sum() > 0  # the keep-current advisor was asked
    for name, value in q.items():
        assert k[name].tobytes() == value.tobytes(), name
    assert not np.array_equal(e["duration_s"], q["duration_s"])
