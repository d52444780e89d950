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
    pd.testing.assert_frame_equal(read_runs(tmp_path / "one"), read_runs(tmp_path / "four"))
    # runs checkpointed every 3 episodes: the carry sharded between the segment programs
    saved = cli(["run", str(exp), "--quiet", "--out", str(tmp_path / "saved"), "--chunk-size", "8",
                 "--checkpoint-every", "3"], devices=4)
    assert saved.returncode == 0, saved.stderr
    pd.testing.assert_frame_equal(read_runs(tmp_path / "one"), read_runs(tmp_path / "saved"))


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
    pd.testing.assert_frame_equal(read_runs(tmp_path / "ref"), read_runs(out))
    assert (out / "summary.md").read_text().split("## Convergence")[1] == \
        (tmp_path / "ref" / "summary.md").read_text().split("## Convergence")[1]
    # once more, nothing left to run: the session that computed the runs stays on record
    assert cli(args).returncode == 0
    last = json.loads((out / "meta.json").read_text())
    assert last["skipped_runs"] == 60 and last["groups"] == []
    assert last["earlier"] == [meta] and "earlier" not in meta
