"""Read a ROS 2 parameter file (``/**: ros__parameters: ...``) outside ROS (rclpy-free).

Each package keeps its facts in one such file under its ``config/`` so that its node reads it with
``--ros-args --params-file`` and its library reads the very same file through ``load``.
"""
from __future__ import annotations

import functools
from importlib import resources
from pathlib import Path

import yaml


def package_config(package: str, name: str) -> Path:
    """Path of ``config/<name>`` inside the Python package ``package`` (installed as package data)."""
    return Path(str(resources.files(package) / "config" / name))


def load(path: str | Path) -> dict:
    """The ``ros__parameters`` mapping of the parameter file at ``path`` (cached: treat as read-only)."""
    return _load_cached(str(path))


@functools.lru_cache(maxsize=16)
def _load_cached(path: str) -> dict:
    with open(path, encoding="utf-8") as fh:
        doc = yaml.safe_load(fh)
    try:
        return doc["/**"]["ros__parameters"]
    except (KeyError, TypeError):
        raise ValueError(f"{path}: expected a ROS 2 parameter file with a '/**: ros__parameters:' "
                         "section") from None
