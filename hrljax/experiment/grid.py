"""From an experiment spec to cells, static groups and stacked parameters.

* A **cell** is one point of the grid: the full, resolved settings of every component it
  uses. Settings that do not apply to a cell's components (a CQ-only threshold in a
  Q(lambda) cell, advisor settings for a learner that consults no advisor) are not part
  of it, and cells that become identical are merged.
* A **group** is the set of cells that share every *static* setting (component names
  and settings declared ``static=True``): one compiled program. Dynamic settings become
  stacked array leaves and are vmapped (DESIGN.md property 1); the user never says
  which is which.
* A **run** is (cell, replicate); its key comes from ``(seed, key_id, replicate)``
  (:mod:`hrljax.core.keys`), where ``key_id`` hashes the cell's settings minus those named
  in ``experiment.pair_over``.
"""

from __future__ import annotations

import itertools
import json
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hrljax.core import keys, registry
from hrljax.core.errors import SpecError, did_you_mean
from hrljax.core.types import Component
from hrljax.experiment.spec import COMPONENT_KINDS, ExperimentSpec, setting_for


@dataclass(frozen=True)
class Axis:
    path: str  # where it was given: "learner.name", "learner.alpha", "learner.cq_lambda.threshold"
    column: str  # its column in results: "learner", "learner.alpha", "learner.threshold"
    kind: str
    component: str | None  # set when the axis applies to one named component only
    key: str
    values: tuple


@dataclass
class Cell:
    index: int
    settings: dict[str, Any]  # "kind.name" and "kind.setting" of every component used
    label: dict[str, Any]  # axis column -> value (None where the axis does not apply)
    cell_id: int
    key_id: int
    group: int = -1

    def component(self, kind: str) -> str | None:
        return self.settings.get(f"{kind}.name")

    def describe(self) -> str:
        parts = [f"{k}={v}" for k, v in self.label.items() if v is not None]
        return ", ".join(parts) or "(single cell)"


@dataclass
class Group:
    """Cells that compile into one program."""

    index: int
    classes: dict[str, type]  # kind -> component class (only the kinds used)
    static: dict[str, dict[str, Any]]  # kind -> resolved static settings
    cells: list[Cell] = field(default_factory=list)

    def build(self) -> dict[str, Component]:
        return {kind: cls.build(self.static[kind]) for kind, cls in self.classes.items()}

    def trial(self, **kw):
        """The group's ``trial(key, params) -> metrics``, built from its components."""
        comps = self.build()
        return comps["trial"].make(comps["env"], comps["learner"], comps.get("advisor"), **kw)

    def stacked_params(self, cell_rows: np.ndarray) -> dict[str, dict[str, np.ndarray]]:
        """Dynamic settings for runs whose cells are ``self.cells[cell_rows[i]]``."""
        out: dict[str, dict[str, np.ndarray]] = {}
        for kind, cls in self.classes.items():
            leaves = {}
            for s in cls.schema:
                if s.static:
                    continue
                per_cell = np.array([s.to_leaf(c.settings[f"{kind}.{s.name}"]) for c in self.cells])
                leaves[s.name] = per_cell[cell_rows]
            out[kind] = leaves
        out.setdefault("advisor", {})
        return out

    def describe(self) -> str:
        names = [f"{k}={cls.name}" for k, cls in self.classes.items()]
        statics = [f"{k}.{n}={v}" for k, st in self.static.items() for n, v in st.items()]
        return ", ".join(names + statics)


@dataclass
class Grid:
    spec: ExperimentSpec
    axes: list[Axis]
    cells: list[Cell]
    groups: list[Group]
    notes: list[str] = field(default_factory=list)  # what the components say of these cells (Component.cell_notes)

    @property
    def replicates(self) -> int:
        return self.spec.replicates

    @property
    def columns(self) -> list[str]:
        seen: list[str] = []
        for a in self.axes:
            if a.column not in seen:
                seen.append(a.column)
        return seen

    @property
    def n_runs(self) -> int:
        return len(self.cells) * self.replicates

    def program_label(self, group: Group) -> str:
        """The group's components and the static settings in which its program differs from
        the grid's other programs (all of them: :meth:`Group.describe`)."""
        varying = {(k, n) for g in self.groups for k, st in g.static.items() for n in st
                   if len({repr(g2.static.get(k, {}).get(n)) for g2 in self.groups}) > 1}
        names = [f"{k}={cls.name}" for k, cls in group.classes.items()]
        statics = [f"{k}.{n}={_label_value(v)}" for k, st in group.static.items() for n, v in st.items()
                   if (k, n) in varying]
        return ", ".join(names + statics)

    def select(self, where: dict[str, Any], what: str) -> list[Cell]:
        """The cells matching every ``column = value`` of ``where`` (the tables' own rule,
        :func:`hrljax.experiment.reduce.select_cells`)."""
        from hrljax.experiment.reduce import select_cells

        cells = [{"label": c.label, "settings": c.settings, "cell": c} for c in self.cells]
        return [c["cell"] for c in select_cells(cells, self.columns, where, what)]

    def group_of(self, cell: Cell) -> tuple[Group, int]:
        """The group that compiles ``cell`` and the cell's row in it."""
        for g in self.groups:
            for row, c in enumerate(g.cells):
                if c is cell:
                    return g, row
        raise KeyError(cell.index)


def _uses_advisor(learner_cls, trial_cls) -> bool:
    return bool(getattr(learner_cls, "uses_advisor", False) or getattr(trial_cls, "uses_advisor", False))


def _as_list(v):
    return list(v) if isinstance(v, list) else [v]


def resolve(spec: ExperimentSpec) -> Grid:
    """Validate every component setting and expand the grid (see module docstring)."""
    sections = spec.components

    # 1. the components chosen for each kind
    choices: dict[str, list[str]] = {}
    for kind, sec in sections.items():
        names = _as_list(sec["name"])
        if not names:
            raise SpecError(f"{kind}.name = [] is an empty grid axis: give at least one {kind}")
        for n in names:
            if not isinstance(n, str):
                raise SpecError(f"{kind}.name = {n!r} must be a string naming a {kind}")
            registry.lookup(kind, n, where=f"{kind}.name")
        if len(set(names)) != len(names):
            raise SpecError(f"{kind}.name lists a {kind} twice: {names}")
        choices[kind] = names

    # 2. every setting entry, checked against every component it applies to
    entries = []  # (path, kind, component|None, key, values(list), is_axis)
    for kind, sec in sections.items():
        for key, val in sec.items():
            if key == "name":
                continue
            if isinstance(val, dict):
                if key not in choices[kind]:
                    known = registry.names(kind)
                    if key in known:
                        raise SpecError(f"[{kind}.{key}] gives settings for {kind} '{key}', which this "
                                        f"experiment does not use ({kind}.name = {sec['name']!r})")
                    raise SpecError(f"[{kind}.{key}] is neither a setting nor a chosen {kind}"
                                    f"{did_you_mean(key, choices[kind])}")
                for k2, v2 in val.items():
                    if isinstance(v2, dict):
                        raise SpecError(f"{kind}.{key}.{k2} must be a value or a list of values, not a table")
                    entries.append((f"{kind}.{key}.{k2}", kind, key, k2, v2))
            else:
                entries.append((f"{kind}.{key}", kind, None, key, val))

    checked = []
    for path, kind, comp, key, val in entries:
        targets = [comp] if comp else choices[kind]
        if isinstance(val, (tuple, set)):
            raise SpecError(f"{path} = {val!r} is a {type(val).__name__}; a grid axis is a list, e.g. "
                            f"{json.dumps(list(val), default=str)}")
        is_axis = isinstance(val, list)
        values = _as_list(val)
        if is_axis and not values:
            raise SpecError(f"{path} = [] is an empty grid axis: give at least one value")
        having = [t for t in targets if key in registry.lookup(kind, t).schema]
        if having and len(having) < len(targets):
            lacking = [t for t in targets if t not in having][0]
            raise SpecError(f"{path} is not a setting of {kind} '{lacking}'; a setting that only some of the "
                            f"chosen {kind}s have goes under [{kind}.<name>], e.g. [{kind}.{having[0]}]")
        normalised = None
        for name in targets:
            cls = registry.lookup(kind, name)
            try:
                setting = setting_for(cls.schema, key, path, f"{kind} '{name}'")
            except SpecError as exc:
                if f"{kind}.name" in spec.set_paths and path not in spec.set_paths:  # the file's, not the user's
                    raise SpecError(f"{exc}. The experiment file sets {path} for its own {kind}; --set "
                                    f"{kind}.name chose '{name}', which has no such setting: an experiment "
                                    f"file of your own for that {kind} can leave it out") from None
                raise
            vals = [setting.check(v, path) for v in values]
            normalised = vals if normalised is None else normalised
        if len(set(map(repr, normalised))) != len(normalised):
            raise SpecError(f"{path} lists a value twice: {values}")
        checked.append((path, kind, comp, key, normalised, is_axis))

    # condition entries: validated like section settings, applied per cell below
    cond_values: dict[str, list[tuple[str, str, Any]]] = {}
    axis_paths = {(kind, comp, key) for _, kind, comp, key, _, is_axis in checked if is_axis}
    for cond in spec.conditions:
        vals = []
        for kind in COMPONENT_KINDS:
            for key, val in cond.get(kind, {}).items():
                path = f"condition '{cond['name']}': {kind}.{key}"
                if kind not in choices:
                    raise SpecError(f"{path}: the experiment has no [{kind}]")
                if any(k == kind and ky == key for k, _, ky in axis_paths):  # [kind] or [kind.component]
                    raise SpecError(f"{path} is also a grid axis; set it in one place")
                overridden = [p for p in (f"{kind}.{key}", *(f"{kind}.{c}.{key}" for c in choices[kind]))
                              if p in spec.set_paths]
                if overridden:  # a condition's value wins over its section's: --set would miss this condition
                    others = ("only the other conditions" if len(spec.conditions) > 1
                              else "nothing in it")  # --set condition=NAME may have kept it alone
                    raise SpecError(f"--set {overridden[0]}: condition '{cond['name']}' sets {kind}.{key} itself, "
                                    f"and a condition's value wins over its section's, so --set would change {others}; "
                                    "to change it in every condition, edit the conditions in a copy of the "
                                    "experiment file")
                having = [t for t in choices[kind] if key in registry.lookup(kind, t).schema]
                if not having:
                    setting_for(registry.lookup(kind, choices[kind][0]).schema, key, path, f"{kind} '{choices[kind][0]}'")
                checked_val = registry.lookup(kind, having[0]).schema[key].check(val, f"{kind}.{key}")
                vals.append((kind, key, checked_val))
        cond_values[cond["name"]] = vals

    # 3. the axes (component lists first, then conditions, then settings, in file order)
    axes: list[Axis] = []
    for kind in COMPONENT_KINDS:
        if kind in sections and isinstance(sections[kind]["name"], list):
            axes.append(Axis(f"{kind}.name", kind, kind, None, "name", tuple(choices[kind])))
    if spec.conditions:
        axes.append(Axis("condition", "condition", "condition", None, "condition", tuple(cond_values)))
    for path, kind, comp, key, vals, is_axis in checked:
        if is_axis:
            axes.append(Axis(path, f"{kind}.{key}", kind, comp, key, tuple(vals)))
    # a value given for one component (learner.cq_lambda.epsilon) wins over the general one
    # (learner.epsilon); against a general grid axis it would leave that component's cells
    # labelled with axis values they do not run, so that is refused
    for path, kind, comp, key, vals, is_axis in checked:
        if comp is None and is_axis:
            for other, k2, c2, key2, _, _ in checked:
                if k2 == kind and key2 == key and c2 is not None:
                    raise SpecError(f"{path} is a grid axis and {other} sets it for {c2}: set it in one place "
                                    f"(an axis {other} = [...], or the values in {path} for every {kind})")
    scalars = sorted(((path, kind, comp, key, vals[0]) for path, kind, comp, key, vals, is_axis in checked
                      if not is_axis), key=lambda s: s[2] is not None)

    # 4. the cartesian product, resolved per cell, with merging of identical cells
    cells: list[Cell] = []
    seen: dict[str, int] = {}
    any_advisor_used = False
    notes: dict[str, None] = {}  # in order, once each
    for combo in itertools.product(*[a.values for a in axes]) if axes else [()]:
        chosen = {kind: choices[kind][0] for kind in sections}
        for a, v in zip(axes, combo):
            if a.key == "name":
                chosen[a.kind] = v
        used = [k for k in COMPONENT_KINDS if k in sections]
        learner_cls = registry.lookup("learner", chosen["learner"])
        trial_cls = registry.lookup("trial", chosen["trial"])
        if "advisor" in used and not _uses_advisor(learner_cls, trial_cls):
            used.remove("advisor")
        any_advisor_used |= "advisor" in used
        settings: dict[str, Any] = {}
        unkeyed: set[str] = set()
        for kind in used:
            cls = registry.lookup(kind, chosen[kind])
            unkeyed |= {f"{kind}.{s.name}" for s in cls.schema if not s.keyed}
            vals = cls.schema.defaults()
            for path, k, comp, key, v in scalars:
                if k == kind and comp in (None, chosen[kind]):
                    vals[key] = v
            for a, v in zip(axes, combo):
                if a.kind == "condition":
                    for k, key, cv in cond_values[v]:
                        if k == kind and key in cls.schema:
                            vals[key] = cv
            for a, v in zip(axes, combo):
                if a.kind == kind and a.key != "name" and a.component in (None, chosen[kind]):
                    vals[a.key] = v
            settings[f"{kind}.name"] = chosen[kind]
            settings.update({f"{kind}.{k}": v for k, v in vals.items()})
        for kind in used:
            notes.update(dict.fromkeys(registry.lookup(kind, chosen[kind]).cell_notes(settings)))
        label = {}
        for a, v in zip(axes, combo):
            ok = a.kind == "condition" or (a.kind in used and (a.key == "name" or a.component in (None, chosen[a.kind])))
            if ok or a.column not in label:
                label[a.column] = v if ok else None
        fingerprint = repr(sorted(settings.items()))
        if fingerprint in seen:
            kept = cells[seen[fingerprint]].label
            if "condition" in label and label["condition"] != kept.get("condition"):
                raise SpecError(f"conditions '{kept['condition']}' and '{label['condition']}' run the very same settings "
                                f"({_describe_settings(settings)}): what tells them apart does not apply "
                                "here, so one of them would vanish from the tables")
            continue
        seen[fingerprint] = len(cells)
        key_settings = {k: v for k, v in settings.items() if k not in unkeyed
                        and not any(k == p or k.startswith(p + ".") for p in spec.pair_over)}
        cells.append(Cell(len(cells), settings, label, keys.cell_hash(settings), keys.cell_hash(key_settings)))
    all_keys = {k for c in cells for k in c.settings}
    for p in spec.pair_over:
        if not any(k == p or k.startswith(p + ".") for k in all_keys):
            names = all_keys | {k.split(".")[0] for k in all_keys}
            raise SpecError(f"experiment.pair_over: {p!r} is not a setting of this experiment{did_you_mean(p, names)}")
    if "advisor" in sections and not any_advisor_used:
        raise SpecError("[advisor] is given but no learner or trial of this experiment consults an advisor")

    # 5. static groups: one compiled program each
    return Grid(spec, axes, cells, make_groups(cells), list(notes))


def _label_value(v) -> str:
    return ("true" if v else "false") if isinstance(v, bool) else str(v)


def _describe_settings(settings: dict[str, Any]) -> str:
    names = [k for k in settings if k.endswith(".name")]
    return ", ".join(f"{k[:-5]}={settings[k]}" for k in names)


def make_groups(cells: list[Cell]) -> list[Group]:
    """Group cells by their static settings and resolve the derived static settings of
    each group from the dynamic values its cells take (one compiled program per group)."""
    groups: dict[tuple, Group] = {}
    for cell in cells:
        kinds = [k for k in COMPONENT_KINDS if f"{k}.name" in cell.settings]
        classes = {k: registry.lookup(k, cell.settings[f"{k}.name"]) for k in kinds}
        static = {k: {s.name: cell.settings[f"{k}.{s.name}"] for s in classes[k].schema if s.static} for k in kinds}
        gkey = tuple((k, classes[k].name, tuple(sorted(static[k].items()))) for k in kinds)
        if gkey not in groups:
            groups[gkey] = Group(len(groups), classes, static)
        groups[gkey].cells.append(cell)
        cell.group = groups[gkey].index
    for g in groups.values():
        for kind, cls in g.classes.items():
            dyn = {s.name: [c.settings[f"{kind}.{s.name}"] for c in g.cells] for s in cls.schema if not s.static}
            g.static[kind] = cls.resolve_static(dict(g.static[kind]), dyn)
    return list(groups.values())
