"""The runner: one ``jit(vmap(trial))`` per static group, chunked, sharded, resumable.

For every group of cells that share their static settings (:mod:`hrljax.experiment.grid`):

1. the trial is built once and wrapped as ``run(seed, key_id, replicate, params)``, the
   key derived inside the program (:func:`hrljax.core.keys.run_key`), so a run's numbers
   depend on nothing but its identity and settings (DESIGN.md property 2);
2. the run axis is sharded over every device (``jax.sharding.NamedSharding`` on a 1-D
   mesh named ``runs``; several hosts after ``jax.distributed.initialize``);
3. the chunk size (runs per call) is chosen from the compiled program's own memory
   analysis: compile at the wanted size, read ``memory_analysis()``, and shrink to fit
   the device budget (``--max-memory`` overrides it, ``--chunk-size`` fixes the size;
   DESIGN.md property 4). The last chunk is padded to the same size so there is one
   compilation per group;
4. each finished chunk is written at once (:class:`~hrljax.experiment.results.ResultStore`),
   so an interrupted sweep resumes with only the missing runs (property 5);
5. with ``experiment.checkpoint_every`` (or ``--checkpoint-every``), a chunk of long runs
   is run as a chain of programs of that many episodes (``Trial.segments``: the same
   numbers), its state saved after each, and a rerun continues it from the last save.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding
from jax.sharding import PartitionSpec as P

from hrljax.core import keys
from hrljax.core.ctrl_c import CTRL_C
from hrljax.core.errors import SpecError, did_you_mean
from hrljax.experiment.cache import enable_compilation_cache
from hrljax.experiment.grid import Grid, Group, resolve
from hrljax.experiment.plots import check_heatmap_axes
from hrljax.experiment.results import ResultStore, environment_record, metric_records
from hrljax.experiment.spec import RUN_FIGURES, ExperimentSpec

TARGET_CHUNKS = 8  # aim for this many chunks (progress and resume granularity)
# but never smaller chunks than this per device. A CPU's time grows with the runs in a
# chunk, so small chunks cost nothing there; an accelerator's time per chunk is set by the
# trial's sequential steps (a few thousand runs take as long as one: benchmarks/), so there
# a sweep cut into 8 small chunks would take 8 times as long.
MIN_RUNS_PER_DEVICE = {"cpu": 64, "accelerator": 4096}
# The fewest runs one compiled call carries on each device: under vmap, XLA compiles a batch
# of one as the unbatched code (its size-1 axis folded away), whose arithmetic can round
# otherwise (the DQN's first convolution, IT_bf's robot motion: README, batch invariance),
# so a chunk of one run a device (the last of a folder, --chunk-size 1, --seeds 1, or 4 runs
# over 4 devices) is padded to two a device and gives the numbers the same run gives in any
# larger chunk.
MIN_BATCH = 2
DEVICE_MEMORY_FRACTION = 0.75
HOST_MEMORY_FRACTION = 0.5


@dataclass
class RunOptions:
    """How :func:`run_experiment` runs, the CLI's flags of ``hrljax run``: ``out`` the results
    folder (default ``results/<name>``), ``chunk_size`` runs per compiled call (default: planned
    from memory), ``max_memory`` a budget per device in bytes or a size such as ``"8GB"``,
    ``fresh`` replaces what ``out`` holds, ``progress`` draws the progress bar,
    ``checkpoint_every`` saves runs in progress every that many episodes (None: the
    experiment's; 0: never)."""

    out: Path | str | None = None
    chunk_size: int | None = None
    max_memory: int | str | None = None
    fresh: bool = False
    progress: bool = True
    checkpoint_every: int | None = None

    def __post_init__(self):
        """Bad options are named here, before anything is written or compiled."""
        for name in ("chunk_size", "checkpoint_every"):
            v = getattr(self, name)
            if v is not None and (isinstance(v, bool) or not isinstance(v, (int, np.integer))):
                raise SpecError(f"{name} = {v!r}: must be a whole number (--{name.replace('_', '-')})")
        for name in ("fresh", "progress"):
            if not isinstance(getattr(self, name), bool):
                raise SpecError(f"{name} = {getattr(self, name)!r}: must be True or False")
        if isinstance(self.max_memory, str):
            self.max_memory = parse_memory(self.max_memory)
        elif self.max_memory is not None and (isinstance(self.max_memory, bool)
                                              or not isinstance(self.max_memory, (int, float, np.number))
                                              or not self.max_memory > 0):
            raise SpecError(f"max_memory = {self.max_memory!r}: must be a positive number of bytes or a size "
                            "such as '8GB'")
        if self.out is not None and not isinstance(self.out, (str, Path)):
            raise SpecError(f"out = {self.out!r}: must be a folder path")
        if self.chunk_size is not None and self.chunk_size < 1:
            raise SpecError(f"--chunk-size {self.chunk_size}: must be >= 1")
        if self.checkpoint_every is not None and self.checkpoint_every < 0:
            raise SpecError(f"--checkpoint-every {self.checkpoint_every}: must be 0 (never) or a number of episodes")


def mib(n_bytes: float) -> str:
    """A size for a message: 3 significant digits, so that a small budget does not read 0 MiB."""
    return f"{n_bytes / 2**20:.3g} MiB"


class Interrupted(KeyboardInterrupt):
    """A run stopped by Ctrl-C, with what its results folder now holds (finished chunks are
    written as they end, runs in progress at their last checkpoint): ``out`` the folder,
    ``done`` of ``total`` runs of the grid saved there (earlier sessions' included),
    ``partial`` whether runs in progress are saved at a checkpoint."""

    def __init__(self, out: Path, done: int, total: int, partial: bool):
        super().__init__(f"{done} of {total} runs saved in {out}")
        self.out, self.done, self.total, self.partial = out, done, total, partial


@dataclass
class GroupTiming:
    group: int
    program: str
    runs: int
    chunk_size: int
    chunks: int
    compile_s: float
    run_s: float
    memory_per_chunk_bytes: int | None
    agent_steps: float | None = None
    runs_done: int = 0  # of ``runs``, computed: fewer in the record of a session stopped midway

    def record(self) -> dict[str, Any]:
        d = dict(self.__dict__)
        if self.agent_steps is not None and self.run_s > 0:
            d["agent_steps_per_s"] = self.agent_steps / self.run_s
        d["runs_per_s"] = self.runs_done / self.run_s if self.run_s > 0 else None
        return d


@dataclass
class RunResult:
    """What :func:`run_experiment` did: ``out`` the results folder (its tables: summary.md,
    summary.csv; its runs: ``Context.load(out).runs()``), ``grid`` the cells run,
    ``timings`` one :class:`GroupTiming` per compiled program, ``nonfinite_runs`` the runs
    this call computed with a NaN or infinite metric, ``skipped_runs`` the runs already in
    ``out`` that were not recomputed."""

    out: Path
    grid: Grid
    timings: list[GroupTiming] = field(default_factory=list)
    nonfinite_runs: int = 0
    skipped_runs: int = 0

    def __repr__(self) -> str:
        ran = sum(t.runs for t in self.timings)
        return (f"RunResult(out={str(self.out)!r}, cells={len(self.grid.cells)}, runs={self.grid.n_runs}, "
                f"computed={ran}, skipped_runs={self.skipped_runs}, nonfinite_runs={self.nonfinite_runs})")


def parse_memory(text: str) -> int:
    """``"8GB"``, ``"512MiB"``, ``"2e9"`` -> bytes (a number without a unit is bytes, at least a MiB)."""
    t = text.strip().lower().replace(" ", "")
    units = {"kib": 2**10, "mib": 2**20, "gib": 2**30, "tib": 2**40, "kb": 1e3, "mb": 1e6, "gb": 1e9,
             "tb": 1e12, "k": 1e3, "m": 1e6, "g": 1e9, "b": 1}
    for u, f in sorted(units.items(), key=lambda kv: -len(kv[0])):
        if t.endswith(u):
            t, factor = t[: -len(u)], f
            break
    else:
        factor = None  # bytes
    try:
        value = float(t) * (factor or 1)
    except ValueError:
        raise SpecError(f"--max-memory {text!r}: expected a size such as 8GB or 512MiB") from None
    if not math.isfinite(value) or value <= 0:
        raise SpecError(f"--max-memory {text!r}: must be a positive, finite size")
    if factor is None and value < 2**20:  # '8' meant as 8 GB would only be refused after compiling
        raise SpecError(f"--max-memory {text!r}: a size without a unit is bytes, too few for any chunk; "
                        f"give a unit, e.g. {text.strip()}GB or {text.strip()}MiB")
    return int(value)


def device_mesh() -> Mesh:
    return Mesh(np.array(jax.devices()), ("runs",))


def memory_budget(max_memory: int | None, mesh: Mesh) -> int:
    """Bytes one device may use for one chunk."""
    if max_memory is not None:
        return max_memory
    dev = mesh.devices.flat[0]
    stats = dev.memory_stats() if hasattr(dev, "memory_stats") else None
    if stats and stats.get("bytes_limit"):
        return int(stats["bytes_limit"] * DEVICE_MEMORY_FRACTION)
    try:  # CPU: host memory, shared by the host's devices
        avail = os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        avail = 8 * 2**30
    local = max(1, sum(1 for d in mesh.devices.flat if d.process_index == jax.process_index()))
    return int(avail * HOST_MEMORY_FRACTION / local)


class Program:
    """``jit(vmap(run))`` of one group's trial, sharded along the run axis; with ``segments``
    (``Trial.segments``' ``(init, segment)`` and its length in episodes), the run's first
    program ``init`` and the segment program that is called once per checkpoint."""

    def __init__(self, trial_fn, mesh: Mesh, segments=None):
        self.mesh = mesh
        self.n_dev = mesh.devices.size
        self.sharding = NamedSharding(mesh, P("runs"))
        self.segment_length = None
        if segments is None:
            def run(seed, key_id, replicate, params):
                return trial_fn(keys.run_key(seed, key_id, replicate), params)

            self.fn = jax.jit(jax.vmap(run), in_shardings=self.sharding, out_shardings=self.sharding)
        else:
            init, segment, self.segment_length = segments

            def first(seed, key_id, replicate, params):
                return init(keys.run_key(seed, key_id, replicate), params)

            def piece(seed, key_id, replicate, params, carry, start):
                return segment(keys.run_key(seed, key_id, replicate), params, carry, start)

            self.init_fn = jax.jit(jax.vmap(first), in_shardings=self.sharding, out_shardings=self.sharding)
            sh = self.sharding
            self.fn = jax.jit(jax.vmap(piece, in_axes=(0, 0, 0, 0, 0, None)),
                              in_shardings=(sh, sh, sh, sh, sh, NamedSharding(mesh, P())), out_shardings=sh)
        self.compiled = None
        self.chunk = 0

    def abstract(self, host_inputs) -> tuple:
        return jax.tree.map(lambda x: jax.ShapeDtypeStruct(x.shape, x.dtype, sharding=self.sharding), host_inputs)

    def compile(self, host_inputs):
        args = self.abstract(host_inputs)
        if self.segment_length is not None:
            carry = jax.eval_shape(self.init_fn, *args)
            args = (*args, self.abstract(carry), jax.ShapeDtypeStruct((), jnp.int32))
        lowered = self.fn.lower(*args)
        CTRL_C.check()  # a Ctrl-C while tracing that a callback swallowed: before XLA compiles
        return lowered.compile()

    def to_device(self, host_inputs):
        def put(x):
            return jax.make_array_from_callback(x.shape, self.sharding, lambda idx: x[idx])

        return jax.tree.map(put, host_inputs)

    @staticmethod
    def to_host(out):
        if jax.process_count() > 1:
            from jax.experimental import multihost_utils

            out = multihost_utils.process_allgather(out, tiled=True)
        return jax.tree.map(np.asarray, out)

    def __call__(self, host_inputs) -> dict[str, np.ndarray]:
        return self.to_host(self.compiled(*self.to_device(host_inputs)))


def compiled_bytes(compiled) -> int | None:
    """Device bytes one call of ``compiled`` needs, or None where the backend cannot say
    (some PJRT plugins do not implement memory analysis; the runner then keeps the wanted
    chunk size, which ``--chunk-size`` sets)."""
    try:
        ma = compiled.memory_analysis()
    except (NotImplementedError, RuntimeError, AttributeError):
        return None
    if ma is None:
        return None
    return int(ma.argument_size_in_bytes + ma.output_size_in_bytes + ma.temp_size_in_bytes
               - ma.alias_size_in_bytes + ma.generated_code_size_in_bytes)


def round_up(n: int, k: int) -> int:
    return int(math.ceil(n / k) * k)


def batch_of(size: int, n_dev: int) -> int:
    """The runs one compiled call carries for chunks of ``size`` runs: a multiple of the
    devices, at least ``MIN_BATCH`` on each (the rest padding)."""
    return round_up(max(size, MIN_BATCH * n_dev), n_dev)


def wanted_chunk(total: int, n_dev: int, chunk_size: int | None, platform: str = "cpu",
                 min_chunk_cpu: int | None = None, max_chunk: int | None = None) -> int:
    """Runs per call before the memory check: ``--chunk-size``, else about a
    ``TARGET_CHUNKS``-th of the group, but at least ``MIN_RUNS_PER_DEVICE`` per device
    (on a CPU, at least the experiment's ``min_chunk_cpu`` instead, where it sets one: an
    experiment of few long runs, whose runs would otherwise all share one call, so that
    its progress shows and an interruption loses little); never more than the env's
    ``max_chunk`` (:attr:`Env.max_runs_per_program`)."""
    if chunk_size is not None:
        if max_chunk is not None and chunk_size > max_chunk:
            raise SpecError(f"--chunk-size {chunk_size}: this experiment's env steps at most {max_chunk} runs "
                            f"in one program (an env setting sets it); allowed: 1 to {max_chunk}")
        return round_up(min(chunk_size, total), n_dev)  # never more than the runs there are
    floor = MIN_RUNS_PER_DEVICE["cpu" if platform == "cpu" else "accelerator"]
    if platform == "cpu" and min_chunk_cpu is not None:
        floor = min_chunk_cpu
    size = max(math.ceil(total / TARGET_CHUNKS), min(total, floor * n_dev))
    if max_chunk is not None:
        size = min(size, max_chunk)
    return round_up(min(size, total), n_dev)


class Inputs:
    """Host-side inputs of a group's runs: (seed, key_id, replicate, params) per run."""

    def __init__(self, grid: Grid, group: Group, todo: list[tuple[int, int]]):
        self.group = group
        self.seed = grid.spec.seed
        self.rows = np.array([r for r, _ in todo], np.int32)  # index into group.cells
        self.reps = np.array([rep for _, rep in todo], np.int32)
        self.key_ids = np.array([group.cells[r].key_id for r in self.rows], np.uint32)

    def __len__(self):
        return len(self.rows)

    def chunk(self, start: int, size: int, n: int | None = None):
        """Inputs of runs ``[start, start + n)`` (``n`` = ``size`` or up to the last run),
        padded to ``size`` by repeating the last of them."""
        n = min(size, len(self) - start) if n is None else n
        idx = start + padded_rows(n, size)
        params = self.group.stacked_params(self.rows[idx])
        return (
            np.full(size, self.seed, np.uint32),
            self.key_ids[idx],
            self.reps[idx].astype(np.uint32),
            params,
        )

    def cells(self, start: int, n: int):
        return [self.group.cells[r] for r in self.rows[start:start + n]]

    def ids(self, start: int, n: int) -> tuple[np.ndarray, np.ndarray]:
        """(cell_id, replicate) of runs ``[start, start + n)``: the chunk's identity on disk."""
        return (np.array([c.cell_id for c in self.cells(start, n)], np.int64),
                self.reps[start:start + n].astype(np.int64))


def plan_chunk(program: Program, inputs: Inputs, opts: RunOptions, log, min_chunk_cpu: int | None = None,
               size: int | None = None, max_chunk: int | None = None) -> tuple[int, int | None, float]:
    """Compile at the wanted chunk size (``size``: this one, that of a chunk in progress)
    and shrink it until it fits the memory budget; the program's batch is
    ``batch_of(size)`` (``program.chunk``)."""
    n_dev = program.n_dev
    budget = memory_budget(opts.max_memory, program.mesh)
    fixed = opts.chunk_size is not None or size is not None
    if size is None:
        size = wanted_chunk(len(inputs), n_dev, opts.chunk_size, program.mesh.devices.flat[0].platform,
                            min_chunk_cpu, max_chunk)
    t0 = time.perf_counter()
    for _ in range(6):
        CTRL_C.check()  # one swallowed while importing or tracing: not after a compile of minutes
        compiled = program.compile(inputs.chunk(0, batch_of(size, n_dev)))
        per_device = compiled_bytes(compiled)  # memory_analysis is per device under SPMD
        if per_device is None or per_device <= budget or fixed or size <= n_dev:
            break
        shrink = max(n_dev, (int(size * budget / per_device * 0.9) // n_dev) * n_dev)
        log(f"  a chunk of {size} runs needs {mib(per_device)} per device, over the "
            f"{mib(budget)} budget: trying {shrink}")
        size = shrink
    if per_device is not None and per_device > budget:
        if fixed:
            log(f"  warning: a chunk of {size} runs needs {mib(per_device)} per device, more "
                f"than the {mib(budget)} budget")
        else:
            raise SpecError(
                f"one chunk of {size} runs needs {mib(per_device)} per device, more than the "
                f"{mib(budget)} budget; raise --max-memory or use a smaller experiment"
            )
    program.compiled, program.chunk = compiled, batch_of(size, n_dev)
    return size, per_device, time.perf_counter() - t0


def checkpoint_segments(group: Group, every: int | None):
    """``Trial.segments`` of the group's trial for checkpoints every ``every`` episodes, or
    None where there are none to make (no ``every``, or one piece covers the run); a trial
    that cannot be cut, or an ``every`` it refuses, is a SpecError."""
    if not every:
        return None
    comps = group.build()
    trial = comps["trial"]
    if trial.segments is None:
        raise SpecError(f"experiment.checkpoint_every: the {trial.name} trial cannot save runs in progress "
                        "(only episodic trials can); leave it out")
    pieces = trial.segments(comps["env"], comps["learner"], comps.get("advisor"), every)
    return pieces if pieces[2] < trial.static["episodes"] else None  # one piece: nothing to save early


def check_partials(store: ResultStore, grid: Grid, segments) -> None:
    """Before anything compiles: every chunk in progress can be continued by pieces of this
    run's length (from a save at episode S, pieces of L with S % L != 0 would overrun the
    trial), else a SpecError that keeps the chunk and says how to continue it."""
    for group, pieces in zip(grid.groups, segments):
        for partial in store.partials(group.index) if pieces else ():
            if partial.next_episode % pieces[2]:
                raise SpecError(
                    f"experiment.checkpoint_every: the chunk in progress {partial.path} was saved at episode "
                    f"{partial.next_episode}, which pieces of {pieces[2]} episodes cannot continue; rerun with "
                    f"the checkpoint_every it was saved with (--checkpoint-every N, N dividing "
                    f"{partial.next_episode}), or delete that file to start the chunk again")


def resumable_partial(store: ResultStore, group: Group, todo: list[tuple[int, int]], n_dev: int, log,
                      max_chunk: int | None = None):
    """The group's chunk in progress that this run can continue (all its runs still to do,
    its size at most the env's ``max_chunk``, which a setting that changes no result may have
    lowered since; saved on another number of devices, it is padded anew: run_segments) and
    its runs as ``(row in group.cells, replicate)``; or None. Chunks in progress that cannot
    be continued are deleted."""
    row_of = {cell.cell_id: row for row, cell in enumerate(group.cells)}
    wanted = set(todo)
    found = None
    for partial in store.partials(group.index):
        runs = [(row_of.get(int(c)), int(r)) for c, r in zip(partial.cell_ids, partial.replicates)]
        fits = max_chunk is None or batch_of(partial.size, n_dev) <= max_chunk
        if found is None and all(r in wanted for r in runs) and fits:
            found = partial, runs
        else:
            log(f"  {partial.path.name}: a chunk in progress that this run does not continue; deleted")
            partial.path.unlink(missing_ok=True)
    return found


def run_segments(program: Program, host_inputs, store: ResultStore, group_index: int, ids, episodes: int,
                 bar, n: int, log) -> dict[str, np.ndarray]:
    """One chunk as a chain of segment programs, its state saved after each but the last;
    continued from the chunk's saved state where there is one that fits the program."""
    length = program.segment_length
    dev_inputs = program.to_device(host_inputs)
    shapes = jax.eval_shape(program.init_fn, *program.abstract(host_inputs))
    saved = store.load_partial(store.partial_path(group_index, *ids))
    parts, start = [], 0
    if saved is not None:
        # a chunk saved on another number of devices was padded to another batch: its n runs
        # are the same, and the padding repeats the last of them (Inputs.chunk), as here
        fits = [(a.shape[1:], a.dtype) for a in saved.carry] == [(a.shape[1:], a.dtype)
                                                                 for a in jax.tree.leaves(shapes)]
        if fits:
            rows = padded_rows(n, program.chunk)
            leaves = [a[rows] for a in saved.carry]
            carry = program.to_device(jax.tree.unflatten(jax.tree.structure(shapes), leaves))
            parts, start = [{k: v[rows] for k, v in saved.metrics.items()}], saved.next_episode
            anew = f" (saved as a batch of {saved.size}, now of {program.chunk})" if saved.size != program.chunk else ""
            log(f"  continuing {saved.path.name} from episode {start + 1}{anew}")
            bar.advance(n * start / episodes)
        else:
            log(f"  {saved.path.name}: saved by other code (its state does not fit this program); started again")
    if not parts:
        carry = program.init_fn(*dev_inputs)
    while start < episodes:
        carry, metrics = program.compiled(*dev_inputs, carry, jnp.int32(start))
        parts.append(program.to_host(metrics))
        start += length
        if start < episodes:
            parts = [{k: np.concatenate([p[k] for p in parts], axis=1) for k in parts[-1]}]
            host_carry = jax.tree.leaves(program.to_host(carry))
            if jax.process_index() == 0:
                store.save_partial(group_index, *ids, program.chunk, start, host_carry, parts[0])
            log(f"  {n} runs: episode {start} of {episodes} saved ({time.strftime('%H:%M:%S')})")
            CTRL_C.check()  # a Ctrl-C during this piece: its runs are saved, stop here (CTRL_C.saving)
        bar.advance(n * length / episodes)
    return {k: np.concatenate([p[k] for p in parts], axis=1) for k in parts[-1]}


def padded_rows(n: int, size: int) -> np.ndarray:
    """Rows ``0 .. n-1`` of a chunk of ``size`` runs, the padding repeating the last: how a
    chunk is padded (:meth:`Inputs.chunk`), and a saved one padded anew (:func:`run_segments`)."""
    return np.minimum(np.arange(size), n - 1)


def run_group(grid: Grid, group: Group, todo: list[tuple[int, int]], pieces, mesh: Mesh, store: ResultStore,
              opts: RunOptions, min_chunk_cpu: int | None, bar, log, result: RunResult) -> None:
    """The runs ``todo`` (``(row in group.cells, replicate)``) of one group's program, chunk by
    chunk, each written to the store when it ends (a chunk in progress first, where
    ``pieces`` saves runs in progress and one can be continued). Its timing joins
    ``result.timings`` once it has compiled and grows chunk by chunk, as do the runs with
    non-finite metrics, so a session stopped midway records what it did."""
    comps = group.build()
    if pieces:
        log(f"  program {group.index + 1}: runs in progress saved every {pieces[2]} episodes")
    program = Program(None if pieces else group.trial(), mesh, pieces)
    max_chunk = comps["env"].max_runs_per_program
    resumed = resumable_partial(store, group, todo, mesh.devices.size, log, max_chunk) if pieces else None
    if resumed is not None:  # its runs first, in its order: they are the first chunk
        resumed, first = resumed
        taken = set(first)
        todo = first + [r for r in todo if r not in taken]
        if opts.chunk_size is not None and opts.chunk_size != resumed.size:
            log(f"  chunks of {resumed.size} runs, the size of the saved chunk this run "
                f"continues, not --chunk-size {opts.chunk_size} (--fresh to start again)")
    inputs = Inputs(grid, group, todo)
    bar.status(f"compiling program {group.index + 1}/{len(grid.groups)} ({grid.program_label(group)})")
    size, nbytes, compile_s = plan_chunk(program, inputs, opts, log, min_chunk_cpu,
                                         size=resumed.size if resumed is not None else None, max_chunk=max_chunk)
    timing = GroupTiming(group.index, group.describe(), len(inputs), size, math.ceil(len(inputs) / size),
                         compile_s, 0.0, nbytes)
    result.timings.append(timing)
    bar.status(f"running program {group.index + 1}/{len(grid.groups)}: {size} runs per chunk")
    first_n = len(resumed.cell_ids) if resumed is not None else 0
    bounds = [(0, first_n)] if first_n else []
    bounds += [(start, min(size, len(inputs) - start)) for start in range(first_n, len(inputs), size)]
    for start, n in bounds:
        CTRL_C.check()  # one that a callback swallowed while compiling or writing
        with CTRL_C.saving():  # a Ctrl-C from here on stops once the chunk is written, not before
            t0 = time.perf_counter()
            host = inputs.chunk(start, program.chunk, n)
            if pieces is None:
                metrics = program(host)
                bar.advance(n)
            else:
                ids = inputs.ids(start, n)
                metrics = run_segments(program, host, store, group.index, ids, comps["trial"].static["episodes"],
                                       bar, n, log)
            metrics = {k: v[:n] for k, v in metrics.items()}
            timing.run_s += time.perf_counter() - t0
            timing.runs_done += n
            steps = (timing.agent_steps or 0.0) + agent_steps(comps["trial"], metrics)
            timing.agent_steps = steps or None  # None: a trial without a steps metric
            if jax.process_index() == 0:
                result.nonfinite_runs += store.write_chunk(group.index, inputs.cells(start, n),
                                                           inputs.reps[start:start + n], metrics)
                if pieces is not None:
                    store.drop_partial(group.index, *ids)


def run_experiment(spec: ExperimentSpec | str | Path, opts: RunOptions | None = None, console=None) -> RunResult:
    """Run every missing run of ``spec`` (an :class:`ExperimentSpec` from
    :func:`~hrljax.experiment.spec.load_spec`, or an experiment's name or file as is) and write
    the results folder (see results.py); returns a :class:`RunResult`, whose ``out`` is the
    folder to read with :class:`~hrljax.experiment.reduce.Context`. Ctrl-C raises
    :class:`Interrupted` once what is finished is saved."""
    from hrljax.experiment import reduce
    from hrljax.experiment.progress import Progress
    from hrljax.experiment.spec import load_spec

    if isinstance(spec, (str, Path)):
        spec = load_spec(spec)
    elif not isinstance(spec, ExperimentSpec):
        raise SpecError(f"run_experiment: {type(spec).__name__} is not an experiment; pass load_spec(...)'s "
                        "result, or an experiment's name or file")
    if opts is not None and not isinstance(opts, RunOptions):
        raise SpecError(f"run_experiment: opts is a {type(opts).__name__}; pass RunOptions(...)")
    opts = opts or RunOptions()
    enable_compilation_cache()
    grid = resolve(spec)
    checkpoint_every = spec.checkpoint_every if opts.checkpoint_every is None else opts.checkpoint_every
    segments = [checkpoint_segments(group, checkpoint_every) for group in grid.groups]  # before anything compiles
    for group in grid.groups:  # components that cannot work together are named before any output
        group.trial()
    check_reporting(spec, grid)
    out = results_dir(spec, opts)
    environment = environment_record()  # the code and machine as the run starts (the tree may change while it runs)
    store = ResultStore(out, grid, fresh=opts.fresh)
    check_partials(store, grid, segments)
    mesh = device_mesh()
    progress = Progress(enabled=opts.progress, console=console)
    result = RunResult(out, grid)
    done = store.done_runs()
    todo_by_group = []
    for group in grid.groups:
        todo = [(row, rep) for row, cell in enumerate(group.cells) for rep in range(grid.replicates)
                if (cell.cell_id, rep) not in done]
        todo_by_group.append(todo)
    total = sum(len(t) for t in todo_by_group)
    result.skipped_runs = grid.n_runs - total
    progress.log(f"{spec.name}: {len(grid.cells)} cell(s) x {grid.replicates} replicates = {grid.n_runs} runs "
                 f"in {len(grid.groups)} program(s) on {mesh.devices.size} {jax.default_backend()} device(s)"
                 + (f"; {result.skipped_runs} already done in {out}" if result.skipped_runs else ""))
    for note in grid.notes:
        progress.log(f"  note: {note}")
    ids = {c.cell_id for c in grid.cells}
    beyond = sum(1 for cell_id, rep in done if cell_id in ids and rep >= grid.replicates)
    if beyond:  # an earlier run with more --seeds: its extra runs stay, unread
        progress.log(f"  note: {out} holds {beyond} more runs of these cells (replicates {grid.replicates} and up, "
                     f"from a run with more --seeds); these tables read {grid.replicates} a cell, and those runs "
                     "stay on disk for a run that asks for them")
    if store.extends:  # counted from the runs on disk: earlier sessions may have run other cells
        on_disk = {cell_id for cell_id, _ in done}
        shared, left = len(ids & on_disk), len(on_disk - ids)
        progress.log(f"  note: {out} was made with other cells; {shared} of this grid's {len(ids)} cells "
                     f"{'has' if shared == 1 else 'have'} runs "
                     f"there, which they keep, {len(ids) - shared} {'is' if len(ids) - shared == 1 else 'are'} new"
                     + (f", and runs of {left} other cells stay on disk, out of these tables" if left else ""))
        made_as = store.old_record.get("name")
        if made_as and made_as != spec.name:  # another experiment's cells, reused where they are the same
            progress.log(f"  note: {out} holds the results of experiment '{made_as}'; its tables and figures "
                         f"will be this one's, '{spec.name}'")
    if result.skipped_runs:
        made_by = store.earlier_commits() - {environment["git_commit"]}
        if made_by:
            progress.log(f"  note: runs in {out} were made by commit(s) {', '.join(sorted(made_by))}; this is "
                         f"{environment['git_commit']}: the folder will mix them (--fresh to start again)")
    started = time.time()
    if total and jax.process_index() == 0:
        store.drop_tables()
    try:
        with CTRL_C, progress.bar(total) as bar:
            for group, todo, pieces in zip(grid.groups, todo_by_group, segments):
                if todo:
                    run_group(grid, group, todo, pieces, mesh, store, opts, spec.min_chunk_cpu, bar, progress.log,
                              result)
            CTRL_C.check()
    except KeyboardInterrupt:  # Ctrl-C: what is safe in the folder, for the message
        partial = any(store.partial_dir.glob("*.npz")) if store.partial_dir.exists() else False
        saved = len(store.done_runs() & grid_runs(grid))  # not the folder's other runs
        if (saved > result.skipped_runs or partial) and jax.process_index() == 0:
            # this session's record, which the session that finishes the folder keeps under "earlier"
            store.write_meta(session_meta(spec, grid, environment, result, started, interrupted=True))
        raise Interrupted(out, saved, grid.n_runs, partial) from None
    if jax.process_index() == 0:
        try:
            store.write_meta(session_meta(spec, grid, environment, result, started))
            reduce.write_summary(out)
        except KeyboardInterrupt:  # every run is saved: only the tables are missing
            raise Interrupted(out, grid.n_runs, grid.n_runs, False) from None
    return result


def results_dir(spec: ExperimentSpec, opts: RunOptions) -> Path:
    """The folder a run of ``spec`` writes: ``opts.out``, else ``results/NAME``."""
    return Path(opts.out) if opts.out is not None else Path("results") / spec.name


def grid_runs(grid: Grid) -> set[tuple[int, int]]:
    """Every run of ``grid`` as ``(cell_id, replicate)``, as a folder's done runs are keyed."""
    return {(c.cell_id, r) for c in grid.cells for r in range(grid.replicates)}


def saved_runs(spec: ExperimentSpec, out: Path) -> tuple[int, int]:
    """How many runs of ``spec``'s grid ``out`` holds (0 where there is no such folder), and
    how many the grid has: what a Ctrl-C outside the runs leaves, for its message."""
    from hrljax.experiment.results import SPEC, load_done

    grid = resolve(spec)
    if not (Path(out) / SPEC).exists():
        return 0, grid.n_runs
    done = load_done(out)
    return len(set(zip(done["cell_id"].astype(int), done["replicate"].astype(int))) & grid_runs(grid)), grid.n_runs


def session_meta(spec: ExperimentSpec, grid: Grid, environment: dict, result: RunResult, started: float,
                 interrupted: bool = False) -> dict[str, Any]:
    """``meta.json``'s record of one session: the code and machine, what was run, its timings."""
    stamp = time.strftime("%Y-%m-%dT%H:%M:%S%z")
    meta = dict(environment, **({"interrupted": stamp} if interrupted else {"finished": stamp}))
    meta.update({
        "experiment": spec.name, "source": spec.source, "source_sha256": spec.source_sha256,
        "overrides": spec.overrides, "seed": spec.seed, "replicates": spec.replicates,
        "cells": len(grid.cells), "runs": grid.n_runs, "command": command_line(sys.argv),
        "wall_s": time.time() - started, "groups": [t.record() for t in result.timings],
        "skipped_runs": result.skipped_runs, "nonfinite_runs": result.nonfinite_runs,
    })
    return meta


def command_line(argv: list[str]) -> str:
    """The command that made a folder, as one can paste it back: ``hrljax run ...`` for the CLI
    however it was started (``python -m hrljax.cli`` gives the path of cli.py), each argument
    quoted for a shell (``--set 'learner.alpha=[0.1, 0.2]'``)."""
    import shlex

    name = Path(argv[0]).name if argv else ""
    if name in ("hrljax", "cli.py", "__main__.py"):
        return shlex.join(["hrljax", *argv[1:]])
    return shlex.join(argv)


def check_reporting(spec: ExperimentSpec, grid: Grid) -> None:
    """Before anything compiles: every name the tables and figures use exists, and every
    figure can be drawn from this grid (a :class:`SpecError` naming what is wrong)."""
    from hrljax.experiment import reduce

    try:
        reduce.validate_reporting([m["name"] for m in metric_records(grid)], spec.table, spec.claims, spec.compares,
                                  spec.figures)
    except SpecError as exc:  # a component --set swapped for one without the metrics the file reports
        swapped = sorted(p for p in spec.set_paths if p.endswith(".name"))
        if not swapped:
            raise
        raise SpecError(f"{exc}. The experiment file's reporting ([table], [[paper]], [[compare]], [[figure]]) "
                        f"names metrics of its own components; --set {swapped[0]} chose one without them") from None
    # the columns and values the selections name (a typo there was found only once every run was done)
    selections = [(claim.where, f"paper '{claim.claim}'") for claim in spec.claims]
    selections += [(side, f"compare '{comp.label}', {ab}") for comp in spec.compares
                   for ab, side in (("a", comp.a), ("b", comp.b))]
    selections += [(fig.where, f"figure '{fig.name}'") for fig in spec.figures if fig.where]
    for where, what in selections:
        grid.select(where, what)
        check_where_values(spec, grid, where, what)
    for fig in spec.figures:
        if fig.kind in RUN_FIGURES:
            from hrljax.experiment.policy import check_run_figure

            check_run_figure(grid, fig)
        check_heatmap_axes([c.settings for c in grid.cells], fig)


def check_where_values(spec: ExperimentSpec, grid: Grid, where: dict[str, Any], what: str) -> None:
    """A selection's value that no run of this experiment could take: a condition the file does
    not define, or a value outside a grid axis that no ``--set`` changed. (An axis narrowed
    with ``--set`` may leave a claim no cell; the tables then leave it out, saying so.)"""
    for col, want in where.items():  # (a list is refused by grid.select, which the caller runs first)
        for a in grid.axes:
            if a.column != col or a.path in spec.set_paths or f"{a.kind}.{a.key}" in spec.set_paths:
                continue
            if not any(v == want for v in a.values):
                hint = did_you_mean(want, [str(v) for v in a.values]) if isinstance(want, str) else ""
                raise SpecError(f"{what}: {col} = {json.dumps(want, default=str)} is none of the values this "
                                f"experiment runs, {json.dumps(list(a.values), default=str)}{hint}")


def agent_steps(trial, metrics: dict[str, Any]) -> float:
    """The agent steps the runs of ``metrics`` took (their ``steps`` metric; a row of a trial
    that stores blocks of episodes holds the mean over its episodes); 0 without one."""
    if "steps" not in metrics:
        return 0.0
    total = trial.episodes_per_row * float(np.sum(np.asarray(metrics["steps"]), dtype=np.float64))
    return float(round(total))  # a count: a block's float32 mean times its size is off by rounding


def bench_program(spec: ExperimentSpec, runs: int, repeats: int = 1) -> dict[str, Any]:
    """Time one program of ``spec`` at ``runs`` runs (no results written): for benchmarks."""
    enable_compilation_cache()
    grid = resolve(spec)
    group = grid.groups[0]
    mesh = device_mesh()
    program = Program(group.trial(), mesh)
    todo = [(i % len(group.cells), i // len(group.cells)) for i in range(runs)]
    inputs = Inputs(grid, group, todo)
    size = batch_of(runs, program.n_dev)  # the runner's padding: what a chunk of ``runs`` computes
    t0 = time.perf_counter()
    program.compiled = program.compile(inputs.chunk(0, size))
    compile_s = time.perf_counter() - t0
    host = inputs.chunk(0, size)
    times = []
    for _ in range(repeats):
        dev_inputs = program.to_device(host)
        jax.block_until_ready(dev_inputs)
        t0 = time.perf_counter()
        out = program.compiled(*dev_inputs)
        jax.block_until_ready(out)
        times.append(time.perf_counter() - t0)
    trial = group.classes["trial"].build(group.static["trial"])  # every repeat takes the same steps
    steps = agent_steps(trial, {"steps": out["steps"][:runs]} if "steps" in out else {})
    # batch: the runs the program computed, padding included (batch_of); agent_steps are of
    # the ``runs`` asked for alone
    return {"runs": runs, "batch": size, "compile_s": compile_s, "run_s": min(times), "run_s_all": times,
            "agent_steps": steps, "memory_bytes": compiled_bytes(program.compiled)}
