"""Load the exo_model parameter file, the single source of the model's facts.

The file is a ROS 2 parameter file (``/**: ros__parameters: ...``) so that the model node reads it
with ``--ros-args --params-file`` and this library reads the very same file. Inside it, lengths are
in m, masses in kg; angles carry an explicit ``_deg`` suffix (kept in degrees so they can be read
against the paper's Table 1) and are converted to rad by the code that uses them.
"""
from __future__ import annotations

import functools
from importlib import resources
from pathlib import Path

import yaml

PACKAGE = "exo_model"


def config_path(name: str = "exo_model.yaml") -> Path:
    """Path of a file in the package's ``config/`` (installed with the package as package data)."""
    return Path(str(resources.files(PACKAGE) / "config" / name))


def data_path(name: str) -> Path:
    """Path of a data file shipped in the package's ``data/`` (see data/PROVENANCE.md)."""
    return Path(str(resources.files(PACKAGE) / "data" / name))


def load(path: str | Path | None = None) -> dict:
    """The ``ros__parameters`` mapping of the parameter file (default: the package's own)."""
    return _load_cached(str(path or config_path()))


@functools.lru_cache(maxsize=8)
def _load_cached(path: str) -> dict:
    with open(path, encoding="utf-8") as fh:
        doc = yaml.safe_load(fh)
    try:
        return doc["/**"]["ros__parameters"]
    except (KeyError, TypeError):
        raise ValueError(f"{path}: expected a ROS 2 parameter file with a '/**: ros__parameters:' "
                         "section") from None
