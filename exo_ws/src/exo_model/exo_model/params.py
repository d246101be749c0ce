"""The exo_model parameter file (config/exo_model.yaml), the single source of the model's facts.

Inside it, lengths are in m, masses in kg; angles carry an explicit ``_deg`` suffix (kept in
degrees so they can be read against the paper's Table 1) and are converted to rad by the code that
uses them. The model node reads the same file with ``--ros-args --params-file``.
"""
from __future__ import annotations

from importlib import resources
from pathlib import Path

from exo_common import contract, param_file

PACKAGE = "exo_model"


def config_path(name: str = "exo_model.yaml") -> Path:
    """Path of a file in the package's ``config/`` (installed with the package as package data)."""
    return param_file.package_config(PACKAGE, name)


def data_path(name: str) -> Path:
    """Path of a data file shipped in the package's ``data/`` (see data/PROVENANCE.md)."""
    return Path(str(resources.files(PACKAGE) / "data" / name))


def load(path: str | Path | None = None) -> dict:
    """The ``ros__parameters`` mapping of the parameter file (default: the package's own), with
    ``joints`` = the graph's joints (exo_common.contract.JOINTS). The file's sections are shared
    with the cache: treat them as read-only. ValueError (one line) if the file lists other joints."""
    path = path or config_path()
    p = param_file.load(path)
    if "joints" in p:
        contract.check_joints(p["joints"], str(path))
    return {**p, "joints": list(contract.JOINTS)}
