"""A node's ROS parameters as data, and the check of a value against them (rclpy-free).

A ``Spec`` is one parameter: name (dots for nesting), default, description (the unit in the
text), and its ``Rule``: the values it allows beyond its type -- inclusive bounds, an exclusive
lower bound, a choice list, a list length, a check of one's own -- and whether it may change at
run time (``settable``; else it is read at start and read-only). For a list the bounds and the
choices hold for every element. The rules take their numbers from the code that enforces them
(e.g. exo_model.walk.ASSIST_RANGE), so a library check and a node's descriptor are one definition.

``specs_from_file`` makes the specs of a parameter file: names and defaults from its values,
descriptions from its comments (exo_common.param_file.descriptions), rules by name.
exo_common.parameters declares specs on an rclpy node.
"""
from __future__ import annotations

import array
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from . import param_file


@dataclass(frozen=True)
class Rule:
    """What a parameter allows beyond its type (see the module docstring). ``check(value)`` raises
    ValueError with a one-line reason; ``note`` says where the bounds come from (shown with them)."""
    low: float | None = None
    high: float | None = None
    above: float | None = None
    choices: tuple | None = None
    length: int | None = None
    check: Callable[[object], None] | None = None
    settable: bool = False
    note: str = ""

    @property
    def bounded(self) -> bool:
        return self.low is not None or self.high is not None or self.above is not None


POSITIVE = Rule(above=0.0)
NON_NEGATIVE = Rule(low=0.0)


def is_list(v) -> bool:
    """A list value: list, tuple, or the array.array rclpy gives for numeric arrays."""
    return isinstance(v, (list, tuple, array.array))


def fmt_value(v) -> str:
    """A value as on the command line (1.0, [0, 1], 'text', true)."""
    if isinstance(v, float):
        return repr(v)
    if is_list(v):
        return "[" + ", ".join(fmt_value(x) for x in v) + "]"
    if isinstance(v, str):
        return repr(v)
    return str(v).lower() if isinstance(v, bool) else str(v)


@dataclass(frozen=True)
class Spec:
    """One parameter: ``name`` (dots for nesting), ``default`` (its type is the parameter's),
    ``description`` (the unit in the text), ``rule``."""
    name: str
    default: object
    description: str
    rule: Rule = field(default_factory=Rule)
    source: str = ""   # the parameter file the default comes from (named in refusals)

    @property
    def unit(self) -> str:
        return param_file.unit_of(self.name)

    @property
    def read_only(self) -> bool:
        return not self.rule.settable

    def bounds_text(self) -> str:
        """The numeric bounds: 'within [0.49, 1.4] m/s', 'within (0, 50] Hz', '> 0 s', '>= 0' ('' = none)."""
        r, unit = self.rule, f" {self.unit}" if self.unit else ""
        g = lambda x: f"{x:g}"  # noqa: E731 - bounds as written in the code
        lo = r.above if r.above is not None else r.low
        opener = "(" if r.above is not None else "["
        if lo is not None and r.high is not None:
            return f"within {opener}{g(lo)}, {g(r.high)}]{unit}"
        if lo is not None:
            return f"{'>' if r.above is not None else '>='} {g(lo)}{unit}"
        if r.high is not None:
            return f"<= {g(r.high)}{unit}"
        return ""

    def allowed(self) -> str:
        """What the rule allows, as text ('' = anything of the type)."""
        r = self.rule
        each = "each " if is_list(self.default) else ""
        parts = []
        if r.bounded:
            parts.append(f"{each}{self.bounds_text()}")
        if r.choices is not None:
            parts.append(f"{each}one of {', '.join(map(str, r.choices))}")
        if r.length is not None:
            parts.append(f"{r.length} entries")
        text = "; ".join(parts)
        return f"{text} ({r.note})" if text and r.note else text

    def refusal(self, value) -> str | None:
        """Why ``value`` is refused (one line: what is allowed), or None if the rule allows it."""
        r = self.rule
        note = f" ({r.note})" if r.note else ""
        listed = is_list(value)
        items = list(value) if listed else [value]
        if r.length is not None and len(items) != r.length:
            return f"must have {r.length} entries, got {len(items)}{note}"
        for i, x in enumerate(items):
            what = f"entry {i} ({fmt_value(x)}) " if listed else ""
            if r.bounded and isinstance(x, (int, float)) and not isinstance(x, bool):
                if not math.isfinite(x) or (r.low is not None and x < r.low) or \
                        (r.high is not None and x > r.high) or (r.above is not None and x <= r.above):
                    return f"{what}must be {self.bounds_text()}{note}"
            if r.choices is not None and x not in r.choices:
                return f"{what}must be one of {', '.join(map(str, r.choices))}{note}"
        if r.check is not None:
            try:
                r.check(value)
            except ValueError as exc:
                return str(exc)
        return None

    def refused_line(self, node: str, value, reason: str | None = None, origin: str = "") -> str:
        """The one line a node gives for a refused start value (``reason``: the refusal's, default
        this spec's; ``origin``: where the value came from, e.g. 'from --params-file my.yaml')."""
        reason = reason or self.refusal(value) or f"allowed: {self.allowed()}"
        where = f" ({origin})" if origin else ""
        return f"{node}: parameter {self.name}:={fmt_value(value)}{where} refused: {reason}"


def check_values(specs, values: dict, where: str) -> None:
    """ValueError, one line '``where``: key:=value refused: what is allowed', for the first of the
    flat ``values`` (names with dots) that its spec refuses; names without a spec are not judged."""
    by_name = {s.name: s for s in specs}
    for name, value in values.items():
        s = by_name.get(name)
        why = s.refusal(value) if s is not None else None
        if why:
            raise ValueError(f"{where}: {name}:={fmt_value(value)} refused: {why}")


def specs_from_file(path: str | Path, rules: dict | None = None, skip=()) -> list[Spec]:
    """One Spec per leaf of the parameter file at ``path`` (names with dots; ``skip``: names left
    out), its value as default, its comment as description (with the unit the key's suffix gives);
    ``rules``: name -> Rule (a name not in the file is a KeyError: a rule must not miss its key)."""
    rules = dict(rules or {})
    values = param_file.flatten(param_file.load(path))
    unknown = sorted(set(rules) - set(values))
    if unknown:
        raise KeyError(f"rules for parameters not in {path}: {unknown}")
    text = param_file.descriptions(path)
    return [Spec(name, default, describe(name, text.get(name, "")), rules.get(name, Rule()), Path(path).name)
            for name, default in values.items() if name not in skip]


def check_file(path: str | Path, rules: dict | None = None) -> list[Spec]:
    """The specs of the parameter file at ``path`` (``specs_from_file``) after checking its own
    values against them: ValueError, one line naming the file, the key, the value and what is
    allowed, for the first refused."""
    specs = specs_from_file(path, rules)
    check_values(specs, {s.name: s.default for s in specs}, Path(path).name)
    return specs


def describe(name: str, text: str) -> str:
    """``text`` with the unit of ``name`` ('[m/s]'), for a descriptor."""
    unit = param_file.unit_of(name)
    return f"{text} [{unit}]" if unit and text else text

