"""``hrljax``: list, show, run, tabulate and benchmark experiments.

    hrljax list                                  experiments shipped in experiments/
    hrljax show q_lambda_bag_shake               its settings, grid and the paper's numbers
    hrljax run q_lambda_bag_shake                run it (CPU: minutes), print the table
    hrljax run q_lambda_bag_shake --seeds 4096 --set learner.alpha=[0.02,0.05,0.1] --out results/qlam
    hrljax table results/qlam                    the table again, from disk
    hrljax table results/qlam --last 50          ... its 'last' columns over the last 50 episodes (printed only;
                                                 --write rewrites the folder's tables with them)
    hrljax bench q_lambda_bag_shake --runs 1,1000,10000

Bad input (an unknown setting, a value out of range, a bad flag) prints one message
naming the setting and what is allowed, and exits with status 2.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import sys
from pathlib import Path

from hrljax.core.errors import HrljaxError, SpecError


class _Parser(argparse.ArgumentParser):
    """argparse's, whose errors ("--seeds: invalid int value: 'x'") are one line, as every
    other bad input's, not its usage block: 'hrljax COMMAND --help' shows that."""

    def parse_known_args(self, args=None, namespace=None):
        self._args = list(sys.argv[1:] if args is None else args)  # for error()'s hint
        return super().parse_known_args(args, namespace)

    def error(self, message):
        flag = message.partition("argument ")[2].partition(":")[0]
        args = getattr(self, "_args", [])
        given = args[args.index(flag) + 1] if flag in args[:-1] else ""
        if message.endswith("expected one argument") and given.startswith("-") \
                and given.partition("=")[0] not in self._option_string_actions:  # '--max-memory -1GB' reads as a flag
            message += f" ('{given}' reads as a flag: write {flag}={given})"
        self.exit(2, f"error: {message} (see '{self.prog} --help')\n")


def _parser() -> argparse.ArgumentParser:
    first, examples, rest = __doc__.split("\n\n", 2)  # the module docstring: its examples are --help's
    p = _Parser(prog="hrljax", description=first.replace("``hrljax``: ", "").capitalize(),
                epilog=f"examples:\n{examples}\n\n{rest.strip()}", formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    sub.add_parser("list", help="list the experiments shipped in experiments/")

    s = sub.add_parser("show", help="show an experiment's settings, grid and paper numbers")
    s.add_argument("experiment", help="experiment name or path to a .toml file")
    s.add_argument("--set", action="append", default=[], metavar="SECTION.SETTING=VALUE",
                   help="show the experiment as 'run --set' would change it")
    s.add_argument("--seeds", type=int, default=None, metavar="N", help="replicates per grid cell, as 'run --seeds'")
    s.add_argument("--seed", type=int, default=None, metavar="S", help="experiment seed, as 'run --seed'")

    r = sub.add_parser("run", help="run an experiment and print its convergence table")
    r.add_argument("experiment", help="experiment name (see 'hrljax list') or path to a .toml file")
    r.add_argument("--seeds", type=int, default=None, metavar="N", help="replicates per grid cell")
    r.add_argument("--seed", type=int, default=None, metavar="S", help="experiment seed")
    r.add_argument("--set", action="append", default=[], metavar="SECTION.SETTING=VALUE",
                   help="override a setting; a list value (e.g. [0.1,0.2]) makes it a grid axis; "
                        "condition=NAME (or a list of names) runs only those [[condition]] entries")
    r.add_argument("--out", type=Path, default=None, metavar="DIR", help="results folder (default results/<name>)")
    r.add_argument("--chunk-size", type=int, default=None, metavar="N", help="runs per compiled call")
    r.add_argument("--max-memory", default=None, metavar="SIZE", help="memory budget per device, e.g. 8GB")
    r.add_argument("--checkpoint-every", type=int, default=None, metavar="EPISODES",
                   help="save runs in progress every EPISODES episodes (0: never; default: the experiment's "
                        "checkpoint_every)")
    r.add_argument("--fresh", action="store_true", help="replace results already in --out")
    r.add_argument("--quiet", action="store_true", help="no progress output")
    r.add_argument("--distributed", action="store_true",
                   help="call jax.distributed.initialize() first (one process per host)")

    t = sub.add_parser("table", help="print (and rewrite) the tables of a results folder")
    t.add_argument("results", type=Path, help="a results folder written by 'hrljax run'")
    t.add_argument("--last", type=int, default=None, metavar="N",
                   help="read the 'last' columns (and paper numbers over them) over each run's last N "
                        "episodes or blocks instead of the experiment's table.last; only printed, the "
                        "folder's tables are left as they are unless --write")
    t.add_argument("--write", action="store_true",
                   help="with --last: also rewrite the folder's tables and figures with that window")

    b = sub.add_parser("bench", help="agent-steps per second against a plain NumPy loop")
    b.add_argument("experiment", help="experiment name or .toml path (its first program is timed)")
    b.add_argument("--runs", default="1,1000", help="comma-separated run counts, e.g. 1,1000,10000")
    b.add_argument("--numpy-runs", type=int, default=2, help="runs of the NumPy baseline (it is slow; 0: none)")
    b.add_argument("--episodes", type=int, default=None, help="override trial.episodes for the timing")
    b.add_argument("--set", action="append", default=[], metavar="SECTION.SETTING=VALUE",
                   help="override a setting of the benchmarked program, as for 'run'")
    b.add_argument("--out", type=Path, default=None, metavar="FILE", help="append the result as JSON lines")
    return p


def _console():
    from rich.console import Console

    # a log file or pipe gets 120 columns, not rich's 80, which cut the bar's "1024/1024 runs" to "1024/1…"
    return Console(stderr=True, width=None if sys.stderr.isatty() else 120)


def cmd_list(args) -> int:
    from hrljax.experiment.spec import available_experiments, load_spec

    found = available_experiments()
    if not found:
        print("no experiments found (looked in ./experiments and the package's experiments/)")
        return 0
    width = max(len(n) for n in found)
    for name, path in found.items():
        try:
            spec = load_spec(path)
            print(f"{name:<{width}}  {spec.title}")
        except HrljaxError as exc:
            print(f"{name:<{width}}  (invalid: {exc})")
    return 0


def cmd_show(args) -> int:
    from hrljax.core import registry
    from hrljax.experiment.grid import resolve
    from hrljax.experiment.runner import check_reporting, checkpoint_segments
    from hrljax.experiment.spec import COMPONENT_KINDS, load_spec

    if args.seeds is not None and args.seeds < 1:
        raise SpecError(f"--seeds {args.seeds}: must be at least 1")
    spec = load_spec(args.experiment, overrides=args.set, replicates=args.seeds, seed=args.seed)
    grid = resolve(spec)
    check_reporting(spec, grid)  # what run would refuse before compiling
    saved_every = sorted({p[2] for g in grid.groups if (p := checkpoint_segments(g, spec.checkpoint_every))})
    print(f"{spec.name}: {spec.title}")
    if spec.paper:
        print(f"paper: {spec.paper}")
    if spec.description:
        print(spec.description.strip())
    print(f"\n{len(grid.cells)} cell{'s' if len(grid.cells) != 1 else ''} x {spec.replicates} replicates = "
          f"{grid.n_runs} runs, "
          f"{len(grid.groups)} compiled program(s), seed {spec.seed}")
    for a in grid.axes:
        column = f" (column '{a.column}' of the tables)" if a.column != a.path else ""
        print(f"  axis {a.path}{column}: {json.dumps(list(a.values), default=str)}")
    for cond in spec.conditions:
        sets = [f"{kind}.{k} = {json.dumps(v, default=str)}" for kind in COMPONENT_KINDS
                for k, v in cond.get(kind, {}).items()]
        print(f"    condition '{cond['name']}': {', '.join(sets) or 'the sections as they are'}")
    if spec.pair_over:
        print(f"  paired over {', '.join(spec.pair_over)}: cells differing only there share their runs' random numbers")
    for g in grid.groups:
        print(f"  program {g.index + 1}: {grid.program_label(g)} ({len(g.cells)} cells)")
    for note in grid.notes:
        print(f"  note: {note}")
    if saved_every:
        print(f"  runs in progress saved every {' or '.join(map(str, saved_every))} episodes "
              f"(experiment.checkpoint_every = {spec.checkpoint_every})")
    for kind in ("env", "learner", "advisor", "trial"):
        names = sorted({c.settings.get(f"{kind}.name") for c in grid.cells} - {None})
        for name in names:
            cls = registry.lookup(kind, name)
            cells = [c for c in grid.cells if c.settings.get(f"{kind}.name") == name]
            print(f"\n[{kind}] {name}: {cls.summary}")
            for s in cls.schema:
                val = cells[0].settings[f"{kind}.{s.name}"]
                axis = next((a for a in grid.axes if a.kind == kind and a.key == s.name), None)
                swept = axis is not None
                tag = "static " if s.static else ""
                shown = json.dumps(list(axis.values) if swept else val, default=str)  # an axis: all its values
                owned = "" if swept else _by_condition(cells, f"{kind}.{s.name}")
                print(f"  {s.name:<20} = {shown:<12} {'(grid axis) ' if swept else ''}{owned}{tag}{s.allowed()}"
                      f"{'; ' + s.unit if s.unit else ''}. {s.doc}" + (f" [{s.source}]" if s.source else ""))
    show_reporting(spec, grid)
    return 0


def _by_condition(cells, key: str) -> str:
    """"(by condition: 'attentive', 'noisy' 0.9; 'lazy' 0.3) " where [[condition]] entries give a
    setting different values in these cells, else ''."""
    by_value: dict[str, list[str]] = {}
    for c in cells:
        named = by_value.setdefault(json.dumps(c.settings[key], default=str), [])
        if c.label.get("condition") not in named:
            named.append(c.label.get("condition"))
    if len(by_value) < 2:
        return ""
    said = "; ".join(", ".join(f"'{n}'" for n in names) + f" {value}" for value, names in by_value.items())
    return f"(by condition: {said}) "


def show_reporting(spec, grid) -> None:
    """What the run's tables and figures will hold: the table's metrics and window, the paper's
    numbers, the comparisons and the figures, each selection with the cells it takes here (a
    grid narrowed with --set may leave one none: the run then leaves it out and says so)."""
    def where(sel, what) -> str:
        if not sel:
            return "all cells"
        n = len(grid.select(sel, what))
        said = ", ".join(f"{k} = {json.dumps(v, default=str)}" for k, v in sel.items())
        return f"{said}: {n} cell{'s' if n != 1 else ''}" + (" (none here: left out)" if not n else "")

    from hrljax.core import registry

    t = spec.table
    row = registry.lookup("trial", grid.cells[0].settings["trial.name"]).row if grid.cells else "episode"
    block = int(grid.cells[0].settings.get("trial.block", 1) or 1) if grid.cells else 1
    unit, rest = (row, "") if block == 1 else ("block", f" of {block} {row}s")  # a row of runs.parquet (Context.row_label)
    stored, last = f"{unit}{rest}", f"the last {t.last} {unit}{'s' if t.last != 1 else ''}{rest}"
    thresholds = {th.name for th in t.thresholds}

    def read(stat, window) -> str:  # a threshold's episodes are of the whole run: no window
        over = f"all {row}s" if window == "all" else last
        return stat if stat in thresholds else f"{stat} over {over}"

    print(f"\ntables: {', '.join(t.metrics) if t.metrics else 'every metric'}, over all {row}s and {last}"
          + "".join(f"; threshold {th.name}: {th.metric} {th.op.replace('_', ' ')} {th.value:g}" for th in t.thresholds)
          + "".join(f"; ratio {r.name}" for r in t.ratios))
    if spec.claims:
        print("the paper's numbers:")
        for c in spec.claims:
            print(f"  {c.claim}: {c.value:g} ({read(c.stat, c.window)}, {where(c.where, 'paper')})")
    if spec.compares:
        print("comparisons:")
        for c in spec.compares:
            pool = ", pooled" if c.pool else ""
            print(f"  {c.label or 'a vs b'}: {', '.join(read(s, c.window) for s in c.stats)}{pool}; "
                  f"a {where(c.a, 'compare.a')}; "
                  f"b {where(c.b, 'compare.b')}")
    if spec.figures:
        print("figures:")
        for f in spec.figures:
            run = (f"the median run by {read(f.metric, f.window)}" if f.replicate == "median"
                   else f"replicate {f.replicate}")
            what = {"episodes": f"{f.metric} per {stored}",
                    "heatmap": f"{read(f.metric, f.window)}, x {f.x}, y {f.y}" + (f", facet {f.facet}" if f.facet else ""),
                    "policy": f"the greedy policy of {run} after learning, {f.steps} actions",
                    "trajectory": f"the course of {run} while it learns, its first {f.steps} steps"}.get(f.kind, f.kind)
            one_run = f.kind in ("policy", "trajectory") and len(grid.select(f.where, f"figure {f.name}")) > 1
            print(f"  {f.file}: {what}; {where(f.where, f'figure {f.name}')}" + ("; of the first" if one_run else ""))


def cmd_run(args) -> int:
    from hrljax.experiment.results import SPEC, TABLES, figure_files
    from hrljax.experiment.runner import Interrupted, RunOptions, parse_memory, results_dir, run_experiment, saved_runs
    from hrljax.experiment.spec import load_spec

    if args.seeds is not None and args.seeds < 1:
        raise SpecError(f"--seeds {args.seeds}: must be at least 1")
    opts = RunOptions(out=args.out, chunk_size=args.chunk_size,
                      max_memory=parse_memory(args.max_memory) if args.max_memory is not None else None,
                      fresh=args.fresh, progress=not args.quiet, checkpoint_every=args.checkpoint_every)
    spec = load_spec(args.experiment, overrides=args.set, replicates=args.seeds, seed=args.seed)
    if args.distributed:
        import jax

        try:
            jax.distributed.initialize()
        except (ValueError, RuntimeError) as exc:  # no coordinator given or found
            raise SpecError(f"--distributed: JAX could not join the processes ({exc}); run one process per "
                            "host under a cluster manager JAX detects (SLURM, Open MPI, Kubernetes, a TPU pod)")
    console = _console()
    try:
        result = run_experiment(spec, opts, console=console)
    except KeyboardInterrupt as stop:  # Interrupted once the runs have started, with what is saved
        if not isinstance(stop, Interrupted):  # outside the runs: what the folder holds, not "nothing"
            out = results_dir(spec, opts)
            saved, total = saved_runs(spec, out)
            if saved:
                stop = Interrupted(out, saved, total, False)
        held = "nothing was run yet" if not isinstance(stop, Interrupted) else (
            f"{stop.done} of {stop.total} runs are saved in {stop.out}"
            + (", and the runs in progress at their last checkpoint" if stop.partial else ""))
        tables = f" ('hrljax table {stop.out}' writes the tables of those)" if isinstance(stop, Interrupted) and stop.done else ""
        again = ("rerun the same command to start it" if not isinstance(stop, Interrupted) else
                 "rerun the same command without --fresh (which would delete them) to compute only the rest"
                 if args.fresh else "rerun the same command to compute only the rest")
        if isinstance(stop, Interrupted) and stop.done == stop.total:  # stopped while writing the tables
            held, again, tables = (f"all {stop.total} runs are saved in {stop.out}, its tables and figures are "
                                   f"not all written", f"'hrljax table {stop.out}' writes them", "")
        print(f"\ninterrupted: {held}; {again}{tables}", file=sys.stderr)
        return 130
    text = (result.out / "summary.md").read_text()
    print(text)
    if result.nonfinite_runs:
        print(f"warning: {result.nonfinite_runs} run(s) produced NaN/inf; see {result.out / 'problems.csv'}",
              file=sys.stderr)
    record = json.loads((result.out / SPEC).read_text())
    figures = [name for name in figure_files(record) if (result.out / name).exists()]
    tables = [name for name in TABLES if (result.out / name).exists()]
    print(f"results in {result.out}/ (runs.parquet, {', '.join(tables)}, meta.json, spec.json; figures: "
          f"{', '.join(figures) or 'none'})", file=sys.stderr)
    return 0


def cmd_table(args) -> int:
    from hrljax.experiment.reduce import write_summary

    if args.write and args.last is None:
        raise SpecError("--write: only with --last N (plain 'hrljax table DIR' always rewrites the tables)")
    print(write_summary(args.results, last=args.last, write=args.last is None or args.write))
    return 0


def cmd_bench(args) -> int:
    from hrljax.bench import run_bench

    runs = []
    for part in args.runs.split(","):
        try:
            runs.append(int(float(part)))
        except (ValueError, OverflowError):  # "x", "inf", "1e400"
            raise SpecError(f"--runs {args.runs!r}: expected comma-separated numbers, e.g. 1,1000") from None
    if any(r < 1 for r in runs):
        raise SpecError(f"--runs {args.runs!r}: every count must be >= 1")
    if args.numpy_runs < 0:
        raise SpecError(f"--numpy-runs {args.numpy_runs}: must be 0 (no NumPy baseline) or more")
    run_bench(args.experiment, runs, numpy_runs=args.numpy_runs, episodes=args.episodes,
              overrides=args.set, out=args.out)
    return 0


COMMANDS = {"list": cmd_list, "show": cmd_show, "run": cmd_run, "table": cmd_table, "bench": cmd_bench}


class _ReaderMayGo:
    """A stream whose reader may go away (`hrljax run X 2>&1 | head`, a closed terminal or
    `tee`): from then on what is written is dropped, so that long work goes on and saves its
    results instead of stopping at the next line of progress."""

    def __init__(self, stream):
        self._stream, self.gone = stream, False

    def write(self, text: str) -> int:
        if not self.gone:
            try:
                return self._stream.write(text)
            except BrokenPipeError:
                self._go()
        return len(text)

    def flush(self) -> None:
        if not self.gone:
            try:
                self._stream.flush()
            except BrokenPipeError:
                self._go()

    def _go(self) -> None:
        self.gone = True
        try:  # the interpreter's own flush at exit then finds somewhere to write
            os.dup2(os.open(os.devnull, os.O_WRONLY), self._stream.fileno())
        except (OSError, ValueError):
            pass

    def __getattr__(self, name):  # isatty, fileno, encoding: the stream's own
        return getattr(self._stream, name)


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "2")
    streams = sys.stdout, sys.stderr
    ctrl_c = contextlib.nullcontext()
    if args.command == "run":  # long work that writes a folder: finish it if the reader goes
        sys.stdout, sys.stderr = _ReaderMayGo(sys.stdout), _ReaderMayGo(sys.stderr)
        from hrljax.core.ctrl_c import CTRL_C as ctrl_c  # held before JAX is imported: no Ctrl-C is lost
    try:
        with ctrl_c:
            code = COMMANDS[args.command](args)
        sys.stdout.flush()  # a closed pipe shows here, inside the handler below, not at exit
        return code
    except HrljaxError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # before the run began (loading, importing JAX); once it runs, cmd_run says what is saved
        print("\ninterrupted: nothing was run", file=sys.stderr)
        return 130
    except BrokenPipeError:  # `hrljax list | head`: the reader has gone; say nothing more
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    finally:
        sys.stdout, sys.stderr = streams


if __name__ == "__main__":
    sys.exit(main())
