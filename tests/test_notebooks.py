"""The analysis notebooks run end to end on tiny result sets (the same code path as real ones)."""

from __future__ import annotations

import os
from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

from hrljax.experiment.runner import RunOptions, run_experiment
from hrljax.experiment.spec import load_spec

ROOT = Path(__file__).resolve().parents[1]


def tiny_run(name, out, *overrides, seeds=2):
    run_experiment(load_spec(name, overrides=list(overrides), replicates=seeds), RunOptions(out=out, progress=False))


def execute(notebook: str, env: dict) -> nbformat.NotebookNode:
    nb = nbformat.read(ROOT / "notebooks" / notebook, as_version=4)
    old = {k: os.environ.get(k) for k in env}
    os.environ.update(env)
    try:
        NotebookClient(nb, timeout=600, kernel_name="python3",
                       resources={"metadata": {"path": str(ROOT / "notebooks")}}).execute()
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    return nb


def images(nb) -> int:
    return sum(1 for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
               if "image/png" in o.get("data", {}))


@pytest.mark.slow
def test_cq_lambda_notebook(tmp_path, monkeypatch):
    from tests.test_cli import saved_figures

    bars = saved_figures(monkeypatch, lambda fig: (fig.axes[-1].get_ylabel(), [t.get_text() for t in fig.axes[-1].texts]))
    small = ["trial.episodes=12", "env.max_actions=30", "learner.cq_lambda.forced_autonomous=2"]
    tiny_run("cq_lambda_vs_q_lambda", tmp_path / "cq", *small, seeds=3)
    # Fig. 2's bars of advised runs carry the paper's 12 % interventions, read on their axis
    assert bars["fig2_l_ave.png"] == ("share of runs with advised (bars; dashed: the paper)", ["paper 0.12 (all)"])
    # narrowed with --set as a user trying it would (a fixed setting is no column of summary.csv)
    tiny_run("cq_lambda_advisor_sweep", tmp_path / "sweep", "trial.episodes=6", "env.max_actions=20",
             "advisor.noise=0", "learner.backup=false", seeds=1)
    nb = execute("cq_lambda.ipynb", {"HRLJAX_CQ_RESULTS": str(tmp_path / "cq"),
                                     "HRLJAX_SWEEP_RESULTS": str(tmp_path / "sweep")})
    assert images(nb) >= 2


@pytest.mark.slow
def test_mint_notebook(tmp_path):
    """Three of the four experiments' folders: the notebook draws those and names the one left
    out (a missing folder stopped it at its first cell)."""
    for name in ("mint_kitchen_subgoals", "mint_kitchen_advice", "mint_sorting_feedback"):
        tiny_run(name, tmp_path / name, "trial.episodes=6", "trial.n_eval=2")
    nb = execute("mint.ipynb", {"HRLJAX_MINT_RESULTS": str(tmp_path)})
    assert images(nb) >= 1
    said = "".join(o.get("text", "") for o in nb.cells[1].outputs)
    assert "left out:" in said and "run `hrljax run mint_kitchen_feedback` first" in said, said


@pytest.mark.slow
def test_itbf_notebook(tmp_path):
    small = ["env.laser_beams=15", "learner.n_decision=4", "learner.n_observation=2", "learner.max_states=24",
             "trial.laps=2", "trial.unseen_laps=1"]
    tiny_run("itbf_wall_following", tmp_path / "itbf", *small)
    tiny_run("itbf_human_kinds", tmp_path / "humans", *small, seeds=1)
    nb = execute("itbf.ipynb", {"HRLJAX_ITBF_RESULTS": str(tmp_path / "itbf"),
                                "HRLJAX_ITBF_HUMANS_RESULTS": str(tmp_path / "humans")})
    assert images(nb) >= 2


@pytest.mark.slow
def test_dqn_table_notebook(tmp_path):
    """On a folder gridded over the camera's colour, not epsilon (Table 1's): the cells are
    told apart by the folder's own axes (it labelled both 'epsilon 0.1' and pooled them)."""
    small = ["env.image_size=84x84", "trial.episodes=20", "trial.block=10", "trial.eval_every=10",
             "learner.hidden=16"]
    tiny_run("dqn_table_images", tmp_path / "dqn", *small)
    nb = execute("dqn_table.ipynb", {"HRLJAX_DQN_RESULTS": str(tmp_path / "dqn")})
    assert images(nb) >= 3  # the images, the curves, the 'one test' scatter
    text = "".join(o.get("text", "") + str(o.get("data", {}).get("text/plain", ""))
                   for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []))
    assert "images 84x84 grey, 84x84 rgb" in text
    for cell in (7, 9):  # the OPCR table and the 'one test' summary: a row per colour
        table = "".join(str(o.get("data", {}).get("text/plain", "")) for o in nb.cells[cell].outputs)
        assert "env.colour=rgb" in table and "env.colour=grey" in table, table


@pytest.mark.slow
def test_bag_knot_notebook(tmp_path):
    # a sweep as a user makes one: 4 cells, 5 panels in two rows
    tiny_run("q_lambda_bag_shake", tmp_path / "q", "trial.episodes=4", "env.max_actions=20", "learner.alpha=[0.05,0.1]")
    tiny_run("q_lambda_bag_shake_mjx", tmp_path / "mjx", "trial.episodes=2", "env.max_actions=3",
             "env.backend=mjx", seeds=1)  # narrowed: env.backend is then no column of its summary.csv
    nb = execute("bag_knot.ipynb", {"HRLJAX_Q_BAG_RESULTS": str(tmp_path / "q"),
                                    "HRLJAX_MJX_BAG_RESULTS": str(tmp_path / "mjx")})
    assert images(nb) >= 5
    # the MJX experiment's policy figure (a rerun of its median run, rolled out greedily and
    # drawn): made on the way, and checked nowhere else end to end
    assert (tmp_path / "mjx" / "learned_policy_mjx.png").stat().st_size > 20_000


def test_a_notebook_finds_its_results_or_says_what_to_run(tmp_path, monkeypatch, capsys):
    from hrljax.core.errors import ResultsError
    from hrljax.experiment.results import results_folder

    monkeypatch.delenv("HRLJAX_SOME_RESULTS", raising=False)
    with pytest.raises(ResultsError, match="run `hrljax run q_lambda_bag_shake` first.*HRLJAX_SOME_RESULTS"):
        results_folder("q_lambda_bag_shake", "HRLJAX_SOME_RESULTS", root=tmp_path)
    (tmp_path / "q_lambda_bag_shake").mkdir()
    (tmp_path / "q_lambda_bag_shake" / "spec.json").write_text('{"name": "q_lambda_bag_shake"}')
    assert results_folder("q_lambda_bag_shake", "HRLJAX_SOME_RESULTS", root=tmp_path) == tmp_path / "q_lambda_bag_shake"
    assert capsys.readouterr().out == ""
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (elsewhere / "spec.json").write_text('{"name": "itbf_wall_following"}')
    monkeypatch.setenv("HRLJAX_SOME_RESULTS", str(elsewhere))
    assert results_folder("q_lambda_bag_shake", "HRLJAX_SOME_RESULTS", root=tmp_path) == elsewhere
    assert "holds the results of experiment 'itbf_wall_following', read here as 'q_lambda_bag_shake'" in capsys.readouterr().out
