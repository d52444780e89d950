"""The results folder: what is written, when, and how an interrupted sweep resumes.

Layout of ``--out DIR`` (default ``results/<experiment>/``)::

    spec.json          the resolved experiment: every cell with all its settings, the grid
                       axes, the table spec and the paper's numbers (``hrljax table`` needs
                       only this folder)
    runs.parquet/      one row per run and episode: cell, cell_id, replicate, episode, one
                       column per grid axis, one per metric (a parquet dataset: read it
                       with ``pandas.read_parquet(DIR / "runs.parquet")``)
    done.parquet/      one row per finished run: cell_id, replicate, nonfinite flag
    summary.csv/.md    the convergence table (see :mod:`hrljax.experiment.reduce`)
    problems.csv       runs that produced NaN/inf, with their cell and replicate
    meta.json          versions, device, git commit, experiment file hash, precision, timing
    partial/           runs in progress (``experiment.checkpoint_every``): one file per chunk
                       with its runs' state after their last saved episode; deleted when
                       the chunk is written

Chunks are written as they finish, each as a pair of part files with the same name in
``runs.parquet/`` and ``done.parquet/``, each written to a hidden temporary file and
renamed into place (atomic on POSIX), the ``done`` part last. A run counts as done only
when its ``done`` part exists; on reopening, a ``runs`` part without its ``done`` part
(a kill between the two renames) is deleted. Rerunning the same command therefore
computes exactly the missing runs, and because every run's numbers depend only on its
key and settings (never on its chunk) the final folder equals an uninterrupted run's.

A chunk of long runs (``experiment.checkpoint_every``) also saves its state after every
checkpoint segment (``partial/``, written the same way); a rerun starts that chunk again
from its last saved episode, so an interruption loses at most one segment of it.
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import shutil
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from hrljax.core.errors import ResultsError
from hrljax.experiment.grid import Cell, Grid

RUNS = "runs.parquet"
DONE = "done.parquet"
SPEC = "spec.json"
META = "meta.json"
PARTIAL = "partial"
TABLES = ("summary.csv", "summary.md", "problems.csv", "paper_vs_ours.csv", "significance.csv")
CURVES = "curves.png"


def figure_files(record: dict) -> list[str]:
    """The figures the reduction draws for a ``spec.json`` record: ``curves.png`` and one PNG
    per ``[[figure]]``, so that ``--fresh`` removes exactly what an earlier run wrote and the
    user's own files stay."""
    from hrljax.experiment.spec import parse_reporting

    figures = parse_reporting(record.get("reporting", {}))[3]
    return [CURVES] + [f.file for f in figures]


def atomic_write(path: Path, write) -> None:
    """``write(f)`` into a hidden temporary file beside ``path``, synced, then renamed onto
    ``path`` (atomic on POSIX): a reader sees the old file or the whole new one."""
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    with open(tmp, "wb") as f:
        write(f)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def atomic_write_bytes(path: Path, data: bytes) -> None:
    atomic_write(path, lambda f: f.write(data))


def atomic_write_npz(path: Path, arrays: dict[str, np.ndarray]) -> None:
    atomic_write(path, lambda f: np.savez(f, **arrays))


def runs_digest(cell_ids: np.ndarray, replicates: np.ndarray) -> str:
    """A chunk's name: which runs it holds, in order."""
    ids = np.stack([np.asarray(cell_ids, np.int64), np.asarray(replicates, np.int64)])
    return hashlib.sha1(ids.tobytes()).hexdigest()[:16]


@dataclass
class Partial:
    """A chunk in progress: its runs (``cell_ids[i]`` x ``replicates[i]``), the padded size
    it was compiled at, the first episode still to run, its carry's leaves and the metric
    rows computed so far."""

    path: Path
    cell_ids: np.ndarray
    replicates: np.ndarray
    size: int
    next_episode: int = 0
    carry: list[np.ndarray] = field(default_factory=list)
    metrics: dict[str, np.ndarray] = field(default_factory=dict)


def atomic_write_text(path: Path, text: str) -> None:
    atomic_write_bytes(path, text.encode())


def atomic_write_parquet(path: Path, table: pa.Table) -> None:
    atomic_write(path, lambda f: pq.write_table(table, f, compression="zstd"))


def grid_identity(grid: Grid) -> str:
    """What must match for a folder's runs to be reused: the seed, every cell's settings and
    its run keys (``key_id`` changes with ``pair_over`` while the settings do not)."""
    from hrljax import __version__

    body = {"seed": grid.spec.seed, "version": __version__,
            "cells": [[sorted(c.settings.items()), c.key_id] for c in grid.cells]}
    files = input_files(grid)
    if files:  # only where there are any: the folders of other experiments keep their identity
        body["files"] = files
    body = json.dumps(body, default=repr, sort_keys=True)
    return hashlib.sha256(body.encode()).hexdigest()


def grid_base(grid: Grid) -> str:
    """What every run of a folder shares, whatever its cell: the seed, the hrljax version and
    the files the programs read. Folders of equal base whose shared cells have the same run
    keys hold runs another grid can reuse (a sweep given more values)."""
    from hrljax import __version__

    body = json.dumps({"seed": grid.spec.seed, "version": __version__, "files": input_files(grid)},
                      default=repr, sort_keys=True)
    return hashlib.sha256(body.encode()).hexdigest()


def extension(old: dict[str, Any], grid: Grid) -> bool | str:
    """Where ``grid`` may reuse the runs of a folder whose spec.json record is ``old``: True
    (the runner counts the cells with runs on disk, which sessions before ``old``'s may have
    added); else, in words, why it may not (another seed, input file or version, no cell in
    common, or a shared cell whose run keys differ: another ``pair_over``)."""
    if old.get("seed") != grid.spec.seed:
        return f"it was made with seed {old.get('seed')}, this run has seed {grid.spec.seed} (--seed)"
    if [list(f) for f in old.get("files", [])] != [list(f) for f in input_files(grid)]:
        return "the files its programs read (a replayed trace, say) are not this run's"
    if old.get("base") != grid_base(grid):
        return "another hrljax version made it"
    old_keys = {c["cell_id"]: c["key_id"] for c in old.get("cells", [])}
    shared = [c for c in grid.cells if c.cell_id in old_keys]
    if not shared:
        return "it has no cell in common with this run (" + (_settings_apart(old, grid) or
                                                               "another experiment, or other settings") + ")"
    if any(old_keys[c.cell_id] != c.key_id for c in shared):
        return (f"its cells drew other random numbers (experiment.pair_over {old.get('pair_over', [])} there, "
                f"{grid.spec.pair_over} here)")
    return True


def _settings_apart(old: dict[str, Any], grid: Grid, most: int = 3) -> str:
    """The settings whose values differ between the folder's cells and ``grid``'s, in words:
    "trial.laps 2 there, 3 here" (empty if none: another experiment's cells, say)."""
    def values(cells):
        out: dict[str, set[str]] = {}
        for settings in cells:
            for k, v in settings.items():
                out.setdefault(k, set()).add(json.dumps(v, default=str))
        return out

    there, here = values(c.get("settings", {}) for c in old.get("cells", [])), values(c.settings for c in grid.cells)
    apart = [k for k in sorted(set(there) | set(here)) if there.get(k) != here.get(k)]
    words = [f"{k} {', '.join(sorted(there.get(k, {'-'})))} there, {', '.join(sorted(here.get(k, {'-'})))} here"
             for k in apart[:most]]
    return "; ".join(words) + (f"; and {len(apart) - most} more" if len(apart) > most else "")


def input_files(grid: Grid) -> list[list[str]]:
    """[setting, path, sha256] of every file a program reads (path settings, e.g. a
    replayed human's trace): what the folder's runs were made from."""
    from hrljax.core.settings import file_digest

    return sorted({(f"{kind}.{s.name}", g.static[kind][s.name], file_digest(g.static[kind][s.name]))
                   for g in grid.groups for kind, cls in g.classes.items() for s in cls.schema
                   if s.kind == "path" and g.static[kind].get(s.name)})


def spec_record(grid: Grid) -> dict[str, Any]:
    """Everything ``hrljax table`` needs to rebuild the summary from this folder alone."""
    spec = grid.spec
    return {
        "identity": grid_identity(grid),
        "files": input_files(grid),
        "name": spec.name,
        "title": spec.title,
        "paper": spec.paper,
        "description": spec.description,
        "interpretation": spec.interpretation,
        "seed": spec.seed,
        "replicates": spec.replicates,
        "pair_over": spec.pair_over,
        "source": spec.source,
        "source_sha256": spec.source_sha256,
        "overrides": spec.overrides,
        "components": spec.components,
        "reporting": spec.raw,
        "metrics": metric_records(grid),
        "columns": grid.columns,
        "base": grid_base(grid),
        "cells": [{"index": c.index, "cell_id": c.cell_id, "key_id": c.key_id, "group": c.group,
                   "label": c.label, "settings": c.settings} for c in grid.cells],
        "groups": [{"index": g.index, "program": g.describe(), "cells": [c.index for c in g.cells],
                    "metrics": [m.name for m in group_metrics(g)]} for g in grid.groups],
    }


def group_metrics(group) -> list:
    comps = group.build()
    return list(comps["trial"].metric_specs(comps["env"], comps["learner"]))


def metric_records(grid: Grid) -> list[dict[str, Any]]:
    """The union of the per-episode metrics of every program of the grid."""
    seen: dict[str, dict[str, Any]] = {}
    for g in grid.groups:
        for m in group_metrics(g):
            seen.setdefault(m.name, {"name": m.name, "agg": m.agg, "doc": m.doc, "unit": m.unit, "better": m.better,
                                     "indicator": m.indicator})
    return list(seen.values())


class ResultStore:
    """Reads and writes one results folder for one resolved grid."""

    def __init__(self, out: Path, grid: Grid, fresh: bool = False):
        self.out = Path(out)
        if self.out.exists() and not self.out.is_dir():
            raise ResultsError(f"{self.out} is a file, not a results folder: use another --out")
        self.grid = grid
        self.runs_dir = self.out / RUNS
        self.done_dir = self.out / DONE
        self.partial_dir = self.out / PARTIAL
        self.metric_names = [m["name"] for m in metric_records(grid)]
        identity = grid_identity(grid)
        spec_path = self.out / SPEC
        self.extends = False  # a folder made with other cells, whose runs this grid reuses
        # (extension() gives that, or why the folder cannot be reused)
        self.old_record: dict = {}  # the folder's spec.json before this run (which figures it wrote)
        if spec_path.exists():
            old = self.old_record = json.loads(spec_path.read_text())
            if old.get("identity") != identity:
                kept = [*(self.out / DONE).glob("part-*.parquet"), *(self.out / PARTIAL).glob("*")]
                if not fresh and not kept:
                    fresh = True  # a run stopped before it saved anything (a bad --max-memory): nothing to lose
                reuse = False if fresh else extension(old, grid)
                if isinstance(reuse, str):
                    raise ResultsError(
                        f"{self.out} holds results this run cannot reuse: {reuse} (made from "
                        f"{old.get('source', '?')} with overrides {old.get('overrides', [])}); use another --out, "
                        "or --fresh to replace them"
                    )
                self.extends = reuse
            if fresh:
                self.clear(old)
        elif fresh:
            self.clear({})
        try:
            self.out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ResultsError(f"--out {self.out}: cannot make the folder ({exc.strerror})") from None
        self.runs_dir.mkdir(exist_ok=True)
        self.done_dir.mkdir(exist_ok=True)
        self._record = spec_record(grid)
        atomic_write_text(spec_path, json.dumps(self._record, indent=1, default=repr))
        self._drop_orphans()

    def clear(self, old: dict) -> None:
        """Remove what hrljax wrote here (``old``: the folder's previous spec.json record),
        tables and figures included; other files are left."""
        for name in (RUNS, DONE, PARTIAL):
            shutil.rmtree(self.out / name, ignore_errors=True)
        for name in (*TABLES, META, *figure_files(old)):
            (self.out / name).unlink(missing_ok=True)

    def drop_tables(self) -> None:
        """Remove the tables and figures of the runs so far, before runs are added: a run
        stopped before it writes new ones (killed, its terminal closed) would otherwise leave
        tables that read as this folder's and miss its newest runs. ``meta.json`` stays (it
        records the earlier sessions); ``hrljax table DIR`` writes the tables of what is saved."""
        for name in (*TABLES, *figure_files(self.old_record), *figure_files(self._record)):
            (self.out / name).unlink(missing_ok=True)

    def _drop_orphans(self) -> None:
        """A runs part without its done part (a write stopped between the two) and a done part
        without its runs part (a runs part deleted by hand) are both runs to compute again."""
        done = {p.name for p in self.done_dir.glob("part-*.parquet")}
        runs = {p.name for p in self.runs_dir.glob("part-*.parquet")}
        for name in runs - done:
            (self.runs_dir / name).unlink()
        for name in done - runs:
            (self.done_dir / name).unlink()
        for d in (self.runs_dir, self.done_dir, self.partial_dir):
            for p in d.glob(".*.tmp-*"):
                p.unlink()

    def done_runs(self) -> set[tuple[int, int]]:
        parts = sorted(self.done_dir.glob("part-*.parquet"))
        if not parts:
            return set()
        t = pa.concat_tables([read_part(p, ["cell_id", "replicate"]) for p in parts])
        return set(zip(t.column("cell_id").to_pylist(), t.column("replicate").to_pylist()))

    def write_chunk(self, group_index: int, cells: list[Cell], replicates: np.ndarray,
                    metrics: dict[str, np.ndarray]) -> int:
        """Write one finished chunk (runs i = cells[i] x replicates[i]); returns non-finite runs."""
        n = len(cells)
        n_ep = next(iter(metrics.values())).shape[1]
        cell_idx = np.array([c.index for c in cells], np.int32)
        cell_id = np.array([c.cell_id for c in cells], np.int64)
        reps = np.asarray(replicates, np.int32)
        cols: dict[str, Any] = {
            "cell": np.repeat(cell_idx, n_ep),
            "cell_id": np.repeat(cell_id, n_ep),
            "replicate": np.repeat(reps, n_ep),
            "episode": np.tile(np.arange(1, n_ep + 1, dtype=np.int32), n),
        }
        for column in self.grid.columns:
            vals = [c.label.get(column) for c in cells]
            cols[column] = np.repeat(np.array(vals, dtype=object), n_ep)
        bad = np.zeros(n, bool)
        bad_names: list[list[str]] = [[] for _ in range(n)]
        for name, arr in metrics.items():
            arr = np.asarray(arr, np.float32)
            cols[name] = arr.reshape(-1)
            nonfinite = ~np.isfinite(arr).all(axis=1)
            bad |= nonfinite
            for i in np.flatnonzero(nonfinite):
                bad_names[i].append(name)
        for name in self.metric_names:  # every part has every column: a dataset reader keeps them all
            cols.setdefault(name, np.full(n * n_ep, np.nan, np.float32))
        part = f"part-g{group_index:03d}-{runs_digest(cell_id, reps)}.parquet"
        runs = pa.table({k: (pa.array(list(v)) if v.dtype == object else pa.array(v)) for k, v in cols.items()})
        atomic_write_parquet(self.runs_dir / part, runs)
        done = pa.table({
            "cell_id": pa.array(cell_id), "replicate": pa.array(reps), "nonfinite": pa.array(bad),
            "nonfinite_metrics": pa.array([",".join(b) for b in bad_names]),
        })
        atomic_write_parquet(self.done_dir / part, done)
        return int(bad.sum())

    # -- runs in progress -------------------------------------------------------------
    def partial_path(self, group_index: int, cell_ids, replicates) -> Path:
        """Where the chunk of these runs keeps its state while in progress."""
        return self.partial_dir / f"g{group_index:03d}-{runs_digest(cell_ids, replicates)}.npz"

    def partials(self, group_index: int) -> list[Partial]:
        """The group's chunks in progress (runs, size and the episode they continue from;
        :meth:`load_partial` reads the rest)."""
        found = []
        for path in sorted(self.partial_dir.glob(f"g{group_index:03d}-*.npz")):
            try:
                with np.load(path) as z:
                    found.append(Partial(path, z["cell_id"], z["replicate"], int(z["size"]), int(z["next_episode"])))
            except (OSError, ValueError, KeyError):  # unreadable: it cannot be continued
                path.unlink(missing_ok=True)
        return found

    @staticmethod
    def load_partial(path: Path) -> Partial | None:
        """The saved state of a chunk in progress, or None where there is none."""
        try:
            with np.load(path) as z:
                return Partial(path, z["cell_id"], z["replicate"], int(z["size"]), int(z["next_episode"]),
                               [z[f"c{i}"] for i in range(int(z["n_carry"]))],
                               {k[2:]: z[k] for k in z.files if k.startswith("m_")})
        except (OSError, ValueError, KeyError):
            return None

    def save_partial(self, group_index: int, cell_ids, replicates, size: int, next_episode: int,
                     carry: list[np.ndarray], metrics: dict[str, np.ndarray]) -> None:
        arrays = {"cell_id": np.asarray(cell_ids, np.int64), "replicate": np.asarray(replicates, np.int64),
                  "size": np.int64(size), "next_episode": np.int64(next_episode), "n_carry": np.int64(len(carry))}
        arrays.update({f"c{i}": np.asarray(leaf) for i, leaf in enumerate(carry)})
        arrays.update({f"m_{k}": np.asarray(v) for k, v in metrics.items()})
        self.partial_dir.mkdir(exist_ok=True)  # only experiments that checkpoint have one
        atomic_write_npz(self.partial_path(group_index, cell_ids, replicates), arrays)

    def drop_partial(self, group_index: int, cell_ids, replicates) -> None:
        self.partial_path(group_index, cell_ids, replicates).unlink(missing_ok=True)
        try:  # gone with the last chunk in progress
            self.partial_dir.rmdir()
        except OSError:
            pass

    def earlier_commits(self) -> set[str]:
        """The git commits of the sessions recorded in meta.json (none if it is missing)."""
        try:
            old = json.loads((self.out / META).read_text())
        except (OSError, json.JSONDecodeError):
            return set()
        sessions = [old, *old.get("earlier", [])] if isinstance(old, dict) else []
        return {str(s["git_commit"]) for s in sessions if isinstance(s, dict) and s.get("git_commit")}

    def write_meta(self, meta: dict[str, Any]) -> None:
        """Write this session's record. A folder run again (resumed, or finished and only
        reduced again) keeps the earlier sessions' records under ``earlier``, oldest first:
        their times, commits and program timings are not lost to the last session's."""
        path = self.out / META
        try:
            old = json.loads(path.read_text()) if path.exists() else None
        except (OSError, json.JSONDecodeError):
            old = None
        if isinstance(old, dict):
            meta = dict(meta, earlier=old.pop("earlier", []) + [old])
        atomic_write_text(path, json.dumps(meta, indent=1, default=repr))


def results_folder(name: str, env_var: str | None = None, root: Path = Path("..") / "results") -> Path:
    """The results folder of experiment ``name`` for a notebook: ``$env_var`` if set (the test
    suite points it at tiny results), else ``root/name`` (notebooks run in ``notebooks/``, and
    ``hrljax run`` writes to ``results/<name>``); a clear error if it holds no results."""
    path = Path(os.environ[env_var]) if env_var and os.environ.get(env_var) else Path(root) / name
    if not (path / "spec.json").exists():
        raise ResultsError(f"{path} has no results: run `hrljax run {name}` first"
                           + (f" (or set {env_var} to a results folder)" if env_var else ""))
    made = json.loads((path / "spec.json").read_text()).get("name")
    if made != name:  # a copy of the experiment under another name may be meant; say what is read
        print(f"note: {path} holds the results of experiment {made!r}, read here as {name!r}'s")
    return path


def read_part(path: Path, columns: list[str] | None = None) -> pa.Table:
    """One part of ``runs.parquet/`` or ``done.parquet/``; a part that cannot be read (cut
    short by a full disk, say) is a :class:`ResultsError` saying how to recompute its runs."""
    try:
        return pq.read_table(path, columns=columns)
    except (pa.ArrowException, OSError) as exc:
        raise ResultsError(f"{path} cannot be read ({str(exc).splitlines()[0]}); delete it and rerun the "
                           "experiment's command into the same folder: its runs are computed again") from None


def load_runs(out: Path, cell_ids: dict[int, int], replicates: int, columns: list[str] | None = None) -> pd.DataFrame:
    runs_dir = Path(out) / RUNS
    parts = sorted(runs_dir.glob("part-*.parquet"))
    if not parts:
        saved = list((Path(out) / PARTIAL).glob("*.npz"))
        progress = (f"; {len(saved)} chunk{'s' if len(saved) != 1 else ''} of runs in progress "
                    f"{'are' if len(saved) != 1 else 'is'} saved at a checkpoint ({PARTIAL}/): rerun the "
                    "experiment's command into this folder to continue") if saved else ""
        if not saved and not runs_dir.exists() and (Path(out) / TABLES[0]).exists():
            raise ResultsError(f"{out} keeps its tables but not its runs (no {RUNS}/: a record in docs/records/, "
                               "or a copy made without them); rerun its experiment into a folder to read runs")
        raise ResultsError(f"{out} has no finished runs yet (no {RUNS}/part-*.parquet){progress}")
    need = None if columns is None else sorted(set(columns) | {"cell_id", "replicate", "episode"})
    df = pd.concat([read_part(p, need).to_pandas() for p in parts], ignore_index=True)
    df = df[df["cell_id"].isin(list(cell_ids)) & (df["replicate"] < replicates)]
    df = df.assign(cell=df["cell_id"].map(cell_ids).astype(np.int32))
    return df.sort_values(["cell", "replicate", "episode"], kind="stable").reset_index(drop=True)


def load_done(out: Path) -> pd.DataFrame:
    """The finished runs (one row each) whose rows are on disk: a done part whose runs part is
    gone counts as not done, as the next run of the experiment will count it."""
    parts = [p for p in sorted((Path(out) / DONE).glob("part-*.parquet")) if (Path(out) / RUNS / p.name).exists()]
    if not parts:
        return pd.DataFrame(columns=["cell_id", "replicate", "nonfinite", "nonfinite_metrics"])
    return pd.concat([read_part(p).to_pandas() for p in parts], ignore_index=True)


def installed_version(dist: str) -> str | None:
    """The installed version of ``dist`` (the physics: MuJoCo, MJX, NVIDIA Warp), or None."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version(dist)
    except PackageNotFoundError:
        return None


def _cpuinfo() -> dict[str, str]:
    """The first processor's fields of /proc/cpuinfo (Linux), else none."""
    fields: dict[str, str] = {}
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if not line.strip():
                break
            key, _, value = line.partition(":")
            fields[key.strip()] = value.strip()
    except OSError:
        pass
    return fields


def cpu_model() -> str:
    """The host CPU's name with its family and model numbers ("AMD EPYC (family 25, model 1)":
    a virtual machine's name may hide the generation, which they give), else what ``platform``
    knows: CPU timings mean little without it."""
    info = _cpuinfo()
    if "model name" not in info:
        return platform.processor() or platform.machine()
    numbers = f" (family {info['cpu family']}, model {info['model']})" if "cpu family" in info and "model" in info else ""
    return info["model name"] + numbers


def cpu_simd() -> str:
    """The vector instructions the host offers XLA's CPU compiler ("avx avx2 fma"): code compiled
    for other ones rounds differently, which a long DQN run can carry into its results."""
    flags = _cpuinfo().get("flags", "").split()
    return " ".join(f for f in flags if f.startswith(("sse4", "avx", "amx")) or f == "fma")


def environment_record() -> dict[str, Any]:
    """Versions and device of this process, for meta.json (and the benchmark record)."""
    import jax
    import jaxlib

    from hrljax import __version__

    devs = jax.devices()
    commit = None
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=Path(__file__).resolve().parent,
                                capture_output=True, text=True, timeout=5).stdout.strip() or None
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                               cwd=Path(__file__).resolve().parent, capture_output=True, text=True,
                               timeout=5).stdout.strip()
        if commit and dirty:
            commit += "+dirty"
    except (OSError, subprocess.SubprocessError):
        pass
    return {
        "hrljax": __version__,
        "jax": jax.__version__,
        "jaxlib": jaxlib.__version__,
        "numpy": np.__version__,
        **{name.replace("-", "_"): installed_version(name) for name in ("mujoco", "mujoco-mjx", "warp-lang")},
        "python": platform.python_version(),
        "backend": jax.default_backend(),
        "devices": [f"{d.platform}:{d.device_kind}" for d in devs],
        "device_count": len(devs),
        "process_count": jax.process_count(),
        "host": platform.node(),
        "cpu_count": os.cpu_count(),
        "cpu_model": cpu_model(),
        "cpu_simd": cpu_simd(),
        "git_commit": commit,
        "matmul_precision": str(jax.config.jax_default_matmul_precision or "default"),
        "x64": bool(jax.config.jax_enable_x64),
        "xla_flags": os.environ.get("XLA_FLAGS", ""),
        "time": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }
