"""Settings: the typed, range-checked knobs of every component.

Each environment, learner, advisor and trial declares its settings once, as a tuple of
:class:`Setting`. From that one declaration hrljax

* validates experiment files and ``--set`` overrides before anything compiles
  (unknown names with a "did you mean", wrong types, values out of range);
* splits a grid into *static* settings, which change array shapes or code and so give
  separate compiled programs, and *dynamic* ones, which become leaves of a stacked
  pytree and are swept by ``vmap`` inside one program (DESIGN.md property 1). Users
  never annotate which is which: the component author marks ``static=True`` once;
* documents the setting (``hrljax show EXPERIMENT`` prints the table).

A dynamic setting reaches the jitted code as a scalar ``jnp`` array inside a plain
``dict`` (name -> array). A dynamic ``choice`` arrives as its ``int32`` index into
``choices``, so the choice can be a vmapped axis (e.g. the kind of a simulated advisor)
and the code selects with ``jnp.where``/``lax.switch``.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hrljax.core.errors import SpecError, did_you_mean

KINDS = ("float", "int", "bool", "choice", "path")
INT32_MIN, INT32_MAX = -(2**31), 2**31 - 1
FLOAT32_MAX = float(np.finfo(np.float32).max)


@dataclass(frozen=True)
class Setting:
    """One knob of a component.

    ``lo``/``hi`` bound the value (inclusive unless ``lo_open``/``hi_open``);
    ``static`` marks a setting that changes shapes or code; ``keyed = False`` one that never
    touches a run's random draws (which policy is evaluated, say), so it stays out of the run
    keys and its values share common random numbers; ``source`` says where the default comes
    from (a paper section, or "assumption" with the reason in ``doc``).
    """

    name: str
    default: Any
    kind: str
    doc: str
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    choices: tuple[str, ...] = ()
    static: bool = False
    keyed: bool = True
    unit: str = ""
    source: str = ""
    read: Callable[[str, str], Any] | None = None  # a path setting's reader: (path, setting name), raises SpecError

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"setting {self.name}: unknown kind {self.kind!r}")
        if self.kind == "choice" and self.default not in self.choices:
            raise ValueError(f"setting {self.name}: default {self.default!r} not in choices")
        if self.kind == "choice" and len({c.lower() for c in self.choices}) < len(self.choices):
            raise ValueError(f"setting {self.name}: choices that differ only in case, {self.choices}: "
                             "a value is matched whatever its capitals")
        if self.kind == "path" and not self.static:
            raise ValueError(f"setting {self.name}: a file is read when the program is built, so it is static")

    # -- text -------------------------------------------------------------------------
    def allowed(self) -> str:
        """The allowed values in words, for error messages and ``hrljax show``."""
        if self.kind == "bool":
            return "true or false"
        if self.kind == "choice":
            return "one of " + ", ".join(repr(c) for c in self.choices)
        if self.kind == "path":
            return "the path of a file (relative: to the current folder, else to experiments/)"
        what = "a number" if self.kind == "float" else "a whole number"
        if self.lo is None and self.hi is None:
            return what
        left = "(" if self.lo_open else "["
        right = ")" if self.hi_open else "]"
        lo = "-inf" if self.lo is None else _fmt(self.lo)
        hi = "inf" if self.hi is None else _fmt(self.hi)
        if self.hi is None and not self.lo_open:
            return f"{what} >= {lo}"
        if self.hi is None:
            return f"{what} > {lo}"
        return f"{what} in {left}{lo}, {hi}{right}"

    # -- checking ---------------------------------------------------------------------
    def check(self, value: Any, path: str) -> Any:
        """Return ``value`` normalised to this setting's Python type, or raise SpecError."""
        shown = str(value).lower() if isinstance(value, (bool, np.bool_)) else repr(value)  # as typed: TOML's true
        bad = f"{path} = {shown} is not allowed: {path} must be {self.allowed()}"
        if self.kind == "bool":
            if isinstance(value, (bool, np.bool_)):
                return bool(value)
            raise SpecError(bad)
        if self.kind == "choice":
            if isinstance(value, str) and value in self.choices:
                return value
            if isinstance(value, str):  # other capitals ('RGB', '128X170') name the same choice
                same = [c for c in self.choices if c.lower() == value.lower()]
                if len(same) == 1:
                    return same[0]
            hint = did_you_mean(value, self.choices) if isinstance(value, str) else ""
            raise SpecError(bad + hint)
        if self.kind == "path":
            if isinstance(value, str) and value == self.default:
                return value
            if isinstance(value, str) and find_file(value) is not None:
                if self.read is not None:  # its contents are checked here, where the setting's name is known
                    self.read(value, path)
                return value
            raise SpecError(bad + (": there is no such file" if isinstance(value, str) else ""))
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.number)):
            raise SpecError(bad)
        if self.kind == "int":
            if isinstance(value, float) and not value.is_integer():
                raise SpecError(bad)
            value = int(value)
            if not INT32_MIN <= value <= INT32_MAX:  # the jitted code gets an int32 (to_leaf)
                raise SpecError(f"{bad}, within the 32-bit range [{INT32_MIN}, {INT32_MAX}]")
        else:
            value = float(value)
            if not math.isfinite(value):
                raise SpecError(bad)
            if abs(value) > FLOAT32_MAX:  # a float32 leaf would be inf
                raise SpecError(f"{bad}, within the 32-bit range (|x| <= {FLOAT32_MAX:.4g})")
        if self.lo is not None and (value < self.lo or (self.lo_open and value == self.lo)):
            raise SpecError(bad)
        if self.hi is not None and (value > self.hi or (self.hi_open and value == self.hi)):
            raise SpecError(bad)
        return value

    def to_leaf(self, value: Any) -> np.ndarray:
        """The value as the array leaf the jitted code receives (dynamic settings only)."""
        if self.kind == "float":
            return np.float32(value)
        if self.kind == "int":
            return np.int32(value)
        if self.kind == "bool":
            return np.bool_(value)
        return np.int32(self.choices.index(value))


def experiment_dirs() -> list[Path]:
    """Where experiment files (and the files they name) are looked for, in this order:
    ``$HRLJAX_EXPERIMENTS``, ``./experiments``, then the repository's ``experiments/``."""
    dirs = []
    if os.environ.get("HRLJAX_EXPERIMENTS"):
        dirs.append(Path(os.environ["HRLJAX_EXPERIMENTS"]))
    dirs.append(Path.cwd() / "experiments")
    dirs.append(Path(__file__).resolve().parents[2] / "experiments")
    seen, out = set(), []
    for d in dirs:
        r = d.resolve()
        if r not in seen and r.is_dir():
            seen.add(r)
            out.append(r)
    return out


def find_file(path: str) -> Path | None:
    """A path setting's file: ``path`` from the current folder, else from the shipped
    experiments folders (so an experiment file can name ``traces/...``); None if neither."""
    p = Path(path).expanduser()
    if p.is_file():
        return p.resolve()
    if not p.is_absolute():
        for d in experiment_dirs():
            if (d / p).is_file():
                return (d / p).resolve()
    return None


def file_digest(path: str) -> str:
    """sha256 of a path setting's file (what identifies it in a results folder)."""
    import hashlib

    found = find_file(path)
    return hashlib.sha256(found.read_bytes()).hexdigest() if found is not None else ""


def _fmt(x: float) -> str:
    if float(x).is_integer() and abs(x) < 1e15:
        return str(int(x))
    return f"{x:g}"


def Float(name, default, doc, lo=None, hi=None, **kw) -> Setting:
    return Setting(name=name, default=float(default), kind="float", doc=doc, lo=lo, hi=hi, **kw)


def Int(name, default, doc, lo=None, hi=None, **kw) -> Setting:
    return Setting(name=name, default=int(default), kind="int", doc=doc, lo=lo, hi=hi, **kw)


def Bool(name, default, doc, **kw) -> Setting:
    return Setting(name=name, default=bool(default), kind="bool", doc=doc, **kw)


def Choice(name, default, choices: Sequence[str], doc, **kw) -> Setting:
    return Setting(name=name, default=default, kind="choice", doc=doc, choices=tuple(choices), **kw)


def FilePath(name, default, doc, **kw) -> Setting:
    """A file the component reads when it is built (static: a new file is a new program);
    ``read(path, setting_name)``, if given, checks its contents when the setting is checked."""
    return Setting(name=name, default=default, kind="path", doc=doc, static=True, **kw)


# Probabilities and discount-like rates share one range; a helper keeps the text uniform.
def Prob(name, default, doc, **kw) -> Setting:
    return Float(name, default, doc, lo=0.0, hi=1.0, **kw)


@dataclass(frozen=True)
class Schema:
    """The settings of one component, by name."""

    settings: tuple[Setting, ...] = field(default_factory=tuple)

    def __post_init__(self):
        names = [s.name for s in self.settings]
        if len(set(names)) != len(names):
            raise ValueError(f"duplicate setting names in {names}")

    def __iter__(self):
        return iter(self.settings)

    def __contains__(self, name: str) -> bool:
        return any(s.name == name for s in self.settings)

    def __getitem__(self, name: str) -> Setting:
        for s in self.settings:
            if s.name == name:
                return s
        raise KeyError(name)

    def names(self) -> list[str]:
        return [s.name for s in self.settings]

    def defaults(self) -> dict[str, Any]:
        return {s.name: s.default for s in self.settings}

    def leaves(self, **overrides) -> dict[str, Any]:
        """The dynamic settings as the jitted code receives them: array leaves of the
        defaults, with ``overrides`` (name = value) checked like any other input."""
        import jax.numpy as jnp

        unknown = set(overrides) - set(self.names())
        if unknown:
            raise KeyError(f"no settings {sorted(unknown)} in {self.names()}")
        values = self.defaults()
        values.update({k: self[k].check(v, k) for k, v in overrides.items()})
        return {s.name: jnp.asarray(s.to_leaf(values[s.name])) for s in self.settings if not s.static}


def merge_schemas(*schemas: Schema) -> Schema:
    """One schema from several (a learner that extends another adds its own settings)."""
    out: dict[str, Setting] = {}
    for sch in schemas:
        for s in sch:
            out[s.name] = s
    return Schema(tuple(out.values()))
