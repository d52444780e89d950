"""Every bad input gives one clear message naming the setting, and exit status 2."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from hrljax.cli import main

ROOT = Path(__file__).resolve().parents[1]

BAD = [
    (["--set", "learner.alpah=0.1"], ["learner.alpah", "did you mean 'alpha'"]),
    (["--set", "learner.alpha=fast"], ["learner.alpha", "must be a number"]),
    (["--set", "learner.gamma=1.5"], ["learner.gamma = 1.5", "[0, 1]"]),
    (["--set", "learner.lambda=-0.1"], ["learner.lambda", "[0, 1]"]),
    (["--set", "learner.epsilon=[0.1,2.0]"], ["learner.epsilon = 2.0", "[0, 1]"]),
    (["--set", "trial.episodes=0"], ["trial.episodes = 0", "[1, 1000000]"]),
    (["--seeds", "0"], ["--seeds", "at least 1"]),
    (["--seeds", "10000001"], ["replicates (--seeds) = 10000001 is out of range", "[1, 10000000]"]),  # MemoryError
    (["--max-memory", ""], ["--max-memory '': expected a size such as 8GB"]),  # was ignored
    (["--set", "learner.alpha=[]"], ["learner.alpha", "empty grid axis"]),
    (["--set", "learner.momentum=[0.1,0.2]"], ["learner.momentum", "not a setting of learner 'q_lambda'"]),
    (["--set", "env.name=bag_shaker"], ["env.name", "did you mean 'bag_shake'"]),
    (["--set", "lerner.alpha=0.1"], ["unknown section 'lerner'", "did you mean 'learner'"]),
    (["--set", "alpha=0.1"], ["--set 'alpha': expected SECTION.SETTING=VALUE"]),
    (["--set", "learner.alpha=0.1", "--set", "learner.alpha=0.2"], ["--set learner.alpha is given 2 times"]),
    (["--seeds", "2", "--set", "experiment.replicates=3"], ["--seeds 2 and --set experiment.replicates=3 disagree"]),
    (["--set", "learner.alpha"], ["--set 'learner.alpha': expected SECTION.SETTING=VALUE"]),
    (["--set", "env.backend=bullet"], ["env.backend", "one of 'kinematic', 'mjx'"]),
    (["--set", "learner.alpha=0"], ["learner.alpha = 0", "(0, 1]"]),
    (["--set", "env.n_objects=2.5"], ["env.n_objects", "whole number"]),
    (["--chunk-size", "0"], ["--chunk-size", ">= 1"]),
    (["--checkpoint-every", "-1"], ["--checkpoint-every -1", "0 (never) or a number of episodes"]),
    (["--checkpoint-every", "7", "--set", "trial.episodes=53"], ["(--checkpoint-every) = 7", "divides trial.episodes = 53",
                                                                "the nearest allowed: 1 or 53"]),
    (["--max-memory", "lots"], ["--max-memory", "8GB"]),
    (["--max-memory", "inf"], ["--max-memory", "positive, finite"]),
    (["--max-memory", "8"], ["--max-memory '8': a size without a unit is bytes", "8GB or 8MiB"]),
    (["--set", 'experiment.pair_over=["env.reward_timng"]'], ["experiment.pair_over", "did you mean 'env.reward_timing'"]),
    (["--set", "learner.greedy_last=3000000000"], ["learner.greedy_last = 3000000000", "32-bit range"]),
    (["--set", "learner.q_init=1e39"], ["learner.q_init = 1e+39", "32-bit range"]),
    (["--set", "table.last=100"], ["[table] is part of the experiment file's reporting", "hrljax table DIR --last N"]),
    (["--set", "advisor.noise=0.1"], ["this experiment has no advisor (--set advisor.noise made one)", "advisor.name"]),
    (["--set", "env.reward_timing=[episode_end,per_reading]"], ["--set env.reward_timing: cannot read", "quoted"]),
    (["--set", "learner.alpha=true"], ["learner.alpha = true is not allowed"]),
    (["--distributed"], ["--distributed: JAX could not join the processes", "cluster manager"]),
    (["--set", "condition.name=a"], ["--set condition.name: an experiment's [[condition]] entries are chosen by name",
                                     "--set condition=NAME"]),
    (["--set", "Conditions=a"], ["--set Conditions: an experiment's [[condition]] entries are chosen by name"]),
]


def tiny_bag_file(tmp_path, env: str, learner: str, rest: str = "") -> Path:
    """A two-run, three-episode Q(lambda) bag experiment file with these [env] and [learner]
    lines and the sections ``rest`` (figures, claims) after them."""
    f = tmp_path / "tiny.toml"
    f.write_text(f'[experiment]\nreplicates = 2\n[env]\nname = "bag_shake"\n{env}\n[learner]\nname = "q_lambda"\n'
                 f'{learner}\n[trial]\nname = "episodic"\nepisodes = 3\n{rest}')
    return f


def saved_figures(monkeypatch, read):
    """What ``read(fig)`` finds in each figure saved while the test runs, by file name."""
    from matplotlib.figure import Figure

    got = {}
    save = Figure.savefig

    def keep(fig, path, *a, **kw):
        got[Path(path).name] = read(fig)
        return save(fig, path, *a, **kw)

    monkeypatch.setattr(Figure, "savefig", keep)
    return got


@pytest.mark.parametrize("extra,expected", BAD, ids=[" ".join(b[0]) for b in BAD])
def test_bad_input_exits_2_with_a_message(extra, expected, capsys, tmp_path):
    code = main(["run", "q_lambda_bag_shake", "--quiet", "--out", str(tmp_path / "r"), *extra])
    err = capsys.readouterr().err
    assert code == 2
    for piece in expected:
        assert piece in err, f"{piece!r} not in {err!r}"
    assert "Traceback" not in err
    assert err.count("\n") <= 3  # one message, not traceback soup
    assert not (tmp_path / "r").exists()  # refused before the folder is made


def test_a_flag_of_the_wrong_type_is_one_line(capsys):
    """argparse's own errors printed its usage block above 'invalid int value'; they are one
    line, as every other bad input's, naming the command's --help."""
    for argv, words in ((["run", "q_lambda_bag_shake", "--seeds", "x"], "argument --seeds: invalid int value: 'x'"),
                        (["bench", "q_lambda_bag_shake", "--episodes", "x"], "argument --episodes: invalid int value"),
                        (["frob"], "invalid choice: 'frob'"),
                        (["run", "q_lambda_bag_shake", "--max-memory", "-1GB"],
                         "argument --max-memory: expected one argument ('-1GB' reads as a flag: write "
                         "--max-memory=-1GB)"),
                        (["run", "q_lambda_bag_shake", "--seeds", "--quiet"],
                         "argument --seeds: expected one argument (see")):
        with pytest.raises(SystemExit) as stop:
            main(argv)
        err = capsys.readouterr().err
        assert stop.value.code == 2 and words in err and err.count("\n") == 1 and "usage:" not in err, err
        assert f"(see 'hrljax{' ' + argv[0] if argv[0] != 'frob' else ''} --help')" in err


def test_help_lists_the_commands_and_examples(capsys):
    """``hrljax --help`` gives the module docstring's examples, which it had cut off."""
    with pytest.raises(SystemExit) as stop:
        main(["--help"])
    out = capsys.readouterr().out
    assert stop.value.code == 0 and "``" not in out
    assert "examples:\n    hrljax list" in out and "hrljax table results/qlam --last 50" in out
    assert "exits with status 2" in out


def test_a_bad_replicates_in_the_file_is_refused_under_seeds_too(tmp_path, capsys):
    """--seeds replaces experiment.replicates, but a file whose value is no count is still
    someone's experiment to run without it: refused as show and run without --seeds refuse it."""
    f = tmp_path / "f.toml"
    f.write_text(TINY.replace("replicates = 2", 'replicates = "many"'))
    assert main(["run", str(f), "--quiet", "--seeds", "2", "--out", str(tmp_path / "r")]) == 2
    assert "experiment.replicates = 'many' must be a whole number >= 1" in capsys.readouterr().err
    assert not (tmp_path / "r").exists()


def test_out_that_is_a_file_is_refused(tmp_path, capsys):
    f = tmp_path / "notes.txt"
    f.write_text("mine")
    assert main(["run", "q_lambda_bag_shake", "--quiet", "--out", str(f)]) == 2
    err = capsys.readouterr().err
    assert "is a file, not a results folder" in err and "Traceback" not in err and f.read_text() == "mine"


def test_an_out_that_cannot_be_made_is_one_line(tmp_path, capsys):
    f = tmp_path / "notes.txt"
    f.write_text("mine")
    assert main(["run", "q_lambda_bag_shake", "--quiet", "--out", str(f / "sub")]) == 2
    err = capsys.readouterr().err
    assert f"--out {f / 'sub'}: cannot make the folder" in err and "Traceback" not in err


TINY = ('[experiment]\nreplicates = 2\n[env]\nname = "bag_shake"\nmax_actions = 10\n[learner]\n'
        'name = "q_lambda"\n[trial]\nname = "episodic"\nepisodes = 3\n')


def test_ctrl_c_says_how_many_runs_are_saved(tmp_path, monkeypatch, capsys):
    from hrljax.experiment.results import ResultStore

    f = tmp_path / "f.toml"
    f.write_text(TINY)
    write = ResultStore.write_chunk
    calls = []

    def write_then_stop(self, *args):
        calls.append(write(self, *args))
        if len(calls) == 1:
            raise KeyboardInterrupt  # Ctrl-C just after the first chunk was written

    monkeypatch.setattr(ResultStore, "write_chunk", write_then_stop)
    assert main(["run", str(f), "--quiet", "--out", str(tmp_path / "o"), "--chunk-size", "1"]) == 130
    err = capsys.readouterr().err
    assert f"interrupted: 1 of 2 runs are saved in {tmp_path / 'o'}; rerun the same command" in err, err
    assert "Traceback" not in err
    calls.clear()  # the same, run with --fresh: the same command again would delete what is saved
    assert main(["run", str(f), "--quiet", "--out", str(tmp_path / "o"), "--chunk-size", "1", "--fresh"]) == 130
    assert "rerun the same command without --fresh (which would delete them)" in capsys.readouterr().err
    monkeypatch.undo()  # a Ctrl-C that a callback swallowed (JAX's gc callback while compiling) still stops the run
    from hrljax.core.ctrl_c import CTRL_C

    def swallowed(self, *args):
        try:
            CTRL_C.handler(None, None)
        except KeyboardInterrupt:
            pass  # as "Exception ignored in: <function _xla_gc_callback ...>" does
        return write(self, *args)

    monkeypatch.setattr(ResultStore, "write_chunk", swallowed)
    assert main(["run", str(f), "--quiet", "--out", str(tmp_path / "s"), "--chunk-size", "1"]) == 130
    assert f"interrupted: 1 of 2 runs are saved in {tmp_path / 's'}" in capsys.readouterr().err
    monkeypatch.undo()  # every run saved, then Ctrl-C while the tables are written: nothing is left to run
    from hrljax.experiment import reduce

    def stop(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(reduce, "write_summary", stop)
    assert main(["run", str(f), "--quiet", "--out", str(tmp_path / "o")]) == 130
    err = capsys.readouterr().err
    assert f"interrupted: all 2 runs are saved in {tmp_path / 'o'}, its tables and figures are not all written" in err
    assert "nothing was run" not in err and "compute only the rest" not in err
    monkeypatch.undo()  # a Ctrl-C that escapes the run's own accounting (a walkthrough saw one after every
    from hrljax.experiment import runner  # run was saved): the message reads the folder, not "nothing was run"

    real = runner.run_experiment

    def then_stop(*args, **kwargs):
        real(*args, **kwargs)
        raise KeyboardInterrupt

    monkeypatch.setattr(runner, "run_experiment", then_stop)
    assert main(["run", str(f), "--quiet", "--out", str(tmp_path / "o")]) == 130
    err = capsys.readouterr().err
    assert f"interrupted: all 2 runs are saved in {tmp_path / 'o'}" in err and "nothing was run" not in err
    monkeypatch.setattr(runner, "run_experiment", stop)  # and one before anything is saved
    assert main(["run", str(f), "--quiet", "--out", str(tmp_path / "none")]) == 130
    err = capsys.readouterr().err
    assert "interrupted: nothing was run yet; rerun the same command to start it" in err and "the rest" not in err


def test_the_recorded_command_can_be_pasted_back():
    """meta.json's command: 'python -m hrljax.cli' recorded the path of cli.py, and a grid value
    lost its quotes ('--set learner.alpha=[0.1, 0.2]' as two words)."""
    from hrljax.experiment.runner import command_line

    assert (command_line(["/tmp/clone/hrljax/cli.py", "run", "x", "--set", "learner.alpha=[0.1, 0.2]"])
            == "hrljax run x --set 'learner.alpha=[0.1, 0.2]'")
    assert command_line(["/venv/bin/hrljax", "table", "results/x"]) == "hrljax table results/x"
    assert command_line(["run_sweep.py", "--fast"]) == "run_sweep.py --fast"  # a script of one's own


def test_a_run_stopped_midway_leaves_no_tables_of_an_earlier_state(tmp_path, monkeypatch, capsys):
    """Runs added to a folder, then the run stopped before its tables: the folder's old tables
    (of fewer runs) are gone rather than read as this folder's, ``hrljax table`` writes those
    of what is saved, and the stopped session's record (its code, machine, command) is kept
    under ``earlier`` by the session that finishes the folder."""
    from hrljax.experiment.results import ResultStore

    f = tmp_path / "f.toml"
    f.write_text(TINY)
    out = tmp_path / "o"
    assert main(["run", str(f), "--quiet", "--out", str(out), "--seeds", "1"]) == 0
    assert (out / "summary.md").exists() and (out / "curves.png").exists()
    write = ResultStore.write_chunk

    def write_then_stop(self, *args):
        write(self, *args)
        raise KeyboardInterrupt

    monkeypatch.setattr(ResultStore, "write_chunk", write_then_stop)
    capsys.readouterr()
    assert main(["run", str(f), "--quiet", "--out", str(out), "--seeds", "3", "--chunk-size", "1"]) == 130
    assert f"'hrljax table {out}' writes the tables of those" in capsys.readouterr().err
    assert not (out / "summary.md").exists() and not (out / "curves.png").exists()
    meta = json.loads((out / "meta.json").read_text())  # the stopped session's record, the first one's under it
    assert "interrupted" in meta and "finished" not in meta and meta["skipped_runs"] == 1
    [group] = meta["groups"]  # what the stopped session did: its program's compile, and 1 of its 2 runs
    assert (group["runs"], group["runs_done"], group["chunk_size"]) == (2, 1, 1) and group["compile_s"] > 0
    assert group["agent_steps"] > 0 and group["runs_per_s"] > 0
    assert [m["replicates"] for m in meta["earlier"]] == [1] and "finished" in meta["earlier"][0]
    monkeypatch.undo()
    assert main(["table", str(out)]) == 0
    assert "| 2 |" in (out / "summary.md").read_text()  # 2 of the 3 runs: the first and the one saved
    assert "**Incomplete: 2 of 3 runs are saved**" in (out / "summary.md").read_text()
    assert main(["run", str(f), "--quiet", "--out", str(out), "--seeds", "3"]) == 0  # resumed: no session lost
    assert "Incomplete" not in (out / "summary.md").read_text()
    meta = json.loads((out / "meta.json").read_text())
    assert meta["skipped_runs"] == 2 and ["finished" in m for m in meta["earlier"]] == [True, False]


def test_a_run_whose_reader_goes_away_still_finishes(tmp_path):
    """``hrljax run X 2>&1 | head -1``: the pipe closes while the run prints its progress; the
    run goes on, quietly, and writes its folder (it stopped at the next line of progress)."""
    import subprocess
    import sys

    f = tmp_path / "f.toml"
    f.write_text(TINY)
    out = tmp_path / "o"
    p = subprocess.Popen([sys.executable, "-m", "hrljax.cli", "run", str(f), "--out", str(out)],
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT, bufsize=0, cwd=ROOT)
    assert p.stdout.read(10)  # the first line of progress, then the reader goes
    p.stdout.close()
    assert p.wait(timeout=300) == 0
    assert (out / "summary.md").exists() and "| 2 |" in (out / "summary.md").read_text()


def test_fresh_removes_what_an_earlier_experiment_wrote_and_keeps_yours(tmp_path, capsys):
    """``--fresh`` over another experiment's folder: its figures and tables go (they would
    read as this run's), the user's own files stay, and the run names only its own figures."""
    first, second = tmp_path / "first.toml", tmp_path / "second.toml"
    first.write_text(TINY + '[[figure]]\nname = "dur"\nmetric = "duration_s"\n'
                     '[[paper]]\nclaim = "c"\nmetric = "reward"\nwindow = "all"\nvalue = 1.0\n')
    second.write_text(TINY.replace("max_actions = 10", "max_actions = 8"))
    out = tmp_path / "o"
    assert main(["run", str(first), "--quiet", "--out", str(out)]) == 0
    assert {"dur.png", "paper_vs_ours.csv", "curves.png"} <= {p.name for p in out.iterdir()}
    from hrljax.experiment.results import DONE, META, RUNS, SPEC, TABLES, figure_files

    record = json.loads((out / SPEC).read_text())  # every file a run writes is one --fresh knows to remove
    assert {p.name for p in out.iterdir()} <= {RUNS, DONE, SPEC, META, *TABLES, *figure_files(record)}
    (out / "mine.png").write_bytes(b"not hrljax's")
    capsys.readouterr()
    assert main(["run", str(second), "--quiet", "--out", str(out), "--fresh"]) == 0
    names = {p.name for p in out.iterdir()}
    assert "dur.png" not in names and "paper_vs_ours.csv" not in names
    assert {"curves.png", "mine.png", "summary.md"} <= names
    err = capsys.readouterr().err
    assert "figures: curves.png)" in err
    assert "(runs.parquet, summary.csv, summary.md, meta.json, spec.json; figures" in err  # only what it wrote


def test_a_folder_whose_run_saved_nothing_takes_other_settings(tmp_path, capsys):
    """A run refused after it wrote spec.json (a chunk over --max-memory) leaves no runs,
    so the next command with other settings may use the folder without --fresh."""
    out = tmp_path / "o"
    assert main(["run", "q_lambda_bag_shake", "--quiet", "--out", str(out), "--seeds", "2", "--max-memory", "1KB",
                 "--set", "trial.episodes=3"]) == 2
    assert "more than the 0.000954 MiB budget" in capsys.readouterr().err and (out / "spec.json").exists()
    assert main(["run", "q_lambda_bag_shake", "--quiet", "--out", str(out), "--seeds", "2",
                 "--set", "trial.episodes=4"]) == 0


def test_output_piped_into_head_ends_quietly():
    """``hrljax list | head -1``: the reader closes the pipe early; no BrokenPipeError traceback."""
    import subprocess
    import sys

    p = subprocess.Popen([sys.executable, "-m", "hrljax.cli", "list"], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, bufsize=0)
    assert p.stdout.read(10)  # the first few bytes, then the reader goes away
    p.stdout.close()
    err = p.stderr.read().decode()
    p.wait(timeout=60)
    assert "Traceback" not in err and "BrokenPipe" not in err, err


def test_replicates_set_on_the_command_line_win_over_replicates_cpu():
    from hrljax.experiment.spec import load_spec

    assert load_spec("cq_lambda_vs_q_lambda").replicates in (200, 1000)  # its replicates_cpu, or on a GPU replicates
    assert load_spec("cq_lambda_vs_q_lambda", overrides=["experiment.replicates=7"]).replicates == 7


def test_show_refuses_a_checkpoint_length_run_would_refuse_and_names_the_one_it_uses(capsys):
    assert main(["show", "q_lambda_bag_shake", "--set", "trial.episodes=53", "--set",
                 "experiment.checkpoint_every=7"]) == 2
    assert "the nearest allowed: 1 or 53" in capsys.readouterr().err
    assert main(["show", "q_lambda_bag_shake", "--set", "experiment.checkpoint_every=30"]) == 0
    assert "runs in progress saved every 25 episodes (experiment.checkpoint_every = 30)" in capsys.readouterr().out
    assert main(["show", "q_lambda_bag_shake", "--set", "learner.alpha=[0.1,0.2]"]) == 0
    assert re.search(r"alpha +?= \[0\.1, 0\.2\] +\(grid axis\)", capsys.readouterr().out)  # not its first value


def test_unknown_experiment_suggests_the_closest(capsys):
    assert main(["run", "q_lambda_bag_shak"]) == 2
    err = capsys.readouterr().err
    assert "did you mean 'q_lambda_bag_shake'" in err


def test_bad_experiment_file(tmp_path, capsys):
    f = tmp_path / "bad.toml"
    f.write_text('[env]\nname = "bag_shake"\n[learner]\nname = "q_lambda"\n[trial]\nname = "episodic"\n'
                 '[table]\nmetrics = ["rewardd"]\n')
    assert main(["run", str(f), "--quiet", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "rewardd" in err and "did you mean 'reward'" in err
    f.write_text("[env\nname=1")
    assert main(["run", str(f)]) == 2
    assert "not valid TOML" in capsys.readouterr().err


BAD_REPORTING = [
    ('[[table.ratio]]\nname = "r"\nnum = 5\nden = "steps"\n', "table.ratio[0].num must be a metric name"),
    ('[[compare]]\na = { learner = "q_lambda" }\nb = { learner = "q_lambda" }\nmetrics = [1]\n',
     "compare[0].metrics must be a non-empty list"),
    ('[[compare]]\na = { learner = "q_lambda" }\nb = { learner = "q_lambda" }\nmetrics = ["reward"]\n'
     'paper = { reward = 3 }\n', "compare[0].paper.reward must be a table with a, b and/or p"),
]


BAD_REPORTING.append(('[[figure]]\nname = "pol"\nkind = "policy"\n',
                      "figure 'pol': env bag_shake (KinematicBagShake) cannot draw a trajectory"))
BAD_REPORTING.append(('[[figure]]\nname = "course"\nkind = "trajectory"\n',
                      "figure 'course': env bag_shake cannot draw the course of a run"))
BAD_REPORTING.append(('[[figure]]\nname = "hm"\nkind = "heatmap"\nmetric = "reward"\nx = "learner.alpah"\n'
                      'y = "learner.gamma"\n',
                      "figure 'hm': 'learner.alpah' is not a setting of every cell (did you mean 'learner.alpha'?)"))
BAD_REPORTING.append(('[[figure]]\nname = "pol"\nkind = "policy"\nreplicate = "mean"\n',
                      "figure[0].replicate = 'mean' must be a whole number >= 0 or \"median\""))
BAD_REPORTING.append(('[[figure]]\nname = "pol"\nkind = "policy"\nreplicate = "median"\n',
                      "figure[0].replicate = \"median\" needs kind = \"policy\" or \"trajectory\" and metric"))
BAD_REPORTING.append(('[[figure]]\nname = "pol"\nkind = "policy"\nreplicate = "median"\nmetric = "rewrd"\n',
                      "figure 'pol': unknown metric 'rewrd' (did you mean 'reward'?)"))
BAD_REPORTING.append(('[[paper]]\nclaim = "c"\nmetric = "reward"\nvalue = 1.0\nwhere = { "env.reward_timming" = "per_reading" }\n',
                      "paper 'c': 'env.reward_timming' is not a grid column or setting (did you mean 'env.reward_timing'?)"))
BAD_REPORTING.append(('[[compare]]\nlabel = "x"\na = { "learner.alpah" = 0.1 }\nb = { "learner.alpha" = 0.1 }\nmetrics = ["reward"]\n',
                      "compare 'x', a: 'learner.alpah' is not a grid column or setting (did you mean 'learner.alpha'?)"))
BAD_REPORTING.append(('[[figure]]\nname = "pol"\nkind = "policy"\nreplicate = 16\n',
                      "figure 'pol': replicate = 16 is out of range: the experiment runs 16 replicate(s) a cell"))
BAD_REPORTING.append(('[[compare]]\nlabel = "x"\na = { "learner.alpha" = [0.1, 0.2] }\nb = { "learner.alpha" = 0.1 }\n'
                      'metrics = ["reward"]\n', "compare 'x', a: learner.alpha = [0.1, 0.2] is a list; a selection names one"))


@pytest.mark.parametrize("extra,expected", BAD_REPORTING,
                         ids=["ratio", "compare-metrics", "compare-paper", "policy", "trajectory", "heatmap",
                              "replicate-word", "median-without-metric", "median-unknown-metric",
                              "paper-where-typo", "compare-typo", "replicate-out-of-range", "compare-list"])
def test_bad_reporting_is_caught_before_running(extra, expected, tmp_path, capsys):
    f = tmp_path / "bad.toml"
    f.write_text('[env]\nname = "bag_shake"\n[learner]\nname = "q_lambda"\n[trial]\nname = "episodic"\n' + extra)
    assert main(["run", str(f), "--quiet", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert expected in err and "Traceback" not in err
    assert not (tmp_path / "o").exists()


def test_setting_for_a_learner_not_chosen(tmp_path, capsys):
    f = tmp_path / "x.toml"
    f.write_text('[env]\nname = "bag_shake"\n[learner]\nname = "q_lambda"\n[learner.q_learning]\nalpha = 1\n'
                 '[trial]\nname = "episodic"\n')
    assert main(["show", str(f)]) == 2
    assert "learner.q_learning" in capsys.readouterr().err


def test_list_and_show(capsys):
    assert main(["list"]) == 0
    assert "q_lambda_bag_shake" in capsys.readouterr().out
    assert main(["show", "q_lambda_bag_shake", "--set", "learner.alpha=[0.02,0.05]"]) == 0
    out = capsys.readouterr().out
    assert "axis learner.alpha: [0.02, 0.05]" in out
    assert "trace_capacity" in out and "static" in out


def test_show_marks_the_settings_that_conditions_own(capsys):
    """show printed p_punish = 0.9 for itbf_human_kinds, whose 'lazy' human presses with 0.3:
    a setting the [[condition]] entries give different values says which gets which, and one
    condition kept alone shows its own value unmarked."""
    assert main(["show", "itbf_human_kinds"]) == 0
    out = capsys.readouterr().out
    assert "(by condition: 'attentive', 'anticipating', 'noisy' 0.9; 'lazy' 0.3)" in out
    assert "(by condition: 'attentive', 'lazy', 'noisy' 0.0; 'anticipating' 2.0)" in out
    assert not any("by condition" in line for line in out.splitlines() if "tolerance_m" in line)
    assert main(["show", "itbf_human_kinds", "--set", "condition=lazy"]) == 0
    out = capsys.readouterr().out
    line = next(line for line in out.splitlines() if line.strip().startswith("p_punish"))
    assert "0.3" in line and "by condition" not in out


def test_a_set_that_conditions_also_set_is_refused(capsys):
    """mint_kitchen_advice's conditions set advisor.p_suggest: a scalar --set of it would reach
    only the conditions that do not, so it is refused rather than half applied."""
    assert main(["show", "mint_kitchen_advice", "--set", "advisor.p_suggest=0.5"]) == 2
    err = capsys.readouterr().err
    assert "--set advisor.p_suggest: condition 'suggestions p=1.0' sets advisor.p_suggest itself" in err
    assert main(["show", "mint_kitchen_advice", "--set", "advisor.p_feedback=0.5"]) == 0  # no condition sets it
    assert main(["show", "mint_kitchen_advice", "--set", "advisor.p_suggest=0.5",
                 "--set", "condition=suggestions p=1.0"]) == 2  # kept alone: no other condition to change
    assert "so --set would change nothing in it" in capsys.readouterr().err


def test_a_component_swapped_with_set_names_the_file_as_the_source_of_what_it_lacks(capsys):
    """--set learner.name=q_lambda on the CQ(lambda) sweep: the file's CQ settings and metrics
    were reported as if the user had typed them ('learner.performance_threshold is not a
    setting', 'table.metrics: unknown metric duration_s')."""
    assert main(["show", "cq_lambda_advisor_sweep", "--set", "learner.name=q_lambda"]) == 2
    assert ("The experiment file sets learner.performance_threshold for its own learner; --set learner.name chose "
            "'q_lambda', which has no such setting") in capsys.readouterr().err
    assert main(["show", "cq_lambda_advisor_sweep", "--set", "env.name=kitchen"]) == 2
    err = capsys.readouterr().err
    assert "table.metrics: unknown metric 'duration_s'" in err and "--set env.name chose one without them" in err
    assert main(["show", "cq_lambda_advisor_sweep", "--set", "learner.performance_threshold=0.5",
                 "--set", "learner.name=q_lambda"]) == 2  # typed by the user: the plain message
    assert "The experiment file sets" not in capsys.readouterr().err


def test_set_condition_runs_only_the_named_conditions_and_their_runs_are_reused(tmp_path, capsys):
    """--set condition=NAME runs that [[condition]] alone (each run keeps its key), so a later
    run of two conditions into the same folder reuses its runs and computes only the other's;
    a name the file does not define, or a value that is no name, is refused with its names."""
    import pandas as pd

    from hrljax.experiment.runner import RunOptions, run_experiment
    from hrljax.experiment.spec import load_spec

    out, small = tmp_path / "mint", {"trial.episodes": 3, "trial.eval_policy": "shared"}
    one = run_experiment(load_spec("mint_kitchen_advice", {**small, "condition": "rejection only"}, replicates=2),
                         RunOptions(out=out, progress=False))
    assert (one.skipped_runs, sum(t.runs for t in one.timings)) == (0, 2)
    first = pd.read_parquet(out / "runs.parquet")
    two = run_experiment(load_spec("mint_kitchen_advice", {**small, "condition": ["no input", "rejection only"]},
                                   replicates=2), RunOptions(out=out, progress=False))
    assert (two.skipped_runs, sum(t.runs for t in two.timings)) == (2, 2)
    assert pd.read_csv(out / "summary.csv")["condition"].tolist() == ["no input", "rejection only"]  # the file's order
    again = pd.read_parquet(out / "runs.parquet")
    again = again[again["cell_id"].isin(first["cell_id"])].sort_values(["replicate", "episode"], ignore_index=True)
    pd.testing.assert_frame_equal(again[first.columns], first.sort_values(["replicate", "episode"], ignore_index=True),
                                  check_exact=True)
    # the folder's spec.json now names one condition, its runs hold two: the note counts the runs on disk
    args = ["run", "mint_kitchen_advice", "--seeds", "2", "--set", "trial.episodes=3", "--set", "trial.eval_policy=shared",
            "--out", str(out), "--set"]
    assert main([*args, "condition=no input"]) == 0
    capsys.readouterr()
    assert main([*args, 'condition=["no input", "rejection only", "suggestions p=1.0"]']) == 0
    err = " ".join(capsys.readouterr().err.split())  # the console wraps its lines
    assert "2 of this grid's 3 cells have runs there, which they keep, 1 is new" in err, err
    assert "holds the results of experiment" not in err
    assert main(["run", "mint_kitchen_feedback", *args[2:-1]]) == 0  # another experiment's folder, sharing "no input"
    err = " ".join(capsys.readouterr().err.split())
    assert "1 of this grid's 5 cells has runs there" in err, err
    assert "holds the results of experiment 'mint_kitchen_advice'; its tables and figures will be this one's" in err
    for value, words in (("rejection", ["no condition is named 'rejection'", "did you mean 'rejection only'"]),
                         ("[1]", ["give a condition's name or a list of them", "its conditions: no input, rejection only"]),
                         ('["no input", "no input"]', ["--set condition lists 'no input' twice"])):
        assert main(["show", "mint_kitchen_advice", "--set", f"condition={value}"]) == 2
        err = capsys.readouterr().err
        assert all(w in err for w in words), err
    assert main(["show", "mint_kitchen_advice", "--set", "condition=suggestions p=0.2"]) == 0  # a name with '='
    assert "axis condition: [\"suggestions p=0.2\"]" in capsys.readouterr().out
    assert main(["show", "mint_kitchen_advice", "--seeds", "3", "--set", "condition=rejection only"]) == 0
    shown = capsys.readouterr().out  # what the tables will hold, and what the narrowed grid leaves out
    assert "2 cells x 3 replicates = 6 runs" in shown
    # episodes to a threshold are of the whole run: no window (it said 'eval80 (last)')
    assert ("rejection only vs no input: eval80; a condition = \"rejection only\": 2 cells; "
            "b condition = \"no input\": 0 cells (none here: left out)") in shown
    assert "no input (median): 111 (eval80, condition" in shown
    assert "fig3b.png: eval_reward per episode; trial.eval_policy = \"shared\": 1 cell" in shown
    assert "tables: eval_reward, reward, advice_given, over all episodes and the last 10 episodes; threshold eval80" in shown
    assert main(["show", "q_lambda_bag_shake", "--set", "condition=x"]) == 2
    assert "this experiment has no [[condition]] entries" in capsys.readouterr().err
    assert main(["show", "cq_lambda_vs_q_lambda"]) == 0
    shown = capsys.readouterr().out
    assert ("CQ(lambda) vs Q(lambda), last 10 episodes: duration_s over the last 10 episodes, reward over the last "
            "10 episodes; a") in shown
    assert "10.4 (duration_s over all episodes, learner = \"q_lambda\": 2 cells)" in shown
    assert main(["show", "itbf_wall_following"]) == 0  # a figure of one run says which (it said 'trajectory of ;')
    assert "trajectory.png: the course of replicate 0 while it learns, its first 12000 steps; all cells" in \
        capsys.readouterr().out
    assert main(["show", "dqn_table_exploration"]) == 0  # rows of blocks: the window is blocks (it said 'the last 1')
    shown = capsys.readouterr().out
    assert "over all episodes and the last 1 block of 100 episodes" in shown
    assert "precision.png: precision per block of 100 episodes; all cells" in shown


def test_a_selection_naming_a_value_no_run_takes_is_refused_before_running(tmp_path, capsys):
    """A mistyped condition in [[paper]] or [[compare]] was found only after every run (its
    row left out); now show and run refuse it. An axis narrowed with --set still leaves
    the claims on its other values out of the tables without refusing the run."""
    text = (ROOT / "experiments" / "cq_lambda_vs_q_lambda.toml").read_text()
    assert 'where = { learner = "cq_lambda" }' in text
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace('where = { learner = "cq_lambda" }', 'where = { learner = "cq_lamda" }', 1))
    for cmd in (["show", str(bad)], ["run", str(bad), "--quiet", "--out", str(tmp_path / "o")]):
        assert main(cmd) == 2
        err = capsys.readouterr().err
        assert 'learner = "cq_lamda" is none of the values this experiment runs' in err
        assert "did you mean 'cq_lambda'" in err
    assert not (tmp_path / "o").exists()
    text = (ROOT / "experiments" / "cq_lambda_vs_q_lambda_mjx.toml").read_text()
    bad.write_text(text.replace('a = { condition = "CQ(lambda)" }', 'a = { condition = "CQ" }', 1))
    assert main(["show", str(bad)]) == 2
    assert "compare 'CQ(lambda) vs Q(lambda), last 10 episodes', a: condition = \"CQ\" is none" in capsys.readouterr().err
    assert main(["show", "dqn_table_images", "--set", "env.image_size=84x84"]) == 0


def test_greedy_last_covering_every_episode_is_said(capsys):
    """Few episodes for a quick look (trial.episodes = 3 under the default greedy_last = 5)
    run, but ``show`` and ``run`` say that nothing explores, and only then."""
    note = "note: learner.greedy_last = 5 covers all trial.episodes = 3: every episode is greedy"
    assert main(["show", "q_lambda_bag_shake", "--set", "trial.episodes=3"]) == 0
    assert note in capsys.readouterr().out
    assert main(["show", "q_lambda_bag_shake", "--set", "trial.episodes=6"]) == 0
    assert "note:" not in capsys.readouterr().out
    assert main(["show", "q_lambda_bag_shake", "--set", "trial.episodes=3", "--set", "learner.epsilon=0"]) == 0
    assert "note:" not in capsys.readouterr().out
    # CQ(lambda) asks from episode K + 1 on (forced_autonomous = K = 10): 10 episodes never ask
    assert main(["show", "cq_lambda_vs_q_lambda", "--set", "trial.episodes=10"]) == 0
    assert "note: learner.forced_autonomous = 10 covers all trial.episodes = 10: the advisor is never asked" \
        in capsys.readouterr().out
    assert main(["show", "cq_lambda_vs_q_lambda", "--set", "trial.episodes=11"]) == 0
    assert "covers all trial.episodes" not in capsys.readouterr().out


def test_a_folder_given_as_the_experiment_is_named_as_one(tmp_path, capsys):
    assert main(["run", str(tmp_path), "--quiet"]) == 2
    assert f"{tmp_path} is a folder: give an experiment's .toml file in it" in capsys.readouterr().err


def test_table_of_a_missing_folder(tmp_path, capsys):
    assert main(["table", str(tmp_path / "nothing")]) == 2
    assert f"{tmp_path / 'nothing'}: no such folder" in capsys.readouterr().err
    (tmp_path / "mine").mkdir()
    assert main(["table", str(tmp_path / "mine")]) == 2
    assert "not an hrljax results folder (no spec.json)" in capsys.readouterr().err


def test_table_rereads_the_last_columns_over_another_window(tmp_path, capsys):
    """``hrljax table DIR --last N``: the 'last' columns become the mean of each run's last N
    stored rows (here blocks of 2 episodes), the caption names the unit, the folder's tables
    are left as they are unless --write, spec.json keeps the experiment's window, and N
    outside 1..rows (or --write without --last) is refused with what is allowed."""
    import json

    import pandas as pd

    from hrljax.experiment.runner import RunOptions, run_experiment
    from hrljax.experiment.spec import load_spec
    from tests.helpers import read_runs, tiny

    out = tmp_path / "res"
    run_experiment(load_spec(tiny(trial__block=2)), RunOptions(out=out, progress=False))  # 3 rows a run
    spec_before = (out / "spec.json").read_text()
    tables_before = {name: (out / name).read_text() for name in ("summary.md", "summary.csv")}
    assert main(["table", str(out), "--last", "2"]) == 0
    printed = capsys.readouterr().out
    assert "'last 2' is the mean over each run's last 2 blocks of 2 episodes" in printed
    assert {name: (out / name).read_text() for name in tables_before} == tables_before  # only printed
    assert main(["table", str(out), "--last", "2", "--write"]) == 0
    assert capsys.readouterr().out == printed
    assert (out / "summary.md").read_text().strip() == printed.strip()
    runs = read_runs(out)
    want = runs[runs["episode"] >= 2].groupby("replicate")["duration_s"].mean().mean()
    got = pd.read_csv(out / "summary.csv").loc[0, "duration_s:last:mean"]
    assert got == pytest.approx(want, rel=1e-6)
    assert (out / "spec.json").read_text() == spec_before
    assert json.loads(spec_before)["reporting"]["table"]["last"] == 3
    for bad in ("0", "4"):
        assert main(["table", str(out), "--last", bad]) == 2
        err = capsys.readouterr().err
        assert f"--last {bad}: must be between 1 and 3, the 3 blocks of 2 episodes" in err and "Traceback" not in err
    assert main(["table", str(out), "--write"]) == 2
    assert "--write: only with --last N" in capsys.readouterr().err


def test_a_heatmap_axis_may_be_a_setting_every_cell_shares(tmp_path, monkeypatch):
    """x = learner.alpha with alpha fixed: an axis of one value (it failed after running
    before); the paper's number stands in the square of the cell it is about."""
    texts = saved_figures(monkeypatch, lambda fig: [t.get_text() for ax in fig.axes for t in ax.texts])
    f = tmp_path / "hm.toml"
    f.write_text('[experiment]\nreplicates = 2\n[env]\nname = "bag_shake"\nmax_actions = 10\n[learner]\n'
                 'name = "q_lambda"\ngamma = [0.5, 0.9]\n[trial]\nname = "episodic"\nepisodes = 3\n'
                 '[[paper]]\nclaim = "c"\nmetric = "reward"\nwindow = "all"\nvalue = 12.5\n'
                 'where = { "learner.gamma" = 0.9 }\n'
                 '[[figure]]\nname = "hm"\nkind = "heatmap"\nmetric = "reward"\nx = "learner.alpha"\n'
                 'y = "learner.gamma"\n')
    assert main(["run", str(f), "--quiet", "--out", str(tmp_path / "o")]) == 0
    assert (tmp_path / "o" / "hm.png").stat().st_size > 5_000
    assert texts["hm.png"].count("paper 12.5") == 1 and len(texts["hm.png"]) == 3  # two cells' values and it
    # the episodes to a threshold have no window: its paper number is marked whatever the figure's
    f.write_text(f.read_text().replace('metric = "reward"\nwindow = "all"\nvalue = 12.5', 'metric = "r5"\nvalue = 2')
                 .replace('kind = "heatmap"\nmetric = "reward"', 'kind = "heatmap"\nmetric = "r5"\nwindow = "last"')
                 + '[[table.threshold]]\nname = "r5"\nmetric = "reward"\nat_least = 5.0\n')
    assert main(["run", str(f), "--quiet", "--out", str(tmp_path / "t")]) == 0
    assert texts["hm.png"].count("paper 2") == 1


def test_a_heatmap_of_one_value_everywhere_has_one_colour(tmp_path, monkeypatch):
    """Every cell at the same value (an OPCR of 0 in every cell of a short run) is drawn in one
    colour in every facet; with a scale of zero width the facets came out in two colours."""
    import numpy as np

    colours = saved_figures(monkeypatch, lambda fig: [im.to_rgba(im.get_array()) for ax in fig.axes
                                                      for im in ax.get_images()])
    f = tmp_path / "hm.toml"
    f.write_text('[experiment]\nreplicates = 2\n[env]\nname = "bag_shake"\nmax_actions = 10\n[learner]\n'
                 'name = "q_lambda"\ngamma = [0.5, 0.9]\n[trial]\nname = "episodic"\nepisodes = 3\n'
                 '[[table.threshold]]\nname = "any"\nmetric = "reward"\nat_least = -1e9\n'
                 '[[figure]]\nname = "hm"\nkind = "heatmap"\nmetric = "any"\nx = "learner.alpha"\n'
                 'y = "env.max_actions"\nfacet = "learner.gamma"\n')
    assert main(["run", str(f), "--quiet", "--out", str(tmp_path / "o")]) == 0
    drawn = np.concatenate([c.reshape(-1, 4) for c in colours["hm.png"]])
    assert len(colours["hm.png"]) == 2 and len(np.unique(drawn, axis=0)) == 1


def test_a_heatmap_title_names_its_selection_and_facets_keep_the_grid_order(tmp_path, monkeypatch):
    """A heatmap with a ``where`` drew only those cells under a title naming the whole grid (a
    reader took noise-0 squares for a pool over noise); facets came in string order (10 before 8)."""
    drawn = saved_figures(monkeypatch, lambda fig: (fig.get_suptitle(), [ax.get_title() for ax in fig.axes]))
    f = tiny_bag_file(tmp_path, "max_actions = [8, 10]", "gamma = [0.5, 0.9]\nlambda = [0.5, 0.9]",
                      '[[figure]]\nname = "hm"\nkind = "heatmap"\nmetric = "reward"\nx = "learner.gamma"\n'
                      'y = "learner.alpha"\nfacet = "env.max_actions"\nwhere = { "learner.lambda" = 0.9 }\n')
    assert main(["run", str(f), "--quiet", "--out", str(tmp_path / "o")]) == 0
    title, panels = drawn["hm.png"]
    assert "mean over runs (2 per cell); learner.lambda=0.9" in title
    from matplotlib.figure import Figure

    from hrljax.experiment.plots import line_width

    assert max(map(len, title.split("\n"))) <= line_width(Figure(figsize=(3.6 * 2 + 1.2, 1)), 10)  # wrapped, not cut
    assert panels[:2] == ["env.max_actions = 8", "env.max_actions = 10"]


def test_a_heatmap_of_a_share_spans_zero_to_one(tmp_path, monkeypatch):
    """An indicator metric's heatmap (success: a share of episodes and runs) is coloured on
    [0, 1] whatever its cells hold; a data-driven scale made an OPCR of 0 everywhere a scale
    from -0.05 to 0.05 and stretched 0.38-0.45 over the whole colour map."""
    clims = saved_figures(monkeypatch, lambda fig: [im.get_clim() for ax in fig.axes for im in ax.get_images()])
    f = tiny_bag_file(tmp_path, "max_actions = 10", "gamma = [0.5, 0.9]",
                      '[[figure]]\nname = "hm"\nkind = "heatmap"\nmetric = "success"\nx = "learner.alpha"\n'
                      'y = "learner.gamma"\n')
    assert main(["run", str(f), "--quiet", "--out", str(tmp_path / "o")]) == 0
    assert clims["hm.png"] == [(0.0, 1.0)]


def test_a_paper_number_for_several_cells_shows_each_cells_colour(tmp_path, monkeypatch):
    """In curves.png a number whose ``where`` selects both cells is dashed in both cells'
    colours (drawn over each other, only the last cell's colour showed, as if the number
    were that cell's alone); a number about one cell is in that cell's colour; labels of
    close numbers are pushed apart instead of overprinting."""
    from matplotlib.colors import to_hex
    from matplotlib.figure import Figure

    seen = {}
    save = Figure.savefig

    def keep(fig, path, *a, **kw):
        ax = fig.axes[0]
        dashed = {}
        for c in ax.collections:
            if type(c).__name__ == "LineCollection":
                offset = c.get_linestyle()[0][0]  # where the dash pattern starts
                dashed.setdefault(round(float(c.get_segments()[0][0][1]), 3), []).append(
                    (to_hex(c.get_colors()[0]), offset))
        out = save(fig, path, *a, **kw)  # laid out: the labels' extents are final
        seen[Path(path).name] = {
            "labels": {t.get_text(): t.get_window_extent() for t in ax.texts},
            "dashed": dashed,
            "cells": {line.get_label(): to_hex(line.get_color()) for line in ax.get_lines()},
        }
        return out

    monkeypatch.setattr(Figure, "savefig", keep)
    f = tmp_path / "c.toml"
    f.write_text('[experiment]\nreplicates = 2\n[env]\nname = "bag_shake"\nmax_actions = 10\n[learner]\n'
                 'name = "q_lambda"\ngamma = [0.5, 0.9]\n[trial]\nname = "episodic"\nepisodes = 3\n'
                 '[[paper]]\nclaim = "both"\nmetric = "reward"\nwindow = "all"\nvalue = 12.5\n'
                 '[[paper]]\nclaim = "one"\nmetric = "reward"\nwindow = "all"\nvalue = 12.4\n'
                 'where = { "learner.gamma" = 0.9 }\n')
    assert main(["run", str(f), "--quiet", "--out", str(tmp_path / "o")]) == 0
    got = seen["curves.png"]
    colours = {("0.9" in label): colour for label, colour in got["cells"].items()}
    both = got["dashed"][12.5]
    assert sorted(c for c, _ in both) == sorted(colours.values()) and len(set(colours.values())) == 2
    assert len({o for _, o in both}) == 2  # interleaved dashes: each colour shows along the line
    assert [c for c, _ in got["dashed"][12.4]] == [colours[True]]
    a, b = got["labels"]["paper 12.5 (all)"], got["labels"]["paper 12.4 (all)"]
    assert a.y0 >= b.y1 - 0.5  # the higher number's label above the lower one's, not over it


def test_figures_made_with_changed_settings_name_them(tmp_path, monkeypatch):
    """A figure drawn from a run with ``--set`` says so in its title (a PNG passed around
    without its spec.json, e.g. fig8 made on MuJoCo Warp, still names the setting); one from
    the experiment file as it is adds nothing."""
    from matplotlib.figure import Figure

    titles = {}
    save = Figure.savefig

    def keep(fig, path, *a, **kw):
        titles[Path(path).parent.name, Path(path).name] = [fig.get_suptitle()] + [ax.get_title() for ax in fig.axes]
        return save(fig, path, *a, **kw)

    monkeypatch.setattr(Figure, "savefig", keep)
    f = tmp_path / "f.toml"
    f.write_text('[experiment]\nreplicates = 2\n[env]\nname = "bag_shake"\nmax_actions = 10\n[learner]\n'
                 'name = "q_lambda"\n[trial]\nname = "episodic"\nepisodes = 3\n'
                 '[[figure]]\nname = "dur"\nmetric = "duration_s"\ntitle = "time to empty"\n')
    assert main(["run", str(f), "--quiet", "--out", str(tmp_path / "plain")]) == 0
    assert main(["run", str(f), "--quiet", "--out", str(tmp_path / "changed"), "--set", "env.max_actions=8",
                 "--set", "learner.gamma=0.8"]) == 0
    for png in ("dur.png", "curves.png"):
        assert not any("with " in t for t in titles["plain", png]), titles["plain", png]
        assert any(t.endswith("\nwith env.max_actions=8, learner.gamma=0.8") for t in titles["changed", png]), \
            titles["changed", png]


def title_gap_inches(fig) -> float:
    """Inches between the bottom of ``fig``'s suptitle and the top of its highest panel
    title (negative where they overlap; NaN where either is missing)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = FigureCanvasAgg(fig)
    canvas.draw()  # the layout as saved
    renderer = canvas.get_renderer()
    tops = [ax.title.get_window_extent(renderer).y1 for ax in fig.axes if ax.get_title()]
    if not fig.get_suptitle() or not tops:
        return float("nan")  # fails any comparison
    return (fig._suptitle.get_window_extent(renderer).y0 - max(tops)) / fig.dpi


@pytest.mark.parametrize("sets", [[], ["--set", "env.max_actions=8", "--set", "learner.gamma=0.8"]],
                         ids=["one title line", "two with the settings"])
def test_curves_panels_start_under_their_title(tmp_path, monkeypatch, sets):
    """``curves.png``: the panels begin just under the figure's title, whatever its number
    of lines; its layout had reserved the title's room twice, leaving an empty band."""
    gaps = saved_figures(monkeypatch, title_gap_inches)
    f = tmp_path / "f.toml"
    f.write_text('[experiment]\nreplicates = 2\n[env]\nname = "bag_shake"\nmax_actions = 10\n[learner]\n'
                 'name = "q_lambda"\n[trial]\nname = "episodic"\nepisodes = 3\n')
    assert main(["run", str(f), "--quiet", "--out", str(tmp_path / "o"), *sets]) == 0
    assert 0 < gaps["curves.png"] < 0.3, gaps


@pytest.mark.parametrize("n", [3, 12, 30])
def test_every_cell_of_a_figure_has_its_own_colour_and_the_legend_fits(n):
    """Past the 10 colours of matplotlib's cycle, cells 10 and 0 had shared one; and a legend
    of 12 long labels in 4 columns ran off both edges of curves.png."""
    from matplotlib.figure import Figure

    from hrljax.experiment.plots import cell_colours, legend_columns, line_width

    cells = [{"index": 100 + i} for i in range(n)]
    assert len(set(cell_colours(cells).values())) == n
    fig = Figure(figsize=(15.6, 7.2))  # curves.png of three panels a row
    labels = [f"condition=random box feedback, no self-confidence, trial.eval_policy=shared {i}" for i in range(n)]
    ncol = legend_columns(fig, labels)
    assert 1 <= ncol < 4 and ncol * (len(labels[0]) + 6) <= line_width(fig, 8)
    assert legend_columns(fig, ["a=1", "a=2", "a=3"]) == 3


def test_cells_of_two_axes_take_colour_from_one_and_marker_from_the_other():
    """Curves of a 3 x 2 grid had six unrelated colours: now the first axis that varies sets the
    colour and the others the marker (named in the legend's title); one axis, or too many values
    for the markers, keeps a colour per cell."""
    from hrljax.experiment.plots import MARKERS, cell_styles

    grid = [{"index": 10 + i, "label": {"learner.alpha": a, "env.reward_timing": t}}
            for i, (a, t) in enumerate((a, t) for a in (0.05, 0.1, 0.2) for t in ("per_reading", "episode_end"))]
    colour, marker, key = cell_styles(grid)
    assert key == "colour: learner.alpha; marker: env.reward_timing"
    assert [len({colour[c["index"]] for c in grid if c["label"]["learner.alpha"] == a}) for a in (0.05, 0.1, 0.2)] == [1] * 3
    assert len(set(colour.values())) == 3 and len(set(marker.values())) == 2
    assert {marker[10], marker[11]} == {marker[12], marker[13]}  # the same reward timing, the same marker
    fixed = [dict(c, label={**c["label"], "trial.episodes": 5}) for c in grid]  # a column all cells share
    assert cell_styles(fixed)[2] == key
    one = [{"index": i, "label": {"learner.alpha": a}} for i, a in enumerate((0.05, 0.1, 0.2))]
    assert cell_styles(one)[1:] == ({}, "") and len(set(cell_styles(one)[0].values())) == 3
    wide = [{"index": i, "label": {"a": i % 2, "b": i}} for i in range(2 * (len(MARKERS) + 1))]
    assert cell_styles(wide)[1:] == ({}, "") and len(set(cell_styles(wide)[0].values())) == len(wide)


def test_curves_title_keys_only_the_paper_marks_it_draws(tmp_path, monkeypatch):
    """The title's "(dashed: ...; dotted: ...)" appears only where a paper number is drawn (an
    IT_bf run, whose claims are no per-lap means, had promised dashes it never drew), and a
    lifelong trial's rows are laps on the axes."""

    from hrljax.experiment.reduce import Context

    titles = saved_figures(monkeypatch, lambda fig: fig.get_suptitle())
    plain, claimed = tmp_path / "plain.toml", tmp_path / "claimed.toml"
    plain.write_text(TINY)
    claimed.write_text(TINY + '[[paper]]\nclaim = "c"\nmetric = "reward"\nwindow = "all"\nvalue = 1.0\n')
    assert main(["run", str(plain), "--quiet", "--out", str(tmp_path / "a")]) == 0
    assert "dashed" not in titles["curves.png"] and "dotted" not in titles["curves.png"]
    assert main(["run", str(claimed), "--quiet", "--out", str(tmp_path / "b")]) == 0
    assert "(dashed, or a diamond where the window is one episode: the paper's number over the episodes it refers to)" \
        in titles["curves.png"]
    assert main(["run", str(claimed), "--quiet", "--out", str(tmp_path / "blocks"), "--set", "trial.block=2",
                 "--set", "trial.episodes=4"]) == 0
    assert "a diamond where the window is one block of 2 episodes:" in titles["curves.png"]  # it said 'one episode'
    alphas = "[" + ",".join(f"{0.01 * (i + 1):.2f}" for i in range(31)) + "]"  # too many cells for a legend
    assert main(["run", str(claimed), "--quiet", "--out", str(tmp_path / "c"), "--set", f"learner.alpha={alphas}"]) == 0
    from matplotlib.figure import Figure

    from hrljax.experiment.plots import line_width

    lines = titles["curves.png"].split("\n")  # the title's key, wrapped to the figure's width (it ran off both edges)
    assert "no legend for 31 cells" in titles["curves.png"].replace("\n", " ")
    assert len(lines) >= 3 and max(map(len, lines)) <= line_width(Figure(figsize=(15.6, 1)), 10)
    def of(trial):
        return Context(tmp_path, {"components": {"trial": {"name": trial}}, "cells": []}, None, [], [], [])

    assert of("lifelong").trial_row() == "lap" and of("episodic").trial_row() == "episode"


def test_a_long_settings_line_is_wrapped_between_settings():
    """Settings too long for one title line (a heatmap over a sliced grid) are broken between
    settings into lines that fit, every setting kept; past the lines allowed, '...' ends it."""
    from types import SimpleNamespace

    from matplotlib.figure import Figure

    from hrljax.experiment.plots import line_width, settings_line

    sets = ["learner.alpha=0.005", "learner.gamma=[0.1,0.5,0.9]", "learner.epsilon=[0.0,0.1]",
            "trial.episodes=4000", "env.image_size=84x84"]
    ctx = SimpleNamespace(record={"overrides": sets})
    fig = Figure(figsize=(5.2, 3.6))  # the width of one panel of curves.png
    width = line_width(fig, 10)
    assert 50 < width < 70
    text = settings_line(ctx, fig, 10, lines=3)
    lines = text.split("\n")[1:]
    assert text.startswith("\nwith ") and 1 < len(lines) <= 3 and all(len(line) <= width for line in lines)
    assert " ".join(lines) == "with " + ", ".join(sets)  # broken only at the spaces between settings
    cut = settings_line(ctx, fig, 10, lines=1).split("\n")[1:]
    assert len(cut) == 1 and len(cut[0]) <= width and cut[0].endswith("...")
    assert settings_line(SimpleNamespace(record={"overrides": []})) == ""


def test_a_paper_number_of_episodes_to_a_threshold_is_drawn(tmp_path, monkeypatch):
    """A claim on a ``table.threshold`` (episodes to first reward, say) is drawn on the
    figures of the threshold's metric: a vertical line at the paper's episode, its label."""
    drawn = saved_figures(monkeypatch, lambda fig: ([tuple(line.get_xdata()) for line in fig.axes[0].get_lines()],
                                                    [t.get_text() for t in fig.axes[0].texts]))
    f = tmp_path / "f.toml"
    f.write_text('[experiment]\nreplicates = 2\n[env]\nname = "bag_shake"\nmax_actions = 10\n[learner]\n'
                 'name = "q_lambda"\n[trial]\nname = "episodic"\nepisodes = 4\n'
                 '[[table.threshold]]\nname = "first_reward"\nmetric = "reward"\nabove = 0.0\n'
                 '[[paper]]\nclaim = "first reward"\nmetric = "first_reward"\nvalue = 3\n'
                 '[[figure]]\nname = "rew"\nmetric = "reward"\n[[figure]]\nname = "dur"\nmetric = "duration_s"\n')
    assert main(["run", str(f), "--quiet", "--out", str(tmp_path / "o")]) == 0
    lines, texts = drawn["rew.png"]
    assert (3, 3) in lines and "paper: 3 to first_reward" in texts
    assert "paper: 3 to first_reward" not in drawn["dur.png"][1]  # another metric's figure: not there
    # runs shortened past the paper's episode: named at the axis's end, not silently left out
    assert main(["run", str(f), "--quiet", "--out", str(tmp_path / "short"), "--set", "trial.episodes=2"]) == 0
    lines, texts = drawn["rew.png"]
    assert (3, 3) not in lines and "paper, past these 2 episodes: 3 to first_reward \u2192" in texts
    assert "paper: 3 to first_reward" not in texts and not any("past these" in t for t in drawn["dur.png"][1])


def test_paper_labels_of_cells_sharing_a_colour_name_their_marker_setting():
    """DQN Table 1 coloured by image size and marked by colour: the paper's six diamonds at the
    last block were told apart by colour alone (both 128x170 blue) and their labels' boxes hid
    half of each diamond. A label now names the setting that tells its cell from the others of
    its colour, is written in that colour, and ends left of the largest diamond."""
    from matplotlib.figure import Figure

    from hrljax.experiment.plots import PAPER_LABEL, _same_colour_tag, place_labels, stack_labels

    cells = [{"index": i, "label": {"env.image_size": s, "env.colour": c}}
             for i, (s, c) in enumerate([("128x170", "rgb"), ("128x170", "grey"), ("84x84", "rgb")])]
    colour = {0: "C0", 1: "C0", 2: "C1"}
    assert _same_colour_tag([cells[1]], cells, colour) == "; env.colour=grey"
    assert _same_colour_tag([cells[2]], cells, colour) == ""  # its colour is its own
    assert _same_colour_tag(cells[:2], cells, colour) == ""  # about both: the colour says it
    ax = Figure().subplots()
    stack_labels(ax, [(0.9, "paper 0.9 (last; env.colour=rgb)", "C0"), (0.72, "paper 0.72 (last)")], 3, dx=-6.0)
    place_labels(ax)  # placed again after a layout: the offset left of the markers stays
    marks = [t for t in ax.texts if t.get_gid() == PAPER_LABEL]
    assert [t.xyann[0] for t in marks] == [-6.0, -6.0] and [t.get_color() for t in marks] == ["C0", "black"]


def test_paper_labels_are_restacked_after_the_layout_shrinks_the_axes():
    """Labels are spaced in points from the axes' height when drawn; a layout that then
    shrinks the axes (tight_layout, a legend below) pushed them into each other until
    fit_labels placed them again."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from hrljax.experiment.plots import PAPER_LABEL, fit_labels, stack_labels

    def gaps(fig, ax):
        canvas = FigureCanvasAgg(fig)
        canvas.draw()
        boxes = sorted((t.get_window_extent(canvas.get_renderer()) for t in ax.texts if t.get_gid() == PAPER_LABEL),
                       key=lambda b: -b.y0)
        return [upper.y0 - lower.y1 for upper, lower in zip(boxes, boxes[1:])]

    fig = Figure(figsize=(6, 6), dpi=100)
    ax = fig.subplots()
    ax.set_xlim(0, 50)
    ax.set_ylim(0, 30)
    stack_labels(ax, [(10.4, "paper 10.4 (all)"), (9.78, "paper 9.78 (all)"), (8.49, "paper 8.49 (last)")], 50)
    ax.set_position([0.1, 0.1, 0.8, 0.2])  # a fifth of the height it had
    assert min(gaps(fig, ax)) < -1  # squeezed into each other
    fit_labels(fig)
    assert min(gaps(fig, ax)) > -0.5


def test_two_paper_numbers_of_one_value_at_one_episode_are_rings_of_two_sizes(tmp_path, monkeypatch):
    """Table 2's 90 % for both 10- and 20-greedy at the last test: two claims of one value,
    each a marker at the last episode; the second had been drawn exactly over the first."""
    sizes = saved_figures(monkeypatch, lambda fig: sorted(
        line.get_markersize() for ax in fig.axes for line in ax.get_lines() if line.get_marker() == "D"))
    f = tmp_path / "f.toml"
    f.write_text(TINY.replace('name = "q_lambda"', 'name = "q_lambda"\ngamma = [0.5, 0.9]')
                 + '[table]\nlast = 1\n'
                 + "".join(f'[[paper]]\nclaim = "c{g}"\nmetric = "reward"\nwindow = "last"\nvalue = 1.0\n'
                           f'where = {{ "learner.gamma" = {g} }}\n' for g in (0.5, 0.9)))
    assert main(["run", str(f), "--quiet", "--out", str(tmp_path / "o")]) == 0
    assert sizes["curves.png"] == [6, 9]


def test_bench_times_one_program_and_says_which(tmp_path, capsys):
    """``hrljax bench``: a record per size with a positive rate beside the NumPy baseline's,
    and the line naming the program timed (a grid of two programs times only the first)."""
    out = tmp_path / "bench.jsonl"
    assert main(["bench", "q_lambda_bag_shake", "--runs", "2,4", "--numpy-runs", "1", "--episodes", "2",
                 "--set", "env.n_objects=[3,5]", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "timed: program 1 (env=bag_shake, learner=q_lambda, trial=episodic, env.n_objects=3)" in text
    assert "the grid's other 1 program(s) are not timed" in text
    recs = [json.loads(line) for line in out.read_text().splitlines()]
    assert [r["runs"] for r in recs] == [2, 4] and [r["batch"] for r in recs] == [2, 4]  # one device: no padding
    assert "computed" not in text and "padded" not in text
    assert all(r["agent_steps"] > 0 and r["agent_steps_per_s"] > 0 and r["speedup_vs_numpy"] > 0 for r in recs)
    assert recs[0]["program"].endswith("env.n_objects=3")
    # the same runs stored as one row of two episodes (trial.block, a setting that is no part of
    # the run keys) took the same steps: a row's steps are a mean over its episodes, which the
    # count took for a sum
    blocked = tmp_path / "blocked.jsonl"
    assert main(["bench", "q_lambda_bag_shake", "--runs", "2", "--numpy-runs", "0", "--episodes", "2",
                 "--set", "env.n_objects=3", "--set", "trial.block=2", "--out", str(blocked)]) == 0
    assert json.loads(blocked.read_text())["agent_steps"] == recs[0]["agent_steps"]
    assert main(["bench", "q_lambda_bag_shake", "--runs", "2,x"]) == 2
    assert "--runs '2,x': expected comma-separated numbers" in capsys.readouterr().err
    assert main(["bench", "q_lambda_bag_shake", "--runs", "2", "--episodes", "3", "--set", "trial.block=2"]) == 2
    err = capsys.readouterr().err  # the flag the user typed, and the other way out
    assert "--episodes 3 sets trial.episodes: trial.episodes = 3 is not a multiple of trial.block = 2" in err
    assert "or trial.block a divisor of it (--set trial.block=N)" in err and "Traceback" not in err
    assert main(["bench", "q_lambda_bag_shake", "--runs", "2", "--numpy-runs", "-1"]) == 2  # it said "(--numpy-runs 0)"
    assert "--numpy-runs -1: must be 0 (no NumPy baseline) or more" in capsys.readouterr().err
    assert main(["bench", "q_lambda_bag_shake", "--runs", "2", "--out", str(tmp_path)]) == 2  # after the timing, a traceback
    assert f"--out {tmp_path}: cannot be written (Is a directory)" in capsys.readouterr().err


def test_progress_of_runs_in_segments_ends_at_the_whole_count():
    """A chunk of 4 runs saved every tenth of its episodes advanced the bar by 0.4 ten times:
    3.9999999999999996 of 4, shown as '3/4' (a walkthrough saw '11/12' at the end). And chunks
    minutes apart have an eta (rich's speed read the last 30 s alone: '-:--:--' throughout)."""
    import io

    from rich.console import Console

    from hrljax.experiment.progress import Progress

    with Progress(console=Console(file=io.StringIO(), width=120)).bar(4) as bar:
        for _ in range(10):
            bar.advance(4 * 10 / 100)  # n * length / episodes, as run_segments advances it
        assert sum([4 * 10 / 100] * 10) != 4  # the float sum the bar was given
        assert bar.p.tasks[0].completed == 4
    with Progress(console=Console(file=io.StringIO(), width=120)).bar(4) as bar:  # chunks of minutes: an eta
        clock = [1000.0]
        bar.p.get_time = lambda: clock[0]
        bar.advance(1)
        clock[0] += 120.0  # IT_bf's chunks: two minutes each, past rich's 30 s window, which gave no eta
        bar.advance(1)
        assert bar.p.tasks[0].time_remaining == pytest.approx(240.0)


def test_a_setting_of_the_other_backend_is_said_to_change_nothing(capsys):
    """env.servo_hz or env.mjx_substeps on the kinematic backend (and env.substeps on MJX)
    ran silently, as if they mattered; show and run now say the cells ignore them."""
    from hrljax.envs.bag_shake.kinematic import MJX_ONLY, KinematicBagShake

    assert main(["show", "q_lambda_bag_shake", "--set", "env.servo_hz=5", "--set", "env.mjx_substeps=[48,96]"]) == 0
    out = capsys.readouterr().out
    for name in ("servo_hz", "mjx_substeps"):
        assert f'note: env.{name} is a setting of env.backend = "mjx" only: the cells on the kinematic backend' in out
    assert main(["show", "q_lambda_bag_shake", "--set", "env.backend=mjx", "--set", "env.servo_hz=5"]) == 0
    assert "ignore it" not in capsys.readouterr().out
    assert main(["show", "q_lambda_bag_shake", "--set", "env.backend=mjx", "--set", "env.substeps=8"]) == 0
    assert 'env.substeps is a setting of env.backend = "kinematic" only' in capsys.readouterr().out
    # the list is the schema's: every setting documented as the MJX backend's is in it
    documented = {s.name for s in KinematicBagShake.schema if "(mjx backend" in s.doc or s.name.startswith("mjx_")}
    assert documented == set(MJX_ONLY)


def test_a_choice_in_other_capitals_names_the_same_choice():
    """'RGB' and '128X170' are the choices 'rgb' and '128x170' (normalised before any key or
    table sees them); two values that differ only in case are one value listed twice."""
    from hrljax.core.errors import SpecError, did_you_mean
    from hrljax.core.settings import Choice
    from hrljax.experiment.grid import resolve
    from hrljax.experiment.spec import load_spec

    grid = resolve(load_spec("dqn_table_images", overrides=["env.colour=RGB", 'env.image_size=["128X170","84x84"]']))
    assert [a.values for a in grid.axes] == [("128x170", "84x84")]
    assert {c.settings["env.colour"] for c in grid.cells} == {"rgb"}
    with pytest.raises(SpecError, match="lists a value twice"):
        resolve(load_spec("dqn_table_images", overrides=['env.image_size=["84x84","84X84"]']))
    with pytest.raises(ValueError, match="differ only in case"):
        Choice("c", "a", ("a", "A"), "a setting whose choices could not be told apart")
    assert did_you_mean("GREY", ["rgb", "grey"]) == " (did you mean 'grey'?)"


def test_curves_name_up_to_30_cells_and_say_when_they_cannot(tmp_path, monkeypatch):
    """From a user walkthrough: the 16 cells of a sweep had no legend (it stopped at 12) and
    nothing said why. Up to 30 are named; beyond, the title says there is no legend."""
    def read(fig):
        return len(fig.legends[0].get_texts()) if fig.legends else 0, fig._suptitle.get_text()

    for n in (16, 31):
        got = saved_figures(monkeypatch, read)
        f = tmp_path / f"sweep{n}.toml"
        alphas = ", ".join(f"{0.01 * (i + 1):.2f}" for i in range(n))
        f.write_text(TINY.replace("replicates = 2", "replicates = 1").replace("episodes = 3", "episodes = 2")
                     .replace('name = "q_lambda"\n', f'name = "q_lambda"\nalpha = [{alphas}]\n'))
        assert main(["run", str(f), "--quiet", "--out", str(tmp_path / f"o{n}")]) == 0
        entries, title = got["curves.png"]
        assert (entries, "no legend for" in title) == ((16, False) if n == 16 else (0, True)), title
        assert n == 16 or "no legend for 31 cells" in title


def test_a_long_legend_grows_the_figure_instead_of_squeezing_the_axes(tmp_path, monkeypatch):
    """From a walkthrough: mint_sorting_feedback over two questioned actions (12 cells) drew
    Fig. 9's axes as a strip above a legend of 12 rows, and the paper's threshold label ran
    out of them into the legend. A legend under the axes now adds its height to the figure:
    the axes of 16 cells are as tall as those of one, in a [[figure]] and in curves.png."""
    def heights(fig):  # inches
        return [round(ax.get_position().height * fig.get_figheight(), 2) for ax in fig.axes if ax.get_visible()
                and ax.axison]

    got = {}
    for n in (1, 16):
        seen = saved_figures(monkeypatch, heights)
        f = tmp_path / f"sweep{n}.toml"
        alphas = ", ".join(f"{0.01 * (i + 1):.2f}" for i in range(n))
        f.write_text(TINY.replace("replicates = 2", "replicates = 1").replace("episodes = 3", "episodes = 2")
                     .replace('name = "q_lambda"\n', f'name = "q_lambda"\nalpha = [{alphas}]\n')
                     + '[[figure]]\nname = "dur"\nmetric = "duration_s"\n')
        assert main(["run", str(f), "--quiet", "--out", str(tmp_path / f"o{n}")]) == 0
        got[n] = seen
        monkeypatch.undo()
    for name in ("dur.png", "curves.png"):
        one, many = got[1][name], got[16][name]
        assert len(one) == len(many) and all(abs(m - o) < 0.15 * o for o, m in zip(one, many)), (name, one, many)


def test_a_threshold_claim_is_one_dotted_line_per_colour_of_its_cells(tmp_path, monkeypatch):
    """From a user walkthrough: a paper's episodes-to-threshold about one condition, whose two
    cells (two eval policies: one colour, two markers) took turns in that one colour, came out
    dashed where the title says dotted; now one line per colour, and several colours dot in turn
    with a gap after each dot."""
    from matplotlib.colors import to_hex

    vlines = saved_figures(monkeypatch, lambda fig: sorted(
        (round(float(ln.get_xdata()[0]), 3), to_hex(ln.get_color()), ln.get_linestyle(), (ln._unscaled_dash_pattern[0], tuple(ln._unscaled_dash_pattern[1])))
        for ln in fig.axes[0].get_lines() if len(set(ln.get_xdata())) == 1 and ln.get_label()[:1] == "_"
        and ln.get_linestyle() != "None"))
    f = tiny_bag_file(tmp_path, "max_actions = 10\nreward_timing = [\"per_reading\", \"episode_end\"]",
                      "alpha = [0.05, 0.1]",
                      '[[table.threshold]]\nname = "r1"\nmetric = "reward"\nat_least = 1.0\n'
                      '[[paper]]\nclaim = "one colour"\nmetric = "r1"\nvalue = 2\n'
                      'where = { "env.reward_timing" = "per_reading" }\n'
                      '[[paper]]\nclaim = "two colours"\nmetric = "r1"\nvalue = 3\n')
    assert main(["run", str(f), "--quiet", "--out", str(tmp_path / "o")]) == 0
    lines = vlines["curves.png"]
    one, two = [ln for ln in lines if ln[0] == 2.0], [ln for ln in lines if ln[0] == 3.0]
    assert len(one) == 1 and one[0][3] == (0.0, (1.5, 1.5))  # dotted, in the per_reading cells' one colour
    assert len(two) == 2 and len({c for _, c, _, _ in two}) == 2
    (o1, (on1, off1)), (o2, (on2, off2)) = (ln[3] for ln in two)
    assert on1 == on2 == 1.5 and off1 == off2 == 4.5 and abs(o1 - o2) == 3.0  # a gap between the colours' dots


def test_curves_of_a_folder_still_running_style_the_cells_drawn(tmp_path, monkeypatch):
    """A folder with runs of only some cells: their curves were coloured among all the grid's
    cells (3 of 48 came out in three near-identical purples, and a paper line took the colour
    of a cell not drawn); now among the cells drawn, which here differ in one axis only."""
    from matplotlib.colors import to_hex

    from hrljax.experiment import plots
    from hrljax.experiment.reduce import Context

    drawn = saved_figures(monkeypatch, lambda fig: [(to_hex(ln.get_color()), ln.get_marker(), ln.get_label()[:1] != "_",
                                                     ln.get_linestyle(), ln.get_zorder()) for ln in fig.axes[0].get_lines()])
    f = tiny_bag_file(tmp_path, "max_actions = 10", "alpha = [0.05, 0.1]\ngamma = [0.5, 0.9]")
    assert main(["run", str(f), "--quiet", "--out", str(tmp_path / "o")]) == 0

    def lines(name):  # the cells' lines (labelled): colour and marker
        return [(c, m) for c, m, labelled, _, _ in drawn[name] if labelled]

    assert len({c for c, _ in lines("curves.png")}) == 2 and {m for _, m in lines("curves.png")} == {"o", "s"}
    # every marked line's markers again, alone and above all the lines, so noisy curves do not hide them
    lines_z = max(z for _, _, labelled, _, z in drawn["curves.png"] if labelled)
    assert sorted((c, m) for c, m, labelled, ls, z in drawn["curves.png"] if not labelled and ls == "None"
                  and z > lines_z) == sorted(lines("curves.png"))
    ctx = Context.load(tmp_path / "o")
    runs = ctx.runs()
    some = runs[runs["cell"].isin([c["index"] for c in ctx.select({"learner.alpha": 0.05}, "test")])]
    plots.learning_curves(ctx, some, path=tmp_path / "some.png")
    assert len({c for c, _ in lines("some.png")}) == 2 and {m for _, m in lines("some.png")} == {"None"}
    one = some[(some["replicate"] == 0) | (some["cell"] == some["cell"].min())]  # one cell has 1 run of 2
    assert plots.runs_per_cell(ctx, one) == "1 to 2 of 2 runs per cell" and plots.runs_per_cell(ctx, some) == \
        plots.runs_per_cell(ctx) == "2 runs per cell"


def test_a_ctrl_c_while_a_chunk_runs_stops_once_it_is_written(tmp_path, monkeypatch, capsys):
    """From a walkthrough of itbf_readings: a Ctrl-C while a chunk of runs was computed was
    raised as soon as Python ran again, before the finished chunk was written, and its minutes
    of runs were computed again by the rerun. It is now answered at once and raised once the
    chunk is saved; with checkpoints, once the piece under way is saved."""
    import signal

    from hrljax.core.ctrl_c import CTRL_C
    from hrljax.experiment.runner import Program

    f = tmp_path / "f.toml"
    f.write_text(TINY)
    call = Program.__call__

    def then_ctrl_c(self, host):
        metrics = call(self, host)
        CTRL_C.handler(signal.SIGINT, None)  # as Python runs it when XLA's call returns
        return metrics

    monkeypatch.setattr(Program, "__call__", then_ctrl_c)
    assert main(["run", str(f), "--quiet", "--out", str(tmp_path / "o"), "--chunk-size", "1"]) == 130
    err = capsys.readouterr().err
    assert "Ctrl-C: stopping when the compile or chunk of runs under way returns" in err
    assert f"interrupted: 1 of 2 runs are saved in {tmp_path / 'o'}" in err, err  # the chunk under way: kept
    monkeypatch.undo()
    from hrljax.experiment.results import ResultStore

    save = ResultStore.save_partial  # in pieces: a Ctrl-C while a piece runs stops at its save
    pieces = []

    def ctrl_c_then_save(self, *args):
        pieces.append(args[4])
        if len(pieces) == 1:
            CTRL_C.handler(signal.SIGINT, None)
        return save(self, *args)

    monkeypatch.setattr(ResultStore, "save_partial", ctrl_c_then_save)
    f.write_text(TINY.replace("episodes = 3", "episodes = 4"))
    assert main(["run", str(f), "--quiet", "--out", str(tmp_path / "p"), "--chunk-size", "2",
                 "--checkpoint-every", "2"]) == 130
    err = capsys.readouterr().err
    assert pieces == [2] and "runs in progress" in err.replace("\n", " "), err


def test_two_ctrl_cs_at_once_while_a_chunk_is_saved_are_one(tmp_path):
    """`timeout -s INT` signals the process and then its group: two SIGINTs at once. Inside
    ``CTRL_C.saving`` the second was taken for 'Ctrl-C again' and stopped the process before
    the chunk under way was written; they are one Ctrl-C, raised once the chunk is saved."""
    import os
    import signal
    import subprocess
    import sys
    import time

    probe = tmp_path / "probe.py"
    probe.write_text("import hashlib, time\nfrom hrljax.core.ctrl_c import CTRL_C\nwith CTRL_C:\n    try:\n"
                     "        with CTRL_C.saving():\n            print('in', flush=True)\n"
                     "            t0 = time.time()\n            while time.time() - t0 < 4:  # C calls, and Python between\n"
                     "                hashlib.pbkdf2_hmac('sha256', b'x', b'y', 3_000_000)  # seconds, no GIL\n"
                     "            print('saved', flush=True)\n"
                     "    except KeyboardInterrupt:\n        print('stopped after saving', flush=True)\n")
    proc = subprocess.Popen([sys.executable, str(probe)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert proc.stdout.readline() == "in\n"
    time.sleep(1.0)
    proc.send_signal(signal.SIGINT)
    time.sleep(0.05)  # as timeout sends them (the watcher reads each alone; it then waits out its patience)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0 and out == "saved\nstopped after saving\n", (out, err)
    assert "Ctrl-C: stopping when the compile or chunk of runs under way returns" in err and "again" not in \
        err.replace("(Ctrl-C again to stop now)", ""), err


def test_ctrl_c_latch_restores_the_handlers_and_hides_only_the_ctrl_c_it_raises_again():
    """While held (the CLI's run, run_experiment), SIGINT goes to the latch, which remembers a
    Ctrl-C a callback swallowed and hides that one's 'Exception ignored' report; other reports
    pass; on leaving, Python's handler and hook are back."""
    import signal
    import sys
    from types import SimpleNamespace

    from hrljax.core.ctrl_c import CTRL_C

    before, hook = signal.getsignal(signal.SIGINT), sys.unraisablehook
    seen = []
    sys.unraisablehook = seen.append
    try:
        with CTRL_C, CTRL_C:  # nested: the inner one changes nothing
            if before is signal.default_int_handler:
                assert signal.getsignal(signal.SIGINT) == CTRL_C.handler
            sys.unraisablehook(SimpleNamespace(exc_value=KeyboardInterrupt()))
            sys.unraisablehook(SimpleNamespace(exc_value=ValueError("x")))
            with pytest.raises(KeyboardInterrupt):
                CTRL_C.handler(signal.SIGINT, None)
            with pytest.raises(KeyboardInterrupt):
                CTRL_C.check()  # raised again where the run looks
        assert signal.getsignal(signal.SIGINT) is before and sys.unraisablehook == seen.append
        if before is signal.default_int_handler:
            assert [type(u.exc_value) for u in seen] == [ValueError]
    finally:
        sys.unraisablehook = hook


def test_ctrl_c_inside_a_long_call_into_c_is_answered_and_a_second_stops_now(tmp_path):
    """A walkthrough's Ctrl-C went unanswered for the whole first compile (no Python handler runs
    inside XLA's C++): the watcher thread says it will stop when the call returns, and a
    second Ctrl-C stops the process at once (exit status 130), as SIGKILL would."""
    import signal
    import subprocess
    import sys
    import time

    probe = tmp_path / "probe.py"
    probe.write_text("import hashlib\nfrom hrljax.core.ctrl_c import CTRL_C\nwith CTRL_C:\n    print('in', flush=True)\n"
                     "    hashlib.pbkdf2_hmac('sha256', b'x', b'y', 100_000_000)  # C, without the GIL, for minutes\n")
    proc = subprocess.Popen([sys.executable, str(probe)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**__import__("os").environ, "PYTHONPATH": str(ROOT)})
    assert proc.stdout.readline() == "in\n"
    time.sleep(1.0)  # into the C call: a Ctrl-C still in Python is answered by the handler (CI saw it so)
    t0 = time.time()
    proc.send_signal(signal.SIGINT)
    time.sleep(2.0)  # more than the watcher's patience (PATIENCE_S)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and time.time() - t0 < 30, err
    assert "Ctrl-C: stopping when the compile or chunk of runs under way returns (Ctrl-C again to stop now)" in err
    assert "interrupted again: stopped now; the runs saved so far stay saved" in err and "Traceback" not in err
