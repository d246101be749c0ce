"""The graph profile: the bus cycle's rate and the timeouts the node graph runs with, by where it
runs (rclpy-free).

    realtime    the exo computer: the packages' parameter files as they are (no overrides)
    simulation  this development VM: stall-tolerant timeouts; the machine's rate (250 Hz with
                fewer than 4 cores)
    guest       the one-CPU UML guest of the HIL tests: the simulation's, longer watchdogs, the
                driver at normal priority, 50 Hz with the gains for it

The values are in config/graph.yaml (package data; also installed to share/exo_common/config), each
once; a profile lists only what it changes of the parameter files (the nodes' defaults stay there).
``load(name)`` gives a ``Profile``: ``ros_args(process)`` are the ``-p name:=value`` arguments of
one process of the graph, ``parameters(process)`` the same as a mapping (the launch file),
``rate_hz()`` the bus cycle's rate (Hz; None = the driver's parameter file's, sync_period_s).
"""
from __future__ import annotations

import functools
import os
from dataclasses import dataclass
from typing import Iterable, Mapping

import yaml

from .param_file import flatten, package_config

# The parameter files a profile's overrides are keyed by: (package, file). An override is written
# as in its file (nested sections); a node declares a nested key under its dotted ROS name
# (model_node.horizon_s), and so does the profile give it (param_file.flatten).
PARAMETER_FILES = {"can_driver": ("exo_can_driver", "can_driver.yaml"),
                   "exo_control": ("exo_control", "exo_control.yaml"),
                   "exo_model": ("exo_model", "exo_model.yaml")}
# The processes of the graph and the parameter files their nodes read
PROCESS_FILES = {"control_process": ("can_driver", "exo_control"),   # CAN driver + controller, composed
                 "can_driver_node": ("can_driver",),                  # the driver alone (HIL tests)
                 "module_emulator": ("can_driver",),
                 "model_node": ("exo_model",)}
RATE_FILE = "can_driver"   # the bus cycle's rate is this file's sync_period_s


@dataclass(frozen=True)
class Profile:
    name: str
    rate: object                                   # "file" | "machine" | Hz (graph.yaml)
    overrides: Mapping[str, Mapping[str, object]]  # parameter file -> {parameter name: value}
    full_rate_min_cpus: int
    reduced_rate_hz: float
    start_timeout_s: float                         # s the graph may take to come up (graph.yaml)

    def rate_hz(self, cpus: int | None = None) -> float | None:
        """The bus cycle's rate (Hz) on a machine with ``cpus`` cores (default: this one's); None =
        the driver's parameter file's (sync_period_s)."""
        if self.rate == "file":
            return None
        if self.rate == "machine":
            cpus = (os.cpu_count() or 1) if cpus is None else cpus
            return None if cpus >= self.full_rate_min_cpus else self.reduced_rate_hz
        return float(self.rate)

    def parameters(self, process: str, rate_hz: float | None = None, only: Iterable[str] | None = None) -> dict:
        """{parameter name: value} this profile gives the nodes of ``process`` (PROCESS_FILES), with
        the bus cycle's rate as sync_period_s where the process reads the driver's file and the rate
        is not the file's: ``rate_hz``, else the profile's. ``only``: just these parameter names."""
        try:
            files = PROCESS_FILES[process]
        except KeyError:
            raise ValueError(f"unknown process {process!r}; the graph's: {', '.join(PROCESS_FILES)}") from None
        out = {}
        for f in files:
            out.update(self.overrides.get(f, {}))
        rate = rate_hz if rate_hz is not None else self.rate_hz()
        if rate and RATE_FILE in files:
            out["sync_period_s"] = 1.0 / float(rate)
        if only is not None:
            keep = set(only)
            out = {k: v for k, v in out.items() if k in keep}
        return out

    def ros_args(self, process: str, rate_hz: float | None = None, only: Iterable[str] | None = None) -> list[str]:
        """``parameters`` as ROS arguments: ["-p", "name:=value", ...] (after --ros-args)."""
        return ros_args(self.parameters(process, rate_hz, only))


def ros_args(parameters: Mapping[str, object]) -> list[str]:
    """{name: value} as ROS arguments: ["-p", "name:=value", ...]."""
    return [a for k, v in parameters.items() for a in ("-p", f"{k}:={ros_value(v)}")]


def ros_value(v) -> str:
    """A parameter value as the text of a ``-p name:=value`` argument (YAML: true, 0.5, [1.0, 2.0])."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(ros_value(x) for x in v) + "]"
    return str(v)


def names() -> tuple[str, ...]:
    """The profiles' names, in the file's order."""
    return tuple(_document()["profiles"])


def load(name: str) -> Profile:
    """The profile ``name`` (a ``base`` profile's overrides under its own)."""
    doc = _document()
    profiles = doc["profiles"]
    if name not in profiles:
        raise ValueError(f"unknown graph profile {name!r}; choose one of: {', '.join(profiles)}")
    chain, p = [], name
    while p is not None:
        if p in chain:
            raise ValueError(f"graph profile {name!r}: its bases loop ({' -> '.join(chain + [p])})")
        chain.append(p)
        p = profiles[p].get("base")
    overrides: dict[str, dict] = {}
    for p in reversed(chain):   # the base first: the profile's own values win
        for f, values in profiles[p].items():
            if f in ("base", "rate", "start_timeout_s"):
                continue
            if f not in PARAMETER_FILES:
                raise ValueError(f"graph profile {p!r}: {f!r} is no parameter file ({', '.join(PARAMETER_FILES)})")
            overrides.setdefault(f, {}).update(flatten(values or {}))
    rate = next(profiles[p]["rate"] for p in chain if "rate" in profiles[p])
    start = next((profiles[p]["start_timeout_s"] for p in chain if "start_timeout_s" in profiles[p]),
                 doc["start_timeout_s"])
    m = doc["machine_rate"]
    return Profile(name, rate, overrides, int(m["full_rate_min_cpus"]), float(m["reduced_rate_hz"]), float(start))


@functools.lru_cache(maxsize=1)
def _document() -> dict:
    with open(package_config("exo_common", "graph.yaml"), encoding="utf-8") as fh:
        return yaml.safe_load(fh)
