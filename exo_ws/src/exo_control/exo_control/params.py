"""exo_control's parameter file (config/exo_control.yaml), read by the library and the node."""
from __future__ import annotations

from pathlib import Path

from exo_common import param_file


def config_path(name: str = "exo_control.yaml") -> Path:
    return param_file.package_config("exo_control", name)


def load(path: str | Path | None = None) -> dict:
    return dict(param_file.load(path or config_path()))
