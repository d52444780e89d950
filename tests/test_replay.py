"""The replayed human (advisors/replay.py): answers in request order, then keep or the last;
the paper's strategy replayed is the simulated expert run for run; bad traces are named;
a results folder knows which trace it was made from."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pandas as pd
import pytest

from hrljax.advisors import linguistic as ling
from hrljax.advisors.replay import ReplayAdvisor
from hrljax.core.errors import ResultsError, SpecError
from hrljax.experiment.runner import RunOptions, run_experiment
from hrljax.experiment.spec import load_spec
from tests.helpers import read_runs, tiny, to_toml

HEADER = "request,centre_x,centre_y,centre_z,swing_x,swing_y,swing_z,note\n"


def write(tmp_path, rows, name="trace.csv", header=HEADER):
    path = tmp_path / name
    path.write_text(header + "".join(r + "\n" for r in rows))
    return str(path)


def answers(advisor, n, after):
    ap = {"after": jnp.int32(("keep", "last").index(after))}
    state, out = advisor.init(jax.random.key(0), ap), []
    for i in range(n):
        advice, state = advisor.advise(jax.random.key(i), state, None, ap)
        out.append(np.asarray(advice))
    return np.stack(out)


def test_answers_come_in_request_order_then_keep_or_the_last(tmp_path):
    """Rows given out of order by their request column, options by name or index, a note
    column ignored; after the trace, keep current everywhere or the last answer again."""
    trace = write(tmp_path, [
        "2,0,1,2,3,4,0,second",
        "1,keep current,significantly increase,slightly decrease,4,3,2,first",
        "3, Slightly Increase ,2,2,2,2,2,",
    ])
    advisor = ReplayAdvisor({"trace": trace})
    first, second, third = [[2, 4, 1], [4, 3, 2]], [[0, 1, 2], [3, 4, 0]], [[3, 2, 2], [2, 2, 2]]
    np.testing.assert_array_equal(answers(advisor, 5, "keep"), [first, second, third, ling.KEEP_GRID, ling.KEEP_GRID])
    np.testing.assert_array_equal(answers(advisor, 5, "last"), [first, second, third, third, third])


def test_the_paper_strategy_replayed_is_the_simulated_expert_run_for_run(tmp_path):
    """CQ(lambda) advised by ``traces/sec5_strategy.csv`` (one answer, then the same again)
    gives the same runs as the simulated expert without exploration or noise, bit for bit,
    on common random numbers; the advice was asked for and changed the runs."""
    def experiment(advisor, **over):
        raw = tiny(learner__name="cq_lambda", experiment__pair_over=["advisor"], **over)
        raw["learner"]["cq_lambda"] = {"forced_autonomous": 1}
        raw["advisor"] = advisor
        return raw

    out = tmp_path / "runs"
    run_experiment(load_spec(experiment({"name": ["linguistic", "replay"], "linguistic": {"kind": "expert"},
                                         "replay": {"trace": "traces/sec5_strategy.csv", "after": "last"}})),
                   RunOptions(out=out, progress=False))
    df = read_runs(out)
    expert, replay = (df[df["advisor"] == name].drop(columns=["advisor", "cell", "cell_id"]).reset_index(drop=True)
                      for name in ("linguistic", "replay"))
    pd.testing.assert_frame_equal(expert, replay, check_exact=True)
    assert expert["advised"].sum() > 0
    run_experiment(load_spec(tiny(learner__name="q_lambda")), RunOptions(out=tmp_path / "q", progress=False))
    assert not np.array_equal(read_runs(tmp_path / "q")["reward"], expert["reward"])


@pytest.mark.parametrize("rows,header,message", [
    (["1,0,1,2,3,4"], "request,centre_x,centre_y,centre_z,swing_x,swing_y\n", "lacks the column(s) swing_z"),
    (["1,0,1,2,3,4,lots,x"], HEADER, "answer 1, swing_z = 'lots': an option is one of 'significantly decrease'"),
    (["1,0,1,2,3,4,5,x"], HEADER, "answer 1, swing_z = '5'"),
    (["1,0,1,2,3,4,0,x", "3,0,1,2,3,4,0,x"], HEADER, "request column must number the answers 1, 2, ..., 2"),
    ([], HEADER, "holds no answers"),
    (["1,0,1,2,3,4,0,x,0"], HEADER, "line 2: a row has more fields than the header's 8"),  # not read one column over
    (["1,2,0,1,2,3,4,0,x"], "request,Centre_X," + HEADER[len("request,"):], "has the column(s) centre_x more than once"),
])
def test_bad_traces_are_named(tmp_path, rows, header, message):
    with pytest.raises(SpecError, match=message.replace("(", r"\(").replace(")", r"\)")):
        ReplayAdvisor({"trace": write(tmp_path, rows, header=header)})


def test_a_missing_trace_is_refused_before_anything_runs(tmp_path, capsys):
    from hrljax.cli import main

    raw = tiny(learner__name="cq_lambda")
    raw["advisor"] = {"name": "replay", "trace": "nowhere.csv"}
    exp = tmp_path / "replayed.toml"
    exp.write_text(to_toml(raw))
    code = main(["run", str(exp), "--quiet", "--out", str(tmp_path / "r")])
    err = capsys.readouterr().err
    assert code == 2 and "advisor.trace = 'nowhere.csv' is not allowed" in err and "no such file" in err
    assert "Traceback" not in err and not (tmp_path / "r").exists()
    bad = write(tmp_path, ["1,0,1,2,3,4,lots,x"])  # read when the settings are checked, named as the file names it
    raw["advisor"] = {"name": ["linguistic", "replay"], "replay": {"trace": bad}}
    exp.write_text(to_toml(raw))
    code = main(["run", str(exp), "--quiet", "--out", str(tmp_path / "r")])
    err = capsys.readouterr().err
    assert code == 2 and f"advisor.replay.trace = {bad!r}, answer 1, swing_z = 'lots'" in err
    assert "Traceback" not in err and not (tmp_path / "r").exists()
    with pytest.raises(SpecError, match="needs its trace setting"):
        ReplayAdvisor({})


def test_a_results_folder_knows_its_trace(tmp_path):
    """The trace's sha256 is part of the folder's identity: edited, the file makes other
    runs, and the folder refuses to mix them."""
    trace = write(tmp_path, ["1,0,1,2,3,4,0,x"])
    raw = tiny(learner__name="cq_lambda")
    raw["learner"]["cq_lambda"] = {"forced_autonomous": 1}
    raw["advisor"] = {"name": "replay", "trace": trace}
    out = tmp_path / "r"
    run_experiment(load_spec(raw), RunOptions(out=out, progress=False))
    import json

    assert json.loads((out / "spec.json").read_text())["files"][0][:2] == ["advisor.trace", trace]
    write(tmp_path, ["1,4,3,2,1,0,4,x"])
    with pytest.raises(ResultsError, match="cannot reuse: the files its programs read .* are not this run's"):
        run_experiment(load_spec(raw), RunOptions(out=out, progress=False))
