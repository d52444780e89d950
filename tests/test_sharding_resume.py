"""Sharded == unsharded, and a sweep killed mid-way resumes to the uninterrupted result.

Both run the real CLI in a subprocess: ``XLA_FLAGS=--xla_force_host_platform_device_count=4``
must be set before JAX starts, and SIGKILL needs a process to kill.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import pandas as pd

from tests.helpers import read_runs, tiny, to_toml

ROOT = Path(__file__).resolve().parents[1]


def cli(args, devices=1, **popen):
    env = dict(os.environ, JAX_PLATFORMS="cpu", PYTHONPATH=str(ROOT))
    env["XLA_FLAGS"] = f"--xla_force_host_platform_device_count={devices}" if devices > 1 else ""
    cmd = [sys.executable, "-m", "hrljax.cli", *args]
    if popen:
        return subprocess.Popen(cmd, env=env, **popen)
    return subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=600)


def write_experiment(tmp_path, raw) -> Path:
    path = tmp_path / f"{raw['experiment']['name']}.toml"
    path.write_text(to_toml(raw))
    assert tomllib.loads(path.read_text())["env"] == raw["env"]
    return path


def test_toml_writer_round_trips():
    raw = tiny(learner__alpha=[0.1, 0.2])
    assert tomllib.loads(to_toml(raw)) == raw


def test_sharded_equals_unsharded(tmp_path):
    exp = write_experiment(tmp_path, tiny(experiment__replicates=10, learner__alpha=[0.05, 0.2]))
    one = cli(["run", str(exp), "--quiet", "--out", str(tmp_path / "one")], devices=1)
    assert one.returncode == 0, one.stderr
    four = cli(["run", str(exp), "--quiet", "--out", str(tmp_path / "four"), "--chunk-size", "6"], devices=4)
    assert four.returncode == 0, four.stderr
    assert "on 4 cpu device(s)" not in four.stderr  # --quiet
    import json

    assert json.loads((tmp_path / "four" / "meta.json").read_text())["device_count"] == 4
    pd.testing.assert_frame_equal(read_runs(tmp_path / "one"), read_runs(tmp_path / "four"), check_exact=True)
    # runs checkpointed every 3 episodes: the carry sharded between the segment programs
    saved = cli(["run", str(exp), "--quiet", "--out", str(tmp_path / "saved"), "--chunk-size", "8",
                 "--checkpoint-every", "3"], devices=4)
    assert saved.returncode == 0, saved.stderr
    pd.testing.assert_frame_equal(read_runs(tmp_path / "one"), read_runs(tmp_path / "saved"), check_exact=True)


def test_resume_after_sigkill_equals_uninterrupted(tmp_path):
    raw = tiny(experiment__replicates=60, trial__episodes=12)
    exp = write_experiment(tmp_path, raw)
    ref = cli(["run", str(exp), "--quiet", "--out", str(tmp_path / "ref")])
    assert ref.returncode == 0, ref.stderr

    out = tmp_path / "killed"
    args = ["run", str(exp), "--quiet", "--out", str(out), "--chunk-size", "4"]  # 15 chunks
    proc = cli(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    done_dir = out / "done.parquet"
    deadline = time.time() + 300
    while time.time() < deadline and proc.poll() is None:
        if done_dir.exists() and len(list(done_dir.glob("part-*.parquet"))) >= 2:
            break
        time.sleep(0.01)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert proc.returncode == -signal.SIGKILL, "the run finished before it could be killed"
    finished = len(list(done_dir.glob("part-*.parquet")))
    assert 0 < finished < 15
    assert not (out / "summary.md").exists()

    again = cli(args)
    assert again.returncode == 0, again.stderr
    import json

    meta = json.loads((out / "meta.json").read_text())
    assert meta["skipped_runs"] == 4 * finished  # only the missing runs were computed
    pd.testing.assert_frame_equal(read_runs(tmp_path / "ref"), read_runs(out), check_exact=True)
    assert (out / "summary.md").read_text().split("## Convergence")[1] == \
        (tmp_path / "ref" / "summary.md").read_text().split("## Convergence")[1]
    # once more, nothing left to run: the session that computed the runs stays on record
    assert cli(args).returncode == 0
    last = json.loads((out / "meta.json").read_text())
    assert last["skipped_runs"] == 60 and last["groups"] == []
    assert last["earlier"] == [meta] and "earlier" not in meta


DQN_SMALL = ["--set", "env.image_size=84x84", "--set", "env.colour=grey", "--set", "learner.conv1=4",
             "--set", "learner.conv2=4", "--set", "learner.hidden=16", "--set", "trial.block=20",
             "--set", "trial.eval_every=20"]


def test_one_run_a_device_is_the_run_of_any_batch(tmp_path):
    """From a walkthrough: one DQN run on 4 devices was padded to 4, one a device, which XLA
    compiles as unbatched code that rounds otherwise (loss differed in 8 of 30 blocks); the
    padding now gives each device two (runner.MIN_BATCH). Table 2's three cells, one run each."""
    args = ["run", "dqn_table_exploration", "--quiet", "--seeds", "1", "--checkpoint-every", "0",
            "--set", "trial.episodes=200", *DQN_SMALL]
    for devices in (1, 4):
        done = cli([*args, "--out", str(tmp_path / f"d{devices}")], devices=devices)
        assert done.returncode == 0, done.stderr
    pd.testing.assert_frame_equal(read_runs(tmp_path / "d1"), read_runs(tmp_path / "d4"), check_exact=True)


def test_a_chunk_in_progress_continues_on_another_number_of_devices(tmp_path):
    """A chunk of 3 runs saved at episode 40 (or 80) on one device (a batch of 3) was deleted and run
    again from episode 1 when resumed on 4 devices (3 is no multiple of 4); it is continued,
    padded anew to 8 by repeating its last run, and the runs equal an uninterrupted run's."""
    import numpy as np

    args = ["run", "dqn_table_exploration", "--seeds", "3", "--chunk-size", "3", "--checkpoint-every", "40",
            "--set", "trial.episodes=120", "--set", "learner.epsilon=0.1", *DQN_SMALL]
    ref = cli([*args, "--quiet", "--out", str(tmp_path / "ref")])
    assert ref.returncode == 0, ref.stderr
    out = tmp_path / "stopped"
    proc = cli([*args, "--quiet", "--out", str(out)], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.time() + 300
    while time.time() < deadline and proc.poll() is None and not list((out / "partial").glob("*.npz")):
        time.sleep(0.01)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    saved = list((out / "partial").glob("*.npz"))
    assert proc.returncode == -signal.SIGKILL and len(saved) == 1
    with np.load(saved[0]) as z:
        assert int(z["size"]) == 3 and int(z["next_episode"]) in (40, 80)  # killed after the first save or the second
    again = cli([*args, "--out", str(out)], devices=4)
    assert again.returncode == 0, again.stderr
    assert "continuing" in again.stderr and "(saved as a batch of 3, now of 8)" in again.stderr
    assert "does not continue; deleted" not in again.stderr
    pd.testing.assert_frame_equal(read_runs(tmp_path / "ref"), read_runs(out), check_exact=True)


def test_bench_on_several_devices_says_what_it_computed(tmp_path):
    """One run on 4 devices was timed padded to 4 and reported as one run's rate, about a
    quarter of it, with nothing said; the table now gives the runs computed, padded as the
    runner pads a chunk (two a device at least)."""
    import json

    out = tmp_path / "bench.jsonl"
    done = cli(["bench", "q_lambda_bag_shake", "--runs", "1,4", "--episodes", "2", "--numpy-runs", "0",
                "--out", str(out)], devices=4)
    assert done.returncode == 0, done.stderr
    assert "runs are padded as the runner pads a chunk, to a multiple of the 4 device(s) with at least 2" in done.stdout
    assert "computed" in done.stdout.splitlines()[-3]  # the header
    assert [json.loads(line)["batch"] for line in out.read_text().splitlines()] == [8, 8]
