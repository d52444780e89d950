"""The one table of named components (environments, learners, advisors, trials).

A component class registers itself with ``@register``; experiment files name it by
``name``. Built-in components are found by importing every module (one level deep) of
``hrljax.envs``, ``hrljax.learners``, ``hrljax.advisors`` and ``hrljax.trials`` on the
first lookup, so adding a component is adding a file: no list to edit, and importing
``hrljax`` stays cheap.
"""

from __future__ import annotations

import importlib
import pkgutil

from hrljax.core.errors import SpecError, did_you_mean

KINDS = ("env", "learner", "advisor", "trial")
_REGISTRY: dict[str, dict[str, type]] = {k: {} for k in KINDS}

PACKAGES = ("hrljax.envs", "hrljax.learners", "hrljax.advisors", "hrljax.trials")
_loaded = False


def register(cls: type) -> type:
    """Class decorator: make ``cls`` findable by ``(cls.kind, cls.name)``."""
    if cls.kind not in KINDS or not cls.name:
        raise ValueError(f"{cls.__name__} needs a kind in {KINDS} and a name")
    table = _REGISTRY[cls.kind]
    if cls.name in table and table[cls.name] is not cls:
        raise ValueError(f"two {cls.kind}s named {cls.name!r}: {table[cls.name]} and {cls}")
    table[cls.name] = cls
    return cls


def _load_builtins() -> None:
    global _loaded
    if not _loaded:
        for pkg_name in PACKAGES:
            pkg = importlib.import_module(pkg_name)
            for info in pkgutil.iter_modules(pkg.__path__):
                importlib.import_module(f"{pkg_name}.{info.name}")
        _loaded = True


def names(kind: str) -> list[str]:
    _load_builtins()
    return sorted(_REGISTRY[kind])


def require_advisor(advisor, answers: str, who: str) -> None:
    """A SpecError unless ``advisor`` answers what ``who`` reads (its class's ``answers``),
    naming the advisors that do: another kind's answers would fail deep in the traced program."""
    if advisor is not None and advisor.answers == answers:
        return
    _load_builtins()
    fit = " or ".join(repr(n) for n, c in sorted(_REGISTRY["advisor"].items()) if c.answers == answers)
    got = "none is named" if advisor is None else f"advisor {advisor.name!r} answers {advisor.answers or 'something else'}"
    raise SpecError(f"{who} needs an advisor that answers {answers}: {got}; set advisor.name = {fit}")


def lookup(kind: str, name: str, where: str | None = None) -> type:
    """The class registered as ``name``; a SpecError naming the choices otherwise."""
    _load_builtins()
    table = _REGISTRY[kind]
    if name not in table:
        where = where or f"{kind}.name"
        raise SpecError(
            f"{where} = {name!r} is not a known {kind}{did_you_mean(name, table)}; "
            f"known {kind}s: {', '.join(sorted(table)) or 'none'}"
        )
    return table[name]
