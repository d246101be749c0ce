"""Declaring a node's parameters from their specs (exo_common.param_spec) on an rclpy node.

Each parameter gets a ParameterDescriptor as ``ros2 param describe`` shows it: the description,
read_only unless the spec is settable at run time, a FloatingPointRange / IntegerRange from the
rule's bounds (rclpy enforces it on scalars by itself; an open end is +-inf or the int64 limit),
and the rest of the rule as text in additional_constraints.

- At start, a value from -p or --params-file that its spec refuses ends the node with one line
  (SystemExit: node, parameter, value, what is allowed) -- rclpy itself raises on a range or type
  violation while declaring, and that is turned into the same line.
- At run time, set_parameters is refused with the reason: rclpy refuses read-only parameters and
  out-of-range scalars, the on-set callback here everything else the rules say (list elements,
  choices, lengths, checks) before any ``on_change`` of the node sees the value.
"""
from __future__ import annotations

import math
import sys

import yaml
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException

from . import param_file
from .param_spec import Spec, fmt_value, is_list

INT64_MAX = 2**63 - 1

# rclpy's own parameters, declared by every node without a description of ours
RCLPY_PARAMETERS = ("use_sim_time", "start_type_description_service")
# found by the parameter fuzzing: rclpy lets use_sim_time be set at run time, and a node on a
# simulated clock with no /clock stamps its messages 0 (the modules live on the system clock)
SIM_TIME_REFUSED = ("use_sim_time:=true refused: the suite runs on the system clock (the modules' and the "
                    "bags' time); there is no simulated clock to follow")


def params_files(argv) -> list[str]:
    """The files of ``--params-file F`` within the ``--ros-args`` sections of ``argv``, in order."""
    out, ros = [], False
    for a, b in zip(argv, [*argv[1:], None]):
        if a == "--ros-args":
            ros = True
        elif a == "--":
            ros = False
        elif ros and a == "--params-file" and b is not None:
            out.append(b)
    return out


def _file_sets(path: str, node: str, name: str) -> bool:
    """Whether the parameter file at ``path`` gives ``name`` to ``node`` (its /** or node section)."""
    try:
        with open(path, encoding="utf-8") as fh:
            doc = yaml.safe_load(fh) or {}
    except (OSError, yaml.YAMLError):
        return False
    sections = [v.get("ros__parameters", {}) for k, v in doc.items()
                if isinstance(v, dict) and k.lstrip("/").split("/")[-1] in ("**", node)]
    return any(name in param_file.flatten(s) for s in sections if isinstance(s, dict))


def _plain(v):
    """A parameter's value with numeric arrays as lists (rclpy gives array.array for them)."""
    return list(v) if is_list(v) else v


def _is_int(v) -> bool:
    items = v if is_list(v) else [v]
    return bool(items) and all(isinstance(x, int) and not isinstance(x, bool) for x in items)


def descriptor(spec: Spec) -> ParameterDescriptor:
    """The ParameterDescriptor of ``spec`` (see the module docstring)."""
    r = spec.rule
    d = ParameterDescriptor(description=spec.description, read_only=spec.read_only)
    if r.bounded:
        lo = r.above if r.above is not None else r.low
        if _is_int(spec.default):
            d.integer_range = [IntegerRange(from_value=int(math.ceil(lo)) if lo is not None else -INT64_MAX - 1,
                                            to_value=int(r.high) if r.high is not None else INT64_MAX, step=0)]
        else:
            d.floating_point_range = [FloatingPointRange(from_value=float(lo) if lo is not None else -math.inf,
                                                         to_value=float(r.high) if r.high is not None else math.inf,
                                                         step=0.0)]
    d.additional_constraints = spec.allowed()
    return d


class NodeParameters:
    """Declares ``specs`` on ``node`` (the node's name in the messages); ``values`` name -> value
    as declared (the file's default, or -p / --params-file), ``nested()`` as the parameter file's
    mapping. ``on_change(fn)``: ``fn(name, value)`` for each accepted run-time change of a settable
    parameter (raise ValueError to refuse it, with the reason)."""

    def __init__(self, node, specs):
        self.node = node
        self.specs = {s.name: s for s in specs}
        self._appliers = []
        self._declared = False
        node.add_on_set_parameters_callback(self._on_set)   # also runs while declaring
        for s in self.specs.values():
            try:
                node.declare_parameter(s.name, s.default, descriptor(s))
            except InvalidParameterValueException:
                value, origin = self._given(s)
                raise SystemExit(s.refused_line(node.get_name(), value, s.refusal(value), origin)) from None
            except InvalidParameterTypeException:
                value, origin = self._given(s)
                raise SystemExit(s.refused_line(node.get_name(), value, f"must be {_type_text(s.default)}",
                                                origin)) from None
        self._declared = True
        self.values = {n: _plain(node.get_parameter(n).value) for n in self.specs}
        if node.get_parameter("use_sim_time").value:   # rclpy declared it before us, from -p
            raise SystemExit(f"{node.get_name()}: {SIM_TIME_REFUSED}")

    def _given(self, spec: Spec) -> tuple:
        """(value, where it came from) of a refused start value: rclpy keeps what -p / --params-file
        gave only in its overrides (its exceptions hold it as text); else it is the spec's file's."""
        p = getattr(self.node, "_parameter_overrides", {}).get(spec.name)
        if p is None:
            return spec.default, f"from {spec.source}" if spec.source else ""
        files = [f for f in params_files(sys.argv) if _file_sets(f, self.node.get_name(), spec.name)]
        return p.value, f"from --params-file {files[-1]}" if files else "from -p"

    def nested(self) -> dict:
        return param_file.unflatten(self.values)

    def on_change(self, fn) -> None:
        self._appliers.append(fn)

    def _on_set(self, params):
        for p in params:
            if p.name == "use_sim_time" and p.value is not False:
                return SetParametersResult(successful=False, reason=SIM_TIME_REFUSED)
            s = self.specs.get(p.name)
            why = s.refusal(p.value) if s is not None else None
            if why:
                return SetParametersResult(successful=False, reason=f"{p.name}:={fmt_value(p.value)} refused: {why}")
        if self._declared:
            for p in params:
                if p.name in self.specs:
                    for fn in self._appliers:
                        try:
                            fn(p.name, p.value)
                        except ValueError as exc:
                            return SetParametersResult(successful=False, reason=f"{p.name}:={fmt_value(p.value)} refused: {exc}")
                    self.values[p.name] = _plain(p.value)
        return SetParametersResult(successful=True)


_TYPES = {bool: ("a bool (true/false)", "bools"), int: ("an integer (no decimal point)", "integers"),
          float: ("a double (with a decimal point, e.g. 1.0)", "doubles (each with a decimal point)"),
          str: ("a string", "strings")}


def _type_text(default) -> str:
    """The ROS type of ``default``, as a user writes it on the command line."""
    if is_list(default):
        return "a list of " + (_TYPES.get(type(default[0]), ("", "values"))[1] if default else "values")
    return _TYPES.get(type(default), (f"type {type(default).__name__}",))[0]
