"""Experiment files: loading, ``--set`` overrides and validation.

An experiment is a TOML file in ``experiments/`` (see ``experiments/q_lambda_bag_shake.toml``)::

    [experiment]                 # name, title, paper, seed, replicates, pair_over
    [env]        name = "..."    # the components and their settings
    [learner]    name = "..."
    [learner.cq_lambda]          # settings that apply only when that learner is chosen
    [advisor]    name = "..."    # optional
    [trial]      name = "..."
    [table]                      # what the convergence table shows
    [[table.threshold]]          # "episodes to a threshold" columns
    [[table.ratio]]              # per-run ratios of summed metrics (e.g. share of Y moves)
    [[paper]]                    # the paper's numbers, shown beside ours
    [[compare]]                  # significance tests between named cells
    [[figure]]                   # extra per-episode figures (smoothing, shading, bands)
    [[condition]]                # named bundles of settings: one grid axis, column "condition"

Any setting may be a list: the cartesian product of all lists is the grid. A component's
``name`` may be a list too (e.g. two learners on the same seeds). Everything is checked
here, before anything compiles, and every problem is a :class:`SpecError` whose message
names the setting and what is allowed.
"""

from __future__ import annotations

import copy
import hashlib
import json
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hrljax.core import registry
from hrljax.core.errors import SpecError, did_you_mean
from hrljax.core.settings import Setting, experiment_dirs

COMPONENT_KINDS = ("env", "learner", "advisor", "trial")
# Runs a cell, at most: the engine plans every run of a grid in host memory (a list of its runs,
# their keys and inputs), which at 4e9 ran out of it (MemoryError); papers run tens, sweeps thousands
MAX_REPLICATES = 10**7
SECTIONS = ("experiment", *COMPONENT_KINDS, "table", "paper", "compare", "figure", "condition")
EXPERIMENT_KEYS = {
    "name": "experiment name (defaults to the file name)",
    "title": "one line saying what the experiment reproduces",
    "paper": "the paper it comes from",
    "description": "longer text shown by 'hrljax show'",
    "seed": "experiment seed (an integer >= 0)",
    "replicates": "runs per grid cell (an integer >= 1)",
    "replicates_cpu": "runs per grid cell when the default device is a CPU (else 'replicates')",
    "min_chunk_cpu": "at least this many runs per compiled call on a CPU instead of 64: for experiments of "
                     "few long runs, so that progress shows and an interruption loses little",
    "checkpoint_every": "save runs in progress every this many episodes, so that an interrupted run resumes "
                        "from its last checkpoint (episodic trials; the numbers do not change; 0: never)",
    "pair_over": "settings (or sections) left out of the run keys, so cells that differ only "
                 "in them see the same random numbers (a paired comparison)",
    "interpretation": "readings of the paper chosen where it is ambiguous",
}
WINDOWS = ("all", "last")
FIGURE_KINDS = ("episodes", "heatmap", "policy", "trajectory")
RUN_FIGURES = ("policy", "trajectory")  # figures that rerun one run instead of reading runs.parquet
THRESHOLD_OPS = ("above", "at_least", "below", "at_most")


@dataclass
class Threshold:
    name: str
    metric: str
    op: str
    value: float
    doc: str = ""


@dataclass
class Ratio:
    name: str
    num: list[str]
    den: list[str]
    doc: str = ""


@dataclass
class Claim:
    """A number from the paper and where ours is read from."""

    claim: str
    value: float
    stat: str  # a metric name, a threshold name or a ratio name
    window: str  # "all" | "last" (ignored for thresholds)
    where: dict[str, Any]
    source: str = ""


@dataclass
class Compare:
    """Significance tests between the cells matching ``a`` and those matching ``b``."""

    a: dict[str, Any]
    b: dict[str, Any]
    stats: list[str]
    window: str
    paper: dict[str, dict[str, float]] = field(default_factory=dict)
    label: str = ""
    pool: bool = False  # one test over all runs of the a-cells against all of the b-cells


@dataclass
class Figure:
    """An extra figure of an experiment.

    ``kind = "episodes"``: ``metric`` per episode for each cell (mean and a band),
    optionally smoothed, with the share of runs in which ``shade`` is non-zero drawn as
    bars behind it. ``kind = "heatmap"``: the mean over runs of ``metric`` (a metric,
    ratio or threshold; over ``window``) on a grid of two columns ``x`` and ``y``, one
    panel per value of ``facet``, for the cells selected by ``where``. ``kind = "policy"``:
    the greedy policy of one run (``where``, ``replicate``) after learning, ``steps``
    actions. ``kind = "trajectory"``: that run's own course while it learns, its first
    ``steps`` steps, drawn by the environment (:mod:`hrljax.experiment.policy`).
    """

    name: str
    metric: str
    title: str = ""
    kind: str = "episodes"
    smoothing: float | None = None
    band: str = "ci"  # "ci": 95 % confidence band of the mean; "sd": +-1 standard deviation
    shade: str | None = None
    where: dict[str, Any] = field(default_factory=dict)
    ylabel: str = ""
    xlabel: str = ""  # "": what a row is (Context.row_label: "episode", "lap", "block of 100 episodes")
    x: str = ""
    y: str = ""
    facet: str = ""
    window: str = "all"
    replicate: int | str = 0  # a replicate number, or "median" (the run nearest the cell's median metric)
    steps: int = 12

    @property
    def file(self) -> str:
        """The PNG it is written to in the results folder."""
        return f"{self.name}.png"


@dataclass
class TableSpec:
    metrics: list[str] | None
    last: int
    thresholds: list[Threshold]
    ratios: list[Ratio]


@dataclass
class ExperimentSpec:
    """One experiment as :func:`load_spec` read it (its file with the overrides applied):
    the components' settings, grid and conditions, and its reporting ([table], [[paper]],
    [[compare]], [[figure]]). Settings are checked against the components' schemas only
    when it is resolved into a grid (:func:`hrljax.experiment.grid.resolve`)."""

    name: str
    title: str
    paper: str
    description: str
    interpretation: str
    seed: int
    replicates: int
    pair_over: list[str]
    components: dict[str, dict[str, Any]]  # kind -> raw section (validated later in grid)
    table: TableSpec
    claims: list[Claim]
    compares: list[Compare]
    source: str  # file path or "<python>"
    source_sha256: str
    overrides: list[str] = field(default_factory=list)
    raw: dict[str, Any] = field(default_factory=dict)  # the table/paper/compare/figure sections as given
    figures: list[Figure] = field(default_factory=list)
    conditions: list[dict[str, Any]] = field(default_factory=list)  # {"name": ..., kind: {key: value}}
    min_chunk_cpu: int | None = None
    checkpoint_every: int | None = None

    @property
    def set_paths(self) -> set[str]:
        """The dotted settings that ``--set`` gave (``"learner.alpha"``)."""
        return {o.split("=", 1)[0].strip() for o in self.overrides}


# -- finding experiment files ---------------------------------------------------------

def available_experiments() -> dict[str, Path]:
    found: dict[str, Path] = {}
    for d in experiment_dirs():
        for p in sorted(d.glob("*.toml")):
            found.setdefault(p.stem, p)
    return found


def find_experiment(name_or_path: str) -> Path:
    p = Path(name_or_path)
    if p.suffix == ".toml" or p.exists():
        if p.is_dir():
            raise SpecError(f"{name_or_path} is a folder: give an experiment's .toml file in it, or a name "
                            "from 'hrljax list'")
        if not p.is_file():
            raise SpecError(f"experiment file {name_or_path} does not exist")
        return p
    found = available_experiments()
    if name_or_path not in found:
        known = ", ".join(found) or "none"
        raise SpecError(
            f"no experiment named '{name_or_path}'{did_you_mean(name_or_path, found)}; "
            f"known experiments: {known} (or give a path to a .toml file)"
        )
    return found[name_or_path]


# -- overrides ------------------------------------------------------------------------

def parse_value(text: str, path: str = "") -> Any:
    """A ``--set`` value: TOML syntax (``0.1``, ``[1, 2]``, ``true``, ``"x"``), else a bare string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        if any(c in text for c in "[]{}=\"'"):
            where = f"--set {path}: " if path else ""
            raise SpecError(f"{where}cannot read the value {text!r}: write it in TOML syntax, e.g. [0.1, 0.2], "
                            "with strings quoted inside a list: '[\"a\", \"b\"]'")
        return text


def apply_override(raw: dict, item: str) -> str:
    """Apply one ``section.key=value`` (or ``section.component.key=value``, the value in TOML)
    to ``raw``; returns the dotted path it set."""
    if not isinstance(item, str):
        raise SpecError(f"override {item!r}: expected a string SECTION.SETTING=VALUE, e.g. 'learner.alpha=0.1' "
                        "(or pass overrides as a dict, {'learner.alpha': 0.1})")
    if "=" not in item:
        raise SpecError(f"--set {item!r}: expected SECTION.SETTING=VALUE, e.g. learner.alpha=0.1")
    path, text = item.split("=", 1)
    if path.strip() == "condition" and text.strip() and text.strip()[0] not in "[\"'":
        return set_override(raw, path, text.strip())  # a bare name, which may hold '=' ("suggestions p=0.2")
    return set_override(raw, path, parse_value(text.strip(), path.strip()))


def set_override(raw: dict, path: str, value: Any) -> str:
    """Set the setting at dotted ``path`` (``section.key`` or ``section.component.key``) of
    ``raw`` to ``value`` (a list: a grid axis); returns the path."""
    if not isinstance(path, str):
        raise SpecError(f"override {path!r}: a setting is named by a string, e.g. 'learner.alpha'")
    if path.strip() == "condition":
        return _keep_conditions(raw, value)
    parts = path.strip().split(".")
    if parts[0] == "condition" or (len(parts) == 1 and did_you_mean(parts[0], ["condition"])):
        raise SpecError(f"--set {path}: an experiment's [[condition]] entries are chosen by name, "
                        "--set condition=NAME or --set 'condition=[\"A\", \"B\"]'; what each sets is the file's")
    if len(parts) not in (2, 3) or not all(parts):
        raise SpecError(f"--set {path!r}: expected SECTION.SETTING=VALUE or SECTION.COMPONENT.SETTING=VALUE, e.g. learner.alpha=0.1")
    section = parts[0]
    settable = ("experiment", *COMPONENT_KINDS)
    if section in SECTIONS and section not in settable:
        hint = "; to read another window of a results folder: hrljax table DIR --last N" if section == "table" else ""
        raise SpecError(f"--set {path}: [{section}] is part of the experiment file's reporting, not settable "
                        f"with --set (settable sections: {', '.join(settable)}){hint}")
    if section not in settable:
        raise SpecError(f"--set {path}: unknown section '{section}'{did_you_mean(section, settable)}; "
                        f"settable sections: {', '.join(settable)}")
    node = raw.setdefault(section, {})
    for part in parts[1:-1]:
        node = node.setdefault(part, {})
        if not isinstance(node, dict):
            raise SpecError(f"--set {path}: {part} is a setting, not a component table")
    node[parts[-1]] = value
    return ".".join(parts)


def _keep_conditions(raw: dict, value: Any) -> str:
    """``--set condition=NAME`` or ``--set 'condition=["A", "B"]'``: run only those of the
    file's ``[[condition]]`` entries (in the file's order; their runs keep their keys, so a
    folder of all of them is reused)."""
    conds = raw.get("condition")
    if not isinstance(conds, list) or not conds:
        raise SpecError("--set condition: this experiment has no [[condition]] entries to choose from")
    names = [str(c.get("name")) for c in conds if isinstance(c, dict)]  # _conditions checks them later
    listed = ", ".join(names)
    keep = [value] if isinstance(value, str) else value
    if not isinstance(keep, list) or not keep or not all(isinstance(k, str) for k in keep):
        raise SpecError(f"--set condition={value!r}: give a condition's name or a list of them, e.g. "
                        f"condition={names[0]} or 'condition=[\"{names[0]}\"]'; its conditions: {listed}")
    twice = [k for k in dict.fromkeys(keep) if keep.count(k) > 1]
    if twice:  # as a grid axis listing a value twice is refused
        raise SpecError(f"--set condition lists {twice[0]!r} twice: give each condition once")
    for k in keep:
        if k not in names:
            raise SpecError(f"--set condition: no condition is named {k!r}{did_you_mean(k, names)}; "
                            f"its conditions: {listed}")
    raw["condition"] = [c for c in conds if isinstance(c, dict) and c.get("name") in keep]
    return "condition"


# -- loading ----------------------------------------------------------------------------

def load_spec(name_or_path: str | Path | dict, overrides: list[str] | tuple | dict = (),
              replicates: int | None = None, seed: int | None = None) -> ExperimentSpec:
    """Read an experiment (a name, a file, or an already-parsed dict) and validate its shape;
    returns the :class:`ExperimentSpec` that :func:`hrljax.experiment.runner.run_experiment` runs.

    ``overrides`` are the CLI's ``--set`` items, either as strings in TOML
    (``["learner.alpha=[0.1, 0.2]"]``) or as a dict of Python values
    (``{"learner.alpha": [0.1, 0.2], "learner.backup": True}``); a list value is a grid axis.
    ``replicates`` and ``seed`` are the CLI's ``--seeds`` and ``--seed``.
    Component settings are checked against their schemas in :mod:`hrljax.experiment.grid`,
    which needs the registry; everything else is checked here.
    """
    if isinstance(name_or_path, dict):
        raw, source, text = copy.deepcopy(name_or_path), "<python>", repr(name_or_path)
    else:
        path = find_experiment(str(name_or_path))
        text = path.read_text()
        try:
            raw = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise SpecError(f"{path}: not valid TOML: {exc}") from None
        source = str(path)
    if isinstance(overrides, str):
        raise SpecError(f"overrides={overrides!r} is one string; give a list of them, [{overrides!r}], "
                        "or a dict of values, e.g. {'learner.alpha': 0.1}")
    if isinstance(overrides, dict):
        # NumPy's numbers and arrays (a notebook's np.linspace) as the Python values they hold
        overrides = {k: v.tolist() if isinstance(v, (np.ndarray, np.generic)) else v for k, v in overrides.items()}
        set_list = [set_override(raw, path, value) for path, value in overrides.items()]
    else:
        set_list = [apply_override(raw, item) for item in overrides]
    twice = sorted({p for p in set_list if set_list.count(p) > 1})
    if twice:
        raise SpecError(f"--set {twice[0]} is given {set_list.count(twice[0])} times; give it once (a list, "
                        "e.g. [1, 2], makes it a grid axis)")
    set_paths = set(set_list)
    for flag, key, value in (("--seeds", "replicates", replicates), ("--seed", "seed", seed)):
        if value is not None and f"experiment.{key}" in set_paths and raw["experiment"][key] != value:
            raise SpecError(f"{flag} {value} and --set experiment.{key}={raw['experiment'][key]} disagree; "
                            "give one of them")

    unknown = [k for k in raw if k not in SECTIONS]
    if unknown:
        k = unknown[0]
        raise SpecError(f"unknown section [{k}]{did_you_mean(k, SECTIONS)}; sections: {', '.join(SECTIONS)}")
    for kind in ("env", "learner", "trial"):
        if kind not in raw or "name" not in raw[kind]:
            raise SpecError(f"[{kind}] needs a name, e.g. name = \"{registry.names(kind)[0] if registry.names(kind) else '...'}\"")
    if "advisor" in raw and "name" not in raw["advisor"]:
        made_by = sorted(p for p in set_paths if p.startswith("advisor."))
        set_here = f" (--set {made_by[0]} made one)" if made_by else ""
        raise SpecError(f"[advisor] needs a name: this experiment has no advisor{set_here}; choose one with "
                        f"advisor.name, one of {', '.join(registry.names('advisor'))}")

    exp = raw.get("experiment", {})
    for k in exp:
        if k not in EXPERIMENT_KEYS:
            raise SpecError(f"experiment.{k} is not an experiment setting{did_you_mean(k, EXPERIMENT_KEYS)}; "
                            f"allowed: {', '.join(EXPERIMENT_KEYS)}")
    default_name = Path(source).stem if source != "<python>" else "experiment"
    name = _str(exp.get("name", default_name), "experiment.name")
    for key, lo, hi in (("replicates", 1, MAX_REPLICATES), ("replicates_cpu", 1, MAX_REPLICATES), ("seed", 0, 2**31 - 1)):
        if key in exp:  # checked also where --seeds or --seed replaces it: the file stays someone's to run
            _int(exp[key], f"experiment.{key}", lo=lo, hi=hi)
    # experiment.replicates given with --set is meant on every backend
    if (replicates is None and "experiment.replicates" not in set_paths and "replicates_cpu" in exp
            and _default_backend() == "cpu"):
        reps = _int(exp["replicates_cpu"], "experiment.replicates_cpu", lo=1, hi=MAX_REPLICATES)
    else:
        reps = _int(replicates if replicates is not None else exp.get("replicates", 16),
                    "replicates (--seeds)" if replicates is not None else "experiment.replicates", lo=1,
                    hi=MAX_REPLICATES)
    the_seed = _int(seed if seed is not None else exp.get("seed", 0),
                    "--seed" if seed is not None else "experiment.seed", lo=0, hi=2**31 - 1)
    pair_over = exp.get("pair_over", [])
    if isinstance(pair_over, str):
        pair_over = [pair_over]
    if not isinstance(pair_over, list) or not all(isinstance(p, str) for p in pair_over):
        raise SpecError("experiment.pair_over must be a list of setting paths, e.g. [\"learner\"]")
    for p in pair_over:
        if p.split(".")[0] not in COMPONENT_KINDS:
            raise SpecError(f"experiment.pair_over: {p!r} must start with one of {', '.join(COMPONENT_KINDS)}")

    table, claims, compares, figures = parse_reporting(raw)
    return ExperimentSpec(
        name=name,
        title=_str(exp.get("title", ""), "experiment.title"),
        paper=_str(exp.get("paper", ""), "experiment.paper"),
        description=_str(exp.get("description", ""), "experiment.description"),
        interpretation=_str(exp.get("interpretation", ""), "experiment.interpretation"),
        seed=the_seed,
        replicates=reps,
        pair_over=pair_over,
        min_chunk_cpu=_int(exp["min_chunk_cpu"], "experiment.min_chunk_cpu", lo=1) if "min_chunk_cpu" in exp else None,
        checkpoint_every=(_int(exp["checkpoint_every"], "experiment.checkpoint_every", lo=0)  # 0: never, as --checkpoint-every 0
                          if "checkpoint_every" in exp else None),
        components={k: raw[k] for k in COMPONENT_KINDS if k in raw},
        table=table, claims=claims, compares=compares,
        source=source,
        source_sha256=hashlib.sha256(text.encode()).hexdigest(),
        overrides=[f"{k}={json.dumps(v)}" for k, v in overrides.items()] if isinstance(overrides, dict)
        else list(overrides),  # as --set would give them (JSON's scalars and lists are TOML's)
        raw={k: raw[k] for k in ("table", "paper", "compare", "figure") if k in raw},
        figures=figures,
        conditions=_conditions(raw.get("condition", [])),
    )


def _conditions(v) -> list[dict[str, Any]]:
    """``[[condition]]``: each a name and, per component kind, a table of scalar settings."""
    out, names = [], set()
    for i, c in enumerate(_list_of_tables(v, "condition")):
        where = f"condition[{i}]"
        _allowed_keys(c, ("name", *COMPONENT_KINDS), where)
        name = c.get("name")
        if not isinstance(name, str) or not name:
            raise SpecError(f"{where} needs name = \"...\" (its label in the tables)")
        if name in names:
            raise SpecError(f"{where}: two conditions are named {name!r}")
        names.add(name)
        for kind in COMPONENT_KINDS:
            body = c.get(kind, {})
            if not isinstance(body, dict):
                raise SpecError(f"{where}.{kind} must be a table of settings, e.g. {kind} = {{ alpha = 0.1 }}")
            for key, val in body.items():
                if key == "name":
                    raise SpecError(f"{where}.{kind}.name: a condition sets settings, not components")
                if isinstance(val, (list, dict)):
                    raise SpecError(f"{where}.{kind}.{key} must be one value (make a list a grid axis instead)")
        out.append(c)
    return out


def parse_reporting(raw: dict[str, Any]) -> tuple[TableSpec, list[Claim], list[Compare], list[Figure]]:
    """The table spec, claims, comparisons and figures from their raw sections (as in spec.json)."""
    return (
        _table(raw.get("table", {})),
        [_claim(c, i) for i, c in enumerate(_list_of_tables(raw.get("paper", []), "paper"))],
        [_compare(c, i) for i, c in enumerate(_list_of_tables(raw.get("compare", []), "compare"))],
        [_figure(f, i) for i, f in enumerate(_list_of_tables(raw.get("figure", []), "figure"))],
    )


def _figure(f: dict, i: int) -> Figure:
    where = f"figure[{i}]"
    _allowed_keys(f, ("name", "metric", "title", "kind", "smoothing", "band", "shade", "where", "ylabel",
                      "xlabel", "x", "y", "facet", "window", "replicate", "steps"), where)
    kind = f.get("kind", "episodes")
    if kind not in FIGURE_KINDS:
        raise SpecError(f"{where}.kind = {kind!r} must be one of {', '.join(FIGURE_KINDS)}")
    for key in ("name", "metric") if kind not in RUN_FIGURES else ("name",):
        if not isinstance(f.get(key), str):
            raise SpecError(f"{where} needs {key} = \"...\"")
    if kind == "heatmap" and not (isinstance(f.get("x"), str) and isinstance(f.get("y"), str)):
        raise SpecError(f"{where}: a heatmap needs x and y, two grid columns")
    window = _window(f, where, "all")
    replicate = f.get("replicate", 0)
    if replicate == "median":
        if kind not in RUN_FIGURES or not isinstance(f.get("metric"), str):
            raise SpecError(f"{where}.replicate = \"median\" needs kind = \"policy\" or \"trajectory\" and "
                            "metric = \"...\" (the statistic whose median run is drawn)")
    elif isinstance(replicate, str):
        raise SpecError(f"{where}.replicate = {replicate!r} must be a whole number >= 0 or \"median\"")
    else:
        replicate = _int(replicate, f"{where}.replicate", lo=0)
    smoothing = f.get("smoothing")
    if smoothing is not None:
        smoothing = _num(smoothing, f"{where}.smoothing")
        if not 0.0 <= smoothing < 1.0:
            raise SpecError(f"{where}.smoothing = {smoothing} must be in [0, 1)")
    band = f.get("band", "ci")
    if band not in ("ci", "sd"):
        raise SpecError(f"{where}.band = {band!r} must be 'ci' or 'sd'")
    return Figure(f["name"], f.get("metric", ""), f.get("title", ""), kind, smoothing, band, f.get("shade"),
                  f.get("where", {}), f.get("ylabel", ""), _str(f.get("xlabel", ""), f"{where}.xlabel"),
                  f.get("x", ""), f.get("y", ""), f.get("facet", ""), window,
                  replicate, _int(f.get("steps", 12), f"{where}.steps", lo=1))


def _default_backend() -> str:
    import jax

    return jax.default_backend()


def _str(v, where):
    if not isinstance(v, str):
        raise SpecError(f"{where} = {v!r} must be a string")
    return v


def _int(v, where, lo=None, hi=None):
    if isinstance(v, bool) or not isinstance(v, int):
        raise SpecError(f"{where} = {v!r} must be a whole number" + (f" >= {lo}" if lo is not None else ""))
    if (lo is not None and v < lo) or (hi is not None and v > hi):
        rng = f">= {lo}" if hi is None else f"in [{lo}, {hi}]"
        raise SpecError(f"{where} = {v} is out of range: it must be {rng}")
    return v


def _num(v, where):
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise SpecError(f"{where} = {v!r} must be a number")
    return float(v)


def _list_of_tables(v, where):
    if isinstance(v, dict):
        v = [v]
    if not isinstance(v, list) or not all(isinstance(x, dict) for x in v):
        raise SpecError(f"[[{where}]] entries must be tables")
    return v


def _allowed_keys(d: dict, allowed: dict[str, str] | tuple, where: str):
    for k in d:
        if k not in allowed:
            raise SpecError(f"{where}.{k} is not allowed{did_you_mean(k, allowed)}; allowed: {', '.join(allowed)}")


def _table(t: dict) -> TableSpec:
    _allowed_keys(t, ("metrics", "last", "threshold", "ratio"), "table")
    metrics = t.get("metrics")
    if metrics is not None and (not isinstance(metrics, list) or not all(isinstance(m, str) for m in metrics)):
        raise SpecError("table.metrics must be a list of metric names")
    last = _int(t.get("last", 10), "table.last", lo=1)
    thresholds = []
    for i, th in enumerate(_list_of_tables(t.get("threshold", []), "table.threshold")):
        where = f"table.threshold[{i}]"
        _allowed_keys(th, ("name", "metric", "doc", *THRESHOLD_OPS), where)
        ops = [op for op in THRESHOLD_OPS if op in th]
        if len(ops) != 1:
            raise SpecError(f"{where} needs exactly one of {', '.join(THRESHOLD_OPS)}")
        for key in ("name", "metric"):
            if key not in th:
                raise SpecError(f"{where} needs a {key}")
        thresholds.append(Threshold(_str(th["name"], f"{where}.name"), _str(th["metric"], f"{where}.metric"),
                                    ops[0], _num(th[ops[0]], f"{where}.{ops[0]}"), th.get("doc", "")))
    ratios = []
    for i, r in enumerate(_list_of_tables(t.get("ratio", []), "table.ratio")):
        where = f"table.ratio[{i}]"
        _allowed_keys(r, ("name", "num", "den", "doc"), where)
        num = r.get("num", [])
        den = r.get("den", [])
        num = [num] if isinstance(num, str) else num
        den = [den] if isinstance(den, str) else den
        if "name" not in r or not num or not den:
            raise SpecError(f"{where} needs name, num and den")
        for key, names in (("num", num), ("den", den)):
            if not isinstance(names, list) or not all(isinstance(m, str) for m in names):
                raise SpecError(f"{where}.{key} must be a metric name or a list of them")
        ratios.append(Ratio(_str(r["name"], f"{where}.name"), list(num), list(den), r.get("doc", "")))
    return TableSpec(metrics, last, thresholds, ratios)


def _window(d: dict, where: str, default: str) -> str:
    window = d.get("window", default)
    if window not in WINDOWS:
        raise SpecError(f"{where}.window = {window!r} must be one of {', '.join(WINDOWS)}")
    return window


def _claim(c: dict, i: int) -> Claim:
    where = f"paper[{i}]"
    _allowed_keys(c, ("claim", "value", "metric", "stat", "window", "where", "source"), where)
    if "claim" not in c or "value" not in c:
        raise SpecError(f"{where} needs claim and value")
    stat = c.get("stat", c.get("metric"))
    if not isinstance(stat, str):
        raise SpecError(f"{where} needs metric = \"...\" (a metric, threshold or ratio name)")
    window = _window(c, where, "all")
    where_ = c.get("where", {})
    if not isinstance(where_, dict):
        raise SpecError(f"{where}.where must be a table, e.g. {{ learner = \"q_lambda\" }}")
    return Claim(_str(c["claim"], f"{where}.claim"), _num(c["value"], f"{where}.value"), stat, window,
                 where_, c.get("source", ""))


def _compare(c: dict, i: int) -> Compare:
    where = f"compare[{i}]"
    _allowed_keys(c, ("a", "b", "metrics", "window", "paper", "label", "pool"), where)
    for k in ("a", "b"):
        if not isinstance(c.get(k), dict) or not c[k]:
            raise SpecError(f"{where}.{k} must be a table selecting cells, e.g. {{ learner = \"cq_lambda\" }}")
    stats_ = c.get("metrics")
    if not isinstance(stats_, list) or not stats_ or not all(isinstance(m, str) for m in stats_):
        raise SpecError(f"{where}.metrics must be a non-empty list of metric names")
    window = _window(c, where, "last")
    paper = c.get("paper", {})
    if not isinstance(paper, dict):
        raise SpecError(f"{where}.paper must be a table of metric -> {{a, b, p}}")
    for metric, numbers in paper.items():
        if not isinstance(numbers, dict) or not set(numbers) <= {"a", "b", "p"}:
            raise SpecError(f"{where}.paper.{metric} must be a table with a, b and/or p, e.g. "
                            "{ a = 5.95, b = 8.49, p = 1.66e-6 }")
        for k, v in numbers.items():
            _num(v, f"{where}.paper.{metric}.{k}")
    pool = c.get("pool", False)
    if not isinstance(pool, bool):
        raise SpecError(f"{where}.pool must be true or false")
    return Compare(c["a"], c["b"], list(stats_), window, paper, c.get("label", ""), pool)


def setting_for(schema, key: str, path: str, component: str) -> Setting:
    """The Setting ``key`` of a component schema, or a SpecError with a suggestion."""
    if key in schema:
        return schema[key]
    raise SpecError(
        f"{path} is not a setting of {component}{did_you_mean(key, schema.names())}; "
        f"its settings: {', '.join(schema.names())}"
    )
